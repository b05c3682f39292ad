"""Meshes from files (mesh_files.py): Gmsh 2.2 and 4.1, ASCII and binary, made here by the gmsh
module; Netgen .vol; names, units, the axisymmetric section, and every refusal."""

import math

import gmsh
import ngsolve as ng
import numpy as np
import pytest

from gelsurf import geometry
from gelsurf.body import BodyMaterial
from gelsurf.boundary import Bath, Symmetry
from gelsurf.errors import MeshError
from gelsurf.history import Exponential
from gelsurf.mesh_files import load_mesh
from gelsurf.problem import GelProblem

FORMATS = [(2.2, False), (2.2, True), (4.1, False), (4.1, True)]


def gmsh_file(path, build, *, dim=3, h=0.5, version=4.1, binary=False, order=1):
    """Mesh the model that ``build(gmsh)`` makes (it names the physical groups) and write it."""
    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        build(gmsh)
        gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)  # else the OCC points' sizes set a floor
        gmsh.option.setNumber("Mesh.MeshSizeMax", h)
        gmsh.model.mesh.generate(dim)
        if order > 1:
            gmsh.model.mesh.setOrder(order)
        gmsh.option.setNumber("Mesh.MshFileVersion", version)
        gmsh.option.setNumber("Mesh.Binary", int(binary))
        gmsh.write(str(path))
    finally:
        gmsh.finalize()
    return path


def sphere_octant(gmsh, radius=1.0, axes=False):
    """The octant of a ball: region gel, the three symmetry planes and the curved surface (and with
    ``axes`` its straight edges, xaxis, yaxis and zaxis)."""
    ball = gmsh.model.occ.addSphere(0, 0, 0, radius)
    box = gmsh.model.occ.addBox(0, 0, 0, 2 * radius, 2 * radius, 2 * radius)
    volume, _ = gmsh.model.occ.intersect([(3, ball)], [(3, box)])
    gmsh.model.occ.synchronize()
    names = {}
    for d, face in gmsh.model.getBoundary(volume, oriented=False):
        c = gmsh.model.occ.getCenterOfMass(d, face)
        axis = [k for k in range(3) if abs(c[k]) < 1e-9 * radius]
        names.setdefault("xyz"[axis[0]] + "sym" if axis else "surface", []).append(face)
    for name, faces in names.items():
        gmsh.model.addPhysicalGroup(2, faces, name=name)
    gmsh.model.addPhysicalGroup(3, [volume[0][1]], name="gel")
    on_axes = {}
    for _, curve in gmsh.model.getEntities(1) if axes else ():
        c = gmsh.model.occ.getCenterOfMass(1, curve)
        if sum(abs(x) < 1e-9 * radius for x in c) == 2:  # on an axis (the z axis also has the pole's seam)
            on_axes.setdefault("xyz"[int(np.argmax(np.abs(c)))] + "axis", []).append(curve)
    for name, curves in on_axes.items():
        gmsh.model.addPhysicalGroup(1, curves, name=name)


def section(gmsh):
    """A 2 x 1 rectangle in the r-z plane: region gel, boundaries axis, rim, bottom, top."""
    rectangle = gmsh.model.occ.addRectangle(0, 0, 0, 2.0, 1.0)
    gmsh.model.occ.synchronize()
    for d, curve in gmsh.model.getBoundary([(2, rectangle)], oriented=False):
        x, y, _ = gmsh.model.occ.getCenterOfMass(d, curve)
        name = "axis" if abs(x) < 1e-9 else "rim" if abs(x - 2) < 1e-9 else "bottom" if abs(y) < 1e-9 else "top"
        gmsh.model.addPhysicalGroup(1, [curve], name=name)
    gmsh.model.addPhysicalGroup(2, [rectangle], name="gel")


def cube_with_edge(gmsh):
    """The unit cube: region gel, boundary walls (two faces), edge edge1 (one curve)."""
    box = gmsh.model.occ.addBox(0, 0, 0, 1, 1, 1)
    gmsh.model.occ.synchronize()
    gmsh.model.addPhysicalGroup(3, [box], name="gel")
    gmsh.model.addPhysicalGroup(2, [1, 2], name="walls")
    gmsh.model.addPhysicalGroup(1, [1], name="edge1")


