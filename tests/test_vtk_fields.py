"""The VTK files of :class:`gelsurf.scenarios.fields.FieldWriter`: NGSolve's second-order VTK
output (``VTKOutput(subdivision=0, order=2)``) on every element type, its fields evaluated at
all points at once."""

import re

import netgen.meshing as nm
import ngsolve as ng
import numpy as np
import pytest
from netgen.csg import Pnt
from netgen.geom2d import unit_square
from ngsolve.meshes import MakeStructured2DMesh, MakeStructured3DMesh

from gelsurf.scenarios.fields import FieldWriter

TYPES = {"Float64": "<f8", "Int32": "<i4", "UInt8": "u1"}
GEOMETRY = ("Points", "connectivity", "offsets", "types")


def vtu(path):
    """(XML header, {array name: values}) of a .vtu file with appended raw data."""
    data = path.read_bytes()
    start = data.index(b'<AppendedData encoding="raw">\n_') + len(b'<AppendedData encoding="raw">\n_')
    header, appended = data[:start].decode(), data[start:]
    arrays = {}
    for kind, name, components, offset in re.findall(
            r'<DataArray type="(\w+)" Name="(\w+)"(?: NumberOfComponents="(\d+)")? format="appended" offset="(\d+)"',
            header):
        offset = int(offset)
        size = int.from_bytes(appended[offset:offset + 4], "little")
        values = np.frombuffer(appended[offset + 4:offset + 4 + size], dtype=TYPES[kind])
        arrays[name] = values.reshape(-1, int(components)) if components else values
    return header, arrays


class Problem:
    """What FieldWriter reads of a problem: the same fields on the body and on a membrane covering
    the whole boundary."""

    def __init__(self, mesh, fields):
        self.mesh, self.membranes, self._fields = mesh, [None], fields

    def fields(self):
        return self._fields

    def surface_fields(self):
        return self._fields


MESHES = {
    "triangles": lambda: ng.Mesh(unit_square.GenerateMesh(maxh=0.3)),
    "quadrilaterals": lambda: MakeStructured2DMesh(quads=True, nx=3, ny=2),
    "tetrahedra": lambda: MakeStructured3DMesh(hexes=False, nx=2, ny=2, nz=1),
    "hexahedra": lambda: MakeStructured3DMesh(hexes=True, nx=2, ny=1, nz=2),
    "prisms": lambda: MakeStructured3DMesh(hexes=False, prism=True, nx=2, ny=2, nz=1),
}


@pytest.mark.parametrize("kind", MESHES)
def test_files_are_ngsolve_second_order_output(kind, tmp_path):
    """Headers, points, cells and .pvd series as NGSolve writes them, byte for byte; the fields
    (a P2 displacement, F = I + grad u, and log J e^x) the same to round-off (1e-14 of each field's
    largest value), at two times of the series."""
    mesh = MESHES[kind]()
    u = ng.GridFunction(ng.VectorH1(mesh, order=2))
    F = ng.Id(mesh.dim) + ng.Grad(u)
    fields = {"displacement": u, "F": F, "g": ng.log(ng.Det(F)) * ng.exp(ng.x)}
    writer = FieldWriter(Problem(mesh, fields), tmp_path / "ours")
    reference = {vb: ng.VTKOutput(mesh, coefs=list(fields.values()), names=list(fields), subdivision=0, order=2,
                                  filename=str(tmp_path / name)) for vb, name in ((ng.VOL, "ngsolve"),
                                                                                  (ng.BND, "ngsolve_surface"))}
    z = ng.z if mesh.dim == 3 else 0
    for t, k in ((0.0, 1.0), (2.5, 3.0)):
        u.Set(ng.CF(tuple(0.02 * ng.sin(3 * ng.x + k * ng.y + z) for _ in range(mesh.dim))))
        writer.write(t)
        for vb, out in reference.items():
            out.Do(time=t, vb=vb)
    for suffix in ("", "_step00001", "_surface", "_surface_step00001"):
        header, ours = vtu(tmp_path / f"ours{suffix}.vtu")
        expected_header, expected = vtu(tmp_path / f"ngsolve{suffix}.vtu")
        assert header == expected_header
        for name in GEOMETRY:
            assert np.array_equal(ours[name], expected[name]), (suffix, name)
        for name in fields:
            assert np.abs(ours[name] - expected[name]).max() <= 1e-14 * np.abs(expected[name]).max(), (suffix, name)
    for suffix in ("", "_surface"):
        expected = (tmp_path / f"ngsolve{suffix}.pvd").read_text().replace("ngsolve", "ours")
        assert (tmp_path / f"ours{suffix}.pvd").read_text() == expected


def test_a_pyramid_is_a_linear_cell_of_its_corners(tmp_path):
    """A pyramid is written as VTK's linear pyramid (type 14): its five corners, in VTK's order, with
    the fields' values there (NGSolve maps the apex to 1e-10 of itself)."""
    ngmesh = nm.Mesh(dim=3)
    corners = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0.5, 0.5, 1)]
    points = [ngmesh.Add(nm.MeshPoint(Pnt(*p))) for p in corners]
    ngmesh.SetMaterial(1, "pyramid")
    ngmesh.Add(nm.Element3D(1, points))
    face = ngmesh.Add(nm.FaceDescriptor(bc=1, domin=1, surfnr=1))
    ngmesh.Add(nm.Element2D(face, [points[0], points[3], points[2], points[1]]))
    mesh = ng.Mesh(ngmesh)
    FieldWriter(Problem(mesh, {"f": ng.CF((ng.x + 2 * ng.z, ng.y * ng.z))}), tmp_path / "pyramid").write(0.0)
    _, arrays = vtu(tmp_path / "pyramid.vtu")
    xyz = arrays["Points"]
    assert np.allclose(xyz, corners, rtol=0, atol=1e-9)
    assert list(arrays["connectivity"]) == [0, 1, 2, 3, 4] and list(arrays["types"]) == [14]
    assert np.allclose(arrays["f"], np.stack([xyz[:, 0] + 2 * xyz[:, 2], xyz[:, 1] * xyz[:, 2]], axis=1),
                       rtol=0, atol=1e-15)
