"""Directional dry friction (docs/theory.md#directional-friction): the active set's stick reactions, the ratchet's
inch-worm advance under a swelling cycle, and the zero advance of symmetric friction."""

import math

import pytest

from gelsurf import geometry
from gelsurf.body import BodyMaterial
from gelsurf.boundary import Bath, DirectionalFriction, EdgeSupport, Symmetry, Traction
from gelsurf.equilibrium import bath_potential, swelling_stretch
from gelsurf.errors import ConfigError
from gelsurf.friction import BACKWARD, FORWARD, STICK
from gelsurf.history import Constant, PiecewiseLinear
from gelsurf.problem import GelProblem
from gelsurf.stepping import StepControl, integrate

L, B, H = 4e-3, 0.5e-3, 1e-3
G, LAMBDA_O, OMEGA, T = 1e4, 1.5, 6e-5, 298.0
EDGES = ("contact_posterior", "contact_anterior")


def _body(D=1e-6):
    return BodyMaterial(G=G, lambda_o=LAMBDA_O, D=D, omega=OMEGA, chi=0.2)


def _supports():
    return [Symmetry("side_front", "y")] + [EdgeSupport(e, "z") for e in EDGES]


@pytest.fixture(scope="module")
def mesh():
    return geometry.beam(L, B, H, maxh=5e-4)


def _positions(problem):
    return tuple(problem.contacts.position(e) for e in EDGES)


def _swelling_cycle(mesh, forward, backward, viscosity=0.0, formulation="u-mu"):
    """Swell the beam in a bath raised from mu_0 to mu_1 over 1000 s, held, then lowered
    back and held: each hold lets it reach the equilibrium (to ~1e-12 in strain).  Returns the
    stretch of mu_1, the edge positions when swollen and at the end, the problem."""
    mu0 = bath_potential(LAMBDA_O, G=G, chi=0.2, omega=OMEGA, T=T)
    mu1 = 0.5 * mu0  # a wetter bath: the beam swells
    bath = PiecewiseLinear((0.0, 1e3, 2e3, 3e3, 4e3), (mu0, mu1, mu1, mu0, mu0))
    frictions = [DirectionalFriction(e, forward, backward, viscosity=viscosity) for e in EDGES]
    problem = GelProblem(mesh, _body(), _supports() + frictions + [Bath("anterior|posterior|side_back|top|bottom",
                                                                        bath)], formulation=formulation)
    marks = {}
    integrate(problem, 4e3, StepControl(dt_initial=100.0, dt_max=100.0), stops=(1e3, 2e3, 3e3),
              on_step=lambda p: marks.setdefault(round(p.time), _positions(p)))
    stretch = swelling_stretch(mu1, G=G, chi=0.2, lambda_o=LAMBDA_O, omega=OMEGA, T=T)
    return stretch, marks[2000], marks[4000], problem


@pytest.mark.parametrize("formulation", ["u-mu", "u-p-mu"])
def test_ratchet_swelling_cycle_advances_by_the_stretch(mesh, formulation):
    """Ratchet (forward free, backward blocked): while the beam swells its posterior edge
    holds and the anterior slides forward by (lambda - 1) L; while it deswells the
    anterior holds and the posterior follows: one cycle advances it by (lambda - 1) L (in
    either formulation)."""
    stretch, swollen, back, problem = _swelling_cycle(mesh, 0.0, math.inf, formulation=formulation)
    assert stretch > 1.05
    assert swollen[0] == pytest.approx(0.0, abs=1e-9 * L)
    assert swollen[1] == pytest.approx(stretch * L, rel=1e-7)
    assert back[0] == pytest.approx((stretch - 1) * L, rel=1e-6)
    assert back[1] == pytest.approx(stretch * L, rel=1e-7)
    assert problem.contacts.states in ([STICK, STICK], [FORWARD, STICK])


@pytest.mark.slow  # a second swelling cycle (the ratchet's stays fast)
def test_symmetric_friction_gives_no_advance(mesh):
    """Equal forward and backward friction: both edges slide apart and back together by
    equal amounts (the viscous regularisation makes that unique), so the beam does not
    move; the friction force compresses it a little while it swells."""
    stretch, swollen, back, _ = _swelling_cycle(mesh, 1e-3 * G * H, 1e-3 * G * H, viscosity=1e-3 * G * H)
    assert swollen[1] - swollen[0] == pytest.approx(stretch * L, rel=1e-2)
    assert (swollen[0] + swollen[1]) / 2 == pytest.approx(L / 2, abs=1e-9 * L)
    assert (back[0] + back[1]) / 2 == pytest.approx(L / 2, abs=1e-9 * L)
    assert swollen[0] < -0.01 * L  # it did slide


@pytest.mark.parametrize("direction, forward, backward", [(1.0, 5.0, math.inf), (-1.0, 0.0, 5.0)])
def test_sticking_edge_carries_the_load(mesh, direction, forward, backward):
    """A beam held in x only by its posterior friction edge, pulled (or pushed) along x
    by a dead load on its anterior face smaller than the edge's friction: the edge
    sticks and its reaction balances the load exactly (global force balance)."""
    traction = direction * 1.0  # Pa on the anterior face, area B H: 5e-7 N against >= 2.5e-3 N
    friction = DirectionalFriction("contact_posterior", forward, backward)
    problem = GelProblem(mesh, _body(), _supports() + [friction, Traction("anterior", (traction, 0.0, 0.0))],
                         tolerance=1e-11)
    integrate(problem, 10.0, StepControl(dt_initial=10.0))
    edge = problem.contacts.edges[0]
    assert edge.state == STICK
    assert problem.contacts.position("contact_posterior") == pytest.approx(0.0, abs=1e-15)
    assert problem.contacts.reaction(edge) == pytest.approx(-traction * B * H, rel=1e-6)


@pytest.mark.parametrize("kwargs", [dict(forward=-1.0, backward=1.0), dict(forward=math.inf, backward=1.0),
                                    dict(forward=0.0, backward=1.0, viscosity=math.nan),
                                    dict(forward=0.0, backward=1.0, axis="q")])
def test_bad_friction_is_refused(kwargs):
    with pytest.raises(ConfigError, match="friction"):
        DirectionalFriction("contact_posterior", **kwargs)


def test_friction_on_a_missing_edge_is_refused(mesh):
    from gelsurf.errors import MeshError

    with pytest.raises(MeshError, match="contact_middle"):
        GelProblem(mesh, _body(), _supports() + [DirectionalFriction("contact_middle", 0.0, math.inf)])


def test_constant_bath_keeps_every_edge_sticking(mesh):
    mu0 = bath_potential(LAMBDA_O, G=G, chi=0.2, omega=OMEGA, T=T)
    frictions = [DirectionalFriction(e, 0.0, math.inf) for e in EDGES]
    problem = GelProblem(mesh, _body(), _supports() + frictions + [Bath("top", Constant(mu0))])
    integrate(problem, 100.0, StepControl(dt_initial=50.0))
    assert problem.contacts.states == [STICK, STICK]
    assert _positions(problem) == pytest.approx((0.0, L), abs=1e-12)
    assert BACKWARD not in problem.contacts.states
