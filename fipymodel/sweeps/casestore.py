"""The case store of a study: one file per finished case, checked on reading, locked while solved.

A directory holds ``KEY.nc`` for a solved case and ``KEY.failed`` for a solver
verdict (``KEY`` is a hash of the case's scene).  Files are written atomically
(:mod:`fipymodel.output.storage`) and carry a SHA-256 checksum of the case key, the
arrays and the attributes; a file that cannot be read or fails its checksum
(truncated, edited by hand, written by an older version) is moved aside to
``KEY.nc.damaged`` with a warning, and the case is solved again.

``KEY.lock`` marks a case being solved, so that concurrent studies on one
store never solve the same case twice.  A lock names its holder (host, pid,
a token) and is created complete (a hard link of a written file, or one
write where the file system has no hard links); the holder refreshes its
time stamp (the heartbeat) every ``HEARTBEAT_S`` seconds while it works.  A
lock is stale, and taken over at once with a warning, when it names no
holder (an empty or unreadable file, e.g. left by a crash or copied) or when
its holder ran on this host and is gone; any other lock is stale when its
heartbeat stopped for ``STALE_S`` seconds, five heartbeat periods (a holder
on another host that died, a hung one, a reused pid).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import pathlib
import secrets
import socket
import threading
import time

import numpy as np
import xarray as xr

from fipymodel.output.storage import OutputError, write_netcdf, write_text

__all__ = ["CaseStore", "CaseLock", "case_checksum", "CHECKSUM_ATTR"]

log = logging.getLogger("fipymodel")

CHECKSUM_ATTR = "fipymodel_case_checksum"
FAILED_HEADER = "fipymodel-case-failed"
#: seconds between two refreshes of a held lock's time stamp
HEARTBEAT_S = 10.0
#: a lock of another host not refreshed this long is stale (five heartbeat periods)
STALE_S = 5 * HEARTBEAT_S


def _plain(value):
    """A JSON-able form that survives netCDF: a one-element array attribute comes
    back as a scalar, so every value is flattened to a list."""
    return np.atleast_1d(np.asarray(value)).ravel().tolist()


def case_checksum(key: str, ds: xr.Dataset) -> str:
    """SHA-256 of the case key, every variable (name, dims, dtype, values, attrs) and the
    Dataset's attributes (except the checksum itself); equal before and after a netCDF trip."""
    h = hashlib.sha256(key.encode())

    def feed(obj):
        h.update(json.dumps(obj, sort_keys=True, default=str).encode())

    feed({k: _plain(v) for k, v in ds.attrs.items() if k != CHECKSUM_ATTR})
    for name in sorted(ds.variables):
        var = ds.variables[name]
        values = np.ascontiguousarray(var.values)
        feed([name, list(var.dims), str(values.dtype), list(values.shape),
              {k: _plain(v) for k, v in var.attrs.items()}])
        h.update(values.tobytes() if values.dtype != object else json.dumps(values.tolist()).encode())
    return "sha256:" + h.hexdigest()


def _message_checksum(key: str, message: str) -> str:
    return "sha256:" + hashlib.sha256(f"{key}\n{message}".encode()).hexdigest()


class DamagedCaseFile(Exception):
    """A store file that cannot be read or fails its checksum."""


class CaseLock:
    """A held ``KEY.lock``; :meth:`release` removes it if it is still this holder's."""

    def __init__(self, store: "CaseStore", path: pathlib.Path, token: str):
        self.store, self.path, self.token = store, path, token

    def release(self) -> None:
        self.store._held.pop(self.path, None)
        holder = _read_lock(self.path)
        if holder is not None and holder.get("token") == self.token:
            self.path.unlink(missing_ok=True)


def _read_lock(path: pathlib.Path) -> dict | None:
    """The holder a lock names, {} if it names none (empty, unreadable), None if it is gone."""
    try:
        holder = json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except (OSError, ValueError):
        return {}
    return holder if isinstance(holder, dict) else {}


def _alive(pid) -> bool:
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError, ValueError, TypeError):
        return True
    return True


