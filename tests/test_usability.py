"""Small things a user trips over: import cost, the __main__ guard of a pooled
study, a reused study's wall time, the API reference."""

import pathlib
import subprocess
import sys
import types

import pytest

import fipymodel as fm
from fipymodel.sweeps.execution import unguarded_main_script

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_sympy_is_imported_only_when_a_law_text_needs_it():
    code = ("import sys, fipymodel as fm; assert 'sympy' not in sys.modules; "
            "fm.Model(fm.scene('paper', viscosity='eta0 * J', n=10)); "
            "print('sympy' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "True"           # and it is there once a text law is compiled


@pytest.mark.parametrize("body, guarded", [
    ("import fipymodel as fm\nfm.sweep(fm.scene('channel'), p0=[0, 1], workers=2)\n", False),
    ("def main():\n    pass\n\nif __name__ == '__main__':\n    main()\n", True),
    ("if '__main__' == __name__:\n    pass\n", True),
])
def test_an_unguarded_script_is_recognised(tmp_path, monkeypatch, body, guarded):
    script = tmp_path / "study.py"
    script.write_text(body)
    monkeypatch.setitem(sys.modules, "__main__", types.SimpleNamespace(__file__=str(script)))
    assert unguarded_main_script() == (None if guarded else str(script))


def test_a_pooled_study_in_an_unguarded_script_explains_the_guard(tmp_path):
    script = tmp_path / "study.py"
    script.write_text("import fipymodel as fm\n"
                      "fm.sweep(fm.scene('channel', n=8), p0=[0.0, 1.0], workers=2, "
                      "progress=False)\n")
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=120, cwd=tmp_path)
    assert done.returncode != 0
    assert 'if __name__ == "__main__":' in done.stderr and "workers=1" in done.stderr
    assert "BrokenProcessPool" not in done.stderr and "bootstrapping" not in done.stderr


def test_a_reused_study_keeps_the_cases_wall_times(tmp_path):
    first = fm.sweep(fm.scene("channel", n=10), p0=[0.0, 1.0], store=tmp_path, progress=False)
    again = fm.sweep(fm.scene("channel", n=10), p0=[0.0, 1.0], store=tmp_path, progress=False)
    assert first.attrs["cases_run"] == 2 and again.attrs["cases_reused"] == 2
    assert again["wall_time_s"].values.tolist() == first["wall_time_s"].values.tolist()
    assert again.attrs["cases_wall_time_s"] == pytest.approx(first.attrs["cases_wall_time_s"])
    assert first.attrs["cases_wall_time_s"] > 0


@pytest.mark.slow
def test_the_api_reference_builds_with_every_module(tmp_path):
    """docs/build_api.py (pdoc, about 10 s): a page per module; fm.solve's page
    lists the Dataset's face variables.  Needs the ``[docs]`` extra."""
    pytest.importorskip("pdoc", reason="the API reference needs pip install -e '.[docs]'")
    done = subprocess.run([sys.executable, str(ROOT / "docs" / "build_api.py"), str(tmp_path)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    pages = {p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*.html")}
    modules = {p.relative_to(ROOT).with_suffix(".html").as_posix()
               for p in (ROOT / "fipymodel").rglob("*.py") if p.name != "__init__.py"}
    assert modules <= pages, sorted(modules - pages)[:5]
    assert "outlet_flux" in (tmp_path / "fipymodel" / "runner.html").read_text()
