"""``gelsurf fit``: a model file's constants fitted to its timeseries.csv columns with the exact
Jacobian (gelsurf.calibration)."""

import csv
import json

import numpy as np
import pytest

from gelsurf import geometry
from gelsurf.calibration import ModelRun, read_target
from gelsurf.cli import main

TRUE = {"materials.default.chi": 0.3, "materials.default.D": 2e-9, "materials.default.G": 1e4}
TIMES = [20.0 * k for k in range(1, 11)]
# a coarse 1/8 cube in a bath that jumps at t = 0 (a definite jump: the first step is the same
# for every chi near the truth) and rises further; fixed 10 s steps (dt_max), so that the runs
# of the differences take the same steps
MODEL = ('[mesh]\nfile = "cube.vol"\n[materials.default]\nchi = 0.3\nD = 2e-9\n'
         + "".join(f'[[bc]]\ntype = "symmetry"\non = "{a}min"\naxis = "{a}"\n' for a in "xyz")
         + '[[bc]]\ntype = "bath"\non = "xmax|ymax|zmax"\n'
         + 'mu_e = {kind = "exponential", start = -60.0, end = -30.0, tau = 20.0}\n'
         + f"[time]\nt_end = 200.0\ndt_initial = 10.0\ndt_max = 10.0\noutputs = {TIMES!r}\n")


@pytest.fixture(scope="module")
def cube(tmp_path_factory):
    """The model file, and the timeseries.csv of its run at the true constants."""
    folder = tmp_path_factory.mktemp("fit")
    geometry.box(1e-3, 1e-3, 1e-3, maxh=5e-4).ngmesh.Save(str(folder / "cube.vol"))
    (folder / "cube.toml").write_text(MODEL)
    assert main(["run", "model", "--config", str(folder / "cube.toml"), "--out", str(folder / "truth")]) == 0
    with open(folder / "truth" / "timeseries.csv", newline="") as fh:
        truth = {k: np.array([float(r[k]) for r in rows]) for rows in [list(csv.DictReader(fh))] for k in rows[0]}
    return folder, truth


def _target(path, truth, columns, noise=0.0):
    """A target CSV of ``columns`` of the true run, each value times (1 + noise N(0, 1)) (seeded)."""
    rng = np.random.default_rng(7)
    data = {k: truth[k] * (1 + noise * rng.standard_normal(truth[k].size)) for k in columns}
    with open(path, "w") as fh:
        fh.write(",".join(["t_s", *columns]) + "\n")
        for i, t in enumerate(truth["t_s"]):
            fh.write(",".join([repr(float(t)), *(repr(float(data[k][i])) for k in columns)]) + "\n")
    return path


def test_the_jacobian_of_a_model_files_columns_equals_central_differences(cube):
    """d(volume ratio)/d and d(solvent)/d chi, D and G of the model file, against central
    differences of whole runs (relative step 1e-4: the step study of docs/sensitivity_check.json)."""
    folder, truth = cube
    target = _target(folder / "exact.csv", truth, ["volume_ratio", "solvent_mol"])
    times, _ = read_target(target, ["volume_ratio", "solvent_mol"])
    assert times.tolist() == TIMES
    keys = list(TRUE)
    run = ModelRun(folder / "cube.toml", [], keys, ["body.chi", "body.D", "body.G"], times,
                   {"volume_ratio": 1.0, "solvent_mol": 1e5})
    x = np.array([TRUE[k] for k in keys])
    predicted, jacobian = run(x)
    assert predicted[:10] == pytest.approx(truth["volume_ratio"], rel=1e-12)  # the steps of gelsurf run
    errors = []
    for j in range(len(keys)):
        h = 1e-4 * x[j]
        up, down = x.copy(), x.copy()
        up[j] += h
        down[j] -= h
        central = (run(up)[0] - run(down)[0]) / (2 * h)
        errors.append(float(np.max(np.abs(jacobian[:, j] - central)) / np.max(np.abs(central))))
    assert max(errors) <= 1e-6, dict(zip(keys, errors))


