"""The transient gel problem: large-deformation elasticity coupled with solvent transport in a
body and in the swelling material surfaces on its boundary (docs/theory.md).

:class:`GelProblem` puts the parts together, each in a module of its own, data flowing one way:
:mod:`~gelsurf.layout` (the fields and their Dirichlet sets) and :mod:`~gelsurf.laws` (the
energies) -> :mod:`~gelsurf.forms` (the residual) -> :mod:`~gelsurf.newton` (a solve) ->
:mod:`~gelsurf.schemes` (a step) -> :mod:`~gelsurf.stepping` (step control);
:mod:`~gelsurf.observables` says what a state means and :mod:`~gelsurf.admissibility` whether
it is physical.
"""

from __future__ import annotations

import math

import ngsolve as ng
import numpy as np

from . import compressible as cm
from . import flory_rehner as fr
from . import forms, parallel, schemes, solvers
from .admissibility import Admissibility, PointSampler
from .body import BodyMaterial, BodyRegions, Kinematics
from .boundary import DirectionalFriction, Traction
from .errors import ConfigError
from .friction import FrictionContacts
from .history import Constant
from .laws import Laws, reference_bath
from .layout import (
    BATHS,
    FLUXES,
    FORMULATIONS,
    FieldLayout,
    as_membranes,
    check_boundaries,
    region,
    set_on_boundary,
)
from .newton import DIVERGENCE, NewtonFailure, Tangent, newton, one_blas_thread
from .observables import StateFields
from .solute import SoluteField

__all__ = ["GelProblem", "reference_bath"]

ROOM_TEMPERATURE = Constant(298.0)  # the default T(t), K


