"""The finite-element gel body (docs/theory.md#what-the-tests-show): free-swelling end states
against `eq:chemeq2`, patch tests, solvent mass balance, dissipation, 3-D vs axisymmetric, the early-time
sqrt(t) law, and bad input.

Material (paper's table): G = 1e4 Pa, chi = 0.2, lambda_o = 1.5, Omega = 6e-5 m^3/mol,
T = 298 K, D = 1e-9 m^2/s, so mu0 = bath_potential(1.5) = -92.62 J/mol and
c_v = 6.32e-11 m^2/s.  Times are given in units of tau = L^2/c_v of each problem (the
physics is scale free, so the bodies are small and the meshes coarse: the suite must stay
cheap on a shared 2-core machine).

The solver tolerance is GelProblem's default: Newton stops at |du.r| <= (1e-9)^2 G V/lambda_o,
i.e. relative errors of ~1e-9 in displacement and chemical potential.
"""

from __future__ import annotations

import math

import ngsolve as ng
import numpy as np
import pytest

from gelsurf import flory_rehner as fr
from gelsurf.body import BodyMaterial
from gelsurf.boundary import Bath, Clamp, Flux, Symmetry
from gelsurf.chi import ConstantChi
from gelsurf.equilibrium import bath_potential, swelling_stretch
from gelsurf.errors import ConfigError, ConvergenceError, MeshError
from gelsurf.geometry import structured_box
from gelsurf.history import Constant, Exponential, PiecewiseLinear, Steps
from gelsurf.linear_poroelasticity import (
    consolidation_coefficient,
    oedometric_potential_slope,
    slab_uptake_fraction,
)
from gelsurf.problem import GelProblem
from gelsurf.stepping import StepControl, integrate

G, CHI, LAMBDA_O, OMEGA, T, D = 1.0e4, 0.2, 1.5, 6.0e-5, 298.0, 1.0e-9
MAT = dict(G=G, chi=CHI, omega=OMEGA, T=T)
MU0 = bath_potential(LAMBDA_O, **MAT)
C_V = consolidation_coefficient(lambda_o=LAMBDA_O, D=D, **MAT)
BODY = BodyMaterial(G=G, lambda_o=LAMBDA_O, D=D, omega=OMEGA, chi=CHI)
ALL_FACES = "xmin|xmax|ymin|ymax|zmin|zmax"
CORNER_SYMMETRY = [Symmetry("xmin", "x"), Symmetry("ymin", "y"), Symmetry("zmin", "z")]
L_CUBE = 0.2e-3  # edge of the 1/8 cube (m)


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    """stepping.integrate runs every step inside ng.TaskManager(); on these tiny meshes
    and a shared 2-core machine the thread start-up and spinning cost more than the work
    (measured on 67 tets: assembly 56 ms vs 15 ms, Apply 72 ms vs 2 ms).  One thread for
    this module, restored afterwards."""
    before = ng.GetNumThreads()
    ng.SetNumThreads(1)
    yield
    ng.SetNumThreads(before)


def tau_of(length, lambda_o=LAMBDA_O, chi=CHI):
    return length**2 / consolidation_coefficient(lambda_o=lambda_o, D=D, G=G, chi=chi, omega=OMEGA, T=T)


def at_qp(problem, cf):
    """Values of ``cf`` at the quadrature points of every element (as the solver checks J)."""
    return problem.sampler.at_quadrature_points(cf)


def relative_l2(mesh, a, b):
    diff = ng.Integrate(ng.InnerProduct(a - b, a - b), mesh)
    return math.sqrt(diff / ng.Integrate(ng.InnerProduct(b, b), mesh))


# --- 1, 2: free swelling ends in eq:chemeq2 ----------------------------------------------


def relax_cube(cube, body, mu_start, mu_end, *, t_end_tau, lambda_o, chi, **options):
    """1/8 cube (the ``cube`` fixture) with symmetry on the min faces and a bath ramped from
    mu_start to mu_end (tau_ramp = 0.2 tau) on the max faces, run with adaptive steps to t_end_tau * tau
    (``options``: GelProblem's)."""
    tau = tau_of(L_CUBE, lambda_o, chi)
    problem = cube(Exponential(mu_start, mu_end, 0.2 * tau), side=L_CUBE, body=body, **options)
    assert problem.mu_initial == pytest.approx(mu_start, rel=1e-14)  # default start = reference equilibrium
    assert problem.volume() == pytest.approx(L_CUBE**3, rel=1e-13)
    # Backward Euler is L-stable, so the steps may grow to many tau once the ramp is over.
    integrate(problem, t_end_tau * tau, StepControl(dt_initial=0.002 * tau, dt_max=10 * tau))
    return problem


