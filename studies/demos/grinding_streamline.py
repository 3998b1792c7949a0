# %% [markdown]
# # Grinding along streamlines: the J equation against its exact solution
#
# The microinertia J is carried by the flow and ground by the pressure,
#
#     v . grad J = -alpha max(p, 0) (J - 1),     J = J0 on the inlet.
#
# In a straight channel with constant viscosity (scene `channel`) the flow does
# not feel J (one-way coupling).  With an inlet pressure p0 = 1 the pressure is
# p = p0 y, the velocity is Hagen-Poiseuille, vy(x) < 0, and each vertical
# streamline can be integrated by hand (`fipymodel.verification.exact.characteristic_J`):
#
#     J(x, y) = 1 + (J0 - 1) exp(-alpha p0 (H^2 - y^2) / (2 H |vy(x)|)).
#
# Near the walls |vy| -> 0: the grains stay long under pressure and J drops to
# 1 over a thin layer, a steep profile that tests the convection scheme.  We
# compare first-order upwind (`scheme="upwind"`, the default) with the van
# Leer TVD scheme (`scheme="tvd"`, a limited second-order correction).
#
# Run it as a script, `python studies/demos/grinding_streamline.py [--quick]`, or as a
# notebook (README, "Teaching demos").

# %%
import matplotlib.pyplot as plt
import numpy as np

import fipymodel as fm
from fipymodel import plotting
from fipymodel.verification.exact import characteristic_J
from lesson import Lesson

lesson = Lesson("grinding_streamline")
ns = (10, 20) if lesson.quick else (16, 32, 64)
schemes = ("upwind", "tvd")

# %% [markdown]
# ## Solve and compare
#
# The error is the relative L1 norm over all medium cells (the wall layer
# included).  The scene differs from `channel` only in p0 and in switching the
# grinding on.

# %%
base = fm.scene("channel", p0=1.0, grinding="compression-only", max_iterations=500)


def exact_J(ds, scene):
    X, Y = np.meshgrid(ds["x"].values, ds["y"].values)
    return characteristic_J(X, Y, p0=scene.p0, g=scene.g, eta=scene.eta0, alpha=scene.alpha,
                            J0=scene.J0, L=scene.L, H=scene.H)


def l1_error(ds, scene):
    exact = exact_J(ds, scene)
    return float(np.abs(ds["J"].values - exact).sum() / np.abs(exact).sum())


results, errors = {}, {}
for scheme in schemes:
    for n in ns:
        scene = base.replace(n=n, scheme=scheme)
        results[scheme, n] = ds = fm.solve(scene)
        errors[scheme, n] = l1_error(ds, scene)
        print(f"{scheme:>6}, n = {n:3d}: L1 error {100 * errors[scheme, n]:.3f} % "
              f"({ds.attrs['iterations']} iterations)")
orders = {s: float(np.polyfit(np.log(1 / np.array(ns)), np.log([errors[s, n] for n in ns]), 1)[0])
          for s in schemes}
n = ns[-1]
print(f"at n = {n}: TVD error is {errors['upwind', n] / errors['tvd', n]:.1f}x smaller; "
      f"observed orders: upwind {orders['upwind']:.2f}, tvd {orders['tvd']:.2f}")
lesson.result(upwind_error=errors["upwind", n], tvd_error=errors["tvd", n],
              upwind_order=orders["upwind"], tvd_order=orders["tvd"], n=n)

# %% [markdown]
# Upwind adds numerical diffusion along the streamlines: J lags behind the
# grinding and stays too high downstream (first order).  TVD follows the
# characteristic solution closely and converges at about second order.
# Upwind stays within 1 <= J <= J0.  The limited TVD correction is bounded
# only to round-off level in 2-D: J may dip below 1 by round-off in some
# cells, and the result says so (`fraction_J_outside` in its attributes; the
# solver does not clip it away).  The cell below prints the range of J in the
# medium for both schemes.

# %%
for scheme in schemes:
    ds = results[scheme, n]
    J = ds["J"].values[ds["mask"].values == 1]
    print(f"{scheme:>6}, n = {n}: min J - 1 = {J.min() - 1:.1e}, max J = {J.max():.4g} "
          f"(J0 = {base.J0:g}); {int((J < 1).sum())} of {J.size} cells below 1")

# %% [markdown]
# ## Figure: the J field, and a section near the outlet

# %%
scene = base.replace(n=n)
y_row = float(results["tvd", n]["y"].sel(y=0.12, method="nearest"))   # a cell row
fig, (ax_map, ax_err, ax_sec) = plt.subplots(1, 3, figsize=(16, 4.6))
plotting.field_map(results["tvd", n], "J", ax=ax_map, log=True, title=f"J (TVD), n = {n}")
plotting.draw_sections(results["tvd", n], ys=[y_row], ax=ax_map)

for scheme, marker in zip(schemes, "os"):
    plotting.section(results[scheme, n], "J", y=y_row, ax=ax_sec, marker=marker,
                     linestyle="none", label=f"{scheme} ({100 * errors[scheme, n]:.2f} %)")
xs = np.linspace(0, scene.L * (1 - 1e-6), 300)
ax_sec.plot(xs, characteristic_J(xs, y_row, p0=scene.p0, g=scene.g, eta=scene.eta0,
                                 alpha=scene.alpha, J0=scene.J0, L=scene.L, H=scene.H),
            "k-", label="characteristic solution")
ax_sec.set_title(f"J across the channel at y = {y_row:.3g}")
ax_sec.legend()

for scheme, marker in zip(schemes, "os"):
    ax_err.loglog(ns, [errors[scheme, m] for m in ns], marker + "-",
                  label=f"{scheme} (order {orders[scheme]:.2f})")
ax_err.set(xlabel="n (cells per unit length)", ylabel="relative L1 error of J",
           title="convergence to the characteristic solution")
ax_err.set_xticks(ns, [str(m) for m in ns])
ax_err.minorticks_off()
ax_err.legend()
fig.tight_layout()
lesson.save(fig)
