"""Hostile and careless study input (the study cases of the hostile-input report): each is
refused before any case is solved, or no longer hangs, or no longer reuses a wrong case.

t18-t22: a [zip] dim that names a field, a coordinate, a study variable, the cell mask, or
is not a netCDF name; t45: an ownerless or dead lock in the store; t50: the store is the
output file; t55/t56: a --scheduler address that is not a dask scheduler; t62: two
different callable laws on one store."""

import json
import logging
import os
import shutil
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import fipymodel as fm
import fipymodel.runner
from fipymodel.cli import main
from fipymodel.scenes.files import study_from_toml
from fipymodel.scenes.parameters import ParameterError
from fipymodel.sweeps import casestore
from fipymodel.sweeps.casestore import CaseStore
from fipymodel.sweeps.sweep import callable_fingerprint, plan_cases

FIXTURES = "/work/shared/findings/fixtures"
CHANNEL = fm.scene("channel", n=10)
STUDY = '[scene]\nbase = "channel"\nn = 10\n\n[sweep]\nlam = [0.1, 0.2]\n'


@pytest.fixture
def no_solving(monkeypatch):
    """Fail the test if any case is solved (studies with workers=1 solve in this process)."""
    solved = []

    def solve(scene, *args, **kwargs):
        solved.append(scene)
        raise AssertionError("a case was solved before the refusal")

    monkeypatch.setattr(fipymodel.runner, "solve", solve)
    return solved


def _fixture(tmp_path, name: str):
    source = os.path.join(FIXTURES, name)
    if os.path.exists(source):
        shutil.copy(source, tmp_path / name)
    return tmp_path / name


ZIP = {"t18": ("zip_dimvar.toml", "J", "a field"),
       "t19": ("zip_dimx.toml", "x", "a grid coordinate"),
       "t20": ("zip_error.toml", "error", "a variable of every study"),
       "t21": ("zip_slash.toml", "a/b", "not a netCDF name"),
       "t22": ("zip_mask.toml", "mask", "the cell mask")}


