"""Meshes with named boundaries (geometry.py): volumes, face areas and centroids, checks."""

import math

import ngsolve as ng
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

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


@pytest.mark.parametrize("sectors", [2, 8])
def test_graded_layer_quarter_has_the_disc_the_faces_and_outward_normals(sectors):
    """The spreading layer's quarter (docs/theory.md#spreading): 50 um x 50 um x 12.5 um, a 10 um supply disc
    at the corner of exactly the disc's area, every face flat with its outward normal."""
    side, thick, a = 50e-6, 12.5e-6, 10e-6
    r = geometry.graded_nodes(side, [(0, 1e-6), (a, 0.2e-6)], growth=1.3, maxh=5e-6)
    z = geometry.graded_nodes(thick, [(thick, 0.2e-6)], growth=1.3, maxh=4e-6)
    mesh = geometry.graded_layer_quarter(side, thick, a, r_nodes=r, z_nodes=z, arc_elements=sectors)
    assert mesh.ne == sectors * (2 * len(r) - 3) * (len(z) - 1)
    assert volume(mesh) == pytest.approx(side**2 * thick, rel=1e-12)
    assert area(mesh, "supply") == pytest.approx(math.pi * a**2 / 4, rel=1e-12)
    normal = ng.specialcf.normal(3)
    for name, size, outward in (("top", side**2 - math.pi * a**2 / 4, (0, 0, 1)), ("supply", None, (0, 0, 1)),
                                ("bottom", side**2, (0, 0, -1)), ("xsym", side * thick, (-1, 0, 0)),
                                ("ysym", side * thick, (0, -1, 0)), ("xmax", side * thick, (1, 0, 0)),
                                ("ymax", side * thick, (0, 1, 0))):
        if size is not None:
            assert area(mesh, name) == pytest.approx(size, rel=1e-12), name
        flux = [ng.Integrate(normal[k], mesh, ng.BND, definedon=mesh.Boundaries(name)) for k in range(3)]
        assert np.array(flux) / area(mesh, name) == pytest.approx(outward, abs=1e-12), name
    with pytest.raises(MeshError, match="disc_radius"):
        geometry.graded_layer_quarter(side, thick, 1.01 * a, r_nodes=r, z_nodes=z, arc_elements=sectors)
    with pytest.raises(MeshError, match="arc_elements"):
        geometry.graded_layer_quarter(side, thick, a, r_nodes=r, z_nodes=z, arc_elements=3)


@given(length=st.floats(1e-6, 1e-3), where=st.floats(0.1, 0.9), fine=st.floats(1e-3, 0.01),
       growth=st.floats(1.05, 1.5))
@example(length=0.0009890622485211574, where=0.1015625, fine=0.009765625, growth=1.0625)  # 8 elements: 0.92 h
@settings(max_examples=40, deadline=None)
def test_graded_nodes_hold_their_anchor_and_grow_gently(length, where, fine, growth):
    anchor, h = where * length, fine * length
    maxh = 0.2 * length
    x = geometry.graded_nodes(length, [(anchor, h)], growth=growth, maxh=maxh)
    dx = np.diff(x)
    assert x[0] == 0 and x[-1] == length and np.all(dx > 0)
    k = np.flatnonzero(x == anchor)
    assert len(k) == 1  # the anchor is a node
    # within an interval by at most growth; at the anchor, where the two intervals' rounding of
    # their element counts (here at least 4 elements each) meet, by up to 5/4
    bound = max(growth, 1.25) * (1 + 1e-3)
    for side in (dx[k[0] - 1], dx[k[0]]):  # its neighbours: h (g - 1)/ln g, shrunk by that rounding
        assert h / bound < side < growth * h
    ratio = dx[1:] / dx[:-1]
    assert np.all(ratio < bound) and np.all(1 / ratio < bound)
    inner = np.delete(ratio, [k[0] - 1])
    assert np.all(inner < growth * (1 + 1e-3)) and np.all(1 / inner < growth * (1 + 1e-3))
    assert dx.max() <= maxh * (1 + 1e-9)


def test_graded_layer_section_names_its_boundaries_and_area():
    radius, thick, a = 50e-6, 12.5e-6, 10e-6
    r = geometry.graded_nodes(radius, [(a, 0.2e-6)], growth=1.2, maxh=4e-6)
    z = geometry.graded_nodes(thick, [(thick, 0.1e-6)], growth=1.2, maxh=3e-6)
    mesh = geometry.graded_layer_section(radius, thick, a, r_nodes=r, z_nodes=z)
    assert volume(mesh) == pytest.approx(radius * thick, rel=1e-12)
    assert mesh.ne == 2 * (len(r) - 1) * (len(z) - 1)
    for name, length, middle in (("supply", a, (a / 2, thick)), ("top", radius - a, ((radius + a) / 2, thick)),
                                 ("axis", thick, (0, thick / 2)), ("rim", thick, (radius, thick / 2)),
                                 ("bottom", radius, (radius / 2, 0))):
        assert area(mesh, name) == pytest.approx(length, rel=1e-12), name
        assert centroid(mesh, name) == pytest.approx(middle, rel=1e-9, abs=1e-18), name
    with pytest.raises(MeshError, match="disc_radius"):
        geometry.graded_layer_section(radius, thick, 1.01 * a, r_nodes=r, z_nodes=z)
    with pytest.raises(MeshError, match="z_nodes"):
        geometry.graded_layer_section(radius, 2 * thick, a, r_nodes=r, z_nodes=z)
    with pytest.raises(MeshError, match="growth"):
        geometry.graded_nodes(radius, [(a, 1e-7)], growth=1.0, maxh=1e-6)