def measure(mesh, vb=ng.VOL, name=None):
    region = {ng.VOL: mesh.Materials, ng.BND: mesh.Boundaries, ng.BBND: mesh.BBoundaries}[vb]
    return ng.Integrate(1, mesh, vb, definedon=region(name) if name else None)


def points(mesh):
    return np.array([v.point for v in mesh.vertices])


def canonical(mesh):
    """The vertices sorted by their coordinates, and the elements (region, sorted vertex numbers in
    that order) sorted: equal for equal meshes whatever the files' numbering."""
    xyz = points(mesh)
    order = np.lexsort(np.round(xyz, 12).T[::-1])
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return xyz[order], {vb: sorted((el.mat, tuple(sorted(int(rank[v.nr]) for v in el.vertices)))
                                   for el in mesh.Elements(vb)) for vb in (ng.VOL, ng.BND)}


def elements(mesh, vb=ng.VOL):
    return sorted((el.mat, tuple(sorted(v.nr for v in el.vertices))) for el in mesh.Elements(vb))


@pytest.fixture(scope="module")
def octants(tmp_path_factory):
    folder = tmp_path_factory.mktemp("octant")
    return {(v, b): load_mesh(gmsh_file(folder / f"octant-{v}-{b}.msh", sphere_octant, version=v, binary=b))
            for v, b in FORMATS}


def test_every_gmsh_format_gives_the_same_named_mesh(octants):
    first = octants[FORMATS[0]]
    assert first.GetMaterials() == ("gel",)
    assert sorted(set(first.GetBoundaries())) == ["surface", "xsym", "ysym", "zsym"]
    xyz, cells = canonical(first)
    for key, mesh in octants.items():  # the formats number the nodes differently
        other_xyz, other_cells = canonical(mesh)
        # ASCII holds 16 digits: the coordinates agree to the last bit or so
        np.testing.assert_allclose(other_xyz, xyz, rtol=0, atol=4e-16, err_msg=str(key))
        assert other_cells == cells, key


def test_the_same_mesh_in_ascii_and_binary_gives_the_same_swelling(octants):
    results = []
    for key in ((4.1, False), (4.1, True)):
        p = GelProblem(octants[key], BodyMaterial(G=1e5, lambda_o=1.5, D=1e-9, omega=1e-4, chi=0.3),
                       [Symmetry("xsym", "x"), Symmetry("ysym", "y"), Symmetry("zsym", "z"),
                        Bath("surface", Exponential(-64.6, -55.0, 400.0))])  # from its reference bath, -64.6
        volume = p.volume()
        for _ in range(3):
            p.advance(200.0)
        assert p.volume() > 1.001 * volume  # it swells
        results.append(p.state.vec.FV().NumPy().copy())
    np.testing.assert_allclose(results[1], results[0], rtol=0, atol=1e-12 * np.abs(results[0]).max())


def test_octant_volume_and_area_converge_at_second_order(tmp_path):
    """Straight-sided elements: the curved face is off by ~h^2, so halving h quarters the errors."""
    errors, sizes = [], []
    for h in (0.2, 0.1):
        mesh = load_mesh(gmsh_file(tmp_path / f"octant-{h}.msh", sphere_octant, h=h))
        errors.append((math.pi / 6 - measure(mesh), math.pi / 2 - measure(mesh, ng.BND, "surface")))
        sizes.append(mesh.ne ** (-1 / 3))  # the mean element size, up to a constant
    (v1, a1), (v2, a2) = errors
    assert 0 < v2 < v1 and 0 < a2 < a1  # inscribed: always less than the ball's
    for coarse, fine in ((v1, v2), (a1, a2)):
        assert 1.7 < math.log(coarse / fine) / math.log(sizes[0] / sizes[1]) < 2.3
    assert measure(mesh, ng.BND, "xsym") == pytest.approx(math.pi / 4, rel=3 * a2)


def quarter_disk(gmsh):
    """The quarter of the unit disk in the r-z plane: region gel, boundary "arc" (and the axes unnamed)."""
    disk = gmsh.model.occ.addDisk(0, 0, 0, 1, 1)
    box = gmsh.model.occ.addRectangle(0, 0, 0, 2, 2)
    (quarter, *_), _ = gmsh.model.occ.intersect([(2, disk)], [(2, box)])
    gmsh.model.occ.synchronize()
    gmsh.model.addPhysicalGroup(2, [quarter[1]], name="gel")
    arcs = [c for _, c in gmsh.model.getBoundary([quarter], oriented=False)
            if min(abs(x) for x in gmsh.model.occ.getCenterOfMass(1, c)[:2]) > 1e-9]
    gmsh.model.addPhysicalGroup(1, arcs, name="arc")


