"""Meshes with named boundaries for the gel solver (SI units: metres).

Every builder returns an ``ngsolve.Mesh``; its boundary names are listed in the
builder's docstring.  Curved geometry is curved with ``mesh.Curve(order)`` so
that quadratic elements see the true boundary.  Meshes read from files:
:mod:`gelsurf.mesh_files`.

A builder refuses with one MeshError, naming its dimensions, a body it cannot mesh: one whose
OpenCASCADE shape or Netgen mesh fails, or one that would need more than ``LARGEST_MESH``
elements by a lower estimate (the volume over maxh^3, a refined face's area over its size
squared; Netgen makes about five times as many, and a mesh that large would take it hours).

Within :func:`reusing`, a builder returns the mesh it made before for the same arguments: a
design's evaluations (:mod:`gelsurf.design`) mesh once per process, and every new problem is
built on that mesh (a problem does not change its mesh).
"""

from __future__ import annotations

import contextlib
import functools
import math

import ngsolve
import numpy as np
from netgen.meshing import NgException
from netgen.occ import Box, Cylinder, Glue, OCCGeometry, Pnt, WorkPlane, X, Y, Z
from ngsolve.meshes import MakeStructured3DMesh

from . import parallel
from .errors import MeshError

LARGEST_MESH = 1e6  # elements, by the lower estimate of the module's docstring
BOX_FACES = ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")
BEAM_FACES = ("posterior", "anterior", "side_front", "side_back", "bottom", "top")

# NGSolve's structured-mesh boundary names, verified by face centroids in the tests.
_STRUCTURED_NAMES = {"back": "xmin", "front": "xmax", "left": "ymin", "right": "ymax",
                     "bottom": "zmin", "top": "zmax"}


_kept: dict | None = None  # the meshes of :func:`reusing`, by builder and arguments, while it is active


@contextlib.contextmanager
def reusing(meshes: dict):
    """Within: each builder looks its arguments up in ``meshes`` (a dict the caller keeps from
    one use to the next) and returns the mesh found there, else makes it and puts it there."""
    global _kept
    outer, _kept = _kept, meshes
    try:
        yield meshes
    finally:
        _kept = outer


def _key(value):
    """``value`` (a number, a string, a sequence or array of them) as a dict key, exactly."""
    if isinstance(value, (list, tuple, np.ndarray)):
        return tuple(_key(v) for v in value)
    return value


def _reusable(builder):
    """``builder``, returning the mesh kept for its arguments within :func:`reusing`."""
    @functools.wraps(builder)
    def build(*args, **kwargs):
        if _kept is None:
            return builder(*args, **kwargs)
        key = (builder.__name__, _key(args), tuple(sorted((k, _key(v)) for k, v in kwargs.items())))
        if key not in _kept:
            _kept[key] = builder(*args, **kwargs)
        return _kept[key]

    return build


def _require_positive(**values):
    for name, value in values.items():
        if not value > 0:
            raise MeshError(f"{name} must be positive, got {value!r}")
        if not math.isfinite(value):
            raise MeshError(f"{name} must be finite, got {value!r}")


def _body(shape, maxh, **lengths):
    """How a message names the body ``shape`` of ``lengths`` meshed with elements up to ``maxh``."""
    return f"the {shape} of {', '.join(f'{k} {v:.4g} m' for k, v in lengths.items())} (elements up to {maxh:.4g} m)"


def _require_size(body, elements):
    """MeshError unless ``elements`` (a lower estimate of the count the mesh of ``body`` needs) is
    at most LARGEST_MESH."""
    if not elements <= LARGEST_MESH:
        count = f"{elements:.2g} elements or more" if math.isfinite(elements) else "more than 1e+308 elements"
        raise MeshError(f"cannot mesh {body}: it would need {count}, over the limit of {LARGEST_MESH:.0e}: "
                        f"make the body smaller or its elements larger")


@contextlib.contextmanager
def _failures(body):
    """An OpenCASCADE or Netgen error (building, meshing or curving ``body``) as one MeshError."""
    try:
        yield
    except (RuntimeError, NgException) as err:
        reason = (str(err).strip().splitlines() or [type(err).__name__])[0].strip().rstrip(":")
        raise MeshError(f"cannot mesh {body}: {reason or type(err).__name__}") from err


def _require_count(**values):
    for name, value in values.items():
        if not (isinstance(value, int) and value >= 1):
            raise MeshError(f"{name} must be an integer >= 1, got {value!r}")


