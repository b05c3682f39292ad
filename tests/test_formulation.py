"""The u–p–mu formulation (docs/theory.md#the-u-p-mu-formulation) against the u–mu one: two
discretisations of one problem.  Its end states, solvent balance and membranes are tested with
the u–mu ones (tests/test_fe_body.py, tests/test_membrane.py, parametrised by formulation)."""

import ngsolve as ng
import numpy as np
import pytest
from conftest import BATH_FACES, CORNER, CUBE_SIDE, GEL

from gelsurf.body import BodyMaterial
from gelsurf.boundary import Bath
from gelsurf.equilibrium import bath_potential, swelling_stretch
from gelsurf.errors import ConfigError
from gelsurf.geometry import structured_box
from gelsurf.history import Exponential
from gelsurf.linear_poroelasticity import consolidation_coefficient
from gelsurf.membrane import Membrane
from gelsurf.problem import GelProblem
from gelsurf.stepping import StepControl, integrate

BODY, L, T = GEL, CUBE_SIDE, 298.0
G, CHI, LO, OMEGA, D = BODY.G, float(BODY.chi(T)), BODY.lambda_o, BODY.omega, BODY.D
MU0 = bath_potential(LO, G=G, chi=CHI, omega=OMEGA, T=T)
TAU = L**2 / consolidation_coefficient(G=G, chi=CHI, lambda_o=LO, omega=OMEGA, T=T, D=D)


def swelling_cube(n, formulation, **options):
    """The 1/8 cube on n^3 boxes, its outer faces in a bath lowered to MU0/2 (tau_ramp = tau/50)."""
    return GelProblem(structured_box(L, L, L, n, n, n), BODY,
                      CORNER + [Bath(BATH_FACES, Exponential(MU0, MU0 / 2, 0.02 * TAU))],
                      formulation=formulation, **options)


def volume_history(n, formulation):
    """V/L^3 at t = 0.02, 0.04, ... 0.2 tau, in fixed steps of tau/500 (the same in both formulations)."""
    problem, volumes = swelling_cube(n, formulation), []
    for k in range(1, 11):
        stats = integrate(problem, 0.02 * k * TAU, StepControl(dt_initial=0.002 * TAU, dt_max=0.002 * TAU, growth=1.0))
        assert stats.rejected == 0
        volumes.append(problem.volume() / L**3)
    return np.array(volumes)


@pytest.mark.slow
def test_the_two_formulations_converge_to_one_swelling_transient():
    """On 2^3 and 4^3 boxes (P2 displacement), with the same steps: the formulations' volumes differ
    by 8.6e-5 and 3.3e-6 (measured; 4.8e-7 on 8^3), while each one's own volume changes by about 1e-2
    from the coarse mesh to the finer one.  So they converge to one limit, much faster than either
    converges to it."""
    coarse = {f: volume_history(2, f) for f in ("u-mu", "u-p-mu")}
    fine = {f: volume_history(4, f) for f in ("u-mu", "u-p-mu")}
    apart_coarse = np.abs(coarse["u-mu"] - coarse["u-p-mu"]).max()
    apart_fine = np.abs(fine["u-mu"] - fine["u-p-mu"]).max()
    mesh_change = np.abs(fine["u-mu"] - coarse["u-mu"]).max()
    assert mesh_change > 3e-3
    assert apart_fine < apart_coarse / 10
    assert apart_fine < 1e-5 < mesh_change / 100


def test_the_swelling_constraint_holds_in_the_mean_exactly_and_pointwise_to_the_discretisation():
    """Mid-transient, J = 1 + Omega (c - c_o) holds in the mean to round-off (p's test functions
    hold the constants; measured 1.6e-13 of the volume), pointwise only weakly (the mean |J - J_c|
    measured 6.7e-3 on these 2^3 boxes, through the swelling front)."""
    problem = swelling_cube(2, "u-p-mu")
    integrate(problem, 0.05 * TAU, StepControl(dt_initial=0.005 * TAU, dt_max=0.005 * TAU, growth=1.0))
    constraint = problem.laws.body.constraint(problem.deformation_gradient(), problem.concentration())
    assert abs(problem.integrate(constraint)) < 1e-11 * problem.volume()
    assert problem.integrate(ng.sqrt(constraint**2)) > 1e-4 * problem.volume()


def test_a_checkpoint_of_u_p_mu_continues_bit_for_bit():
    """The condensed tangent is not kept in a checkpoint: both the run (as a run that checkpoints
    does) and the resumed one assemble anew at the next step, and continue alike."""
    coat = Membrane("xmax", Gs=G, lambda_so=LO, h=1e-5, Ds=D, chi_s=CHI)
    run = swelling_cube(2, "u-p-mu", membrane=coat)
    for _ in range(2):
        run.advance(0.005 * TAU)
    saved = run.checkpoint_state()
    assert saved["tangent"] is None
    run.restore_state(saved)
    resumed = swelling_cube(2, "u-p-mu", membrane=coat)
    resumed.restore_state(saved)
    for _ in range(2):
        run.advance(0.01 * TAU)
        resumed.advance(0.01 * TAU)
        assert np.array_equal(resumed.state.vec.FV().NumPy(), run.state.vec.FV().NumPy())


def test_sdirk2_in_u_p_mu_ends_in_chemeq2_with_the_pressure_of_free_swelling():
    """sdirk2 steps by its error estimate on the fields with a time derivative (u, c), not on p,
    to the free-swelling state of `eq:chemeq2`, where the pressure field is the stress-free
    G/(lambda_o lambda) (measured: stretch to 3e-8, p to 2e-7, in 68 steps)."""
    problem = swelling_cube(2, "u-p-mu", time_scheme="sdirk2", time_tolerance=1e-3)
    stats = integrate(problem, 30 * TAU, StepControl(dt_initial=1e-3 * TAU))
    lam = swelling_stretch(MU0 / 2, G=G, chi=CHI, lambda_o=LO, omega=OMEGA, T=T)
    assert (problem.volume() / L**3) ** (1 / 3) == pytest.approx(lam, rel=1e-6)
    p = problem.sampler.at_quadrature_points(problem.pressure())
    np.testing.assert_allclose(p, G / (LO * lam), rtol=1e-5)
    assert stats.steps < 200  # the steps grow to the relaxation's time scale


@pytest.mark.parametrize("options, named", [({"formulation": "u-p"}, "'u-p'"),
                                            ({"formulation": "u-p-mu", "body": BodyMaterial(
                                                G=G, lambda_o=LO, D=D, chi=CHI, bulk_modulus=1e6)}, "bulk_modulus")])
def test_a_formulation_that_does_not_apply_is_one_clear_error(options, named):
    body = options.pop("body", BODY)
    with pytest.raises(ConfigError, match=named):
        GelProblem(structured_box(L, L, L, 1, 1, 1), body, CORNER, **options)
