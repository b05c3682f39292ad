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
chord.  So a run with sensitivities takes other Newton iterations than one without, and its
states differ by Newton's tolerance; where the steps follow Newton (they grow after easy
solves and are cut after failed ones) they may differ too, fixed steps or steps sized by a
time tolerance do not.  The steps are the ones the run took: this is the derivative of the
solution that was computed, not of the time-continuous one.
"""

from __future__ import annotations

import dataclasses
import re

import ngsolve as ng
import numpy as np

from . import forms, schemes
from .body import area_stretch
from .boundary import Bath, Flux
from .chi import ConstantChi
from .direct import Direct
from .errors import ConfigError
from .laws import law_number, reference_bath
from .layout import POTENTIAL, region, set_on_boundary
from .newton import one_blas_thread, timed
from .solute import same_permeability, solute_factorisation
from .solvers import PetscMumps
from .stepping import integrate

# The relative step of the central differences of closed forms: the initial potential (the
# reference state's bath, of the body's constants), a history's value (of its numbers) and a
# chi law's value (of its numbers).
INITIAL_STEP = 1e-5


class Sensitivities:
    """``d(state)/d(theta)`` of ``problem`` for each name in ``names``, kept along its run:
    build it before the first step, call :meth:`update` after every accepted one
    (``integrate(..., on_step=...)``).  ``values[j]`` is the GridFunction of
    ``d(state)/d(names[j])``.  A name is a constant of :data:`gelsurf.laws.DIFFERENTIABLE` or a
    number of a chi(T) law, ``body.chi.NUMBER`` or ``membrane.chi_s.NUMBER`` (given to the
    problem as ``differentiable``), or ``bath[BOUNDARY].ATTRIBUTE`` or
    ``flux[BOUNDARY].ATTRIBUTE``, a number of the history of the problem's bath or flux on
    BOUNDARY, or ``solute[NAME].D``, ``.k`` or ``.n``, a constant of the solute NAME's
    transport and release law (`eq:drugflux`).  Each solute's ``d(c)/d(names[j])`` follows
    the gel's (:meth:`solute_amount`).

    For the paper's incompressible body with backward Euler or sdirk2, with a direct solver of
    the tangent (serial, or under MPI the gathered one or PETSc's MUMPS); the boundary data not
    named are held fixed, the initial potential follows the constants where the problem derives
    it from them (its reference bath).  With friction its stick/slide states are held as each
    step settled them: a sticking edge's axis DOFs keep ``s_{n-1}``, a sliding edge's viscous
    force adds its history term (:meth:`gelsurf.friction.FrictionContacts.history_form`)."""

    def __init__(self, problem, names):
        names = tuple(names)
        solute_names = {n for n in names if _solute_constant(problem, n)}
        self._data = [None if n in solute_names else _history_value(problem, n) for n in names]
        missing = [n for n, b in zip(names, self._data)
                   if b is None and n not in problem.laws.parameters and n not in solute_names]
        if missing:
            raise ConfigError(f"sensitivity to {missing[0]!r}: build the problem with "
                              f"differentiable={names!r} (its forms carry {sorted(problem.laws.parameters)}), "
                              f"or name a number of a bath's or a flux's history as bath[BOUNDARY].ATTRIBUTE, "
                              f"flux[BOUNDARY].ATTRIBUTE")
        why = _unsupported(problem)
        if why:
            raise ConfigError(f"sensitivities: {why}")
        self.problem, self.names = problem, names
        # per name: (a chi law, the number of it) for a chi law's number, else (None, None)
        self._laws = [_chi_law(problem, n) for n in names]
        # the Parameter each theta's forms are differentiated by: a constant's, or a flux's value
        # (none for a bath's number, held as Dirichlet data, nor for a solute's, which the gel does not read)
        self.parameters = [None if n in solute_names else problem.laws.parameters[n] if b is None else
                           problem.params.of(b[0]) if isinstance(b[0], Flux) else None
                           for n, b in zip(names, self._data)]
        space = problem.space
        self.values = [ng.GridFunction(space) for _ in names]
        terms = forms.residual_terms(problem, problem.params, problem.previous, problem.stage,
                                     problem.integration_order)
        self._by_theta = [None if theta is None else _differentiated(problem.space, terms, theta)
                          for theta in self.parameters]
        self._history = forms.history_form(problem, problem.integration_order)
        self._slip = problem.contacts.history_form(problem.params.dt) if problem.contacts else None
        self._initial()
        self._start = problem.state.vec.CreateVector()  # the initial state, until the first step
        self._start.data = problem.state.vec
        self._solutes_only = len(solute_names) == len(names)
        self._solutes = [_SoluteSensitivity(problem, field, names, not self._solutes_only)
                         for field in problem.solutes]

    def _chi_slopes(self):
        """Per name: d chi / d NUMBER at the problem's temperature now for a chi law's number, else 1."""
        T = float(self.problem.laws.T.Get())
        return [1.0 if law is None else _chi_slope(law, number, T) for law, number in self._laws]

    def _initial(self):
        """``s_0``: zero, but on the potential fields where the problem's initial potential is its
        reference bath (:func:`gelsurf.laws.reference_bath`) of the body's constants."""
        p = self.problem
        for name, value, bath, (law, number) in zip(self.names, self.values, self._data, self._laws):
            value.vec[:] = 0
            if bath or not p.mu_initial_derived or not name.startswith("body."):
                continue
            T = float(p.laws.T.Get())
            slope = _bath_slope(p.body, name.split(".")[1], T) / p.mu_scale
            if law is not None:
                slope *= _chi_slope(law, number, T)
            value.components[POTENTIAL].Set(slope)
            for m, (_, s) in zip(p.membranes, p.layout.surface):
                if s is not None:  # a resistive membrane's own mu_s
                    value.components[s].Set(slope, ng.BND, definedon=p.mesh.Boundaries(m.region))

    def update(self):
        """``s_n`` from ``s_{n-1}`` after the step to the problem's current state (its
        ``previous`` the state before, its data the step's): one tangent-linear solve per
        solve of the step (sdirk2: its two stages, before the first step under a time
        tolerance also its settling solve), each linearised where that solve converged.  If
        every name is a solute's constant, which the gel does not read, the gel's stay zero and
        only the solutes' are stepped."""
        if not self._solutes_only:
            self._update_gel()
        for solute in self._solutes:
            solute.update(self.values)

    def solute_amount(self, name):
        """``d/dtheta`` of the amount of the solute ``name`` (``int c``, as its ``amount()``) for
        each theta (an array)."""
        for solute in self._solutes:
            if solute.field.solute.name == name:
                return np.array([self.problem.integrate(v) for v in solute.values])
        raise ConfigError(f"sensitivities: the problem has no solute {name!r}")

    def _update_gel(self):
        p = self.problem
        t, dt = p.time, p.last_dt
        if p.time_scheme == "euler":
            self.values = self._solve(p.state.vec, t, [(1.0, p.previous.vec, self.values)])
            self._start = None
            return
        gamma, kappa = schemes.GAMMA, (1 - schemes.GAMMA) / schemes.GAMMA
        before = self.values
        if self._start is not None and p.scheme.tolerance:  # sdirk2 settled the initial state first
            settled = p.previous.vec.CreateVector()
            settled.data = p.previous.vec
            before = self._at(t - dt, 0.0, 0.0, 0.0, lambda: self._solve(
                settled, t - dt, [(1.0, self._start, before)], previous=self._start))
        self._start = None
        first = self._at(t - dt + gamma * dt, dt, gamma * dt, 0.0, lambda: self._solve(
            p.stage.vec, t - dt + gamma * dt, [(1.0, p.previous.vec, before)]))
        self.values = self._at(t, dt, gamma * dt, kappa, lambda: self._solve(
            p.state.vec, t, [(1.0 - kappa, p.previous.vec, before), (kappa, p.stage.vec, first)]))

    def _at(self, time, step, dt_eff, kappa, solve):
        """``solve()`` with the problem's data at ``time`` (read as for a solve ending a ``step``),
        its solves' ``dt_eff`` and sdirk2's history weight ``kappa``; then the data of the step
        just taken again."""
        p = self.problem
        p.params.dt.Set(dt_eff)
        p.params.kappa.Set(kappa)
        p.set_time(time, step)
        try:
            return solve()
        finally:
            p.params.kappa.Set(0.0)
            p.params.dt.Set(p.scheme.effective_dt(p.last_dt))
            p.set_time(p.time, p.last_dt)

    def _solve(self, at, time, histories, previous=None):
        """The sensitivities of the solve that converged at ``at`` (a state vector) with the data
        at ``time``: for each theta ``-K^-1 (dR/dtheta + sum_i w_i H(x_i) s_i + K d)``, plus
        ``d``, the derivative of the held DOFs' values (:meth:`_fixed`); ``histories`` the (w_i,
        x_i, s_i (one per theta)) of the states the solve's history reads, the first the state's
        before the step; ``previous``: the state before, if not the problem's.  K is factorised in the
        problem's own form and solver: the next Newton solve starts from this state and reuses it
        as its first chord."""
        p = self.problem
        tangent = p.tangent
        held = p.previous.vec.CreateVector()
        held.data = p.previous.vec
        if previous is not None:
            p.previous.vec.data = previous
        try:
            with one_blas_thread():
                with timed(tangent.seconds, "assembly"):
                    p.form.AssembleLinearization(at)
                tangent.assemblies += 1
                with timed(tangent.seconds, "factorisation"):
                    tangent.solver = p.linear_solver.factor(p.form.mat, p.freedofs())
                sticking = p.contacts.held() if p.contacts is not None else None
                rhs, fixed = [], []  # per theta: dR/dtheta, and d (None: no fixed DOF moves)
                for form, named, scale, before in zip(self._by_theta, self._data, self._chi_slopes(),
                                                      histories[0][2]):
                    v = p.state.vec.CreateVector()
                    v[:] = 0
                    if form is not None:
                        form.Apply(at, v)  # a flux's: dR/dq, times dq/dtheta; a chi law's: dR/dchi dchi/dtheta
                        v.data *= scale
                    if named is not None and isinstance(named[0], Flux):
                        v.data *= _slope(named, time)
                    rhs.append(v)
                    fixed.append(self._fixed(named, time, before, sticking))
                for weight, x, directions in histories:
                    self._history.AssembleLinearization(x)
                    for v, direction in zip(rhs, directions):
                        v.data += weight * (self._history.mat * direction.vec)
                if sticking is not None:  # a sliding edge's viscous force reads the displacement before
                    self._slip.Assemble()
                    for v, before in zip(rhs, histories[0][2]):
                        v.data += self._slip.mat * before.vec
                out = []
                for v, d in zip(rhs, fixed):
                    if d is not None:
                        v.data += p.form.mat * d.vec
                    value = ng.GridFunction(p.space)
                    value.vec.data = -1.0 * (tangent.solver * v)  # zero on the fixed DOFs
                    if d is not None:
                        value.vec.data += d.vec
                    out.append(value)
        finally:
            p.previous.vec.data = held
        return out

    def _fixed(self, named, time, before, sticking):
        """``d``, the derivative of the values of the DOFs the solve holds, as a state vector (None
        where none moves): a bath's potential on its DOFs for a bath's number ``named`` (its slope
        at ``time``, J/mol per unit theta), and with friction (``sticking``, the mask of the sticking
        edges' DOFs) the sensitivity ``before`` of the state before the step on those DOFs, which
        keep its displacement."""
        p = self.problem
        bath = named is not None and not isinstance(named[0], Flux)
        if not bath and sticking is None:
            return None
        d = ng.GridFunction(p.space)
        if bath:
            set_on_boundary(d.components[p.layout.potential_of(named[0])], _slope(named, time) / p.mu_scale,
                            region(p.mesh, named[0]))
        if sticking is not None:
            d.vec.FV().NumPy()[sticking] = before.vec.FV().NumPy()[sticking]
        return d

    def of(self, quantity, boundary=None):
        """``d/dtheta`` of ``problem.integrate(quantity(state), boundary)`` for each theta (an array),
        ``quantity`` a function of a GridFunction of the problem's space, such as
        ``problem.volume_ratio``: its Diff by theta and by the state's fields in the direction
        ``s_n``, integrated by the same rule."""
        p = self.problem
        cf = quantity(p.state)
        out = []
        for theta, value, scale in zip(self.parameters, self.values, self._chi_slopes()):
            d = ng.CF(0.0) if theta is None else scale * cf.Diff(theta)
            for field, direction in zip(p.state.components, value.components):
                d = d + cf.Diff(field, direction)
            out.append(p.integrate(d, boundary=boundary))
        return np.array(out)


def along(problem, names, quantity, times, control):
    """Run ``problem`` by ``integrate`` to ``times[-1]``, landing on every one of ``times``, with
    :class:`Sensitivities` to ``names`` (none: a plain run); returns (the times of every step
    taken, ``problem.integrate(quantity(state))`` at ``times``, its derivatives there (an array
    of ``len(times)`` x ``len(names)``; empty without names))."""
    sens = Sensitivities(problem, names) if names else None
    steps, values, slopes = [], [], []

    def record(p):
        if sens:
            sens.update()
        steps.append(p.time)
        if np.any(np.isclose(p.time, times, rtol=1e-12, atol=0)):
            values.append(p.integrate(quantity(p.state)))
            if sens:
                slopes.append(sens.of(quantity))

    integrate(problem, times[-1], control, stops=times, on_step=record)
    return np.array(steps), np.array(values), np.array(slopes)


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


SOLUTE_CONSTANT = re.compile(r"solute\[(.+)\]\.(D|k|n)")


def _solute_constant(problem, name):
    """(the solute field, the attribute) that ``name`` = "solute[NAME].D" (or .k, .n) names; None
    for another name; ConfigError if the problem has no such solute."""
    found = SOLUTE_CONSTANT.fullmatch(name)
    if found is None:
        return None
    fields = [f for f in problem.solutes if f.solute.name == found.group(1)]
    if not fields:
        raise ConfigError(f"sensitivity to {name!r}: the problem has no solute {found.group(1)!r} "
                          f"(its solutes: {', '.join(f.solute.name for f in problem.solutes) or 'none'})")
    return fields[0], found.group(2)


class _SoluteSensitivity:
    """``d(c)/d(theta)`` of one solute field, stepped with its sub-steps (their records,
    ``field.substeps``).  A sub-step solves ``A c = alpha M c_prev - beta M c_older + sink`` with
    ``A = a0 M + D K + P S``, the permeability ``P = k (J_s delta)^n`` at the gel step's end
    state x; so ``A s = alpha M s_prev - beta M s_older - dA/dtheta c + dsink/dtheta``, where
    the derivatives of P are by the solute's constant and by x in the direction of the gel's
    sensitivity at the step's end (both symbolic, ``Diff``; the latter left out where no name
    moves the gel, ``gel_moves``).  c's initial value is held fixed."""

    def __init__(self, problem, field, names, gel_moves=True):
        field.substeps = []
        self.field, self.problem, self.gel_moves = field, problem, gel_moves
        self.permeability, self.inverses = None, {}  # at the surface points, and A^-1 by a0, of the last update
        space, solute = field.space, field.solute
        self.values = [ng.GridFunction(space) for _ in names]
        self.older = [v.vec.CreateVector() for v in self.values]
        for o in self.older:
            o[:] = 0
        self.c = ng.GridFunction(space)  # a sub-step's c
        self.directions = [ng.GridFunction(problem.space) for _ in names]  # the gel's sensitivities
        self.a0 = ng.Parameter(1.0)
        self.matrix = field.step_form(self.a0, solute.D, field.permeability)
        # per theta: dA/dtheta as a matrix (by the rules of A's own terms) and dsink/dtheta
        self.matrices, self.sinks = [], []
        for name, direction in zip(names, self.directions):
            dP = self._permeability_slope(direction) if gel_moves else ng.CF(0.0)
            own = _solute_constant(problem, name)
            attribute = own[1] if own and own[0] is field else None
            if attribute in ("k", "n"):  # P of that constant as a Parameter, differentiated by it
                theta = ng.Parameter(getattr(solute, attribute))
                dP = dP + field.permeability_of(problem.area_stretch(), problem.thickness_stretch(),
                                                **{attribute: theta}).Diff(theta)
            self.matrices.append(field.step_form(D=1.0 if attribute == "D" else None, permeability=dP.Compile()))
            self.sinks.append(field.sink_form(dP) if solute.c_ext else None)

    def _permeability_slope(self, direction):
        """dP at the state in the direction of the state vector ``direction``: P of the state
        moved by eps times it, differentiated by eps at 0 (NGSolve's Diff by a state field
        through the surface gradient's trace does not work; the surface F is affine in u)."""
        p, eps = self.problem, ng.Parameter(0.0)
        at_rest = ng.GridFunction(p.space)
        kin = p.kin
        Fs = kin.surface_F(p.displacement()) + eps * (kin.surface_F(p.displacement(direction))
                                                      - kin.surface_F(p.displacement(at_rest)))
        delta = p.on_membranes(lambda i: p.thickness_stretch_on(i) + eps * p.thickness_stretch_on(i, direction))
        return self.field.permeability_of(area_stretch(Fs), delta).Diff(eps)

    def update(self, gel):
        """The sub-steps of the gel step just taken, ``gel`` the gel's sensitivities at its end."""
        for direction, value in zip(self.directions, gel):
            direction.vec.data = value.vec
        mass, rhs = self.field.mass.mat, self.c.vec.CreateVector()
        permeability = self.field.surface_permeability
        moved = self.permeability is None or not same_permeability(self.permeability, permeability,
                                                                    self.problem.mesh)
        if moved:  # A and dA/dtheta change with the permeability; those by the gel's directions always
            self.permeability, self.inverses = permeability, {}
        with one_blas_thread():
            if moved or self.gel_moves:
                for matrix, sink in zip(self.matrices, self.sinks):
                    matrix.Assemble()
                    if sink is not None:
                        sink.Assemble()
            for a0, alpha, beta, c in self.field.substeps:
                if a0 not in self.inverses:
                    self.a0.Set(a0)
                    self.matrix.Assemble()
                    self.inverses[a0] = self.matrix.mat.Inverse(inverse=solute_factorisation(self.problem.mesh))
                inverse = self.inverses[a0]
                self.c.vec.FV().NumPy()[:] = c
                for value, older, matrix, sink in zip(self.values, self.older, self.matrices, self.sinks):
                    rhs.data = alpha * (mass * value.vec) - matrix.mat * self.c.vec
                    if beta:
                        rhs.data -= beta * (mass * older)
                    if sink is not None:
                        rhs.data += sink.vec
                    older.data = value.vec
                    value.vec.data = inverse * rhs


def _chi_slope(law, number, T):
    """d chi(T) / d NUMBER of the chi law ``law`` at the temperature ``T``."""
    return _central_difference(lambda v: float(dataclasses.replace(law, **{number: v})(T)), getattr(law, number))


def _chi_law(problem, name):
    """(the chi law, its number) that ``name`` = "body.chi.NUMBER" or "membrane.chi_s.NUMBER" names
    in ``problem``; (None, None) for another name."""
    found = law_number(name)
    if found is None:
        return None, None
    of, number = found
    return (problem.body.chi if of == "body.chi" else problem.membranes[0].chi_s), number


def _history_value(problem, name):
    """(the condition, the attribute) that ``name`` = "bath[BOUNDARY].ATTRIBUTE" or
    "flux[BOUNDARY].ATTRIBUTE" names: a number of the history of the problem's bath (or flux) on
    BOUNDARY, e.g. an Exponential's ``end`` or ``tau``; None for another name; ConfigError if
    there is no such condition or number."""
    found = re.fullmatch(r"(bath|flux)\[(.+)\]\.(\w+)", name)
    if found is None:
        return None
    kind, boundary, attribute = found.groups()
    cls = Bath if kind == "bath" else Flux
    conditions = [bc for bc in problem.bcs if type(bc) is cls and bc.boundary == boundary]
    if not conditions:
        raise ConfigError(f"sensitivity to {name!r}: the problem has no {kind} on {boundary!r}")
    history = _history(conditions[0])
    numbers = [f.name for f in dataclasses.fields(history)] if dataclasses.is_dataclass(history) else []
    if attribute not in numbers or not isinstance(getattr(history, attribute), (int, float)):
        raise ConfigError(f"sensitivity to {name!r}: its history {type(history).__name__} has no number "
                          f"{attribute!r} (it has {', '.join(numbers) or 'none'})")
    return conditions[0], attribute


def _history(condition):
    return condition.mu_e if isinstance(condition, Bath) else condition.q


def _slope(named, time):
    """d(value at ``time``)/d(attribute) of the history of ``named`` = (condition, attribute)."""
    condition, attribute = named
    history = _history(condition)
    return _central_difference(lambda v: float(dataclasses.replace(history, **{attribute: v})(time)),
                               getattr(history, attribute))


def _central_difference(f, value):
    """``df/dx`` at ``value`` by central differences of relative steps :data:`INITIAL_STEP` and half
    of it, extrapolated (their error falls as the step^4): for the closed forms of a history's
    value, of the reference bath and of a chi law (a tanh law's T_t of 301 K across a delta_T of
    0.5 K: about 1e-12, where one difference would err by 1e-5)."""
    central = [(f(value + h) - f(value - h)) / (2 * h) for h in (INITIAL_STEP * (abs(value) or 1.0) * k
                                                                 for k in (1, 0.5))]
    return (4 * central[1] - central[0]) / 3


def _unsupported(problem):
    """Why ``problem`` has no sensitivities here (None if it has)."""
    if problem.compressible:
        return "the peer's compressible body is not differentiated (body.bulk_modulus = inf needed)"
    if problem.layout.condensed:
        return "the u-p-mu formulation is not differentiated (its tangent is condensed): use formulation 'u-mu'"
    if not isinstance(problem.linear_solver, (Direct, PetscMumps)):
        return ("they need a direct solver of the tangent (solver 'direct' or 'petsc-mumps', or 'auto' on a problem "
                "that small)")
    return None


def _bath_slope(body, attribute, T):
    """d(reference bath)/d(body.attribute) at temperature T."""
    def bath(v):
        changed = {attribute: ConstantChi(v) if attribute == "chi" else v}
        return reference_bath({None: dataclasses.replace(body, **changed)}, T)

    return _central_difference(bath, float(body.chi(T)) if attribute == "chi" else getattr(body, attribute))
