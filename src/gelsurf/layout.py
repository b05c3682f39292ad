"""The unknowns of a gel problem: one product space, the index of every field in it and the
Dirichlet sets that the boundary conditions make (docs/theory.md#the-u-mu-formulation).

The fields, in this order: the displacement u (P``order``), the scaled chemical potential
``mu / mu_scale`` (P``order - 1``), then per membrane its thickness stretch delta
(`eq:balathick`) and, with an interface resistance k > 0, its own ``mu_s / mu_scale``; last,
for a compressible body, ``xi = Omega c``, and in the u–p–mu formulation ``xi = Omega c``
(discontinuous P``order - 1``) and the pressure p (P``order - 1``,
docs/theory.md#the-u-p-mu-formulation).
"""

from __future__ import annotations

import ngsolve as ng
import numpy as np

from . import parallel
from .boundary import AXES, Bath, Clamp, DirectionalFriction, EdgeBath, EdgeFlux, EdgeSupport, Flux, Symmetry, Traction
from .errors import ConfigError, MeshError
from .membrane import Membrane

BATHS, FLUXES = (Bath, EdgeBath), (Flux, EdgeFlux)
SUPPORTS = (EdgeSupport, DirectionalFriction)  # edge conditions of the body, not of ∂S
DISPLACEMENT, POTENTIAL = 0, 1  # the indices of u and mu / mu_scale
# u–mu: c follows from J (`eq:swellingconstr`); u–p–mu: c and the constraint's pressure are fields
FORMULATIONS = ("u-mu", "u-p-mu")


def is_edge(bc):
    """Whether a condition acts on mesh edges (∂S, or the body's supports) rather than boundaries."""
    return isinstance(bc, (EdgeBath, EdgeFlux) + SUPPORTS)


def where(bc):
    """The region name(s) a condition (or a membrane) acts on."""
    if isinstance(bc, Membrane):
        return bc.region
    return bc.edge if is_edge(bc) else bc.boundary


def region(mesh, bc):
    """The mesh region of a condition: edges (BBND) for ∂S, else boundaries."""
    return (mesh.BBoundaries if is_edge(bc) else mesh.Boundaries)(where(bc))


def measure(region):
    """The integration symbol over a boundary region (ds) or an edge region of the mesh."""
    if region.VB() == ng.BBND:
        return ng.comp.DifferentialSymbol(ng.BBND)(definedon=region)
    return ng.ds(definedon=region)


def set_on_boundary(gf, value, region):
    """Interpolate ``value`` into the DOFs of ``gf`` on the boundary (or edge) ``region``
    only (``GridFunction.Set(..., BND)`` alone would zero every other DOF)."""
    tmp = ng.GridFunction(gf.space)
    tmp.Set(value, region.VB(), definedon=region)
    mask = np.array(gf.space.GetDofs(region), dtype=bool)
    gf.vec.FV().NumPy()[mask] = tmp.vec.FV().NumPy()[mask]


def as_mask(bits):
    """An NGSolve BitArray (free DOFs) as a numpy bool mask, through a Projector: converting it
    element by element in Python costs about a microsecond per DOF."""
    ones = ng.BaseVector(len(bits))
    ones.FV().NumPy()[:] = 1.0
    kept = ones.CreateVector()
    kept.data = ng.Projector(bits, True) * ones
    return kept.FV().NumPy() > 0.5


def as_membranes(membrane):
    """``membrane`` (None, a Membrane or a sequence of them) as a tuple."""
    return () if membrane is None else (membrane,) if isinstance(membrane, Membrane) else tuple(membrane)


def on_axis(mesh, names):
    """The boundaries among ``names`` of an axisymmetric section (a 2-D mesh, x = r) that lie on
    the axis r = 0: every vertex of their elements within 1e-9 of the section's size of it."""
    points = mesh.ngmesh.Coordinates()  # this rank's (none on rank 0 of a distributed mesh)
    size = parallel.largest(np.abs(points), mesh)
    found = []
    for name in names:
        r = [mesh[v].point[0] for element in mesh.Boundaries(name).Elements() for v in element.vertices]
        if parallel.largest(np.abs(r), mesh, empty=np.inf) <= 1e-9 * size:
            found.append(name)
    return found


