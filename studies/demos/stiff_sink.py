# %% [markdown]
# # A stiff sink: why the grinding term is implicit
#
# Under a pressure p > 0 the grains are ground at the rate alpha p
# (docs/model.md section 2; compression-only law):
#
#     dJ/dt = -alpha p (J - 1).
#
# Frozen in one cell, this is a linear ODE with the exact solution
# J = 1 + (J0 - 1) exp(-alpha p t).  One time step multiplies J - 1 by
#
#     explicit Euler:  1 - alpha p dt      (|.| <= 1 only if dt <= 2 / (alpha p))
#     implicit Euler:  1 / (1 + alpha p dt)   (in (0, 1) for every dt).
#
# With a large grinding rate (alpha = 1e4 below, p about 0.3 in the funnel)
# the explicit limit is dt < 7e-4, far below the time scale of the flow.
# fipymodel treats the sink implicitly (`ImplicitSourceTerm`), so the time
# step is chosen for the flow, not for the grinding.
#
# Run it as a script, `python studies/demos/stiff_sink.py [--quick]`, or as a
# notebook (README, "Teaching demos").

# %%
import matplotlib.pyplot as plt
import numpy as np

import fipymodel as fm
from fipymodel import plotting
from lesson import Lesson

lesson = Lesson("stiff_sink")

# %% [markdown]
# ## The 0-D model: explicit vs implicit Euler

# %%
alpha, p, J0 = 1.0e4, 0.3, 20.0
rate = alpha * p
limit = 2.0 / rate


def euler(dt, steps, implicit):
    """J after each of ``steps`` Euler steps from J0."""
    factor = 1.0 / (1.0 + rate * dt) if implicit else 1.0 - rate * dt
    return 1.0 + (J0 - 1.0) * factor ** np.arange(steps + 1)


def blows_up(dt, steps=200):
    """Explicit Euler: |J - 1| ends larger than it started."""
    return bool(abs(euler(dt, steps, implicit=False)[-1] - 1.0) > (J0 - 1.0))


scan = limit * np.linspace(0.5, 1.5, 201)
observed = float(scan[np.argmax([blows_up(dt) for dt in scan])])
samples = {f: blows_up(f * limit) for f in (0.5, 0.9, 1.1, 2.0)}
implicit_runs = [euler(f * limit, 200, implicit=True) for f in (0.5, 1.1, 2.0, 100.0)]
implicit_bounded = all(bool(np.all((J >= 1) & (J <= J0))) for J in implicit_runs)
print(f"alpha p = {rate:g}: explicit stability limit dt < 2/(alpha p) = {limit:.4g}; "
      f"first blow-up in the scan at dt = {observed:.4g} ({observed / limit:.3f} x the limit)")
print("explicit Euler blows up at dt / limit =",
      ", ".join(f"{f:g}: {'yes' if b else 'no'}" for f, b in samples.items()),
      f"; implicit Euler stays in [1, J0] for dt up to 100 x the limit: {implicit_bounded}")

# %% [markdown]
# Between dt = 1/(alpha p) and the limit 2/(alpha p) explicit Euler is stable
# but oscillates (J - 1 changes sign every step, J < 1: grains smaller than
# the floor); above the limit the oscillation grows without bound.  Implicit
# Euler decays monotonically for every dt: too slowly for a large dt, but never
# outside [1, J0].

# %% [markdown]
# ## The same sink in the full model
#
# The start-up of the crusher (scene `paper-startup`: the empty crusher,
# v = 0 and J = 0, filling from the inlet with J = J0) with alpha = 1e4 and a
# fixed time step dt = 0.01, 15x the explicit limit of the sink.  Each implicit
# step is a Newton solve of flow and J together.  J starts below the floor
# (J = 0), so the bounds to check are 0 <= J <= J0: no cell may overshoot.

# %%
n, t_end = (10, 0.05) if lesson.quick else (20, 0.1)
snapshots = tuple(round(t_end * k / 5, 10) for k in range(1, 6))    # multiples of dt
scene = fm.scene("paper-startup", n=n, alpha=alpha, dt=0.01, adaptive_dt=False, t_end=t_end,
                 snapshots=snapshots)
