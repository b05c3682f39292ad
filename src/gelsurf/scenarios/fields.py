"""VTK output of a problem's fields (ParaView), one file per written time: the body's
fields on the volume mesh and, with membranes, their fields on the boundary mesh.

The files are NGSolve's ``VTKOutput(subdivision=0, order=2)`` files (``.vtu``, XML with
appended raw data, and a ``.pvd`` series; under MPI one ``_procK`` piece per worker): one
second-order cell per element, with the fields at its vertices, edge midpoints and (for
quadrilaterals and hexahedra) face and cell centres; a pyramid is a linear cell of its corners.
They are written here with every field evaluated at all points at once through its compiled
form: NGSolve's writer evaluates each field point by point, an order of magnitude slower.  The
values agree with NGSolve's to round-off.
"""

from __future__ import annotations

from pathlib import Path

import ngsolve as ng
import numpy as np

from ..output import atomic_write


def _lattice(et):
    """(nodes, VTK cell type, cell): an element type's second-order lattice nodes (i, j, k) in
    NGSolve's order (a pyramid's corners), the cell type and its nodes in VTK's order."""
    r = range(3)
    nodes, vtk, cell = {
        ng.ET.SEGM: ([(i, 0, 0) for i in r], 21, ["000", "200", "100"]),
        ng.ET.TRIG: ([(i, j, 0) for i in r for j in r if i + j <= 2], 22, ["000", "200", "020", "100", "110", "010"]),
        ng.ET.QUAD: ([(i, j, 0) for i in r for j in r], 28,
                     ["000", "020", "220", "200", "010", "120", "210", "100", "110"]),
        ng.ET.TET: ([(i, j, k) for i in r for j in r for k in r if i + j + k <= 2], 24,
                    ["000", "002", "020", "200", "001", "011", "010", "100", "101", "110"]),
        ng.ET.PRISM: ([(i, j, k) for k in r for i in r for j in r if i + j <= 2], 32,
                      ["000", "200", "020", "002", "202", "022", "100", "110", "010", "102", "112", "012",
                       "001", "201", "021", "101", "111", "011"]),
        ng.ET.HEX: ([(i, j, k) for i in r for j in r for k in r], 25,
                    ["000", "002", "022", "020", "200", "202", "222", "220", "001", "012", "021", "010",
                     "201", "212", "221", "210", "100", "102", "122", "120"]),
        ng.ET.PYRAMID: ([(0, 0, 0), (0, 2, 0), (2, 2, 0), (2, 0, 0), (0, 0, 2)], 14,
                        ["000", "020", "220", "200", "002"]),
    }[et]
    index = {node: n for n, node in enumerate(nodes)}
    return nodes, vtk, [index[tuple(int(c) for c in node)] for node in cell]


def _reference_point(et, node):
    """The reference coordinates of lattice ``node`` of ``et`` (NGSolve's axes for each type)."""
    i, j, k = (c / 2 for c in node)
    return {ng.ET.SEGM: (i, 0, 0), ng.ET.TRIG: (j, i, 0), ng.ET.QUAD: (j, i, 0), ng.ET.TET: (i, j, k),
            ng.ET.PRISM: (j, i, k), ng.ET.HEX: (k, j, i), ng.ET.PYRAMID: (j, i, k)}[et]


def _array(data, dtype):
    """An appended data array: its byte count (UInt32), then its bytes."""
    raw = np.ascontiguousarray(data, dtype=dtype).tobytes()
    return len(raw).to_bytes(4, "little") + raw


