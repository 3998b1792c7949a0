"""The teaching demos in studies/demos run as notebooks in quick mode and print what they claim.

Each demo is executed as a Jupyter notebook (jupytext reads the percent script,
nbclient runs it in the ``python3`` kernel, which jupyter_client starts with
this interpreter) with ``FIPYMODEL_DEMO_QUICK=1``: a kernel's command line is
not the demo's.  The numbers ``lesson.result`` printed as ``RESULT name=value``
must match the JSON it wrote beside the figure; the bounds below are set from
the values measured at the quick grids (stated per test) with a margin.
"""

import json
import pathlib
import runpy
import sys

import jupytext
import nbclient
import pytest

DEMOS = pathlib.Path(__file__).resolve().parents[1] / "studies" / "demos"
DEMO_FILES = sorted(p for p in DEMOS.glob("*.py") if p.stem != "lesson")


@pytest.fixture
def lesson_module(monkeypatch):
    monkeypatch.syspath_prepend(str(DEMOS))
    import lesson
    return lesson


def printed_results(notebook) -> dict:
    """The ``RESULT name=value ...`` lines of the notebook's printed output, by name."""
    results = {}
    for cell in notebook.cells:
        for output in cell.get("outputs", []):
            for line in output.get("text", "").splitlines() if output.get("name") == "stdout" else []:
                if line.startswith("RESULT "):
                    results.update((k, float(v)) for k, v in
                                   (item.split("=") for item in line.split()[1:]))
    return results


def run_demo(name, out_dir, monkeypatch) -> dict:
    """Execute ``name`` as a notebook in quick mode; its results by name (asserts the
    PNG, and that the JSON beside it holds what the RESULT lines printed).

    The JSON and the RESULT lines are written by the same ``lesson.result`` call, so
    their agreement is a consistency check of the file format (both written, the
    printing's 6 digits), not a check of the numbers: each demo's test below holds
    its numbers to bounds from the physics or the method (errors, orders, limits)."""
    monkeypatch.setenv("FIPYMODEL_DEMO_QUICK", "1")
    monkeypatch.setenv("FIPYMODEL_DEMO_OUT_DIR", str(out_dir))
    monkeypatch.setenv("MPLBACKEND", "Agg")    # no inline PNGs: 1 s per demo; lesson.save writes one
    notebook = jupytext.read(DEMOS / f"{name}.py")
    nbclient.NotebookClient(notebook, kernel_name="python3", timeout=120,
                            resources={"metadata": {"path": str(DEMOS)}}).execute()
    assert (out_dir / f"{name}.png").is_file()
    record = json.loads((out_dir / f"{name}.json").read_text())
    assert record["demo"] == name and record["mode"] == "quick"
    results, printed = record["results"], printed_results(notebook)
    assert printed.keys() == results.keys()
    for key, value in results.items():        # printed with 6 significant digits
        assert printed[key] == pytest.approx(value, rel=1e-5, abs=1e-300), key
    return results


def test_demos_are_lessons():
    """Percent scripts whose harness is the Lesson helper, named after the file."""
    assert len(DEMO_FILES) == 6
    for path in DEMO_FILES:
        text = path.read_text()
        assert text.startswith("# %% [markdown]"), path.name
        assert "\n# %%\n" in text and f'Lesson("{path.stem}")' in text, path.name
        assert "lesson.result(" in text and "lesson.save(fig)" in text, path.name
        assert "argparse" not in text and "sys.argv" not in text, path.name


def test_lesson_modes_and_output_folder(lesson_module, tmp_path, monkeypatch):
    """Quick from the environment or from --quick; the default folder is found from
    the demos' own path, not the current folder; --out-dir beats the environment."""
    monkeypatch.chdir(tmp_path)
    Lesson = lesson_module.Lesson
    plain = Lesson("demo", argv=[], environ={})
    assert not plain.quick and plain.out_dir == DEMOS.parent / "output" / "demos"
    assert Lesson("demo", argv=["--quick"], environ={}).quick
    env = {"FIPYMODEL_DEMO_QUICK": "1", "FIPYMODEL_DEMO_OUT_DIR": str(tmp_path / "env")}
    assert Lesson("demo", argv=[], environ=env).quick
    assert Lesson("demo", argv=[], environ=env).out_dir == tmp_path / "env"
    assert Lesson("demo", argv=["--out-dir", "cli"], environ=env).out_dir == pathlib.Path("cli")
    assert not Lesson("demo", argv=[], environ={"FIPYMODEL_DEMO_QUICK": "0"}).quick
    with pytest.raises(ValueError, match=r"FIPYMODEL_DEMO_QUICK='maybe'.*allowed values"):
        Lesson("demo", argv=[], environ={"FIPYMODEL_DEMO_QUICK": "maybe"})


