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

A file that cannot make a body is one MeshError naming it: unreadable or truncated, a node with a
NaN or infinite coordinate (named by its number in the file and its coordinates), no elements of the
top dimension, an empty physical group, a boundary element that is no side of the body's elements, an
inverted, degenerate or folded element.  A Netgen file's mesh part is checked as Netgen reads it (a
truncated section or a point number out of range would make Netgen read zeros or crash) and read
without the geometry that may follow it.
"""

from __future__ import annotations

import contextlib
import gzip
import itertools
import math
import tempfile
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


LARGEST_COORDINATE = 1e30  # in the file's unit: no gel is that large, and squares of it still fit a float


def _finite(path, numbers, points):
    """MeshError naming the first node (its number in the file and its coordinates) of ``points``
    (rows of coordinates, the nodes numbered ``numbers``) that has a NaN or infinite coordinate, or
    one beyond :data:`LARGEST_COORDINATE`."""
    for bad, what in ((~np.isfinite(points).all(axis=1), "a non-finite coordinate"),
                      (np.abs(np.nan_to_num(points)).max(axis=1) > LARGEST_COORDINATE,
                       f"a coordinate beyond ±{LARGEST_COORDINATE:g}")):
        bad = np.flatnonzero(bad)
        if bad.size:
            where = ", ".join(f"{c:.6g}" for c in points[bad[0]])
            more = f"; {bad.size} nodes have one" if bad.size > 1 else ""
            raise MeshError(f"mesh file {path}: node {numbers[bad[0]]} has {what} ({where}){more}")


# Netgen's .vol reader (Mesh::Load) trusts its file: a truncated section, a point number out of range
# or a word that is not a number makes it read zeros or crash.  _VolFile reads the sections it reads,
# as it does (whitespace-separated words, names by lines), and refuses what it would misread.  A row's
# fields: i an integer, p a point number (1 to the count of points), f a number, n the count of the
# nodes after it (0 meaning 3) and then P that many point numbers, I that many integers, F twice that
# many numbers.
_VOL_ROWS = {"facedescriptors": "iiiii", "surfaceelements": "iiiinP", "surfaceelementsgi": "iiiinPI",
             "surfaceelementsuv": "iiiinPF", "volumeelements": "inP", "edgesegments": "iipp",
             "edgesegmentsgi": "iippii", "edgesegmentsgi2": "iippiiiiifif", "edgesegmentsgi3": "ppiiffi",
             "points": "fff", "pointelements": "pi", "identifications": "ppi", "identificationtypes": "i",
             "singular_points": "pf", "singular_edge_left": "if", "singular_edge_right": "if",
             "singular_face_inside": "if", "singular_face_outside": "if", "face_colours": "ifff",
             "face_transparencies": "if"}
_VOL_NAMES = ("materials", "bcnames", "cd2names", "cd3names")


class _VolFile:
    """The mesh part of a Netgen .vol file, checked as Netgen's reader reads it; ``points``: the
    rows of its points section (numbered from 1; NaN and inf are left to :func:`_finite`), ``mesh``:
    the file's text up to its ``endmesh`` (None if it has curved elements, which are not read here)."""

    def __init__(self, path, text):
        self.path, self.lines, self.line, self.words = path, text.splitlines(), 0, []
        self.points, used, faces = np.zeros((0, 3)), [], 0  # used: (point number, section, row)
        while (word := self.word(None)) not in (None, "endmesh", "curvedelements"):  # (a binary archive)
            if word in ("dimension", "geomtype"):
                self.number("i", f"its {word}")
            elif word in _VOL_NAMES:
                for row in range(1, self.count(word) + 1):
                    self.name_line(word, row)
            elif word == "identificationnames":
                for row in range(1, self.count(word) + 1):
                    self.word(f"row {row} of its {word}")
            elif word == "edgedescriptors":
                for row in range(1, self.count(word) + 1):
                    for kind in "iiiffi":
                        self.number(kind, f"row {row} of its {word}")
                    self.words = []  # the rest of the line: a name, or domains and a name
            elif word in _VOL_ROWS:
                count = self.count(word)
                if word in ("face_colours", "face_transparencies") and count != faces:
                    continue  # Netgen reads their rows only if there is one per face descriptor
                rows = [self.row(word, k) for k in range(1, count + 1)]
                faces += count if word == "facedescriptors" else 0
                if word == "points":
                    self.points = np.array([values for values, _ in rows], dtype=float).reshape(-1, 3)
                used += [(p, word, k) for k, (_, numbers) in enumerate(rows, 1) for p in numbers]
        for p, section, row in used:
            if not 1 <= p <= len(self.points):
                raise self.error(f"row {row} of its {section} names point {p}, and it has {len(self.points)} points")
        self.mesh = None if word == "curvedelements" else "\n".join(self.lines[:self.line]) + "\n"

    def error(self, what):
        return MeshError(f"cannot read Netgen mesh {self.path}: {what}")

    def word(self, where):
        """The next word (None at the end of the file, or a MeshError naming ``where`` there)."""
        while not self.words:
            if self.line == len(self.lines):
                if where is None:
                    return None
                raise self.error(f"the file ends in {where}")
            self.words, self.line = self.lines[self.line].split()[::-1], self.line + 1
        word = self.words.pop()
        if len(word) >= 100:  # Netgen reads its keywords into 100 characters
            raise self.error(f"line {self.line} holds a word of {len(word)} characters")
        return word

    def number(self, kind, where, points=False):
        """The next word as a number of the field ``kind`` (``points``: NaN and inf are let through)."""
        word = self.word(where)
        try:
            value = int(word) if kind in "ipnPI" and word.lstrip("+-").isdigit() else float(word)
        except ValueError:
            value = None
        if value is None or (kind in "ipnPI" and not isinstance(value, int)) or not (points or math.isfinite(value)):
            need = "an integer" if kind in "ipnPI" else "a finite number"
            raise self.error(f"line {self.line}: {word[:40]!r} in {where} is not {need}")
        return value

    def count(self, section):
        count = self.number("i", f"the count of its {section}")
        if count < 0:
            raise self.error(f"line {self.line}: its {section} has the count {count}")
        return count

    def row(self, section, k):
        """The values of row ``k`` of ``section`` and the point numbers among them."""
        values, points, nodes = [], [], 0
        for kind in _VOL_ROWS[section]:
            for _ in range(1 if kind in "ipfn" else nodes * (2 if kind == "F" else 1)):
                value = self.number(kind, f"row {k} of its {section}", points=section == "points")
                if kind == "n":
                    nodes = value or 3
                    if not 1 <= nodes <= 20:
                        raise self.error(f"line {self.line}: row {k} of its {section} has {value} nodes")
                values.append(value)
                if kind in "pP":
                    points.append(value)
        return values, points

    def name_line(self, section, row):
        """Row ``row`` of a names section: the next line that starts with an integer (Netgen skips others)."""
        rest, self.words = self.words[::-1], []
        while not (rest and rest[0].lstrip("+-")[:1].isdigit()):
            if self.line == len(self.lines):
                raise self.error(f"the file ends in row {row} of its {section}")
            rest, self.line = self.lines[self.line].split(), self.line + 1


