"""Forward sensitivities of the discrete solution to material constants
(docs/theory.md#sensitivities).

A backward-Euler step n solves ``R(x_n; x_{n-1}, theta) = 0`` (:mod:`gelsurf.forms`), so the
sensitivity ``s_n = dx_n/dtheta`` of its converged state solves the tangent-linear equation

    K_n s_n = -(dR/dtheta + dR/dx_{n-1} s_{n-1}),        K_n = dR/dx_n at x_n,

with ``s_0`` the derivative of the initial state.  ``dR/dtheta`` is the residual of the
integrands differentiated by the theta Parameter (NGSolve's ``Diff``, symbolic);
``dR/dx_{n-1}`` is the linearisation of the residual's history terms (the solvent of the
state before the step), with that state as their unknowns; ``K_n`` is the exact tangent at
the converged state, factorised once per step for every theta, in the problem's own form and
solver: Newton's next step starts at that state, so it reuses the factorisation as its first
chord (a run with sensitivities takes the steps of one without, but its Newton iterations
differ, and its states by Newton's tolerance).  The
steps are the ones the run took: this is the derivative of the solution that was computed,
not of the time-continuous one.
"""

from __future__ import annotations

import dataclasses

import ngsolve as ng
import numpy as np

from . import forms, parallel
from .chi import ConstantChi
from .errors import ConfigError
from .laws import DIFFERENTIABLE, reference_bath
from .layout import POTENTIAL
from .newton import one_blas_thread, timed
from .solvers import Direct

# The relative step of the central difference that differentiates the initial potential (the
# reference state's bath, a closed form of the body's constants): its error is about 1e-10.
INITIAL_STEP = 1e-5


class Sensitivities:
    """``d(state)/d(theta)`` of ``problem`` for each name in ``names`` (of
    :data:`gelsurf.laws.DIFFERENTIABLE`, given to the problem as ``differentiable``), kept
    along its run: build it before the first step, call :meth:`update` after every accepted
    one (``integrate(..., on_step=...)``).  ``values[j]`` is the GridFunction of
    ``d(state)/d(names[j])``.

    For the paper's incompressible body with backward Euler, without solutes or friction, on
    one process; the data of the boundary conditions are held fixed, the initial potential
    follows the constants where the problem derives it from them (its reference bath)."""

    def __init__(self, problem, names):
        names = tuple(names)
        missing = [n for n in names if n not in problem.laws.parameters]
        if missing:
            raise ConfigError(f"sensitivity to {missing[0]!r}: build the problem with "
                              f"differentiable={names!r} (its forms carry {sorted(problem.laws.parameters)})")
        why = _unsupported(problem)
        if why:
            raise ConfigError(f"sensitivities: {why}")
        self.problem, self.names = problem, names
        self.parameters = [problem.laws.parameters[n] for n in names]
        space = problem.space
        self.values = [ng.GridFunction(space) for _ in names]
        terms = forms.residual_terms(problem, problem.params, problem.previous, None, problem.integration_order)
        self._by_theta = [_differentiated(problem.space, terms, theta) for theta in self.parameters]
        self._history = forms.history_form(problem, problem.integration_order)
        self._initial()

    def _initial(self):
        """``s_0``: zero, but on the potential fields where the problem's initial potential is its
        reference bath (:func:`gelsurf.laws.reference_bath`) of the body's constants."""
        p = self.problem
        for name, value in zip(self.names, self.values):
            value.vec[:] = 0
            if not p.mu_initial_derived or DIFFERENTIABLE[name][0] != "body":
                continue
            slope = _bath_slope(p.body, DIFFERENTIABLE[name][1], float(p.laws.T.Get())) / p.mu_scale
            value.components[POTENTIAL].Set(slope)
            for m, (_, s) in zip(p.membranes, p.layout.surface):
                if s is not None:  # a resistive membrane's own mu_s
                    value.components[s].Set(slope, ng.BND, definedon=p.mesh.Boundaries(m.region))

    def update(self):
        """``s_n`` from ``s_{n-1}`` after the step to the problem's current state (its
        ``previous`` the state before, its data the step's)."""
        p = self.problem
        r = p.state.vec.CreateVector()
        tangent = p.tangent
        with one_blas_thread():
            self._history.AssembleLinearization(p.previous.vec)
            # the exact tangent at x_n, in the problem's own form and solver: Newton's next step
            # starts from x_n, so it reuses this factorisation as its first chord
            with timed(tangent.seconds, "assembly"):
                p.form.AssembleLinearization(p.state.vec)
            tangent.assemblies += 1
            with timed(tangent.seconds, "factorisation"):
                tangent.solver = p.linear_solver.factor(p.form.mat, p.freedofs())
            solver = tangent.solver
            for form, value in zip(self._by_theta, self.values):
                form.Apply(p.state.vec, r)
                r.data += self._history.mat * value.vec  # value: s_{n-1}
                value.vec.data = -1.0 * (solver * r)  # zero on the Dirichlet DOFs: their data are fixed

    def of(self, quantity, boundary=None):
        """``d/dtheta`` of ``problem.integrate(quantity(state), boundary)`` for each theta (an array),
        ``quantity`` a function of a GridFunction of the problem's space, such as
        ``problem.volume_ratio``: its Diff by theta and by the state's fields in the direction
        ``s_n``, integrated by the same rule."""
        p = self.problem
        cf = quantity(p.state)
        out = []
        for theta, value in zip(self.parameters, self.values):
            d = cf.Diff(theta)
            for field, direction in zip(p.state.components, value.components):
                d = d + cf.Diff(field, direction)
            out.append(p.integrate(d, boundary=boundary))
        return np.array(out)


def _differentiated(space, terms, theta):
    """The form whose Apply at a state is ``dR/dtheta`` there: every term's integrand differentiated.
    NGSolve chooses a term's quadrature by the unknowns in its integrand (a derivative that lost
    the potential's was integrated one order lower, 1e-4 off), so each derivative carries its
    term's integrand times a zero Parameter: it is integrated by the term's own rule."""
    same_rule = ng.Parameter(0.0)
    a = ng.BilinearForm(space, symmetric=False)
    for term in terms:
        d = (term.integrand.Diff(theta) + same_rule * term.integrand).Compile()
        a += ng.Variation(d * term.measure) if term.energy else d * term.measure
    return a


def _unsupported(problem):
    """Why ``problem`` has no sensitivities here (None if it has)."""
    if problem.compressible:
        return "the peer's compressible body is not differentiated (body.bulk_modulus = inf needed)"
    if problem.time_scheme != "euler":
        return f"time scheme {problem.time_scheme!r}: only backward Euler ('euler') is differentiated"
    if problem.contacts is not None:
        return "friction's stick/slide states are not differentiated"
    if problem.solutes:
        return "solutes are not differentiated"
    if parallel.ranks() > 1:
        return "they run on one process"
    if not isinstance(problem.linear_solver, Direct):
        return "they need a direct solver of the tangent (solver 'direct', or 'auto' on a problem that small)"
    return None


def _bath_slope(body, attribute, T):
    """d(reference bath)/d(body.attribute) at temperature T by a central difference."""
    value = float(body.chi(T)) if attribute == "chi" else getattr(body, attribute)
    h = INITIAL_STEP * abs(value)

    def bath(v):
        changed = {attribute: ConstantChi(v) if attribute == "chi" else v}
        return reference_bath({None: dataclasses.replace(body, **changed)}, T)

    return (bath(value + h) - bath(value - h)) / (2 * h)

