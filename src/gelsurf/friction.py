"""Directional dry friction (docs/theory.md#directional-friction) solved by an active set, one state per edge.

Each :class:`gelsurf.boundary.DirectionalFriction` edge either *sticks* (its
displacement component along the axis keeps the value of the previous step: a
Dirichlet condition on those DOFs) or *slides* forward or backward under the line load
``-forward`` or ``+backward`` (N/m) plus the viscous force ``-viscosity * velocity``.
Per backward-Euler step the states are iterated to consistency:

- a sticking edge whose reaction R (the substrate's force on the body, N) leaves
  ``[-forward l, backward l]`` (l the edge length) starts sliding, forward if R is
  below the range, backward if above;
- a sliding edge whose mean increment opposes its direction sticks.

Each change re-solves the step (a fresh tangent: the free DOFs changed).  The states of
the last step are the first guess of the next.  The friction forces are exact, not
regularised: with ``viscosity = 0`` the solution is that of rate-independent dry
friction; the viscous term matters only where that solution is not unique.
"""

from __future__ import annotations

import ngsolve as ng
import numpy as np

from . import parallel
from .boundary import AXES
from .layout import DISPLACEMENT, measure
from .newton import NewtonFailure

STICK, FORWARD, BACKWARD = "stick", "forward", "backward"
# switches tried per step before the step is given up (and retried smaller)
MAX_PASSES = 8
# the reaction and increment tests' tolerances, relative to the force scale
# (energy scale / size) and to the size of the body
FORCE_TOLERANCE = 1e-6
INCREMENT_TOLERANCE = 1e-9


class _Edge:
    """One friction edge: its DOFs, parameters and state."""

    def __init__(self, problem, friction):
        self.friction = friction
        mesh, k = problem.mesh, AXES[friction.axis]
        self.region = mesh.BBoundaries(friction.edge)
        self.axis = k
        names = "xyz"[: mesh.dim]
        held = ng.VectorH1(mesh, order=problem.space.components[0].globalorder,
                           **{f"dirichlet{names[k]}_bbnd": friction.edge})
        self.dofs = np.zeros(problem.space.ndof, dtype=bool)  # the edge's axis DOFs in the product space
        self.dofs[: held.ndof] = ~np.array(list(held.FreeDofs()), dtype=bool)
        self.indices = [int(i) for i in np.flatnonzero(self.dofs)]
        one = ng.GridFunction(problem.space)  # the unit translation along the axis
        one.components[0].Set(ng.CF(tuple(float(i == k) for i in range(mesh.dim))))
        self.unit = one.vec.FV().NumPy()[self.dofs].copy()
        self.length = problem.integrate(1.0, edge=friction.edge)
        self.reference = problem.integrate(ng.CF((ng.x, ng.y, ng.z)[k]), edge=friction.edge) / self.length
        self.force = ng.Parameter(0.0)  # line load on the body while sliding (N/m)
        self.viscosity = ng.Parameter(0.0)
        self.state = STICK

    def load(self):
        """The line load and viscosity of the current state."""
        f = self.friction
        self.force.Set({STICK: 0.0, FORWARD: -f.forward, BACKWARD: f.backward}[self.state])
        self.viscosity.Set(0.0 if self.state == STICK else f.viscosity)