def _netgen_file(path):
    """The checked :class:`_VolFile` of the Netgen mesh file ``path`` (.vol or .vol.gz)."""
    try:
        with (gzip.open if path.name.endswith(".gz") else open)(path, "rt", errors="replace") as file:
            text = file.read()
    except (OSError, EOFError) as err:  # gzip.BadGzipFile is an OSError
        raise MeshError(f"cannot read Netgen mesh {path}: {err}") from err
    return _VolFile(path, text)


def _read_netgen(path, scale, dim):
    """The mesh of a Netgen file, its mesh part checked first (:class:`_VolFile`) and read alone:
    the geometry a .vol file may carry after it (Netgen's OCC shape) is not used, and a broken one
    would crash the reader."""
    checked = _netgen_file(path)
    _finite(path, np.arange(1, len(checked.points) + 1), checked.points)
    ngmesh = netgen.meshing.Mesh()
    with tempfile.TemporaryDirectory() as folder:
        mesh_part = Path(folder) / "mesh.vol"
        if checked.mesh is not None:
            mesh_part.write_text(checked.mesh)
        try:
            ngmesh.Load(str(path if checked.mesh is None else mesh_part))
        except Exception as err:  # netgen raises NgException for unreadable files
            raise MeshError(f"cannot read Netgen mesh {path}: {err}") from err
    if ngmesh.dim in (2, 3):  # (another dimension is refused by _checked)
        elements = (ngmesh.Elements3D() if ngmesh.dim == 3 else ngmesh.Elements2D()).NumPy()
        simplices = elements[elements["type"] == (20 if ngmesh.dim == 3 else 10)]  # Netgen's TET, TRIG
        if len(simplices):  # (prisms and other elements are Netgen's own)
            _require_shapes(simplices["nodes"][:, :ngmesh.dim + 1] - 1, ngmesh.Coordinates()[:, :ngmesh.dim], path,
                            one_orientation=True)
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
        _finite(path, tags, coordinates.reshape(-1, 3))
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
    if not any(len(corners) for _, corners in elements[dim]):
        raise MeshError(f"mesh file {path} has no {SIMPLEX[dim]}")
    for d, named in elements.items():
        for name, corners in named:
            if not len(corners):
                raise MeshError(f"Gmsh mesh {path}: the physical group {name!r} has no {SIMPLEX[d]}")
            if d < dim:
                _require_sides(path, name, corners, elements[dim], tags)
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


