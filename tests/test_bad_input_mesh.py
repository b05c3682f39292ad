"""Bad meshes, geometry and conditions: each ends with exactly one line ``gelsurf: error:`` and exit 2,
naming the file and the node, the key or the dimensions, or the boundary and the [[bc]] entries: a
node with a NaN or infinite coordinate (Gmsh 2.2 and 4.1, ASCII and binary; Netgen .vol), a geometry
too large or too small to mesh, two symmetries of one component on a boundary, a membrane or a bath
on the axis of an axisymmetric section, and truncated, garbage, folded or empty mesh files."""

import gzip
import math
import re

import gmsh
import numpy as np
import pytest
from test_bad_input_values import error_line
from test_mesh_files import ONE_TET as TET

from gelsurf import geometry
from gelsurf.errors import MeshError

# test_mesh_files' tetrahedron (Gmsh 2.2: the region gel, the boundaries bath and wall), node 2 at x = {x}
ONE_TET = TET.replace("\n2 1 0 0\n", "\n2 {x} 0 0\n").replace("{tet}", "1 2 3 4")
CUBE_MODEL = '[mesh]\nfile = "{mesh}"\n[materials.{region}]\n[time]\nt_end = 1.0\n'
# the r-z section [0, 1 mm] x [0, 1 mm] (gmsh_section), coated on its outer sides, held on its axis and base
SECTION_MODEL = """[mesh]
file = "{mesh}"
unit = "mm"
axisymmetric = true
[materials.gel]
[[membrane]]
on = "{membrane}"
Gs = 1e4
chi_s = 0.2
h = 1e-6
Ds = 1e-9
[[bc]]
type = "symmetry"
on = "axis"
axis = "r"
[[bc]]
type = "symmetry"
on = "base"
axis = "y"
[[bc]]
type = "bath"
on = "{bath}"
{more}
[time]
t_end = 1.0
"""



def model_error(capsys, tmp_path, text):
    """The one error line of ``gelsurf run model`` on the model file ``text`` (:func:`error_line`)."""
    (tmp_path / "model.toml").write_text(text)
    argv = ["run", "model", "--config", str(tmp_path / "model.toml"), "--out", str(tmp_path / "out")]
    return error_line(capsys, argv)


def gmsh_section(path, *, version=4.1, binary=False, bad=None, empty=None):
    """The r-z section [0, 1] x [0, 1] (mm) meshed by Gmsh: region gel, boundaries axis (r = 0),
    base (z = 0), rim and top; ``bad``: a coordinate value given to the x of its first inner node,
    whose number it returns with the path; ``empty``: a boundary whose elements are removed (its
    physical group is kept)."""
    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        surface = gmsh.model.occ.addRectangle(0, 0, 0, 1, 1)
        gmsh.model.occ.synchronize()
        gmsh.model.addPhysicalGroup(2, [surface], name="gel")
        curves = {}
        for _, curve in gmsh.model.getEntities(1):
            x, y, _ = gmsh.model.occ.getCenterOfMass(1, curve)
            name = "axis" if x < 1e-9 else "base" if y < 1e-9 else "rim" if x > 1 - 1e-9 else "top"
            gmsh.model.addPhysicalGroup(1, [curve], name=name)
            curves[name] = curve
        gmsh.option.setNumber("Mesh.MeshSizeMax", 0.5)
        gmsh.model.mesh.generate(2)
        if empty is not None:
            gmsh.model.mesh.removeElements(1, curves[empty])
        node = None
        if bad is not None:
            tags, coordinates, _ = gmsh.model.mesh.getNodes(2, surface)
            node = int(tags[0])
            gmsh.model.mesh.setNode(node, [bad, *coordinates[1:3]], [])
        gmsh.option.setNumber("Mesh.MshFileVersion", version)
        gmsh.option.setNumber("Mesh.Binary", int(binary))
        gmsh.write(str(path))
    finally:
        gmsh.finalize()
    return path, node


def section_model(mesh, membrane="rim|top", bath="rim|top", more=""):
    return SECTION_MODEL.format(mesh=mesh.name, membrane=membrane, bath=bath, more=more)


