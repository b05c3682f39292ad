"""Second order in time: ``time_scheme="sdirk2"`` (Alexander's two-stage L-stable
SDIRK) converges at order 2 where backward Euler converges at order 1, keeps the solvent
balance exact, and with a time tolerance steps by its error estimate, the error falling
with the tolerance.  The gel is the open peer's (benchmarks/gel2_cube.py), 2 x 2 x 2 boxes,
swelling from nearly dry for 1000 s."""

import importlib.util
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from gelsurf.boundary import DirectionalFriction
from gelsurf.errors import ConfigError, ConvergenceError
from gelsurf.newton import Tangent
from gelsurf.problem import GelProblem
from gelsurf.schemes import NEWTON_SHARE, NEWTON_TOLERANCE, StepTooLarge, newton_tolerance
from gelsurf.stepping import StepControl, integrate

_spec = importlib.util.spec_from_file_location("gel2_cube",
                                               Path(__file__).resolve().parents[1] / "benchmarks" / "gel2_cube.py")
gel2 = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(gel2)

T_END = 1000.0


def swell(scheme, dt=None, tolerance=None, peer_model=True):
    """(V/L^3 at T_END, solvent gained / solvent that entered - 1, accepted steps): on a grid of
    ``dt`` steps, or from dt = 1 s by the error estimate under ``tolerance``."""
    base = gel2.problem(boxes=2, peer_model=peer_model)
    p = GelProblem(base.mesh, base.body, base.bcs, tolerance=gel2.TOLERANCE, time_scheme=scheme,
                   time_tolerance=tolerance)
    start, inflow = p.total_solvent(), [0.0]
    record = lambda q: inflow.append(inflow[-1] + q.last_inflow)  # noqa: E731
    if tolerance is None:
        grid = dt * np.arange(1, round(T_END / dt))
        stats = integrate(p, T_END, StepControl(dt_initial=dt, dt_max=dt), restarts=grid, on_step=record)
    else:
        stats = integrate(p, T_END, StepControl(dt_initial=1.0), on_step=record)
    return p.volume() / gel2.SIDE**3, (p.total_solvent() - start) / inflow[-1] - 1, stats.steps


@pytest.fixture(scope="module")
def reference():
    return swell("sdirk2", dt=6.25)[0]


@pytest.mark.parametrize("scheme, order", [("euler", 1), ("sdirk2", 2)])
def test_order_of_convergence_in_time(reference, scheme, order):
    """Errors at dt = 200, 100, 50 s against sdirk2 at 6.25 s (whose own error is below 1e-6
    of the errors measured here): each halving divides them by 2^order (measured: euler 1.8,
    1.9; sdirk2 4.3, 4.2)."""
    runs = [swell(scheme, dt=dt) for dt in (200.0, 100.0, 50.0)]
    errors = [abs(v / reference - 1) for v, _, _ in runs]
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(rates - order) < 0.35), (errors, rates)
    assert max(abs(balance) for _, balance, _ in runs) < 1e-9  # the solvent that entered is the solvent gained


def test_sdirk2_is_far_more_accurate_than_euler_at_the_peers_step(reference):
    euler, sdirk = (abs(swell(s, dt=200.0)[0] / reference - 1) for s in ("euler", "sdirk2"))
    assert sdirk < euler / 5  # measured 1 : 17


@pytest.mark.slow  # two more adaptive runs of the peer's cube
def test_a_smaller_tolerance_gives_a_smaller_error(reference):
    """From the peer's initial state, out of equilibrium: it first settles (the jump at t = 0+),
    then steps by the estimate; the balance stays exact, the settling uptake included."""
    runs = {tol: swell("sdirk2", tolerance=tol) for tol in (1e-2, 1e-3)}
    errors = {tol: abs(v / reference - 1) for tol, (v, _, _) in runs.items()}
    assert errors[1e-3] < errors[1e-2] / 3 and errors[1e-2] < 1e-2
    assert runs[1e-3][2] > runs[1e-2][2]  # it took more steps for it
    assert max(abs(balance) for _, balance, _ in runs.values()) < 1e-9


def test_settling_leaves_a_state_in_equilibrium_as_it_is():
    """The paper's gel starts in equilibrium with its bath: settling changes nothing."""
    p = gel2.problem(boxes=2)
    q = GelProblem(p.mesh, p.body, p.bcs, tolerance=gel2.TOLERANCE, time_scheme="sdirk2", time_tolerance=1e-3)
    before = q.state.vec.FV().NumPy().copy()
    uptake = q.scheme.settle(q, q.params)
    after = q.state.vec.FV().NumPy()
    assert np.max(np.abs(after - before)) <= 1e-12 * np.max(np.abs(before)) and abs(uptake) < 1e-12 * q.total_solvent()


