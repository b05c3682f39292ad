"""The transient gel problem: large-deformation elasticity coupled with solvent transport.

A u–mu mixed form, exactly equivalent to the paper's (`eq:balforcesweak` –
`eq:balsolbodyweak`): the concentration follows from the swelling constraint
`eq:swellingconstr`, ``c = c_o + (J - 1)/Omega``, the pressure from `eq:constbody`_2,
``p = (mu - dpsi/dc)/Omega``, and backward Euler in time gives, per step,

    d/du  int W(F, mu) + c_prev mu        = external work      (balance of forces)
    d/dmu ...  - dt int (c D/RT) grad mu . grad mu~ + dt int q mu~ = 0   (solvent balance)

with ``W = psi(F, c(J)) - mu c(J)`` (see :func:`flory_rehner.body_grand_energy`).
``time_scheme="sdirk2"`` takes two such solves per step instead (:meth:`GelProblem.advance`),
second order in time, with an estimate of the step's error.
Displacement is P2 and chemical potential P1 (Taylor–Hood, inf-sup stable).  The
unknown is ``mu / mu_scale`` so that both blocks of the tangent are of order one.

With a finite bulk modulus (the peer's compressible gel, :mod:`gelsurf.compressible`) c is
a P1 field of its own, ``W = psi(F, c) - mu c`` is stationary in it where
`eq:constbody`_2 holds.  No energy has the peer's volumetric stress and potential: ``W`` holds
:func:`compressible.volumetric_energy`, whose stress is the peer's, and its excess potential
(:func:`compressible.potential_excess`) is taken off the solvent balance as a separate term (one
energy and a scalar term linearise in 0.17 s against 0.37 s for the stress and potential as a
form of their own, the peer's cube, 5^3 boxes).
"""

from __future__ import annotations

import contextlib
import math

import numpy as np
import ngsolve as ng

from . import compressible as cm
from . import flory_rehner as fr
from . import native, parallel, solvers
from .body import BodyMaterial, BodyRegions, Kinematics, area_stretch
from .boundary import (AXES, Bath, Clamp, DirectionalFriction, EdgeBath, EdgeFlux, EdgeSupport, Flux, Symmetry,
                       Traction)
from .errors import ConfigError, MeshError
from .friction import FrictionContacts
from .history import Constant
from .membrane import Membrane
from .newton import DIVERGENCE, NewtonFailure, Tangent, newton, one_blas_thread
from .solute import SoluteField
from .stepping import StepTooLarge


_BATHS, _FLUXES = (Bath, EdgeBath), (Flux, EdgeFlux)
TIME_SCHEMES = ("euler", "sdirk2")
GAMMA = 1 - 2**-0.5  # Alexander's two-stage, L-stable SDIRK of order 2: both stages solve with dt_eff = GAMMA dt


def _set_on_boundary(gf, value, region):
    """Interpolate ``value`` into the DOFs of ``gf`` on the boundary (or edge) ``region``
    only (``GridFunction.Set(..., BND)`` alone would zero every other DOF)."""
    tmp = ng.GridFunction(gf.space)
    tmp.Set(value, region.VB(), definedon=region)
    mask = np.array(gf.space.GetDofs(region), dtype=bool)
    gf.vec.FV().NumPy()[mask] = tmp.vec.FV().NumPy()[mask]


def _union(names):
    return "|".join(sorted(set(names)))


def _as_membranes(membrane):
    """``membrane`` (None, a Membrane or a sequence of them) as a tuple."""
    return () if membrane is None else (membrane,) if isinstance(membrane, Membrane) else tuple(membrane)


def _measure(region):
    """The integration symbol over a boundary region (ds) or an edge region of the mesh."""
    if region.VB() == ng.BBND:
        return ng.comp.DifferentialSymbol(ng.BBND)(definedon=region)
    return ng.ds(definedon=region)


_SUPPORTS = (EdgeSupport, DirectionalFriction)  # edge conditions of the body, not of ∂S
# the element types of each dimension whose points are sampled (a rule for each, used or not)
_ELEMENT_TYPES = {1: (ng.ET.SEGM,), 2: (ng.ET.TRIG, ng.ET.QUAD), 3: (ng.ET.TET, ng.ET.PRISM, ng.ET.HEX)}


def _is_edge(bc):
    return isinstance(bc, (EdgeBath, EdgeFlux) + _SUPPORTS)


def _worst(*arrays):
    """(index, finite): the first index where an array is not finite, else where their
    minimum is smallest."""
    bad = np.flatnonzero(~np.all([np.isfinite(a) for a in arrays], axis=0))
    return (int(bad[0]), False) if bad.size else (int(np.argmin(np.min(arrays, axis=0))), True)


def reference_bath(materials, T):
    """The bath potential that the reference states of ``materials`` ({region: BodyMaterial}) are
    in equilibrium with at temperature ``T`` (`eq:chemeq2` with lambda = 1); ConfigError unless
    they agree (to 1e-6 RT)."""
    from .equilibrium import bath_potential

    baths = {name: float(bath_potential(m.lambda_o, G=m.G, chi=float(m.chi(T)), omega=m.omega, T=T))
             for name, m in materials.items()}
    if max(baths.values()) - min(baths.values()) > 1e-6 * fr.R_GAS * T:
        raise ConfigError(f"the body materials' reference states are not in equilibrium with one bath "
                          f"(eq:chemeq2 gives mu_e = {baths} J/mol): give mu_initial, or lambda_o that agree")
    return next(iter(baths.values()))


@contextlib.contextmanager
def symbolic_derivatives(on=True):
    """With ``on``, integrators built meanwhile differentiate their integrands symbolically for the element
    matrices (NGSolve's ``symbolic_integrator_uses_diff``, read when an integrator is built):
    the same tangent to round-off (1e-16) in 27 % less time (the peer's cube, 5^3 boxes, one
    thread).  Not for native code: there it saved 16 % of an assembly but made the C++ compile
    of a coated gel's forms 4x longer (31 s against 7.6 s)."""
    flags = ng.ngsglobals
    before = flags.symbolic_integrator_uses_diff
    flags.symbolic_integrator_uses_diff = before or on
    try:
        yield
    finally:
        flags.symbolic_integrator_uses_diff = before