@pytest.fixture(scope="module")
def cube_vol(tmp_path_factory):
    """The text of a coarse Netgen .vol box [0, 1 mm]^3 (its mesh part: up to ``endmesh``)."""
    path = tmp_path_factory.mktemp("vol") / "box.vol"
    geometry.box(1e-3, 1e-3, 1e-3, maxh=1e-3).ngmesh.Save(str(path))
    text = path.read_text()
    return text[:text.index("endmesh")] + "endmesh\n"


def vol_lines(text, section):
    """The lines of ``text`` and the index of ``section``'s first row."""
    lines = text.splitlines()
    return lines, lines.index(section) + 2


# --- 1. a node with a NaN or infinite coordinate --------------------------------------------------


@pytest.mark.parametrize("version, binary", [(2.2, False), (2.2, True), (4.1, False), (4.1, True)])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_node_that_is_not_finite_is_named_in_every_gmsh_format(capsys, tmp_path, version, binary, bad):
    mesh, node = gmsh_section(tmp_path / "section.msh", version=version, binary=binary, bad=bad)
    line = model_error(capsys, tmp_path, section_model(mesh))
    pattern = rf"mesh file \S*section\.msh: node {node} has a non-finite coordinate \({bad}, [-0-9.e]+, 0\)$"
    assert re.search(pattern, line), line


def test_a_node_that_is_not_finite_is_named_in_a_hand_written_3d_file(capsys, tmp_path):
    (tmp_path / "tet.msh").write_text(ONE_TET.format(x="nan"))
    line = model_error(capsys, tmp_path, CUBE_MODEL.format(mesh="tet.msh", region="gel"))
    assert re.search(r"mesh file \S*tet\.msh: node 2 has a non-finite coordinate \(nan, 0, 0\)$", line), line


@pytest.mark.parametrize("word, shown", [("nan", "nan"), ("inf", "inf"), ("-inf", "-inf"), ("1e400", "inf")])
@pytest.mark.parametrize("suffix", [".vol", ".vol.gz"])
def test_a_node_that_is_not_finite_is_named_in_a_netgen_file(capsys, tmp_path, cube_vol, word, shown, suffix):
    lines, first = vol_lines(cube_vol, "points")
    lines[first + 2] = f"{word} 0 0"
    text = "\n".join(lines) + "\n"
    path = tmp_path / f"box{suffix}"
    path.write_bytes(gzip.compress(text.encode()) if suffix.endswith(".gz") else text.encode())
    line = model_error(capsys, tmp_path, CUBE_MODEL.format(mesh=path.name, region="default"))
    pattern = rf"mesh file \S*box\.vol(\.gz)?: node 3 has a non-finite coordinate \({shown}, 0, 0\)$"
    assert re.search(pattern, line), line


# --- 2. geometry that cannot be built or meshed ----------------------------------------------------


@pytest.mark.parametrize("scenario, key", [("drug-release", "geometry.radius"), ("drug-release", "geometry.thickness"),
                                           ("free-swelling", "geometry.size"), ("free-swelling", "geometry.thickness"),
                                           ("spreading", "geometry.L"), ("spreading", "geometry.thickness"),
                                           ("bilayer-comparison", "beam.length"), ("bilayer-comparison", "beam.height"),
                                           ("crawler", "beam.width")])
@pytest.mark.parametrize("value, shown", [("1e308", r"1e\+308"), ("1e-300", "1e-300"), ("1e30", r"1e\+30")])
def test_a_length_out_of_its_physical_range_names_the_key(capsys, tmp_path, scenario, key, value, shown):
    argv = ["run", scenario, "--mesh", "coarse", "--set", f"{key}={value}", "--out", str(tmp_path / "o")]
    line = error_line(capsys, argv)
    pattern = rf"^gelsurf: error: {re.escape(key)} = {shown} is out of range: must be in \[1e-6, 1\] m$"
    assert re.search(pattern, line), line


def test_a_mesh_too_large_to_make_names_the_dimensions(capsys, tmp_path):
    """A thin disk in 3-D: the drug-release mesh sizes follow the thickness, the elements would be billions."""
    line = error_line(capsys, ["run", "drug-release", "--mesh", "coarse", "--set", "geometry.thickness=1e-6",
                       "--set", "model.axisymmetric=false", "--out", str(tmp_path / "o")])
    pattern = (r"cannot mesh the disk eighth of radius 0\.005 m, thickness 1e-06 m \(elements up to 5e-07 m\): "
               r"it would need 3\.1e\+08 elements or more, over the limit of 1e\+06: make the body smaller")
    assert re.search(pattern, line), line


