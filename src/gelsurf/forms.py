"""The weak forms: the residual of one implicit solve of the u–mu(–delta) mixed form, whose
linearisation NGSolve derives symbolically, and the auxiliary forms of the iterative solver's
block preconditioner (docs/theory.md#the-u-mu-formulation).

One solve of a step of ``dt_eff`` from the history ``c_hist`` (backward Euler:
``c_hist = c(previous)``) is stationary in u and balances solvent in mu:

    d/du  int W(F, mu) + c_hist mu                     = external work   (balance of forces)
    d/dmu ... - dt_eff int (c D/RT) grad mu . grad mu~ + dt_eff int q mu~ = 0   (solvent balance)

with ``W = psi(F, c(J)) - mu c(J)`` (:mod:`gelsurf.laws`), and on every membrane the same with
its energy, its surface flux `eq:fluxsurf` and, with an interface resistance, the exchange
``(mu - mu_s)/k``.  The unknowns are ``mu / mu_scale`` so that both blocks are of order one.
"""

from __future__ import annotations

import contextlib
from typing import NamedTuple

import ngsolve as ng

from . import native
from .body import area_stretch
from .boundary import Traction
from .layout import BATHS, DISPLACEMENT, FLUXES, POTENTIAL, measure, region


@contextlib.contextmanager
def symbolic_derivatives(on=True):
    """With ``on``, integrators built meanwhile differentiate their integrands symbolically for the
    element matrices (NGSolve's ``symbolic_integrator_uses_diff``, read when an integrator is built):
    the same tangent to round-off in less time (BENCHMARKS.md).  Not for native code, whose C++
    compile it makes several times longer."""
    flags = ng.ngsglobals
    before = flags.symbolic_integrator_uses_diff
    flags.symbolic_integrator_uses_diff = before or on
    try:
        yield
    finally:
        flags.symbolic_integrator_uses_diff = before


class StepParameters:
    """What the forms read that changes between solves, as NGSolve Parameters: the solve's
    ``dt`` (``dt_eff``), sdirk2's history weight ``kappa`` and each bath's, flux's and
    traction's current value (``boundary[id(bc)]``)."""

    def __init__(self, bcs):
        self.dt = ng.Parameter(1.0)
        self.kappa = ng.Parameter(0.0)  # in sdirk2's second stage (1 - GAMMA)/GAMMA, else 0
        self.boundary = {id(bc): ng.Parameter(0.0) for bc in bcs if isinstance(bc, BATHS + FLUXES + (Traction,))}

    def of(self, bc):
        return self.boundary[id(bc)]


def history(concentration, previous, stage, kappa):
    """What a solve's solvent balance starts from: ``concentration(previous)``, plus in sdirk2's
    second stage ``kappa (concentration(stage) - concentration(previous))`` (the first stage's flux)."""
    before = concentration(previous)
    return before if stage is None else before + kappa * (concentration(stage) - before)


class Term(NamedTuple):
    """One integral of the residual form: ``integrand`` over ``measure``, either an energy (the
    residual holds its variation) or linear in the test functions; ``maxderiv`` is the order of
    derivatives compiled for it (2 for an energy, 1 for a test-linear term), None leaves it
    as it is."""

    integrand: ng.CoefficientFunction
    measure: object
    energy: bool
    maxderiv: int | None