def _name_faces(shape, names):
    """Name the faces at min x, max x, min y, max y, min z, max z of ``shape``."""
    faces = shape.faces
    for face, name in zip((faces.Min(X), faces.Max(X), faces.Min(Y), faces.Max(Y),
                           faces.Min(Z), faces.Max(Z)), names):
        face.name = name


def _occ_mesh(shape, body, *, maxh, dim=3, **options):
    """The mesh of ``shape`` (``body``: its name in a message); under MPI made on rank 0 and
    distributed (:func:`parallel.mesh`).  A failure, or no elements, is a MeshError."""
    with _failures(body):
        geometry = OCCGeometry(shape, dim=dim)

    def make():
        with _failures(body):
            ngmesh = geometry.GenerateMesh(maxh=maxh, **options)
        if len(ngmesh.Elements3D() if dim == 3 else ngmesh.Elements2D()) == 0:
            raise MeshError(f"cannot mesh {body}: Netgen made no elements")
        return ngmesh

    return parallel.mesh(make, geometry)


@_reusable
def box(lx, ly, lz, *, maxh, origin=(0.0, 0.0, 0.0)):
    """Box ``origin + [0,lx]x[0,ly]x[0,lz]``; faces xmin, xmax, ymin, ymax, zmin, zmax."""
    _require_positive(lx=lx, ly=ly, lz=lz, maxh=maxh)
    body = _body("box", maxh, lx=lx, ly=ly, lz=lz)
    _require_size(body, lx * ly * lz / maxh**3)
    x0, y0, z0 = origin
    with _failures(body):
        shape = Box(Pnt(x0, y0, z0), Pnt(x0 + lx, y0 + ly, z0 + lz))
        _name_faces(shape, BOX_FACES)
    return _occ_mesh(shape, body, maxh=maxh)


@_reusable
def structured_box(lx, ly, lz, nx, ny, nz):
    """Structured mesh of ``[0,lx]x[0,ly]x[0,lz]``: nx*ny*nz hexahedral cells, each split into
    6 tetrahedra (6000 tets, 1331 vertices for 10x10x10); faces xmin, xmax, ymin, ymax, zmin, zmax."""
    _require_positive(lx=lx, ly=ly, lz=lz)
    _require_count(nx=nx, ny=ny, nz=nz)
    _require_size(f"the structured box of {nx} x {ny} x {nz} cells", 6 * nx * ny * nz)
    mesh = MakeStructured3DMesh(hexes=False, nx=nx, ny=ny, nz=nz,
                                mapping=lambda x, y, z: (lx * x, ly * y, lz * z))
    ngmesh = mesh.ngmesh
    for i in range(len(_STRUCTURED_NAMES)):
        ngmesh.SetBCName(i, _STRUCTURED_NAMES[ngmesh.GetBCName(i)])
    return ngsolve.Mesh(ngmesh)


def _surface_size(surface_maxh, maxh, grading):
    """Netgen options for a finer size ``surface_maxh`` on the outer faces (None: uniform)."""
    if surface_maxh is None:
        return {}
    _require_positive(surface_maxh=surface_maxh, grading=grading)
    if surface_maxh > maxh:
        raise MeshError(f"surface_maxh ({surface_maxh!r}) must not exceed maxh ({maxh!r})")
    return {"grading": grading}


@_reusable
def disk_eighth(radius, thickness, *, maxh, curve_order=2, surface_maxh=None, grading=0.3):
    """One eighth (by symmetry) of a disk of full ``thickness``: ``x, y >= 0``, ``0 <= z <= thickness/2``,
    ``x^2 + y^2 <= radius^2``; boundaries xsym (x=0), ysym (y=0), zsym (z=0), top (z=thickness/2),
    rim (curved, curved to ``curve_order``).  ``surface_maxh`` meshes top and rim finer, the size
    growing inwards at Netgen's ``grading`` rate."""
    _require_positive(radius=radius, thickness=thickness, maxh=maxh)
    _require_count(curve_order=curve_order)
    options = _surface_size(surface_maxh, maxh, grading)
    half = thickness / 2
    body = _body("disk eighth", maxh, radius=radius, thickness=thickness)
    fine = (math.pi / 4 * radius**2 + math.pi / 2 * radius * half) / surface_maxh**2 if surface_maxh else 0
    _require_size(body, max(math.pi / 4 * radius**2 * half / maxh**3, fine))
    with _failures(body):
        shape = Cylinder(Pnt(0, 0, 0), Z, r=radius, h=half) * Box(Pnt(0, 0, 0), Pnt(radius, radius, half))
        shape.faces.name = "rim"  # the one face not renamed below
        shape.faces.Min(X).name = "xsym"
        shape.faces.Min(Y).name = "ysym"
        shape.faces.Min(Z).name = "zsym"
        shape.faces.Max(Z).name = "top"
        if surface_maxh is not None:
            for face in shape.faces:
                if face.name in ("top", "rim"):
                    face.maxh = surface_maxh
    mesh = _occ_mesh(shape, body, maxh=maxh, **options)
    with _failures(body):
        mesh.Curve(curve_order)
    return mesh


