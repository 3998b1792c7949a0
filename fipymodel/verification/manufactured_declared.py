"""A manufactured solution of a declared field coupled two-way with the flow on the
funnel mask (docs/model.md section 12).

Stokes, J prescribed (no grinding), a declared field c whose balance and the
viscosity name each other:

    0 = -grad p + div(eta (grad v + grad v^T)) + f,    eta = J (1 + A c)
    div(c v) = div(Gamma grad c) + q,                  Gamma = D (1 + c^2)
    q = q_m(x, y) + R (c_m(x, y) - c)

The flow fields (vx, vy, p, J) are those of
:mod:`fipymodel.verification.manufactured`, and

    c_m = 1 + cos(pi x) sin(pi y) / 2 + x y / 4.

So c acts on v through eta, v on c through the convection, and c on itself
through Gamma (a diffusivity of the field: its derivatives chained through the
face values) and the source.  The body force f and q_m are derived
symbolically (sympy); the source, the diffusivity and the wall values of c
enter the scene as expression texts, exactly as a user declares them.  Every
exterior face carries the exact velocity and c (a closed box).  c is convected
with the van Leer deferred correction.  Expected orders: 2 for velocity and c,
1.5-2 for the pressure in L2.
"""

from __future__ import annotations

import functools

from fipymodel.verification.manufactured import (closed_box_model, flow_fields, solved_errors,
                                                 stress_divergence)

__all__ = ["declared_errors", "declared_model", "A", "D", "R"]

#: the viscosity's gain per unit c, the diffusivity scale and the source's relaxation rate
A, D, R = 0.5, 0.1, 1.0


@functools.lru_cache(maxsize=4)
def _fields(a: float, d: float, r: float):
    """The exact (vx, vy, p, J, c) and the body force as numpy callables, and the
    texts of the source, the diffusivity and the wall value of c."""
    import sympy as sp
    (X, Y), (U, W, P, J) = flow_fields()
    C = 1 + sp.cos(sp.pi * X) * sp.sin(sp.pi * Y) / 2 + X * Y / 4
    eta = J * (1 + a * C)
    gamma = d * (1 + C ** 2)
    stress = stress_divergence(eta, (U, W), (X, Y))
    force = [sp.lambdify((X, Y), sp.diff(P, x) - s, "numpy") for x, s in zip((X, Y), stress)]
    q_m = (sp.diff(U * C, X) + sp.diff(W * C, Y)
           - sp.diff(gamma * sp.diff(C, X), X) - sp.diff(gamma * sp.diff(C, Y), Y))
    exact = [sp.lambdify((X, Y), e, "numpy") for e in (U, W, P, J, C)]
    texts = {"source": f"{sp.simplify(q_m)} + {r!r}*({C} - c)",
             "diffusivity": f"{d!r}*(1 + c**2)", "walls": str(C)}
    return exact, force, texts


def declared_model(n: int, *, a: float = A, d: float = D, r: float = R,
                   scheme: str = "tvd", solver: str = "coupled", coupled: bool = True):
    """The model of the manufactured problem and the exact (vx, vy, p, J, c);
    ``coupled = False`` leaves c out of the model's viscosity (eta = J) while the
    force is derived with it, to show that the check catches a one-way coupling."""
    exact, force, texts = _fields(float(a), float(d), float(r))
    fu, fw, _, fJ, _ = exact
    field = {"long_name": "manufactured field", "scheme": scheme, **texts}
    viscosity = f"J*(1 + {float(a)!r}*c)" if coupled else "J"
    model = closed_box_model(
        n, (fu, fw), force, fJ,
        scene_changes=dict(viscosity=viscosity, fields={"c": field}, solver=solver))
    return model, exact


def declared_errors(n: int, **options) -> dict:
    """Relative L2 errors of velocity, (mean-free) pressure and c at the cell centres,
    the wall time, the solve's reason and residuals."""
    model, (fu, fw, fp, _, fc) = declared_model(n, **options)
    return solved_errors(model, (fu, fw, fp), {"c": fc})
