"""The swelling material surface in the FE solver (docs/theory.md#the-membrane)."""

import ngsolve as ng
import numpy as np
import pytest
from scipy.optimize import brentq

from gelsurf import flory_rehner as fr
from gelsurf.body import BodyMaterial
from gelsurf.boundary import Bath, Flux, Symmetry
from gelsurf.equilibrium import bath_potential, reference_stretch, swelling_stretch
from gelsurf.errors import ConfigError, MeshError
from gelsurf.geometry import structured_box
from gelsurf.history import Constant, Exponential, PiecewiseLinear
from gelsurf.linear_poroelasticity import consolidation_coefficient
from gelsurf.membrane import Membrane
from gelsurf.problem import GelProblem
from gelsurf.stepping import StepControl, integrate

G, CHI, LO, OMEGA, T, D = 1e4, 0.2, 1.5, 6e-5, 298.0, 1e-9
BODY = BodyMaterial(G=G, lambda_o=LO, D=D, chi=CHI)
MU0 = bath_potential(LO, G=G, chi=CHI, omega=OMEGA, T=T)
L = 2e-4
TAU = L**2 / consolidation_coefficient(G=G, chi=CHI, lambda_o=LO, omega=OMEGA, T=T, D=D)
CORNER = [Symmetry("xmin", "x"), Symmetry("ymin", "y"), Symmetry("zmin", "z")]
ROLLERS = [Symmetry("xmin", "x"), Symmetry("ymin", "y"), Symmetry("ymax", "y"),
           Symmetry("zmin", "z"), Symmetry("zmax", "z")]


def relax(problem, t_end):
    return integrate(problem, t_end, StepControl(dt_initial=1e-3 * TAU))


@pytest.mark.parametrize("formulation", ["u-mu", "u-p-mu"])
def test_coated_cube_of_the_same_material_reaches_chemeq2_for_body_and_membrane(coated_cube, formulation):
    """Same material: body and membrane end at the same stretch lambda = lambda_s of
    `eq:chemeq2`, with delta = lambda_s and J_s = lambda_s^2 (measured errors ~1e-13), in
    either formulation of the body."""
    mu1 = MU0 / 2
    problem = coated_cube(Exponential(MU0, mu1, 0.3 * TAU), coat={"Gs": G}, side=L, formulation=formulation)
    relax(problem, 40 * TAU)
    lam = swelling_stretch(mu1, G=G, chi=CHI, lambda_o=LO, omega=OMEGA, T=T)
    assert (problem.volume() / L**3) ** (1 / 3) == pytest.approx(lam, rel=1e-6)
    delta = problem.sampler.at_surface_points(problem.thickness_stretch())
    Js = problem.sampler.at_surface_points(problem.area_stretch())
    np.testing.assert_allclose(delta, lam, rtol=1e-6)
    np.testing.assert_allclose(Js, lam**2, rtol=1e-6)
    # and the membrane is stress free (eq:freeswell): |S_s| << Gs h (its elastic scale)
    S_s = problem.surface_fields()["S_s"]
    S_norm = problem.sampler.at_surface_points(ng.sqrt(ng.InnerProduct(S_s, S_s)))
    assert S_norm.max() < 1e-6 * G * 1e-5


