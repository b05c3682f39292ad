"""Newton's method with the consistent tangent (NGSolve's symbolic linearisation)."""

from __future__ import annotations

import math
import time
from contextlib import contextmanager

import ngsolve as ng
from threadpoolctl import threadpool_limits


class NewtonFailure(Exception):
    """A Newton solve that did not converge; the state is restored to the initial guess."""


@contextmanager
def timed(seconds, key):
    """Add the wall time (s) of the ``with`` block to ``seconds[key]``, also when it raises."""
    start = time.perf_counter()
    try:
        yield
    finally:
        seconds[key] += time.perf_counter() - start


class Tangent:
    """The factorised tangent of the last Newton iteration, kept between solves so that a
    step whose state hardly changes (a gel at rest, a slow transient) costs a residual and
    a back-substitution instead of an assembly and a factorisation.  ``seconds`` sums the
    wall time of the Newton solves that used it: tangent assembly, factorisation,
    back-substitution ("solve") and residual evaluation."""

    def __init__(self):
        self.solver = None
        self.assemblies = 0
        self.seconds = dict.fromkeys(("assembly", "factorisation", "solve", "residual"), 0.0)


# A reused tangent is kept while each iteration shrinks |du.r| at least this much.
REUSE_CONTRACTION = 1e-2


def newton(form, state, freedofs, *, admissible, tolerance, tangent=None, max_iterations=25, inverse="umfpack"):
    """Solve ``form(state) = 0``: see :func:`_newton`.  BLAS runs on one thread meanwhile:
    a multi-threaded OpenBLAS made each UMFPACK factorisation 10-15x slower on the
    2-core machine (0.12 s vs 0.008 s for 1 061 DOFs, measured)."""
    with threadpool_limits(1, user_api="blas"):
        return _newton(form, state, freedofs, admissible=admissible, tolerance=tolerance,
                       tangent=tangent or Tangent(), max_iterations=max_iterations, inverse=inverse)


def _newton(form, state, freedofs, *, admissible, tolerance, tangent, max_iterations, inverse):
    """Newton on ``form(state) = 0`` over ``freedofs``; returns the number of iterations.

    Convergence is measured in the energy norm ``|du . r|`` (joules: the u- and
    mu-residuals are work-conjugate to their unknowns), accepted below ``tolerance``
    after a full step.  A step whose state fails ``admissible() -> (ok, why)`` is
    halved (a few times) before giving up.  The factorised ``tangent`` (from an earlier
    iteration or solve) is reused while each iteration with it shrinks ``|du . r|`` by
    ``REUSE_CONTRACTION`` and stays admissible (a chord method); an iteration whose
    reused tangent does not is redone, from the same state, with a fresh tangent."""
    r = state.vec.CreateVector()
    du = state.vec.CreateVector()
    start = state.vec.CreateVector()
    start.data = state.vec
    x0 = state.vec.CreateVector()

    def fail(why):
        state.vec.data = start
        raise NewtonFailure(why)

    def correction(fresh):
        """``du = K^-1 r`` and ``|du . r|``, with a fresh tangent K if asked."""
        if fresh:
            with timed(tangent.seconds, "assembly"):
                form.AssembleLinearization(state.vec)
            tangent.assemblies += 1
            try:
                with timed(tangent.seconds, "factorisation"):
                    tangent.solver = form.mat.Inverse(freedofs, inverse=inverse)
            except Exception as err:  # the factorisation reports a singular tangent
                fail(f"singular tangent ({err})")
        with timed(tangent.seconds, "solve"):
            du.data = tangent.solver * r
        return abs(ng.InnerProduct(du, r))

    previous = None
    for iteration in range(1, max_iterations + 1):
        with timed(tangent.seconds, "residual"):
            form.Apply(state.vec, r)
        fresh = tangent.solver is None
        energy = correction(fresh)
        if not fresh and not (math.isfinite(energy) and (previous is None or energy <= REUSE_CONTRACTION * previous)):
            fresh = True
            energy = correction(fresh)
        if not math.isfinite(energy):
            fail("non-finite residual")
        x0.data = state.vec
        alpha = 1.0
        while True:
            state.vec.data = x0 - alpha * du
            ok, why = admissible()
            if ok or alpha < 1 / 32 or not fresh:
                break
            alpha /= 2
        if not ok:
            state.vec.data = x0
            if fresh:
                fail(why)
            tangent.solver = None  # redo this iteration with a fresh tangent
            continue
        if alpha == 1.0 and energy <= tolerance:
            return iteration
        previous = energy
    fail(f"no convergence in {max_iterations} iterations (last |du.r| = {energy:.3g} J)")