def test_bad_time_options_are_one_clear_error():
    p = gel2.problem(boxes=1)
    with pytest.raises(ConfigError, match="time scheme 'rk4' is not one of 'euler', 'sdirk2'"):
        GelProblem(p.mesh, p.body, p.bcs, time_scheme="rk4")
    with pytest.raises(ConfigError, match="needs time scheme 'sdirk2' and a number > 0"):
        GelProblem(p.mesh, p.body, p.bcs, time_tolerance=1e-3)
    with pytest.raises(ConfigError, match="needs time scheme 'sdirk2' and a number > 0"):
        GelProblem(p.mesh, p.body, p.bcs, time_scheme="sdirk2", time_tolerance=-1.0)
    friction = DirectionalFriction("e", axis="x", forward=0.0, backward=1.0)
    with pytest.raises(ConfigError, match="'sdirk2' does not take DirectionalFriction"):
        GelProblem(p.mesh, p.body, p.bcs + [friction], time_scheme="sdirk2")


class SteadyErrorProblem:
    """Stands in for GelProblem under a time tolerance: every step's error says 'keep dt'."""

    def __init__(self):
        self.time, self.steps, self.step_factor = 0.0, [], None
        self.last_assemblies, self.tangent, self.solutes, self.space = 1, Tangent(), [], SimpleNamespace(ndof=1)

    def advance(self, dt):
        self.steps.append(dt)
        self.time += dt
        self.step_factor = 1.0
        return 1


def test_a_step_cut_short_at_an_output_time_does_not_shrink_the_next():
    p = SteadyErrorProblem()
    integrate(p, 5.0, StepControl(dt_initial=1.0), stops=[2.5])
    assert np.allclose(p.steps, [1.0, 1.0, 0.5, 1.0, 1.0, 0.5])


def test_newton_stops_at_a_hundredth_of_the_time_tolerance_unless_given_its_own():
    assert newton_tolerance(None, None) == NEWTON_TOLERANCE
    assert newton_tolerance(None, 1e-2) == NEWTON_SHARE * 1e-2 == 1e-4
    assert newton_tolerance(None, 1e-12) == NEWTON_TOLERANCE  # never tighter than the default
    assert newton_tolerance(1e-6, 1e-2) == 1e-6  # a tolerance given is kept


class ErrorOfOrder:
    """A stand-in for a problem under a time tolerance whose step error, over the tolerance, is
    ``floor + (dt / dt_ok)**order``: refused above 1 with the dt^2 rule's factor, as sdirk2's
    estimate."""

    def __init__(self, dt_ok, order, floor=0.0):
        self.dt_ok, self.order, self.floor = dt_ok, order, floor
        self.time, self.step_factor, self.last_assemblies, self.attempts = 0.0, None, 0, []
        self.tangent, self.solutes, self.space = Tangent(), (), SimpleNamespace(ndof=1)

    def error(self, dt):
        return self.floor + (dt / self.dt_ok) ** self.order

    def advance(self, dt):
        self.attempts.append(dt)
        error = self.error(dt)
        factor = float(np.clip(0.9 / error**0.5, 0.2, 2.0))
        if error > 1:
            raise StepTooLarge(error, factor)
        self.time += dt
        self.step_factor = factor
        return 1


@pytest.mark.parametrize("order", [2.0, 0.5])
def test_a_twice_refused_step_is_retried_at_the_observed_order(order):
    """An error ~ dt^2 is met by the dt^2 rule's retry; one that falls only as dt^0.5 (a boundary
    layer thinner than an element) by the order seen between two refusals, after two refusals
    (by the dt^2 rule alone: 5)."""
    problem = ErrorOfOrder(dt_ok=1.0, order=order)
    integrate(problem, 10.0, StepControl(dt_initial=3.0))
    refused = [dt for dt in problem.attempts if problem.error(dt) > 1]
    first = problem.attempts.index(next(dt for dt in problem.attempts if problem.error(dt) <= 1))
    assert first == len(refused[:first]) == {2.0: 1, 0.5: 2}[order]


def test_an_error_that_does_not_shrink_with_the_step_is_cut_by_five():
    """From the second refusal on, an error that did not fall with dt cuts the step by 0.2, until
    the cuts run out."""
    problem = ErrorOfOrder(dt_ok=1.0, order=0.0, floor=1.0)  # error 2 at any dt
    with pytest.raises(ConvergenceError, match="could not be made to converge after 5 step cuts"):
        integrate(problem, 10.0, StepControl(dt_initial=100.0, max_cuts=5))
    ratios = np.array(problem.attempts[2:]) / np.array(problem.attempts[1:-1])
    assert np.allclose(ratios, 0.2)