def assert_free_swelling_end_state(problem, mu_end, *, lambda_o, chi):
    lam_exact = swelling_stretch(mu_end, G=G, chi=chi, lambda_o=lambda_o, omega=OMEGA, T=T)
    lam_fe = (problem.volume() / L_CUBE**3) ** (1 / 3)
    # The end state is a homogeneous stretch, which P2 displacements represent exactly, so
    # the only errors are Newton's (~1e-9) and the remaining relaxation exp(-t/tau_slowest),
    # negligible after >= 40 tau.  Measured: |lam_fe/lam_exact - 1| = 2e-14 (test 1), 7e-15 (test 2).
    assert lam_fe == pytest.approx(lam_exact, rel=1e-6)
    assert abs(lam_exact - 1) > 0.05  # the test really swells/shrinks the gel
    J = at_qp(problem, problem.volume_ratio())
    mu = at_qp(problem, problem.chemical_potential())
    # Homogeneous: J spread measured 4e-13 / 1e-14, mu off mu_end by 6e-13 relative;
    # the bounds leave room for Newton's tolerance (~1e-9).
    assert J.max() - J.min() < 1e-8
    assert np.abs(J - lam_exact**3).max() < 1e-6
    assert np.abs(mu - mu_end).max() < 1e-6 * abs(mu_end)
    # Free swelling is stress free (sigma = G/(lambda_o lam) - p = 0): mean |sigma| measured
    # 3e-13 G / 4e-13 G.  Bound: p = (mu - dpsi/dc)/Omega, so a mu error at Newton's 1e-9 RT
    # would give 1e-9 RT/Omega = 4e-6 G.
    sigma = problem.cauchy_stress()
    mean_abs_sigma = problem.integrate(ng.sqrt(ng.InnerProduct(sigma, sigma))) / problem.volume()
    assert mean_abs_sigma < 1e-5 * G


@pytest.mark.parametrize("formulation", ["u-mu", "u-p-mu"])
def test_free_swelling_end_state_matches_chemeq2(cube, formulation):
    """mu0 -> mu0/2 (swelling to lambda = 1.1039) ends in eq:chemeq2, in either formulation."""
    mu1 = MU0 / 2
    problem = relax_cube(cube, BODY, MU0, mu1, t_end_tau=40, lambda_o=LAMBDA_O, chi=CHI, formulation=formulation)
    assert_free_swelling_end_state(problem, mu1, lambda_o=LAMBDA_O, chi=CHI)


def test_free_swelling_other_material_deswelling(cube):
    """lambda_o = 2, constant chi = 0.3, bath lowered to twice the reference potential:
    the gel shrinks to lambda = 0.904, as eq:chemeq2 says."""
    body = BodyMaterial(G=G, lambda_o=2.0, D=D, omega=OMEGA, chi=ConstantChi(0.3))
    mu_ref = bath_potential(2.0, G=G, chi=0.3, omega=OMEGA, T=T)
    mu1 = 2 * mu_ref
    problem = relax_cube(cube, body, mu_ref, mu1, t_end_tau=60, lambda_o=2.0, chi=0.3)
    assert_free_swelling_end_state(problem, mu1, lambda_o=2.0, chi=0.3)


# --- 3: patch tests -----------------------------------------------------------------------


