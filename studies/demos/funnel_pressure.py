# %% [markdown]
# # Why a funnel raises the pressure
#
# In a straight channel with p = 0 at the inlet and at the outlet (scene
# `channel`), gravity is carried by the walls alone: the flow is
# Hagen-Poiseuille and the pressure is zero everywhere.  A funnel narrows the
# way out.  The medium cannot drain as fast as it would fall, it rests on the
# slanted walls and on itself, and the pressure builds up as in a vessel: at
# rest in a closed vessel it would be hydrostatic, p = g (H - y), at most
# g H = 0.907 at the bottom.
#
# We solve the Newtonian funnel (scene `funnel-newtonian`: eta0 = 1, Stokes,
# no grinding) for several outlet half-widths L0, with the funnel height
# fixed (H1 = 0.7, so the wall angle changes with L0), and compare with the
# straight channel (L0 = L = 0.5).
#
# Run it as a script, `python studies/demos/funnel_pressure.py [--quick]`, or as a
# notebook (README, "Teaching demos").

# %%
import matplotlib.pyplot as plt
import numpy as np

import fipymodel as fm
from fipymodel import plotting
from lesson import Lesson

lesson = Lesson("funnel_pressure")
n = 20 if lesson.quick else 40
L0_values = (0.1, 0.2, 0.3, 0.4, 0.5)        # 0.5 = L: the straight channel

# %% [markdown]
# ## One solve per outlet width
#
# `fm.sweep` cannot do this: L0 changes the grid, so the cases do not share
# dimensions.  A loop over `fm.solve` is enough; each Stokes solve is a single
# linear solve.  Besides the maximum pressure we record the mean pressure over
# the medium, and the outlet width *on the grid*: a cell belongs to the medium
# when its centre is inside, so with walls shallower than 45 degrees the
# stair-step outlet is wider than 2 L0.

# %%
base = fm.scene("funnel-newtonian", n=n)
results = {L0: fm.solve(base.replace(L0=L0)) for L0 in L0_values}


def grid_outlet_width(ds):
    """Width of the bottom row of medium cells."""
    return float(ds["mask"].isel(y=0).sum()) * float(ds.attrs["h"])


summary = {}
for L0, ds in results.items():
    summary[L0] = {"max_p": float(ds.attrs["max_p"]), "mean_p": float(ds["p"].mean()),
                   "outflow": float(ds.attrs["outflow_rate"]),
                   "outlet": grid_outlet_width(ds)}
    s = summary[L0]
    print(f"L0 = {L0:.2f}: grid outlet {s['outlet']:.2f} (2 L0 = {2 * L0:.2f}), "
          f"max p = {s['max_p']:.4f}, mean p = {s['mean_p']:.4f}, outflow = {s['outflow']:.4f}")
lesson.result({f"{key}_L0_{L0:g}": s[key] for key in ("max_p", "mean_p") for L0, s in summary.items()})

# %% [markdown]
# ## What the numbers say
#
# * The channel (L0 = 0.5) has p = 0 to round-off: its map shows only noise.
# * The mean pressure rises steadily as the outlet narrows, toward the
#   hydrostatic mean of a closed vessel (g H / 2 for a rectangle).
# * The *maximum* pressure saturates: it sits in the stair-step corner next to
#   the outlet (a corner singularity of the masked grid), can exceed the
#   hydrostatic g H there, and need not be monotone at small L0 (it depends
#   on the grid).  Max p is a grid-dependent number; the mean pressure and the
#   centreline profile are the robust measures.
#
# The cell below checks each statement on this run's grid.

# %%
narrowing = sorted(L0_values)          # from the narrowest outlet to the channel


def falls(key):
    """Does summary[L0][key] fall strictly as L0 grows?"""
    return all(summary[a][key] > summary[b][key] for a, b in zip(narrowing, narrowing[1:]))


L0_top = max(L0_values, key=lambda L0: summary[L0]["max_p"])
print(f"n = {n}: the channel's largest |p| = {float(abs(results[0.5]['p']).max()):.1e}; "
      f"g H = {base.g * base.H:.3f}, g H / 2 = {base.g * base.H / 2:.3f}")
print(f"mean p falls strictly as L0 grows: {falls('mean_p')}; "
      f"max p does: {falls('max_p')} (largest {summary[L0_top]['max_p']:.3f} at "
      f"L0 = {L0_top:g}; above g H: {summary[L0_top]['max_p'] > base.g * base.H})")

# %%
fig = plt.figure(figsize=(16, 8))
grid = fig.add_gridspec(2, 4)
for k, L0 in enumerate((0.1, 0.2, 0.4, 0.5)):
    label = "channel (zero to round-off)" if L0 == 0.5 else f"L0 = {L0:g}"
    plotting.field_map(results[L0], "p", ax=fig.add_subplot(grid[0, k]), cmap="inferno",
                       title=f"pressure, {label}")

ax_p = fig.add_subplot(grid[1, :2])
L0s = np.array(L0_values)
ax_p.plot(L0s, [summary[L0]["max_p"] for L0 in L0_values], "o-", label="max p")
ax_p.plot(L0s, [summary[L0]["mean_p"] for L0 in L0_values], "s-", label="mean p")
ax_p.axhline(base.g * base.H, color="k", linestyle=":", label="hydrostatic g H")
ax_p.set(xlabel="outlet half-width L0 (0.5: straight channel)", ylabel="pressure",
         title=f"pressure against the outlet width, n = {n}")
ax_p.legend()

ax_c = fig.add_subplot(grid[1, 2:])
for L0 in L0_values:
    plotting.section(results[L0], "p", x=0.0, ax=ax_c,
                     label="channel" if L0 == 0.5 else f"L0 = {L0:g}")
ys = np.linspace(0, base.H, 50)
ax_c.plot(ys, base.g * (base.H - ys), "k:", label="hydrostatic g (H - y)")
ax_c.set_title("pressure on the centreline")
ax_c.legend()
fig.tight_layout()
lesson.save(fig)
