"""Whether a state is physical, and where it is not: point sampling of fields and the
admissibility check that Newton's line search and every accepted step rely on.

A state is admissible when at every quadrature point J is finite and positive and the
solvent content is positive (c > 0), and on every membrane delta > 0, J_s > 0 and c_s > 0.
"""

from __future__ import annotations

import ngsolve as ng
import numpy as np

from . import parallel

# the element types of each dimension whose points are sampled (a rule for each, used or not)
_ELEMENT_TYPES = {1: (ng.ET.SEGM,), 2: (ng.ET.TRIG, ng.ET.QUAD), 3: (ng.ET.TET, ng.ET.PRISM, ng.ET.HEX)}


def _values(cf, points, compiled):
    """``cf`` at ``points`` (flat), through its compiled form (``compiled``: ``cf`` is one, made once
    by a caller that samples it at every check): the same numbers, bit for bit (each shared
    subexpression, e.g. F on a membrane, evaluated once), several times faster."""
    return np.asarray((cf if compiled else cf.Compile())(points)).ravel()


def _worst(*arrays):
    """(index, finite): the first index where an array is not finite, else where their
    minimum is smallest."""
    bad = np.flatnonzero(~np.all([np.isfinite(a) for a in arrays], axis=0))
    return (int(bad[0]), False) if bad.size else (int(np.argmin(np.min(arrays, axis=0))), True)


class PointSampler:
    """Values of coefficient functions at fixed points of a mesh, the point sets made on first use.

    Parameters
    ----------
    mesh : ngsolve.Mesh
    surface : str
        The boundary region ("a|b") whose boundary elements :meth:`at_surface_points` samples.
    axisymmetric : bool
        Whether coordinates are named (r, z) in :meth:`describe`.
    """

    def __init__(self, mesh, surface, axisymmetric=False):
        self.mesh, self.surface, self.axisymmetric = mesh, surface, axisymmetric
        self._volume = self._nodes = self._boundary = None

    def at_quadrature_points(self, cf, compiled=False):
        """``cf`` at the points of an order-4 rule in every volume element."""
        if self._volume is None:
            rules = {et: ng.IntegrationRule(et, 4) for et in _ELEMENT_TYPES[self.mesh.dim]}
            self._volume = self.mesh.MapToAllElements(rules, ng.VOL)
        return _values(cf, self._volume, compiled)

    def at_element_nodes(self, cf):
        """Values of ``cf`` at every element's vertices and the midpoints between any two of
        them (its edges' among them), taken 1e-9 of the element inside it: each element's own
        value of a field that jumps between elements (J), finite on the axis of a section
        (u_r/r).  The largest J on the boundary is among them."""
        if self._nodes is None:
            rules = {}
            for et in _ELEMENT_TYPES[self.mesh.dim]:
                vertices = np.array(ng.fem.ElementTopology(et).vertices)
                pairs = [(a + b) / 2 for k, a in enumerate(vertices) for b in vertices[k + 1:]]
                centroid = vertices.mean(axis=0)
                nodes = centroid + (1 - 1e-9) * (np.vstack([vertices, pairs]) - centroid)
                rules[et] = ng.IntegrationRule([tuple(x) for x in nodes], [0.0] * len(nodes))
            self._nodes = self.mesh.MapToAllElements(rules, ng.VOL)
        return _values(cf, self._nodes, compiled=False)

    def at_surface_points(self, cf, compiled=False):
        """``cf`` at the quadrature points of the boundary elements of :attr:`surface`."""
        if self._boundary is None:
            rules = {et: ng.IntegrationRule(et, 4) for et in _ELEMENT_TYPES[self.mesh.dim - 1]}
            pts = self.mesh.MapToAllElements(rules, ng.BND)
            on_s = self.mesh.BoundaryCF({self.surface: 1.0}, default=0.0)
            self._boundary = (pts, np.asarray(on_s(pts)).ravel() > 0.5)
        pts, mask = self._boundary
        return _values(cf, pts, compiled)[mask]

    def describe(self, k, surface=False):
        """'at (x, y, z) = (...) m (reference), region ...': where point ``k`` of
        :meth:`at_quadrature_points` (or of :meth:`at_surface_points`) lies, for messages."""
        point = self._volume[k:k + 1] if not surface else self._surface_point(k)
        xyz = np.asarray(ng.CF((ng.x, ng.y, ng.z))(point)).ravel()[: self.mesh.dim]
        names = ("r", "z") if self.axisymmetric else ("x", "y", "z")[: self.mesh.dim]
        region = self.surface_region(k) if surface else self.mesh[ng.ElementId(ng.VOL, int(point["nr"][0]))].mat
        return (f"at ({', '.join(names)}) = ({', '.join(f'{v:.4g}' for v in xyz)}) m (reference), "
                f"{'boundary' if surface else 'region'} {region!r}")

    def surface_region(self, k):
        """The boundary name of point ``k`` of :meth:`at_surface_points`."""
        return self.mesh[ng.ElementId(ng.BND, int(self._surface_point(k)["nr"][0]))].mat

    def _surface_point(self, k):
        return self._boundary[0][np.flatnonzero(self._boundary[1])][k:k + 1]