@pytest.mark.parametrize("formulation", ["u-mu", "u-p-mu"])
def test_membrane_constrained_by_a_confined_body_has_the_thickness_of_eq_balathick(formulation):
    """A membrane of another gel (Gs = 2G, chi_s = 0.4, lambda_so from the same bath) on the
    face of a laterally confined bar: its in-plane stretch is imposed (J_s = 1), so its
    thickness stretch solves mu_s(delta, J_s = 1) = mu_e (`eq:constmusurf` with
    `eq:constsurfpress`), not the free stretch of `eq:chemeq2`; the body ends in drained
    uniaxial equilibrium S_xx = 0."""
    Gs, chi_s, h = 2 * G, 0.4, 1e-5
    lambda_so = reference_stretch(MU0, G=Gs, chi=chi_s, omega=OMEGA, T=T)
    membrane = Membrane("xmax", Gs=Gs, lambda_so=lambda_so, h=h, Ds=D, chi_s=chi_s)
    mu1 = MU0 + 20.0
    problem = GelProblem(structured_box(L, L / 4, L / 4, 4, 1, 1), BODY,
                         ROLLERS + [Bath("xmax", Exponential(MU0, mu1, 0.3 * TAU))], membrane=membrane,
                         formulation=formulation)
    relax(problem, 40 * TAU)
    props = dict(Gs=Gs, chi_s=chi_s, lambda_so=lambda_so, h=h, omega=OMEGA, T=T)
    delta_exact = brentq(lambda d: fr.membrane_chemical_potential(d, 1.0, **props) - mu1, 0.5, 3.0, xtol=1e-15)
    free = swelling_stretch(mu1, G=Gs, chi=chi_s, lambda_o=lambda_so, omega=OMEGA, T=T)
    assert abs(delta_exact / free - 1) > 1e-3  # the constraint matters
    np.testing.assert_allclose(problem.sampler.at_surface_points(problem.area_stretch()), 1.0, atol=1e-9)
    np.testing.assert_allclose(problem.sampler.at_surface_points(problem.thickness_stretch()), delta_exact, rtol=1e-6)
    # body: uniaxial drained state, mu1 = RT mix(lo^3 l - 1) + Omega G l / lo
    l_exact = brentq(lambda lam: fr.R_GAS * T * fr.mixing_potential(LO**3 * lam - 1, CHI) + OMEGA * G * lam / LO - mu1,
                     0.8, 1.5, xtol=1e-15)
    assert problem.volume() / (L * (L / 4) ** 2) == pytest.approx(l_exact, rel=1e-6)


@pytest.mark.parametrize("formulation", ["u-mu", "u-p-mu"])
def test_supply_on_part_of_the_membrane_is_conserved_and_energy_then_decays(formulation):
    """Total solvent (body + membrane) changes by exactly the supplied q_e (backward Euler
    is conservative; measured ~1e-15); afterwards, closed, the free energy never rises."""
    membrane = Membrane("xmax|ymax", Gs=G, lambda_so=LO, h=5e-6, Ds=10 * D, chi_s=CHI)
    q = 2e-3
    supply = PiecewiseLinear((0.0, 0.05 * TAU, 0.1 * TAU), (q, q, 0.0))
    problem = GelProblem(structured_box(L, L, L, 2, 2, 2), BODY, CORNER + [Flux("xmax", supply)], membrane=membrane,
                         formulation=formulation)
    n0 = problem.total_solvent()
    integrate(problem, 0.1 * TAU, StepControl(dt_initial=0.01 * TAU, dt_max=0.01 * TAU, growth=1.0))
    # backward Euler supplies dt * q(t_{n+1}) per step
    supplied = sum(0.01 * TAU * supply(0.01 * TAU * k) for k in range(1, 11)) * L**2
    assert problem.total_solvent() - n0 == pytest.approx(supplied, rel=1e-9, abs=0)
    energy = []
    integrate(problem, 3 * TAU, StepControl(dt_initial=0.05 * TAU),
              on_step=lambda p: energy.append(p.grand_potential(0.0)))
    assert problem.total_solvent() - n0 == pytest.approx(supplied, rel=1e-9, abs=0)
    assert np.all(np.diff(energy) <= 1e-12 * abs(energy[0]))
    assert energy[-1] < energy[0]


def test_vanishing_membrane_leaves_the_body_solution_unchanged():
    """Gs -> 0, h -> 0: the coated bar's uptake history equals the bare bar's (the membrane
    stores ~h/L of the solvent: 1e-7 here)."""
    def uptake(membrane):
        problem = GelProblem(structured_box(L, L / 4, L / 4, 6, 1, 1), BODY,
                             ROLLERS + [Bath("xmax", Exponential(MU0, MU0 + 5.0, 0.1 * TAU))], membrane=membrane)
        n0 = problem.total_solvent()
        out = []
        integrate(problem, TAU, StepControl(dt_initial=0.05 * TAU, dt_max=0.05 * TAU, growth=1.0),
                  on_step=lambda p: out.append(p.total_solvent() - n0))
        return np.array(out)

    bare = uptake(None)
    coated = uptake(Membrane("xmax", Gs=1e-3, lambda_so=LO, h=L * 1e-7, Ds=D, chi_s=CHI))
    np.testing.assert_allclose(coated, bare, rtol=1e-5)


