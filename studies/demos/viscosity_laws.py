# %% [markdown]
# # Two viscosity laws, one crusher
#
# The paper's viscosity falls exponentially with the microinertia J, from
# eta_star for the fully ground medium (J = 1) to eta0 for coarse grains:
#
#     eta = eta0 + (eta_star - eta0) exp(-lam (J - 1))
#
# Nothing in the paper fixes that shape.  A researcher who suspects a power
# law in J writes it as text, with its own exponent declared as a user
# parameter; fipymodel parses it (no eval), differentiates it symbolically
# for the Newton Jacobian and solves the same crusher:
#
#     eta = eta0 + (eta_star - eta0) J^(-n_exp)
#
# With n_exp = 0.8 both laws go from eta_star at J = 1 to about the same
# value at the inflow J0 = 20 (0.093 and 0.091 of the way from eta0), but the
# power law falls much faster just above J = 1: its slope there is -n_exp =
# -0.8 against -lam = -0.125.  Where does that show in the flow?
#
# Run it as a script, `python studies/demos/viscosity_laws.py [--quick]`, or as a
# notebook (README, "Teaching demos").

# %%
import matplotlib.pyplot as plt
import numpy as np

import fipymodel as fm
from lesson import Lesson

lesson = Lesson("viscosity_laws")
n = 20 if lesson.quick else 50

POWER = "eta0 + (eta_star - eta0) * J**(-n_exp)"
scenes = {"exponential (paper)": fm.scene("paper", n=n),
          "power law, n_exp = 0.8": fm.scene("paper", n=n, viscosity=POWER,
                                             user_parameters={"n_exp": 0.8})}

# %% [markdown]
# ## Solve both
#
# The law is part of the scene: `describe` prints it, and the result keeps the
# whole scene file in its attribute `scene`, so either result re-runs exactly.

# %%
results = {name: fm.solve(sc) for name, sc in scenes.items()}
for name, ds in results.items():
    print(f"{name}: {ds.attrs['reason']} in {ds.attrs['iterations']} iterations, "
          f"outflow {ds.attrs['outflow_rate']:.4f}, max |vy| {ds.attrs['max_abs_vy']:.4f}")

# %% [markdown]
# ## The laws, and what the medium does with them
#
# Left: eta(J) of both laws.  Middle: J along the axis, from the inlet (top)
# to the outlet.  Right: the outlet velocity profile.

# %%
J = np.linspace(1, 20, 200)
sc = scenes["exponential (paper)"]
laws = {"exponential (paper)": sc.eta0 + (sc.eta_star - sc.eta0) * np.exp(-sc.lam * (J - 1)),
        "power law, n_exp = 0.8": sc.eta0 + (sc.eta_star - sc.eta0) * J ** -0.8}
fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
for name, ds in results.items():
    axes[0].plot(J, laws[name], label=name)
    axis = ds.sel(x=ds.x[np.argmin(np.abs(ds.x.values))])
    axes[1].plot(axis["J"], axis.y, label=name)
    axes[2].plot(ds.x, -ds["vy"].isel(y=0), label=name)
axes[0].set(xlabel="J", ylabel="eta", title="the two laws")
axes[1].set(xlabel="J on the axis", ylabel="y", title="grinding along the axis")
axes[2].set(xlabel="x", ylabel="-vy at the outlet", title="outflow profile")
axes[0].legend(fontsize=8)
fig.tight_layout()
lesson.save(fig)

# %% [markdown]
# ## What to read off
#
# The power law is the thinner of the two at every J between the ends (left),
# most of all just above J = 1, where the medium by the walls is ground.  So
# more flows through the same outlet, the grains spend less time under
# pressure, and they leave less ground: the flux-weighted J at the outlet is
# higher (the cell below prints both).  The shape of eta(J), not only its end
# values, sets the throughput and the product of the crusher.

# %%
# fm.outlet(ds): the outflow rate and the flux-weighted mean J over the outlet
# faces, from the face fluxes the result stores
exp_name, pow_name = results
outlets = {name: fm.outlet(ds) for name, ds in results.items()}
outflow = {name: float(o["outflow_rate"]) for name, o in outlets.items()}
outlet_J = {name: float(o["mean_J"]) for name, o in outlets.items()}
print(f"n = {n}: the {pow_name} lets {100 * (outflow[pow_name] / outflow[exp_name] - 1):.0f} % "
      f"more through (outflow {outflow[pow_name]:.4f} against {outflow[exp_name]:.4f}); "
      f"outlet J {outlet_J[pow_name]:.2f} against {outlet_J[exp_name]:.2f}")
lesson.result(outflow_exponential=outflow[exp_name], outflow_power=outflow[pow_name],
              outlet_J_exponential=outlet_J[exp_name], outlet_J_power=outlet_J[pow_name])