@pytest.mark.parametrize("build, pattern", [
    (lambda: geometry.disk_section(1e308, 1e-3, maxh=5e-4),
     r"cannot mesh the disk section of radius 1e\+308 m, thickness 0\.001 m \(elements up to 0\.0005 m\): it would "
     r"need more than 1e\+308 elements"),
    (lambda: geometry.box(1e-300, 1.0, 1.0, maxh=0.5),
     r"cannot mesh the box of lx 1e-300 m, ly 1 m, lz 1 m \(elements up to 0\.5 m\): Standard_DomainError"),
    (lambda: geometry.disk_section(1e-300, 1e-3, maxh=5e-4),
     r"cannot mesh the disk section of radius 1e-300 m, thickness 0\.001 m \(elements up to 0\.0005 m\): \S"),
    (lambda: geometry.beam(math.inf, 1.0, 1.0, maxh=0.5), r"length must be finite, got inf"),
    (lambda: geometry.graded_layer_section(1.0, 1.0, 0.5, r_nodes=np.linspace(0, 1, 1001),
                                           z_nodes=np.linspace(0, 1, 1001)),
     r"cannot mesh the layer section of radius 1 m, thickness 1 m on 1001 x 1001 nodes: it would need 2e\+06 "
     r"elements or more, over the limit of 1e\+06"),
    (lambda: geometry.graded_nodes(1.0, [(0.0, 1e-300)], growth=1.2, maxh=0.1),
     r"cannot place nodes on a length of 1 m with elements down to 1e-300 m: it would need more than 1e\+06"),
])
def test_a_builder_that_cannot_mesh_says_which_dimensions(build, pattern):
    with pytest.raises(MeshError, match=pattern):
        build()


# --- 3. two conditions of one kind on one boundary -------------------------------------------------


@pytest.mark.parametrize("more, pattern", [
    ('[[bc]]\ntype = "symmetry"\non = "axis"\naxis = "r"',
     r"boundary 'axis' is in two symmetry conditions along r, bc\.1 and bc\.4$"),
    ('[[bc]]\ntype = "symmetry"\non = "top|axis"\naxis = "x"',
     r"boundary 'axis' is in two symmetry conditions along r \(= x\), bc\.1 and bc\.4$"),
    ('[[bc]]\ntype = "clamp"\non = "base"',
     r"boundary 'base' is in bc\.2 and bc\.4: clamp and symmetry cannot both hold \(a clamp already fixes"),
    ('[[bc]]\ntype = "clamp"\non = "rim"\n[[bc]]\ntype = "clamp"\non = "rim|top"',
     r"boundary 'rim' is in two clamp conditions, bc\.4 and bc\.5$"),
    ('[[bc]]\ntype = "bath"\non = "top"', r"boundary 'top' is in two bath conditions, bc\.3 and bc\.4$"),
])
def test_a_condition_twice_on_a_boundary_is_refused_naming_both(capsys, tmp_path, more, pattern):
    mesh, _ = gmsh_section(tmp_path / "section.msh")
    line = model_error(capsys, tmp_path, section_model(mesh, more=more))
    assert re.search(pattern, line), line


def test_symmetries_of_two_components_on_one_boundary_hold_together():
    from gelsurf.scenarios import model

    cfg = {"bc": [dict.fromkeys(model.KEYS) | {"type": "symmetry", "on": "axis", "axis": axis} for axis in "ry"]}
    assert len(model.conditions(cfg, -1.0)) == 2


# --- 4. a membrane, bath or flux on the axis of a section -----------------------------------------


@pytest.mark.parametrize("membrane, bath, more, what, on", [
    ("rim|top|axis", "rim|top", "", "membrane", "rim|top|axis"),
    ("rim|top", "rim|top|axis", "", "bath", "rim|top|axis"),
    ("rim|top", "rim|top", '[[bc]]\ntype = "flux"\non = "axis"\nq = 1e-6', "flux", "axis"),
])
def test_a_surface_condition_on_the_axis_is_refused_saying_why(capsys, tmp_path, membrane, bath, more, what, on):
    mesh, _ = gmsh_section(tmp_path / "section.msh")
    line = model_error(capsys, tmp_path, section_model(mesh, membrane, bath, more))
    pattern = (rf"the {what} on '{re.escape(on)}' names the boundary 'axis', which lies on the symmetry axis r = 0 "
               r"of the axisymmetric section: the axis is not a surface of the body")
    assert re.search(pattern, line), line


