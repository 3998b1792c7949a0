"""Running a study's cases: in this process, on local worker processes, or on a dask cluster.

:func:`execute` hands the cases to a backend, at most ``capacity`` at a time,
each under its case-store lock (:mod:`fipymodel.sweeps.casestore`), saves each result
as it arrives and releases its lock; a case locked by another study is waited
for and reused.

Local workers (``workers=N``) are spawned processes that die with the study:
on Linux the kernel kills them when the parent dies (``prctl(PR_SET_PDEATHSIG,
SIGKILL)``, delivered even while a worker is inside a long C call), and on
every platform a watchdog thread in each worker exits when its parent process
changes (``os.getppid()``, polled every 0.5 s), which also covers a parent
killed before the worker started.  An exception or Ctrl-C in the study
terminates its workers.

On a dask cluster the study stops with :class:`ClusterError`, naming the
scheduler, when it cannot connect within ``min(10 s, dask_timeout)``, when the
address answers but is not a dask scheduler (an HTTP port such as the
dashboard's, a port that accepts and never answers, a dask worker), when the
connection is lost, or when no worker has been connected for ``dask_timeout``
seconds.  Finished cases stay in the store, so a rerun resumes.  Before the
``distributed.Client`` is made, the address is probed (:func:`probe_scheduler`:
TCP connect, dask handshake, ``identity`` call, all within the connect
timeout), because the Client's own ``timeout`` bounds only the TCP connect,
not the handshake that follows, and so waited for ever on such ports.
"""

from __future__ import annotations

import collections
import concurrent.futures
import contextlib
import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time

from fipymodel.solvers.convergence import SolverDivergedError

__all__ = ["ClusterError", "execute", "run_case", "unguarded_main_script", "probe_scheduler",
           "CONNECT_TIMEOUT_S"]

#: longest wait for a connection to a dask scheduler (seconds)
CONNECT_TIMEOUT_S = 10.0
_POLL_S = 0.2
_PR_SET_PDEATHSIG = 1


class ClusterError(RuntimeError):
    """The dask cluster cannot run the study (address, connection, no workers)."""


def run_case(scene):
    """Solve one case: ``("ok", Dataset)``, ``("failed", message)`` or ``("error", message)``.

    ``failed`` is a solver verdict (deterministic, kept in the store);
    ``error`` is anything else (retried on a rerun).  Runs inside workers.
    """
    from fipymodel.runner import solve
    try:
        return "ok", solve(scene)
    except SolverDivergedError as exc:
        return "failed", str(exc)
    except Exception as exc:  # noqa: BLE001 - a study must survive any one case
        return "error", f"{type(exc).__name__}: {exc}"


def _watch_parent(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(0.5)
    os._exit(1)


def _worker_init(parent_pid: int, pids) -> None:
    """Runs first in every local worker: report its pid, die with the parent."""
    pids.put(os.getpid())
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent_pid:           # the parent died before prctl
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True,
                     name="fipymodel-watch-parent").start()


@contextlib.contextmanager
def _threads_per_process(count: int):
    """Limit BLAS/MKL threads in worker processes started inside the block."""
    names = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")
    saved = {k: os.environ.get(k) for k in names}
    os.environ.update({k: str(count) for k in names})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class _Serial:
    """Solves in this process, one case per :meth:`wait`."""

    capacity = 1

    def __init__(self):
        self._queued = collections.deque()

    def submit(self, case):
        self._queued.append(case)
        return case

    def wait(self, handles, timeout):
        case = self._queued.popleft()
        return [(case, run_case(case.scene))]

    def close(self, abort: bool):
        pass


def unguarded_main_script() -> str | None:
    """The path of the running script if its top level has no
    ``if __name__ == "__main__":`` block (spawned workers re-import it and
    would run its study again), else None (a guarded script, ``python -c``,
    an interactive session, a notebook)."""
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if not path or not path.endswith(".py") or not os.path.isfile(path):
        return None
    import ast
    try:
        with open(path, encoding="utf-8") as fh:
            tree = ast.parse(fh.read())
    except (OSError, SyntaxError, UnicodeDecodeError):
        return None
    for node in tree.body:
        if isinstance(node, ast.If) and "__name__" in ast.unparse(node.test) \
                and "__main__" in ast.unparse(node.test):
            return None
    return path


