"""The term maps of fv/term_maps.py reproduce FiPy's own discretisation.

Every map is compared with ``term_matrix`` of a fresh FiPy term at random
coefficients to 1e-12 of the matrix's largest entry, on the funnel grid of the
``paper`` scene and on the straight channel, for every constraint combination
the balances use (fixed values, zero normal gradient, no constraint), with
fluxes of both signs, zero faces, inflow and outflow through the boundary; and
each balance's assembly is compared with the FiPy terms it stands for.
"""

import numpy as np
import pytest
import scipy.sparse as sp
import fipy

import fipymodel as fm
from fipymodel.balances.base import StepContext
from fipymodel.fv.operators import constrain_faces, term_matrix
from fipymodel.fv.term_maps import (CHECK_RTOL, DiffusionMap, TermMapError, UpwindConvectionMap,
                                    assemble, colour_faces)

RTOL = 1e-12


def close(A, b, A_ref, b_ref):
    """Matrix and rhs equal to round-off (of the matrix's largest entry)."""
    A, A_ref = sp.csr_matrix(A), sp.csr_matrix(A_ref)
    scale = abs(A_ref).max()
    assert scale > 0
    assert abs(A - A_ref).max() <= RTOL * scale
    b_scale = max(scale, np.max(np.abs(b_ref), initial=0.0))
    assert np.max(np.abs(b - b_ref), initial=0.0) <= RTOL * b_scale
    return True


@pytest.fixture(scope="module", params=["paper", "channel"])
def model(request):
    return fm.Model(fm.scene(request.param, n=20))


@pytest.fixture(scope="module")
def cavity():
    return fm.Model(fm.scene("cavity", n=20))


def faces(disc):
    ops = disc.ops
    inlet = np.asarray(disc.grid.inlet, dtype=bool) & ops.open
    outlet = np.asarray(disc.grid.outlet, dtype=bool) & ops.open
    return ops, inlet, outlet


#: (name, fixed faces, zero-gradient faces) of the constraint combinations in use
def constraint_cases(disc):
    ops, inlet, outlet = faces(disc)
    none = np.zeros(ops.nf, dtype=bool)
    return {
        "momentum: walls fixed, open zero-gradient": (ops.wall, ops.open),
        "energy: inlet and walls fixed, outlet zero-gradient": (inlet | ops.wall, outlet),
        "energy adiabatic: inlet fixed, walls free, outlet zero-gradient": (inlet, outlet),
        "energy zero-gradient inlet: walls fixed, open zero-gradient": (ops.wall, inlet | outlet),
        "spin: all fixed but the outlet": (ops.wall | inlet, outlet),
        "pressure correction: open fixed, walls free": (ops.open, none),
        "no constraint": (none, none),
        "every exterior face fixed": (ops.wall | ops.open, none),
    }


def constrained_var(disc, fixed, zero_gradient, seed):
    ops = disc.ops
    var = fipy.CellVariable(mesh=disc.mesh, name="phi")
    values = np.random.default_rng(seed).normal(size=ops.nf)
    constrain_faces(var, values, fixed, zero_gradient)
    return var


def random_flux(nf, rng, zero_share=0.15):
    F = rng.normal(size=nf)
    return np.where(rng.random(nf) < zero_share, 0.0, F)


def fipy_convection(mesh, ops, flux):
    return fipy.UpwindConvectionTerm(
        coeff=fipy.FaceVariable(mesh=mesh, rank=1, value=ops.normals * (flux / ops.areas)))


def fipy_diffusion(mesh, coeff):
    return fipy.DiffusionTerm(coeff=fipy.FaceVariable(mesh=mesh, value=coeff))


# -- the colouring ------------------------------------------------------------------------
def test_no_two_faces_of_one_colour_share_a_cell(model):
    mesh = model.disc.mesh
    ops = model.disc.ops
    colours = colour_faces(np.stack([ops.id0, ops.id1]), ops.nc)
    for c in range(colours.max() + 1):
        on = colours == c
        cells = np.concatenate([ops.id0[on], ops.id1[on & (ops.id1 >= 0)]])
        assert np.unique(cells).size == cells.size
    assert colours.max() + 1 <= 6               # a Cartesian grid: 4 to 6 colours
    assert DiffusionMap(fipy.CellVariable(mesh=mesh)).ncolours == colours.max() + 1


