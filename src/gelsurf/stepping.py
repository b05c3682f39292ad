"""Adaptive time integration: a step whose Newton iteration fails is retried smaller; easy
steps let the step grow.  With a problem's time tolerance (sdirk2) its estimated time error
sets the next step, and a step above the tolerance is retried at the size it suggests.  A
run never returns unconverged states."""

from __future__ import annotations

import contextlib
import math
import time as _time
from dataclasses import asdict, dataclass
from typing import Protocol, Sequence

import ngsolve as ng

from . import parallel
from .errors import ConfigError, ConvergenceError
from .newton import NewtonFailure, Tangent
from .schemes import StepTooLarge


class Steppable(Protocol):
    """What :func:`integrate` needs of a problem (:class:`gelsurf.problem.GelProblem` is one):
    ``advance(dt)`` takes a step and returns its Newton iterations, or raises NewtonFailure or
    StepTooLarge with the state unchanged; ``last_assemblies`` of them assembled a tangent;
    ``step_factor`` (or None) suggests the next step over this one; ``tangent.seconds`` and the
    solutes' ``seconds`` add up where the time went."""

    time: float
    step_factor: float | None
    last_assemblies: int
    tangent: Tangent
    solutes: Sequence
    space: object

    def advance(self, dt: float) -> int: ...


# Steps of problems with at least this many unknowns run inside ng.TaskManager(), smaller ones
# sequentially: below it threads gain little, and lose badly on a busy machine (BENCHMARKS.md).
TASK_MANAGER_MIN_DOFS = 10_000


def step_threads(problem, threads=None):
    """ng.TaskManager() for problems of at least TASK_MANAGER_MIN_DOFS unknowns, else nothing;
    ``threads`` (1: sequential), if given, sets the threads of every step whatever its size.
    The results are the same bit for bit."""
    threaded = problem.space.ndof >= TASK_MANAGER_MIN_DOFS if threads is None else threads > 1
    if not threaded:
        return contextlib.nullcontext()
    if threads is not None:
        ng.SetNumThreads(threads)
    return ng.TaskManager()


@dataclass
class StepControl:
    """Step-size rules of :func:`integrate` (seconds).

    Parameters
    ----------
    dt_initial : float
        The first step, and the first after each restart.
    dt_max, dt_min : float
        The largest step; a step cut below ``dt_min`` gives up.
    growth : float
        An easy step (``easy`` Newton iterations or fewer, see :func:`_easy`) lets dt grow by it.
    cut : float
        A failed step is retried this much smaller (or at the size a time-error estimate suggests).
    max_cuts : int
        Failed attempts in a row before the run gives up (ConvergenceError).
    easy : int
    """

    dt_initial: float
    dt_max: float = float("inf")
    dt_min: float = 0.0
    growth: float = 1.5
    cut: float = 0.25
    max_cuts: int = 12
    easy: int = 5

    def __post_init__(self):
        """ConfigError naming the rule that does not hold (a step size that is not a finite
        positive number, a growth below 1, a cut outside (0, 1), a negative count)."""
        rules = {"dt_initial": (self.dt_initial, math.isfinite(self.dt_initial) and self.dt_initial > 0,
                                "a finite number > 0 (s)"),
                 "dt_max": (self.dt_max, self.dt_max > 0, "a number > 0 (s), or inf"),
                 "dt_min": (self.dt_min, math.isfinite(self.dt_min) and self.dt_min >= 0, "a finite number >= 0 (s)"),
                 "growth": (self.growth, math.isfinite(self.growth) and self.growth >= 1, "a finite number >= 1"),
                 "cut": (self.cut, 0 < self.cut < 1, "in (0, 1)"),
                 "max_cuts": (self.max_cuts, self.max_cuts >= 0, "a whole number >= 0"),
                 "easy": (self.easy, self.easy >= 0, "a whole number >= 0")}
        for name, (value, ok, need) in rules.items():
            if not ok:
                raise ConfigError(f"step control: {name} = {value!r} must be {need}")


