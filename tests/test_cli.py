"""The command line: algebraic answers, the run contract, and one-line errors with exit 2."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from gelsurf import direct
from gelsurf.cli import main
from gelsurf.config import Field, Schema
from gelsurf.errors import ConvergenceError

SRC = str(Path(__file__).resolve().parents[1] / "src")


def gelsurf(*args):
    """Run ``python -m gelsurf.cli ARGS`` in a fresh interpreter."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([SRC, os.environ.get("PYTHONPATH", "")]))
    return subprocess.run([sys.executable, "-m", "gelsurf.cli", *args], capture_output=True, text=True, env=env)


def run_json(capsys, *args):
    assert main([*args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def assert_one_line_error(capsys, argv, pattern):
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("gelsurf: error: "), captured.err
    assert re.search(pattern, lines[0]), lines[0]


# --- equilibrium / bilayer ----------------------------------------------------------------------


def test_equilibrium_round_trip(capsys):
    pytest.importorskip("gelsurf.equilibrium")
    forward = run_json(capsys, "equilibrium", "--lambda-o", "1.5")
    assert forward["mu_e"] < 0 and forward["G"] == 1e4 and forward["omega"] == 6e-5
    back = run_json(capsys, "equilibrium", "--mu-e", repr(forward["mu_e"]))
    assert back["lambda_o"] == pytest.approx(1.5, rel=1e-10)
    both = run_json(capsys, "equilibrium", "--mu-e", repr(forward["mu_e"]), "--lambda-o", "1.5")
    assert both["lambda"] == pytest.approx(1.0, rel=1e-10)


def test_equilibrium_plain_table_has_units(capsys):
    pytest.importorskip("gelsurf.equilibrium")
    assert main(["equilibrium", "--lambda-o", "1.5", "--G", "2e4"]) == 0
    out = capsys.readouterr().out
    assert "J/mol" in out and "Pa" in out and "20000" in out
    assert next(line for line in out.splitlines() if line.startswith("mu_e")).endswith("<- computed")


def test_bilayer_rows_per_chi_s(capsys):
    pytest.importorskip("gelsurf.bilayer")
    result = run_json(capsys, "bilayer", "--chi-s", "0.2,0.4")
    assert [r["chi_s"] for r in result["rows"]] == [0.2, 0.4]
    same, hot = result["rows"]
    assert same["Lambda_o"] == pytest.approx(1.0) and same["kappa"] == pytest.approx(0.0, abs=1e-9)
    assert hot["lambda_fs"] < 1 and hot["kappa"] != 0
    assert result["lambda_o"] == pytest.approx(result["lambda_so"])  # same material at chi_s_ref
    given = run_json(capsys, "bilayer", "--chi-s", "0.3", "--lambda-o", "1.5", "--lambda-so", "1.6")
    assert (given["lambda_o"], given["lambda_so"]) == (1.5, 1.6)
    assert main(["bilayer", "--chi-s", "0.3"]) == 0
    assert "kappa [1/m]" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, pattern",
    [
        (["equilibrium", "--G", "-1", "--mu-e", "0"], r"--G = -1\.0 is out of range: must be > 0 Pa"),
        (["equilibrium", "--lambda-o", "1"], r"--lambda-o = 1\.0 is out of range: must be > 1"),
        (["equilibrium", "--lambda-o", "0.9"], r"--lambda-o = 0\.9 is out of range"),
        (["equilibrium", "--T", "nan", "--mu-e", "0"], r"--T = nan is not a finite number"),
        (["equilibrium", "--lambda-o", "big"], r"argument --lambda-o: 'big' is not a number"),
        (["equilibrium"], r"give --lambda-o .* --mu-e"),
        (["bilayer", "--chi-s", "0.2,x"], r"argument --chi-s: '0\.2,x' is not a number"),
        (["bilayer", "--beta", "1"], r"--beta = 1\.0 is out of range: must be in \(0, 1\)"),
        (["frobnicate"], r"invalid choice: 'frobnicate'"),
        (["run", "x", "--mesh", "huge"], r"argument --mesh: invalid choice: 'huge'"),
        (["run", "x", "--checkpoint-every", "-1"], r"argument --checkpoint-every: '-1' is not a whole number >= 0"),
    ],
)
def test_bad_flags_one_line_exit_2(capsys, argv, pattern):
    assert_one_line_error(capsys, argv, pattern)


def test_subprocess_error_has_no_traceback():
    for args, pattern in ((["equilibrium", "--G", "-1", "--mu-e", "0"], "--G = -1.0"),
                          (["run", "no-such-scenario"], "scenario")):
        proc = gelsurf(*args)
        assert proc.returncode == 2
        assert proc.stderr.startswith("gelsurf: error: ") and pattern in proc.stderr
        assert len(proc.stderr.splitlines()) == 1 and "Traceback" not in proc.stderr


def test_python_dash_m_gelsurf():
    env = dict(os.environ, PYTHONPATH=SRC)
    proc = subprocess.run([sys.executable, "-m", "gelsurf", "--help"], capture_output=True, text=True, env=env)
    assert proc.returncode == 0 and "equilibrium" in proc.stdout and "run" in proc.stdout


# --- run: against a fake scenario registry --------------------------------------------------


class FakeScenario:
    name = "fake"
    schema = Schema([
        Field("body.G", default=1e4, unit="Pa", low=0, low_open=True, doc="shear modulus"),
        Field("time.steps", int, default=3, low=1, doc="steps"),
    ])

    def __init__(self, error=None):
        self.error = error
        self.calls = []

    def run(self, config, out, options):
        self.calls.append((config, options.mesh))
        out.write_csv("timeseries.csv", {"step": list(range(config["time"]["steps"]))})
        if self.error is not None:
            raise self.error
        return {"dofs": 42, "headline": 2 * config["body"]["G"]}


@pytest.fixture
def fake(use_scenarios):
    scenario = FakeScenario()
    use_scenarios(fake=scenario)
    return scenario


def test_run_writes_complete_summary(fake, tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[body]\nG = 2e4\n[time]\nsteps = 5\n")
    out = tmp_path / "res"
    argv = ["run", "fake", "--config", str(cfg), "--set", "body.G=3e4", "--out", str(out), "--mesh", "coarse"]
    assert main(argv) == 0
    assert fake.calls == [({"body": {"G": 3e4}, "time": {"steps": 5}}, "coarse")]
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "complete" and s["headline"] == 6e4 and s["dofs"] == 42
    assert s["scenario"] == "fake" and s["mesh_level"] == "coarse"
    assert s["parameters"] == {"body": {"G": 3e4}, "time": {"steps": 5}}
    small, pardiso, dense = direct.small_factorisation()
    assert s["linear_solver"] == {"requested": "auto", "factorisation": direct.default_inverse(),
                                  "small_factorisation": small, "small_max_free_dofs": max(pardiso, dense)}
    assert (out / "timeseries.csv").read_text().splitlines() == ["step", "0", "1", "2", "3", "4"]
    assert str(out) in capsys.readouterr().out


def test_run_default_out_folder(fake, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "fake"]) == 0
    assert json.loads((tmp_path / "fake-output" / "summary.json").read_text())["status"] == "complete"


def test_run_existing_result_needs_force(fake, tmp_path, capsys):
    out = str(tmp_path / "res")
    assert main(["run", "fake", "--out", out]) == 0
    capsys.readouterr()
    assert_one_line_error(capsys, ["run", "fake", "--out", out], r"already holds a result .*--force")
    assert main(["run", "fake", "--out", out, "--force", "--set", "time.steps=2"]) == 0
    assert len(fake.calls) == 2


def test_run_help_config(fake, capsys):
    assert main(["run", "fake", "--help-config"]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.startswith("body.G"))
    assert row.split() == ["body.G", "10000", "Pa", ">", "0", "shear", "modulus"]
    assert "time.steps" in out
    assert fake.calls == []


@pytest.mark.parametrize(
    "argv, pattern",
    [
        (["run", "fak"], r"unknown scenario 'fak'; did you mean 'fake'\? available: fake"),
        (["run", "fake", "--set", "body.g=1"], r"unknown key 'body\.g'; did you mean 'body\.G'\?"),
        (["run", "fake", "--set", "body.G=-2"], r"body\.G = -2\.0 is out of range: must be > 0 Pa"),
        (["run", "fake", "--set", "time.steps=1.5"], r"time\.steps = 1\.5 has the wrong type"),
        (["run", "fake", "--config", "missing.toml"], r"cannot read config file 'missing\.toml'"),
    ],
)
def test_run_bad_input_one_line_exit_2_nothing_written(fake, tmp_path, monkeypatch, capsys, argv, pattern):
    monkeypatch.chdir(tmp_path)
    assert_one_line_error(capsys, argv, pattern)
    assert list(tmp_path.iterdir()) == [] and fake.calls == []


def test_run_bad_toml_names_file(fake, tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[body\nG = 1\n")
    assert_one_line_error(capsys, ["run", "fake", "--config", str(cfg)], r"'.*bad\.toml' is not valid TOML: .*line 1")


def test_run_user_error_marks_failed(fake, tmp_path, capsys):
    fake.error = ConvergenceError("time step 7 did not converge after 5 cuts")
    out = tmp_path / "res"
    assert_one_line_error(capsys, ["run", "fake", "--out", str(out)], r"time step 7 did not converge")
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and "time step 7" in s["reason"] and s["scenario"] == "fake"


def test_run_bug_propagates_and_marks_failed(fake, tmp_path):
    fake.error = RuntimeError("internal")
    out = tmp_path / "res"
    with pytest.raises(RuntimeError, match="internal"):
        main(["run", "fake", "--out", str(out)])
    assert json.loads((out / "summary.json").read_text())["reason"] == "RuntimeError: internal"


def test_run_interrupt_exit_130(fake, tmp_path, capsys):
    fake.error = KeyboardInterrupt()
    out = tmp_path / "res"
    assert main(["run", "fake", "--out", str(out)]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert json.loads((out / "summary.json").read_text())["reason"] == "interrupted"


def test_resume_of_a_scenario_without_checkpoints_is_refused(fake, tmp_path, capsys):
    assert_one_line_error(capsys, ["run", "fake", "--resume", str(tmp_path)], r"scenario 'fake' writes no checkpoints")
    assert list(tmp_path.iterdir()) == [] and fake.calls == []


def test_run_without_scenarios_module(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "gelsurf.scenarios", None)
    assert_one_line_error(capsys, ["run", "fake"], r"no scenarios are installed")


# --- run --sweep: against the fake registry ---------------------------------------------------


def summary(path):
    return json.loads((path / "summary.json").read_text())


class ShapeScenario(FakeScenario):
    """FakeScenario with a string, a boolean and an array key, to sweep over."""

    schema = Schema([
        *FakeScenario.schema.fields.values(),
        Field("geometry.shape", str, default="cube", doc="shape"),
        Field("output.vtk", bool, default=True, doc="write VTK"),
        Field("load.times", "times", default=[0], parse=lambda value, key: tuple(value), doc="times"),
    ])


def test_sweep_runs_each_value_into_its_own_result(fake, tmp_path, capsys):
    out = tmp_path / "res"
    argv = ["run", "fake", "--set", "time.steps=2", "--set", "body.G=7", "--sweep", "body.G=1,2.5",
            "--out", str(out), "--mesh", "coarse"]
    assert main(argv) == 0
    # the swept value wins over an earlier --set of the same key; the other --set stays
    assert fake.calls == [({"body": {"G": 1.0}, "time": {"steps": 2}}, "coarse"),
                          ({"body": {"G": 2.5}, "time": {"steps": 2}}, "coarse")]
    for name, G in (("body.G=1", 1.0), ("body.G=2.5", 2.5)):
        run = summary(out / name)
        assert run["status"] == "complete" and run["headline"] == 2 * G
        assert run["parameters"] == {"body": {"G": G}, "time": {"steps": 2}}
        assert (out / name / "timeseries.csv").read_text().splitlines() == ["step", "0", "1"]
    sweep = summary(out)
    assert sweep["status"] == "complete" and sweep["scenario"] == "fake" and sweep["mesh_level"] == "coarse"
    assert sweep["sweep"] == {"key": "body.G", "values": [1.0, 2.5]}
    assert [(r["value"], r["directory"], r["headline"], r["dofs"]) for r in sweep["runs"]] == [
        (1.0, "body.G=1", 2.0, 42), (2.5, "body.G=2.5", 5.0, 42)]
    assert all("parameters" not in r and r["status"] == "complete" and r["files"] == ["timeseries.csv"]
               for r in sweep["runs"])
    stdout = capsys.readouterr().out
    assert str(out / "body.G=2.5") in stdout and "sweep over body.G complete (2 runs)" in stdout


def test_sweep_splits_strings_booleans_and_arrays(use_scenarios, tmp_path):
    scenario = ShapeScenario()
    use_scenarios(fake=scenario)
    cases = [
        ("geometry.shape='a,b',\"c/d\",disk", ["a,b", "c/d", "disk"],
         ["geometry.shape=a,b", "geometry.shape=c_d", "geometry.shape=disk"]),
        ("output.vtk=true,false", [True, False], ["output.vtk=true", "output.vtk=false"]),
        ("load.times=[1, 2],[3]", [[1, 2], [3]], ["load.times=[1, 2]", "load.times=[3]"]),
    ]
    for i, (spec, values, folders) in enumerate(cases):
        out = tmp_path / f"res{i}"
        scenario.calls.clear()
        assert main(["run", "fake", "--sweep", spec, "--out", str(out)]) == 0
        sweep = summary(out)
        assert sweep["sweep"]["values"] == values
        assert [r["directory"] for r in sweep["runs"]] == folders
        assert sorted(p.name for p in out.iterdir() if p.is_dir()) == sorted(folders)
        key, section = spec.split("=")[0], spec.split(".")[0]
        assert [config[section][key.split(".")[1]] for config, _ in scenario.calls] == (
            [tuple(v) for v in values] if key == "load.times" else values)  # parsed by the field


def test_default_sweep_used_without_sweep_flag(fake, tmp_path, capsys):
    fake.default_sweep = ("body.G", [1, 10])
    assert main(["run", "fake", "--out", str(tmp_path / "default")]) == 0
    assert [config["body"]["G"] for config, _ in fake.calls] == [1.0, 10.0]
    assert summary(tmp_path / "default")["sweep"] == {"key": "body.G", "values": [1.0, 10.0]}
    assert summary(tmp_path / "default" / "body.G=10")["headline"] == 20.0
    fake.calls.clear()
    assert main(["run", "fake", "--sweep", "time.steps=4", "--out", str(tmp_path / "given")]) == 0
    assert fake.calls == [({"body": {"G": 1e4}, "time": {"steps": 4}}, "default")]  # --sweep replaces it
    fake.calls.clear()
    assert main(["run", "fake", "--set", "body.G=3", "--out", str(tmp_path / "fixed")]) == 0
    assert [config["body"]["G"] for config, _ in fake.calls] == [3.0]  # --set of its key: one plain run
    assert "sweep" not in summary(tmp_path / "fixed") and summary(tmp_path / "fixed")["headline"] == 6.0
    capsys.readouterr()
    assert main(["run", "fake", "--help-config"]) == 0
    assert "default sweep (without --sweep): body.G = 1, 10" in capsys.readouterr().out


def test_sweep_combine_gets_the_runs_and_the_sweep_folder(fake, tmp_path):
    seen = []

    def combine(runs, out):
        seen.append(([r["headline"] for r in runs], out.path))
        out.write_csv("sweep.csv", {"G": [r["value"] for r in runs], "headline": [r["headline"] for r in runs]})
        return {"best": max(r["headline"] for r in runs)}

    fake.combine = combine
    out = tmp_path / "res"
    assert main(["run", "fake", "--sweep", "body.G=3,1,2", "--out", str(out)]) == 0
    assert seen == [([6.0, 2.0, 4.0], out)]
    sweep = summary(out)
    assert sweep["status"] == "complete" and sweep["best"] == 6.0 and sweep["files"] == ["sweep.csv"]
    assert [r["headline"] for r in sweep["runs"]] == [6.0, 2.0, 4.0]
    assert (out / "sweep.csv").read_text().splitlines() == ["G,headline", "3.0,6.0", "1.0,2.0", "2.0,4.0"]


@pytest.mark.parametrize(
    "argv, pattern",
    [
        (["--sweep", "body.g=1,2"], r"unknown key 'body\.g'; did you mean 'body\.G'\?"),
        (["--sweep", "body.G=1,-2"], r"body\.G = -2\.0 is out of range: must be > 0 Pa"),
        (["--sweep", "time.steps=2,1.5"], r"time\.steps = 1\.5 has the wrong type"),
        (["--sweep", "body.G="], r"--sweep body\.G: give at least one value"),
        (["--sweep", "body.G=1,,2"], r"--sweep body\.G=1,,2: empty value"),
        (["--sweep", "body.G=1,2,1.0"], r"--sweep body\.G: value 1\.0 is given twice"),
        (["--sweep", "body.G"], r"--sweep 'body\.G': expected KEY=V1,V2"),
        (["--sweep", "body.G=1", "--sweep", "time.steps=2"], r"give --sweep once"),
        (["--set", "body.G=-1", "--sweep", "time.steps=2,3"], r"body\.G = -1\.0 is out of range"),
    ],
)
def test_sweep_bad_input_one_line_exit_2_nothing_run(fake, tmp_path, monkeypatch, capsys, argv, pattern):
    monkeypatch.chdir(tmp_path)
    assert_one_line_error(capsys, ["run", "fake", *argv], pattern)
    assert list(tmp_path.iterdir()) == [] and fake.calls == []


def test_bad_default_sweep_value_exit_2_nothing_run(fake, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    fake.default_sweep = ("body.G", [1, 0])
    assert_one_line_error(capsys, ["run", "fake"], r"body\.G = 0\.0 is out of range")
    assert list(tmp_path.iterdir()) == [] and fake.calls == []


@pytest.mark.parametrize("error, reason", [
    (ConvergenceError("time step 3 did not converge"), "time step 3 did not converge"),
    (RuntimeError("internal"), "RuntimeError: internal"),
])
def test_a_failing_run_of_a_sweep_is_listed_and_a_bug_stops_it(fake, tmp_path, capsys, error, reason):
    """A run that fails for a reason of its own (a GelsurfError) is listed as failed and the
    sweep goes on, then ends failed naming it; a bug stops the sweep at that run."""
    plain_run = fake.run

    def run(config, out, options):
        if config["body"]["G"] == 2:
            raise error
        return plain_run(config, out, options)

    fake.run = run
    out = tmp_path / "res"
    argv = ["run", "fake", "--sweep", "body.G=1,2,3", "--out", str(out)]
    if isinstance(error, ConvergenceError):
        assert main(argv) == 2
        err = capsys.readouterr().err.splitlines()
        assert err[0] == "gelsurf: run body.G=2 failed: time step 3 did not converge"
        assert err[1].startswith("gelsurf: error: sweep over body.G: 1 of 3 runs failed (body.G=2;") and len(err) == 2
        sweep = summary(out)
        assert sweep["status"] == "failed" and sweep["reason"] == "1 of 3 runs failed: body.G=2"
        assert [(r["value"], r["status"]) for r in sweep["runs"]] == [(1.0, "complete"), (2.0, "failed"),
                                                                       (3.0, "complete")]
        assert sweep["runs"][1]["reason"] == reason
        assert summary(out / "body.G=3")["status"] == "complete"
        assert [c["body"]["G"] for c, _ in fake.calls] == [1.0, 3.0]
    else:
        with pytest.raises(RuntimeError, match="internal"):
            main(argv)
        sweep = summary(out)
        assert sweep["status"] == "failed" and sweep["reason"] == f"run body.G=2 failed: {reason}"
        assert [r["value"] for r in sweep["runs"]] == [1.0]
        assert not (out / "body.G=3").exists() and [c["body"]["G"] for c, _ in fake.calls] == [1.0]
    assert summary(out / "body.G=1")["status"] == "complete"
    assert summary(out / "body.G=2")["status"] == "failed" and summary(out / "body.G=2")["reason"] == reason


def test_sweep_existing_result_needs_force(fake, tmp_path, capsys):
    out = str(tmp_path / "res")
    assert main(["run", "fake", "--sweep", "body.G=1,2", "--out", out]) == 0
    capsys.readouterr()
    assert_one_line_error(capsys, ["run", "fake", "--sweep", "body.G=1,2", "--out", out],
                          r"already holds a result .*--force")
    assert len(fake.calls) == 2
    assert main(["run", "fake", "--sweep", "body.G=1,2", "--out", out, "--force"]) == 0
    assert len(fake.calls) == 4 and summary(Path(out))["status"] == "complete"


def test_run_help_mentions_sweep(capsys):
    assert main(["run", "--help"]) == 0
    assert "--sweep KEY=V1,V2,..." in capsys.readouterr().out


@pytest.mark.parametrize("scenario, setting, pattern", [
    ("free-swelling", "bath.mu_e=1e5", r"bath\.mu_e = 100000\.0 with .*body\.omega.*swell without bound"),
    ("free-swelling", "body.chi=1.33", r"body\.chi = 1\.33.*unstable"),
    ("drug-release", "onoff.switch_time=2e-224", r"onoff\.switch_time = 2e-224 s is too short"),
])
def test_physics_without_a_solution_names_the_keys(capsys, tmp_path, scenario, setting, pattern):
    """Inputs that pass the schema but admit no solution (found by tests/test_config_fuzz.py)
    are refused before any solve, naming the keys."""
    assert_one_line_error(capsys, ["run", scenario, "--set", setting, "--out", str(tmp_path / "out")], pattern)
