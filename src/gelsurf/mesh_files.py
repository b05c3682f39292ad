"""Meshes from files: Gmsh ``.msh`` (formats 2.2 and 4.1, ASCII or binary, read by the gmsh
module) and Netgen ``.vol`` / ``.vol.gz``, with the names they carry.

In a Gmsh file the physical groups name the mesh's parts: in 3-D the physical volumes are
the regions, the physical surfaces the boundaries and the physical curves the edges (for
edge supports and friction); in an axisymmetric mesh (2-D, in the r–z plane: x = r, y = z)
the physical surfaces are the regions and the physical curves the boundaries.  A file
without physical groups of the top dimension has one region, "default".  Elements of lower
dimension outside every physical group are left out (they name nothing).

The elements are tetrahedra (triangles in 2-D).  A second-order Gmsh mesh (``gmsh -order 2``)
is curved by its mid-edge nodes: the mesh is deformed by the P2 field that moves each straight
edge's midpoint to its node (``Mesh.SetDeformation``), so a curved face is of second order, its
volume and area errors falling as h^3 or faster.  Other meshes are straight-sided (first-order
files; higher orders are read by their corners): the gap to a curved face is ~h^2/(8 R) for
elements of size h on a face of radius R.  ``unit`` is the length unit of the file's coordinates:
m, mm or um.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import netgen.meshing
import numpy as np

from . import parallel
from .errors import MeshError

SUFFIXES = (".msh", ".vol", ".vol.gz")
UNITS = {"m": 1.0, "mm": 1e-3, "um": 1e-6}
SIMPLEX = {3: "tetrahedra", 2: "triangles", 1: "line segments"}  # the element of each dimension


def load_mesh(path, *, unit="m", axisymmetric=False):
    """The ``ngsolve.Mesh`` in file ``path`` (by its suffix: .msh Gmsh, .vol or .vol.gz
    Netgen), its coordinates in ``unit`` scaled to metres; ``axisymmetric``: a 2-D mesh of the
    r–z section.  Under MPI it is read on rank 0 and distributed (:func:`parallel.mesh`)."""
    path = Path(path)
    if unit not in UNITS:
        raise MeshError(f"mesh unit {unit!r} is not one of {', '.join(map(repr, UNITS))}")
    if not (path.suffix == ".msh" or path.suffix == ".vol" or path.name.endswith(".vol.gz")):
        raise MeshError(f"mesh file {path} has unknown suffix {path.suffix!r}; accepted: {', '.join(SUFFIXES)}")
    if not path.is_file():
        raise MeshError(f"mesh file {path} does not exist")
    read = _read_gmsh if path.suffix == ".msh" else _read_netgen
    bent = []  # on the root: the mid-edge nodes' offsets, or None

    def make():
        ngmesh, offsets = read(path, UNITS[unit], 2 if axisymmetric else 3)
        bent.append(offsets)
        return _checked(ngmesh, path, axisymmetric)

    mesh = parallel.mesh(make)
    offsets = parallel.on_root(lambda: bent[0])
    if offsets is not None:
        _curve(mesh, offsets)
    return mesh


def _curve(mesh, offsets):
    """Deform ``mesh`` by the P2 field that moves the midpoints of its edges by ``offsets``
    ({straight midpoint: offset}, in the mesh's coordinates as stored: every rank of a
    distributed mesh finds its own edges)."""
    import ngsolve as ng

    field = ng.GridFunction(ng.VectorH1(mesh, order=2))
    shape = ng.GridFunction(field.space.components[0])  # made on every rank: spaces and fields are collective
    values = field.vec.FV().NumPy()
    block = field.space.ndof // mesh.dim  # VectorH1's DOFs: one block per component
    bubble = None  # the value of an edge's P2 shape at its midpoint
    for edge in mesh.edges:
        ends = [np.array(mesh[v].point) for v in edge.vertices]
        offset = offsets.get(tuple(0.5 * (ends[0] + ends[1])))
        if offset is None:
            continue
        (dof,) = shape.space.GetDofNrs(edge)
        if bubble is None:
            shape.vec.FV().NumPy()[dof] = 1.0  # (item assignment on a distributed vector is collective)
            bubble = shape(mesh(*(0.5 * (ends[0] + ends[1]))))
        values[dof + block * np.arange(mesh.dim)] = np.asarray(offset) / bubble
    mesh.SetDeformation(field)


def _read_netgen(path, scale, dim):
    ngmesh = netgen.meshing.Mesh()
    try:
        ngmesh.Load(str(path))
    except Exception as err:  # netgen raises NgException for unreadable files
        raise MeshError(f"cannot read Netgen mesh {path}: {err}") from err
    if scale != 1.0:
        ngmesh.Scale(scale)
    return ngmesh, None


@contextlib.contextmanager
def _gmsh_session():
    """The gmsh module, initialised quietly (no configuration files, no terminal output, the
    process's SIGINT handler left alone: gelsurf's clean stop), and finalised afterwards."""
    try:
        import gmsh
    except ImportError as err:  # the gmsh wheel is a dependency; it can fail to load its library
        raise MeshError(f"reading a Gmsh mesh needs the gmsh module: {err}") from err
    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        yield gmsh
    finally:
        gmsh.finalize()


def _read_gmsh(path, scale, dim):
    with _gmsh_session() as gmsh:
        try:
            gmsh.open(str(path))
            tags, coordinates, _ = gmsh.model.mesh.getNodes()
        except Exception as err:  # gmsh raises Exception with its own message
            raise MeshError(f"cannot read Gmsh mesh {path}: {err}") from err
        if len(tags) == 0:
            raise MeshError(f"mesh file {path} contains no elements")
        number = np.zeros(int(tags.max()) + 1, dtype=np.int64)
        number[tags] = np.arange(len(tags))
        points = coordinates.reshape(-1, 3) * scale
        found = gmsh.model.getDimension()  # of the file's elements
        if dim == 2 and found == 3:
            raise MeshError(f"mesh file {path} is 3-D; an axisymmetric mesh is 2-D (the r–z section)")
        if found < dim:
            raise MeshError(f"mesh file {path} has no {SIMPLEX[dim]} ({'3-D' if dim == 3 else 'axisymmetric'} "
                            f"regions); its elements are {found}-D"
                            + (": for an r–z section set mesh.axisymmetric = true" if found == 2 else ""))
        parts = {d: _named_parts(gmsh, path, d, top=d == dim) for d in range(dim - 2 if dim == 3 else 1, dim + 1)}
        elements = {d: [(name, _corners(gmsh, path, d, entities, number)) for name, entities in named.items()]
                    for d, named in parts.items()}
        mid_nodes = _mid_edge_nodes(gmsh, dim, number)
    # the points are the corners of the top-dimensional elements (a second-order file's other nodes
    # would be vertices of no element), numbered anew
    used = np.unique(np.concatenate([corners.ravel() for _, corners in elements[dim]]))
    renumber = np.full(len(points), -1, dtype=np.int64)
    renumber[used] = np.arange(len(used))
    for named in elements.values():
        for k, (name, corners) in enumerate(named):
            if (renumber[corners] < 0).any():
                raise MeshError(f"Gmsh mesh {path}: elements of {name!r} are not on the {SIMPLEX[dim]}")
            named[k] = (name, renumber[corners])
    ends = [points[mid_nodes[:, k], :dim] for k in (1, 2)]  # the mid-edge nodes' offsets from the straight edges'
    midpoints, offsets = 0.5 * (ends[0] + ends[1]), points[mid_nodes[:, 0], :dim] - 0.5 * (ends[0] + ends[1])
    curved = np.linalg.norm(offsets, axis=1) > 1e-12 * np.ptp(points[used], axis=0).max()
    points = points[used]
    if dim == 2 and np.abs(points[:, 2]).max() > 0:
        raise MeshError(f"axisymmetric mesh {path} does not lie in the plane z = 0 (its x is r, its y is z)")
    points = np.ascontiguousarray(points[:, :dim])
    elements[dim] = [(name, _oriented(corners, points, path)) for name, corners in elements[dim]]
    ngmesh = netgen.meshing.Mesh(dim=dim)
    ngmesh.AddPoints(points)
    for d, named in sorted(elements.items(), reverse=True):
        for name, corners in named:
            if len(corners):
                ngmesh.AddElements(dim=d, index=ngmesh.AddRegion(name, dim=d), data=corners, base=0)
    bent = {tuple(m): o for m, o in zip(midpoints[curved], offsets[curved])}
    return ngmesh, bent or None


def _mid_edge_nodes(gmsh, dim, number):
    """Rows (node, end a, end b), in ``number`` 's numbering, of the nodes of the ``dim``-dimensional
    elements that sit at the midpoints of their edges (second-order elements; none otherwise)."""
    rows = []
    for kind, _, nodes in zip(*gmsh.model.mesh.getElements(dim)):
        _, _, _, count, local, corners = gmsh.model.mesh.getElementProperties(kind)
        local = np.asarray(local).reshape(count, dim)
        pairs = [(k, a, b) for k in range(corners, count) for a in range(corners) for b in range(a + 1, corners)
                 if np.allclose(local[k], 0.5 * (local[a] + local[b]))]
        nodes = number[np.asarray(nodes, dtype=np.int64).reshape(-1, count)]
        rows += [nodes[:, list(pair)] for pair in pairs]
    return np.concatenate(rows) if rows else np.zeros((0, 3), dtype=np.int64)


def _named_parts(gmsh, path, d, top=False):
    """{physical name: entity tags of dimension ``d``}; at the ``top`` dimension without physical
    groups one part "default" of every entity, and with them an entity in none is refused (its
    elements would be left out of the body).  An entity in two physical groups is refused."""
    named, owner = {}, {}
    for _, group in gmsh.model.getPhysicalGroups(d):
        name = gmsh.model.getPhysicalName(d, group) or f"phys{group}"
        if any(c.isspace() for c in name) or "|" in name:
            raise MeshError(f"Gmsh mesh {path}: physical name {name!r} must be without spaces and '|'")
        for entity in gmsh.model.getEntitiesForPhysicalGroup(d, group):
            if entity in owner and owner[entity] != name:
                raise MeshError(f"Gmsh mesh {path}: the same {d}-D elements are in the physical groups "
                                f"{owner[entity]!r} and {name!r}; give each element one group (conditions "
                                f"can name several: 'a|b')")
            owner[entity] = name
            named.setdefault(name, []).append(int(entity))
    if top:
        entities = [int(tag) for _, tag in gmsh.model.getEntities(d)]
        if not named:
            return {"default": entities}
        if unnamed := [tag for tag in entities if tag not in owner]:
            raise MeshError(f"Gmsh mesh {path}: the {SIMPLEX[d]} of entity {unnamed[0]} are in no physical group; "
                            f"name every region (in Gmsh: Physical {'Volume' if d == 3 else 'Surface'})")
    return named


def _corners(gmsh, path, d, entities, number):
    """The corner node numbers (rows) of the elements of dimension ``d`` on ``entities``."""
    rows = []
    for entity in entities:
        for kind, _, nodes in zip(*gmsh.model.mesh.getElements(d, entity)):
            name, _, _, count, _, corners = gmsh.model.mesh.getElementProperties(kind)
            if corners != d + 1:
                raise MeshError(f"Gmsh mesh {path}: {name} elements are not taken; gelsurf takes {SIMPLEX[d]} "
                                f"(in Gmsh, mesh without recombination)")
            rows.append(number[np.asarray(nodes, dtype=np.int64).reshape(-1, count)[:, :corners]])
    return np.ascontiguousarray(np.concatenate(rows) if rows else np.zeros((0, d + 1), dtype=np.int64))


def _oriented(corners, points, path):
    """The top-dimensional elements' ``corners`` in Netgen's orientation (tetrahedra of negative,
    triangles of positive signed volume).  Gmsh writes its own tetrahedra positive (Netgen's
    export writes them negative); a file whose tetrahedra are not all of one orientation has
    inverted ones, and is refused, as is one with a degenerate element.  Triangles may come in
    either orientation (that of their Gmsh surface)."""
    dim = points.shape[1]
    edges = points[corners[:, 1:]] - points[corners[:, :1]]
    size = np.linalg.det(edges) / np.max(np.linalg.norm(edges, axis=2), axis=1) ** dim
    positive = size > 0
    odd = np.flatnonzero(np.abs(size) <= 1e-12)
    if dim == 3 and not odd.size:
        odd = np.flatnonzero(positive != (np.count_nonzero(positive) >= len(size) / 2))
    if odd.size:
        where = ", ".join(f"{c:.4g}" for c in points[corners[odd[0]]].mean(axis=0))
        raise MeshError(f"mesh file {path} has {odd.size} inverted or degenerate {SIMPLEX[dim]} of {len(size)} "
                        f"(the first at ({where}) m)")
    flip = positive if dim == 3 else ~positive
    corners[flip] = corners[flip][:, [0, 2, 1] + list(range(3, dim + 1))]
    return corners


def _checked(ngmesh, path, axisymmetric):
    """``ngmesh``, refused if it has no elements or not the dimension asked for, or if an
    axisymmetric section reaches r < 0."""
    dim = 2 if axisymmetric else 3
    if len(ngmesh.Elements3D() if ngmesh.dim == 3 else ngmesh.Elements2D()) == 0:
        raise MeshError(f"mesh file {path} contains no elements")
    if ngmesh.dim != dim:
        raise MeshError(f"mesh file {path} is {ngmesh.dim}-D; " + ("an axisymmetric mesh is 2-D (the r–z section)"
                                                                   if axisymmetric else "a 3-D mesh is needed (or "
                                                                   "set mesh.axisymmetric = true for an r–z section)"))
    r = ngmesh.Coordinates()[:, 0]
    if axisymmetric and r.min() < -1e-12 * np.ptp(r):
        raise MeshError(f"axisymmetric mesh {path} reaches r = x < 0 (min {r.min():.4g} m): "
                        "the section lies at r >= 0")
    return ngmesh