@_reusable
def disk_section(radius, thickness, *, maxh, curve_order=2, surface_maxh=None, grading=0.3):
    """2-D axisymmetric half-section ``[0,radius] x [0,thickness/2]`` of a disk (mesh x = r, y = z);
    boundaries axis (r=0), rim (r=radius), zsym (z=0), top (z=thickness/2).  The edges are straight;
    ``curve_order``, ``surface_maxh`` (for top and rim) and ``grading`` as in :func:`disk_eighth`."""
    _require_positive(radius=radius, thickness=thickness, maxh=maxh)
    _require_count(curve_order=curve_order)
    options = _surface_size(surface_maxh, maxh, grading)
    half = thickness / 2
    body = _body("disk section", maxh, radius=radius, thickness=thickness)
    _require_size(body, max(radius * half / maxh**2, (radius + half) / surface_maxh if surface_maxh else 0))
    with _failures(body):
        face = WorkPlane().Rectangle(radius, half).Face()
        face.edges.Min(X).name = "axis"
        face.edges.Max(X).name = "rim"
        face.edges.Min(Y).name = "zsym"
        face.edges.Max(Y).name = "top"
        if surface_maxh is not None:
            face.edges.Max(X).maxh = face.edges.Max(Y).maxh = surface_maxh
    mesh = _occ_mesh(face, body, maxh=maxh, dim=2, **options)
    with _failures(body):
        mesh.Curve(curve_order)
    return mesh


def _name_contact_edges(shape, length):
    """Name the bottom edges across the beam: contact_posterior (x = 0, z = 0) and
    contact_anterior (x = length, z = 0), where a beam touches a substrate."""
    for edge in shape.edges:
        c = edge.center
        if abs(c.z) <= 1e-9 * length:
            if abs(c.x) <= 1e-9 * length:
                edge.name = "contact_posterior"
            elif abs(c.x - length) <= 1e-9 * length:
                edge.name = "contact_anterior"


@_reusable
def beam(length, width, height, *, maxh):
    """Box ``[0,length]x[0,width]x[0,height]`` (region 'body'); faces posterior (x=0),
    anterior (x=length), side_front (y=0), side_back (y=width), bottom (z=0), top
    (z=height); edges contact_posterior and contact_anterior (see :func:`_name_contact_edges`)."""
    _require_positive(length=length, width=width, height=height, maxh=maxh)
    body = _body("beam", maxh, length=length, width=width, height=height)
    _require_size(body, length * width * height / maxh**3)
    with _failures(body):
        shape = Box(Pnt(0, 0, 0), Pnt(length, width, height))
        _name_faces(shape, BEAM_FACES)
        shape.mat("body")
        _name_contact_edges(shape, length)
    return _occ_mesh(shape, body, maxh=maxh)


@_reusable
def beam_bilayer(length, width, height, coating, *, maxh):
    """:func:`beam` split at ``z = coating`` into the regions 'coating' (below) and 'body', meshed
    conformingly; the outer faces and edges are named as in :func:`beam`, the layer interface
    'interface'."""
    _require_positive(length=length, width=width, height=height, coating=coating, maxh=maxh)
    if not coating < height:
        raise MeshError(f"coating ({coating!r}) must be thinner than the beam height ({height!r})")
    body = _body("two-layer beam", maxh, length=length, width=width, height=height, coating=coating)
    _require_size(body, length * width * height / maxh**3)
    with _failures(body):
        lower = Box(Pnt(0, 0, 0), Pnt(length, width, coating))
        upper = Box(Pnt(0, 0, coating), Pnt(length, width, height))
        _name_faces(lower, BEAM_FACES[:5] + ("interface",))
        _name_faces(upper, BEAM_FACES[:4] + ("interface", "top"))
        lower.mat("coating")
        upper.mat("body")
        shape = Glue([lower, upper])
        _name_contact_edges(shape, length)
    return _occ_mesh(shape, body, maxh=maxh)