def check_boundaries(mesh, bcs, membranes):
    """ConfigError or MeshError unless every condition and membrane names regions the mesh has,
    membranes share no face, edge conditions of ∂S have a membrane, and no membrane, bath, flux
    or traction lies on the axis of an axisymmetric section (a 2-D mesh)."""
    for i, a in enumerate(membranes):
        for b in membranes[i + 1:]:
            shared = sorted(set(a.region.split("|")) & set(b.region.split("|")))
            if shared:
                raise ConfigError(f"the membranes on {a.region!r} and {b.region!r} share the boundary "
                                  f"{shared[0]!r}: a face carries at most one membrane")
    for bc in list(bcs) + list(membranes):
        if is_edge(bc) and not membranes and not isinstance(bc, SUPPORTS):
            raise ConfigError(f"{type(bc).__name__} on {bc.edge!r} acts on the membrane's edge ∂S, "
                              f"but the problem has no membrane")
        kind, known = ("edge", mesh.GetBBoundaries()) if is_edge(bc) else ("boundary", mesh.GetBoundaries())
        known = {n for n in known if n}
        missing = [n for n in where(bc).split("|") if n not in known]
        if missing:
            raise MeshError(f"{type(bc).__name__} names {kind} {missing[0]!r}, which the mesh does not have "
                            f"(it has: {', '.join(sorted(known)) or 'none named'})")
    if mesh.dim == 2:  # an axisymmetric section: its boundaries on r = 0 are the axis, not a surface
        surfaces = [bc for bc in list(membranes) + list(bcs) if isinstance(bc, (Membrane, Bath, Flux, Traction))]
        axis = on_axis(mesh, sorted({n for bc in surfaces for n in where(bc).split("|")}))
        for bc in surfaces:
            if held := [n for n in where(bc).split("|") if n in axis]:
                what = "membrane" if isinstance(bc, Membrane) else type(bc).__name__.lower()
                raise ConfigError(f"the {what} on {where(bc)!r} names the boundary {held[0]!r}, which lies on the "
                                  f"symmetry axis r = 0 of the axisymmetric section: the axis is not a surface of the "
                                  f"body (it has no area; a symmetry along r or a clamp may hold it)")


def _union(names):
    return "|".join(sorted(set(names)))