class Admissibility:
    """The admissibility check of a problem's state.

    Parameters
    ----------
    problem : gelsurf.observables.StateFields
        Its fields (J, c, delta, J_s) are read at the sampler's points.
    sampler : PointSampler
    """

    def __init__(self, problem, sampler):
        self.problem, self.sampler = problem, sampler
        p = problem
        self.c_is_field = p.layout.concentration is not None  # the peer's body, u-p-mu
        fields = {"J": p.volume_ratio()}
        if self.c_is_field:  # xi = Omega c, solvent volume per reference volume
            fields["xi"] = p.laws.body.material.omega * p.concentration()
        if p.membranes:
            fields.update(delta=p.thickness_stretch(), J_s=p.area_stretch())
        # made and compiled once: anew at every check they cost a small run dearly
        self.fields = {name: cf.Compile() for name, cf in fields.items()}
        self._jo = self._jso = None
        self._membrane_faces = None

    def __call__(self, time):
        """(ok, why) of the state at ``time`` (for the message); ``why`` names the quantity,
        the time and the worst point (and its membrane).  On a distributed mesh every rank
        checks its own elements and all get the same answer (docs/mpi.md)."""
        mesh = self.problem.mesh
        if mesh.comm.size == 1:
            return self._here(time)
        ok, why = self._here(time) if mesh.ne > 0 else (True, "")
        reasons = [w for w in parallel.gather(None if ok else why, mesh) if w]
        return (False, reasons[0]) if reasons else (True, "")

    def _here(self, time):
        sample, p = self.sampler, self.problem
        J = sample.at_quadrature_points(self.fields["J"], compiled=True)
        if self.c_is_field:
            xi = sample.at_quadrature_points(self.fields["xi"], compiled=True)
        else:
            if self._jo is None:  # lambda_o^3 at the quadrature points (per region)
                self._jo = sample.at_quadrature_points(ng.CF(p.laws.body.material.lambda_o**3))
            xi = self._jo * J - 1
        k, finite = _worst(J, xi)
        if not (finite and xi[k] > 0):
            what = (f"J = {J[k]:.4g} is not finite" if not finite else f"J = {J[k]:.4g} <= 0" if J[k] <= 0
                    else f"c <= 0 (Omega c = {xi[k]:.4g})" if self.c_is_field
                    else f"c <= 0 (J = {J[k]:.4g} <= 1/lambda_o^3 = {J[k] / (xi[k] + 1):.4g})")
            return False, f"inadmissible state in the step from t = {time:.6g} s: {what} {sample.describe(k)}"
        if not p.membranes or not self._has_membrane_faces():
            return True, ""
        delta = sample.at_surface_points(self.fields["delta"], compiled=True)
        Js = sample.at_surface_points(self.fields["J_s"], compiled=True)
        if self._jso is None:  # lambda_so^3 at the surface points (per membrane)
            self._jso = sample.at_surface_points(p.on_membranes(lambda i: ng.CF(p.membranes[i].lambda_so**3)))
        xi_s = self._jso * delta * Js - 1
        k, finite = _worst(delta, Js, xi_s)
        d, j = delta[k], Js[k]
        if finite and d > 0 and j > 0 and xi_s[k] > 0:
            return True, ""
        what = (f"delta = {d:.4g}, J_s = {j:.4g} not finite" if not finite else f"delta = {d:.4g} <= 0" if d <= 0
                else f"J_s = {j:.4g} <= 0" if j <= 0 else
                f"c_s <= 0 (delta J_s = {d * j:.4g} <= 1/lambda_so^3 = {1 / self._jso[k]:.4g})")
        where, face = sample.describe(k, surface=True), sample.surface_region(k)
        region = next(m.region for m in p.membranes if face in m.region.split("|"))
        return False, (f"inadmissible membrane state in the step from t = {time:.6g} s: {what} "
                       f"{where}, of the membrane on {region!r}")

    def _has_membrane_faces(self):
        """Whether this process's part of the mesh has faces of a membrane (always, serially)."""
        if self._membrane_faces is None:
            mesh = self.problem.mesh
            self._membrane_faces = mesh.comm.size == 1 or bool(
                np.count_nonzero(mesh.Boundaries(self.problem.membrane_region).Mask()))
        return self._membrane_faces