@_reusable
def bar(length, side, *, maxh, refine_end=None, grading=0.3):
    """Box ``[0,length]x[0,side]x[0,side]``; faces xmin, xmax, ymin, ymax, zmin, zmax.
    ``refine_end=h`` meshes the xmax face with size ``h``; the size grows away from it at the rate
    set by Netgen's ``grading`` (0 < grading <= 1, smaller means a gentler growth)."""
    _require_positive(length=length, side=side, maxh=maxh, grading=grading)
    if refine_end is not None:
        _require_positive(refine_end=refine_end)
    body = _body("bar", maxh, length=length, side=side)
    _require_size(body, max(length * side**2 / maxh**3, side**2 / refine_end**2 if refine_end else 0))
    with _failures(body):
        shape = Box(Pnt(0, 0, 0), Pnt(length, side, side))
        _name_faces(shape, BOX_FACES)
        if refine_end is not None:
            shape.faces.Max(X).maxh = refine_end
    return _occ_mesh(shape, body, maxh=maxh, grading=grading)


def graded_nodes(length, sizes, *, growth, maxh):
    """Nodes ``0 = x_0 < ... < x_n = length`` whose spacing is about ``h`` at each anchor
    ``(x, h)`` of ``sizes`` (a node), grows away from it by at most the factor ``growth`` per
    element (at an anchor, where two intervals of four or more elements meet, by up to 5/4)
    and stays at most ``maxh``: the nodes equidistribute the element density 1/size(x)
    of the size field ``min(maxh, h + ln(growth) |x - x_anchor|)`` between the anchors (an
    interval that holds only a few elements may change size faster at its ends)."""
    _require_positive(length=length, maxh=maxh)
    if not growth > 1:
        raise MeshError(f"growth must be larger than 1, got {growth!r}")
    for x, h in sizes:
        _require_positive(size=h)
        if not 0 <= x <= length:
            raise MeshError(f"the size anchor at {x!r} lies outside [0, {length!r}]")

    def size(x):
        return np.min([np.full_like(x, maxh)] + [h + math.log(growth) * np.abs(x - xa) for xa, h in sizes], axis=0)

    cuts = sorted({0.0, float(length), *(float(x) for x, _ in sizes)})
    nodes = [0.0]
    for x0, x1 in zip(cuts, cuts[1:]):
        x = np.linspace(x0, x1, 4001)
        density = 1 / size(x)
        elements = np.concatenate([[0.0], np.cumsum(np.diff(x) * (density[1:] + density[:-1]) / 2)])
        if not elements[-1] <= LARGEST_MESH:
            raise MeshError(f"cannot place nodes on a length of {length:.4g} m with elements down to "
                            f"{min(h for _, h in sizes) if sizes else maxh:.4g} m: it would need more than "
                            f"{LARGEST_MESH:.0e} of them")
        n = math.ceil(elements[-1] - 1e-9)
        nodes.extend(np.interp(np.arange(1, n + 1) * elements[-1] / n, elements, x))
        nodes[-1] = x1
    return np.array(nodes)


