# %% [markdown]
# # Channel flow with SIMPLE: residuals and Hagen-Poiseuille
#
# A straight channel (scene `channel`: half-width L = 0.5, constant viscosity
# eta0 = 1, Stokes, driven by gravity g) has an exact steady solution, plane
# Hagen-Poiseuille flow
#
#     vy(x) = -(q + g) (L^2 - x^2) / (2 eta),   q = dp/dy = p0 / H,
#
# `fipymodel.verification.exact.poiseuille_vy`.  We solve it with the segregated SIMPLE
# solver (`solver="simple"`; the other choices are `"simplec"` and the default
# `"coupled"` Newton solver), record its residual after every sweep, and compare
# the velocity across the channel at y = 0.5 with the formula.
#
# Run it as a script, `python studies/demos/channel_simple.py [--quick]`, or
# as a notebook (README, "Teaching demos").  `lesson` (studies/demos/lesson.py)
# holds the mode, where the figure goes and the numbers the tests check.

# %%
import matplotlib.pyplot as plt
import numpy as np

import fipymodel as fm
from fipymodel import plotting
from fipymodel.verification.exact import poiseuille_vy
from lesson import Lesson

lesson = Lesson("channel_simple")
n = 16 if lesson.quick else 40
n_study = (8, 16) if lesson.quick else (10, 20, 40)

# %% [markdown]
# ## Recording the residual history
#
# `fm.solve` returns only the final residuals.  The steady solver behind it,
# `fm.solve_steady(model, progress=...)`, calls `progress(iteration, residuals)`
# after every check of the convergence monitor, so a small callback records
# the whole history.  A push at the inlet (p0 = 1) gives the pressure
# correction something to do: the exact pressure is p = p0 y.  Plain SIMPLE
# needs many sweeps: the default scene limit of 200 iterations is raised.

# %%
p0 = 1.0
scene = fm.scene("channel", n=n, p0=p0, solver="simple", max_iterations=20000)


def solve_with_history(scene):
    """Steady state, info and the residuals of every SIMPLE sweep."""
    history = []
    model = fm.Model(scene)
    state, info = fm.solve_steady(model, progress=lambda it, res: history.append(dict(res)))
    return model, state, info, history


model, state, info, history = solve_with_history(scene)
ds = fm.state_dataset(model, state, info)
print(f"SIMPLE, n = {n}: {info.reason} after {info.iterations} sweeps, "
      f"{info.wall_time:.2f} s")

# %% [markdown]
# ## Velocity at y = 0.5 against Hagen-Poiseuille
#
# The relative L2 error over the cell row nearest y = 0.5 (the profile does
# not depend on y in a straight channel), taken with
# `plotting.section_data`, the data behind `plotting.section`.  The scheme is
# second order: the error drops about 4x per halving of h.

# %%
row = plotting.section_data(ds, "vy", y=0.5, right_half=False)
exact = poiseuille_vy(row["x"].values, p0=p0, g=scene.g, eta=scene.eta0,
                      L=scene.L, H=scene.H)
rel_error = float(np.linalg.norm(row.values - exact) / np.linalg.norm(exact))
p_error = float(np.nanmax(np.abs(ds["p"].values - p0 * ds["y"].values[:, None])))
print(f"relative L2 error of vy at y = {float(row['y']):.3g}: {100 * rel_error:.3f} %; "
      f"max |p - p0 y| = {p_error:.1e}")

# %% [markdown]
# ## How many sweeps?  SIMPLE slows down like n^2
#
# The under-relaxed momentum predictor (relax_velocity = 0.9) removes only a
# fraction of the error that shrinks with h^2 per sweep, so the sweep count
# grows toward 4x per halving of h (the cell prints the growth measured here).
# This is why the default steady solver is the coupled Newton method (a few
# iterations at any n).

# %%
sweeps = {m: solve_with_history(scene.replace(n=m))[2].iterations for m in n_study}
sweeps[n] = info.iterations
growth = sweeps[max(n_study)] / sweeps[min(n_study)]
ratio = max(n_study) / min(n_study)
order = float(np.log(growth) / np.log(ratio))
ms = sorted(sweeps)
print("sweeps per n:", ", ".join(f"n={m}: {sweeps[m]}" for m in ms),
      f"(grows like n^{order:.2f}); growth per refinement:",
      ", ".join(f"{sweeps[b] / sweeps[a]:.2f}x from n = {a} to {b}" for a, b in zip(ms, ms[1:])))
lesson.result(poiseuille_rel_error=rel_error, simple_sweeps=info.iterations,
              sweep_growth_exponent=order, pressure_max_error=p_error)

# %% [markdown]
# ## Figure

# %%
fig, (ax_res, ax_prof, ax_sweeps) = plt.subplots(1, 3, figsize=(15, 4.2))
for name in history[0]:
    ax_res.semilogy([max(r[name], 1e-16) for r in history], label=name)
ax_res.axhline(scene.tolerance, color="k", linestyle=":", label="tolerance")
ax_res.set(xlabel="SIMPLE sweep", ylabel="relative residual",
           title=f"residual history, n = {n}")
ax_res.legend()

plotting.section(ds, "vy", y=0.5, ax=ax_prof, right_half=False, marker="o",
                 linestyle="none", label=f"SIMPLE, n = {n}")
xs = np.linspace(-scene.L, scene.L, 201)
ax_prof.plot(xs, poiseuille_vy(xs, p0=p0, g=scene.g, eta=scene.eta0, L=scene.L, H=scene.H),
             "k-", label="Hagen-Poiseuille")
ax_prof.set_title(f"vy at y = 0.5: relative error {100 * rel_error:.2f} %")
ax_prof.legend()

ax_sweeps.loglog(ms, [sweeps[m] for m in ms], "o-", label="SIMPLE sweeps")
ax_sweeps.loglog(ms, [sweeps[ms[0]] * (m / ms[0]) ** 2 for m in ms], "k:", label="~ n^2")
ax_sweeps.set(xlabel="n (cells per unit length)", ylabel="sweeps to 1e-8",
              title="cost of plain SIMPLE")
ax_sweeps.set_xticks(ms, [str(m) for m in ms], minor=False)
ax_sweeps.minorticks_off()
ax_sweeps.legend()
lesson.save(fig)
