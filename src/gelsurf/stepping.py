"""Adaptive backward-Euler time integration: a step whose Newton iteration fails is
retried smaller; easy steps let the step grow.  A run never returns unconverged states."""

from __future__ import annotations

import sys
import time as _time
from dataclasses import dataclass

import ngsolve as ng

from .errors import ConvergenceError
from .newton import NewtonFailure


@dataclass
class StepControl:
    """Step-size rules (seconds).  ``easy`` Newton iterations or fewer let dt grow by ``growth``."""

    dt_initial: float
    dt_max: float = float("inf")
    dt_min: float = 0.0
    growth: float = 1.5
    cut: float = 0.25
    max_cuts: int = 12
    easy: int = 5


@dataclass
class RunStats:
    steps: int = 0
    rejected: int = 0
    newton_iterations: int = 0


def integrate(problem, t_end, control: StepControl, *, stops=(), on_step=None, progress=None, stats=None):
    """Advance ``problem`` from its current time to ``t_end`` landing exactly on every time
    in ``stops`` (output times, history breakpoints).  ``on_step(problem)`` is called after
    every accepted step.  ``progress`` is a stream for one-line progress reports (or None)."""
    stats = stats or RunStats()
    targets = sorted({float(t) for t in stops if problem.time < t < t_end} | {float(t_end)})
    dt = control.dt_initial
    cuts = 0
    last_report = _time.monotonic()
    for target in targets:
        while problem.time < target * (1 - 1e-12):
            step = min(dt, control.dt_max, target - problem.time)
            if target - problem.time - step < 1e-3 * step:
                step = target - problem.time
            try:
                with ng.TaskManager():
                    iterations = problem.advance(step)
            except NewtonFailure as why:
                stats.rejected += 1
                cuts += 1
                dt = step * control.cut
                if cuts > control.max_cuts or dt < control.dt_min:
                    raise ConvergenceError(
                        f"time step from t = {problem.time:.6g} s could not be made to converge "
                        f"after {cuts - 1} step cuts (last dt = {step:.3g} s): {why}") from None
                continue
            cuts = 0
            stats.steps += 1
            stats.newton_iterations += iterations
            if on_step is not None:
                on_step(problem)
            if iterations <= control.easy and step >= dt * (1 - 1e-9):
                dt = step * control.growth
            if progress is not None and _time.monotonic() - last_report > 2.0:
                last_report = _time.monotonic()
                print(f"  t = {problem.time:.4g} s / {t_end:.4g} s   steps {stats.steps}   "
                      f"Newton {stats.newton_iterations}   dt = {step:.3g} s", file=progress, flush=True)
    return stats
