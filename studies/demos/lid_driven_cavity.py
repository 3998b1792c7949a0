# %% [markdown]
# # The lid-driven cavity at Re = 100 against Ghia, Ghia & Shin (1982)
#
# The classic benchmark of incompressible solvers: a closed unit square, the
# lid (y = 1) sliding with speed 1 in +x, no slip on the other walls, no
# gravity.  Scene `cavity`: eta0 = 0.01, so Re = 1 / eta0 = 100, inertia on,
# the pressure level fixed by a zero-mean constraint (the box has no open
# boundary).  The grid spans -0.5 < x < 0.5, so the vertical centreline is
# x = 0.
#
# Reference: U. Ghia, K. N. Ghia, C. T. Shin, J. Comput. Phys. 48 (1982)
# 387-411, Table I: u along the vertical line through the centre, Re = 100.
#
# Run it as a script, `python studies/demos/lid_driven_cavity.py [--quick]`, or as a
# notebook (README, "Teaching demos").

# %%
import matplotlib.pyplot as plt
import numpy as np

import fipymodel as fm
from fipymodel import plotting
from lesson import Lesson

lesson = Lesson("lid_driven_cavity")
n = 32 if lesson.quick else 64

# Ghia et al. (1982), Table I, Re = 100: (y, u) on the vertical centreline
GHIA_Y = np.array([1.0000, 0.9766, 0.9688, 0.9609, 0.9531, 0.8516, 0.7344, 0.6172, 0.5000,
                   0.4531, 0.2813, 0.1719, 0.1016, 0.0703, 0.0625, 0.0547, 0.0000])
GHIA_U = np.array([1.00000, 0.84123, 0.78871, 0.73722, 0.68717, 0.23151, 0.00332, -0.13641,
                   -0.20581, -0.21090, -0.15662, -0.10150, -0.06434, -0.04775, -0.04192,
                   -0.03717, 0.00000])

# %% [markdown]
# ## Solve
#
# The coupled Newton solver converges in a handful of iterations (grid
# sequencing starts it from coarser solutions).

# %%
ds = fm.solve(fm.scene("cavity", n=n))
print(f"cavity n = {n}: {ds.attrs['reason']} after {ds.attrs['iterations']} iterations, "
      f"{ds.attrs['wall_time_s']:.2f} s")

# %% [markdown]
# ## Centreline velocity
#
# With an even n the line x = 0 runs between two columns of cells; linear
# interpolation in x (`ds.vx.interp(x=0)`) averages them.  In y the profile is
# completed with the wall values (u = 0 at the bottom, u = 1 on the lid) and
# interpolated linearly to Ghia's points.  The deviation is taken at the
# interior points (the two end points are boundary conditions).

# %%
INTERIOR = (GHIA_Y > 0) & (GHIA_Y < 1)


def centreline(ds):
    """(y, u) on the vertical centreline, completed with the wall values."""
    u = ds["vx"].interp(x=0.0)
    return np.r_[0.0, u["y"].values, 1.0], np.r_[0.0, u.values, 1.0]


def deviation_from_ghia(ds):
    """|u - u_Ghia| at Ghia's interior points."""
    y_full, u_full = centreline(ds)
    return np.abs(np.interp(GHIA_Y, y_full, u_full) - GHIA_U)[INTERIOR]


y_full, u_full = centreline(ds)
deviation = deviation_from_ghia(ds)
worst = GHIA_Y[INTERIOR][deviation.argmax()]
u_min = float(u_full.min())
print(f"max |u - u_Ghia| = {deviation.max():.4f} (at y = {worst}); min u = {u_min:.4f} "
      f"(Ghia: -0.21090, {100 * abs(u_min / -0.21090 - 1):.1f} % off)")
lesson.result(cavity_max_deviation=deviation.max(), cavity_min_u=u_min, n=n)

# %% [markdown]
# Convection is first-order upwind, so the deviation should fall roughly like
# h; the largest deviation sits near the minimum of u, whose magnitude is
# underestimated.  Halving the grid shows the rate:

# %%
coarse = deviation_from_ghia(fm.solve(fm.scene("cavity", n=n // 2))).max()
print(f"max deviation {coarse:.4f} at n = {n // 2}, {deviation.max():.4f} at n = {n}: "
      f"{coarse / deviation.max():.2f}x smaller per halving of h (first order: 2x)")

# %% [markdown]
# ## Figure

# %%
fig, (ax_map, ax_u) = plt.subplots(1, 2, figsize=(12, 5), width_ratios=(1.25, 1))
plotting.field_map(ds, "speed", ax=ax_map, streamlines=True, cmap="cividis",
                   title=f"speed and streamlines, Re = 100, n = {n}")
ax_u.plot(u_full, y_full, "-", label=f"fipymodel, n = {n}")
ax_u.plot(GHIA_U, GHIA_Y, "ko", label="Ghia et al. (1982)")
ax_u.set(xlabel="vx on the vertical centreline", ylabel="y",
         title=f"max deviation {deviation.max():.3f}")
ax_u.legend()
fig.tight_layout()
lesson.save(fig)
