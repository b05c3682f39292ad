"""Meshes with named boundaries (geometry.py): volumes, face areas and centroids, file reading, checks."""

import math

import ngsolve as ng
import pytest

from gelsurf import geometry
from gelsurf.errors import MeshError


def area(mesh, name):
    return ng.Integrate(1, mesh, ng.BND, definedon=mesh.Boundaries(name))


def centroid(mesh, name):
    coords = (ng.x, ng.y, ng.z)[: mesh.dim]
    return tuple(ng.Integrate(c, mesh, ng.BND, definedon=mesh.Boundaries(name)) / area(mesh, name)
                 for c in coords)


def volume(mesh, region=None):
    return ng.Integrate(1, mesh, definedon=mesh.Materials(region) if region else None)


def check_box_faces(mesh, names, lo, hi):
    """Each of the six names sits on its face of the box [lo, hi] with the face's area."""
    size = [b - a for a, b in zip(lo, hi)]
    mid = [(a + b) / 2 for a, b in zip(lo, hi)]
    for k, name in enumerate(names):
        axis, at = k // 2, (lo, hi)[k % 2][k // 2]
        expected = list(mid)
        expected[axis] = at
        assert centroid(mesh, name) == pytest.approx(expected, rel=1e-9, abs=1e-12 * max(size)), name
        assert area(mesh, name) == pytest.approx(math.prod(size) / size[axis], rel=1e-10), name


def test_box_volume_and_faces():
    mesh = geometry.box(0.2, 0.3, 0.5, maxh=0.1, origin=(1.0, -2.0, 0.5))
    assert sorted(mesh.GetBoundaries()) == sorted(geometry.BOX_FACES)
    assert volume(mesh) == pytest.approx(0.03, rel=1e-12)
    check_box_faces(mesh, geometry.BOX_FACES, (1.0, -2.0, 0.5), (1.2, -1.7, 1.0))


def test_structured_box_is_the_benchmark_mesh():
    mesh = geometry.structured_box(2.0, 3.0, 4.0, 10, 10, 10)
    assert (mesh.ne, mesh.nv) == (6000, 1331)
    assert all(el.type == ng.ET.TET for el in mesh.Elements(ng.VOL))
    assert sorted(mesh.GetBoundaries()) == sorted(geometry.BOX_FACES)
    assert volume(mesh) == pytest.approx(24.0, rel=1e-12)
    check_box_faces(mesh, geometry.BOX_FACES, (0, 0, 0), (2.0, 3.0, 4.0))


def test_disk_eighth_volume_converges_and_faces_have_their_areas():
    R, t = 1e-2, 2e-3
    exact = math.pi * R**2 * t / 8
    errors = []
    for maxh in (R / 4, R / 8):
        mesh = geometry.disk_eighth(R, t, maxh=maxh)
        errors.append(abs(volume(mesh) / exact - 1))
    assert errors[0] < 5e-5 and errors[1] < errors[0] / 4
    assert sorted(mesh.GetBoundaries()) == ["rim", "top", "xsym", "ysym", "zsym"]
    assert area(mesh, "rim") == pytest.approx(math.pi / 2 * R * t / 2, rel=1e-5)
    for name in ("top", "zsym"):
        assert area(mesh, name) == pytest.approx(math.pi * R**2 / 4, rel=1e-5)
    for name in ("xsym", "ysym"):
        assert area(mesh, name) == pytest.approx(R * t / 2, rel=1e-12)
    assert centroid(mesh, "xsym")[0] == pytest.approx(0, abs=1e-15)
    assert centroid(mesh, "ysym")[1] == pytest.approx(0, abs=1e-15)
    assert centroid(mesh, "zsym")[2] == pytest.approx(0, abs=1e-15)
    assert centroid(mesh, "top")[2] == pytest.approx(t / 2, rel=1e-12)


def test_disk_eighth_straight_mesh_is_much_worse():
    """curve_order=1 keeps the flat-faceted rim: the volume error is far above the curved one."""
    R, t = 1e-2, 2e-3
    flat = geometry.disk_eighth(R, t, maxh=R / 4, curve_order=1)
    assert abs(volume(flat) / (math.pi * R**2 * t / 8) - 1) > 1e-3


