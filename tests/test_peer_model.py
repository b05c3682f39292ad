"""The open peer's equations as options: the mobility in the current metric and
the compressible gel of :mod:`gelsurf.compressible` (neo-Hookean network, bulk modulus K).
Checked against the algebra of free swelling, its incompressible limit, the solvent balance,
and the tangent's mobility block under a homogeneous stretch."""

import math

import ngsolve as ng
import numpy as np
import pytest
from scipy.optimize import brentq

from gelsurf import compressible as cm
from gelsurf import direct
from gelsurf.body import BodyMaterial
from gelsurf.boundary import Bath, Symmetry
from gelsurf.errors import ConfigError
from gelsurf.flory_rehner import R_GAS, mixing_potential
from gelsurf.geometry import structured_box
from gelsurf.history import Constant, Exponential
from gelsurf.membrane import Membrane
from gelsurf.problem import GelProblem
from gelsurf.stepping import StepControl, integrate

G, K, CHI, OMEGA, D, T = 1e6, 1e9, 0.1, 1e-4, 5e-9, 298.0  # the peer's gel (gel2-cube.md)
LAMBDA_O = 0.999 ** (-1 / 3)
SIDE = 2.5e-4
CORNER = [Symmetry("xmin", "x"), Symmetry("ymin", "y"), Symmetry("zmin", "z")]


def peer_body(**kw):
    return BodyMaterial(G=G, lambda_o=LAMBDA_O, D=D, omega=OMEGA, chi=CHI, **{"mobility": "current", "bulk_modulus": K,
                                                                             **kw})


def test_free_swelling_balances_stress_and_potential():
    mu_e = -300.0
    lam, c = cm.free_swelling(mu_e, G=G, chi=CHI, K=K, omega=OMEGA, T=T)
    J, xi = lam**3, OMEGA * c
    assert G * (lam**2 - 1) + K * (1 + xi) * math.log(J / (1 + xi)) == pytest.approx(0, abs=1e-6 * G)
    assert cm.chemical_potential(J, c, chi=CHI, K=K, omega=OMEGA, T=T) == pytest.approx(mu_e, abs=1e-9 * R_GAS * T)
    # pure solvent: V/L^3 = 5.50, as gel2-cube.md reports for the peer's model
    assert cm.free_swelling(0.0, G=G, chi=CHI, K=K, omega=OMEGA, T=T)[0] ** 3 == pytest.approx(5.502, abs=1e-3)


def test_incompressible_limit_is_the_neo_hookean_swelling_equation():
    """K -> oo: J_e -> 1 and mu = RT mix(lambda^3 - 1) + Omega G (lambda^2 - 1)/lambda^3, a
    scalar equation solved on its own here."""
    mu_e = -100.0
    limit = brentq(lambda s: R_GAS * T * mixing_potential(s**3 - 1, CHI) + OMEGA * G * (s**2 - 1) / s**3 - mu_e,
                   1 + 1e-9, 10.0, xtol=1e-15)
    stretches = [cm.free_swelling(mu_e, G=G, chi=CHI, K=k, omega=OMEGA, T=T)[0] for k in (1e8, 1e9, 1e10)]
    errors = [abs(s / limit - 1) for s in stretches]
    assert errors[2] < 1e-3 and errors[0] / errors[1] == pytest.approx(10, rel=0.05)  # O(G/K)
    assert errors[1] / errors[2] == pytest.approx(10, rel=0.05)


@pytest.fixture(scope="module")
def swollen(cube):
    """A small 1/8 cube (the ``cube`` fixture) of the peer's gel driven from its initial state
    to a bath of -300 J/mol, recording the solvent entering through the bath."""
    mu0 = cm.bath_potential(LAMBDA_O, chi=CHI, T=T)
    p = cube(Exponential(mu0, -300.0, 1.0), side=SIDE, body=peer_body())
    start = p.total_solvent()
    inflow = [0.0]
    integrate(p, 2000.0, StepControl(dt_initial=0.05), on_step=lambda q: inflow.append(inflow[-1] + q.last_inflow))
    return p, start, inflow[-1]


def test_initial_state_is_the_peers(swollen):
    p = swollen[0]
    assert p.mu_initial == pytest.approx(R_GAS * T * (math.log(1 - 0.999) + 0.999 + CHI * 0.999**2), rel=1e-12)
    assert swollen[1] == pytest.approx((1 / 0.999 - 1) / OMEGA * SIDE**3, rel=1e-12)  # c0 = (1/phi0 - 1)/Omega


def test_cube_reaches_the_free_swelling_state_of_the_algebra(swollen):
    p = swollen[0]
    lam, c = cm.free_swelling(-300.0, G=G, chi=CHI, K=K, omega=OMEGA, T=T)
    assert p.volume() / SIDE**3 == pytest.approx(lam**3, rel=1e-9)  # P2 holds the homogeneous state exactly
    assert p.total_solvent() / SIDE**3 == pytest.approx(c, rel=1e-9)
    assert lam**3 > 1.5  # it did swell


def test_solvent_that_entered_is_the_solvent_gained(swollen):
    p, start, inflow = swollen
    assert p.total_solvent() - start == pytest.approx(inflow, rel=1e-9)


def test_current_metric_divides_the_mobility_by_the_squared_stretch():
    """At u = (lambda - 1) x the tangent's mu-mu block (all of it from the mobility term) with
    c D/RT C^-1 is the referential block divided by lambda^2."""
    lam = 1.3
    blocks = []
    for mobility in ("reference", "current"):
        body = BodyMaterial(G=1e4, lambda_o=1.5, D=1e-9, mobility=mobility)
        p = GelProblem(structured_box(1e-3, 1e-3, 1e-3, 2, 2, 2), body, CORNER + [Bath("xmax", Constant(-50.0))])
        p.state.components[0].Set(ng.CF(((lam - 1) * ng.x, (lam - 1) * ng.y, (lam - 1) * ng.z)))
        p.form.AssembleLinearization(p.state.vec)
        rows, cols, values = p.form.mat.COO()
        n_u = p.space.components[0].ndof
        mu = (np.asarray(rows) >= n_u) & (np.asarray(cols) >= n_u)
        blocks.append(dict(zip(zip(np.asarray(rows)[mu], np.asarray(cols)[mu]), np.asarray(values)[mu])))
    reference, current = blocks
    assert reference.keys() == current.keys()
    scale = max(abs(v) for v in reference.values())
    assert max(abs(current[k] - reference[k] / lam**2) for k in reference) < 1e-12 * scale
    assert scale > 0


def test_bad_options_are_one_clear_error():
    with pytest.raises(ConfigError, match=r"body\.mobility = 'spatial' is not one of 'reference', 'current'"):
        peer_body(mobility="spatial")
    with pytest.raises(ConfigError, match=r"body\.bulk_modulus = -1\.0 must be > 0 Pa"):
        peer_body(bulk_modulus=-1.0)
    mesh = structured_box(SIDE, SIDE, SIDE, 1, 1, 1)
    membrane = Membrane("xmax", Gs=1e4, lambda_so=1.2, h=1e-6, Ds=1e-9, omega=OMEGA, chi_s=0.2)
    with pytest.raises(ConfigError, match=r"incompressible constituents \(body\.bulk_modulus = inf\)"):
        GelProblem(mesh, peer_body(), CORNER, membrane=membrane)
    with pytest.raises(ConfigError, match="solver 'iterative' is built for the paper's incompressible constituents"):
        GelProblem(mesh, peer_body(), CORNER, solver="iterative")
    assert isinstance(GelProblem(mesh, peer_body(), CORNER, solver="auto").linear_solver, direct.Direct)