class GelProblem:
    """A gel body on ``mesh`` with boundary conditions ``bcs`` (see :mod:`gelsurf.boundary`).

    ``body`` is a :class:`BodyMaterial`, or a dict of them by mesh region (a
    :class:`gelsurf.body.BodyRegions`, e.g. a bilayer).  ``temperature`` is a history T(t) (K); the body's chi follows it through its law.
    ``mu_initial`` is the uniform initial chemical potential; by default the bath
    potential of the reference state (`eq:chemeq2` with lambda = 1).  ``membrane`` (a
    :class:`gelsurf.membrane.Membrane`, or a sequence of them on boundaries that share no
    face; ``problem.membranes``) adds a swelling material surface on each region S: its
    thickness stretch delta is a field of its own on S (`eq:balathick`), its chemical potential
    is the trace of mu (`eq:contcond`), and a Flux on S is the external supply q_e; EdgeBath
    and EdgeFlux act on the edge ∂S.  With an interface resistance k > 0 (the paper's Remark
    after `eq:fluxsurf`) that membrane's mu_s is a field on its S, exchanging q = (mu_s - mu|S)/k
    with the body; baths and fluxes on its S or ∂S then act on mu_s.  ``solutes`` (each a
    :class:`gelsurf.solute.Solute`) are carried along and released through every S, in
    sub-steps of at most ``solute_step`` seconds, as fields of order ``solute_order``
    (default ``order``), by ``solute_scheme`` (see :class:`gelsurf.solute.SoluteField`);
    their fields are ``problem.solutes[i].c``.  ``newton_options`` (a dict, default none) are
    passed on to :func:`gelsurf.newton.newton` (its opt-in ``update_tolerance``, ``line_search``).
    ``solver`` ("auto", "direct" or "iterative"; default :data:`gelsurf.solvers.DEFAULT`) is the
    linear solver of the Newton tangent (see :mod:`gelsurf.solvers`).  ``time_scheme`` is
    "euler" (backward Euler) or "sdirk2" (:meth:`advance`); with ``time_tolerance`` an
    sdirk2 step whose estimated error exceeds it is refused (:class:`StepTooLarge`) and
    :attr:`step_factor` suggests the next step size.  ``native_code`` (default
    :data:`gelsurf.native.DEFAULT`, off) compiles the forms' integrands to machine code
    (:mod:`gelsurf.native`)."""

    def __init__(self, mesh, body: BodyMaterial | dict, bcs, *, axisymmetric=False, temperature=Constant(298.0),
                 mu_initial=None, membrane=None, solutes=(), solute_step=None, solute_order=None,
                 solute_scheme="euler", order=2, tolerance=1e-9, newton_options=None, solver=None,
                 time_scheme="euler", time_tolerance=None, native_code=None):
        if time_scheme not in TIME_SCHEMES:
            raise ConfigError(f"time scheme {time_scheme!r} is not one of {', '.join(map(repr, TIME_SCHEMES))}")
        if time_scheme == "sdirk2" and any(isinstance(bc, DirectionalFriction) for bc in bcs):
            raise ConfigError("time scheme 'sdirk2' does not take DirectionalFriction (its stick/slide states "
                              "are decided per backward-Euler step): use 'euler'")
        if time_tolerance is not None and not (time_scheme == "sdirk2" and float(time_tolerance) > 0):
            raise ConfigError(f"time tolerance {time_tolerance!r}: needs time scheme 'sdirk2' and a number > 0")
        materials = body if isinstance(body, dict) else {None: body}
        self.body = BodyRegions(mesh, body) if isinstance(body, dict) else body
        self.mesh, self.bcs, self.membranes = mesh, list(bcs), _as_membranes(membrane)
        self._newton_options = dict(newton_options or {})  # opt-in keywords of gelsurf.newton.newton
        solvers.check(solvers.DEFAULT if solver is None else solver)
        self.temperature = temperature
        self.kin = Kinematics(mesh, axisymmetric)
        self._check_boundaries()
        self.compressible = math.isfinite(self.body.bulk_modulus)
        self.time_scheme, self.time_tolerance = time_scheme, time_tolerance
        self.native_code = native.DEFAULT if native_code is None else bool(native_code)
        self.step_factor = None  # after an sdirk2 step with a tolerance: the suggested next dt / this dt
        self._settled = None  # the solvent taken up by _settle(), until the first step counts it
        if self.compressible and (self.membranes or solutes):
            raise ConfigError("a membrane or a solute needs the paper's incompressible constituents "
                              "(body.bulk_modulus = inf)")
        T0 = float(temperature(0.0))
        self.mu_scale = fr.R_GAS * T0
        if mu_initial is None and self.compressible:  # the peer's: the mixing part alone
            mu_initial = cm.bath_potential(self.body.lambda_o, chi=float(self.body.chi(T0)), T=T0)
        if mu_initial is None:
            mu_initial = reference_bath(materials, T0)
        self.mu_initial = float(mu_initial)

        fixed = {0: [], 1: [], 2: []}
        fixed_edges = {0: [], 1: [], 2: []}
        for bc in self.bcs:
            if isinstance(bc, EdgeSupport):
                fixed_edges[AXES[bc.axis]].append(bc.edge)
            elif isinstance(bc, Symmetry):
                fixed[AXES[bc.axis]].append(bc.boundary)
            elif isinstance(bc, Clamp):
                for k in range(mesh.dim):
                    fixed[k].append(bc.boundary)
        self._surface = self._surface_layout()
        self._potential = {id(bc): self._potential_field(bc) for bc in self.bcs if isinstance(bc, _BATHS + _FLUXES)}
        baths = {(i, edge): [self._where(bc) for bc in self.bcs if isinstance(bc, _BATHS)
                             and self._potential[id(bc)] == i and _is_edge(bc) == edge]
                 for i in [1] + [s for _, s in self._surface if s is not None] for edge in (False, True)}
        names = "xyz"[: mesh.dim]
        V = ng.VectorH1(mesh, order=order, **{f"dirichlet{n}": _union(fixed[k]) for k, n in enumerate(names)},
                        **{f"dirichlet{n}_bbnd": _union(fixed_edges[k]) for k, n in enumerate(names)})
        Q = ng.H1(mesh, order=order - 1, dirichlet=_union(baths[1, False]), dirichlet_bbnd=_union(baths[1, True]))
        spaces = [V, Q]
        for m, (_, s) in zip(self.membranes, self._surface):
            region = mesh.Boundaries(m.region)
            spaces.append(ng.H1(mesh, order=order, definedon=region))
            if s is not None:
                spaces.append(ng.H1(mesh, order=order - 1, definedon=region, dirichlet=_union(baths[s, False]),
                                    dirichlet_bbnd=_union(baths[s, True])))
        if self.compressible:
            self._c = len(spaces)  # index of the concentration field
            spaces.append(ng.H1(mesh, order=order - 1))
        self.space = ng.FESpace(spaces)
        self.state = ng.GridFunction(self.space)
        self.previous = ng.GridFunction(self.space)
        self.stage = ng.GridFunction(self.space) if time_scheme == "sdirk2" else None  # its first stage
        self._kappa = ng.Parameter(0.0)  # in sdirk2's second stage (1 - GAMMA)/GAMMA, else 0
        self.time = 0.0
        self._T = ng.Parameter(T0)
        self._chi_laws = [(ng.Parameter(float(m.chi(T0))), m.chi) for m in materials.values()]
        self._chi = (self._chi_laws[0][0] if len(self._chi_laws) == 1 else
                     mesh.MaterialCF({name: param for name, (param, _) in zip(materials, self._chi_laws)}))
        self._chi_s = tuple(ng.Parameter(float(m.chi_s(T0))) for m in self.membranes)
        self._dt = ng.Parameter(1.0)
        self._bath_dofs = np.zeros(self.space.ndof, dtype=bool)
        for bc in self.bcs:
            if isinstance(bc, _BATHS):
                self._bath_dofs |= self._dofs_on(self._potential[id(bc)], self._region(bc))
        self._params = {id(bc): ng.Parameter(0.0) for bc in self.bcs
                        if isinstance(bc, _BATHS + _FLUXES + (Traction,))}
        self.energy_scale = self.integrate(self.body.G / self.body.lambda_o)
        for m in self.membranes:
            self.energy_scale += m.Gs * m.h / m.lambda_so * self.integrate(1.0, boundary=m.region)
        frictions = [bc for bc in self.bcs if isinstance(bc, DirectionalFriction)]
        self.contacts = FrictionContacts(self, frictions) if frictions else None
        with symbolic_derivatives(on=not self.native_code):
            self._build_forms()
        self.tolerance = tolerance**2 * self.energy_scale
        self._set_initial_state()
        self._inflow = 0.0
        self._last_dt = None
        self.last_assemblies = 0
        self._tangent = Tangent()
        self.linear_solver = solvers.make(solver, self)
        self.solutes = [SoluteField(self, s, order=solute_order or order, max_step=solute_step, scheme=solute_scheme)
                        for s in solutes]

    # --- set-up ---------------------------------------------------------------------

    def _where(self, bc):
        """The region name(s) a condition (or a membrane) acts on."""
        if isinstance(bc, Membrane):
            return bc.region
        return bc.edge if _is_edge(bc) else bc.boundary

    def _region(self, bc):
        """The mesh region of a condition: edges (BBND) for ∂S, else boundaries."""
        return (self.mesh.BBoundaries if _is_edge(bc) else self.mesh.Boundaries)(self._where(bc))

    def _check_boundaries(self):
        for i, a in enumerate(self.membranes):
            for b in self.membranes[i + 1:]:
                shared = sorted(set(a.region.split("|")) & set(b.region.split("|")))
                if shared:
                    raise ConfigError(f"the membranes on {a.region!r} and {b.region!r} share the boundary "
                                      f"{shared[0]!r}: a face carries at most one membrane")
        for bc in self.bcs + list(self.membranes):
            if _is_edge(bc) and not self.membranes and not isinstance(bc, _SUPPORTS):
                raise ConfigError(f"{type(bc).__name__} on {bc.edge!r} acts on the membrane's edge ∂S, "
                                  f"but the problem has no membrane")
            kind, known = (("edge", self.mesh.GetBBoundaries()) if _is_edge(bc)
                           else ("boundary", self.mesh.GetBoundaries()))
            known = {n for n in known if n}
            missing = [n for n in self._where(bc).split("|") if n not in known]
            if missing:
                raise MeshError(f"{type(bc).__name__} names {kind} {missing[0]!r}, which the mesh does not have "
                                f"(it has: {', '.join(sorted(known)) or 'none named'})")

    def _surface_layout(self):
        """Per membrane, the indices of its fields in the product space: (delta, mu_s or None
        with continuity `eq:contcond`), after u (0) and mu (1)."""
        layout, index = [], 2
        for m in self.membranes:
            layout.append((index, index + 1 if m.k > 0 else None))
            index += 2 if m.k > 0 else 1
        return tuple(layout)

    def _potential_field(self, bc):
        """Index of the field a bath or flux acts on: mu (1), or the mu_s of the resistive
        membrane whose S it lies on (or whose ∂S an edge condition lies on)."""
        resistive = [(m, s) for m, (_, s) in zip(self.membranes, self._surface) if s is not None]
        if not resistive:
            return 1
        if _is_edge(bc):
            faces = self.mesh.BBoundaries(bc.edge).Neighbours(ng.BND).Mask()
            on = [(m, s) for m, s in resistive if (faces & self.mesh.Boundaries(m.region).Mask()).NumSet()]
            if len(on) > 1:
                raise ConfigError(f"{type(bc).__name__} on {bc.edge!r} borders the resistive membranes "
                                  f"{on[0][0].region!r} and {on[1][0].region!r}: give it one membrane's edge")
            return on[0][1] if on else 1
        for m, s in resistive:
            on_s = [n in m.region.split("|") for n in bc.boundary.split("|")]
            if any(on_s) and not all(on_s):
                raise ConfigError(f"{type(bc).__name__} on {bc.boundary!r} must lie either within the membrane "
                                  f"region {m.region!r} or outside it when the interface resistance k > 0")
            if all(on_s):
                return s
        return 1

    def _dofs_on(self, index, region):
        """Mask (over the product space) of the DOFs of field ``index`` on ``region``."""
        mask = np.zeros(self.space.ndof, dtype=bool)
        component = self.space.components[index]
        offset = sum(c.ndof for c in self.space.components[:index])
        mask[offset:offset + component.ndof] = np.array(component.GetDofs(region))
        return mask

    def _build_forms(self):
        b, kin, mus = self.body, self.kin, self.mu_scale
        trial, test = self.space.TnT()
        u, mu_hat, nu = trial[0], trial[1], test[1]
        w = kin.weight
        F = kin.F(u)
        J = ng.Det(F)
        c_prev = self._history(self.concentration)
        a = ng.BilinearForm(self.space, symmetric=False)
        if self.compressible:
            c = trial[self._c] / b.omega  # the unknown is xi = Omega c, of order one
            W = (cm.network_energy(ng.InnerProduct(F, F), J, G=b.G)
                 + cm.mixing_energy_density(c, chi=self._chi, omega=b.omega, T=self._T)
                 + cm.volumetric_energy(J, c, K=b.bulk_modulus, omega=b.omega) - mus * mu_hat * c)
            # the peer's potential is the energy's less potential_excess (per xi = Omega c: / Omega)
            excess = cm.potential_excess(J, c, K=b.bulk_modulus, omega=b.omega)
            a += self._compiled(-excess / b.omega * test[self._c] * w, maxderiv=1) * ng.dx
        else:
            c = fr.concentration(J, b.lambda_o, b.omega)
            W = fr.body_grand_energy(ng.InnerProduct(F, F), J, mus * mu_hat, G=b.G, chi=self._chi,
                                     lambda_o=b.lambda_o, omega=b.omega, T=self._T)
        a += ng.Variation(self._compiled((W + c_prev * mus * mu_hat) * w) * ng.dx)
        grad_mu = kin.grad(mu_hat)
        if b.mobility == "current":  # c D/RT C^-1 (the peer's) instead of `eq:flux3d`'s c D/RT
            grad_mu = ng.Inv(F.trans * F) * grad_mu
        mobility = c * b.D / (fr.R_GAS * self._T)
        a += self._compiled(-self._dt * mus**2 * mobility * ng.InnerProduct(grad_mu, kin.grad(nu)) * w,
                            maxderiv=1) * ng.dx
        for i, (m, (d, s)) in enumerate(zip(self.membranes, self._surface)):
            potential, test_s = (trial[s], test[s]) if s is not None else (mu_hat, nu)
            self._add_membrane_terms(a, i, u, potential, trial[d], test_s)
            if s is not None:
                ds = ng.ds(definedon=self.mesh.Boundaries(m.region))
                a += -self._dt * mus**2 / m.k * (mu_hat - potential) * (nu - test_s) * w * ds
        for bc in self.bcs:
            if not isinstance(bc, (Traction,) + _FLUXES):
                continue
            ds = _measure(self._region(bc))
            if isinstance(bc, Traction):
                t = ng.CF(tuple(bc.vector[: self.mesh.dim]))
                a += ng.Variation(-self._params[id(bc)] * ng.InnerProduct(t, u) * w * ds)
            else:
                a += self._dt * mus * self._params[id(bc)] * test[self._potential[id(bc)]] * w * ds
        if self.contacts is not None:
            self.contacts.add_terms(a, u, self.displacement(self.previous), self._dt, w, _measure)
        self.form = a

    def _compiled(self, integrand, maxderiv=2):
        """``integrand`` compiled, as machine code if the problem's ``native_code`` (:mod:`gelsurf.native`),
        with ``maxderiv=1`` for a form linear in the test function (2: an energy)."""
        return native.compiled(integrand, self.native_code, maxderiv)

    def _history(self, concentration):
        """What a step's solvent balance starts from: ``c(previous)``, plus in sdirk2's second
        stage ``kappa (c(stage) - c(previous))`` (the first stage's flux, :meth:`advance`)."""
        before = concentration(self.previous)
        return before if self.stage is None else before + self._kappa * (concentration(self.stage) - before)

    def _add_membrane_terms(self, a, i, u, mu_hat, delta, nu):
        """Membrane ``i``'s energy (`eq:constsurfstress`-`eq:constmusurf` follow from it by
        differentiation) and surface transport `eq:fluxsurf`, `eq:localmassbalsurf` on its S."""
        m, kin, mus = self.membranes[i], self.kin, self.mu_scale
        w = kin.weight
        ds = ng.ds(definedon=self.mesh.Boundaries(m.region))
        Fs = kin.surface_F(u)
        Js = area_stretch(Fs)
        Ws = fr.membrane_grand_energy(ng.InnerProduct(Fs, Fs), delta, Js, mus * mu_hat, Gs=m.Gs,
                                      chi_s=self._chi_s[i], lambda_so=m.lambda_so, h=m.h, omega=m.omega, T=self._T,
                                      c_n=m.c_n) + m.surface_tension * (Js - ng.Trace(Fs) + 1)
        cs_prev = self._history(lambda gf: self._surface_concentration(i, gf))
        mobility = fr.concentration(delta * Js, m.lambda_so, m.omega_s) * m.Ds / (fr.R_GAS * self._T)
        a += ng.Variation(self._compiled((Ws + cs_prev * mus * mu_hat) * w) * ds)
        a += self._compiled(-self._dt * mus**2 * mobility
                            * ng.InnerProduct(kin.surface_grad(mu_hat), kin.surface_grad(nu)) * w, maxderiv=1) * ds

    def _set_initial_state(self):
        self.state.vec[:] = 0
        self.state.components[1].Set(self.mu_initial / self.mu_scale)
        if self.compressible:
            self.state.components[self._c].Set(self.body.omega * cm.initial_concentration(self.body.lambda_o,
                                                                                          self.body.omega))
        for m, (d, s) in zip(self.membranes, self._surface):
            region = self.mesh.Boundaries(m.region)
            self.state.components[d].Set(1.0, ng.BND, definedon=region)
            if s is not None:
                self.state.components[s].Set(self.mu_initial / self.mu_scale, ng.BND, definedon=region)
        for bc in self.bcs:
            if isinstance(bc, Clamp) and bc.value is not None:
                _set_on_boundary(self.state.components[0], ng.CF(bc.value), self.mesh.Boundaries(bc.boundary))
        self.previous.vec.data = self.state.vec

    def set_time(self, t, step=0.0):
        """Load the prescribed data at time ``t``: T, chi(T), bath potentials, fluxes, tractions.
        For a backward-Euler ``step`` ending at ``t`` a history that jumps at ``t`` is read
        just inside the step (at ``t - 1e-9 step``): the jump acts from the next step on."""

        def at(history):
            jumps = getattr(history, "jumps", tuple)()
            inside = step > 0 and any(abs(t - b) <= 1e-9 * step for b in jumps)
            return float(history(t - 1e-9 * step if inside else t))

        T = at(self.temperature)
        self._T.Set(T)
        for param, law in self._chi_laws:
            param.Set(float(law(T)))
        for m, param in zip(self.membranes, self._chi_s):
            param.Set(float(m.chi_s(T)))
        for bc in self.bcs:
            if isinstance(bc, _BATHS):
                value = at(bc.mu_e)
                self._params[id(bc)].Set(value)
                _set_on_boundary(self.state.components[self._potential[id(bc)]], value / self.mu_scale,
                                 self._region(bc))
            elif isinstance(bc, _FLUXES):
                self._params[id(bc)].Set(at(bc.q))
            elif isinstance(bc, Traction):
                self._params[id(bc)].Set(at(bc.scale))

    # --- one time step -------------------------------------------------------------

    def advance(self, dt):
        """One time step to ``time + dt``; returns Newton iterations (of which
        ``last_assemblies`` assembled and factorised a new tangent).  On failure the state is
        left as it was and :class:`NewtonFailure` (or :class:`StepTooLarge`) propagates.

        Backward Euler: one solve of the step.  sdirk2 (Alexander's two-stage L-stable SDIRK,
        order 2): a backward-Euler solve of ``GAMMA dt`` to ``t + GAMMA dt``, then one to
        ``t + dt`` from the history ``c_n + (1 - GAMMA)/GAMMA (c_1 - c_n)``, which holds the
        first stage's flux exactly (so the solvent balance stays exact); both solve with
        ``dt_eff = GAMMA dt``, so they share a tangent.  Its error estimate is the distance of
        the result from the first stage extrapolated linearly to ``t + dt``.  Before the first
        step under a time tolerance the state settles (:meth:`_settle`)."""
        t0, sdirk = self.time, self.time_scheme == "sdirk2"
        if self.time_tolerance and self._last_dt is None and self._settled is None:
            self._settled = self._settle()  # its uptake is counted with the first step's
        settled = self._settled or 0.0
        self.previous.vec.data = self.state.vec
        dt_eff = GAMMA * dt if sdirk else dt
        stages = [(GAMMA * dt, 0.0), (dt, (1 - GAMMA) / GAMMA)] if sdirk else [(dt, 0.0)]
        assemblies, iterations, inflow = self._tangent.assemblies, 0, settled
        states = self.contacts.states if self.contacts else None
        try:
            for k, (reach, kappa) in enumerate(stages):
                if sdirk:
                    self._kappa.Set(kappa)
                self._dt.Set(dt_eff)
                predicted = k == 1 and self._predict_second_stage()
                self.set_time(t0 + reach, dt)
                try:
                    iterations += self._solve()
                except NewtonFailure:
                    if not predicted:
                        raise
                    self.state.vec.data = self.stage.vec  # from the first stage itself instead
                    iterations += self._solve()
                if sdirk:  # this solve's uptake (baths' reaction, fluxes); the second holds kappa x the first's
                    first = inflow - settled
                    inflow = settled + self._bath_inflow() + dt_eff * self._flux_rate() + kappa * first
                    if k == 0:
                        self.stage.vec.data = self.state.vec
            self.step_factor = self._check_time_error(dt) if self.time_tolerance else None
        except (NewtonFailure, StepTooLarge):
            if self.contacts:
                self.contacts.states = states
            self._tangent = Tangent()
            self.state.vec.data = self.previous.vec
            self._kappa.Set(0.0)
            self.set_time(t0)
            raise
        self._kappa.Set(0.0)
        self.last_assemblies = self._tangent.assemblies - assemblies
        self._inflow = inflow if sdirk else None  # backward Euler: computed on demand (see last_inflow)
        if self._settled:  # counted now
            self._settled = 0.0
        self._last_dt = dt
        for solute in self.solutes:
            solute.advance(dt)
        self.time += dt
        return iterations

    def linearise_step(self, dt):
        """The residual (returned) and the tangent (in ``form.mat``) of the first Newton iteration of
        a backward-Euler step of ``dt`` from the current state: the step's history and data are set,
        but it is not taken (for measuring linear solvers on a real tangent)."""
        self.previous.vec.data = self.state.vec
        self._dt.Set(dt)
        self.set_time(self.time + dt, dt)
        self.form.AssembleLinearization(self.state.vec)
        r = self.state.vec.CreateVector()
        self.form.Apply(self.state.vec, r)
        return r

    def _settle(self):
        """The instantaneous response at the current time: a solve with no time for transport
        (dt_eff = 0), so that c stays and u, mu (and a compressible body's pressure) satisfy
        their balances.  An initial state out of equilibrium (the peer's) jumps there, at
        t = 0+, as every backward-Euler step towards dt -> 0 would; a step's time error is
        then measured from a consistent state.  An initial state in equilibrium stays.  Returns
        the solvent that entered through the baths meanwhile (mol)."""
        self.previous.vec.data = self.state.vec
        self._dt.Set(0.0)
        self.set_time(self.time)
        try:
            self._solve()
        except NewtonFailure:
            self._tangent = Tangent()
            self.state.vec.data = self.previous.vec
            raise
        return self._bath_inflow()

    def _predict_second_stage(self):
        """sdirk2's second solve starts from its first stage extrapolated linearly to t + dt, if
        that is admissible (returns whether it does; :meth:`advance` solves again from the
        first stage if Newton fails from there: near a diffusion front the extrapolated c can
        be admissible at the vertices and still leave Newton no finite residual to step to).
        A step's solve starts from the last state: extrapolating the last step cost more
        than it saved (bilayer-comparison 147 -> 73 Newton iterations without it, the peer's
        cube 75 + 9 cut steps -> 57 + 1, BENCHMARKS.md; c overshot through the front)."""
        self.state.vec.data += ((1 - GAMMA) / GAMMA) * (self.stage.vec - self.previous.vec)
        if self.admissible()[0]:
            return True
        self.state.vec.data = self.stage.vec
        return False

    def _solve(self):
        """Newton on the current stage.  Without friction edges, a solve that starts from a reused
        tangent gives up as soon as a fresh tangent's |du.r| rises :data:`gelsurf.newton.DIVERGENCE`-fold,
        and any failure of it is solved again from the same start with a fresh tangent: a reused
        tangent's first corrections can lead Newton out of its basin where a fresh one's do not
        (the peer's 10^3 cube from 2 000 and 2 400 s, BENCHMARKS.md), and a rise there is cheaper to
        restart from than to iterate through.  (A friction step finds its stick/slide states along
        its Newton passes; started again, it can settle in other states.)"""
        def solve(freedofs, divergence=None):
            return newton(self.form, self.state, freedofs, admissible=self.admissible, tolerance=self.tolerance,
                          tangent=self._tangent, linear=self.linear_solver, divergence=divergence,
                          **self._newton_options)

        if self.contacts:
            return self.contacts.solve(solve)
        freedofs = self._freedofs()
        if self._tangent.solver is None:
            return solve(freedofs)
        try:
            return solve(freedofs, DIVERGENCE)  # a failure restores the start
        except NewtonFailure:
            self._tangent.solver = None
            return solve(freedofs)

    def _check_time_error(self, dt):
        """sdirk2's step error over ``time_tolerance``: the largest over the fields of the
        root mean square over its DOFs of the distance from the first stage extrapolated to
        t + dt, relative to the field's largest value (chemical potentials in units of RT, and
        absolutely below 1 RT).  StepTooLarge above 1, else the suggested next dt / dt (error ~ dt^2,
        safety 0.9, within [0.2, 2]).  A mean, not the largest DOF: a diffusion front's few
        DOFs would otherwise set every step (the peer's cube: 70 steps at 1e-2 for a time error
        of 1e-4 in V, BENCHMARKS.md)."""
        now, before, stage = (v.FV().NumPy() for v in (self.state.vec, self.previous.vec, self.stage.vec))
        estimate = now - before - (stage - before) / GAMMA
        error, offset = 0.0, 0
        for k, component in enumerate(self.space.components):
            part = slice(offset, offset + component.ndof)
            offset = part.stop
            count = parallel.total(part.stop - part.start, self.mesh)
            if count == 0:
                continue
            potential = k == 1 or any(k in fields for fields in self._surface)
            size = parallel.largest(np.abs(np.concatenate([now[part], before[part]])), self.mesh)
            if potential:
                size = max(size, 1.0)
            mean_square = parallel.total(float(np.sum(estimate[part] ** 2)), self.mesh) / count
            error = max(error, math.sqrt(mean_square) / max(size, 1e-300))
        error /= self.time_tolerance
        factor = float(np.clip(0.9 / max(error, 1e-10) ** 0.5, 0.2, 2.0))
        if error > 1:
            raise StepTooLarge(error, factor)
        return factor

    def _freedofs(self):
        """The unknowns Newton solves for: the space's free DOFs less the sticking friction edges'."""
        free = self.space.FreeDofs()
        return self.contacts.freedofs(free) if self.contacts else free

    @property
    def last_inflow(self):
        """Solvent that entered during the last step (mol): through the baths (the reaction
        of the solvent balance at their DOFs) and the prescribed fluxes.  Evaluated on
        first use, valid until the next step."""
        if self._inflow is None:
            self._inflow = self._bath_inflow() + self._last_dt * self._flux_rate()
        return self._inflow

    def _bath_inflow(self):
        """Solvent that entered through the bath boundaries during the last step (mol),
        from the residual of the solvent balance at the prescribed-mu DOFs (summed over the ranks of
        a distributed mesh: each holds its share of the residual)."""
        if self.mesh.comm.size == 1 and not self._bath_dofs.any():
            return 0.0
        if not hasattr(self, "_bath_ones"):  # the potential fields = 1 at the bath DOFs
            one = ng.GridFunction(self.space)
            one.components[1].Set(1.0)
            for m, (_, s) in zip(self.membranes, self._surface):
                if s is not None:
                    one.components[s].Set(1.0, ng.BND, definedon=self.mesh.Boundaries(m.region))
            self._bath_ones = one.vec.FV().NumPy()[self._bath_dofs].copy()
        r = self.state.vec.CreateVector()
        self.form.Apply(self.state.vec, r)
        inflow = -float(np.dot(r.FV().NumPy()[self._bath_dofs], self._bath_ones)) / self.mu_scale
        return parallel.total(inflow, self.mesh)

    def _flux_rate(self):
        rate = 0.0
        for bc in self.bcs:
            if isinstance(bc, _FLUXES):
                rate += float(self._params[id(bc)].Get()) * self._integral(1.0, self._region(bc))
        return rate

    # --- checkpoints ----------------------------------------------------------------

    def checkpoint_state(self):
        """What the next step reads, as arrays and numbers (see :mod:`gelsurf.checkpoint`),
        with the matrix of the reused tangent (``form.mat`` holds what Newton factorised)."""
        vector = lambda v: None if v is None else v.FV().NumPy().copy()  # noqa: E731
        tangent = None if self._tangent.solver is None else vector(self.form.mat.AsVector())
        return {"time": self.time, "last_dt": self._last_dt, "state": vector(self.state.vec),
                "previous": vector(self.previous.vec), "tangent": tangent,
                "futile_refreshes": self._tangent.futile_refreshes,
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
        self.time, self._last_dt = float(saved["time"]), saved["last_dt"]
        if self.contacts:
            self.contacts.states = [str(s) for s in saved.get("contacts", [])]
        self._inflow = None
        assembled = self._tangent.solver is not None  # form.mat exists, with the tangent's structure
        self._tangent = Tangent()
        self._tangent.futile_refreshes = int(saved.get("futile_refreshes", 0))
        if saved["tangent"] is not None:
            with one_blas_thread():  # as newton() factorises
                if not assembled:
                    self.form.AssembleLinearization(self.state.vec)  # the matrix's structure
                parallel.everywhere(lambda: copy_into(self.form.mat.AsVector(), saved["tangent"], "tangent matrix"),
                                    self.mesh)
                self._tangent.solver = self.linear_solver.factor(self.form.mat, self._freedofs())
        for solute, state in zip(self.solutes, saved["solutes"]):
            solute.restore_state(state)
        if self._last_dt is not None:  # the data of the last step (its bath values are in the state already)
            self._dt.Set(GAMMA * self._last_dt if self.time_scheme == "sdirk2" else self._last_dt)
            self.set_time(self.time, self._last_dt)

    # --- fields and integrals ------------------------------------------------------

    def displacement(self, gf=None):
        return (gf or self.state).components[0]

    def chemical_potential(self, gf=None):
        return self.mu_scale * (gf or self.state).components[1]

    def deformation_gradient(self, gf=None):
        return self.kin.F(self.displacement(gf))

    def volume_ratio(self, gf=None):
        return ng.Det(self.deformation_gradient(gf))

    def concentration(self, gf=None):
        """c per reference volume: `eq:swellingconstr`, or the field of a compressible body."""
        if self.compressible:
            return (gf or self.state).components[self._c] / self.body.omega
        return fr.concentration(self.volume_ratio(gf), self.body.lambda_o, self.body.omega)

    @property
    def membrane_region(self):
        """The union of the membranes' regions S ("a|b"; "" without membranes)."""
        return "|".join(m.region for m in self.membranes)

    def _on_membranes(self, value):
        """``value(i)`` on membrane i's region, for every membrane, as one coefficient function."""
        if len(self.membranes) == 1:
            return value(0)
        return self.mesh.BoundaryCF({m.region: value(i) for i, m in enumerate(self.membranes)})

    def surface_chemical_potential(self, gf=None):
        """mu_s on every S: the trace of mu (`eq:contcond`), or its own field on a resistive interface."""
        return self._on_membranes(lambda i: self._surface_potential(i, gf))

    def _surface_potential(self, i, gf=None):
        s = self._surface[i][1]
        return self.mu_scale * (gf or self.state).components[s] if s is not None else self.chemical_potential(gf)

    def thickness_stretch(self, gf=None):
        """delta on every S (`eq:balathick`)."""
        return self._on_membranes(lambda i: self._thickness_stretch(i, gf))

    def _thickness_stretch(self, i, gf=None):
        return (gf or self.state).components[self._surface[i][0]]

    def area_stretch(self, gf=None):
        return area_stretch(self.kin.surface_F(self.displacement(gf)))

    def surface_concentration(self, gf=None):
        """c_s from `eq:areaconstraint` on every S (mol per reference area)."""
        return self._on_membranes(lambda i: self._surface_concentration(i, gf))

    def _surface_concentration(self, i, gf=None):
        m = self.membranes[i]
        return fr.concentration(self._thickness_stretch(i, gf) * self.area_stretch(gf), m.lambda_so, m.omega_s)

    def surface_pressure(self, gf=None):
        return self._on_membranes(lambda i: self._surface_pressure(i, gf))

    def _surface_pressure(self, i, gf=None):
        m = self.membranes[i]
        return fr.membrane_pressure(self._thickness_stretch(i, gf), self.area_stretch(gf), Gs=m.Gs,
                                    lambda_so=m.lambda_so, h=m.h, c_n=m.c_n)

    def pressure(self, gf=None):
        b = self.body
        if self.compressible:
            return cm.pressure(self.volume_ratio(gf), self.concentration(gf), K=b.bulk_modulus, omega=b.omega)
        return fr.body_pressure(self.chemical_potential(gf), self.volume_ratio(gf), chi=self._chi,
                                lambda_o=b.lambda_o, omega=b.omega, T=self._T)

    def free_energy_density(self, gf=None):
        """psi per reference volume (`eq:flory3d`); of a compressible body, the network,
        volumetric and mixing energies of :mod:`gelsurf.compressible`."""
        F = self.deformation_gradient(gf)
        b = self.body
        if self.compressible:
            J, c = ng.Det(F), self.concentration(gf)
            return (cm.network_energy(ng.InnerProduct(F, F), J, G=b.G)
                    + cm.volumetric_energy(J, c, K=b.bulk_modulus, omega=b.omega)
                    + cm.mixing_energy_density(c, chi=self._chi, omega=b.omega, T=self._T))
        return fr.body_energy(ng.InnerProduct(F, F), ng.Det(F), G=b.G, chi=self._chi, lambda_o=b.lambda_o,
                              omega=b.omega, T=self._T)

    def cauchy_stress(self, gf=None):
        F = self.deformation_gradient(gf)
        J = ng.Det(F)
        network = self.body.G * (F - ng.Inv(F).trans) if self.compressible else self.body.G / self.body.lambda_o * F
        S = network - self.pressure(gf) * J * ng.Inv(F).trans
        return S * F.trans / J

    def integrate(self, cf, boundary=None, edge=None):
        """Integral over the body, a named boundary or a named edge, with the axisymmetric weight."""
        if edge is not None:
            return self._integral(cf, self.mesh.BBoundaries(edge))
        if boundary is not None:
            return self._integral(cf, self.mesh.Boundaries(boundary))
        return float(ng.Integrate(ng.CF(cf) * self.kin.weight, self.mesh))

    def _integral(self, cf, region):
        """Integral over a boundary or edge ``region`` with the axisymmetric weight."""
        return float(ng.Integrate(ng.CF(cf) * self.kin.weight, self.mesh, region.VB(), definedon=region))

    def total_solvent(self):
        """Solvent in the body plus in the membranes (mol)."""
        total = self.integrate(self.concentration())
        for i, m in enumerate(self.membranes):
            total += self.integrate(self._surface_concentration(i), boundary=m.region)
        return total

    def volume(self):
        return self.integrate(self.volume_ratio())

    def grand_potential(self, mu_e):
        """``int psi - mu_e c``: the free energy of gel + bath, non-increasing while the gel
        relaxes in a bath of fixed ``mu_e`` with no external work."""
        total = self.integrate(self.free_energy_density() - mu_e * self.concentration())
        for i, m in enumerate(self.membranes):
            Fs = self.kin.surface_F(self.displacement())
            psi_s = fr.membrane_energy(ng.InnerProduct(Fs, Fs), self._thickness_stretch(i), self.area_stretch(),
                                       Gs=m.Gs, chi_s=self._chi_s[i], lambda_so=m.lambda_so, h=m.h, omega=m.omega,
                                       T=self._T)
            total += self.integrate(psi_s - mu_e * self._surface_concentration(i), boundary=m.region)
        return total

    def admissible(self):
        """(ok, why): every quadrature point has a finite J > 0 and c > 0 (xi = Jo J - 1 > 0)
        and, on every membrane, delta > 0, J_s > 0 and c_s > 0.  ``why`` names the quantity,
        the time and the worst point (and its membrane).  On a distributed mesh every rank checks its own
        elements and all get the same answer (docs/mpi.md)."""
        if self.mesh.comm.size == 1:
            return self._admissible_here()
        ok, why = self._admissible_here() if self.mesh.ne > 0 else (True, "")
        reasons = [w for w in parallel.gather(None if ok else why, self.mesh) if w]
        return (False, reasons[0]) if reasons else (True, "")

    def _admissible_here(self):
        """:meth:`admissible` on this process's elements."""
        fields = self._admissibility_fields()
        J = self._at_quadrature_points(fields["J"])
        if self.compressible:  # xi = Omega c, solvent volume per reference volume
            xi = self._at_quadrature_points(fields["xi"])
        else:
            if not hasattr(self, "_jo"):  # lambda_o^3 at the quadrature points (per region)
                self._jo = self._at_quadrature_points(ng.CF(self.body.lambda_o**3))
            xi = self._jo * J - 1
        k, finite = _worst(J, xi)
        if not (finite and xi[k] > 0):
            what = (f"J = {J[k]:.4g} is not finite" if not finite else f"J = {J[k]:.4g} <= 0" if J[k] <= 0
                    else f"c <= 0 (Omega c = {xi[k]:.4g})" if self.compressible
                    else f"c <= 0 (J = {J[k]:.4g} <= 1/lambda_o^3 = {J[k] / (xi[k] + 1):.4g})")
            return False, f"inadmissible state in the step from t = {self.time:.6g} s: {what} {self._point(k)}"
        if not self.membranes or not self._has_membrane_faces():
            return True, ""
        delta = self._at_surface_points(fields["delta"])
        Js = self._at_surface_points(fields["J_s"])
        if not hasattr(self, "_jso"):  # lambda_so^3 at the surface points (per membrane)
            self._jso = self._at_surface_points(self._on_membranes(lambda i: ng.CF(self.membranes[i].lambda_so**3)))
        xi_s = self._jso * delta * Js - 1
        k, finite = _worst(delta, Js, xi_s)
        d, j = delta[k], Js[k]
        if finite and d > 0 and j > 0 and xi_s[k] > 0:
            return True, ""
        what = (f"delta = {d:.4g}, J_s = {j:.4g} not finite" if not finite else f"delta = {d:.4g} <= 0" if d <= 0
                else f"J_s = {j:.4g} <= 0" if j <= 0 else
                f"c_s <= 0 (delta J_s = {d * j:.4g} <= 1/lambda_so^3 = {1 / self._jso[k]:.4g})")
        where, face = self._point(k, surface=True), self._surface_region(k)
        region = next(m.region for m in self.membranes if face in m.region.split("|"))
        return False, (f"inadmissible membrane state in the step from t = {self.time:.6g} s: {what} "
                       f"{where}, of the membrane on {region!r}")

    def _admissibility_fields(self):
        """J, Omega c (compressible), delta and J_s of the state, as coefficient functions made
        once (making them anew took 2-4 ms per check, a sixth of a coarse drug release)."""
        if not hasattr(self, "_checked_fields"):
            self._checked_fields = {"J": self.volume_ratio()}
            if self.compressible:
                self._checked_fields["xi"] = self.body.omega * self.concentration()
            if self.membranes:
                self._checked_fields.update(delta=self.thickness_stretch(), J_s=self.area_stretch())
        return self._checked_fields

    def _has_membrane_faces(self):
        """Whether this process's part of the mesh has faces of a membrane (always, serially)."""
        if not hasattr(self, "_membrane_faces"):
            self._membrane_faces = self.mesh.comm.size == 1 or bool(
                np.count_nonzero(self.mesh.Boundaries(self.membrane_region).Mask()))
        return self._membrane_faces

    def _point(self, k, surface=False):
        """'at (x, y, z) = (...) m in region ...': where quadrature point ``k`` of
        :meth:`_at_quadrature_points` (or of :meth:`_at_surface_points`) lies, for messages."""
        point = self._qpoints[k:k + 1] if not surface else self._surface_point(k)
        xyz = np.asarray(ng.CF((ng.x, ng.y, ng.z))(point)).ravel()[: self.mesh.dim]
        names = ("r", "z") if self.kin.axisymmetric else ("x", "y", "z")[: self.mesh.dim]
        region = self._surface_region(k) if surface else self.mesh[ng.ElementId(ng.VOL, int(point["nr"][0]))].mat
        return (f"at ({', '.join(names)}) = ({', '.join(f'{v:.4g}' for v in xyz)}) m (reference), "
                f"{'boundary' if surface else 'region'} {region!r}")

    def _surface_point(self, k):
        """Point ``k`` of :meth:`_at_surface_points`."""
        return self._spoints[0][np.flatnonzero(self._spoints[1])][k:k + 1]

    def _surface_region(self, k):
        """The boundary name of point ``k`` of :meth:`_at_surface_points`."""
        return self.mesh[ng.ElementId(ng.BND, int(self._surface_point(k)["nr"][0]))].mat

    def _at_quadrature_points(self, cf):
        if not hasattr(self, "_qpoints"):
            rules = {et: ng.IntegrationRule(et, 4) for et in _ELEMENT_TYPES[self.mesh.dim]}
            self._qpoints = self.mesh.MapToAllElements(rules, ng.VOL)
        return np.asarray(cf(self._qpoints)).ravel()

    def element_node_values(self, cf):
        """Values of ``cf`` at every element's vertices and the midpoints between any two of
        them (its edges' among them), taken 1e-9 of the element inside it: each element's own
        value of a field that jumps between elements (J), finite on the axis of a section
        (u_r/r).  The largest J on the boundary is among them."""
        if not hasattr(self, "_npoints"):
            rules = {}
            for et in _ELEMENT_TYPES[self.mesh.dim]:
                vertices = np.array(ng.fem.ElementTopology(et).vertices)
                pairs = [(a + b) / 2 for k, a in enumerate(vertices) for b in vertices[k + 1:]]
                centroid = vertices.mean(axis=0)
                nodes = centroid + (1 - 1e-9) * (np.vstack([vertices, pairs]) - centroid)
                rules[et] = ng.IntegrationRule([tuple(x) for x in nodes], [0.0] * len(nodes))
            self._npoints = self.mesh.MapToAllElements(rules, ng.VOL)
        return np.asarray(cf(self._npoints)).ravel()

    def _at_surface_points(self, cf):
        """Values of ``cf`` at the quadrature points of the membranes' boundary elements."""
        if not hasattr(self, "_spoints"):
            rules = {et: ng.IntegrationRule(et, 4) for et in _ELEMENT_TYPES[self.mesh.dim - 1]}
            pts = self.mesh.MapToAllElements(rules, ng.BND)
            on_s = self.mesh.BoundaryCF({self.membrane_region: 1.0}, default=0.0)
            self._spoints = (pts, np.asarray(on_s(pts)).ravel() > 0.5)
        pts, mask = self._spoints
        return np.asarray(cf(pts)).ravel()[mask]

    def surface_fields(self):
        """Membrane fields on every S for VTK output (SI units): `eq:areaconstraint`,
        `eq:constsurfpress`, `eq:constmusurf`, `eq:constsurfstress`, `eq:fluxsurf`."""
        delta, Js = self.thickness_stretch(), self.area_stretch()
        Fs = self.kin.surface_F(self.displacement())
        C = Fs.trans * Fs

        def stress(i):  # dJ_s/dF^ = F^ (I1 I - C_s)/J_s, the 3x3 form of F^ C_s^*/J_s (F^ m = 0)
            m = self.membranes[i]
            return (m.Gs * m.h / m.lambda_so * Fs
                    - self._surface_pressure(i) * self._thickness_stretch(i) * Fs * (ng.Trace(C) * ng.Id(3) - C) / Js)

        def flux(i):
            m, s = self.membranes[i], self._surface[i][1]
            return -self._surface_concentration(i) * m.Ds / (fr.R_GAS * self._T) * self.mu_scale * self.kin.surface_grad(
                self.state.components[1 if s is None else s])

        return {"delta": delta, "J_s": Js, "J_s_delta": Js * delta, "c_s": self.surface_concentration(),
                "mu_s": self.surface_chemical_potential(), "p_s": self.surface_pressure(),
                "S_s": self._on_membranes(stress), "h_s": self._on_membranes(flux),
                "on_membrane": self.mesh.BoundaryCF({self.membrane_region: 1.0}, default=0.0)}

    def fields(self):
        """Named fields for VTK output (SI units)."""
        fields = {"displacement": self.displacement(), "mu": self.chemical_potential(),
                  "J": self.volume_ratio(), "c": self.concentration(), "p": self.pressure(),
                  "cauchy_stress": self.cauchy_stress()}
        fields.update({f"solute_{i}": s.c for i, s in enumerate(self.solutes)})
        return fields
