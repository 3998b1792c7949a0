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
# Run as a script: `python studies/demos/lid_driven_cavity.py [--quick] [--out-dir DIR]`.

# %%
import argparse
import sys

import matplotlib

if "ipykernel" not in sys.modules:
    matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import fipymodel as fm
from fipymodel import plotting

parser = argparse.ArgumentParser(description="lid-driven cavity, Re = 100, against Ghia et al.")
parser.add_argument("--quick", action="store_true", help="smaller grid (for the tests)")
parser.add_argument("--out-dir", default="studies/output/demos")
args, _ = parser.parse_known_args()
n = 32 if args.quick else 64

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
u = ds["vx"].interp(x=0.0)
y_full = np.r_[0.0, u["y"].values, 1.0]
u_full = np.r_[0.0, u.values, 1.0]
u_at_ghia = np.interp(GHIA_Y, y_full, u_full)
interior = (GHIA_Y > 0) & (GHIA_Y < 1)
deviation = np.abs(u_at_ghia - GHIA_U)[interior]
worst = GHIA_Y[interior][deviation.argmax()]
u_min = float(u.min())
print(f"max |u - u_Ghia| = {deviation.max():.4f} (at y = {worst}); min u = {u_min:.4f} "
      f"(Ghia: -0.21090, {100 * abs(u_min / -0.21090 - 1):.1f} % off)")
print(f"RESULT cavity_max_deviation={deviation.max():.4g} cavity_min_u={u_min:.5g} n={n}")

# %% [markdown]
# Convection is first-order upwind, so the deviation falls roughly like h:
# measured 0.051, 0.023, 0.011 at n = 16, 32, 64; the largest deviation sits
# at the minimum of u (y = 0.45), whose magnitude is underestimated.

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
print("written", plotting.save(fig, f"{args.out_dir}/lid_driven_cavity.png"))