@_reusable
def graded_layer_section(radius, thickness, disc_radius, *, r_nodes, z_nodes):
    """2-D axisymmetric section ``[0,radius] x [0,thickness]`` of a layer (mesh x = r, y = z)
    whose top carries a supply disc of radius ``disc_radius`` on the axis, as a tensor grid of
    triangles on the nodes ``r_nodes`` x ``z_nodes`` (from :func:`graded_nodes`; ``disc_radius``
    one of ``r_nodes``): elements as thin as one likes under the top surface and as narrow as
    one likes at the disc's edge, which Netgen's isotropic meshes cannot give.  Boundaries axis
    (r=0), rim (r=radius), bottom (z=0), supply (z=thickness, r < disc_radius) and top
    (z=thickness, r > disc_radius)."""
    r, z = np.asarray(r_nodes, float), np.asarray(z_nodes, float)
    for name, nodes, end in (("r_nodes", r, radius), ("z_nodes", z, thickness)):
        if not (nodes[0] == 0 and nodes[-1] == end and np.all(np.diff(nodes) > 0)):
            raise MeshError(f"{name} must rise from 0 to {end!r}")
    edge = np.flatnonzero(np.isclose(r, disc_radius, rtol=0, atol=1e-12 * radius))
    if len(edge) != 1 or not 0 < edge[0] < len(r) - 1:
        raise MeshError(f"disc_radius ({disc_radius!r}) must be an inner node of r_nodes")
    _require_size(f"the layer section of radius {radius:.4g} m, thickness {thickness:.4g} m on {len(r)} x {len(z)} "
                  f"nodes", 2 * (len(r) - 1) * (len(z) - 1))

    def make():
        from netgen.meshing import Element1D, Element2D, Mesh, MeshPoint
        from netgen.meshing import Pnt as MeshPnt

        ngmesh = Mesh(dim=2)
        nr = len(r)
        ids = [ngmesh.Add(MeshPoint(MeshPnt(ri, zj, 0))) for zj in z for ri in r]

        def at(i, j):
            return ids[j * nr + i]

        gel = ngmesh.AddRegion("gel", dim=2)
        for j in range(len(z) - 1):
            for i in range(nr - 1):
                ngmesh.Add(Element2D(gel, [at(i, j), at(i + 1, j), at(i + 1, j + 1)]))
                ngmesh.Add(Element2D(gel, [at(i, j), at(i + 1, j + 1), at(i, j + 1)]))
        top = len(z) - 1
        sides = {"bottom": [(at(i, 0), at(i + 1, 0)) for i in range(nr - 1)],
                 "rim": [(at(nr - 1, j), at(nr - 1, j + 1)) for j in range(top)],
                 "top": [(at(i + 1, top), at(i, top)) for i in range(edge[0], nr - 1)],
                 "supply": [(at(i + 1, top), at(i, top)) for i in range(edge[0])],
                 "axis": [(at(0, j + 1), at(0, j)) for j in range(top)]}
        for name, segments in sides.items():
            index = ngmesh.AddRegion(name, dim=1)
            for segment in segments:
                ngmesh.Add(Element1D(list(segment), index=index))
        return ngmesh

    return parallel.mesh(make)


