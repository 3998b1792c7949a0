"""What a run prints: a summary line for each solved balance, progress without a fake total."""

import io

import numpy as np
import pytest

import fipymodel as fm
from fipymodel.output.progress import PLAIN_EVERY, Progress
from fipymodel.output.summary import summary


@pytest.fixture(scope="module")
def micropolar():
    return fm.solve(fm.scene("channel-micropolar", n=10))


def test_the_summary_shows_omega_and_the_whole_commands_time(micropolar):
    text = summary(micropolar, elapsed=12.5)
    omega = np.nanmax(np.abs(micropolar["omega"].values))
    assert f"max |omega| {omega:.6g}" in text
    assert f"12.50 s in all, the solve {micropolar.attrs['wall_time_s']:.2f} s" in text
    assert "outlet      1 wide on the grid" in text      # the channel: 2 L = 1


def test_the_summary_shows_temperature():
    ds = fm.solve(fm.scene("channel-thermal", n=10))
    T = ds["T"].values
    text = summary(ds)
    assert f"max {np.nanmax(T):.6g}" in text and "outlet mean" in text


def test_the_summary_of_a_transient_counts_snapshots_and_steps():
    ds = fm.solve(fm.scene("channel", n=10, transient=True, t_end=0.1, snapshots=(0.05, 0.1)))
    text = summary(ds)
    assert f"snapshots   2 of 2 (t = 0.05, 0.1) in {int(ds.attrs['steps'])} steps" in text


def test_plain_progress_of_a_transient_prints_about_ten_lines():
    out = io.StringIO()                      # not a terminal: no carriage returns
    progress = Progress("demo", 10, t_end=1.0, stream=out)
    for step, t in enumerate(np.linspace(0.001, 1.0, 1000), start=1):
        progress(step, {"t": t, "momentum": 1e-9})
    progress.close()
    lines = out.getvalue().splitlines()
    assert "\r" not in out.getvalue() and 9 <= len(lines) <= 11
    assert lines[-1].startswith("demo n=10: t = 1 of 1 (100 %), step 1000")


def test_plain_progress_of_a_steady_solve_has_no_total():
    out = io.StringIO()
    progress = Progress("demo", 10, stream=out)
    for iteration in range(3 * PLAIN_EVERY):
        progress(iteration, {"momentum": 10.0 ** -iteration})
    lines = out.getvalue().splitlines()
    assert len(lines) == 3 and lines[1].startswith(f"demo n=10: iteration {PLAIN_EVERY},")
    assert " of " not in out.getvalue()


def test_a_terminal_gets_a_bar_in_simulated_time():
    class Terminal(io.StringIO):
        def isatty(self):
            return True
    out = Terminal()
    progress = Progress("demo", 10, t_end=2.0, stream=out)
    progress(1, {"t": 0.5, "momentum": 1e-3})
    assert progress.bar.total == 2.0 and progress.bar.n == pytest.approx(0.5)
    progress.close()
    assert "t = 0.5/2" in out.getvalue()
