"""Newton's method with the consistent tangent (NGSolve's symbolic linearisation)."""

from __future__ import annotations

import math

import ngsolve as ng
from threadpoolctl import threadpool_limits


class NewtonFailure(Exception):
    """A Newton solve that did not converge; the state is restored to the initial guess."""


def newton(form, state, freedofs, *, admissible, tolerance, max_iterations=25, inverse="umfpack"):
    """Solve ``form(state) = 0``: see :func:`_newton`.  BLAS runs on one thread meanwhile:
    a multi-threaded OpenBLAS made each UMFPACK factorisation 10-15x slower on the
    2-core machine (0.12 s vs 0.008 s for 1 061 DOFs, measured)."""
    with threadpool_limits(1, user_api="blas"):
        return _newton(form, state, freedofs, admissible=admissible, tolerance=tolerance,
                       max_iterations=max_iterations, inverse=inverse)


def _newton(form, state, freedofs, *, admissible, tolerance, max_iterations, inverse):
    """Newton on ``form(state) = 0`` over ``freedofs``; returns the number of iterations.

    Convergence is measured in the energy norm ``|du . r|`` (joules: the u- and
    mu-residuals are work-conjugate to their unknowns), accepted below ``tolerance``
    after a full step.  A step whose state fails ``admissible() -> (ok, why)`` is
    halved (a few times) before giving up."""
    r = state.vec.CreateVector()
    du = state.vec.CreateVector()
    start = state.vec.CreateVector()
    start.data = state.vec
    x0 = state.vec.CreateVector()
    for iteration in range(1, max_iterations + 1):
        form.Apply(state.vec, r)
        form.AssembleLinearization(state.vec)
        try:
            solver = form.mat.Inverse(freedofs, inverse=inverse)
        except Exception as err:  # the factorisation reports a singular tangent
            state.vec.data = start
            raise NewtonFailure(f"singular tangent ({err})") from None
        du.data = solver * r
        energy = abs(ng.InnerProduct(du, r))
        if not math.isfinite(energy):
            state.vec.data = start
            raise NewtonFailure("non-finite residual")
        x0.data = state.vec
        alpha = 1.0
        while True:
            state.vec.data = x0 - alpha * du
            ok, why = admissible()
            if ok:
                break
            alpha /= 2
            if alpha < 1 / 32:
                state.vec.data = start
                raise NewtonFailure(why)
        if alpha == 1.0 and energy <= tolerance:
            return iteration
    state.vec.data = start
    raise NewtonFailure(f"no convergence in {max_iterations} iterations (last |du.r| = {energy:.3g} J)")
