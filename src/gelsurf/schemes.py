"""Time schemes: how one step of ``dt`` is taken from implicit solves of the residual form
(:mod:`gelsurf.forms`), and, for sdirk2, the step's error estimate
(docs/theory.md#the-u-mu-formulation).

Backward Euler takes one solve of ``dt``.  sdirk2 (Alexander's two-stage, L-stable SDIRK of
order 2) takes a backward-Euler solve of ``GAMMA dt`` to ``t + GAMMA dt``, then one to
``t + dt`` from the history ``c_n + (1 - GAMMA)/GAMMA (c_1 - c_n)``, which holds the first
stage's flux exactly, so the solvent balance stays exact; both solve with ``dt_eff = GAMMA dt``
and so share a tangent.  Its error estimate is the distance of the result from the first stage
extrapolated linearly to ``t + dt``.

A scheme works on a :class:`Solvable` problem, whose state, solve and data it drives; each step
returns a :class:`StepReport`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import ngsolve as ng
import numpy as np

from . import parallel
from .boundary import DirectionalFriction
from .errors import ConfigError
from .newton import NewtonFailure, Tangent

TIME_SCHEMES = ("euler", "sdirk2")
GAMMA = 1 - 2**-0.5
# Newton's tolerance (in strain, relative to the energy scale) unless a problem is given one: under
# a time tolerance this share of it, as an iteration below the step's own error buys nothing (a
# tenth made the peer's cube refuse more steps; a hundredth left its error as at 1e-9,
# BENCHMARKS.md), else NEWTON_TOLERANCE.
NEWTON_TOLERANCE = 1e-9
NEWTON_SHARE = 1e-2


def newton_tolerance(tolerance, time_tolerance):
    """Newton's tolerance: ``tolerance``, or if it is None the default under ``time_tolerance`` (or None)."""
    if tolerance is not None:
        return tolerance
    return NEWTON_TOLERANCE if time_tolerance is None else max(NEWTON_TOLERANCE, NEWTON_SHARE * time_tolerance)


class StepTooLarge(Exception):
    """A converged step whose estimated time error exceeds the tolerance; ``factor`` is the
    suggested step-size ratio for the retry (the problem's state is restored, as after a
    NewtonFailure)."""

    def __init__(self, error, factor):
        super().__init__(f"estimated time error {error:.3g} times the tolerance")
        self.error, self.factor = error, factor


@dataclass(frozen=True)
class StepReport:
    """What a step did: its Newton ``iterations``, the solvent that entered meanwhile
    (``inflow``, mol; None: the problem computes it when asked) and the suggested next step
    over this one (``step_factor``; None without a time tolerance)."""

    iterations: int
    inflow: float | None = None
    step_factor: float | None = None


class Solvable(Protocol):
    """What a scheme needs of a problem (:class:`gelsurf.problem.GelProblem` is one)."""

    time: float
    last_dt: float | None
    state: ng.GridFunction
    previous: ng.GridFunction
    tangent: Tangent

    def set_time(self, t: float, step: float = 0.0) -> None: ...

    def solve(self) -> int: ...

    def admissible(self) -> tuple[bool, str]: ...

    def bath_inflow(self) -> float: ...

    def chord_energy(self) -> float: ...

    def flux_rate(self) -> float: ...


class BackwardEuler:
    """One backward-Euler solve per step."""

    name = "euler"
    stage = None

    def effective_dt(self, dt):
        """The ``dt`` that a solve of a step of ``dt`` takes."""
        return dt

    def step(self, problem: Solvable, dt, params) -> StepReport:
        problem.previous.vec.data = problem.state.vec
        params.dt.Set(dt)
        problem.set_time(problem.time + dt, dt)
        return StepReport(problem.solve())