@dataclass
class RunStats:
    """Counts of accepted steps (and rejected attempts), and the wall seconds that the steps,
    rejected attempts included, spent in Newton's tangent assemblies, factorisations,
    back-substitutions ("solve") and residuals, with the solutes' assemblies,
    factorisations and solves added to the same three; ``solute_s`` is the solutes' part of
    those (see :func:`time_split`)."""

    steps: int = 0
    rejected: int = 0
    newton_iterations: int = 0
    tangent_assemblies: int = 0
    assembly_s: float = 0.0
    factorisation_s: float = 0.0
    solve_s: float = 0.0
    residual_s: float = 0.0
    solute_s: float = 0.0


SPLIT = ("assembly", "factorisation", "solve", "residual")


def time_split(wall, *stats):
    """The seconds of ``stats`` (summed) by :data:`SPLIT` key, and "other": ``wall`` minus
    those (None if ``wall`` is: a resumed run's stats include the time before it resumed).
    Under MPI these are this rank's (rank 0's in the files), and "by_rank" lists every rank's:
    rank 0 holds no elements, and each rank's seconds include its waits for the others."""
    split = {key: sum(getattr(s, f"{key}_s") for s in stats) for key in SPLIT}
    split["other"] = None if wall is None else wall - sum(split.values())
    if parallel.ranks() > 1:
        split["by_rank"] = parallel.gather(dict(split))
    return split


def _clocks(problem):
    """The ``seconds`` dicts that ``problem.advance`` adds to, each with a copy of its values
    now: the Newton tangent's (taken before the step: the problem replaces its tangent after
    a failed step) and the solutes'."""
    clocks = [(problem.tangent.seconds, False)]
    clocks += [(solute.seconds, True) for solute in problem.solutes]
    return [(seconds, dict(seconds), solute) for seconds, solute in clocks]


def _add_seconds(stats, clocks):
    """Add to ``stats`` what the dicts of :func:`_clocks` gained since it was called."""
    for seconds, before, solute in clocks:
        for key, value in seconds.items():
            gained = value - before[key]
            setattr(stats, f"{key}_s", getattr(stats, f"{key}_s") + gained)
            if solute:
                stats.solute_s += gained


def _easy(problem, iterations, control):
    """At most ``control.easy`` Newton iterations, or up to three times as many that reused
    one tangent (one assembly at most: each costs a residual and a back-substitution)."""
    assemblies = problem.last_assemblies
    return iterations <= control.easy or (assemblies <= 1 and iterations <= 3 * control.easy)


def _retry_factor(why, too_large, step, cut):
    """The retry's step over the failed one: ``cut`` after a Newton failure; after a step whose
    time error rejected it, the factor it suggests (error ~ dt^2), unless the attempt before
    was rejected so too: then the error's observed order q between the two attempts, error ~
    dt^q, sets it (safety 0.9, within [0.2, 0.9]; 0.2 if the error did not shrink).  While a
    boundary layer is thinner than an element (a bath far from the state, the nearly dry start)
    the error falls much more slowly than dt^2, and retries by the dt^2 rule would each shrink
    the step by only ~0.8."""
    if not isinstance(why, StepTooLarge):
        return cut
    if too_large is None:
        return why.factor
    previous_dt, previous_error = too_large
    if step >= previous_dt or why.error >= previous_error:
        return 0.2
    order = max(math.log(previous_error / why.error) / math.log(previous_dt / step), 0.25)
    return min(max((0.9 / why.error) ** (1 / order), 0.2), 0.9)