class FrictionContacts:
    """The active set of a :class:`gelsurf.problem.GelProblem`'s friction edges."""

    def __init__(self, problem, frictions):
        self.problem = problem
        self.edges = [_Edge(problem, f) for f in frictions]
        size = problem.integrate(1.0) ** (1 / problem.mesh.dim)
        self.force_tolerance = FORCE_TOLERANCE * problem.energy_scale / size
        self.increment_tolerance = INCREMENT_TOLERANCE * size
        self.switches = 0

    def add_terms(self, form, u, u_previous, dt, weight, measure):
        """The sliding edges' line loads and viscous forces as energies in ``form``."""
        for e in self.edges:
            slip = u[e.axis] - u_previous[e.axis]
            form += ng.Variation((-e.force * u[e.axis] + e.viscosity / (2 * dt) * slip**2) * weight
                                 * measure(e.region))

    @property
    def states(self):
        return [e.state for e in self.edges]

    @states.setter
    def states(self, states):
        for e, s in zip(self.edges, states):
            e.state = s

    def freedofs(self, free):
        """``free`` without the axis DOFs of the sticking edges."""
        free = ng.BitArray(free)
        for e in self.edges:
            if e.state == STICK:
                for i in e.indices:
                    free.Clear(i)
        return free

    def held(self):
        """The mask of the sticking edges' axis DOFs in the product space: those the step holds at
        their previous values."""
        mask = np.zeros(self.problem.space.ndof, dtype=bool)
        for e in self.edges:
            if e.state == STICK:
                mask |= e.dofs
        return mask

    def hold(self):
        """Sticking edges keep their previous axis displacement; every edge gets its load."""
        p = self.problem
        for e in self.edges:
            e.load()
        held = self.held()
        p.state.vec.FV().NumPy()[held] = p.previous.vec.FV().NumPy()[held]

    def history_form(self, dt):
        """The sliding edges' viscous forces' dependence on the displacement before the step, as a
        bilinear form of it (``-viscosity/dt u_prev v``, the part of ``viscosity/dt (u - u_prev) v``
        that reads it): the friction's part of ``dR/dx_{n-1}``."""
        p = self.problem
        before, v = p.space.TrialFunction()[DISPLACEMENT], p.space.TestFunction()[DISPLACEMENT]
        a = ng.BilinearForm(p.space, symmetric=False)
        for e in self.edges:
            a += -e.viscosity / dt * before[e.axis] * v[e.axis] * p.kin.weight * measure(e.region)
        return a

    def solve(self, newton_solve):
        """Iterate the step's states to consistency; ``newton_solve(freedofs)`` solves the
        step with given states and returns its iterations.  Returns the iterations of all
        passes; raises :class:`NewtonFailure` if the states do not settle."""
        p = self.problem
        iterations = 0
        for _ in range(MAX_PASSES):
            self.hold()
            iterations += newton_solve(p.freedofs())
            if not self._switch():
                return iterations
            self.switches += 1
            p.tangent.solver = None  # the free DOFs (and the matrix) changed
        raise NewtonFailure(f"the stick/slide states of the friction edges did not settle in {MAX_PASSES} "
                            f"passes (last: {dict(zip((e.friction.edge for e in self.edges), self.states))})")

    def _residual(self):
        """The problem's residual at its current state, as an array."""
        p = self.problem
        residual = p.state.vec.CreateVector()
        p.form.Apply(p.state.vec, residual)
        return residual.FV().NumPy()

    def _held_reaction(self, e, r):
        """The substrate's force on the body (N) at the sticking edge ``e``: the residual ``r``
        at its held DOFs, weighted by the unit translation (r is distributed under MPI: each
        rank holds its share)."""
        return parallel.total(float(np.dot(r[e.dofs], e.unit)), self.problem.mesh)

    def _switch(self):
        """Change every inconsistent edge's state; True if any changed."""
        r = self._residual()
        changed = False
        for e in self.edges:
            f = e.friction
            if e.state == STICK:
                reaction = self._held_reaction(e, r)
                if reaction < -f.forward * e.length - self.force_tolerance:
                    e.state, changed = FORWARD, True
                elif reaction > f.backward * e.length + self.force_tolerance:
                    e.state, changed = BACKWARD, True
            else:
                slip = self.slip(e)
                if (slip < -self.increment_tolerance) if e.state == FORWARD else (slip > self.increment_tolerance):
                    e.state, changed = STICK, True
        return changed

    def slip(self, e):
        """Mean increment of the edge's axis displacement over the step (m)."""
        p = self.problem
        u, u0 = p.displacement(), p.displacement(p.previous)
        return p.integrate(u[e.axis] - u0[e.axis], edge=e.friction.edge) / e.length

    def reaction(self, e):
        """The substrate's force on the body along the axis at edge ``e`` (N): the
        residual at its held DOFs if it sticks, the friction force if it slides."""
        p = self.problem
        if e.state != STICK:
            velocity = self.slip(e) / p.last_dt if p.last_dt else 0.0
            return (float(e.force.Get()) - e.friction.viscosity * velocity) * e.length
        return self._held_reaction(e, self._residual())

    def position(self, name):
        """Mean coordinate of edge ``name`` along its axis in the current configuration (m)."""
        e = next(e for e in self.edges if e.friction.edge == name)
        u = self.problem.displacement()
        return e.reference + self.problem.integrate(u[e.axis], edge=e.friction.edge) / e.length