# --- 5. truncated, garbage, folded and empty mesh files -------------------------------------------


def edited_section(tmp_path, edit):
    mesh, _ = gmsh_section(tmp_path / "section.msh", version=2.2)
    text = edit(mesh.read_text())
    (tmp_path / "bad.msh").write_bytes(text if isinstance(text, bytes) else text.encode())
    return section_model(tmp_path / "bad.msh")


def only_lines(text):
    """A Gmsh 2.2 file without its triangles (its boundary's line elements kept)."""
    head, rest = text.split("$Elements\n")
    rows = [row for row in rest.split("$EndElements")[0].splitlines()[1:] if row.split()[1] == "1"]
    return f"{head}$Elements\n{len(rows)}\n" + "\n".join(rows) + "\n$EndElements\n"


def first_inner_node(text):
    """The number and the line of the first node of a Gmsh 2.2 section off its boundary."""
    lines = text.splitlines()
    for line in lines[lines.index("$Nodes") + 2:]:
        number, x, y, _ = line.split()
        if 0.01 < float(x) < 0.99 and 0.01 < float(y) < 0.99:
            return number, line
    raise AssertionError("no inner node")


@pytest.mark.parametrize("edit, pattern", [
    (lambda t: t[:len(t) // 2], r"cannot read Gmsh mesh \S*bad\.msh: Error loading"),
    (lambda t: t[:t.index("$Elements")], r"mesh file \S*bad\.msh contains no elements$"),
    (lambda t: only_lines(t), r"mesh file \S*bad\.msh has no triangles \(axisymmetric regions\); its elements are 1-D"),
    (lambda t: bytes(range(256)) * 8, r"cannot read Gmsh mesh \S*bad\.msh: "),
    (lambda t: "not a mesh\n" * 20, r"cannot read Gmsh mesh \S*bad\.msh: "),
    (lambda t: "", r"mesh file \S*bad\.msh contains no elements"),
    # an inner node moved across its neighbours: their triangles fold over others
    (lambda t: t.replace(first_inner_node(t)[1], f"{first_inner_node(t)[0]} 0.999 0.999 0"),
     r"mesh file \S*bad\.msh has overlapping \(folded\) triangles: \d+ edges are run alike by two of them"),
    # a triangle with a repeated node
    (lambda t: re.sub(r"\n(\d+) 2 2 1 \d+ (\d+) (\d+) (\d+)\n", r"\n\1 2 2 1 1 \2 \2 \4\n", t, count=1),
     r"mesh file \S*bad\.msh has 1 inverted or degenerate triangles of \d+"),
    # a boundary segment from a node to itself: the physical group 'axis' holds a side of nothing
    (lambda t: re.sub(r"\n(\d+) 1 2 (\d+) (\d+) (\d+) (\d+)\n", r"\n\1 1 2 \2 \3 \4 \4\n", t, count=1),
     r"Gmsh mesh \S*bad\.msh: 1 of the \d+ line segments of '\w+' are no edges of its triangles "
     r"\(the first on the nodes (\d+), \1\)"),
])
def test_a_broken_gmsh_file_is_one_error_naming_it(capsys, tmp_path, edit, pattern):
    line = model_error(capsys, tmp_path, edited_section(tmp_path, edit))
    assert re.search(pattern, line), line


def test_a_gmsh_4_file_with_nodes_and_no_elements_has_no_triangles(capsys, tmp_path):
    mesh, _ = gmsh_section(tmp_path / "section.msh")
    text = mesh.read_text()
    mesh.write_text(text[:text.index("$Elements")])
    line = model_error(capsys, tmp_path, section_model(mesh))
    assert re.search(r"mesh file \S*section\.msh has no triangles$", line), line


@pytest.mark.parametrize("version", [2.2, 4.1])
def test_an_empty_physical_group_is_named(capsys, tmp_path, version):
    """The curve 'top' keeps its physical group (in Gmsh 4.1; a 2.2 file keeps no group without
    elements), but its elements are gone."""
    mesh, _ = gmsh_section(tmp_path / "section.msh", version=version, empty="top")
    pattern = (r"Gmsh mesh \S*section\.msh: the physical group 'top' has no line segments$" if version == 4.1 else
               r"names boundary 'top', which the mesh does not have \(it has: axis, base, rim\)")
    line = model_error(capsys, tmp_path, section_model(mesh, membrane="rim", bath="rim|top"))
    assert re.search(pattern, line), line


def swapped(row):
    """A volume element's row with its first two nodes swapped: the element inverted."""
    words = row.split()
    return " ".join(words[:2] + [words[3], words[2]] + words[4:])


@pytest.mark.parametrize("edit, pattern", [
    (lambda t, s: t[:len(t) // 4], r"cannot read Netgen mesh \S*bad\.vol: the file ends in row \d+ of its \w+"),
    (lambda t, s: t[:len(t) * 3 // 4], r"cannot read Netgen mesh \S*bad\.vol: the file ends in row \d+ of its \w+|"
                                        r"row \d+ of its \w+ names point \d+, and it has \d+ points"),
    (lambda t, s: s(t, "volumeelements", lambda rows: []), r"mesh file \S*bad\.vol contains no elements"),
    (lambda t, s: s(t, "volumeelements", lambda rows: [rows[0].rsplit(" ", 1)[0] + " 999"] + rows[1:]),
     r"cannot read Netgen mesh \S*bad\.vol: row 1 of its volumeelements names point 999, and it has \d+ points"),
    (lambda t, s: s(t, "volumeelements", lambda rows: [swapped(rows[0])] + rows[1:]),
     r"mesh file \S*bad\.vol has 1 inverted or degenerate tetrahedra of \d+ \(the first at \("),
    (lambda t, s: s(t, "volumeelements", lambda rows: [rows[0].replace(" ", " 1.5 ", 1)] + rows[1:]),
     r"cannot read Netgen mesh \S*bad\.vol: line \d+: '1\.5' in row 1 of its volumeelements is not an integer"),
    (lambda t, s: t.replace("points", "points " + "x" * 120, 1), r"line \d+ holds a word of 120 characters"),
    (lambda t, s: "garbage\n" * 10, r"mesh file \S*bad\.vol contains no elements"),
])
def test_a_broken_netgen_file_is_one_error_naming_it(capsys, tmp_path, cube_vol, edit, pattern):
    def section(text, name, change):
        lines = text.splitlines()
        k = lines.index(name)
        count = int(lines[k + 1])
        rows = change(lines[k + 2:k + 2 + count])
        return "\n".join(lines[:k + 1] + [str(len(rows))] + rows + lines[k + 2 + count:]) + "\n"

    (tmp_path / "bad.vol").write_text(edit(cube_vol, section))
    line = model_error(capsys, tmp_path, CUBE_MODEL.format(mesh="bad.vol", region="default"))
    assert re.search(pattern, line), line


def test_a_netgen_file_is_read_without_the_geometry_after_its_mesh(capsys, tmp_path, cube_vol):
    """A broken shape after ``endmesh`` (Netgen's OCC geometry, cut short) is not read: the mesh loads."""
    from gelsurf.mesh_files import load_mesh

    path = tmp_path / "box.vol"
    path.write_text(cube_vol + "\nnetgen::OCCGeometry\nDBRep_DrawableShape\n\n"
                               "CASCADE Topology V1, (c) Matra-Datavision\nLocations 3\n1\n")
    assert load_mesh(path).ne == geometry.box(1e-3, 1e-3, 1e-3, maxh=1e-3).ne


@pytest.mark.parametrize("version, binary", [(2.2, False), (4.1, True)])
def test_a_node_beyond_any_gel_is_named(capsys, tmp_path, version, binary):
    """1e308 is finite, but its square is not: the rigid-motion check and the forms would overflow."""
    mesh, node = gmsh_section(tmp_path / "section.msh", version=version, binary=binary, bad=1e308)
    line = model_error(capsys, tmp_path, section_model(mesh))
    pattern = rf"mesh file \S*section\.msh: node {node} has a coordinate beyond ±1e\+30 \(1e\+308, [-0-9.e]+, 0\)$"
    assert re.search(pattern, line), line
