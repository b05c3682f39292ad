"""``gelsurf run model --config FILE.toml`` (docs/theory.md#model-file): a user's mesh and conditions
reproduce a scenario run on the same mesh, units scale, and each bad model file is one clear error."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from gelsurf import geometry
from gelsurf.cli import main
from gelsurf.config import load_config
from gelsurf.output import ResultDir
from gelsurf.runner import RunOptions
from gelsurf.scenarios import SCENARIOS

SIDE = 1e-3  # m, free-swelling's default cube
SHORT = ["time.t_end=1500.0", "time.outputs=6"]  # as the determinism test: a few minutes of swelling


@pytest.fixture(scope="module")
def free_swelling(tmp_path_factory):
    """free-swelling's coarse cube, run briefly: its summary and its volume-ratio history."""
    folder = tmp_path_factory.mktemp("free-swelling") / "run"
    scenario = SCENARIOS["free-swelling"]
    with ResultDir(folder) as out:
        summary = scenario.run(load_config(scenario.schema, None, SHORT), out, RunOptions(mesh="coarse"))
        out.complete(summary)
    return summary, read_csv(folder / "timeseries.csv")


def read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {key: np.array([float(row[key]) for row in rows]) for key in rows[0]}


def model_file(folder, mesh, summary, *, unit="m", drop=(), extra=""):
    """The free-swelling cube as a model file: symmetry on the min faces, the bath exchange on the max faces."""
    start, tau = float(summary["mu_e_reference"]), float(summary["ramp_time_s"])
    conditions = [("symmetry", "xmin", 'axis = "x"'), ("symmetry", "ymin", 'axis = "y"'),
                  ("symmetry", "zmin", 'axis = "z"'),
                  ("bath", "xmax|ymax|zmax", f'mu_e = {{ kind = "exponential", start = {start!r}, '
                                            f'end = -50.0, tau = {tau!r} }}')]
    text = f'[mesh]\nfile = "{mesh}"\nunit = "{unit}"\n\n[materials.default]\n\n'
    text += "".join(f'[[bc]]\ntype = "{kind}"\non = "{on}"\n{more}\n\n'
                    for kind, on, more in conditions if on not in drop)
    text += (f"[time]\nt_end = 1500.0\noutputs = 6\ndt_initial = {float(1e-3 * summary['consolidation_time_s'])!r}\n"
             + extra)
    path = folder / "cube.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def cube_mesh(tmp_path_factory):
    """free-swelling's coarse mesh (geometry.box with maxh = side/3), saved as Netgen .vol."""
    folder = tmp_path_factory.mktemp("mesh")
    mesh = geometry.box(SIDE, SIDE, SIDE, maxh=SIDE / 3)
    mesh.ngmesh.Save(str(folder / "cube.vol"))
    return folder / "cube.vol"


def run_model(path, out, capsys=None):
    code = main(["run", "model", "--config", str(path), "--out", str(out)])
    return code, json.loads((out / "summary.json").read_text()) if (out / "summary.json").exists() else None


def test_the_cube_as_a_model_file_is_free_swelling(tmp_path, cube_mesh, free_swelling):
    summary, history = free_swelling
    code, result = run_model(model_file(tmp_path, cube_mesh, summary), tmp_path / "out")
    assert code == 0 and result["status"] == "complete"
    model = read_csv(tmp_path / "out" / "timeseries.csv")
    np.testing.assert_allclose(model["t_s"], history["t"], rtol=1e-12)
    np.testing.assert_allclose(model["volume_ratio"], history["volume_ratio"], rtol=1e-10, atol=0)
    assert result["volume_ratio"] == pytest.approx(summary["stretch_fe"] ** 3, rel=1e-10)
    assert result["volume_m3"] == pytest.approx(result["volume_ratio"] * SIDE**3, rel=1e-9)
    assert result["volume_ratio"] > 1.01  # it swelled: the comparison is not of two resting states
    assert result["solvent_mol"] > 0 and result["membranes"] == []
    assert (tmp_path / "out" / "model.png").stat().st_size > 0 and (tmp_path / "out" / "fields.pvd").exists()


def test_a_millimetre_mesh_with_unit_mm_is_the_metre_mesh(tmp_path, cube_mesh, free_swelling):
    summary, _ = free_swelling
    import netgen.meshing

    mm = netgen.meshing.Mesh()
    mm.Load(str(cube_mesh))
    mm.Scale(1e3)
    mm.Save(str(tmp_path / "cube_mm.vol"))
    results = []
    for name, mesh, unit in (("m", cube_mesh, "m"), ("mm", tmp_path / "cube_mm.vol", "mm")):
        folder = tmp_path / name
        folder.mkdir()
        results.append(run_model(model_file(folder, mesh, summary, unit=unit), folder / "out")[1])
    metres, millimetres = results
    for key in ("volume_m3", "volume_ratio", "solvent_mol"):
        assert millimetres[key] == pytest.approx(metres[key], rel=1e-10), key