def test_disk_section_area_and_revolved_volume():
    R, t = 1e-2, 2e-3
    mesh = geometry.disk_section(R, t, maxh=R / 10)
    assert mesh.dim == 2
    assert sorted(mesh.GetBoundaries()) == ["axis", "rim", "top", "zsym"]
    assert volume(mesh) == pytest.approx(R * t / 2, rel=1e-12)
    assert ng.Integrate(2 * math.pi * ng.x, mesh) == pytest.approx(math.pi * R**2 * t / 2, rel=1e-12)
    assert centroid(mesh, "axis") == pytest.approx((0, t / 4), abs=1e-15)
    assert centroid(mesh, "rim") == pytest.approx((R, t / 4), rel=1e-12)
    assert centroid(mesh, "zsym") == pytest.approx((R / 2, 0), abs=1e-15)
    assert centroid(mesh, "top") == pytest.approx((R / 2, t / 2), rel=1e-12)


def test_beam_faces():
    mesh = geometry.beam(1e-2, 2e-3, 1e-3, maxh=5e-4)
    assert sorted(mesh.GetBoundaries()) == sorted(geometry.BEAM_FACES)
    assert volume(mesh) == pytest.approx(2e-8, rel=1e-12)
    check_box_faces(mesh, geometry.BEAM_FACES, (0, 0, 0), (1e-2, 2e-3, 1e-3))


def test_beam_bilayer_regions_and_interface():
    L, b, h, c = 1e-2, 2e-3, 1e-3, 2e-4
    mesh = geometry.beam_bilayer(L, b, h, c, maxh=5e-4)
    assert set(mesh.GetMaterials()) == {"coating", "body"}
    assert set(mesh.GetBoundaries()) == set(geometry.BEAM_FACES) | {"interface"}
    assert volume(mesh, "coating") == pytest.approx(L * b * c, rel=1e-12)
    assert volume(mesh, "body") == pytest.approx(L * b * (h - c), rel=1e-12)
    check_box_faces(mesh, geometry.BEAM_FACES, (0, 0, 0), (L, b, h))
    assert area(mesh, "interface") == pytest.approx(L * b, rel=1e-12)
    assert centroid(mesh, "interface")[2] == pytest.approx(c, rel=1e-12)
    # conforming: the interface is shared by elements of both layers
    neighbours = mesh.Materials("coating").Neighbours(ng.BND) * mesh.Materials("body").Neighbours(ng.BND)
    assert [name for name, on in zip(mesh.GetBoundaries(), neighbours.Mask()) if on] == ["interface"]


@pytest.mark.parametrize("bilayer", [False, True])
def test_beam_contact_edges_lie_across_the_bottom_ends(bilayer):
    L, b, h = 1e-2, 2e-3, 1e-3
    mesh = geometry.beam_bilayer(L, b, h, 2e-4, maxh=5e-4) if bilayer else geometry.beam(L, b, h, maxh=5e-4)
    for name, x in (("contact_posterior", 0.0), ("contact_anterior", L)):
        region = mesh.BBoundaries(name)
        length = ng.Integrate(1.0, mesh, ng.BBND, definedon=region)
        centre = [ng.Integrate(c, mesh, ng.BBND, definedon=region) / length for c in (ng.x, ng.y, ng.z)]
        assert length == pytest.approx(b, rel=1e-12)
        assert centre == pytest.approx([x, b / 2, 0.0], abs=1e-12)


def test_beam_bilayer_rejects_a_coating_thicker_than_the_beam():
    with pytest.raises(MeshError, match="coating"):
        geometry.beam_bilayer(1e-2, 2e-3, 1e-3, 1e-3, maxh=5e-4)


def max_edge_on(mesh, name):
    longest = 0.0
    for el in mesh.Boundaries(name).Elements():
        p = [mesh.vertices[v.nr].point for v in el.vertices]
        longest = max(longest, *(math.dist(p[i], p[i - 1]) for i in range(len(p))))
    return longest


def test_bar_refines_towards_the_far_end():
    L, side, hmin = 1e-2, 1e-3, 1e-4
    graded = geometry.bar(L, side, maxh=side / 2, refine_end=hmin)
    assert volume(graded) == pytest.approx(L * side**2, rel=1e-12)
    check_box_faces(graded, geometry.BOX_FACES, (0, 0, 0), (L, side, side))
    assert max_edge_on(graded, "xmax") < 2 * hmin
    assert max_edge_on(graded, "xmin") > 3 * hmin
    gentle = geometry.bar(L, side, maxh=side / 2, refine_end=hmin, grading=0.15)
    assert graded.ne < gentle.ne