def clamped_box(F, mu_bath, cells, perturbed):
    """A box clamped on all faces to u = (F - I) X, in a bath of mu_bath on all faces, after
    one step of 1e8 tau.  The start is either the solver's own (u = 0 inside: far from
    homogeneous; admissible for a 30 degree rotation only on the 2x2x2 mesh, on finer meshes
    the clamped boundary layer starts inverted) or the exact state with random interior
    perturbations of u (0.1 % of |F - I| L) and of mu (+-0.1 J/mol at the 8 interior vertices
    of the 3x3x3 mesh; from 1 % the rotation leaves Newton's basin).

    Why so long a step: the start is also the previous state, whose non-uniform c drives a
    transient that decays like tau_h/dt (measured on 3x3x3 from the solver's start: u error
    2e-3 after dt = 1 tau, 2e-5 after 100 tau); after 1e8 tau it is below round-off."""
    mesh = structured_box(L_CUBE, L_CUBE, L_CUBE, cells, cells, cells)
    X = ng.CF((ng.x, ng.y, ng.z))
    Fcf = ng.CF(tuple(np.asarray(F, dtype=float).ravel()), dims=(3, 3))
    exact = (Fcf - ng.Id(3)) * X
    problem = GelProblem(mesh, BODY, [Clamp(ALL_FACES, exact), Bath(ALL_FACES, Constant(mu_bath))])
    if perturbed:
        problem.state.components[0].Set(exact)  # P2 holds the linear field exactly
        free = np.array(problem.space.FreeDofs(), dtype=bool)  # all interior: every face is clamped
        n_u = problem.space.components[0].ndof
        rng = np.random.default_rng(7)
        values = problem.state.vec.FV().NumPy()
        scale_u = np.linalg.norm(np.asarray(F) - np.eye(3)) * L_CUBE
        values[:n_u][free[:n_u]] += 1e-3 * scale_u * rng.uniform(-1, 1, free[:n_u].sum())
        values[n_u:][free[n_u:]] += 0.1 * rng.uniform(-1, 1, free[n_u:].sum()) / problem.mu_scale
        problem.previous.vec.data = problem.state.vec
    start_error = relative_l2(mesh, problem.displacement(), exact)
    assert start_error > (1e-4 if perturbed else 0.1)  # the interior really starts off the solution
    problem.advance(1e8 * tau_of(L_CUBE))
    return problem, mesh, exact


PATCH_STARTS = pytest.mark.parametrize("cells, perturbed", [(2, False), (3, True)], ids=["solver-start", "perturbed"])


@PATCH_STARTS
def test_patch_homogeneous_stretch(cells, perturbed):
    F = np.diag([1.05, 0.98, 1.02])
    mu_bath = MU0 + 2.0
    problem, mesh, exact = clamped_box(F, mu_bath, cells, perturbed)
    # Exact to round-off: P2 holds (F - I) X, and mu = mu_bath is a solution.  Measured
    # (solver start / perturbed): L2 error 5e-15 / 5e-14, J spread 5e-15 / 4e-14, mu error
    # 0 / 4e-14 relative; 1e-9 is the solver's tolerance.
    assert relative_l2(mesh, problem.displacement(), exact) < 1e-9
    J = at_qp(problem, problem.volume_ratio())
    assert J.max() - J.min() < 1e-9
    assert J.mean() == pytest.approx(np.linalg.det(F), rel=1e-9)
    mu = at_qp(problem, problem.chemical_potential())
    assert np.abs(mu - mu_bath).max() < 1e-9 * abs(mu_bath)
    # Uniform stress: the Cauchy stress equals the constitutive value at F everywhere
    # (|sigma| ~ 13.5 G here; measured rms deviation 5e-13 G / 6e-13 G).
    sigma = problem.cauchy_stress()
    J0 = np.linalg.det(F)
    p = fr.body_pressure(mu_bath, J0, chi=CHI, lambda_o=LAMBDA_O, omega=OMEGA, T=T)
    sigma_exact = G / LAMBDA_O * F @ F.T / J0 - p * np.eye(3)
    diff = sigma - ng.CF(tuple(sigma_exact.ravel()), dims=(3, 3))
    assert math.sqrt(problem.integrate(ng.InnerProduct(diff, diff)) / problem.volume()) < 1e-9 * G