def error_of(tmp_path, capsys, path):
    code = main(["run", "model", "--config", str(path), "--out", str(tmp_path / "out"), "--force"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err[-1].startswith("gelsurf: error: ")
    return err[-1]


def test_rigid_body_freedom_is_named(tmp_path, capsys, cube_mesh, free_swelling):
    summary, _ = free_swelling
    message = error_of(tmp_path, capsys, model_file(tmp_path, cube_mesh, summary, drop=("zmin",)))
    assert "can move as a rigid body (translation along z)" in message
    message = error_of(tmp_path, capsys, model_file(tmp_path, cube_mesh, summary, drop=("xmin", "ymin", "zmin")))
    for motion in ("translation along x", "translation along y", "translation along z", "rotation about the x axis",
                   "rotation about the y axis", "rotation about the z axis"):
        assert motion in message


@pytest.mark.parametrize("change, expected", [
    (lambda t: t.replace("[materials.default]", "[materials.gel]"),
     "region 'default' of the mesh has no material: add [materials.default] (the mesh's regions: default)"),
    (lambda t: t + "[materials.shell]\nG = 1e4\n",
     "materials.shell: the mesh has no region 'shell' (its regions: default)"),
    (lambda t: t.replace('on = "xmin"', 'on = "left"'), "names boundary 'left', which the mesh does not have"),
    (lambda t: t + '[[bc]]\ntype = "flux"\non = "xmax"\nq = 1e-6\n',
     "boundary 'xmax' is in bc.4 and bc.5: bath and flux cannot both hold"),
    (lambda t: t.replace('axis = "x"', ""), "bc.1: a symmetry condition needs bc.1.axis"),
    (lambda t: t.replace('axis = "y"', 'axis = "y"\nmu_e = -20.0'), "bc.2.mu_e: a symmetry condition takes no mu_e"),
    (lambda t: t.replace('type = "symmetry"', 'type = "roller"', 1),
     "bc.1.type = 'roller' is not allowed: must be one of"),
    (lambda t: t.replace('unit = "m"', 'unit = "inch"'),
     "mesh.unit = 'inch' is not allowed: must be one of 'm', 'mm', 'um'"),
    (lambda t: t.replace("[materials.default]", "[materials.default]\nGG = 1.0"),
     "unknown key 'materials.default.GG'; did you mean 'materials.default.G'?"),
    (lambda t: t.replace("cube.vol", "absent.vol"), "absent.vol does not exist"),
    (lambda t: t.replace("[time]", "[probe.far]\npoint = [2e-3, 0, 0]\n[time]"),
     "probe.far.point = [0.002, 0.0, 0.0]: the point lies outside the mesh"),
    (lambda t: t + '[solute.drug]\nD = 1e-12\nk = 1e-6\n',
     "solute.drug: a solute is released through the membranes (eq:drugflux), and the model has no [[membrane]]"),
    (lambda t: t.replace("[time]", '[[bc]]\ntype = "friction"\non = "front"\naxis = "x"\nforward = 1.0\n[time]'),
     "bc.5: a friction condition needs bc.5.backward"),
    (lambda t: t.replace("[time]", '[[bc]]\ntype = "friction"\non = "front"\naxis = "x"\nforward = 1.0\n'
                                   'backward = -1.0\n[time]'),
     "bc.5.backward = -1.0: expected a number >= 0 (N/m), or inf"),
    (lambda t: t.replace("[time]", '[[bc]]\ntype = "edge_support"\non = "front"\naxis = "z"\n[time]'),
     "EdgeSupport names edge 'front', which the mesh does not have"),
    (lambda t: t.replace("outputs = 6", "outputs = [100.0, 50.0]"),
     "time.outputs = [100.0, 50.0]: the times must increase"),
    (lambda t: t.replace("outputs = 6", "outputs = [100.0, 2000.0]"),
     "time.outputs: 2000.0 s is after time.t_end = 1500.0 s"),
])
def test_each_bad_model_file_is_one_clear_error(tmp_path, capsys, cube_mesh, free_swelling, change, expected):
    path = model_file(tmp_path, cube_mesh, free_swelling[0])
    path.write_text(change(path.read_text()))
    assert expected in error_of(tmp_path, capsys, path)


def test_the_mesh_file_is_found_beside_the_model_file(tmp_path, capsys, cube_mesh, free_swelling):
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "cube.vol").write_bytes(cube_mesh.read_bytes())
    path = model_file(tmp_path / "models", "cube.vol", free_swelling[0])
    path.write_text(path.read_text().replace("t_end = 1500.0", "t_end = 20.0"))
    code, result = run_model(path, tmp_path / "out")
    assert code == 0 and result["mesh"]["file"] == str(tmp_path / "models" / "cube.vol")


@pytest.mark.parametrize("coated, edges", [(0, False), (1, False), pytest.param(2, False, marks=pytest.mark.slow),
                                           pytest.param(0, True, marks=pytest.mark.slow)])
def test_a_gmsh_sphere_swells_freely_to_the_equilibrium_stretch(tmp_path, coated, edges):
    """A ball's octant (curved face, Gmsh 4.1) in a new bath ends at `eq:chemeq2`'s stretch, also when
    coated with a membrane of its own material (which then swells as the body does) or with two (the
    second, thicker and slower, on the plane z = 0, where it meets the first at an edge), and also when held
    by its edges instead of two of its symmetry planes: the x and y axes supported along z, the z axis
    in friction along x (1e3 N/m, a hundred times G R: it sticks, and homogeneous swelling moves no point
    of an axis off it).  Held by its edges, or with the second membrane, it settles more slowly than the
    symmetric ball (its probes were still 1.5e-5 off at 4 consolidation times): it runs for 6."""
    import functools

    from test_mesh_files import gmsh_file, sphere_octant

    from gelsurf.equilibrium import bath_potential, swelling_stretch
    from gelsurf.linear_poroelasticity import consolidation_coefficient

    gmsh_file(tmp_path / "octant.msh", functools.partial(sphere_octant, axes=edges), h=0.5)  # radius 1 mm: "mm"
    G, chi, lambda_o, omega, D, T = 1e4, 0.2, 1.5, 6e-5, 1e-9, 298.0
    mu0 = float(bath_potential(lambda_o, G=G, chi=chi, omega=omega, T=T))
    mu1 = -50.0
    tau = (1e-3) ** 2 / consolidation_coefficient(G=G, chi=chi, lambda_o=lambda_o, omega=omega, D=D, T=T)
    membrane = "".join(f'[[membrane]]\non = "{on}"\nGs = {G}\nchi_s = {chi}\nh = {h}\nDs = {Ds}\n'
                       for on, h, Ds in [("surface", 1e-5, D), ("zsym", 3e-5, 0.1 * D)][:coated])
    symmetry = "".join(f'[[bc]]\ntype = "symmetry"\non = "{a}sym"\naxis = "{a}"\n' for a in ("y" if edges else "xyz"))
    if edges:
        symmetry += "".join(f'[[bc]]\ntype = "edge_support"\non = "{a}axis"\naxis = "z"\n' for a in "xy")
        symmetry += '[[bc]]\ntype = "friction"\non = "zaxis"\naxis = "x"\nforward = 1e3\nbackward = 1e3\n'

    (tmp_path / "ball.toml").write_text(
        f'[mesh]\nfile = "octant.msh"\nunit = "mm"\n[materials.gel]\nG = {G}\nchi = {chi}\nlambda_o = {lambda_o}\n'
        f"omega = {omega}\nD = {D}\n{membrane}{symmetry}"
        f'[[bc]]\ntype = "bath"\non = "surface"\nmu_e = {{ kind = "exponential", start = {mu0!r}, end = {mu1}, '
        f"tau = {0.1 * tau!r} }}\n[probe.pole]\npoint = [0, 0, 1]\n[probe.inside]\npoint = [0.3, 0.2, 0.1]\n"
        f"[time]\nt_end = {(6 if edges or coated == 2 else 4) * tau!r}\ndt_initial = {1e-3 * tau!r}\noutputs = 10\n")
    code, result = run_model(tmp_path / "ball.toml", tmp_path / "out")
    assert code == 0
    target = swelling_stretch(mu1, G=G, chi=chi, lambda_o=lambda_o, omega=omega, T=T)
    assert target > 1.05  # a real swelling
    assert result["volume_ratio"] ** (1 / 3) == pytest.approx(target, rel=1e-6)
    assert result["mu_e_reference"] == pytest.approx(mu0, rel=1e-12)
    # the probes: homogeneous swelling u = (lambda - 1) x, mu = mu_e, J = lambda^3 (x in mm, u in m)
    probes = {k: v[-1] for k, v in read_csv(tmp_path / "out" / "timeseries.csv").items()}
    for name, point in (("pole", (0, 0, 1)), ("inside", (0.3, 0.2, 0.1))):
        for axis, x in zip("xyz", point):
            assert probes[f"{name}_u_{axis}"] == pytest.approx((target - 1) * x * 1e-3, rel=1e-5, abs=1e-12)
        assert probes[f"{name}_mu"] == pytest.approx(mu1, rel=1e-5)
        assert probes[f"{name}_J"] == pytest.approx(target**3, rel=1e-5)
    assert [m["on"] for m in result["membranes"]] == ["surface", "zsym"][:coated]
    for membrane_result in result["membranes"]:
        # its thickness follows the body's stretch: the same material, free in the same bath
        assert membrane_result["thickness_stretch_mean"] == pytest.approx(target, rel=1e-4)


EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize("example, volume", [("coated-sphere/sphere.toml", np.pi / 6 * 1e-9),
                                             ("drug-capsule/capsule.toml", np.pi * (1.5 + 2 / 3) * 1e-9)])
def test_each_example_is_a_valid_model(example, volume):
    """examples/: each mesh has the names its model file uses, every region a material, and no
    rigid-body freedom (the checks `gelsurf run model` makes before the first step); its volume is
    the shape's (the octant of a 1 mm ball, ...)."""
    from gelsurf.scenarios import model

    setup = model.build(load_config(model.SCHEMA, EXAMPLES / example))
    assert setup.problem.volume() == pytest.approx(volume, rel=0.02)


def test_a_flux_condition_brings_in_its_solvent(tmp_path, cube_mesh, free_swelling):
    """Solvent balance: an inflow q on the face xmax (area A), the rest of the boundary impermeable,
    adds q A t to the gel."""
    q = 1e-6  # mol/(m^2 s)
    path = model_file(tmp_path, cube_mesh, free_swelling[0], drop=("xmax|ymax|zmax",))
    path.write_text(path.read_text().replace("[time]", f'[[bc]]\ntype = "flux"\non = "xmax"\nq = {q}\n\n[time]')
                    .replace("t_end = 1500.0", "t_end = 200.0"))
    code, _ = run_model(path, tmp_path / "out")
    assert code == 0
    history = read_csv(tmp_path / "out" / "timeseries.csv")
    gained = history["solvent_mol"][-1] - history["solvent_mol"][0]
    assert gained == pytest.approx(q * SIDE**2 * (history["t_s"][-1] - history["t_s"][0]), rel=1e-8)
    assert history["volume_ratio"][-1] > history["volume_ratio"][0]  # the solvent swells the cube


@pytest.mark.parametrize("table, expected", [
    ('type = "traction"\non = "xmax"\ntraction = [1e3, 0, 0]\n'
     'scale = { kind = "linear", t = [0, 100], value = [0, 1] }',
     lambda c: c.boundary == "xmax" and c.vector == (1e3, 0.0, 0.0) and c.scale(50.0) == pytest.approx(0.5)),
    ('type = "clamp"\non = "zmin"', lambda c: type(c).__name__ == "Clamp" and c.boundary == "zmin"),
    ('type = "bath"\non = "top"', lambda c: type(c).__name__ == "Bath" and c.mu_e(1e9) == -40.0),
    ('type = "edge_support"\non = "bottom_edge"\naxis = "z"',
     lambda c: type(c).__name__ == "EdgeSupport" and (c.edge, c.axis) == ("bottom_edge", "z")),
    ('type = "friction"\non = "front"\naxis = "x"\nforward = 0.5\nbackward = inf\nviscosity = 2.0',
     lambda c: type(c).__name__ == "DirectionalFriction" and (c.edge, c.axis, c.forward, c.backward, c.viscosity)
     == ("front", "x", 0.5, float("inf"), 2.0)),
    ('type = "edge_bath"\non = "rim"\nmu_e = -10.0', lambda c: type(c).__name__ == "EdgeBath" and c.mu_e(0) == -10.0),
    ('type = "edge_flux"\non = "rim"\nq = 1e-9', lambda c: type(c).__name__ == "EdgeFlux" and c.q(0) == 1e-9),
])
def test_each_condition_maps_to_its_python_condition(tmp_path, cube_mesh, free_swelling, table, expected):
    """A [[bc]] of each kind becomes its :mod:`gelsurf.boundary` condition; a bath without mu_e
    holds the reference bath (here given as -40 J/mol)."""
    from gelsurf.scenarios import model

    path = tmp_path / "bc.toml"
    path.write_text(f'[mesh]\nfile = "{cube_mesh}"\n[materials.default]\n[[bc]]\n{table}\n[time]\nt_end = 1.0\n')
    (condition,) = model.conditions(load_config(model.SCHEMA, path), -40.0)
    assert expected(condition)