def test_lesson_result_prints_and_writes_json(lesson_module, tmp_path, capsys):
    lesson = lesson_module.Lesson("demo", argv=["--out-dir", str(tmp_path)], environ={})
    lesson.result({"ratio_at_0.5": 0.25}, error=1.23456789e-3, bounded=True, sweeps=154)
    lesson.result(order=1.83)
    lines = capsys.readouterr().out.splitlines()
    assert lines == ["RESULT ratio_at_0.5=0.25 error=0.00123457 bounded=1 sweeps=154",
                     "RESULT order=1.83"]
    record = json.loads((tmp_path / "demo.json").read_text())
    assert record == {"demo": "demo", "mode": "full", "results": {
        "ratio_at_0.5": 0.25, "error": 1.23456789e-3, "bounded": 1, "sweeps": 154, "order": 1.83}}
    with pytest.raises(TypeError, match="result name='x'"):
        lesson.result(name="x")


def test_demo_reads_its_command_line_as_a_script(monkeypatch, capsys):
    """Run as a script (its folder on sys.path, its own argv), a demo parses --quick
    and --out-dir; ``--help`` stops before any solve."""
    path = DEMOS / "channel_simple.py"
    monkeypatch.syspath_prepend(str(DEMOS))
    monkeypatch.setattr(sys, "argv", [str(path), "--help"])
    with pytest.raises(SystemExit) as stop:
        runpy.run_path(str(path), run_name="__main__")
    assert stop.value.code == 0
    assert "--quick" in capsys.readouterr().out


def test_channel_simple(tmp_path, monkeypatch):
    r = run_demo("channel_simple", tmp_path, monkeypatch)
    # measured at n = 16: 0.53 % (0.084 % at n = 40), p = p0 y to 6e-8, 154 sweeps
    assert r["poiseuille_rel_error"] < 0.02
    assert r["pressure_max_error"] < 1e-6
    assert r["simple_sweeps"] > 50                  # plain SIMPLE: many sweeps, not Newton's few


def test_funnel_pressure(tmp_path, monkeypatch):
    r = run_demo("funnel_pressure", tmp_path, monkeypatch)
    L0s = (0.1, 0.2, 0.3, 0.4, 0.5)
    mean = [r[f"mean_p_L0_{L0:g}"] for L0 in L0s]
    top = [r[f"max_p_L0_{L0:g}"] for L0 in L0s]
    # measured at n = 20: mean p 0.328, 0.282, 0.173, 0.077, 1e-15;
    # max p 0.877, 0.874, 0.794, 0.488, 3e-15.  Max p is decreasing here, but
    # only by 0.3 % from L0 = 0.1 to 0.2, and at n = 40 it is not (0.974 < 0.982,
    # a corner value): assert the strict decrease on the mean, and on max p
    # from L0 = 0.2 on.
    assert all(a > b for a, b in zip(mean, mean[1:]))
    assert all(a > b for a, b in zip(top[1:], top[2:]))
    assert top[0] > 0.9 * top[1]
    assert abs(top[-1]) < 1e-10 and abs(mean[-1]) < 1e-10            # the channel: p = 0


def test_grinding_streamline(tmp_path, monkeypatch):
    r = run_demo("grinding_streamline", tmp_path, monkeypatch)
    # measured at n = 20: upwind 10.3 %, TVD 1.31 %; orders 0.82 and 1.83 over n = 10, 20
    assert r["tvd_error"] < r["upwind_error"]
    assert r["tvd_error"] < 0.3 * r["upwind_error"]
    assert r["tvd_error"] < 0.02 and r["upwind_error"] < 0.15
    assert r["tvd_order"] > 1.5 and r["upwind_order"] > 0.6


def test_stiff_sink(tmp_path, monkeypatch):
    r = run_demo("stiff_sink", tmp_path, monkeypatch)
    # measured: limit 2/(alpha p) = 6.667e-4, first blow-up in the scan at 6.70e-4
    # (1.005 x); the transient at n = 10 with dt = 15 x the limit keeps J in
    # [0.575, 1.02] (J starts at 0 in the empty crusher)
    limit = r["explicit_limit_dt"]
    assert limit == pytest.approx(2 / (1e4 * 0.3), rel=1e-5)
    assert limit < r["observed_blowup_dt"] <= 1.01 * limit
    assert r["explicit_blows_up_at_0.5_limit"] == 0 and r["explicit_blows_up_at_0.9_limit"] == 0
    assert r["explicit_blows_up_at_1.1_limit"] == 1 and r["explicit_blows_up_at_2_limit"] == 1
    assert r["implicit_ode_bounded"] == 1
    assert r["transient_dt_over_limit"] > 10
    assert r["transient_bounded"] == 1
    assert 0 <= r["transient_min_J"] and r["transient_max_J"] <= 20


def test_lid_driven_cavity(tmp_path, monkeypatch):
    r = run_demo("lid_driven_cavity", tmp_path, monkeypatch)
    # measured at n = 32: max |u - u_Ghia| = 0.0232 (0.0111 at n = 64), min u = -0.1877
    assert r["cavity_max_deviation"] < 0.035
    assert -0.23 < r["cavity_min_u"] < -0.17


def test_viscosity_laws(tmp_path, monkeypatch):
    """Power law against the paper's exponential law (measured at n = 20: outflow 0.350
    against 0.261, outlet J 8.62 against 6.79): the thinner law flows more and grinds less."""
    r = run_demo("viscosity_laws", tmp_path, monkeypatch)
    assert r["outflow_power"] > 1.2 * r["outflow_exponential"]
    assert r["outlet_J_power"] > r["outlet_J_exponential"] + 1.0