def test_invalid_size_is_a_mesh_error():
    with pytest.raises(MeshError, match="maxh must be positive"):
        geometry.box(1, 1, 1, maxh=0)
    with pytest.raises(MeshError, match="nx must be an integer"):
        geometry.structured_box(1, 1, 1, 0, 1, 1)


# --- files ---------------------------------------------------------------------------------


def test_gmsh_round_trip_keeps_elements_and_volume(tmp_path):
    mesh = geometry.box(0.5, 0.25, 1.0, maxh=0.2)
    path = tmp_path / "box.msh"
    mesh.ngmesh.Export(str(path), "Gmsh2 Format")
    back = geometry.read_gmsh(path)
    assert (back.ne, back.nv) == (mesh.ne, mesh.nv)
    # Netgen's Gmsh export writes coordinates with six decimals only
    assert volume(back) == pytest.approx(volume(mesh), rel=1e-5)
    # it writes no names either: boundary k of the mesh comes back as 'phys<k>'
    assert sorted(back.GetBoundaries()) == sorted(f"phys{k}" for k in range(1, 7))
    xmax = mesh.GetBoundaries().index("xmax") + 1
    assert centroid(back, f"phys{xmax}")[0] == pytest.approx(0.5, rel=1e-5)
    assert geometry.load_mesh(path).ne == mesh.ne


def test_gmsh_physical_names_become_boundary_and_region_names(tmp_path):
    """A hand-written Gmsh 2 file: one tetrahedron with a named volume and two named faces."""
    path = tmp_path / "tet.msh"
    path.write_text("""$MeshFormat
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
5 4 2 10 1 1 2 3 4
$EndElements

""")
    mesh = geometry.read_gmsh(path)
    assert mesh.GetMaterials() == ("gel",)
    assert set(mesh.GetBoundaries()) == {"bath", "wall"}
    assert volume(mesh) == pytest.approx(1 / 6, rel=1e-14)
    assert area(mesh, "bath") == pytest.approx(0.5, rel=1e-14)
    assert area(mesh, "wall") == pytest.approx(1.0 + math.sqrt(3) / 2, rel=1e-14)


def test_gmsh_format_4_is_refused_with_advice(tmp_path):
    path = tmp_path / "new.msh"
    path.write_text("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n")
    with pytest.raises(MeshError, match=r"new\.msh.*format 4\.1.*ASCII format 2"):
        geometry.read_gmsh(path)


def test_gmsh_surface_mesh_only_is_refused(tmp_path):
    path = tmp_path / "skin.msh"
    path.write_text("$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n3\n1 0 0 0\n2 1 0 1\n3 0 1 0\n"
                    "$EndNodes\n$Elements\n1\n1 2 2 1 1 1 2 3\n$EndElements\n")
    with pytest.raises(MeshError, match=r"skin\.msh.*no volume elements"):
        geometry.read_gmsh(path)


@pytest.mark.parametrize("text", ["not a mesh\n", "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n1\n1 0 0\n"])
def test_unreadable_gmsh_file_names_the_file(tmp_path, text):
    path = tmp_path / "broken.msh"
    path.write_text(text)
    with pytest.raises(MeshError, match=r"broken\.msh"):
        geometry.read_gmsh(path)


def test_missing_file_names_the_file(tmp_path):
    for name in ("absent.msh", "absent.vol.gz"):
        with pytest.raises(MeshError, match=rf"{name.replace('.', '[.]')} does not exist"):
            geometry.load_mesh(tmp_path / name)


def test_netgen_native_round_trip(tmp_path):
    mesh = geometry.box(1e-3, 2e-3, 1e-3, maxh=5e-4)
    path = tmp_path / "box.vol.gz"
    mesh.ngmesh.Save(str(path))
    back = geometry.load_mesh(path)
    assert back.ne == mesh.ne
    assert sorted(back.GetBoundaries()) == sorted(geometry.BOX_FACES)
    assert volume(back) == pytest.approx(2e-9, rel=1e-12)


def test_empty_netgen_file_is_refused(tmp_path):
    path = tmp_path / "empty.vol"
    path.write_text("garbage\n")
    with pytest.raises(MeshError, match=r"empty\.vol contains no elements"):
        geometry.load_mesh(path)


