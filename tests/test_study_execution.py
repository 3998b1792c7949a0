"""How a study's cases run: local workers that die with the study, dask clusters that fail
with a message, and case locks that let concurrent studies share one store."""

import gc
import json
import logging
import os
import pathlib
import re
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import xarray as xr

import fipymodel as fm
from fipymodel.sweeps import casestore
from fipymodel.sweeps.casestore import CaseStore
from fipymodel.cli import main
from fipymodel.sweeps.execution import ClusterError
from fipymodel.sweeps.sweep import EXECUTION_ATTRS, plan_cases

N = 10
TINY = dict(lam=[0.05, 0.2], max_iterations=[1, 200])      # max_iterations=1 fails


def _computed(ds):
    out = ds.drop_vars([v for v in ds.data_vars if v.startswith(("wall_time", "time_"))])
    out.attrs = {k: v for k, v in ds.attrs.items() if k not in EXECUTION_ATTRS}
    return out


def _study_file(tmp_path, n=N, lam="[0.05, 0.1, 0.15, 0.2]") -> pathlib.Path:
    spec = tmp_path / "spec.toml"
    spec.write_text(f'[scene]\nbase = "paper"\nn = {n}\n\n[sweep]\nlam = {lam}\n'
                    'alpha = [1.0, 1.575]\n')
    return spec


def test_serial_two_workers_and_dask_give_identical_datasets(tmp_path):
    """Same numbers and the same failed cases on every backend; verdicts are not rerun; a
    cluster whose workers are all gone stops the study, naming the scheduler."""
    distributed = pytest.importorskip("distributed")
    base = fm.scene("paper", n=N)
    serial = fm.sweep(base, workers=1, progress=False, **TINY)
    store = tmp_path / "cases"
    pool = fm.sweep(base, workers=2, store=store, progress=False, **TINY)
    assert pool.attrs["workers"] == 2 and pool.attrs["cases_run"] == 4
    assert pool.attrs["failed_cases"] == 2 and len(list(store.glob("*.failed"))) == 2
    again = fm.sweep(base, workers=2, store=store, progress=False, **TINY)
    assert again.attrs["cases_run"] == 0 and again.attrs["failed_cases"] == 2
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        dask = fm.sweep(base, scheduler=address, progress=False, **TINY)
        cluster.scale(0)
        with distributed.Client(address) as client:
            deadline = time.time() + 20
            while client.nthreads() and time.time() < deadline:
                time.sleep(0.1)
        t0 = time.perf_counter()
        with pytest.raises(ClusterError, match="no dask worker connected to the scheduler "
                                               f"{re.escape(address)} for 1 s"):
            fm.sweep(base, scheduler=address, dask_timeout=1, progress=False, lam=[0.3])
        assert time.perf_counter() - t0 < 6
    assert dask.attrs["scheduler"].startswith("tcp://")
    xr.testing.assert_identical(_computed(serial), _computed(pool))
    xr.testing.assert_identical(_computed(serial), _computed(dask))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("address, message", [
    ("notanaddress", "scheduler='notanaddress' is not a dask scheduler address"),
    ("tcp://127.0.0.1:{port}", "cannot reach the dask scheduler tcp://127.0.0.1:{port} within 1 s"),
])
def test_bad_or_unreachable_scheduler_fails_within_seconds(tmp_path, capsys, address, message):
    pytest.importorskip("distributed")
    dask = pytest.importorskip("dask")
    port = _free_port()
    t0 = time.perf_counter()
    gc.disable()            # the failed client must not rely on the garbage collector to tidy up
    try:
        code = main(["study", str(_study_file(tmp_path)), "--out", str(tmp_path / "o.nc"),
                     "--quiet", "--scheduler", address.format(port=port), "--dask-timeout", "1"])
        scheduler_left = dask.config.get("scheduler", None)
    finally:
        gc.enable()
    assert scheduler_left is None           # else every later to_netcdf asks for that client
    assert code == 2 and time.perf_counter() - t0 < 6
    err = capsys.readouterr().err
    assert message.format(port=port) in err and "Traceback" not in err
    fm.sweep(fm.scene("channel", n=6), eta0=[1.0], progress=False, store=tmp_path / "after")


def _children(pid: int) -> list[int]:
    """Worker processes (multiprocessing spawn) whose parent is ``pid`` (Linux /proc)."""
    out = []
    for entry in pathlib.Path("/proc").iterdir():
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            cmdline = (entry / "cmdline").read_bytes()
        except (OSError, ValueError, IndexError):
            continue
        if ppid == pid and b"spawn_main" in cmdline:
            out.append(int(entry.name))
    return out