class CaseStore:
    """A directory of finished cases (see the module docstring); use it as a context manager
    so that the lock heartbeat stops and every lock it holds is released."""

    def __init__(self, directory):
        self.dir = pathlib.Path(directory)
        if self.dir.exists() and not self.dir.is_dir():
            raise OutputError(f"the case store {str(self.dir)!r} is a file; give a directory")
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot create the case store {str(self.dir)!r}: "
                              f"{exc.strerror or exc}") from None
        self.host = socket.gethostname()
        self._held: dict[pathlib.Path, str] = {}
        self._stop = threading.Event()
        self._heartbeat = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        """Release every lock still held and stop the heartbeat."""
        self._stop.set()
        for path, token in list(self._held.items()):
            CaseLock(self, path, token).release()

    def _file(self, case, suffix: str) -> pathlib.Path:
        return self.dir / f"{case.key}{suffix}"

    # results -----------------------------------------------------------------------------
    def exists(self, case) -> bool:
        """Whether a result file (not yet checked) is present."""
        return self._file(case, ".nc").exists() or self._file(case, ".failed").exists()

    def save(self, case, status: str, payload) -> None:
        """Keep a solved case (``"ok"``, a Dataset) or a solver verdict (``"failed"``, a message)."""
        key = case.key
        if status == "ok":
            ds = payload.copy()
            ds.attrs[CHECKSUM_ATTR] = case_checksum(key, ds)
            write_netcdf(ds, self._file(case, ".nc"),     # read back: the check must pass
                         check=lambda tmp: self._read_dataset(key, tmp))
        elif status == "failed":
            header = f"{FAILED_HEADER} {_message_checksum(key, payload)}\n"
            write_text(header + payload, self._file(case, ".failed"))

    def load(self, case):
        """``(Dataset, "")``, ``(None, message)`` of a failed case, or None if the case is
        missing or its file was damaged (moved aside with a warning)."""
        for suffix, read in ((".failed", self._read_failed), (".nc", self._read_dataset)):
            path = self._file(case, suffix)
            if not path.exists():
                continue
            try:
                return read(case.key, path)
            except DamagedCaseFile as exc:
                aside = path.with_name(path.name + ".damaged")
                os.replace(path, aside)
                log.warning("case store file %s %s; moved to %s, solving the case again",
                            path, exc, aside.name)
        return None

    @staticmethod
    def _read_dataset(key: str, path: pathlib.Path):
        try:
            ds = xr.load_dataset(path)
        except Exception as exc:  # noqa: BLE001 - any unreadable file is damaged
            raise DamagedCaseFile(f"cannot be read ({type(exc).__name__}: {exc})") from None
        stored = ds.attrs.pop(CHECKSUM_ATTR, None)
        if stored is None:
            raise DamagedCaseFile("has no checksum (written by hand or by an older fipymodel)")
        if stored != case_checksum(key, ds):
            raise DamagedCaseFile("does not match its checksum (truncated or edited)")
        return ds, ""

    @staticmethod
    def _read_failed(key: str, path: pathlib.Path):
        try:
            header, message = path.read_text().split("\n", 1)
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise DamagedCaseFile(f"cannot be read ({type(exc).__name__})") from None
        if header != f"{FAILED_HEADER} {_message_checksum(key, message)}":
            raise DamagedCaseFile("does not match its checksum (truncated or edited)")
        return None, message

    # locks -------------------------------------------------------------------------------
    def try_lock(self, case) -> CaseLock | None:
        """Take ``KEY.lock`` (breaking a stale one), or None if another live study holds it."""
        path = self._file(case, ".lock")
        for _ in range(3):
            token = secrets.token_hex(8)
            if self._create(path, {"host": self.host, "pid": os.getpid(), "token": token,
                                   "started": time.time()}):
                self._held[path] = token
                self._start_heartbeat()
                return CaseLock(self, path, token)
            holder = _read_lock(path)
            if holder is None:
                continue                                  # released meanwhile: try again
            why = self._why_stale(path, holder)
            if why is None:
                return None
            self._break(path, holder, why)
        return None

    def locked(self, case) -> bool:
        """Whether another live study holds the case's lock."""
        path = self._file(case, ".lock")
        holder = _read_lock(path)
        return holder is not None and not self._stale(path, holder)

    def _create(self, path: pathlib.Path, content: dict) -> bool:
        """Create the lock atomically and complete (hard link of a written file)."""
        tmp = path.with_name(f".{path.name}.{content['token']}")
        tmp.write_text(json.dumps(content))
        try:
            os.link(tmp, path)
            return True
        except FileExistsError:
            return False
        except OSError:                                   # no hard links on this file system
            try:
                fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                return False
            with os.fdopen(fd, "wb") as fh:      # one write: an empty lock is stale
                fh.write(json.dumps(content).encode())
            return True
        finally:
            tmp.unlink(missing_ok=True)

    def _stale(self, path: pathlib.Path, holder: dict) -> bool:
        return self._why_stale(path, holder) is not None

    def _why_stale(self, path: pathlib.Path, holder: dict) -> str | None:
        """Why the lock ``holder`` read from ``path`` is stale, or None if it is held."""
        if not isinstance(holder, dict) or not holder.get("host") or "pid" not in holder:
            return "it names no holder (an empty or unreadable lock, e.g. left by a crash)"
        if holder["host"] == self.host and not _alive(holder["pid"]):
            return "that process is no longer running"
        try:
            age = time.time() - path.stat().st_mtime
        except FileNotFoundError:
            return None
        if age > STALE_S:
            return f"not refreshed for {age:.0f} s (its heartbeat is every {HEARTBEAT_S:g} s)"
        return None

    def _break(self, path: pathlib.Path, holder: dict, why: str) -> None:
        """Remove a stale lock; if another study took the lock meanwhile, put its lock back."""
        aside = path.with_name(f".{path.name}.stale-{secrets.token_hex(4)}")
        try:
            os.rename(path, aside)
        except FileNotFoundError:
            return
        if _read_lock(aside) == holder:
            if holder:
                log.warning("removed the stale lock %s of pid %s on %s (%s); solving the case "
                            "here", path.name, holder.get("pid"), holder.get("host"), why)
            else:
                log.warning("removed the stale lock %s: %s; solving the case here",
                            path.name, why)
        else:
            try:
                os.link(aside, path)
            except OSError:
                pass
        aside.unlink(missing_ok=True)

    def _start_heartbeat(self) -> None:
        if self._heartbeat is None:
            self._heartbeat = threading.Thread(target=self._beat, name="fipymodel-lock-heartbeat",
                                               daemon=True)
            self._heartbeat.start()

    def _beat(self) -> None:
        while not self._stop.wait(HEARTBEAT_S):
            for path in list(self._held):
                try:
                    os.utime(path)
                except OSError:
                    pass