def integrate(problem: Steppable, t_end, control: StepControl, *, stops=(), restarts=(), on_step=None, progress=None,
              stats=None, checkpoint=None, threads=None):
    """Advance ``problem`` from its current time to ``t_end``; returns its :class:`RunStats`.

    Parameters
    ----------
    problem : Steppable
        A :class:`gelsurf.problem.GelProblem`, or anything with its ``advance(dt)``.
    t_end : float
    control : StepControl
    stops : sequence of float
        Times landed on exactly (output times, history breakpoints).
    restarts : sequence of float
        Times landed on after which dt starts again from ``control.dt_initial`` (a jump in the
        data), unless the problem's steps are sized by their time error (``step_factor``).
    on_step : callable, optional
        ``on_step(problem)`` after every accepted step.
    progress : file, optional
        A stream for one-line progress reports.
    stats : RunStats, optional
        Counts to add to.
    checkpoint : gelsurf.checkpoint.Hook, optional
        Called with the stepping state at the start and after every accepted step (after
        ``on_step``); its ``stepping``, if not None, is such a state to continue from.
    threads : int, optional
        The threads of every step (1: sequential); None: all cores from
        :data:`TASK_MANAGER_MIN_DOFS` unknowns on, sequential below.
    """
    saved = getattr(checkpoint, "stepping", None)
    if saved is not None:  # a resumed run: the same targets, dt and counts as when it was saved
        stats, dt, first = RunStats(**saved["stats"]), saved["dt"], saved["target"]
        targets, restarts = saved["targets"], set(saved["restarts"])
    else:
        stats, dt, first = stats or RunStats(), control.dt_initial, 0
        restarts = {float(t) for t in restarts if problem.time < t < t_end}
        targets = sorted({float(t) for t in stops if problem.time < t < t_end} | restarts | {float(t_end)})
    state = lambda i: {"dt": dt, "target": i, "targets": targets, "restarts": sorted(restarts),  # noqa: E731
                       "stats": asdict(stats)}
    if checkpoint is not None:
        checkpoint(problem, state(first), stepped=False)
    cuts, too_large = 0, None  # too_large: (dt, error) of the last attempt if its time error rejected it
    last_report = _time.monotonic()
    progress = progress if parallel.is_root() else None  # one report under MPI: rank 0's
    for i in range(first, len(targets)):
        target = targets[i]
        while problem.time < target * (1 - 1e-12):
            proposed = min(dt, control.dt_max)
            step = min(proposed, target - problem.time)
            if target - problem.time - step < 1e-3 * step:
                step = target - problem.time
            clocks = _clocks(problem)
            try:
                with step_threads(problem, threads):
                    iterations = problem.advance(step)
            except (NewtonFailure, StepTooLarge) as why:
                _add_seconds(stats, clocks)
                stats.rejected += 1
                cuts += 1
                dt = step * _retry_factor(why, too_large, step, control.cut)
                too_large = (step, why.error) if isinstance(why, StepTooLarge) else None
                if cuts > control.max_cuts or dt < control.dt_min:
                    raise ConvergenceError(
                        f"time step from t = {problem.time:.6g} s could not be made to converge "
                        f"after {cuts - 1} step cuts (last dt = {step:.3g} s): {why}") from None
                continue
            _add_seconds(stats, clocks)
            cuts, too_large = 0, None
            stats.steps += 1
            stats.newton_iterations += iterations
            stats.tangent_assemblies += problem.last_assemblies
            if on_step is not None:
                on_step(problem)
            if problem.step_factor is not None:  # the step's time error sets the next,
                dt = step * problem.step_factor  # but a step cut short to land on a target keeps the one proposed
                if step < proposed * (1 - 1e-9):
                    dt = max(dt, proposed)
            elif _easy(problem, iterations, control) and step >= dt * (1 - 1e-9):
                dt = step * control.growth
            if checkpoint is not None:
                checkpoint(problem, state(i))
            if progress is not None and _time.monotonic() - last_report > 2.0:
                last_report = _time.monotonic()
                print(f"  t = {problem.time:.4g} s / {t_end:.4g} s   steps {stats.steps}   "
                      f"Newton {stats.newton_iterations}   dt = {step:.3g} s", file=progress, flush=True)
        if target in restarts and problem.step_factor is None:  # a time-error estimate refuses a step
            dt = control.dt_initial  # too long for the jump: with one, no restart from dt_initial
    return stats