def _sides(corners, k):
    """The sorted ``k``-node sides (faces, edges) of the elements ``corners``, one row each."""
    combos = list(itertools.combinations(range(corners.shape[1]), k))
    return np.sort(corners[:, combos].reshape(-1, k), axis=1)


def _require_sides(path, name, corners, top, tags):
    """MeshError unless every element ``corners`` of the group ``name`` is a side (a face or an edge)
    of the top-dimensional elements ``top`` ([(name, corners)]): one with a repeated node, or
    across them, bounds nothing.  ``tags``: the file's node numbers.  (Skipped for meshes of more
    than 2e6 nodes, whose sides do not fit the int64 keys.)"""
    k = corners.shape[1]
    n = int(max(c.max() for _, c in top if len(c))) + 1
    if n ** k >= 2**63:
        return
    weights = n ** np.arange(k - 1, -1, -1, dtype=np.int64)
    known = np.unique(np.concatenate([_sides(c, k) for _, c in top]) @ weights)
    rows = np.sort(corners, axis=1)
    stray = np.flatnonzero(~np.isin(rows @ weights, known))
    if stray.size:
        top_name = SIMPLEX[top[0][1].shape[1] - 1]
        raise MeshError(f"Gmsh mesh {path}: {stray.size} of the {len(rows)} {SIMPLEX[k - 1]} of {name!r} are no "
                        f"{'faces' if k == 3 else 'edges'} of its {top_name} (the first on the nodes "
                        f"{', '.join(str(tags[c]) for c in corners[stray[0]])})")


def _require_shapes(corners, points, path, *, one_orientation):
    """Whether each simplex ``corners`` (rows of point numbers from 0) has a positive signed volume;
    MeshError if one is degenerate or, with ``one_orientation``, if they are not all of one
    orientation (the fewer are inverted)."""
    dim = points.shape[1]
    edges = points[corners[:, 1:]] - points[corners[:, :1]]
    size = np.linalg.det(edges) / np.max(np.linalg.norm(edges, axis=2), axis=1) ** dim
    positive = size > 0
    odd = np.flatnonzero(~(np.abs(size) > 1e-12))
    if one_orientation and not odd.size:
        odd = np.flatnonzero(positive != (np.count_nonzero(positive) >= len(size) / 2))
    if odd.size:
        where = ", ".join(f"{c:.4g}" for c in points[corners[odd[0]]].mean(axis=0))
        raise MeshError(f"mesh file {path} has {odd.size} inverted or degenerate {SIMPLEX[dim]} of {len(size)} "
                        f"(the first at ({where}) m)")
    return positive


def _oriented(corners, points, path):
    """The top-dimensional elements' ``corners`` in Netgen's orientation (tetrahedra of negative,
    triangles of positive signed volume).  Gmsh writes its own tetrahedra positive (Netgen's
    export writes them negative); a file whose tetrahedra are not all of one orientation has
    inverted ones, and is refused, as is one with a degenerate element.  Triangles may come in
    either orientation (that of their Gmsh surface)."""
    dim = points.shape[1]
    positive = _require_shapes(corners, points, path, one_orientation=dim == 3)
    flip = positive if dim == 3 else ~positive
    corners[flip] = corners[flip][:, [0, 2, 1] + list(range(3, dim + 1))]
    if dim == 2:  # once all counter-clockwise, a triangle folded over its neighbour runs their edge alike
        keys = corners[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2) @ np.array([len(points), 1], dtype=np.int64)
        unique, first, count = np.unique(keys, return_index=True, return_counts=True)
        if (count > 1).any():
            folded = corners[first[count > 1][0] // 3]
            where = ", ".join(f"{c:.4g}" for c in points[folded].mean(axis=0))
            raise MeshError(f"mesh file {path} has overlapping (folded) triangles: {int(np.sum(count > 1))} "
                            f"edges are run alike by two of them (the first triangle at ({where}) m)")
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
