"""Newton's method with the consistent tangent (NGSolve's symbolic linearisation)."""

from __future__ import annotations

import math
import time
from contextlib import contextmanager

import ngsolve as ng
import numpy as np

from . import parallel
from .direct import Direct, ShapedLikeK, blas_threads
from .layout import as_mask


def one_blas_thread():
    """A ``with`` context in which BLAS runs on one thread."""
    return blas_threads(1)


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
    back-substitution ("solve") and residual evaluation.  ``futile_refreshes`` counts the
    refreshes in a row that gave the |du.r| of the chord they replaced (see
    :func:`keeps_tangent`)."""

    def __init__(self):
        self.solver = None
        self.assemblies = 0
        self.futile_refreshes = 0
        self.seconds = dict.fromkeys(("assembly", "factorisation", "solve", "residual"), 0.0)


# A reused tangent is kept while each iteration shrinks |du.r| at least this much.
REUSE_CONTRACTION = 1e-2
# A refresh is futile when the fresh tangent's |du.r| is within this fraction of the chord's it
# replaced: the nonlinear remainder of the step, not the tangent's age, set that iteration.
FUTILE = 0.05
# After this many futile refreshes in a row, a chord is kept at a rate down to CHORD_CONTRACTION
# if the iterations it then needs cost less than a refresh: an assembly and a factorisation
# cost about REFRESH_COST iterations with a reused tangent (a back-substitution and a residual;
# 11 to 22 on the peer's cubes, BENCHMARKS.md "Equal mesh and steps").
FUTILE_STREAK = 3
CHORD_CONTRACTION = 0.1
REFRESH_COST = 10
# With ``divergence`` (see newton), a solve gives up when a fresh tangent's |du.r| exceeds the last
# fresh one's this much: GelProblem then solves the step again from a fresh tangent.
DIVERGENCE = 2.0


class Condensed(ShapedLikeK):
    """The inverse of a tangent whose element-local DOFs the form condenses statically
    (``BilinearForm(condense=True)``): ``inverse`` factorises the Schur complement ``form.mat`` on
    the coupling DOFs, and the form's harmonic extension and inner solve give the local DOFs.
    Those are the form's own, of its last linearisation: Newton factorises after every assembly."""

    def __init__(self, form, inverse):
        super().__init__()
        self.form, self.K, self.inverse = form, form.mat, inverse

    def Mult(self, r, du):
        f = self.form
        rhs = r.CreateVector()
        rhs.data = r + f.harmonic_extension_trans * r
        du.data = self.inverse * rhs
        du.data += f.harmonic_extension * du
        du.data += f.inner_solve * r


def factorise(form, linear, freedofs):
    """``linear``'s factorisation of the tangent ``form.mat`` on ``freedofs``; of a condensing form,
    on its coupling DOFs, as a :class:`Condensed` inverse of the whole tangent."""
    if not form.condense:
        return linear.factor(form.mat, freedofs)
    return Condensed(form, linear.factor(form.mat, freedofs & form.space.FreeDofs(True)))


def keeps_tangent(energy, previous, tolerance, futile_refreshes=0):
    """Whether an iteration with a reused tangent, whose correction has ``|du.r| = energy``
    after ``previous`` (None at the solve's first iteration), is taken rather than redone
    with a fresh tangent: if it shrank ``|du.r|`` by :data:`REUSE_CONTRACTION`; or, after
    :data:`FUTILE_STREAK` futile refreshes, by :data:`CHORD_CONTRACTION` and the iterations
    that this rate needs to reach ``tolerance`` (a chord converges linearly) cost less than a
    refresh and the one iteration after it."""
    if not math.isfinite(energy):
        return False
    if previous is None:
        return True
    rate = energy / previous
    if rate <= REUSE_CONTRACTION or (energy <= tolerance and rate < 1):
        return True
    if futile_refreshes < FUTILE_STREAK or rate > CHORD_CONTRACTION:
        return False
    return energy <= tolerance or math.log(tolerance / energy) / math.log(rate) <= REFRESH_COST + 1


def newton(form, state, freedofs, *, admissible, tolerance, tangent=None, max_iterations=25,
           update_tolerance=None, line_search=False, stall_factor=None, divergence=None, linear=None):
    """Solve ``form(state) = 0``: see :func:`_newton`.  BLAS runs on one thread meanwhile:
    a multi-threaded OpenBLAS makes small factorisations many times slower.

    Opt-in robustness (all off by default; off, the iteration is the same as without them):
    ``update_tolerance`` (e.g. 1e-10) also accepts a full fresh-tangent step whose correction
    is below ``update_tolerance`` times the size of its unknowns in every field of the
    product space (``max|du_k| <= update_tolerance max|x_k|`` over the free DOFs of each
    component k): the stopping test for states whose ``|du.r|`` cannot reach ``tolerance``
    because of the round-off in the residual (see :func:`_small_update`).  ``line_search``
    halves a fresh-tangent step while it does not decrease the energy norm ``|du.r|`` of
    the next Newton correction, measured with the same tangent (a residual-based
    backtracking); at 1/64 of the step any admissible state is taken.  ``stall_factor`` (e.g.
    1e4) accepts a full fresh-tangent step whose ``|du.r|`` is below ``stall_factor * tolerance``
    when it no longer contracts (at least half the previous fresh-tangent value): Newton has
    reached the floor set by round-off in the residual and the linear solve.  ``divergence``
    (e.g. :data:`DIVERGENCE`) gives up as soon as a fresh tangent's ``|du.r|`` exceeds the last
    fresh one's that many times.

    ``linear`` (a :mod:`gelsurf.solvers` object with ``factor(mat, freedofs)``) solves with the
    tangent; by default a :class:`gelsurf.direct.Direct`."""
    with one_blas_thread():
        return _newton(form, state, freedofs, admissible=admissible, tolerance=tolerance,
                       tangent=tangent or Tangent(), max_iterations=max_iterations,
                       linear=linear or Direct(), update_tolerance=update_tolerance,
                       line_search=line_search, stall_factor=stall_factor, divergence=divergence)