# -- each term against FiPy at random coefficients ----------------------------------------
@pytest.mark.parametrize("case", range(8))
def test_diffusion_map_is_fipys_diffusion_term(model, case):
    disc = model.disc
    name, (fixed, zero_gradient) = list(constraint_cases(disc).items())[case]
    var = constrained_var(disc, fixed, zero_gradient, seed=case)
    term_map = DiffusionMap(var)
    assert term_map.check_error <= CHECK_RTOL and term_map.reused_terms
    rng = np.random.default_rng(10 + case)
    nf = disc.ops.nf
    for coeff in (rng.uniform(0.01, 2.0, nf), -rng.uniform(0.01, 2.0, nf),
                  np.where(rng.random(nf) < 0.3, 0.0, rng.uniform(1e-3, 1e3, nf))):
        A, b = term_map.system(coeff)
        A_ref, b_ref = term_matrix(fipy_diffusion(disc.mesh, coeff), var)
        assert close(A, b, A_ref, b_ref), name
        assert A.nnz == A_ref.nnz                 # explicit zeros dropped, as FiPy's


@pytest.mark.parametrize("case", [1, 7])
def test_coefficient_rows_are_the_derivative_in_the_face_coefficient(model, case):
    """d(A(k) phi - b(k))/dk against FiPy's own terms at two coefficients: the map is
    affine in k, so the difference quotient is exact (to round-off) for any step."""
    disc = model.disc
    fixed, zero_gradient = list(constraint_cases(disc).values())[case]
    var = constrained_var(disc, fixed, zero_gradient, seed=case)
    rng = np.random.default_rng(case)
    phi, k, dk = (rng.normal(size=disc.nc), rng.uniform(0.5, 1.5, disc.ops.nf),
                  rng.normal(size=disc.ops.nf))
    value = [A @ phi - b for A, b in (term_matrix(fipy_diffusion(disc.mesh, k + s * dk), var)
                                      for s in (0.0, 1.0))]
    rows = DiffusionMap(var).coefficient_rows(phi)
    assert np.allclose(rows @ dk, value[1] - value[0], rtol=0, atol=1e-12 * np.abs(value[1]).max())
    with pytest.raises(ValueError, match="not linear in one coefficient"):
        UpwindConvectionMap(var).coefficient_rows(phi)


@pytest.mark.parametrize("case", range(8))
def test_convection_map_is_fipys_upwind_term_for_fluxes_of_both_signs(model, case):
    disc = model.disc
    ops = disc.ops
    name, (fixed, zero_gradient) = list(constraint_cases(disc).items())[case]
    var = constrained_var(disc, fixed, zero_gradient, seed=case)
    term_map = UpwindConvectionMap(var)
    rng = np.random.default_rng(20 + case)
    exterior = ops.wall | ops.open
    for _ in range(3):
        F = random_flux(ops.nf, rng)
        # outflow, inflow and no flow through the boundary, on each kind of constraint
        for on in (fixed & exterior, zero_gradient, exterior & ~fixed & ~zero_gradient):
            at = np.flatnonzero(on)
            if at.size >= 3:
                F[at[0]], F[at[1]], F[at[2]] = abs(F[at[0]]) + 0.1, -abs(F[at[1]]) - 0.1, 0.0
        assert (F[ops.interior] == 0).any()
        A, b = term_map.system(F)
        A_ref, b_ref = term_matrix(fipy_convection(disc.mesh, ops, F), var)
        assert close(A, b, A_ref, b_ref), name
        assert A.nnz == A_ref.nnz


def test_one_map_serves_fluxes_whose_signs_change(model):
    """A reused FiPy convection term keeps its first upwind stencil (FiPy issue #1223);
    the map takes any sequence of fluxes."""
    disc = model.disc
    ops = disc.ops
    term_map = UpwindConvectionMap(disc.vx)
    rng = np.random.default_rng(3)
    for F in (random_flux(ops.nf, rng), -random_flux(ops.nf, rng), np.zeros(ops.nf),
              np.abs(random_flux(ops.nf, rng)), -np.abs(random_flux(ops.nf, rng))):
        A, b = term_map.system(F)
        A_ref, b_ref = term_matrix(fipy_convection(disc.mesh, ops, F), disc.vx)
        if abs(A_ref).max() == 0:
            assert A.nnz == 0 and not b.any()
        else:
            assert close(A, b, A_ref, b_ref)