def test_second_order_elements_curve_the_mesh(tmp_path):
    """A second-order file's mid-edge nodes curve its faces: the same vertices and elements as the
    first-order file, and the octant's volume and area errors fall at order 3 or more (2 straight-sided),
    50x smaller already on the coarse mesh; a second-order r-z section likewise."""
    errors, sizes = [], []
    for h in (0.5, 0.25):
        linear = load_mesh(gmsh_file(tmp_path / f"p1-{h}.msh", sphere_octant, h=h))
        curved = load_mesh(gmsh_file(tmp_path / f"p2-{h}.msh", sphere_octant, h=h, order=2))
        assert canonical(curved)[1] == canonical(linear)[1]
        np.testing.assert_array_equal(canonical(curved)[0], canonical(linear)[0])
        straight = (math.pi / 6 - measure(linear), math.pi / 2 - measure(linear, ng.BND, "surface"))
        errors.append((abs(math.pi / 6 - measure(curved)), abs(math.pi / 2 - measure(curved, ng.BND, "surface"))))
        assert all(e < s / 50 for e, s in zip(errors[-1], straight))
        sizes.append(curved.ne ** (-1 / 3))
    for coarse, fine in zip(*errors):
        assert math.log(coarse / fine) / math.log(sizes[0] / sizes[1]) > 3
    sections = [load_mesh(gmsh_file(tmp_path / f"q{order}.msh", quarter_disk, dim=2, h=0.3, order=order),
                          axisymmetric=True) for order in (1, 2)]
    straight, curved = (abs(math.pi / 4 - measure(mesh)) for mesh in sections)
    assert curved < straight / 50
    assert measure(sections[1], ng.BND, "arc") == pytest.approx(math.pi / 2, rel=straight / 50)


def test_unit_scales_the_coordinates(tmp_path):
    path = gmsh_file(tmp_path / "octant.msh", sphere_octant)
    metres, millimetres = load_mesh(path), load_mesh(path, unit="mm")
    np.testing.assert_allclose(points(millimetres), 1e-3 * points(metres), rtol=1e-15)
    assert measure(millimetres) == pytest.approx(1e-9 * measure(metres), rel=1e-14)
    assert measure(load_mesh(path, unit="um")) == pytest.approx(1e-18 * measure(metres), rel=1e-14)


def test_axisymmetric_section_has_its_names_and_area(tmp_path):
    mesh = load_mesh(gmsh_file(tmp_path / "section.msh", section, dim=2, h=0.3), axisymmetric=True)
    assert mesh.dim == 2 and mesh.GetMaterials() == ("gel",)
    assert sorted(set(mesh.GetBoundaries())) == ["axis", "bottom", "rim", "top"]
    assert measure(mesh) == pytest.approx(2.0, rel=1e-14)
    assert measure(mesh, ng.BND, "rim") == pytest.approx(1.0, rel=1e-14)
    assert ng.Integrate(ng.x, mesh) == pytest.approx(2.0, rel=1e-14)  # int r dA: r is x


def test_physical_curves_become_edges_and_unnamed_faces_are_left_out(tmp_path):
    mesh = load_mesh(gmsh_file(tmp_path / "cube.msh", cube_with_edge))
    assert measure(mesh) == pytest.approx(1.0, rel=1e-13)
    assert set(mesh.GetBoundaries()) == {"walls"} and measure(mesh, ng.BND, "walls") == pytest.approx(2.0, rel=1e-13)
    assert set(mesh.GetBBoundaries()) == {"edge1"} and measure(mesh, ng.BBND, "edge1") == pytest.approx(1.0, rel=1e-13)


ONE_TET = """$MeshFormat
2.2 0 8
$EndMeshFormat
$PhysicalNames
3
2 1 "bath"
2 2 "wall"
3 10 "gel"
$EndPhysicalNames
$Nodes
4
1 0 0 0
2 1 0 0
3 0 1 0
4 0 0 1
$EndNodes
$Elements
5
1 2 2 1 1 1 3 2
2 2 2 2 2 1 2 4
3 2 2 2 3 1 4 3
4 2 2 2 4 2 3 4
5 4 2 10 1 {tet}
$EndElements
"""