def test_bad_membrane_input_is_named():
    with pytest.raises(ConfigError, match="membrane.h"):
        Membrane("top", Gs=G, lambda_so=LO, h=-1.0, Ds=D)
    with pytest.raises(MeshError, match="coat"):
        GelProblem(structured_box(L, L, L, 1, 1, 1), BODY, [],
                   membrane=Membrane("coat", Gs=G, lambda_so=LO, h=1e-6, Ds=D))


def _uptake_with_resistance(coated_cube, k, t_end, dt, dmu=0.5):
    problem = coated_cube(Constant(MU0 + dmu), coat={"Gs": G, "h": 1e-6, "k": k}, side=L)
    body_solvent = lambda: problem.integrate(problem.concentration())  # noqa: E731
    n0, times, uptake = body_solvent(), [], []

    def record(p):
        times.append(p.time)
        uptake.append(body_solvent() - n0)

    integrate(problem, t_end, StepControl(dt_initial=dt, dt_max=dt, growth=1.0), on_step=record)
    return np.array(times), np.array(uptake), problem


def test_interface_resistance_limits_the_exchange_to_the_robin_law(coated_cube):
    """With k > 0 and tau_k = k V (dc/dmu) / A >> L^2/c_v, the body stays nearly uniform and
    takes up solvent as 1 - exp(-t/tau_k) (lumped Robin exchange, linear regime).  The
    membrane itself equilibrates with the bath at once, so only the body's content is
    compared."""
    from gelsurf.equilibrium import chemical_potential

    eps = 1e-6
    dmu_dJ = (chemical_potential(1 + eps, G=G, chi=CHI, lambda_o=LO, omega=OMEGA, T=T)
              - chemical_potential(1 - eps, G=G, chi=CHI, lambda_o=LO, omega=OMEGA, T=T)) / (2 * eps) / 3
    capacity = L**3 / (OMEGA * dmu_dJ)  # mol per J/mol of the freely swelling body
    tau_k = 30 * TAU
    k = tau_k * 3 * L**2 / capacity
    times, uptake, problem = _uptake_with_resistance(coated_cube, k, tau_k, tau_k / 20)
    final = 0.5 * capacity
    lumped = final * (1 - np.exp(-times / tau_k))
    # deviations: diffusion inside (TAU/tau_k ~ 3 %) and backward Euler (dt/2tau_k ~ 2.5 %)
    np.testing.assert_allclose(uptake, lumped, rtol=0.06)
    assert uptake[-1] / final == pytest.approx(1 - np.exp(-1), rel=0.05)


def test_small_interface_resistance_recovers_continuity(coated_cube):
    """k -> 0 gives the continuity solution `eq:contcond` (body uptake; difference ~ k)."""
    _, resistive, _ = _uptake_with_resistance(coated_cube, 1e-3, 2 * TAU, 0.2 * TAU)
    _, continuous, _ = _uptake_with_resistance(coated_cube, 0.0, 2 * TAU, 0.2 * TAU)
    np.testing.assert_allclose(resistive, continuous, rtol=1e-3)


def test_surface_tension_leaves_the_reference_state_in_equilibrium(coated_cube):
    """gamma (J_s - tr F^ + 1): a tension gamma held at the edges of S by the surface beyond,
    so the reference state stays an equilibrium (u stays 0 in its own bath); with a swelling
    bath the tension, pulling the coated faces' edges in, changes the volume, but little:
    gamma / (G L) = 0.05 here."""
    def coated(gamma, mu):
        problem = coated_cube(mu, coat={"Gs": G, "surface_tension": gamma}, side=L)
        relax(problem, 2 * TAU)
        return problem

    still = coated(0.05 * G * L, Constant(MU0))
    assert np.max(np.abs(still.displacement().vec.FV().NumPy())) < 1e-9 * L
    swell = [coated(gamma, Exponential(MU0, MU0 / 2, 0.1 * TAU)).volume() for gamma in (0.0, 0.05 * G * L)]
    assert 3e-5 < 1 - swell[1] / swell[0] < 0.05  # measured 1.4e-4 (and u of the first 2e-13 L)
    with pytest.raises(ConfigError, match="surface_tension"):
        Membrane("zmax", Gs=G, lambda_so=LO, h=1e-5, Ds=D, surface_tension=-1.0)