class SDIRK2:
    """Two backward-Euler solves of ``GAMMA dt`` per step, second order in time.

    Parameters
    ----------
    space : ngsolve.FESpace
        The problem's space (for the first stage's state).
    layout : gelsurf.layout.FieldLayout
        Which fields are potentials (their errors are measured in units of RT).
    tolerance : float or None
        With a tolerance, a step whose estimated error exceeds it raises :class:`StepTooLarge`,
        and before the first step the state settles (:meth:`settle`).
    """

    name = "sdirk2"

    def __init__(self, space, layout, tolerance=None):
        self.stage = ng.GridFunction(space)
        self.layout, self.tolerance = layout, tolerance
        self.settled = None  # the solvent taken up by settle(), until the first step counts it

    def effective_dt(self, dt):
        return GAMMA * dt

    def step(self, problem: Solvable, dt, params) -> StepReport:
        t0 = problem.time
        if self.tolerance and problem.last_dt is None and self.settled is None:
            self.settled = self.settle(problem, params)  # its uptake is counted with the first step's
        settled = self.settled or 0.0
        problem.previous.vec.data = problem.state.vec
        dt_eff = GAMMA * dt
        iterations, inflow = 0, settled
        for k, (reach, kappa) in enumerate([(GAMMA * dt, 0.0), (dt, (1 - GAMMA) / GAMMA)]):
            params.kappa.Set(kappa)
            params.dt.Set(dt_eff)
            problem.set_time(t0 + reach, dt)
            predicted = k == 1 and self._predict_second_stage(problem)
            try:
                iterations += problem.solve()
            except NewtonFailure:
                if not predicted:
                    raise
                problem.state.vec.data = self.stage.vec  # from the first stage itself instead,
                problem.set_time(t0 + reach, dt)  # with the data at t + dt
                iterations += problem.solve()
            # this solve's uptake (baths' reaction, fluxes); the second holds kappa x the first's
            first = inflow - settled
            inflow = settled + problem.bath_inflow() + dt_eff * problem.flux_rate() + kappa * first
            if k == 0:
                self.stage.vec.data = problem.state.vec
        factor = self._time_error(problem, dt) if self.tolerance else None
        if self.settled:  # counted now
            self.settled = 0.0
        return StepReport(iterations, inflow, factor)

    def settle(self, problem: Solvable, params):
        """The instantaneous response at the current time: a solve with no time for transport
        (dt_eff = 0), so that c stays and u, mu (and a compressible body's pressure) satisfy
        their balances.  An initial state out of equilibrium (the peer's) jumps there, at
        t = 0+, as every backward-Euler step towards dt -> 0 would; a step's time error is
        then measured from a consistent state.  An initial state in equilibrium stays.  Returns
        the solvent that entered through the baths meanwhile (mol)."""
        problem.previous.vec.data = problem.state.vec
        params.dt.Set(0.0)
        problem.set_time(problem.time)
        try:
            problem.solve()
        except NewtonFailure:
            problem.tangent = Tangent()
            problem.state.vec.data = problem.previous.vec
            raise
        return problem.bath_inflow()

    def _predict_second_stage(self, problem):
        """The second solve starts from the first stage extrapolated linearly to t + dt (its free
        DOFs; the prescribed ones hold the data at t + dt), if that is admissible and its Newton
        correction with the first stage's tangent (both solves take ``GAMMA dt``) is smaller in
        ``|du.r|`` than the first stage's own; returns whether it does.  Near a diffusion front,
        or in a fast swelling from the nearly dry state, the extrapolation can overshoot so far
        that Newton from there diverges; :meth:`step` also solves again from the first stage
        if Newton fails from the extrapolation.  A step's first solve starts from the last state
        (extrapolating the last step costs more than it saves, BENCHMARKS.md)."""
        free = self.layout.free  # no friction under sdirk2: the space's free DOFs are Newton's
        at_stage = problem.chord_energy()
        increment = ((1 - GAMMA) / GAMMA) * (self.stage.vec.FV().NumPy() - problem.previous.vec.FV().NumPy())
        problem.state.vec.FV().NumPy()[free] += increment[free]
        if problem.admissible()[0] and problem.chord_energy() < at_stage:
            return True
        problem.state.vec.FV().NumPy()[free] -= increment[free]
        return False

    def _time_error(self, problem, dt):
        """The step error over the tolerance: the largest over the fields that carry the time
        derivative (the displacement, through c(J); a compressible body's concentration; the
        membranes' thickness stretch) of the root mean square over their unknown DOFs of the
        distance from the first stage extrapolated to t + dt, relative to the field's largest
        value (docs/theory.md#time-schemes).  The chemical potentials are left out: algebraic
        fields, fixed at each instant by the state (as differential-algebraic integrators
        leave them out, SUNDIALS IDA's ``suppressalg``), which near the nearly dry state
        swing by several RT for a small change of c.  StepTooLarge above 1, else the suggested
        next dt / dt (error ~ dt^2, safety 0.9, within [0.2, 2]).  A mean, not the largest
        DOF: a diffusion front's few DOFs would otherwise set every step."""
        now, before, stage = (v.FV().NumPy() for v in (problem.state.vec, problem.previous.vec, self.stage.vec))
        estimate = now - before - (stage - before) / GAMMA
        free = self.layout.free
        error, offset = 0.0, 0
        mesh = self.layout.mesh
        for k, component in enumerate(self.layout.space.components):
            part = slice(offset, offset + component.ndof)
            offset = part.stop
            unknown = free[part]
            count = parallel.total(int(unknown.sum()), mesh)
            if count == 0 or self.layout.is_algebraic(k):
                continue
            size = parallel.largest(np.abs(np.concatenate([now[part], before[part]])), mesh)
            mean_square = parallel.total(float(np.sum(estimate[part][unknown] ** 2)), mesh) / count
            error = max(error, math.sqrt(mean_square) / max(size, 1e-300))
        error /= self.tolerance
        factor = float(np.clip(0.9 / max(error, 1e-10) ** 0.5, 0.2, 2.0))
        if error > 1:
            raise StepTooLarge(error, factor)
        return factor


def check(name, tolerance, bcs):
    """ConfigError unless ``name`` ("euler" or "sdirk2") with the time ``tolerance`` (sdirk2
    only, or None) is a scheme that fits the conditions ``bcs``."""
    if name not in TIME_SCHEMES:
        raise ConfigError(f"time scheme {name!r} is not one of {', '.join(map(repr, TIME_SCHEMES))}")
    if name == "sdirk2" and any(isinstance(bc, DirectionalFriction) for bc in bcs):
        raise ConfigError("time scheme 'sdirk2' does not take DirectionalFriction (its stick/slide states "
                          "are decided per backward-Euler step): use 'euler'")
    if tolerance is not None and not (name == "sdirk2" and float(tolerance) > 0):
        raise ConfigError(f"time tolerance {tolerance!r}: needs time scheme 'sdirk2' and a number > 0")


def make(name, tolerance, layout):
    """The scheme ``name`` (checked by :func:`check`) on the fields of ``layout``."""
    return BackwardEuler() if name == "euler" else SDIRK2(layout.space, layout, tolerance)