@PATCH_STARTS
def test_patch_rigid_rotation_is_stress_free(cells, perturbed):
    theta = math.radians(30)
    axis = np.array([1.0, 2.0, 3.0]) / math.sqrt(14)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    R = np.eye(3) + math.sin(theta) * K + (1 - math.cos(theta)) * K @ K
    problem, mesh, exact = clamped_box(R, MU0, cells, perturbed)
    assert relative_l2(mesh, problem.displacement(), exact) < 1e-9  # measured 1.3e-15 / 3.3e-14
    sigma = problem.cauchy_stress()
    mean_abs_sigma = problem.integrate(ng.sqrt(ng.InnerProduct(sigma, sigma))) / problem.volume()
    # sigma = G/lambda_o (R R^T - I) + (G/lambda_o - p) I = 0 exactly; measured |sigma| = 7e-13 G /
    # 2e-11 G (round-off of p = (mu - dpsi/dc)/Omega, a difference of numbers of order
    # RT/Omega = 4e7 Pa = 4e3 G, and of Newton's last, quadratically small, correction).
    assert mean_abs_sigma < 1e-9 * G
    c = at_qp(problem, problem.concentration())
    c_o = fr.reference_concentration(LAMBDA_O, OMEGA)
    # The solvent content of the reference state: measured |c/c_o - 1| = 1e-14 / 3e-13 at the
    # quadrature points, 2e-14 in total; 1e-10 ~ Newton's tolerance on J (c/c_o - 1 = 1.4 (J - 1)).
    assert np.abs(c / c_o - 1).max() < 1e-10
    assert problem.total_solvent() == pytest.approx(c_o * L_CUBE**3, rel=1e-12, abs=0)


# --- 4: solvent mass balance --------------------------------------------------------------

STEPS_TAU = (0.02, 0.03, 0.05, 0.05, 0.1, 0.1, 0.15)


@pytest.mark.parametrize("formulation", ["u-mu", "u-p-mu"])
def test_mass_balance_prescribed_flux(formulation):
    """Flux q(t) (a hat in time) on xmax, no bath: backward Euler conserves exactly, so the
    change of total solvent is sum dt q(t_{n+1}) area.  In u–p–mu the constraint is weak, but
    its test functions hold the constants: the volume still follows the solvent exactly."""
    tau = tau_of(L_CUBE)
    q_peak = 2 * 0.01 * L_CUBE / (OMEGA * 0.5 * tau)  # about 1 % volume uptake in all
    q = PiecewiseLinear((0.0, 0.25 * tau, 0.5 * tau), (0.0, q_peak, 0.0))
    mesh = structured_box(L_CUBE, L_CUBE, L_CUBE, 2, 2, 2)
    problem = GelProblem(mesh, BODY, CORNER_SYMMETRY + [Flux("xmax", q)], formulation=formulation)
    N0, V0 = problem.total_solvent(), problem.volume()
    supplied = inflow = 0.0
    for step in STEPS_TAU:
        problem.advance(step * tau)
        supplied += step * tau * float(q(problem.time)) * L_CUBE**2
        inflow += problem.last_inflow
    uptake = problem.total_solvent() - N0
    assert (problem.volume() - V0) / V0 > 0.005  # a real uptake (measured 0.87 %)
    # The summed solvent residual vanishes to Newton's tolerance; measured relative
    # mismatch 1e-15.  1e-10 is the brief's bound (solver tolerance with a margin).
    assert uptake == pytest.approx(supplied, rel=1e-10, abs=0)
    assert inflow == pytest.approx(supplied, rel=1e-10, abs=0)
    # and the constraint J = 1 + Omega (c - c_o) ties the volume to it.
    assert problem.volume() - V0 == pytest.approx(OMEGA * supplied, rel=1e-10, abs=0)


@pytest.mark.parametrize("formulation", ["u-mu", "u-p-mu"])
def test_mass_balance_bath_reaction_flux(formulation):
    """Bath ramped by 3 J/mol on two faces: the total solvent change equals the summed
    reaction inflow problem.last_inflow (solvent balance residual at the bath DOFs)."""
    tau = tau_of(L_CUBE)
    mesh = structured_box(L_CUBE, L_CUBE, L_CUBE, 2, 2, 2)
    bath = PiecewiseLinear((0.0, 0.3 * tau), (MU0, MU0 + 3.0))
    problem = GelProblem(mesh, BODY, CORNER_SYMMETRY + [Bath("xmax|ymax", bath)], formulation=formulation)
    N0 = problem.total_solvent()
    inflows = []
    for step in STEPS_TAU:
        problem.advance(step * tau)
        inflows.append(problem.last_inflow)
    assert min(inflows) > 0  # solvent enters at every step
    # Measured relative mismatch 2e-16 (8e-15 before the set_time fix).
    assert problem.total_solvent() - N0 == pytest.approx(sum(inflows), rel=1e-10, abs=0)


# --- 5: dissipation ------------------------------------------------------------------------