@_reusable
def graded_layer_quarter(side, thickness, disc_radius, *, r_nodes, z_nodes, arc_elements):
    """Quarter ``[0,side]^2 x [0,thickness]`` of a layer whose top carries a supply disc of
    radius ``disc_radius`` centred on the corner x = y = 0, as prisms; boundaries xsym (x=0),
    ysym (y=0), xmax, ymax, bottom (z=0), top (z=thickness outside the disc) and supply (the
    quarter disc).  The top is a polar grid of triangles on the radii ``r_nodes`` (rising from 0 to ``side``; the
    disc's rim ``disc_radius`` one of them) and ``arc_elements`` (even) sectors, whose outer
    rings bend over from circles to the square's sides; it is extruded on the heights ``z_nodes``.
    Elements are thin under the top and narrow at the rim, as in :func:`graded_layer_section`.
    The rings inside the bend are stretched by the factor that gives the polygon of the rim the
    disc's area, so the supply is exact."""
    r, z = np.asarray(r_nodes, float), np.asarray(z_nodes, float)
    for name, nodes, end in (("r_nodes", r, side), ("z_nodes", z, thickness)):
        if not (nodes[0] == 0 and nodes[-1] == end and np.all(np.diff(nodes) > 0)):
            raise MeshError(f"{name} must rise from 0 to {end!r}")
    rim = np.flatnonzero(np.isclose(r, disc_radius, rtol=0, atol=1e-12 * side))
    if len(rim) != 1 or not 0 < rim[0] < len(r) - 1:
        raise MeshError(f"disc_radius ({disc_radius!r}) must be an inner node of r_nodes")
    if not (isinstance(arc_elements, int) and arc_elements >= 2 and arc_elements % 2 == 0):
        raise MeshError(f"arc_elements must be an even integer >= 2, got {arc_elements!r}")
    _require_size(f"the layer quarter of side {side:.4g} m, thickness {thickness:.4g} m on {len(r)} radii, "
                  f"{arc_elements} sectors and {len(z)} heights", arc_elements * (2 * len(r) - 3) * (len(z) - 1))
    n = arc_elements
    half_angle = math.pi / (4 * n)  # half a sector's angle
    area_factor = math.sqrt(half_angle / math.sin(half_angle) / math.cos(half_angle))
    bend = (disc_radius + side) / 2  # the rings beyond turn from circles to the square
    theta = np.linspace(0.0, math.pi / 2, n + 1)
    to_square = side / np.maximum(np.cos(theta), np.sin(theta))  # the square's side at angle theta
    blend = np.clip((r - bend) / (side - bend), 0.0, 1.0)[:, None]
    radius = r[:, None] * ((1 - blend) * area_factor + blend * to_square[None, :] / side)
    plane = np.vstack([[0.0, 0.0], np.column_stack([(radius * np.cos(theta)).ravel(),
                                                    (radius * np.sin(theta)).ravel()])[n + 1:]])

    def ring(k, m):  # in-plane node of ring k (>= 1) and angle m
        return 1 + (k - 1) * (n + 1) + m

    triangles = [(0, ring(1, m), ring(1, m + 1)) for m in range(n)]
    triangles += [t for k in range(1, len(r) - 1) for m in range(n)
                  for t in ((ring(k, m), ring(k + 1, m), ring(k + 1, m + 1)),
                            (ring(k, m), ring(k + 1, m + 1), ring(k, m + 1)))]
    disc_triangles = n * (2 * rim[0] - 1)  # the first rings' triangles: the ones inside the rim
    # lateral quads (outward: counter-clockwise seen from outside) as in-plane segments
    sides = {"ysym": [(0, ring(1, 0))] + [(ring(k, 0), ring(k + 1, 0)) for k in range(1, len(r) - 1)],
             "xsym": [(ring(k + 1, n), ring(k, n)) for k in range(1, len(r) - 1)] + [(ring(1, n), 0)],
             "xmax": [(ring(len(r) - 1, m), ring(len(r) - 1, m + 1)) for m in range(n // 2)],
             "ymax": [(ring(len(r) - 1, m), ring(len(r) - 1, m + 1)) for m in range(n // 2, n)]}

    def make():
        from netgen.meshing import Element2D, Element3D, FaceDescriptor, Mesh, MeshPoint
        from netgen.meshing import Pnt as MeshPnt

        ngmesh = Mesh(dim=3)
        layer = len(plane)
        ids = [ngmesh.Add(MeshPoint(MeshPnt(x, y, zj))) for zj in z for x, y in plane]

        def at(p, j):
            return ids[j * layer + p]

        ngmesh.SetMaterial(1, "gel")
        for j in range(len(z) - 1):
            for a, b, c in triangles:
                ngmesh.Add(Element3D(1, [at(a, j), at(b, j), at(c, j), at(a, j + 1), at(b, j + 1), at(c, j + 1)]))
        top = len(z) - 1
        faces = {"bottom": [[at(c, 0), at(b, 0), at(a, 0)] for a, b, c in triangles],
                 "supply": [[at(p, top) for p in t] for t in triangles[:disc_triangles]],
                 "top": [[at(p, top) for p in t] for t in triangles[disc_triangles:]]}
        for name, segments in sides.items():
            faces[name] = [[at(p, j), at(q, j), at(q, j + 1), at(p, j + 1)] for p, q in segments for j in range(top)]
        for index, (name, elements) in enumerate(faces.items(), start=1):
            ngmesh.Add(FaceDescriptor(surfnr=index, domin=1, domout=0, bc=index))
            ngmesh.SetBCName(index - 1, name)
            for vertices in elements:
                ngmesh.Add(Element2D(index, vertices))
        return ngmesh

    return parallel.mesh(make)


# --- checks ------------------------------------------------------------------------------


def _split_names(names):
    if isinstance(names, str):
        names = [names]
    return [part.strip() for name in names for part in name.split("|")]


def require_boundaries(mesh, names):
    """MeshError unless every boundary in ``names`` (a name, a union "xmax|ymax", or a list of them)
    exists in the mesh."""
    existing = set(mesh.GetBoundaries())
    missing = [name for name in _split_names(names) if name not in existing]
    if missing:
        raise MeshError(f"the mesh has no boundary named {', '.join(map(repr, missing))} "
                        f"(its boundaries: {', '.join(sorted(existing))})")


def require_nonempty(mesh, region_name):
    """MeshError unless the boundary ``region_name`` (or union "a|b") exists and has an element."""
    require_boundaries(mesh, region_name)
    union = "|".join(_split_names(region_name))
    if next(iter(mesh.Boundaries(union).Elements()), None) is None:
        raise MeshError(f"boundary {region_name!r} of the mesh has no surface elements")