def test_the_momentum_sum_is_fipys_combined_term(model, cavity):
    """UpwindConvectionTerm(F) - DiffusionTerm(eta) as one FiPy term (how the momentum
    rows were assembled) and as the sum of the two maps, for vx and vy (the cavity's
    lid gives them different wall values)."""
    rng = np.random.default_rng(4)
    rhs = {}
    for disc in (model.disc, cavity.disc):
        ops = disc.ops
        for var in (disc.vx, disc.vy):
            viscous, convection = DiffusionMap(var), UpwindConvectionMap(var)
            eta, F = rng.uniform(0.01, 1.0, ops.nf), random_flux(ops.nf, rng)
            A, b = assemble((convection, F), (viscous, -eta))
            term = fipy_convection(disc.mesh, ops, F) - fipy_diffusion(disc.mesh, eta)
            assert close(A, b, *term_matrix(term, var))
            rhs[var.name] = b
    assert np.abs(rhs["vx"]).max() > 0 and not rhs["vy"].any()    # the cavity's lid moves in x


# -- the balances' assemblies ------------------------------------------------------------
def solved_like_state(model):
    """A state with a nonzero velocity and Rhie-Chow fluxes of both signs."""
    state = model.initial_state()
    rng = np.random.default_rng(5)
    disc = model.disc
    state["vx"] = rng.normal(size=disc.nc)
    state["vy"] = rng.normal(size=disc.nc)
    state["p"] = rng.normal(size=disc.nc)
    eta_face = model.flow.eta_face(state)
    mom = disc.momentum(state, model.flow.diffusion_face(eta_face))
    state.flux = disc.face_flux(state, disc.face_D(mom.a_p))
    return state


@pytest.mark.parametrize("dt", [None, 0.01])
def test_momentum_rows_are_the_fipy_terms_they_stand_for(model, cavity, dt):
    for m in (model, cavity):
        disc = m.disc
        state = solved_like_state(m)
        eta_face = m.flow.diffusion_face(m.flow.eta_face(state))
        mom = disc.momentum(state, eta_face, dt=dt)
        terms = [t for name, t in disc.momentum_terms(eta_face, dt) if name != "transient"]
        if disc.inertia:
            terms[0] = fipy_convection(disc.mesh, disc.ops, state.flux)
        term = terms[0]
        for t in terms[1:]:
            term = term + t
        A_ref, bx_ref = term_matrix(term, disc.vx)
        _, by_ref = term_matrix(term, disc.vy)
        assert np.max(np.abs(mom.a_p - A_ref.diagonal())) <= RTOL * abs(A_ref).max()
        V = disc.ops.volumes
        if dt is not None:
            A_ref = A_ref + sp.diags(V / dt)
            bx_ref = bx_ref + V / dt * state["vx"]
            by_ref = by_ref + V / dt * state["vy"]
        bx_ref = bx_ref + V * disc.body_force[0]
        by_ref = by_ref + V * (disc.body_force[1] - disc.g)
        assert close(mom.A, mom.bx, A_ref, bx_ref)
        assert close(mom.A, mom.by, A_ref, by_ref)
        assert mom.terms == [n for n, _ in disc.momentum_terms(eta_face, dt)]


@pytest.mark.parametrize("options", [dict(), dict(thermal_walls="adiabatic"),
                                     dict(thermal_inlet="zero-gradient")])
def test_energy_rows_are_fipys_convection_and_conduction(options):
    model = fm.Model(fm.scene("paper-thermal", n=20, **options))
    energy = model.balance("energy")
    state = solved_like_state(model)
    state["T"] = np.random.default_rng(6).normal(size=model.disc.nc)
    A, b = energy.segregated_system(state, StepContext())["T"]
    ops = model.disc.ops
    A_ref, b_ref = term_matrix(fipy_convection(model.disc.mesh, ops, state.flux)
                               - fipy.DiffusionTerm(coeff=1.0 / energy.Pe), energy.var)
    assert close(A, b - ops.volumes * energy.heating(state), A_ref, b_ref)


def test_spin_rows_are_fipys_terms():
    model = fm.Model(fm.scene("paper-micropolar", n=20))
    spin = model.balance("spin")
    state = solved_like_state(model)
    state["omega"] = np.random.default_rng(7).normal(size=model.disc.nc)
    ops = model.disc.ops
    C, b_C = spin.inertia_rows(state, StepContext())
    C_ref, b_ref = term_matrix(fipy_convection(model.disc.mesh, ops, state.flux), spin.var)
    assert close(C, b_C, C_ref, b_ref)
    A, _ = spin.segregated_system(state, StepContext())["omega"]
    sJ = spin.s * state["J"]
    assert close(A, 0.0, spin.operator + sp.diags(sJ) @ C_ref, 0.0)