class _Series:
    """The files ``<base>[_procK][_stepNNNNN].vtu`` of ``fields`` on the elements of ``vb``, and
    ``<base>.pvd`` (on rank 0)."""

    def __init__(self, mesh, fields, base, vb):
        self.base, self.comm, self.times = Path(base), mesh.comm, []
        self.names, self.fields = list(fields), [ng.CF(cf).Compile() for cf in fields.values()]
        if self.comm.size > 1 and self.comm.rank == 0:  # rank 0 holds no elements: it writes the .pvd
            return
        types = [el.type for el in mesh.Elements(vb)]
        lattices = {et: _lattice(et) for et in set(types)}
        rules = {et: ng.IntegrationRule([_reference_point(et, node) for node in nodes], [0.0] * len(nodes))
                 for et, (nodes, _, _) in lattices.items()}
        self.points = mesh.MapToAllElements(rules, vb)
        xyz = np.zeros((len(self.points), 3))  # (x, y, 0) in 2-D
        xyz[:, :mesh.dim] = np.asarray(ng.CF((ng.x, ng.y, ng.z)[:mesh.dim])(self.points)).reshape(-1, mesh.dim)
        first = np.cumsum([0] + [len(lattices[et][0]) for et in types])[:-1]
        connectivity = np.concatenate([start + np.array(lattices[et][2]) for et, start in zip(types, first)]
                                      or [np.zeros(0, int)])  # a worker may hold no elements of ``vb``
        offsets = np.cumsum([len(lattices[et][2]) for et in types])
        geometry = [_array(xyz, "<f8"), _array(connectivity, "<i4"), _array(offsets, "<i4"),
                    _array([lattices[et][1] for et in types], "u1")]
        sizes = [len(a) for a in geometry] + [4 + 8 * len(xyz) * cf.dim for cf in self.fields]
        at = np.cumsum([0] + sizes)
        arrays = "".join(f'<DataArray type="Float64" Name="{name}" NumberOfComponents="{cf.dim}" format="appended" '
                         f'offset="{at[4 + n]}">\n\n</DataArray>\n' for n, (name, cf) in enumerate(zip(self.names,
                                                                                                      self.fields)))
        self.head = (
            '<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian">\n'
            f'<UnstructuredGrid>\n<Piece NumberOfPoints="{len(xyz)}" NumberOfCells="{len(types)}">\n<Points>\n'
            '<DataArray type="Float64" Name="Points" NumberOfComponents="3" format="appended" offset="0">\n\n'
            '</DataArray>\n</Points>\n<Cells>\n'
            f'<DataArray type="Int32" Name="connectivity" format="appended" offset="{at[1]}">\n</DataArray>\n'
            f'<DataArray type="Int32" Name="offsets" format="appended" offset="{at[2]}">\n</DataArray>\n'
            f'<DataArray type="UInt8" Name="types" format="appended" offset="{at[3]}">\n\n</DataArray>\n</Cells>\n'
            f'<PointData>\n{arrays}</PointData>\n</Piece>\n</UnstructuredGrid>\n<AppendedData encoding="raw">\n_'
        ).encode() + b"".join(geometry)

    def _name(self, part, k):
        return f"{self.base.name}{f'_proc{part}' if self.comm.size > 1 else ''}{f'_step{k:05d}' if k else ''}.vtu"

    def write(self, t):
        """The fields now, at time ``t`` of the series (each file atomically, without fsync)."""
        k, size = len(self.times), self.comm.size
        self.times.append(t)
        if size == 1 or self.comm.rank > 0:
            data = b"".join(_array(cf(self.points), "<f8") for cf in self.fields)
            atomic_write(self.base.with_name(self._name(self.comm.rank, k)),
                         lambda fh: fh.write(self.head + data + b"\n</AppendedData>\n</VTKFile>\n"), binary=True,
                         durable=False)
        if self.comm.rank == 0:
            part = (lambda p: f' part="{p}"') if size > 1 else (lambda p: "")
            datasets = "".join(f'<DataSet timestep="{time:g}"{part(p)} file="{self._name(p, n)}"/>\n'
                               for p in (range(1, size) if size > 1 else [0]) for n, time in enumerate(self.times))
            pvd = ('<?xml version="1.0"?>\n<VTKFile type ="Collection" version="1.0" byte_order="LittleEndian">\n'
                   f"<Collection>\n{datasets}</Collection>\n</VTKFile>")
            atomic_write(self.base.with_name(f"{self.base.name}.pvd"), lambda fh: fh.write(pvd), durable=False)


class FieldWriter:
    """Writes ``problem.fields()`` to ``<base>_<k>.vtu`` and ``problem.surface_fields()`` to
    ``<base>_surface_<k>.vtu`` (with .pvd series); ``extra`` adds named fields of the body."""

    def __init__(self, problem, base, extra=None):
        self._series = [_Series(problem.mesh, {**problem.fields(), **(extra or {})}, base, ng.VOL)]
        if problem.membranes:
            self._series.append(_Series(problem.mesh, problem.surface_fields(), f"{base}_surface", ng.BND))

    def write(self, t):
        for series in self._series:
            series.write(t)