def test_hand_written_gmsh_2_file_names_regions_and_boundaries(tmp_path):
    path = tmp_path / "tet.msh"
    path.write_text(ONE_TET.format(tet="1 2 3 4"))
    mesh = load_mesh(path)
    assert mesh.GetMaterials() == ("gel",) and set(mesh.GetBoundaries()) == {"bath", "wall"}
    assert measure(mesh) == pytest.approx(1 / 6, rel=1e-14)
    assert measure(mesh, ng.BND, "bath") == pytest.approx(0.5, rel=1e-14)
    assert measure(mesh, ng.BND, "wall") == pytest.approx(1.0 + math.sqrt(3) / 2, rel=1e-14)


def test_netgen_meshes_read_and_round_trip_through_gmsh(tmp_path):
    mesh = geometry.box(1e-3, 2e-3, 1e-3, maxh=5e-4)
    native = tmp_path / "box.vol.gz"
    mesh.ngmesh.Save(str(native))
    back = load_mesh(native)
    assert back.ne == mesh.ne and sorted(back.GetBoundaries()) == sorted(geometry.BOX_FACES)
    assert measure(back) == pytest.approx(2e-9, rel=1e-12)
    assert measure(load_mesh(native, unit="mm")) == pytest.approx(2e-18, rel=1e-12)
    exported = tmp_path / "box.msh"
    mesh.ngmesh.Export(str(exported), "Gmsh2 Format")  # six decimals, groups without names
    again = load_mesh(exported, unit="mm")
    assert (again.ne, again.nv) == (mesh.ne, mesh.nv)
    assert measure(again) == pytest.approx(2e-18, rel=1e-5)
    assert sorted(again.GetBoundaries()) == sorted(f"phys{k}" for k in range(1, 7))


# --- refusals: one MeshError naming the file and what is wrong ---------------------------------------


def test_missing_unknown_and_unreadable_files(tmp_path):
    for name in ("absent.msh", "absent.vol.gz"):
        with pytest.raises(MeshError, match=rf"{name.replace('.', '[.]')} does not exist"):
            load_mesh(tmp_path / name)
    with pytest.raises(MeshError, match=r"'\.stl'.*\.msh, \.vol, \.vol\.gz"):
        load_mesh(tmp_path / "part.stl")
    for name, text, why in (("broken.msh", "not a mesh\n", "cannot read Gmsh mesh"),
                            ("empty.msh", "", "contains no elements"),
                            ("empty.vol", "garbage\n", "contains no elements")):
        (tmp_path / name).write_text(text)
        with pytest.raises(MeshError, match=rf"{name.replace('.', '[.]')}.*{why}|{why}.*{name.replace('.', '[.]')}"):
            load_mesh(tmp_path / name)


def test_unknown_unit_is_refused(tmp_path):
    with pytest.raises(MeshError, match="mesh unit 'cm' is not one of 'm', 'mm', 'um'"):
        load_mesh(tmp_path / "any.msh", unit="cm")


def test_inverted_or_flat_tetrahedra_are_refused(tmp_path):
    """Among three tetrahedra one of opposite orientation is inverted; one with four points in a
    plane is degenerate.  All of one orientation is a mesh (Netgen's export writes them so)."""
    def mesh(*tets):
        return ONE_TET.replace("4\n1 0 0 0", "5\n1 0 0 0").replace("4 0 0 1\n", "4 0 0 1\n5 1 1 1\n").replace(
            "$Elements\n5\n", f"$Elements\n{4 + len(tets)}\n").replace(
            "5 4 2 10 1 {tet}\n", "".join(f"{5 + k} 4 2 10 1 {t}\n" for k, t in enumerate(tets)))

    for name, tets, why in (("inverted.msh", ("1 2 3 4", "2 3 4 5", "1 3 2 5"),
                             "1 inverted or degenerate tetrahedra "
                             r"of 3 \(the first at \(0\.5, 0\.5, 0\.25\) m\)"),
                            ("flat.msh", ("1 2 3 4", "1 2 3 2"), "1 inverted or degenerate tetrahedra of 2")):
        (tmp_path / name).write_text(mesh(*tets))
        with pytest.raises(MeshError, match=rf"{name.replace('.', '[.]')} has {why}"):
            load_mesh(tmp_path / name)
    (tmp_path / "reversed.msh").write_text(mesh("1 3 2 4", "3 2 4 5"))
    assert measure(load_mesh(tmp_path / "reversed.msh")) == pytest.approx(1 / 6 + 1 / 3, rel=1e-14)