def residual_terms(fields, params, previous, stage, integration_order=None):
    """The integrals of the residual of one solve (see :func:`residual`), as :class:`Term` s in
    the order the form adds them."""
    layout, laws, kin, mus = fields.layout, fields.laws, fields.kin, fields.mu_scale
    bonus = 0 if integration_order is None else integration_order - 2 * layout.order
    dx = ng.dx(bonus_intorder=bonus)
    body, dt, mesh = laws.body, params.dt, layout.mesh
    trial, test = layout.space.TnT()
    u, mu_hat, nu = trial[DISPLACEMENT], trial[POTENTIAL], test[POTENTIAL]
    w = kin.weight
    F = kin.F(u)
    c_prev = history(fields.concentration, previous, stage, params.kappa)
    terms = []
    xi = None if layout.concentration is None else trial[layout.concentration]  # xi = Omega c, of order one
    c = body.concentration(F, xi)
    excess = body.potential_excess(F, c)
    if excess is not None:  # the peer's potential is the energy's less this (per xi = Omega c: / Omega)
        terms.append(Term(-excess / body.material.omega * test[layout.concentration] * w, dx, False, 1))
    W = body.grand_energy(F, mus * mu_hat, c)
    if layout.pressure is not None:  # u–p–mu: the swelling constraint held by the pressure
        W -= fields.pressure_scale * trial[layout.pressure] * body.constraint(F, c)
    terms.append(Term((W + c_prev * mus * mu_hat) * w, dx, True, 2))
    grad_mu = kin.grad(mu_hat)
    if body.current_mobility:  # c D/RT C^-1 (the peer's) instead of `eq:flux3d`'s c D/RT
        grad_mu = ng.Inv(F.trans * F) * grad_mu
    terms.append(Term(-dt * mus**2 * body.mobility(c) * ng.InnerProduct(grad_mu, kin.grad(nu)) * w, dx, False, 1))
    for i, (m, law, (d, s)) in enumerate(zip(layout.membranes, laws.membranes, layout.surface)):
        potential, test_s = (trial[s], test[s]) if s is not None else (mu_hat, nu)
        ds = ng.ds(definedon=mesh.Boundaries(m.region), bonus_intorder=bonus)
        # the membrane's energy (`eq:constsurfstress`-`eq:constmusurf` follow from it) and its
        # surface transport `eq:fluxsurf`, `eq:localmassbalsurf`
        Fs = kin.surface_F(u)
        Js = area_stretch(Fs)
        cs_prev = history(lambda gf, i=i: fields.surface_concentration_on(i, gf), previous, stage, params.kappa)
        terms.append(Term((law.grand_energy(Fs, trial[d], Js, mus * potential) + cs_prev * mus * potential) * w,
                          ds, True, 2))
        terms.append(Term(-dt * mus**2 * law.mobility(law.concentration(trial[d], Js))
                          * ng.InnerProduct(kin.surface_grad(potential), kin.surface_grad(test_s)) * w, ds, False, 1))
        if s is not None:
            terms.append(Term(-dt * mus**2 / m.k * (mu_hat - potential) * (nu - test_s) * w, ds, False, None))
    for bc in layout.bcs:
        if not isinstance(bc, (Traction,) + FLUXES):
            continue
        dA = measure(region(mesh, bc))
        if isinstance(bc, Traction):
            t = ng.CF(tuple(bc.vector[: mesh.dim]))
            terms.append(Term(-params.of(bc) * ng.InnerProduct(t, u) * w, dA, True, None))
        else:
            terms.append(Term(dt * mus * params.of(bc) * test[layout.potential_of(bc)] * w, dA, False, None))
    return terms


class Unknowns:
    """The trial functions of ``space`` where the fields' expressions take a GridFunction of it
    (``.components``): a state's quantity as a nonlinear form's integrand."""

    def __init__(self, space):
        self.components = space.TrialFunction()


def history_form(fields, integration_order=None):
    """The residual's history terms (the ``c_prev mu`` and ``cs_prev mu_s`` of
    :func:`residual_terms`, backward Euler's) as a form of the state before the step: its
    unknowns stand for that state, so that its linearisation there is ``dR/dx_{n-1}``."""
    layout, kin, mus = fields.layout, fields.kin, fields.mu_scale
    bonus = 0 if integration_order is None else integration_order - 2 * layout.order
    before, test = Unknowns(layout.space), layout.space.TestFunction()
    w = kin.weight
    a = ng.BilinearForm(layout.space, symmetric=False)
    a += (fields.concentration(before) * mus * test[POTENTIAL] * w).Compile() * ng.dx(bonus_intorder=bonus)
    for i, (m, (_, s)) in enumerate(zip(layout.membranes, layout.surface)):
        test_s = test[POTENTIAL if s is None else s]
        a += ((fields.surface_concentration_on(i, before) * mus * test_s * w).Compile()
              * ng.ds(definedon=layout.mesh.Boundaries(m.region), bonus_intorder=bonus))
    return a


def residual(fields, params, previous, stage, contacts=None, native_code=False, integration_order=None):
    """The residual form of one solve (its ``Apply`` the residual, ``AssembleLinearization`` the tangent).

    Parameters
    ----------
    fields : gelsurf.observables.StateFields
        The problem: its layout, laws and the expressions of a state's fields.
    params : StepParameters
    previous, stage : ngsolve.GridFunction
        The state before the step and (sdirk2; else None) its first stage.
    contacts : gelsurf.friction.FrictionContacts or None
        Adds the sliding edges' friction.
    native_code : bool
        Compile the integrands to machine code (:mod:`gelsurf.native`).
    integration_order : int or None
        The order of the volume and membrane quadrature (None: NGSolve's, twice the
        displacement's order).
    """
    a = ng.BilinearForm(fields.layout.space, symmetric=False, condense=fields.layout.condensed)
    for term in residual_terms(fields, params, previous, stage, integration_order):
        integrand = term.integrand if term.maxderiv is None else native.compiled(term.integrand, native_code,
                                                                                 term.maxderiv)
        a += ng.Variation(integrand * term.measure) if term.energy else integrand * term.measure
    if contacts is not None:
        u = fields.layout.space.TrialFunction()[DISPLACEMENT]
        contacts.add_terms(a, u, fields.displacement(previous), params.dt, fields.kin.weight, measure)
    return a