ds = fm.solve(scene)
J = ds["J"].values[:, ds["mask"].values == 1]
p_max = float(np.nanmax(ds["p"].values))
run_limit = 2.0 / (alpha * p_max)
print(f"transient n = {n}: {ds.attrs['steps']} implicit steps of dt = {scene.dt} "
      f"(explicit limit at max p = {p_max:.3f}: {run_limit:.3g}, amplification of an explicit "
      f"step |1 - alpha p dt| = {abs(1 - alpha * p_max * scene.dt):.0f}); "
      f"J in [{J.min():.4g}, {J.max():.4g}], wall time {ds.attrs['wall_time_s']:.1f} s")
bounded = bool(J.min() >= 0.0 and J.max() <= scene.J0)
lesson.result({f"explicit_blows_up_at_{f:g}_limit": b for f, b in samples.items()},
              explicit_limit_dt=limit, observed_blowup_dt=observed,
              implicit_ode_bounded=implicit_bounded, transient_dt_over_limit=scene.dt / run_limit,
              transient_min_J=J.min(), transient_max_J=J.max(), transient_bounded=bounded)

# %% [markdown]
# ## Figure

# %%
fig, (ax_ode, ax_factor, ax_range, ax_map) = plt.subplots(1, 4, figsize=(21, 4.6))
steps = 12
t_fine = np.linspace(0, steps * 1.1 * limit, 200)
ax_ode.plot(t_fine, 1 + (J0 - 1) * np.exp(-rate * t_fine), "k-", label="exact")
for f, style in ((0.5, "o-"), (0.9, "s-"), (1.1, "^-")):
    dt = f * limit
    ax_ode.plot(dt * np.arange(steps + 1), euler(dt, steps, False), style, markersize=3,
                label=f"explicit, dt = {f:g} x limit")
dt = 1.1 * limit
ax_ode.plot(dt * np.arange(steps + 1), euler(dt, steps, True), "D--", markersize=3,
            label="implicit, dt = 1.1 x limit")
ax_ode.set_yscale("symlog", linthresh=1.0)
ax_ode.axhspan(1, J0, color="0.9", zorder=0, label="1 <= J <= J0")
ax_ode.set(xlabel="t", ylabel="J", title=f"dJ/dt = -alpha p (J - 1), alpha p = {rate:g}")
ax_ode.legend(fontsize=8)

ratios = np.geomspace(0.05, 100, 300)
ax_factor.loglog(ratios, np.abs(1 - 2 * ratios), label="explicit |1 - alpha p dt|")
ax_factor.loglog(ratios, 1 / (1 + 2 * ratios), label="implicit 1 / (1 + alpha p dt)")
ax_factor.axhline(1, color="k", linestyle=":")
ax_factor.axvline(1, color="C3", linestyle=":", label="dt = 2 / (alpha p)")
ax_factor.set(xlabel="dt / (2 / (alpha p))", ylabel="|amplification of J - 1 per step|",
              title="one step of the sink")
ax_factor.legend(fontsize=8)

inside = ds["mask"] == 1
ax_range.plot(ds["time"], ds["J"].where(inside).min(("y", "x")), "o-", label="min J")
ax_range.plot(ds["time"], ds["J"].where(inside).max(("y", "x")), "s-", label="max J")
ax_range.axhline(scene.J0, color="k", linestyle=":", label="J0")
ax_range.axhline(0.0, color="k", linestyle="--", label="initial J = 0")
ax_range.set_yscale("symlog", linthresh=1.0)
ax_range.set(xlabel="t", ylabel="J", title=f"start-up, alpha = {alpha:g}, implicit steps")
ax_range.legend(fontsize=8)

plotting.field_map(ds, "J", ax=ax_map,
                   title=f"J at t = {float(ds['time'][-1]):.3g}, dt = {scene.dt} "
                         f"({scene.dt / run_limit:.0f} x explicit limit)")
fig.tight_layout()
lesson.save(fig)