def test_a_surface_mesh_or_a_wrong_dimension_is_refused(tmp_path):
    flat = gmsh_file(tmp_path / "section.msh", section, dim=2)
    with pytest.raises(MeshError, match=r"section\.msh has no tetrahedra.*2-D: for an r–z section set "
                                        r"mesh\.axisymmetric = true"):
        load_mesh(flat)
    solid = gmsh_file(tmp_path / "cube.msh", cube_with_edge)
    with pytest.raises(MeshError, match=r"cube\.msh is 3-D; an axisymmetric mesh is 2-D"):
        load_mesh(solid, axisymmetric=True)


def test_axisymmetric_section_off_the_plane_or_at_negative_r_is_refused(tmp_path):
    def tilted(gmsh):
        gmsh.model.occ.addRectangle(0, 0, 0, 1.0, 1.0)
        gmsh.model.occ.rotate([(2, 1)], 0, 0, 0, 1, 0, 0, 0.1)
        gmsh.model.occ.synchronize()
        gmsh.model.addPhysicalGroup(2, [1], name="gel")

    def across_the_axis(gmsh):
        gmsh.model.occ.addRectangle(-0.5, 0, 0, 1.0, 1.0)
        gmsh.model.occ.synchronize()
        gmsh.model.addPhysicalGroup(2, [1], name="gel")

    with pytest.raises(MeshError, match=r"tilted\.msh does not lie in the plane z = 0"):
        load_mesh(gmsh_file(tmp_path / "tilted.msh", tilted, dim=2), axisymmetric=True)
    with pytest.raises(MeshError, match=r"across\.msh reaches r = x < 0"):
        load_mesh(gmsh_file(tmp_path / "across.msh", across_the_axis, dim=2), axisymmetric=True)


def test_elements_in_two_groups_and_hexahedra_are_refused(tmp_path):
    def doubly_named(gmsh):
        cube_with_edge(gmsh)
        gmsh.model.addPhysicalGroup(2, [2, 3], name="others")

    with pytest.raises(MeshError, match=r"the same 2-D elements are in the physical groups 'walls' and 'others'"):
        load_mesh(gmsh_file(tmp_path / "twice.msh", doubly_named))

    def hexahedra(gmsh):
        gmsh.model.occ.addBox(0, 0, 0, 1, 1, 1)
        gmsh.model.occ.synchronize()
        gmsh.model.addPhysicalGroup(3, [1], name="gel")
        for curve in range(1, 13):
            gmsh.model.mesh.setTransfiniteCurve(curve, 3)
        for face in range(1, 7):
            gmsh.model.mesh.setTransfiniteSurface(face)
            gmsh.model.mesh.setRecombine(2, face)
        gmsh.model.mesh.setTransfiniteVolume(1)
        gmsh.option.setNumber("Mesh.Recombine3DAll", 1)

    with pytest.raises(MeshError, match=r"hex\.msh: Hexahedron 8 elements are not taken; gelsurf takes tetrahedra"):
        load_mesh(gmsh_file(tmp_path / "hex.msh", hexahedra))


def test_without_physical_volumes_the_region_is_default_and_an_unnamed_one_is_refused(tmp_path):
    def plain(gmsh):  # no physical groups: Gmsh saves every element
        gmsh.model.occ.addBox(0, 0, 0, 1, 1, 1)
        gmsh.model.occ.synchronize()

    mesh = load_mesh(gmsh_file(tmp_path / "plain.msh", plain))
    assert mesh.GetMaterials() == ("default",) and measure(mesh) == pytest.approx(1.0, rel=1e-13)

    def half_named(gmsh):  # two boxes, one named; SaveAll keeps the other's elements in the file
        gmsh.model.occ.addBox(0, 0, 0, 1, 1, 1)
        gmsh.model.occ.addBox(1, 0, 0, 1, 1, 1)
        gmsh.model.occ.fragment([(3, 1)], [(3, 2)])
        gmsh.model.occ.synchronize()
        gmsh.model.addPhysicalGroup(3, [1], name="gel")
        gmsh.option.setNumber("Mesh.SaveAll", 1)

    with pytest.raises(MeshError, match=r"half\.msh: the tetrahedra of entity 2 are in no physical group"):
        load_mesh(gmsh_file(tmp_path / "half.msh", half_named))