@pytest.mark.parametrize("case", sorted(ZIP))
def test_t18_to_t22_a_zip_dim_a_study_cannot_hold_is_refused_before_solving(
        case, tmp_path, monkeypatch, capsys, no_solving):
    """These solved every case, then crashed in xarray (t18-t21) or wrote a study whose
    case dimension was the cell mask (t22, ``plot --sel mask=0``)."""
    name, dim, what = ZIP[case]
    monkeypatch.chdir(tmp_path)
    spec = _fixture(tmp_path, name)
    if not spec.exists():                                    # the report's fixture, inline
        spec.write_text(f'[scene]\nbase = "paper"\nn = 10\n[zip]\ndim = "{dim}"\n'
                        'eta0 = [0.01, 0.02]\neta_star = [0.1, 0.2]\n')
    assert main(["study", name, "--out", "x.nc", "--workers", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    first = err.splitlines()[0]
    assert first.startswith(f"fipymodel: error: zip dimension {dim!r}"), err
    assert what in first and "allowed: a netCDF name" in first and "Traceback" not in err
    assert no_solving == [] and sorted(p.name for p in tmp_path.iterdir()) == [name]


@pytest.mark.parametrize("dim, what", [("J", "a field"), ("outlet_x", "outlet-face"),
                                       ("converged", "per-case variable"),
                                       ("eta0", "a zipped parameter"),
                                       ("g", "a scene parameter"), ("2nd", "not a netCDF"),
                                       ("time", "time dimension")])
def test_the_api_checks_zip_dim_up_front(dim, what, no_solving):
    with pytest.raises(ParameterError, match="allowed: a netCDF name") as info:
        fm.sweep(CHANNEL, zipped={"eta0": [1.0, 2.0]}, zip_dim=dim, progress=False)
    assert repr(dim) in str(info.value) and what in str(info.value)
    assert no_solving == []


def test_a_user_parameter_named_like_a_study_variable_is_not_swept(no_solving):
    scene = CHANNEL.replace(user_parameters={"error": 1.0})
    with pytest.raises(ParameterError, match="cannot sweep 'error': it is also a variable"):
        fm.sweep(scene, error=[1.0, 2.0], progress=False)
    assert no_solving == []


def test_a_good_zip_dim_still_works(no_solving):
    dims, coords, cases = plan_cases(CHANNEL, {}, {"eta0": [1.0, 2.0]}, "pair")
    assert list(dims) == ["pair"] and len(cases) == 2


@pytest.mark.parametrize("store", ["x.nc", "x.nc/cases", "."])
def test_t50_a_store_that_is_the_output_file_is_refused_before_solving(
        store, tmp_path, monkeypatch, capsys, no_solving):
    """--store equal to --out (or inside it, or over it) was refused only after solving all
    cases: the store had made the output path a directory."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(STUDY)
    assert main(["study", "s.toml", "--out", "x.nc", "--store", store, "--workers", "1",
                 "--quiet"]) == 2
    first = capsys.readouterr().err.splitlines()[0]
    assert f"--store {store} and --out x.nc are" in first
    assert ("the same path" if store == "x.nc" else "one inside the other") in first
    assert no_solving == [] and sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


# t45: locks ---------------------------------------------------------------------------

def _dead_pid() -> int:
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    return gone.pid


@pytest.mark.parametrize("content", ["", "{not json", "dead-pid"], ids=["empty", "garbage",
                                                                         "dead-pid"])
def test_t45_an_ownerless_or_dead_lock_is_taken_over_at_once(content, tmp_path, monkeypatch,
                                                              capsys, caplog):
    """An empty lock (``: > STORE/KEY.lock``) stalled a study for 600 s without a word."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(STUDY)
    base, axes, zipped, zip_dim = study_from_toml("s.toml")
    store = tmp_path / "store"
    store.mkdir()
    if content == "dead-pid":
        content = json.dumps({"host": socket.gethostname(), "pid": _dead_pid(), "token": "t",
                              "started": time.time()})
    locked = plan_cases(base, axes, zipped, zip_dim)[2][1]
    (store / f"{locked.key}.lock").write_text(content)
    t0 = time.perf_counter()
    with caplog.at_level(logging.WARNING, logger="fipymodel"):
        assert main(["study", "s.toml", "--out", "x.nc", "--store", "store", "--workers", "1",
                     "--quiet"]) == 0
    assert time.perf_counter() - t0 < 20          # not STALE_S (50 s), nor the old 600 s
    assert f"removed the stale lock {locked.key}.lock" in caplog.text
    assert ("names no holder" if "pid" not in content else "no longer running") in caplog.text
    assert "2 cases (0 failed, 0 reused" in capsys.readouterr().out
    assert not list(store.glob("*.lock")) and len(list(store.glob("*.nc"))) == 2


def test_a_lock_of_a_live_process_is_stale_only_when_its_heartbeat_stops(tmp_path, monkeypatch):
    case = plan_cases(CHANNEL, {"lam": [0.1]})[2][0]
    holder = CaseStore(tmp_path)
    monkeypatch.setattr(casestore, "HEARTBEAT_S", 0.05)
    monkeypatch.setattr(casestore, "STALE_S", 0.25)
    with holder:
        lock = holder.try_lock(case)
        assert json.loads(lock.path.read_text())["pid"] == os.getpid()
        other = CaseStore(tmp_path)
        time.sleep(0.6)                               # the heartbeat keeps it fresh
        assert other.locked(case) and other.try_lock(case) is None
        holder._stop.set()                            # the holder hangs: no heartbeat
        time.sleep(0.6)
        assert not other.locked(case)
        taken = other.try_lock(case)
        assert taken is not None
        taken.release()
        lock.release()                                # no longer its lock: left alone
    assert not lock.path.exists()


# t55, t56: a scheduler address that is not a dask scheduler ------------------------------

class _FakeServer:
    """A local TCP server on 127.0.0.1 for at most ``lifetime`` seconds: ``http`` answers
    like an HTTP server (400, close), ``silent`` accepts and never answers."""

    def __init__(self, kind: str, lifetime: float = 15.0):
        self.kind, self.deadline = kind, time.monotonic() + lifetime
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"
        self.accepted = []
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self):
        try:
            while time.monotonic() < self.deadline:
                try:
                    conn, _ = self.sock.accept()
                except socket.timeout:
                    continue
                self.accepted.append(conn)
                if self.kind == "http":
                    conn.settimeout(1.0)
                    try:
                        conn.recv(4096)
                        conn.sendall(b"HTTP/1.0 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
                    except OSError:
                        pass
                    conn.close()
        finally:
            for conn in self.accepted:
                conn.close()
            self.sock.close()

    def stop(self):
        self.deadline = 0
        self.thread.join(timeout=5)


@pytest.mark.parametrize("kind", ["http", "silent"], ids=["t55-http", "t56-silent"])
def test_t55_t56_a_port_that_is_not_a_dask_scheduler_fails_within_the_timeout(
        kind, tmp_path, monkeypatch, capsys, no_solving):
    """An HTTP port waited 119 s (until its server stopped), a silent one for ever: the
    Client's timeout bounds only the TCP connect, not dask's handshake."""
    pytest.importorskip("distributed")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(STUDY)
    server = _FakeServer(kind)
    try:
        t0 = time.perf_counter()
        rc = main(["study", "s.toml", "--out", "x.nc", "--scheduler", server.address,
                   "--dask-timeout", "1", "--quiet"])
        elapsed = time.perf_counter() - t0
    finally:
        server.stop()
    first = capsys.readouterr().err.splitlines()[0]
    assert rc == 2 and elapsed < 6, (rc, elapsed)
    assert first.startswith(f"fipymodel: error: {server.address} accepts connections but is "
                            "not a dask scheduler"), first
    assert server.accepted and no_solving == [] and not (tmp_path / "x.nc").exists()


def test_a_closed_port_is_not_reachable(tmp_path, monkeypatch, capsys, no_solving):
    pytest.importorskip("distributed")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(STUDY)
    with socket.create_server(("127.0.0.1", 0)) as sock:
        port = sock.getsockname()[1]                  # closed when the block ends
    assert main(["study", "s.toml", "--out", "x.nc", "--scheduler", f"tcp://127.0.0.1:{port}",
                 "--dask-timeout", "1", "--quiet"]) == 2
    assert f"cannot reach the dask scheduler tcp://127.0.0.1:{port}" in capsys.readouterr().err
    assert no_solving == []


# t62: callable laws on one store ---------------------------------------------------------

def _scale(k):
    return lambda J: k * (0.5 + 0.5 * np.exp(-0.125 * (J - 1)))


def test_callables_are_keyed_by_their_code_and_values():
    law1 = lambda J: 0.01 + 0.09 * np.exp(-0.125 * (J - 1))              # noqa: E731
    law2 = lambda J: 10 * (0.01 + 0.09 * np.exp(-0.125 * (J - 1)))       # noqa: E731
    same = lambda J: 0.01 + 0.09 * np.exp(-0.125 * (J - 1))              # noqa: E731
    assert callable_fingerprint(law1) != callable_fingerprint(law2)
    assert callable_fingerprint(law1) == callable_fingerprint(same)     # the same code
    # closures: inspect.getsource is the same, the values are not
    assert callable_fingerprint(_scale(1.0)) != callable_fingerprint(_scale(2.0))
    assert callable_fingerprint(_scale(1.0)) == callable_fingerprint(_scale(1.0))
    # defaults, and arrays a law reads
    assert callable_fingerprint(lambda J, a=1.0: a * J) != callable_fingerprint(
        lambda J, a=2.0: a * J)
    table = np.array([1.0, 2.0])
    before = callable_fingerprint(lambda J: np.interp(J, [0, 1], table))
    table[1] = 3.0
    assert callable_fingerprint(lambda J: np.interp(J, [0, 1], table)) != before


def test_t62_a_second_law_on_the_same_store_is_solved_not_reused(tmp_path):
    """A second study with another lambda reused the first lambda's cases (both were
    keyed 'user:<lambda>'): outflow 0.2659 for a law whose outflow is 0.0212."""
    store = tmp_path / "store"
    law1 = _scale(1.0)
    first = fm.sweep(CHANNEL.replace(viscosity=law1), store=store, progress=False, lam=[0.1])
    second = fm.sweep(CHANNEL.replace(viscosity=_scale(10.0)), store=store, progress=False,
                      lam=[0.1])
    assert second.attrs["cases_reused"] == 0 and second.attrs["cases_run"] == 1
    ratio = first["outflow_rate"].item() / second["outflow_rate"].item()
    assert ratio == pytest.approx(10.0, rel=1e-6)           # Poiseuille: flow ~ 1 / eta
    again = fm.sweep(CHANNEL.replace(viscosity=law1), store=store, progress=False, lam=[0.1])
    assert again.attrs["cases_reused"] == 1 and again.attrs["cases_run"] == 0
    assert again["outflow_rate"].item() == first["outflow_rate"].item()


def test_a_callable_that_cannot_be_keyed_is_refused_a_store(tmp_path, no_solving):
    guard = threading.Lock()                                 # cannot be pickled

    def law(J):
        with guard:
            return 1.0 + 0 * J

    with pytest.raises(ParameterError, match="cannot keep these cases: viscosity="):
        fm.sweep(CHANNEL.replace(viscosity=law), store=tmp_path / "store", progress=False,
                 lam=[0.1])
    assert no_solving == [] and not (tmp_path / "store").exists()