def test_grand_potential_never_increases_in_constant_bath(cube):
    """Reference state put in a bath 0.5 J/mol higher: int(psi - mu_e c) is non-increasing."""
    tau = tau_of(L_CUBE)
    mu1 = MU0 + 0.5
    problem = cube(Constant(mu1), side=L_CUBE, body=BODY)
    values = [problem.grand_potential(mu1)]
    integrate(problem, 10 * tau, StepControl(dt_initial=0.002 * tau),
              on_step=lambda pr: values.append(pr.grand_potential(mu1)))
    values = np.array(values)
    scale = abs(values[0])  # |Gamma| ~ 5.9e-5 J; its round-off ~1e-20 J
    increments = np.diff(values)
    # Measured: every increment <= 0 (from -2.5e-11 J down to -1e-19 J, then exactly 0 at
    # equilibrium); round-off allowance 1e-12 |Gamma| = 6e-17 J.
    assert increments.max() <= 1e-12 * scale
    drop = values[0] - values[-1]
    assert drop > 1e-7 * scale  # a real relaxation (measured 7.5e-11 J = 1.3e-6 |Gamma|)
    # after 10 tau the cube has reached eq:chemeq2 (measured 3.5e-13; bound: Newton's tolerance)
    lam = (problem.volume() / L_CUBE**3) ** (1 / 3)
    assert lam == pytest.approx(swelling_stretch(mu1, lambda_o=LAMBDA_O, **MAT), rel=1e-9)


# --- 6: 3-D eighth disk vs axisymmetric section ----------------------------------------------

DISK_R, DISK_H = 0.5e-3, 0.5e-3  # radius, full thickness (m)
DISK_TAU = tau_of(DISK_H / 2)  # 989 s on the half thickness
# Bath mu0 -> mu0/2 with tau_ramp = 1 tau: slower than the 0.1-0.3 tau that Newton needs, so
# that the fields are smooth enough for a 15-tet eighth disk to mean something.
DISK_RAMP_TAU = 1.0
# (dt, until) in tau: one time grid for both models, so that they differ in space only.
DISK_GRID_TAU = ((0.01, 0.1), (0.05, 1.0), (0.1, 2.0), (0.5, 4.0), (4.0, 40.0))
DISK_OUT_TAU = (0.5, 1.0, 2.0, 4.0)


def disk_history(disk, axisymmetric, maxh):
    """V(t)/V0 at DISK_OUT_TAU and the final lambda = (V/V0)^(1/3) of the swelling disk (the
    ``disk`` fixture: bath on top and rim)."""
    problem = disk(Exponential(MU0, MU0 / 2, DISK_RAMP_TAU * DISK_TAU), radius=DISK_R, thickness=DISK_H, maxh=maxh,
                   axisymmetric=axisymmetric, body=BODY)
    exact_volume = math.pi * DISK_R**2 * DISK_H / (2 if axisymmetric else 8)
    V0 = problem.volume()
    assert V0 == pytest.approx(exact_volume, rel=1e-3)  # rim curved to order 2
    grid, t = [], 0.0
    for dt, until in DISK_GRID_TAU:
        while t < until - 1e-9:
            t += dt
            grid.append(t * DISK_TAU)
    out = {}

    def record(pr):
        for t_out in DISK_OUT_TAU:
            if abs(pr.time - t_out * DISK_TAU) < 1e-6 * DISK_TAU:
                out[t_out] = pr.volume() / V0

    # integrate lands on every grid time; a failed step is cut and then re-grown (easy = 100).
    integrate(problem, grid[-1], StepControl(dt_initial=DISK_GRID_TAU[0][0] * DISK_TAU, growth=2.0, easy=100),
              stops=grid, on_step=record)
    assert sorted(out) == list(DISK_OUT_TAU)
    return out, (problem.volume() / V0) ** (1 / 3)


