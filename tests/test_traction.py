"""The Traction boundary condition (dead load per unit reference area, `eq:balforcesweak`)
against drained uniaxial equilibrium solved as scalar algebra from `eq:constbody`.

A bar [0, L] x [0, L/4] x [0, L/4] (4 x 1 x 1 cells) on rollers at xmin, in a bath at the
reference potential mu0 on xmax, loaded on xmax by ``(t, 0, 0) * scale(time)`` with the
scale ramped 0 -> 1 over 0.2 tau (tau = L^2/c_v), and run to 100 tau with steps of up to
10 tau.  Backward Euler damps the slowest mode (rate pi^2/(4 tau)) only by 1/(1 + 2.47 dt/tau)
per step, 0.04 per 10-tau step, not by exp(-24.7): measured, the confined end displacement
is still 5e-9 (relative) off at 30 tau, 5e-12 at 60 tau.  The drained state is homogeneous
(mu = mu0 everywhere), F = diag(l, m, m), which P2 displacements hold exactly, so the FE
state must match the algebra up to Newton's (quadratically converged) last error.
Measured at 100 tau: J and mu within 3e-15 and 1e-15 relative, u_x at x = L within 7e-12
(confined, where l - 1 ~ 1e-3) / 1.3e-13 (free) of (l - 1) L, stresses within 5e-13 G.

* laterally confined (rollers also on ymin/ymax, zmin/zmax): m = 1, J = l, and from
  eq:constbody (p J F^-T has xx entry p J/l = p)
      S_xx = G/lambda_o l - p = t,     mu0 = RT mixing_potential(lambda_o^3 l - 1, chi) + Omega p,
  one equation in l.  Tension swells, compression (t < 0) deswells.  The drained confined
  gel is stiff (oedometric modulus ~ 4 MPa), so a few kPa strain it by ~1e-3.
* laterally free (rollers on ymin, zmin only): S_yy = m (G/lambda_o - p l) = 0 gives
  p = G/(lambda_o l) and m^2 = l^2 - t lambda_o l/G; again one equation in l.  The
  drained free gel is soft (strains ~10 % at 2 kPa, so this case is properly nonlinear),
  and the loaded face changes its area by m^2 - 1 = -/+10 %: a load per *current* area
  would change l - 1 by -11 % / +9 %, so this case also tells the dead load from a
  follower load, which the confined case (face area unchanged) cannot.

Material as in test_fe_body (the paper's table).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from gelsurf import flory_rehner as fr
from gelsurf.body import BodyMaterial
from gelsurf.boundary import Bath, Symmetry, Traction
from gelsurf.equilibrium import bath_potential
from gelsurf.geometry import structured_box
from gelsurf.history import Constant, PiecewiseLinear
from gelsurf.linear_poroelasticity import consolidation_coefficient, oedometric_potential_slope
from gelsurf.problem import GelProblem
from gelsurf.stepping import StepControl, integrate

G, CHI, LAMBDA_O, OMEGA, T, D = 1.0e4, 0.2, 1.5, 6.0e-5, 298.0, 1.0e-9
MAT = dict(G=G, chi=CHI, omega=OMEGA, T=T)
MU0 = bath_potential(LAMBDA_O, **MAT)
C_V = consolidation_coefficient(lambda_o=LAMBDA_O, D=D, **MAT)
BODY = BodyMaterial(G=G, lambda_o=LAMBDA_O, D=D, omega=OMEGA, chi=CHI)
RT = fr.R_GAS * T
L = 1.0e-3
TAU = L**2 / C_V  # 1.6e4 s
RAMP = 0.2 * TAU
T_END = 100 * TAU  # ~27 steps
# p = (mu - dpsi/dc)/Omega, so a mu error at Newton's 1e-9 RT would move the stresses by
# 1e-9 RT/Omega = 4e-6 G: hence 1e-5 G (as in test_fe_body).
STRESS_TOL = 1e-5 * G
# Both brackets hold a single sign change for |t| <= 5 kPa (confined) / 2 kPa (free);
# the residuals are finite on them (xi > 0, m^2 > 0).
BRACKET = (0.8, 1.25)


def confined_stretch(t):
    """Axial stretch l of the drained laterally confined bar under dead load t (Pa)."""

    def residual(l):
        p = G / LAMBDA_O * l - t  # S_xx = t
        return RT * fr.mixing_potential(LAMBDA_O**3 * l - 1, CHI) + OMEGA * p - MU0

    return brentq(residual, *BRACKET, xtol=1e-15, rtol=1e-15)


def free_stretches(t):
    """(l, m): axial and lateral stretch of the drained laterally free bar under dead load t."""

    def lateral(l):
        return math.sqrt(l**2 - t * LAMBDA_O * l / G)  # S_xx = t with p from S_yy = 0

    def residual(l):
        p = G / (LAMBDA_O * l)  # S_yy = S_zz = 0
        return RT * fr.mixing_potential(LAMBDA_O**3 * l * lateral(l) ** 2 - 1, CHI) + OMEGA * p - MU0

    l = brentq(residual, *BRACKET, xtol=1e-15, rtol=1e-15)
    return l, lateral(l)


def loaded_bar(t, *, confined):
    mesh = structured_box(L, L / 4, L / 4, 4, 1, 1)
    rollers = [Symmetry("xmin", "x"), Symmetry("ymin|ymax" if confined else "ymin", "y"),
               Symmetry("zmin|zmax" if confined else "zmin", "z")]
    load = Traction("xmax", (t, 0.0, 0.0), scale=PiecewiseLinear((0.0, RAMP), (0.0, 1.0)))
    problem = GelProblem(mesh, BODY, rollers + [Bath("xmax", Constant(MU0)), load])
    assert problem.mu_initial == pytest.approx(MU0, rel=1e-14)  # starts in equilibrium, unloaded
    integrate(problem, T_END, StepControl(dt_initial=0.01 * TAU, dt_max=10 * TAU), stops=(RAMP,))
    assert problem.time == pytest.approx(T_END, rel=1e-12)
    return problem, mesh


# vertices, an edge midpoint and the centre of the loaded face; a point inside an element
FACE_POINTS = [(L, y, z) for y in (0.0, L / 8, L / 4) for z in (0.0, L / 4)] + [(L, L / 8, L / 8)]
SAMPLE = (0.37 * L, 0.11 * L, 0.17 * L)


def check_end_state(problem, mesh, t, l, m, p):
    """Displacement (F - I) X on the loaded face, uniform J and mu, and the Cauchy stress
    S F^T/J = G/lambda_o F F^T/J - p I at SAMPLE; its xx entry is the load t l/J."""
    u = problem.displacement()
    for X in FACE_POINTS:
        ux, uy, uz = u(mesh(*X))
        assert ux == pytest.approx((l - 1) * L, rel=1e-8), X
        assert uy == pytest.approx((m - 1) * X[1], rel=1e-8, abs=1e-12 * L), X
        assert uz == pytest.approx((m - 1) * X[2], rel=1e-8, abs=1e-12 * L), X
    J_exact = l * m * m
    J = problem.sampler.at_quadrature_points(problem.volume_ratio())
    assert np.abs(J / J_exact - 1).max() < 1e-9
    mu = problem.sampler.at_quadrature_points(problem.chemical_potential())
    assert np.abs(mu - MU0).max() < 1e-9 * abs(MU0)
    sigma = np.array(problem.cauchy_stress()(mesh(*SAMPLE))).reshape(3, 3)
    sigma_exact = G / LAMBDA_O * np.diag([l * l, m * m, m * m]) / J_exact - p * np.eye(3)
    assert sigma_exact[0, 0] == pytest.approx(t * l / J_exact, rel=1e-12)  # the algebra's own check
    assert np.abs(sigma - sigma_exact).max() < STRESS_TOL
    return sigma


@pytest.mark.parametrize("t", [3.0e3, -5.0e3], ids=["tension", "compression"])
def test_confined_bar_under_dead_load_matches_drained_algebra(t):
    l = confined_stretch(t)
    assert (l - 1) * t > 0  # tension swells, compression deswells
    # the small-strain limit is linear_poroelasticity's oedometric slope,
    # l - 1 ~ Omega t/(dmu/dJ): measured 0.15 % / 0.24 % off (the nonlinearity)
    assert l - 1 == pytest.approx(OMEGA * t / oedometric_potential_slope(lambda_o=LAMBDA_O, **MAT), rel=0.01)
    problem, mesh = loaded_bar(t, confined=True)
    # measured |u_x/((l - 1) L) - 1| = 7e-12 (l - 1 is ~1e-3, so l itself matches to ~1e-14)
    sigma = check_end_state(problem, mesh, t, l, 1.0, G / LAMBDA_O * l - t)
    # J/l = 1: the true axial stress is the dead load itself (measured |sigma_xx/t - 1| <= 9e-13)
    assert abs(sigma[0, 0] - t) < STRESS_TOL


@pytest.mark.parametrize("t", [2.0e3, -2.0e3], ids=["tension", "compression"])
def test_free_bar_under_dead_load_is_per_reference_area(t):
    l, m = free_stretches(t)
    assert (l - 1) * t > 0 and (m - 1) * t < 0  # Poisson contraction / expansion
    assert abs(m * m - 1) > 0.05  # the loaded face really changes its area
    problem, mesh = loaded_bar(t, confined=False)
    sigma = check_end_state(problem, mesh, t, l, m, G / (LAMBDA_O * l))
    # uniaxial: the lateral stresses vanish; sigma_xx = t l/J = t/m^2 (true stress on the
    # shrunk or widened face)
    assert abs(sigma[1, 1]) < STRESS_TOL and abs(sigma[2, 2]) < STRESS_TOL
    assert abs(sigma[0, 0] - t / m**2) < STRESS_TOL