def _running(pid: int) -> bool:
    try:
        state = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")                       # a zombie is dead, only not reaped


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="finds workers in /proc")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=["SIGKILL", "SIGTERM"])
def test_workers_die_with_a_killed_study(tmp_path, sig):
    store = tmp_path / "o.nc.cases"
    proc = subprocess.Popen([sys.executable, "-m", "fipymodel.cli", "study",
                             str(_study_file(tmp_path)), "--out", str(tmp_path / "o.nc"),
                             "--workers", "2", "--quiet"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 60
        while time.time() < deadline and not list(store.glob("*.nc")):
            time.sleep(0.02)                             # a first case done: workers busy
        workers = _children(proc.pid)
        assert len(workers) == 2, workers
        proc.send_signal(sig)
        proc.wait(timeout=10)
        deadline = time.time() + 5
        while time.time() < deadline and any(map(_running, workers)):
            time.sleep(0.05)
        assert not [w for w in workers if _running(w)], "workers outlived the study"
    finally:
        if proc.poll() is None:
            proc.kill()


@pytest.mark.parametrize("saves", [True, False], ids=["other-study-finishes", "other-gives-up"])
def test_a_case_locked_by_another_study_is_waited_for(tmp_path, saves):
    """A live lock: wait; reuse the other study's result, or solve it if none appears."""
    base = fm.scene("channel", n=8)
    store = tmp_path / "cases"
    locked_case = plan_cases(base, {"eta0": [1.0, 2.0]})[2][1]
    other = CaseStore(store)
    lock = other.try_lock(locked_case)
    solved = fm.solve(locked_case.scene)

    def finish():
        if saves:
            other.save(locked_case, "ok", solved)
        lock.release()

    timer = threading.Timer(1.0, finish)
    timer.start()
    t0 = time.perf_counter()
    ds = fm.sweep(base, eta0=[1.0, 2.0], store=store, workers=1, progress=False)
    timer.join()
    assert time.perf_counter() - t0 > 0.9                 # it did wait for the lock
    assert ds.attrs["cases_run"] == (1 if saves else 2)
    np.testing.assert_array_equal(ds["vy"].sel(eta0=2.0).values, solved["vy"].values)
    assert not list(store.glob("*.lock"))


def test_stale_locks_are_removed_with_a_warning(tmp_path, caplog, monkeypatch):
    """Stale: a holder on this host that is gone, or one elsewhere not refreshed in STALE_S."""
    base = fm.scene("channel", n=8)
    store = tmp_path / "cases"
    store.mkdir()
    cases = plan_cases(base, {"eta0": [1.0, 2.0]})[2]
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    holders = [{"host": socket.gethostname(), "pid": gone.pid, "token": "a", "started": 0},
               {"host": "another-host", "pid": 1, "token": "b", "started": 0}]
    for case, holder in zip(cases, holders):
        (store / f"{case.key}.lock").write_text(json.dumps(holder))
    monkeypatch.setattr(casestore, "STALE_S", 0.5)       # the other host's lock ages out
    with caplog.at_level(logging.WARNING, logger="fipymodel"):
        ds = fm.sweep(base, eta0=[1.0, 2.0], store=store, workers=1, progress=False)
    assert ds.attrs["cases_run"] == 2
    assert f"of pid {gone.pid} on {socket.gethostname()}" in caplog.text
    assert "of pid 1 on another-host" in caplog.text
    assert not list(store.glob("*.lock"))


@pytest.mark.slow
def test_two_concurrent_studies_on_one_store_solve_each_case_once(tmp_path):
    """Two CLI studies started together share the cases: each case is solved once."""
    spec = _study_file(tmp_path, n=20)
    store = tmp_path / "shared"
    procs = [subprocess.Popen([sys.executable, "-m", "fipymodel.cli", "study", str(spec),
                               "--out", str(tmp_path / f"{name}.nc"), "--store", str(store),
                               "--workers", "1", "--quiet"], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for name in ("a", "b")]
    for proc in procs:
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
    a, b = (xr.load_dataset(tmp_path / f"{name}.nc") for name in ("a", "b"))
    assert a.attrs["cases_run"] + b.attrs["cases_run"] == 8
    assert min(a.attrs["cases_run"], b.attrs["cases_run"]) >= 1, "the studies did not overlap"
    xr.testing.assert_identical(_computed(a), _computed(b))


@pytest.mark.slow
def test_a_lost_scheduler_stops_the_study_with_a_message(tmp_path):
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                       dashboard_address=None)
    address, store, outcome = cluster.scheduler_address, tmp_path / "cases", {}

    def run():
        try:
            fm.sweep(fm.scene("paper", n=20), lam=list(np.linspace(0.05, 0.2, 8)),
                     scheduler=address, store=store, progress=False)
        except Exception as exc:  # noqa: BLE001 - the test inspects it
            outcome["error"] = exc

    thread = threading.Thread(target=run)
    thread.start()
    deadline = time.time() + 120
    while time.time() < deadline and not list(store.glob("*.nc")):
        time.sleep(0.05)
    cluster.close()
    thread.join(timeout=60)
    assert not thread.is_alive()
    err = outcome.get("error")
    assert isinstance(err, ClusterError), err
    assert address in str(err) and "rerun to resume" in str(err)
    assert not list(store.glob("*.lock")) and os.listdir(store)