def _elasticity(fields, u, v, drained):
    """The integrand of the linear-elastic stand-in for the displacement block in the trial and
    test functions ``u``, ``v``: of the reference state's shear and drained longitudinal moduli
    (u–mu), or with ``drained=False`` of the network alone, ``2 (G/lambda_o) eps:eps`` (u–p–mu,
    whose p holds the swelling constraint)."""
    kin = fields.kin
    shear, longitudinal, _ = fields.laws.body.reference_moduli()
    if not drained:
        longitudinal = 2 * shear
    eps = lambda w: 0.5 * ((kin.F(w) - ng.Id(3)) + (kin.F(w) - ng.Id(3)).trans)  # noqa: E731
    return (2 * shear * ng.InnerProduct(eps(u), eps(v)) + (longitudinal - 2 * shear) * ng.Trace(eps(u))
            * ng.Trace(eps(v))) * kin.weight


def auxiliary_elasticity(fields, symmetric=True, space=None):
    """The linear-elastic form that stands for the u–mu tangent's displacement block in the block
    preconditioner (shear and drained longitudinal moduli of the reference state), not assembled,
    on the displacement's space (or on ``space``, a VectorH1 on the same mesh)."""
    V = fields.layout.space.components[DISPLACEMENT] if space is None else space
    u, v = V.TnT()
    a = ng.BilinearForm(V, symmetric=symmetric)
    a += _elasticity(fields, u, v, drained=True) * ng.dx
    return a


def _pressure_mass(fields, p, q):
    """The integrand of ``s^2 M_p / (G/lambda_o)``: minus the displacement's Schur complement
    ``-B A^-1 B^T`` through the pressure mass matrix M_p (s the pressure's scale, ``pressure_scale``)."""
    shear = fields.laws.body.reference_moduli()[0]
    return fields.pressure_scale**2 / shear * p * q * fields.kin.weight


def network_blocks(fields):
    """The u–p–mu block preconditioner's stand-ins on the whole product space, not assembled (its
    other fields' blocks zero): the network's elasticity ``2 (G/lambda_o) eps:eps`` in the u block
    and ``s^2 M_p / (G/lambda_o)`` in the p block (:func:`_pressure_mass`), in the tangent's own
    numbering (for PETSc's sub-matrices).  Serially, :func:`network_elasticity` and
    :func:`pressure_mass` are the same on each field's own space, without the product space's
    couplings of every field."""
    layout = fields.layout
    trial, test = layout.space.TnT()
    p, q = trial[layout.pressure], test[layout.pressure]
    a = ng.BilinearForm(layout.space, symmetric=False)
    a += (_elasticity(fields, trial[DISPLACEMENT], test[DISPLACEMENT], drained=False)
          + _pressure_mass(fields, p, q)) * ng.dx
    return a


def network_elasticity(fields):
    """The network's elasticity ``2 (G/lambda_o) eps:eps`` on the displacement's space, not assembled."""
    V = fields.layout.space.components[DISPLACEMENT]
    u, v = V.TnT()
    a = ng.BilinearForm(V, symmetric=False)
    a += _elasticity(fields, u, v, drained=False) * ng.dx
    return a


def pressure_mass(fields):
    """``s^2 M_p / (G/lambda_o)`` on the pressure's space, not assembled."""
    p, q = fields.layout.space.components[fields.layout.pressure].TnT()
    a = ng.BilinearForm(p.space, symmetric=False)
    a += _pressure_mass(fields, p, q) * ng.dx
    return a


def schur_approximation(fields, params, symmetric=True):
    """The form ``dt K + beta M`` on the potential's space that stands for minus the Schur
    complement of the tangent (K the mobility's Laplacian, beta = 1/(Omega d mu/dJ)), with the
    membranes' surface transport or interface exchange, not assembled."""
    layout, laws, kin, mus = fields.layout, fields.laws, fields.kin, fields.mu_scale
    Q = layout.space.components[POTENTIAL]
    _, _, slope = laws.body.reference_moduli()
    dt = params.dt
    q, w = Q.TnT()
    mobility = laws.body.mobility(fields.concentration())
    s = ng.BilinearForm(Q, symmetric=symmetric)
    s += (dt * mus**2 * mobility * ng.InnerProduct(kin.grad(q), kin.grad(w))
          + mus**2 / (laws.body.material.omega * slope) * q * w) * kin.weight * ng.dx
    for i, m in enumerate(layout.membranes):
        ds = ng.ds(definedon=layout.mesh.Boundaries(m.region))
        if m.k > 0:  # the interface exchange (mu - mu_s)/k: its mu-mu part
            s += dt * mus**2 / m.k * q * w * kin.weight * ds
        else:
            mobility_s = laws.membranes[i].mobility(fields.surface_concentration_on(i))
            s += dt * mus**2 * mobility_s * ng.InnerProduct(
                kin.surface_grad(q), kin.surface_grad(w)) * kin.weight * ds
    return s