@pytest.mark.slow  # a 3-D disk to 40 tau (test_axisymmetric_vs_3d compares the models cheaply)
def test_eighth_disk_agrees_with_axisymmetric_section(disk):
    """Disk R = 0.5 mm, thickness 0.5 mm, bath on top and rim: the 1/8 3-D model (maxh =
    0.25 mm, 15 curved tets) and the axisymmetric section (maxh = 0.0625 mm, 70 triangles).

    Measured (V/V0 - 1 at 0.5, 1, 2, 4 tau):
      3-D  maxh 0.25 mm: 0.07238 0.14900 0.25486 0.32940
      axi  maxh 0.0625 : 0.06905 0.14466 0.25114 0.32806
      axi  maxh 0.03   : 0.06842 0.14393 0.25057 0.32787   (converged to ~0.1 %)
    so V/V0 agree within 0.31 %, 0.38 %, 0.30 %, 0.10 % (bound: 1 %), and the uptakes V/V0 - 1
    within 4.8 %, 3.0 %, 1.5 %, 0.41 %: the 3-D coarse-mesh error (one tet through the half
    thickness), which shrinks only slowly with maxh on Netgen's unstructured tets (3 % left at
    maxh 0.09 mm, 290 tets, too slow for this suite).  The uptake bound of 10 % still
    catches any O(10 %) inconsistency in the transport of either model (a mobility, a
    weight, a hoop term)."""
    lam_exact = swelling_stretch(MU0 / 2, lambda_o=LAMBDA_O, **MAT)
    full, lam_3d = disk_history(disk, False, 0.25e-3)
    axi, lam_ax = disk_history(disk, True, 0.0625e-3)
    # Both end in eq:chemeq2 (homogeneous end state, exact up to Newton's tolerance and the
    # rest of the ramp, exp(-40) ~ 4e-18; measured 2e-13 (3-D), 9e-13 (axisymmetric)).
    assert lam_3d == pytest.approx(lam_exact, rel=1e-6)
    assert lam_ax == pytest.approx(lam_exact, rel=1e-6)
    for t_out in DISK_OUT_TAU:
        assert full[t_out] == pytest.approx(axi[t_out], rel=0.01), t_out
        assert full[t_out] - 1 == pytest.approx(axi[t_out] - 1, rel=0.10), t_out
    assert full[4.0] - 1 == pytest.approx(axi[4.0] - 1, rel=0.02)  # measured 0.41 %


# --- 7: early-time sqrt(t) law -------------------------------------------------------------


def test_early_uptake_follows_slab_solution():
    """1 mm bar on rollers, bath 0.5 J/mol above the reference on xmax: uptake
    N(t)/N_inf follows the linear consolidation series and grows like sqrt(t)."""
    L = 1.0e-3
    tau = L**2 / C_V
    dmu = 0.5
    mesh = structured_box(L, L / 20, L / 20, 20, 1, 1)
    bcs = [Symmetry("xmin", "x"), Symmetry("ymin|ymax", "y"), Symmetry("zmin|zmax", "z"),
           Bath("xmax", Constant(MU0 + dmu))]
    problem = GelProblem(mesh, BODY, bcs)
    N0, V0 = problem.total_solvent(), problem.volume()
    dJ = dmu / oedometric_potential_slope(lambda_o=LAMBDA_O, **MAT)
    N_inf = dJ / OMEGA * V0
    times, uptake = [], []
    dt = 0.004 * tau
    for _ in range(25):  # to 0.1 tau
        problem.advance(dt)
        times.append(problem.time)
        uptake.append((problem.total_solvent() - N0) / N_inf)
    times, uptake = np.array(times), np.array(uptake)
    assert times[-1] == pytest.approx(0.1 * tau, rel=1e-12)
    window = times >= 0.03 * tau * (1 - 1e-9)
    exact = slab_uptake_fraction(times[window], L, C_V)
    # Measured: max deviation 1.1 % (at 0.03 tau: 3.5 elements in the diffusion length and
    # backward Euler's lag); 3 % is the brief's bound for this coarse run.
    assert np.abs(uptake[window] / exact - 1).max() < 0.03
    ratio = uptake[window] / np.sqrt(times[window] / tau)
    assert ratio.max() / ratio.min() - 1 < 0.03  # measured 0.94 %
    # and the constant is the analytic 2/sqrt(pi) (measured within 1.2 %).
    assert ratio.mean() == pytest.approx(2 / math.sqrt(math.pi), rel=0.03)


# --- 8: bad input, failure ----------------------------------------------------------------


def test_unknown_boundary_is_a_mesh_error_naming_it():
    mesh = structured_box(1.0, 1.0, 1.0, 1, 1, 1)
    with pytest.raises(MeshError, match="no_such_face"):
        GelProblem(mesh, BODY, [Bath("xmax|no_such_face", Constant(MU0))])
    with pytest.raises(MeshError, match="'xsym'"):
        GelProblem(mesh, BODY, [Symmetry("xsym", "x")])