class _Pool:
    """Spawned local worker processes that die with this one (module docstring)."""

    def __init__(self, workers: int):
        script = unguarded_main_script()
        if script is not None:
            from fipymodel.scenes.parameters import ParameterError
            raise ParameterError(
                f"workers={workers} starts worker processes that import the calling script "
                f"{script!r} again, and its top level has no `if __name__ == \"__main__\":` "
                "block, so every worker would start the study again. Put the study under "
                "such a block (def main(): ... ; if __name__ == \"__main__\": main()), or "
                "use workers=1")
        self.capacity = workers
        self._context = multiprocessing.get_context("spawn")
        self._pids = self._context.SimpleQueue()
        self._env = _threads_per_process(max(1, (os.cpu_count() or 1) // workers))
        self._env.__enter__()
        self._pool = self._new_pool()

    def _new_pool(self):
        return concurrent.futures.ProcessPoolExecutor(
            max_workers=self.capacity, mp_context=self._context, initializer=_worker_init,
            initargs=(os.getpid(), self._pids))

    def submit(self, case):
        try:
            return self._pool.submit(run_case, case.scene)
        except concurrent.futures.process.BrokenProcessPool:
            self._pool.shutdown(wait=False)
            self._pool = self._new_pool()
            return self._pool.submit(run_case, case.scene)

    def wait(self, handles, timeout):
        done, _ = concurrent.futures.wait(handles, timeout=timeout,
                                          return_when=concurrent.futures.FIRST_COMPLETED)
        out = []
        for fut in done:
            try:
                out.append((fut, fut.result()))
            except concurrent.futures.process.BrokenProcessPool:
                out.append((fut, ("error", "a worker process died while this case was being "
                                           "solved (killed, or out of memory?)")))
        return out

    def close(self, abort: bool):
        if abort:
            while not self._pids.empty():
                with contextlib.suppress(OSError):
                    os.kill(self._pids.get(), signal.SIGTERM)
        self._pool.shutdown(wait=not abort, cancel_futures=True)
        self._env.__exit__(None, None, None)


def probe_scheduler(address: str, timeout: float) -> None:
    """Raise :class:`ClusterError` unless a dask scheduler answers at ``address`` within
    ``timeout`` seconds (TCP connect, the dask comm handshake, an ``identity`` call).

    Runs in a thread of its own (with its own event loop), so that it works from
    inside a running loop (a notebook) and can never outlast ``timeout`` by more
    than a second."""
    import asyncio

    from distributed.comm import connect
    from distributed.comm.addressing import parse_address, parse_host_port
    from distributed.security import Security

    try:
        scheme, location = parse_address(address)
        host, port = parse_host_port(location) if scheme == "tcp" else (None, None)
        connection_args = Security().get_connection_args("client")
    except (ValueError, TypeError) as exc:
        raise ClusterError(f"scheduler={address!r} is not a dask scheduler address "
                           f"(expected tcp://HOST:PORT): {exc}") from None
    if scheme == "tcp":
        import socket
        try:
            socket.create_connection((host, port), timeout=timeout).close()
        except OSError as exc:
            raise ClusterError(f"cannot reach the dask scheduler {address} within "
                               f"{timeout:g} s: {exc}") from None

    async def identity():
        comm = await connect(address, timeout=timeout, **connection_args)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    outcome = {}

    def run():
        try:
            outcome["reply"] = asyncio.run(asyncio.wait_for(identity(), timeout))
        except BaseException as exc:  # noqa: BLE001 - reported below
            outcome["error"] = exc

    thread = threading.Thread(target=run, name="fipymodel-probe-scheduler", daemon=True)
    thread.start()
    thread.join(timeout + 1.0)
    reply, error = outcome.get("reply"), outcome.get("error")
    kind = reply.get("type") if isinstance(reply, dict) else None
    if kind is not None and kind not in ("Worker", "Nanny"):
        return                                  # a Scheduler (or a subclass of it)
    if isinstance(error, (ValueError, TypeError)) and scheme != "tcp":   # tcp: parsed above
        raise ClusterError(f"scheduler={address!r} is not a dask scheduler address "
                           f"(expected tcp://HOST:PORT): {error}")
    if kind is not None:
        raise ClusterError(f"{address} is a dask {kind}, not a dask scheduler: give the "
                           "scheduler's address (tcp://HOST:8786 by default)")
    why = (f"no dask handshake within {timeout:g} s" if error is None
           or isinstance(error, (TimeoutError, asyncio.TimeoutError))
           else f"{type(error).__name__}: {error}")
    raise ClusterError(f"{address} {'accepts connections but ' if scheme == 'tcp' else ''}"
                       f"is not a dask scheduler ({why}); is it another service, e.g. the dask "
                       "dashboard (HTTP, port 8787) instead of the scheduler (port 8786)?")


class _Dask:
    """Cases as tasks on a dask.distributed cluster, watched for lost schedulers and workers."""

    capacity = float("inf")

    def __init__(self, scheduler, timeout: float):
        try:
            import distributed
        except ImportError:
            from fipymodel.scenes.parameters import ParameterError
            raise ParameterError("scheduler=... needs dask.distributed: "
                                 "pip install 'fipymodel[dask]'") from None
        self.timeout = timeout
        self._own = not isinstance(scheduler, distributed.Client)
        if self._own:
            self.address = str(scheduler)
            connect = min(CONNECT_TIMEOUT_S, timeout)
            probe_scheduler(self.address, connect)
            try:
                # not the default client: a failed connect would leave dask's global
                # scheduler set to a client that never started (every later to_netcdf fails)
                self.client = distributed.Client(self.address, timeout=connect,
                                                 set_as_default=False)
            except (ValueError, TypeError) as exc:
                raise ClusterError(f"scheduler={self.address!r} is not a dask scheduler address "
                                   f"(expected tcp://HOST:PORT): {exc}") from None
            except (OSError, TimeoutError) as exc:
                raise ClusterError(f"cannot reach the dask scheduler {self.address} within "
                                   f"{connect:g} s: {exc}") from None
        else:
            self.client = scheduler
            self.address = scheduler.scheduler.address
        self._no_worker_since = None
        self._last_check = 0.0

    def submit(self, case):
        return self.client.submit(run_case, case.scene, pure=False)

    def wait(self, handles, timeout):
        time.sleep(timeout)
        done = [fut for fut in handles if fut.done()]
        if not done and time.monotonic() - self._last_check > 1.0:
            self._check_workers()
        out = []
        for fut in done:
            if fut.status == "cancelled":
                raise ClusterError(f"lost the connection to the dask scheduler {self.address} "
                                   f"(client status {self.client.status!r})")
            try:
                out.append((fut, fut.result()))
            except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: this case's error
                out.append((fut, ("error", f"{type(exc).__name__} on the dask cluster "
                                           f"{self.address}: {exc}")))
        return out

    def _check_workers(self):
        """Raise when the scheduler is gone or no worker was connected for ``timeout`` s."""
        try:
            if self.client.status != "running":
                raise OSError(f"client status {self.client.status!r}")
            workers = len(self.client.nthreads(callback_timeout=CONNECT_TIMEOUT_S))
        except (OSError, TimeoutError) as exc:
            raise ClusterError(f"lost the connection to the dask scheduler {self.address}: "
                               f"{exc}") from None
        now = self._last_check = time.monotonic()
        if workers:
            self._no_worker_since = None
        elif self._no_worker_since is None:
            self._no_worker_since = now
        elif now - self._no_worker_since > self.timeout:
            raise ClusterError(f"no dask worker connected to the scheduler {self.address} for "
                               f"{self.timeout:g} s (dask_timeout); start workers "
                               f"(dask worker {self.address}) or raise the timeout")

    def close(self, abort: bool):
        if self._own:
            with contextlib.suppress(Exception):
                self.client.close(timeout=2)


def _backend(workers: int, scheduler, dask_timeout: float, count: int):
    if scheduler is not None:
        return _Dask(scheduler, dask_timeout)
    if workers <= 1 or count <= 1:
        return _Serial()
    return _Pool(min(workers, count))


def execute(cases, store, *, workers: int = 1, scheduler=None, dask_timeout: float = 60.0):
    """Solve the cases; yield ``(case, status, payload)`` as each one ends.

    ``status`` is ``"ok"``, ``"failed"`` or ``"error"`` (see :func:`run_case`) for a
    case solved here, ``"reused"`` (payload None) for one another study finished.
    Each result is saved to ``store`` before it is yielded.
    """
    if not cases:
        return
    backend = _backend(workers, scheduler, dask_timeout, len(cases))
    todo, waiting, in_flight = collections.deque(cases), [], {}
    aborted = True
    try:
        while todo or waiting or in_flight:
            while todo and len(in_flight) < backend.capacity:
                case = todo.popleft()
                lock = store.try_lock(case)
                if lock is None:
                    waiting.append(case)
                elif store.exists(case):       # finished by another study meanwhile
                    lock.release()
                    yield case, "reused", None
                else:
                    in_flight[backend.submit(case)] = (case, lock)
            if in_flight:
                for handle, (status, payload) in backend.wait(list(in_flight), _POLL_S):
                    case, lock = in_flight.pop(handle)
                    try:
                        store.save(case, status, payload)
                    finally:
                        lock.release()
                    yield case, status, payload
            elif waiting:
                time.sleep(_POLL_S)
            still = []
            for case in waiting:
                if store.exists(case):
                    yield case, "reused", None
                elif store.locked(case):
                    still.append(case)
                else:
                    todo.append(case)
            waiting = still
        aborted = False
    finally:
        for _, lock in in_flight.values():
            lock.release()
        backend.close(abort=aborted)
