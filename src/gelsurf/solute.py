"""A transported solute (a drug) carried by the gel without affecting its swelling (docs/theory.md#solutes).

Its normalised concentration ``c`` diffuses in the reference configuration,
``c_t = D Lap c``, and leaves through the membranes (their union S) by the swelling-dependent release
law `eq:drugflux`: ``-D grad c . m = k (J_s delta)^n (c|S - c_ext)`` (the permeability
``k`` is that of the membrane at ``J_s delta = 1``, e.g. ``D/h``).  Elsewhere the body is
closed to it.  The coupling is one-way (the solute reads the membrane's swelling), so
stepping it after each converged gel step by backward Euler, the gel's scheme, is the
monolithic backward-Euler solution; BDF2 is the second-order option.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import ngsolve as ng
import numpy as np
from ngsolve.krylovspace import CGSolver

from . import parallel
from .errors import ConfigError, ConvergenceError, require_bounds
from .newton import one_blas_thread, timed

# CG on a changed matrix, preconditioned by the last factorisation (SoluteField.advance):
# stop when the preconditioned residual is below CG_TOLERANCE |c|_A; refactorise
# instead if that takes more than CG_MAX_ITERATIONS (0: always refactorise).
CG_TOLERANCE = 1e-13
CG_MAX_ITERATIONS = 8
# The factorisation of a serial matrix (under MPI NGSolve's sparse Cholesky of the distributed one):
# UMFPACK's LU of the drug-release disk's 410 DOFs takes 0.75 ms of CPU, NGSolve's sparse Cholesky 28 ms.
FACTORISATION = "umfpack"


@dataclass(frozen=True)
class Solute:
    """Diffusivity ``D`` (m^2/s), uniform ``initial`` value, release law `eq:drugflux` through
    the membrane: permeability ``k`` (m/s) at ``J_s delta = 1``, exponent ``n``, external
    concentration ``c_ext``; ``name`` is what messages call it (a model file's ``solute.NAME``)."""

    D: float
    k: float
    n: float = 10.0
    initial: float = 1.0
    c_ext: float = 0.0
    name: str = "solute"

    def __post_init__(self):
        require_bounds(self, "solute", {"D": (0.0, True), "k": (0.0, False), "n": (None, False),
                                        "initial": (None, False), "c_ext": (None, False)})


def solute_factorisation(mesh):
    """NGSolve's name of the factorisation of a solute's matrix on ``mesh``: :data:`FACTORISATION`
    serially, the sparse Cholesky of the distributed matrix under MPI."""
    return FACTORISATION if mesh.comm.size == 1 else "sparsecholesky"


def same_permeability(a, b, mesh):
    """Whether two permeabilities at the surface points are equal to 1e-12 (a gel at rest moves
    by round-off every step); under MPI over the points of all ranks of ``mesh``, so that all
    decide alike."""
    return parallel.largest(np.abs(a - b), mesh) <= 1e-12 * parallel.largest(np.abs(a), mesh)


def _same(a, b, mesh):
    """Whether two (mass coefficient, permeability at the surface points) pairs give the same
    matrix: equal coefficients, the same permeability."""
    return a is not None and a[0] == b[0] and same_permeability(a[1], b[1], mesh)


class SoluteField:
    """The solute of a :class:`gelsurf.problem.GelProblem` that has a membrane: a P``order``
    field on the body, stepped by :meth:`advance` after each converged gel step, in
    sub-steps no longer than ``max_step`` (s) if given: the gel at rest takes long steps,
    the solute keeps its own accuracy.  ``scheme`` is "euler" (backward Euler, the gel's
    scheme: ``amount`` then falls by exactly ``dt * release_rate()`` per sub-step) or
    "bdf2" (variable-step BDF2, second order; backward Euler for the first step and
    whenever a sub-step is more than twice the previous one).  ``seconds`` sums the wall
    time of its matrix (and sink) assemblies, factorisations and solves (back-substitutions
    and CG)."""

    SCHEMES = ("euler", "bdf2")

    def __init__(self, problem, solute: Solute, order=2, max_step=None, scheme="euler"):
        if scheme not in self.SCHEMES:
            raise ConfigError(f"solute scheme {scheme!r}: expected one of {', '.join(self.SCHEMES)}")
        self.scheme = scheme
        if not problem.membranes:
            raise ConfigError("a solute is released through the membranes (eq:drugflux): the problem has none")
        self.problem, self.solute, self.max_step = problem, solute, max_step
        mesh, w = problem.mesh, problem.kin.weight
        self.space = ng.H1(mesh, order=order)
        self.c = ng.GridFunction(self.space)
        self.c.Set(solute.initial)
        self._older, self._last_step = self.c.vec.CreateVector(), None  # c^{n-1} and k_{n-1} (BDF2)
        c, v = self.space.TnT()
        self._mass_coefficient = ng.Parameter(1.0)  # 1/dt (Euler) or (1 + 2w)/((1 + w) dt) (BDF2)
        self.mass = ng.BilinearForm(c * v * w * ng.dx).Assemble()  # M, of the sub-steps' histories
        self._matrix = self.step_form(self._mass_coefficient, solute.D, self.permeability)
        self._sink = self.sink_form(self.permeability) if solute.c_ext else None
        self.surface_permeability = None  # at the surface points, of the last advance
        self._assembled = self._factorised = None  # (mass coefficient, permeability) of each
        self.seconds = dict.fromkeys(("assembly", "factorisation", "solve"), 0.0)
        self.factorisations = 0  # of the matrix, since the field was made
        # if a list: each sub-step of the last advance as (a0, alpha, beta, c) with
        # (a0 M + D K + P S) c = alpha M c_prev - beta M c_older + sink (for gelsurf.sensitivity)
        self.substeps = None

    @cached_property
    def permeability(self):
        """``k (J_s delta)^n`` of `eq:drugflux` on every S (each with its own delta), at the gel's
        current state (a coefficient function of the state, made once)."""
        p = self.problem
        return self.permeability_of(p.area_stretch(), p.thickness_stretch())

    def permeability_of(self, area_stretch, thickness_stretch, k=None, n=None):
        """``k (J_s delta)^n`` of `eq:drugflux` for the given J_s and delta (coefficient functions),
        with the solute's k and n unless given (e.g. as Parameters to differentiate by)."""
        k = self.solute.k if k is None else k
        return k * (area_stretch * thickness_stretch) ** (self.solute.n if n is None else n)

    def step_form(self, mass_coefficient=None, D=None, permeability=None):
        """The form of ``mass_coefficient M + D K + P S`` (M the mass, K the stiffness on the body, S
        the mass on the membranes; the terms not given left out): with all three, a sub-step's
        matrix A; with some, a derivative of A."""
        c, v = self.space.TnT()
        w, mesh = self.problem.kin.weight, self.problem.mesh
        terms = []
        if mass_coefficient is not None:
            terms.append(mass_coefficient * c * v * w * ng.dx)
        if D is not None:
            terms.append(D * ng.grad(c) * ng.grad(v) * w * ng.dx)
        if permeability is not None:
            terms.append(permeability * c * v * w * ng.ds(definedon=mesh.Boundaries(self.problem.membrane_region)))
        return ng.BilinearForm(sum(terms[1:], terms[0]))

    def sink_form(self, permeability):
        """The form of ``P c_ext`` on the membranes: the inflow from outside of `eq:drugflux`."""
        v, mesh = self.space.TestFunction(), self.problem.mesh
        ds = ng.ds(definedon=mesh.Boundaries(self.problem.membrane_region))
        return ng.LinearForm(permeability * self.solute.c_ext * v * self.problem.kin.weight * ds)

    def advance(self, dt):
        """Advance by the gel's step ``dt``: in ``ceil(dt / max_step)`` equal sub-steps (one if
        ``max_step`` is None), with the release law at the end of the gel step.  The
        factorisation is reused (a changed matrix is solved by CG preconditioned with it)."""
        substeps = 1 if self.max_step is None else max(1, math.ceil(dt / self.max_step * (1 - 1e-12)))
        t_end, dt = self.problem.time + dt, dt / substeps
        permeability = self.problem.sampler.at_surface_points(self.permeability)
        self._require_finite(permeability, "its permeability k (J_s delta)^n at the membranes", t_end)
        self.surface_permeability = permeability
        with timed(self.seconds, "assembly"):
            sink = self._sink.Assemble().vec if self._sink is not None else None
        rhs = self.c.vec.CreateVector()
        if self.substeps is not None:
            self.substeps.clear()
        with one_blas_thread():
            for _ in range(substeps):
                ratio = dt / self._last_step if self._last_step else None
                bdf2 = self.scheme == "bdf2" and ratio is not None and ratio <= 2
                a0 = (1 + 2 * ratio) / ((1 + ratio) * dt) if bdf2 else 1 / dt
                # (1+2w)/(1+w) c^{n+1} - (1+w) c^n + w^2/(1+w) c^{n-1} = dt * rate (BDF2)
                alpha, beta = ((1 + ratio) / dt, ratio**2 / ((1 + ratio) * dt)) if bdf2 else (1 / dt, 0.0)
                rhs.data = alpha * (self.mass.mat * self.c.vec)
                if beta:
                    rhs.data -= beta * (self.mass.mat * self._older)
                if sink is not None:
                    rhs.data += sink
                self._older.data = self.c.vec
                self._solve(rhs, a0, permeability)
                self._last_step = dt
                if self.substeps is not None:
                    self.substeps.append((a0, alpha, beta, self.c.vec.FV().NumPy().copy()))
        self._require_finite(self.c.vec.FV().NumPy(), "its concentration", t_end)

    def _require_finite(self, values, what, t):
        """ConvergenceError naming the solute, ``what`` and the time ``t`` unless every one of
        ``values`` (this rank's; decided on all ranks alike) is finite."""
        if parallel.maximum(float(not np.all(np.isfinite(values))), self.problem.mesh) > 0:
            s = self.solute
            raise ConvergenceError(f"{s.name}: {what} is not finite in the step to t = {t:.6g} s (release law "
                                   f"eq:drugflux with k = {s.k:g} m/s, n = {s.n:g}, D = {s.D:g} m^2/s)")

    def _solve(self, rhs, mass_coefficient, permeability):
        """``c = A^-1 rhs`` for the step's matrix A.  The last factorisation serves as it is
        while A is the factorised matrix (see :func:`_same`); for a changed A, as the
        preconditioner of CG (A is symmetric positive definite), which converges in a few
        iterations while A is close to the factorised matrix; only when it does not is A
        factorised anew."""
        step = (mass_coefficient, permeability)
        mesh = self.problem.mesh
        if not _same(self._assembled, step, mesh):
            self._mass_coefficient.Set(mass_coefficient)
            with timed(self.seconds, "assembly"):
                self._matrix.Assemble()
            self._assembled = step
        if _same(self._factorised, step, mesh):
            with timed(self.seconds, "solve"):
                self.c.vec.data = self._inverse * rhs
            return
        if self._factorised is not None and CG_MAX_ITERATIONS > 0:
            scale = math.sqrt(abs(ng.InnerProduct(rhs, self.c.vec)))  # ~ |c|_A
            cg = CGSolver(self._matrix.mat, self._inverse, atol=CG_TOLERANCE * scale, maxiter=CG_MAX_ITERATIONS)
            solution = self.c.vec.CreateVector()
            solution.data = self.c.vec
            with timed(self.seconds, "solve"):
                cg.Solve(rhs, solution, initialize=False)
            if cg.residuals[-1] <= CG_TOLERANCE * scale:
                self.c.vec.data = solution
                return
        with timed(self.seconds, "factorisation"):
            self._inverse = self._matrix.mat.Inverse(inverse=solute_factorisation(mesh))
        self._factorised = step
        self.factorisations += 1
        with timed(self.seconds, "solve"):
            self.c.vec.data = self._inverse * rhs

    def checkpoint_state(self):
        """What the next step reads (see :mod:`gelsurf.checkpoint`)."""
        return {"c": self.c.vec.FV().NumPy().copy(), "older": self._older.FV().NumPy().copy(),
                "last_step": self._last_step}

    def restore_state(self, saved):
        """Continue from ``saved`` (of :meth:`checkpoint_state`), assembling and factorising anew."""
        from .checkpoint import copy_into

        copy_into(self.c.vec, saved["c"], "solute field")
        copy_into(self._older, saved["older"], "solute's previous field")
        self._last_step = saved["last_step"]
        self._assembled = self._factorised = None

    def amount(self):
        """``int c`` over the body's reference volume (with the axisymmetric weight)."""
        return self.problem.integrate(self.c)

    def release_rate(self):
        """Outflow through S, ``int_S k (J_s delta)^n (c - c_ext)`` (per second, in units of c times volume)."""
        p = self.problem
        flux = self.permeability * (self.c - self.solute.c_ext) * p.kin.weight
        return float(ng.Integrate(flux, p.mesh, ng.BND, definedon=p.mesh.Boundaries(p.membrane_region),
                                  order=2 * self.space.globalorder))  # the rule the step's matrix uses