class GelProblem(StateFields):
    """A gel body on ``mesh`` with boundary conditions ``bcs`` (:mod:`gelsurf.boundary`).

    Parameters
    ----------
    mesh : ngsolve.Mesh
        3-D, or 2-D for the r–z section of an axisymmetric body.
    body : BodyMaterial or dict
        The gel, or {mesh region: BodyMaterial} (:class:`gelsurf.body.BodyRegions`, e.g. a bilayer).
    bcs : list
        Boundary conditions; a Flux on a membrane's S is its external supply q_e, EdgeBath and
        EdgeFlux act on its edge ∂S.
    axisymmetric : bool
    temperature : history
        T(t) in K; the mixing parameters follow it through their chi(T) laws.
    mu_initial : float, optional
        The uniform initial chemical potential; by default the bath of the reference state
        (`eq:chemeq2` with lambda = 1; docs/theory.md#reference-state-and-bath).
    membrane : Membrane or sequence of Membrane, optional
        Swelling material surfaces on boundaries that share no face (``problem.membranes``).
    solutes : sequence of Solute
        Carried along and released through every S, in sub-steps of at most ``solute_step``
        seconds, as fields of order ``solute_order`` (default ``order``) by ``solute_scheme``
        (:class:`gelsurf.solute.SoluteField`); their fields are ``problem.solutes[i].c``.
    order : int
        Polynomial order of the displacement (the potentials take ``order - 1``).
    tolerance : float, optional
        Newton's tolerance on |du.r|, relative to the energy scale (squared); by default 1e-9,
        or under a ``time_tolerance`` a hundredth of it (:func:`gelsurf.schemes.newton_tolerance`).
    newton_options : dict, optional
        Passed on to :func:`gelsurf.newton.newton` (``update_tolerance``, ``line_search``).
    solver : str, optional
        The tangent's linear solver: "auto" (default), "direct", "iterative" or "petsc-mumps".
    time_scheme : str
        "euler" or "sdirk2" (:mod:`gelsurf.schemes`).
    time_tolerance : float, optional
        sdirk2 only: a step whose estimated error exceeds it raises StepTooLarge and
        :attr:`step_factor` suggests the next step size.
    native_code : bool
        Compile the forms' integrands to machine code (:mod:`gelsurf.native`).
    integration_order : int, optional
        The quadrature order of the forms (default: twice ``order``, NGSolve's).  ``2 (order - 1)``
        still integrates the tangent at the reference state exactly, in fewer points
        (docs/theory.md#quadrature).
    differentiable : sequence of str
        Material constants (names of :data:`gelsurf.laws.DIFFERENTIABLE`, e.g. "body.chi") that
        the forms carry as Parameters, for :class:`gelsurf.sensitivity.Sensitivities`.
    formulation : str
        "u-mu" (default: c follows from J) or "u-p-mu" (c and the swelling constraint's pressure
        are fields too; docs/theory.md#the-u-p-mu-formulation).
    """

    def __init__(self, mesh, body: BodyMaterial | dict, bcs, *, axisymmetric=False, temperature=ROOM_TEMPERATURE,
                 mu_initial=None, membrane=None, solutes=(), solute_step=None, solute_order=None,
                 solute_scheme="euler", order=2, tolerance=None, newton_options=None, solver=None,
                 time_scheme="euler", time_tolerance=None, native_code=False, integration_order=None,
                 differentiable=(), formulation="u-mu"):
        schemes.check(time_scheme, time_tolerance, bcs)
        if formulation not in FORMULATIONS:
            raise ConfigError(f"formulation {formulation!r} is not one of {', '.join(map(repr, FORMULATIONS))}")
        materials = body if isinstance(body, dict) else {None: body}
        self.body = BodyRegions(mesh, body) if isinstance(body, dict) else body
        self.mesh, self.bcs, self.membranes = mesh, list(bcs), as_membranes(membrane)
        self.newton_options = dict(newton_options or {})
        solvers.check("auto" if solver is None else solver)
        self.temperature = temperature
        self.kin = Kinematics(mesh, axisymmetric)
        check_boundaries(mesh, self.bcs, self.membranes)
        self.compressible = math.isfinite(self.body.bulk_modulus)
        self.time_scheme, self.time_tolerance = time_scheme, time_tolerance
        self.native_code = bool(native_code)
        if integration_order is not None and not (isinstance(integration_order, int) and integration_order >= 1):
            raise ConfigError(f"integration_order = {integration_order!r} must be an integer >= 1")
        self.integration_order = integration_order
        if self.compressible and formulation != "u-mu":
            raise ConfigError(f"formulation {formulation!r}: the peer's compressible body (body.bulk_modulus = "
                              f"{self.body.bulk_modulus:g} Pa) has its own concentration field; use 'u-mu'")
        self.formulation = formulation
        if self.compressible and (self.membranes or solutes):
            raise ConfigError("a membrane or a solute needs the paper's incompressible constituents "
                              "(body.bulk_modulus = inf)")
        T0 = float(temperature(0.0))
        if not (math.isfinite(T0) and T0 > 0):
            raise ConfigError(f"the temperature T = {T0:g} K at t = 0 must be a finite number > 0")
        self.mu_scale = fr.R_GAS * T0
        # u–p–mu's unknown is p / pressure_scale: Omega p is of the order of mu, so the blocks are alike
        self.pressure_scale = self.mu_scale * self.integrate(1.0) / self.integrate(self.body.omega)
        if mu_initial is None and self.compressible:  # the peer's: the mixing part alone
            mu_initial = cm.bath_potential(self.body.lambda_o, chi=float(self.body.chi(T0)), T=T0)
        self.mu_initial_derived = mu_initial is None  # the reference bath of the body's constants
        if mu_initial is None:
            mu_initial = reference_bath(materials, T0)
        self.mu_initial = float(mu_initial)

        self.layout = FieldLayout(mesh, self.bcs, self.membranes, order=order, compressible=self.compressible,
                                  formulation=formulation)
        self.laws = Laws(mesh, self.body, materials, self.membranes, T0, differentiable, formulation)
        self.params = forms.StepParameters(self.bcs)
        self.scheme = schemes.make(time_scheme, time_tolerance, self.layout)
        self.space = self.layout.space
        self.state = ng.GridFunction(self.space)
        self.previous = ng.GridFunction(self.space)
        self.stage = self.scheme.stage  # sdirk2's first stage (None for backward Euler)
        self.time, self.last_dt, self.step_factor = 0.0, None, None
        self.energy_scale = self.integrate(self.body.G / self.body.lambda_o)
        for m in self.membranes:
            self.energy_scale += m.Gs * m.h / m.lambda_so * self.integrate(1.0, boundary=m.region)
        frictions = [bc for bc in self.bcs if isinstance(bc, DirectionalFriction)]
        self.contacts = FrictionContacts(self, frictions) if frictions else None
        with forms.symbolic_derivatives(on=not self.native_code):
            self.form = forms.residual(self, self.params, self.previous, self.stage, self.contacts,
                                       self.native_code, integration_order)
        self.tolerance = schemes.newton_tolerance(tolerance, time_tolerance)**2 * self.energy_scale
        self.sampler = PointSampler(mesh, self.membrane_region, axisymmetric)
        xi0 = p0 = None
        if self.compressible:
            xi0 = self.body.omega * cm.initial_concentration(self.body.lambda_o, self.body.omega)
        elif formulation == "u-p-mu":  # the reference state's c_o and its pressure in the initial potential
            c_o = fr.reference_concentration(self.body.lambda_o, self.body.omega)
            xi0 = self.body.omega * c_o
            p0 = self.laws.body.pressure(ng.Id(3), ng.CF(self.mu_initial), c_o) / self.pressure_scale
        self.layout.initial_state(self.state, self.mu_initial / self.mu_scale, xi0, p0)
        self.previous.vec.data = self.state.vec
        self._inflow = 0.0
        self.last_assemblies = 0
        self.tangent = Tangent()
        self.linear_solver = solvers.make(solver, self)
        self.solutes = [SoluteField(self, s, order=solute_order or order, max_step=solute_step, scheme=solute_scheme)
                        for s in solutes]
        self.admissibility = Admissibility(self, self.sampler)

    def set_time(self, t, step=0.0):
        """Load the prescribed data at time ``t``: T, chi(T), bath potentials, fluxes, tractions.
        For a ``step`` ending at ``t`` a history that jumps at ``t`` is read just inside the step
        (at ``t - 1e-9 step``): the jump acts from the next step on."""

        def at(history):
            jumps = getattr(history, "jumps", tuple)()
            inside = step > 0 and any(abs(t - b) <= 1e-9 * step for b in jumps)
            return float(history(t - 1e-9 * step if inside else t))

        self.laws.set_temperature(at(self.temperature))
        for bc in self.bcs:
            if isinstance(bc, BATHS):
                value = at(bc.mu_e)
                self.params.of(bc).Set(value)
                set_on_boundary(self.state.components[self.layout.potential_of(bc)], value / self.mu_scale,
                                region(self.mesh, bc))
            elif isinstance(bc, FLUXES):
                self.params.of(bc).Set(at(bc.q))
            elif isinstance(bc, Traction):
                self.params.of(bc).Set(at(bc.scale))

    # --- one time step -------------------------------------------------------------

    def advance(self, dt):
        """One time step to ``time + dt`` by the time scheme; returns Newton iterations (of which
        ``last_assemblies`` assembled and factorised a new tangent).  On failure the state is
        left as it was and NewtonFailure (or StepTooLarge) propagates."""
        t0, assemblies = self.time, self.tangent.assemblies
        states = self.contacts.states if self.contacts else None
        try:
            report = self.scheme.step(self, dt, self.params)
        except (NewtonFailure, schemes.StepTooLarge):
            if self.contacts:
                self.contacts.states = states
            self.tangent = Tangent()
            self.state.vec.data = self.previous.vec
            self.params.kappa.Set(0.0)
            self.set_time(t0)
            raise
        self.params.kappa.Set(0.0)
        self.step_factor = report.step_factor
        self.last_assemblies = self.tangent.assemblies - assemblies
        self._inflow = report.inflow  # None: computed on demand (see last_inflow)
        self.last_dt = dt
        for solute in self.solutes:
            solute.advance(dt)
        self.time += dt
        return report.iterations

    def linearise_step(self, dt):
        """The residual (returned) and the tangent (in ``form.mat``) of the first Newton iteration of
        a backward-Euler step of ``dt`` from the current state: the step's history and data are set,
        but it is not taken (for measuring linear solvers on a real tangent)."""
        self.previous.vec.data = self.state.vec
        self.params.dt.Set(dt)
        self.set_time(self.time + dt, dt)
        self.form.AssembleLinearization(self.state.vec)
        r = self.state.vec.CreateVector()
        self.form.Apply(self.state.vec, r)
        return r

    def solve(self):
        """Newton on the current solve of a step (:meth:`newton_solve`); returns its iterations.  A
        solve that fails where a bath's potential jumps (:meth:`bath_jumps`) is solved again across
        the jump (:meth:`solve_across_jump`)."""
        try:
            return self.newton_solve()
        except NewtonFailure as failure:
            if not self.bath_jumps():
                raise
            return self.solve_across_jump(failure)

    def bath_jumps(self):
        """Whether a bath's potential at the step's start differs by more than 1e-6 RT from the one
        that the previous state holds on its boundary: at t = 0 a bath off the initial potential,
        later the jump of a steps table (docs/theory.md#reference-state-and-bath)."""
        for bc in self.bcs:
            if isinstance(bc, BATHS):
                held = self.previous.components[self.layout.potential_of(bc)]
                data = ng.GridFunction(held.space)
                data.vec.data = held.vec
                set_on_boundary(data, float(bc.mu_e(self.time)) / self.mu_scale, region(self.mesh, bc))
                if parallel.largest(np.abs(data.vec.FV().NumPy() - held.vec.FV().NumPy()), self.mesh) > 1e-6:
                    return True
        return False

    def solve_across_jump(self, failure):
        """The current solve, whose Newton iteration failed (``failure``) at a jump of a bath's
        potential, by continuation in the jump: the potentials held on the boundaries (the
        Dirichlet DOFs) go from the previous state's to the solve's in increments, each solved from
        the last.  The last increment is the solve itself, so its solution is the step's: only
        Newton's start differs.  An increment that fails is cut to a quarter, one that converges
        lets the next double; below 1/1024 of the jump ``failure`` is raised."""
        x = self.state.vec.FV().NumPy()
        held = ~self.layout.free
        start = x.copy()  # Newton's start, holding the solve's potentials
        before = self.previous.vec.FV().NumPy()[held]
        last = start.copy()
        last[held] = before
        reached, increment, iterations = 0.0, 0.25, 0
        while reached < 1:
            s = min(1.0, reached + increment)
            x[:] = last
            x[held] = before + s * (start[held] - before)
            try:
                iterations += self.newton_solve()
            except NewtonFailure:
                self.tangent.solver = None
                increment /= 4
                if increment < 1 / 1024:
                    x[:] = start
                    raise failure from None
                continue
            reached, last[:] = s, x
            increment *= 2
        return iterations

    def newton_solve(self):
        """Newton on the current solve of a step; returns its iterations.  Without friction edges, a
        solve that starts from a reused tangent gives up as soon as a fresh tangent's |du.r| rises
        :data:`gelsurf.newton.DIVERGENCE`-fold, and any failure of it is solved again from the same
        start with a fresh tangent: a reused tangent's first corrections can lead Newton out of its
        basin where a fresh one's do not.  (A friction step finds its stick/slide states along its
        Newton passes; started again, it can settle in other states.)"""
        def attempt(freedofs, divergence=None):
            return newton(self.form, self.state, freedofs, admissible=self.admissible, tolerance=self.tolerance,
                          tangent=self.tangent, linear=self.linear_solver, divergence=divergence,
                          **self.newton_options)

        if self.contacts:
            return self.contacts.solve(attempt)
        freedofs = self.freedofs()
        if self.tangent.solver is None:
            return attempt(freedofs)
        try:
            return attempt(freedofs, DIVERGENCE)  # a failure restores the start
        except NewtonFailure:
            self.tangent.solver = None
            return attempt(freedofs)

    def chord_energy(self):
        """``|du.r|`` of the Newton correction at the current state with the kept tangent (inf
        without one, or where the residual is not finite): how far the state is from the
        current solve's solution, at the cost of a residual and a back-substitution."""
        if self.tangent.solver is None:
            return math.inf
        r = self.state.vec.CreateVector()
        du = self.state.vec.CreateVector()
        with one_blas_thread():
            self.form.Apply(self.state.vec, r)
            du.data = self.tangent.solver * r
        energy = abs(ng.InnerProduct(du, r))
        return energy if math.isfinite(energy) else math.inf

    def freedofs(self):
        """The unknowns Newton solves for: the space's free DOFs less the sticking friction edges'."""
        free = self.space.FreeDofs()
        return self.contacts.freedofs(free) if self.contacts else free

    def admissible(self):
        """(ok, why) of the current state (:class:`gelsurf.admissibility.Admissibility`)."""
        return self.admissibility(self.time)

    def element_node_values(self, cf):
        """``cf`` at every element's vertices and edge midpoints (:meth:`PointSampler.at_element_nodes`)."""
        return self.sampler.at_element_nodes(cf)

    # --- checkpoints ----------------------------------------------------------------

    def checkpoint_state(self):
        """What the next step reads, as arrays and numbers (see :mod:`gelsurf.checkpoint`),
        with the matrix of the reused tangent (``form.mat`` holds what Newton factorised)."""
        vector = lambda v: None if v is None else v.FV().NumPy().copy()  # noqa: E731
        # a condensed tangent also holds the form's local solves: none is kept, the next step assembles
        kept = self.tangent.solver is not None and not self.layout.condensed
        tangent = vector(self.form.mat.AsVector()) if kept else None
        return {"time": self.time, "last_dt": self.last_dt, "state": vector(self.state.vec),
                "previous": vector(self.previous.vec), "tangent": tangent,
                "futile_refreshes": self.tangent.futile_refreshes,
                "solutes": [s.checkpoint_state() for s in self.solutes],
                "contacts": self.contacts.states if self.contacts else []}

    def restore_state(self, saved):
        """Continue from ``saved`` (of :meth:`checkpoint_state`): the tangent is factorised
        again from the saved matrix (bit for bit the one Newton was reusing), the solutes'
        matrices afresh.  A run that checkpoints restores itself so too: it and a run
        resumed from its checkpoint then take the next step identically."""
        from .checkpoint import CheckpointError, copy_into

        def copy_state():
            if len(saved["solutes"]) != len(self.solutes):
                raise CheckpointError(f"the checkpoint has {len(saved['solutes'])} solutes, this problem "
                                      f"{len(self.solutes)}")
            copy_into(self.state.vec, saved["state"], "state")
            copy_into(self.previous.vec, saved["previous"], "previous state")

        # under MPI each rank copies its own part; a mismatch on any rank (a checkpoint of another
        # mesh partition) is raised on all of them before the collective assembly
        parallel.everywhere(copy_state, self.mesh)
        self.time, self.last_dt = float(saved["time"]), saved["last_dt"]
        if self.contacts:
            self.contacts.states = [str(s) for s in saved.get("contacts", [])]
        self._inflow = None
        assembled = self.tangent.solver is not None  # form.mat exists, with the tangent's structure
        self.tangent = Tangent()
        self.tangent.futile_refreshes = int(saved.get("futile_refreshes", 0))
        if saved["tangent"] is not None:
            with one_blas_thread():  # as newton() factorises
                if not assembled:
                    self.form.AssembleLinearization(self.state.vec)  # the matrix's structure
                parallel.everywhere(lambda: copy_into(self.form.mat.AsVector(), saved["tangent"], "tangent matrix"),
                                    self.mesh)
                self.tangent.solver = self.linear_solver.factor(self.form.mat, self.freedofs())
        for solute, state in zip(self.solutes, saved["solutes"]):
            solute.restore_state(state)
        if self.last_dt is not None:  # the data of the last step (its bath values are in the state already)
            self.params.dt.Set(self.scheme.effective_dt(self.last_dt))
            self.set_time(self.time, self.last_dt)
