"""Adaptive backward-Euler time integration: a step whose Newton iteration fails is
retried smaller; easy steps let the step grow.  A run never returns unconverged states."""

from __future__ import annotations

import contextlib
import time as _time
from dataclasses import dataclass

import ngsolve as ng

from .errors import ConvergenceError
from .newton import NewtonFailure

# Steps of problems with at least this many unknowns run inside ng.TaskManager() (2 threads
# on this 2-core machine); smaller ones run sequentially.  Measured with GelProblem on
# structured boxes, one backward-Euler step (3-4 Newton iterations) entered the way
# integrate() does, min of 5-9 interleaved repeats (shared machine, load average 1.5-2.5):
#     tets   ndof   advance: sequential -> TaskManager
#       48    402       75 ->   644 ms   x8.6
#      108    783      181 ->   729 ms   x4.0
#      384   2312      548 ->   811 ms   x1.5
#      750   4209     1159 ->  1173 ms   x1.01   (second run 1166 -> 1089, x0.93)
#     1080   5871     1579 ->  1458 ms   x0.92
#     2058  10637     3466 ->  2886 ms   x0.83
#     3072  15468     6618 ->  5040 ms   x0.76
#     4800  23580    11901 ->  9587 ms   x0.81
# So the break-even is ~4000 DOFs.  AssembleLinearization alone is 1.6-1.9x *faster*
# threaded at every size (108 tets 22.8 -> 14.5 ms, 1080: 299 -> 165 ms, 4800: 1287 ->
# 674 ms); the fixed ~0.5 s per small step is lost to OpenBLAS's own threads (UMFPACK's BLAS)
# spinning after each factorisation and starving the TaskManager's workers: the next
# threaded Apply takes ~70 ms instead of 1 ms.  With OPENBLAS_NUM_THREADS=1 the threaded
# step wins at every size (402 ndof 69 -> 62 ms, 2312 ndof 504 -> 320 ms).
TASK_MANAGER_MIN_DOFS = 4000


def _threads(problem):
    """ng.TaskManager() for problems of at least TASK_MANAGER_MIN_DOFS unknowns, else nothing."""
    space = getattr(problem, "space", None)
    ndof = getattr(space, "ndof", 0)
    return ng.TaskManager() if ndof >= TASK_MANAGER_MIN_DOFS else contextlib.nullcontext()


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
                with _threads(problem):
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