def test_fit_gives_back_chi_and_d_of_a_noisy_volume_history_with_intervals_holding_them(cube, tmp_path):
    """chi and D from a volume history with 1e-4 relative noise, started 17 % and 50 % off: within
    0.1 %, inside 95 % intervals; fit.json and fit.png written."""
    folder, truth = cube
    target = _target(tmp_path / "target.csv", truth, ["volume_ratio"], noise=1e-4)
    out = tmp_path / "fit"
    assert main(["fit", "model", "--config", str(folder / "cube.toml"), "--vary", "materials.default.chi=0:0.6",
                 "--vary", "materials.default.D=1e-10:1e-8", "--start", "materials.default.chi=0.25",
                 "--start", "materials.default.D=3e-9", "--objective", "fit:volume_ratio", "--target", str(target),
                 "--out", str(out)]) == 0
    result = json.loads((out / "fit.json").read_text())
    for key in ("materials.default.chi", "materials.default.D"):
        found = result["parameters"][key]
        assert found["value"] == pytest.approx(TRUE[key], rel=1e-3)
        low, high = found["interval"]
        assert low < TRUE[key] < high
        assert 0 < found["standard_error"] < 1e-2 * TRUE[key]
    assert result["warning"] is None and len(result["singular_values_relative"]) == 2
    assert result["sensitivity_names"] == {"materials.default.chi": "body.chi", "materials.default.D": "body.D"}
    fitted = np.array(result["columns"]["volume_ratio"]["fitted"])
    assert fitted == pytest.approx(truth["volume_ratio"], rel=1e-3)
    assert (out / "fit.png").stat().st_size > 0


def test_fit_names_g_and_omega_as_undetermined_by_a_volume_history(cube, tmp_path):
    """G and the molar volume enter the swelling only through their product: with chi and D
    known, the fit of both to one volume history (from the model file's values) names the
    combination it cannot separate, and gives them no error (null in fit.json)."""
    folder, truth = cube
    target = _target(tmp_path / "target.csv", truth, ["volume_ratio"], noise=1e-4)
    out = tmp_path / "fit"
    assert main(["fit", "model", "--config", str(folder / "cube.toml"), "--vary", "materials.default.G=1e3:1e5",
                 "--vary", "materials.default.omega=1e-5:1e-3", "--objective", "fit:volume_ratio", "--target",
                 str(target), "--out", str(out)]) == 0
    result = json.loads((out / "fit.json").read_text())
    assert result["warning"] and "do not determine" in result["warning"]
    (combination,) = result["undetermined"]
    assert set(combination) == {"materials.default.G", "materials.default.omega"}
    assert combination["materials.default.G"] == pytest.approx(-combination["materials.default.omega"], rel=0.05)
    for key in combination:
        assert result["parameters"][key]["standard_error"] is None


@pytest.mark.parametrize("scenario, given, message", [
    ("model", {"--objective": "fit:displacement"}, "not a column gelsurf fit differentiates"),
    ("model", {"--objective": "volume_ratio"}, "expected fit:COLUMN"),
    ("model", {"--vary": "time.t_end=100:300"}, "not a constant that gelsurf fit differentiates"),
    ("model", {"--vary": "materials.default.mobility=0:1"}, "not a number key"),
    ("model", {"--vary": "bc.4.q=0:1"}, "is not a flux"),
    ("model", {"--weight": "volume_ratio=-1"}, "--weight"),
    ("model", {"--start": "materials.default.chi=0.9"}, "within [0, 0.6]"),
    ("model", {"--confidence": "1.5"}, "--confidence"),
    ("model", {"--target": "missing.csv"}, "missing.csv"),
    ("drug-release", {}, "differentiates model files"),
])
def test_bad_fit_requests_are_one_clear_error(cube, tmp_path, capsys, scenario, given, message):
    folder, truth = cube
    args = {"--config": str(folder / "cube.toml"), "--objective": "fit:volume_ratio",
            "--target": str(_target(tmp_path / "target.csv", truth, ["volume_ratio"])),
            "--vary": "materials.default.chi=0:0.6", "--out": str(tmp_path / "f")}
    args.update({k: str(tmp_path / v) if k == "--target" else v for k, v in given.items()})
    assert main(["fit", scenario, *(x for kv in args.items() for x in kv)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "f" / "fit.json").exists()


def test_a_bath_at_the_reference_state_is_refused_when_the_constants_move_it(cube, tmp_path, capsys):
    folder, truth = cube
    (tmp_path / "cube.vol").write_bytes((folder / "cube.vol").read_bytes())
    (tmp_path / "ref.toml").write_text(MODEL.replace('mu_e = {kind = "exponential", start = -60.0, end = -30.0, '
                                                     'tau = 20.0}\n', ""))
    target = _target(tmp_path / "target.csv", truth, ["volume_ratio"])
    assert main(["fit", "model", "--config", str(tmp_path / "ref.toml"), "--vary", "materials.default.chi=0:0.6",
                 "--objective", "fit:volume_ratio", "--target", str(target), "--out", str(tmp_path / "f")]) == 2
    assert "bc.4: a bath without mu_e holds the reference bath" in capsys.readouterr().err