class FieldLayout:
    """The product space of a problem's fields and where each lies in it.

    Parameters
    ----------
    mesh : ngsolve.Mesh
    bcs : list
        The boundary conditions (:mod:`gelsurf.boundary`); symmetries, clamps and supports
        fix displacement components, baths fix the potential they act on.
    membranes : tuple of Membrane
    order : int
        The displacement's polynomial order; potentials take ``order - 1``, delta ``order``.
    compressible : bool
        Whether the body's concentration is a field of its own (the peer's compressible body).
    formulation : str
        One of :data:`FORMULATIONS`; "u-p-mu" adds the fields xi and p.

    Attributes
    ----------
    surface : tuple of (int, int or None)
        Per membrane, the indices of its delta and of its own mu_s (None: the trace of mu).
    concentration : int or None
        The index of ``xi = Omega c`` (compressible bodies and u–p–mu only).
    pressure : int or None
        The index of the pressure p (u–p–mu only).
    bath_dofs : numpy.ndarray of bool
        The DOFs whose potential a bath prescribes.
    bath_weights : numpy.ndarray
        The potential fields = 1 at the bath DOFs: the residual there, weighted so, is the
        solvent taken up through the baths.
    free : numpy.ndarray of bool
        The space's free DOFs (those no condition prescribes).
    condensed : bool
        Whether the tangent's element-local DOFs (u–p–mu's xi) are condensed statically.
    """

    def __init__(self, mesh, bcs, membranes, *, order, compressible, formulation="u-mu"):
        self.mesh, self.bcs, self.membranes, self.order = mesh, list(bcs), tuple(membranes), order
        self.formulation = formulation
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
        self.surface = self._surface_layout()
        self._potential = {id(bc): self._potential_field(bc) for bc in self.bcs if isinstance(bc, BATHS + FLUXES)}
        baths = {(i, edge): [where(bc) for bc in self.bcs if isinstance(bc, BATHS)
                             and self._potential[id(bc)] == i and is_edge(bc) == edge]
                 for i in [POTENTIAL] + [s for _, s in self.surface if s is not None] for edge in (False, True)}
        names = "xyz"[: mesh.dim]
        V = ng.VectorH1(mesh, order=order, **{f"dirichlet{n}": _union(fixed[k]) for k, n in enumerate(names)},
                        **{f"dirichlet{n}_bbnd": _union(fixed_edges[k]) for k, n in enumerate(names)})
        Q = ng.H1(mesh, order=order - 1, dirichlet=_union(baths[POTENTIAL, False]),
                  dirichlet_bbnd=_union(baths[POTENTIAL, True]))
        spaces = [V, Q]
        for m, (_, s) in zip(self.membranes, self.surface):
            on_s = mesh.Boundaries(m.region)
            spaces.append(ng.H1(mesh, order=order, definedon=on_s))
            if s is not None:
                spaces.append(ng.H1(mesh, order=order - 1, definedon=on_s, dirichlet=_union(baths[s, False]),
                                    dirichlet_bbnd=_union(baths[s, True])))
        self.concentration = self.pressure = None
        if compressible:
            self.concentration = len(spaces)
            spaces.append(ng.H1(mesh, order=order - 1))
        if formulation == "u-p-mu":
            self.concentration, self.pressure = len(spaces), len(spaces) + 1
            spaces += [ng.L2(mesh, order=order - 1), ng.H1(mesh, order=order - 1)]
        self.space = ng.FESpace(spaces)
        self.condensed = formulation == "u-p-mu"  # xi lies within each element: condensed out of the tangent
        if self.condensed:
            xi = self.space.Range(self.concentration)
            self.space.SetCouplingType(ng.IntRange(xi.start, xi.stop), ng.COUPLING_TYPE.LOCAL_DOF)
        self.free = as_mask(self.space.FreeDofs())
        self.bath_dofs = np.zeros(self.space.ndof, dtype=bool)
        for bc in self.bcs:
            if isinstance(bc, BATHS):
                self.bath_dofs |= self.dofs_on(self.potential_of(bc), region(mesh, bc))
        one = ng.GridFunction(self.space)
        one.components[POTENTIAL].Set(1.0)
        for m, (_, s) in zip(self.membranes, self.surface):
            if s is not None:
                one.components[s].Set(1.0, ng.BND, definedon=mesh.Boundaries(m.region))
        self.bath_weights = one.vec.FV().NumPy()[self.bath_dofs].copy()

    def initial_state(self, gf, mu_hat, xi=None, p=None):
        """Set ``gf`` to the uniform initial state: u = 0 (or a clamp's value), the scaled potential
        ``mu_hat`` on every potential field, delta = 1, ``xi = Omega c`` (compressible bodies, u–p–mu)
        and the pressure ``p`` (u–p–mu)."""
        gf.vec[:] = 0
        gf.components[POTENTIAL].Set(mu_hat)
        if self.concentration is not None:
            gf.components[self.concentration].Set(xi)
        if self.pressure is not None:
            gf.components[self.pressure].Set(p)
        for m, (d, s) in zip(self.membranes, self.surface):
            on_s = self.mesh.Boundaries(m.region)
            gf.components[d].Set(1.0, ng.BND, definedon=on_s)
            if s is not None:
                gf.components[s].Set(mu_hat, ng.BND, definedon=on_s)
        for bc in self.bcs:
            if isinstance(bc, Clamp) and bc.value is not None:
                set_on_boundary(gf.components[DISPLACEMENT], ng.CF(bc.value), self.mesh.Boundaries(bc.boundary))

    def potential_of(self, bc):
        """Index of the field a bath or flux acts on: mu, or the mu_s of the resistive membrane
        whose S it lies on (or whose ∂S an edge condition lies on)."""
        return self._potential[id(bc)]

    def is_potential(self, index):
        """Whether field ``index`` is a chemical potential (mu or a membrane's mu_s)."""
        return index == POTENTIAL or any(index == s for _, s in self.surface)

    def is_algebraic(self, index):
        """Whether field ``index`` carries no time derivative: a chemical potential or the pressure."""
        return self.is_potential(index) or index == self.pressure

    def field_slice(self, index):
        """Where field ``index``'s DOFs lie in the product space's vectors."""
        offset = sum(c.ndof for c in self.space.components[:index])
        return slice(offset, offset + self.space.components[index].ndof)

    def dofs_on(self, index, region):
        """Mask (over the product space) of the DOFs of field ``index`` on ``region``."""
        mask = np.zeros(self.space.ndof, dtype=bool)
        mask[self.field_slice(index)] = np.array(self.space.components[index].GetDofs(region))
        return mask

    def _surface_layout(self):
        layout, index = [], 2
        for m in self.membranes:
            layout.append((index, index + 1 if m.k > 0 else None))
            index += 2 if m.k > 0 else 1
        return tuple(layout)

    def _potential_field(self, bc):
        mesh = self.mesh
        resistive = [(m, s) for m, (_, s) in zip(self.membranes, self.surface) if s is not None]
        if not resistive:
            return POTENTIAL
        if is_edge(bc):
            faces = mesh.BBoundaries(bc.edge).Neighbours(ng.BND).Mask()
            on = [(m, s) for m, s in resistive if (faces & mesh.Boundaries(m.region).Mask()).NumSet()]
            if len(on) > 1:
                raise ConfigError(f"{type(bc).__name__} on {bc.edge!r} borders the resistive membranes "
                                  f"{on[0][0].region!r} and {on[1][0].region!r}: give it one membrane's edge")
            return on[0][1] if on else POTENTIAL
        for m, s in resistive:
            on_s = [n in m.region.split("|") for n in bc.boundary.split("|")]
            if any(on_s) and not all(on_s):
                raise ConfigError(f"{type(bc).__name__} on {bc.boundary!r} must lie either within the membrane "
                                  f"region {m.region!r} or outside it when the interface resistance k > 0")
            if all(on_s):
                return s
        return POTENTIAL