def test_pressure_correction_is_fipys_diffusion_term(model):
    from fipymodel.solvers.simple import _PressureCorrection
    correction = _PressureCorrection(model.disc)
    rng = np.random.default_rng(8)
    dc = rng.uniform(1e-4, 1e-2, model.disc.ops.nf) * model.disc.not_wall
    correction.factorize(dc)
    L_ref, _ = term_matrix(fipy_diffusion(model.disc.mesh, dc), correction.var)
    assert close(correction.diffusion.matrix(dc), 0.0, L_ref, 0.0)


class UnprimedConvection(UpwindConvectionMap):
    """Probes reusing a convection term without first fixing its upwind stencil."""

    def primer(self, sign):
        return None


def test_stale_reused_probes_fall_back_to_fresh_terms(model):
    """Without the primer the reused negative-flux term keeps the stencil of its first
    probe (FiPy issue #1223), the check sees it, and the map is probed again with a
    fresh FiPy term per probe."""
    disc = model.disc
    term_map = UnprimedConvection(disc.vx)
    assert not term_map.reused_terms and term_map.check_error <= CHECK_RTOL
    F = random_flux(disc.ops.nf, np.random.default_rng(9))
    assert close(*term_map.system(F), *term_matrix(fipy_convection(disc.mesh, disc.ops, F),
                                                   disc.vx))
    assert UpwindConvectionMap(disc.vx).reused_terms


# -- a term that is not linear is refused ---------------------------------------------
class SquaredDiffusion(DiffusionMap):
    """DiffusionTerm(coeff**2): not linear in its coefficient."""

    def fipy_term(self, coeff):
        return fipy.DiffusionTerm(coeff=fipy.FaceVariable(mesh=self.mesh, value=coeff ** 2))

    def term_factory(self):
        c = fipy.FaceVariable(mesh=self.mesh, value=0.0)
        return fipy.DiffusionTerm(coeff=c), lambda v: c.setValue(np.asarray(v) ** 2)

    def random_coefficient(self, rng):
        return rng.uniform(0.5, 1.5, self.nf)


def test_a_term_not_linear_in_its_coefficient_is_refused(model):
    with pytest.raises(TermMapError, match="not linear in its coefficient"):
        SquaredDiffusion(model.disc.vx)


# -- whole solves: the maps against FiPy at every assembly ----------------------------
class FiPyEachTime:
    """The maps' interface answered by a fresh FiPy term at every call (the old assembly)."""

    def __init__(self, cls):
        self.cls = cls

    def __call__(self, var):
        term_map = self.cls(var)

        def matrix_data(coeff):
            A, _ = term_matrix(term_map.fipy_term(term_map.per_face(coeff).copy()), var)
            return term_map.on_pattern(A)

        def rhs(coeff):
            return term_matrix(term_map.fipy_term(term_map.per_face(coeff).copy()), var)[1]

        term_map.matrix_data, term_map.rhs = matrix_data, rhs
        return term_map


@pytest.mark.parametrize("name", ["paper", "paper-micropolar"])
def test_a_solve_takes_the_same_path_as_with_fipy_at_every_assembly(name, monkeypatch):
    scene = fm.scene(name, n=20)
    ds = fm.solve(scene)
    import fipymodel.balances.flow_discretization as flow_discretization
    import fipymodel.balances.scalar_transport as scalar_transport
    monkeypatch.setattr(flow_discretization, "DiffusionMap", FiPyEachTime(DiffusionMap))
    monkeypatch.setattr(flow_discretization, "UpwindConvectionMap",
                        FiPyEachTime(UpwindConvectionMap))
    # J, omega and T: the transported scalars' base
    monkeypatch.setattr(scalar_transport, "UpwindConvectionMap", FiPyEachTime(UpwindConvectionMap))
    ref = fm.solve(scene)
    assert ds.attrs["iterations"] == ref.attrs["iterations"]
    assert ds.attrs["linear_krylov_iterations"] == ref.attrs["linear_krylov_iterations"]
    for field in ("vx", "vy", "p", "J"):
        scale = np.nanmax(np.abs(ref[field].values))
        assert np.nanmax(np.abs(ds[field].values - ref[field].values)) <= 1e-10 * scale