def _blocks(state, freedofs):
    """(start, stop, free-mask) index ranges of the components of ``state``'s product space."""
    sizes = [c.ndof for c in getattr(state.space, "components", ())] or [state.space.ndof]
    free = as_mask(freedofs)
    blocks, start = [], 0
    for n in sizes:
        blocks.append((start, start + n, free[start:start + n]))
        start += n
    return blocks


def _small_update(du, x, blocks, rtol, mesh):
    """True if ``max|du_k| <= rtol max|x_k|`` over the free DOFs of every block k (under MPI
    the maxima over the ranks of ``mesh``, so that every rank decides alike)."""
    d, v = du.FV().NumPy(), x.FV().NumPy()
    for start, stop, free in blocks:
        if parallel.largest(abs(d[start:stop][free]), mesh) > rtol * parallel.largest(abs(v[start:stop][free]), mesh):
            return False
    return True


def _newton(form, state, freedofs, *, admissible, tolerance, tangent, max_iterations, linear,
            update_tolerance=None, line_search=False, stall_factor=None, divergence=None):
    """Newton on ``form(state) = 0`` over ``freedofs``; returns the number of iterations.

    Convergence is measured in the energy norm ``|du . r|`` (joules: the u- and
    mu-residuals are work-conjugate to their unknowns), accepted below ``tolerance``
    after a full step.  A step whose state fails ``admissible() -> (ok, why)``, or whose
    residual is not finite (``admissible`` checks the vertices; a log of J or c can still
    fail at a quadrature point), is halved (a few times) before giving up.  The factorised
    ``tangent`` (from an earlier iteration or solve) is reused while each iteration with it
    shrinks ``|du . r|`` enough (:func:`keeps_tangent`) and stays admissible (a chord
    method); an iteration whose reused tangent does not is redone, from the same state, with
    a fresh tangent.  A linear solver whose ``fresh_tangents`` is true (an iterative one, whose
    solves cost the same with a kept tangent) gets a fresh tangent at every iteration."""
    r = state.vec.CreateVector()
    r_next = state.vec.CreateVector()  # the residual at the updated state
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
                    tangent.solver = factorise(form, linear, freedofs)
            except Exception as err:  # the factorisation reports a singular tangent
                fail(f"singular tangent ({err})")
        with timed(tangent.seconds, "solve"):
            du.data = tangent.solver * r
        return abs(ng.InnerProduct(du, r))

    blocks = _blocks(state, freedofs) if update_tolerance is not None else None
    trial = state.vec.CreateVector() if line_search else None

    def _decreases(energy):
        """``|dv.r(x)| < |du.r(x0)|`` at the trial state x, dv = K^-1 r(x) with the same K
        (``r_next`` holds r(x))."""
        trial.data = tangent.solver * r_next
        value = abs(ng.InnerProduct(trial, r_next))
        return math.isfinite(value) and (value < energy or value <= tolerance)

    previous = last_fresh = last_full = None  # |du.r|: the last iteration's, fresh tangent's, full fresh step's
    with timed(tangent.seconds, "residual"):
        form.Apply(state.vec, r)
    for iteration in range(1, max_iterations + 1):
        fresh = tangent.solver is None or getattr(linear, "fresh_tangents", False)
        energy = correction(fresh)
        if not fresh and not keeps_tangent(energy, previous, tolerance, tangent.futile_refreshes):
            chord, fresh = energy, True
            energy = correction(fresh)
            futile = math.isfinite(chord) and abs(energy - chord) <= FUTILE * chord
            tangent.futile_refreshes = tangent.futile_refreshes + 1 if futile else 0
        if not math.isfinite(energy):
            fail("non-finite residual")
        if fresh and divergence is not None and last_fresh is not None and energy > divergence * last_fresh:
            fail(f"diverging: a fresh tangent's |du.r| rose from {last_fresh:.3g} to {energy:.3g} J")
        x0.data = state.vec
        alpha = 1.0
        converged = energy <= tolerance
        while True:
            state.vec.data = x0 - alpha * du
            ok, why = admissible()
            searching = line_search and fresh and alpha >= 1 / 32
            if ok and (searching or not (converged and alpha == 1.0)):  # the residual at the update
                with timed(tangent.seconds, "residual"):
                    form.Apply(state.vec, r_next)
                nonfinite = float(not np.all(np.isfinite(r_next.FV().NumPy())))
                if parallel.maximum(nonfinite, state.space.mesh) > 0:  # on any MPI rank
                    ok, why = False, "non-finite residual at the updated state"
            if ok and searching and not _decreases(energy):
                ok, why = False, "no decrease of |du.r| along the Newton direction"
            if ok or alpha < 1 / 32 or not fresh:
                break
            alpha /= 2
        if not ok:
            state.vec.data = x0
            if fresh:
                fail(why)
            tangent.solver = None  # redo this iteration with a fresh tangent
            continue
        if alpha == 1.0 and converged:
            return iteration
        if (blocks is not None and alpha == 1.0 and fresh
                and _small_update(du, x0, blocks, update_tolerance, state.space.mesh)):
            return iteration
        if stall_factor is not None and alpha == 1.0 and fresh:
            if energy <= stall_factor * tolerance and last_full is not None and energy >= 0.5 * last_full:
                return iteration
            last_full = energy
        if fresh:
            last_fresh = energy
        previous = energy
        r, r_next = r_next, r
    fail(f"no convergence in {max_iterations} iterations (last |du.r| = {energy:.3g} J)")