@pytest.mark.parametrize("key, value", [("G", -1.0e4), ("G", 0.0), ("D", -1e-9), ("lambda_o", 0.9),
                                        ("G", float("nan"))])
def test_bad_body_material_is_a_config_error(key, value):
    kwargs = dict(G=G, lambda_o=LAMBDA_O, D=D)
    kwargs[key] = value
    with pytest.raises(ConfigError, match=key):
        BodyMaterial(**kwargs)


def absurd_jump_problem(cube):
    """Reference state; at t_jump the bath jumps by +5000 J/mol (beyond the largest free-
    swelling potential: no state can follow it)."""
    tau = tau_of(L_CUBE)
    t_jump = 0.05 * tau
    problem = cube(Steps((0.0, t_jump), (MU0, MU0 + 5000.0)), side=L_CUBE, n=1, body=BODY)
    return problem, tau, t_jump


def run_to_failure(problem, tau):
    saved = {}

    def record(pr):
        saved["time"] = pr.time
        saved["state"] = pr.state.vec.FV().NumPy().copy()

    with pytest.raises(ConvergenceError, match="could not be made to converge"):
        integrate(problem, tau, StepControl(dt_initial=0.02 * tau, max_cuts=2), on_step=record)
    return saved


def test_unconvergeable_step_leaves_the_last_converged_time_and_state(cube):
    problem, tau, t_jump = absurd_jump_problem(cube)
    saved = run_to_failure(problem, tau)
    assert 0 < saved["time"] < t_jump
    assert problem.time == saved["time"]
    # bit for bit: u and mu (before the set_time fix in 524b8a5 the mu DOFs off the bath came
    # back zeroed)
    np.testing.assert_array_equal(problem.state.vec.FV().NumPy(), saved["state"])


# --- boundary data must touch only their own DOFs -----------------------------------------


def test_two_baths_each_prescribe_their_own_value():
    mesh = structured_box(L_CUBE, L_CUBE, L_CUBE, 2, 2, 2)
    baths = [Bath("xmax", Constant(MU0 + 0.5)), Bath("ymax", Constant(MU0 - 0.5))]
    problem = GelProblem(mesh, BODY, CORNER_SYMMETRY + baths)
    before = problem.chemical_potential()(mesh(L_CUBE / 4, L_CUBE / 4, L_CUBE / 4))
    problem.set_time(0.0)
    mu = problem.chemical_potential()
    # a point of each bath face away from their common edge, and an interior point
    assert mu(mesh(L_CUBE, L_CUBE / 4, L_CUBE / 2)) == pytest.approx(MU0 + 0.5, rel=1e-12)
    assert mu(mesh(L_CUBE / 4, L_CUBE, L_CUBE / 2)) == pytest.approx(MU0 - 0.5, rel=1e-12)
    assert mu(mesh(L_CUBE / 4, L_CUBE / 4, L_CUBE / 4)) == pytest.approx(before, rel=1e-12)


def test_two_clamps_each_prescribe_their_own_value():
    mesh = structured_box(L_CUBE, L_CUBE, L_CUBE, 1, 1, 1)
    problem = GelProblem(mesh, BODY, [Clamp("xmin", (1e-6, 0.0, 0.0)), Clamp("xmax", (2e-6, 0.0, 0.0))])
    u = problem.displacement()
    assert u(mesh(0.0, L_CUBE / 2, L_CUBE / 2))[0] == pytest.approx(1e-6, rel=1e-12)
    assert u(mesh(L_CUBE, L_CUBE / 2, L_CUBE / 2))[0] == pytest.approx(2e-6, rel=1e-12)


def test_a_step_history_jumps_after_the_step_that_lands_on_it():
    """Backward Euler reads the data at the end of a step; a temperature that jumps at
    t = 10 s is 298 K for the step (0, 10] and 303 K for the next (drug release's on-off mode)."""
    mesh = structured_box(L_CUBE, L_CUBE, L_CUBE, 1, 1, 1)
    problem = GelProblem(mesh, BODY, CORNER_SYMMETRY + [Bath("xmax", Constant(MU0))],
                         temperature=Steps((0.0, 10.0), (298.0, 303.0)))
    problem.advance(10.0)
    assert problem.laws.T.Get() == 298.0
    problem.advance(1.0)
    assert problem.laws.T.Get() == 303.0