def test_unknown_suffix_names_it_and_the_accepted_ones(tmp_path):
    with pytest.raises(MeshError, match=r"'\.stl'.*\.msh, \.vol, \.vol\.gz"):
        geometry.load_mesh(tmp_path / "part.stl")


# --- checks ----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cube():
    return geometry.structured_box(1.0, 1.0, 1.0, 2, 2, 2)


def test_require_boundaries_accepts_unions_and_names_the_missing(cube):
    geometry.require_boundaries(cube, "xmax|ymax")
    geometry.require_boundaries(cube, ["xmin", "zmin|zmax"])
    with pytest.raises(MeshError, match=r"'membrane'.*xmax, xmin, ymax"):
        geometry.require_boundaries(cube, "xmax|membrane")


def test_require_nonempty():
    mesh = geometry.structured_box(1.0, 1.0, 1.0, 2, 2, 2)
    geometry.require_nonempty(mesh, "xmin")
    with pytest.raises(MeshError, match="'membrane'"):
        geometry.require_nonempty(mesh, "membrane")
    ngmesh = mesh.ngmesh  # move every xmin element to ymin: 'xmin' stays a name without elements
    xmin = mesh.GetBoundaries().index("xmin") + 1
    ymin = mesh.GetBoundaries().index("ymin") + 1
    for el in ngmesh.Elements2D():
        if el.index == xmin:
            el.index = ymin
    emptied = ng.Mesh(ngmesh)
    assert "xmin" in emptied.GetBoundaries()
    geometry.require_nonempty(emptied, "ymin|xmin")
    with pytest.raises(MeshError, match="'xmin' of the mesh has no surface elements"):
        geometry.require_nonempty(emptied, "xmin")


def test_disk_meshes_refine_towards_the_coated_faces():
    """surface_maxh sets the edge length on top and rim (the membrane, where the drug
    leaves) while the interior stays coarse; a surface size above maxh is refused."""
    import numpy as np

    def edge_lengths(mesh, names):
        lengths = []
        for el in mesh.Elements(ng.BND):
            if el.mat in names:
                pts = [np.array(mesh[v].point) for v in el.vertices]
                lengths += [np.linalg.norm(a - b) for i, a in enumerate(pts) for b in pts[i + 1:]]
        return np.array(lengths)

    section = geometry.disk_section(5e-3, 1e-3, maxh=2.5e-4, surface_maxh=5e-5)
    assert edge_lengths(section, ("top", "rim")).mean() <= 5e-5 * 1.2  # Netgen's maxh is a target size
    assert edge_lengths(section, ("zsym",)).mean() > 2 * 5e-5
    eighth = geometry.disk_eighth(2e-3, 1e-3, maxh=5e-4, surface_maxh=2e-4)
    assert edge_lengths(eighth, ("top",)).mean() <= 2e-4 * 1.2  # Netgen's maxh is a target size
    assert edge_lengths(eighth, ("zsym",)).mean() > 1.5 * 2e-4
    with pytest.raises(MeshError, match="surface_maxh"):
        geometry.disk_section(5e-3, 1e-3, maxh=1e-4, surface_maxh=2e-4)


def test_layer_quarter_has_the_supply_disc_and_named_faces():
    """The spreading layer (SPEC §2.6): quarter of 100 um x 100 um x 12.5 um with a 10 um
    supply disc at the corner; areas of the curved mesh match the geometry (disc 1e-3)."""
    side, thick, r = 50e-6, 12.5e-6, 10e-6
    mesh = geometry.layer_quarter(side, thick, r, maxh=6e-6, disc_maxh=2e-6)
    area = lambda name: ng.Integrate(1, mesh, ng.BND, definedon=mesh.Boundaries(name))  # noqa: E731
    assert {"xsym", "ysym", "xmax", "ymax", "bottom", "top", "supply"} <= set(mesh.GetBoundaries())
    assert area("supply") == pytest.approx(math.pi * r**2 / 4, rel=1e-3)
    assert area("supply") + area("top") == pytest.approx(side**2, rel=1e-9)
    assert area("bottom") == pytest.approx(side**2, rel=1e-9)
    assert ng.Integrate(1, mesh) == pytest.approx(side**2 * thick, rel=1e-9)
    with pytest.raises(MeshError, match="disc_radius"):
        geometry.layer_quarter(side, thick, 2 * side, maxh=6e-6)
