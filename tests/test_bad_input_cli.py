"""The command line's answers to bad or pointless requests: one ``gelsurf: error:`` line and exit 2
naming the flag, key or folder; a folder refused before its first time step that a corrected run
reuses; ``gelsurf status`` only on result folders; design.json's ``best`` by key; the help and the
documents saying what the commands do."""

import json
import os
import re
import subprocess
import sys
import types
from pathlib import Path

import pytest

from gelsurf.cli import main
from gelsurf.config import Field, Schema
from gelsurf.errors import ConfigError, ConvergenceError
from gelsurf.output import BEFORE_FIRST_STEP, LOCK, SUMMARY, ResultDir

ROOT = Path(__file__).resolve().parents[1]
CAPSULE = ROOT / "examples" / "drug-capsule" / "capsule.toml"
SHORT = ["--set", "time.t_end=100.0", "--set", "time.outputs=[50.0]"]  # the capsule for 100 s


def assert_one_line_error(capsys, argv, pattern):
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("gelsurf: error: "), captured.err
    assert re.search(pattern, lines[0]), lines[0]
    assert "Traceback" not in captured.err


def summary(folder):
    return json.loads((Path(folder) / SUMMARY).read_text())


class Resumable:
    """A resumable scenario of one "step": with ``refuse`` it raises that error before its step,
    with ``diverge`` after it (the step reported to its checkpoint hook)."""

    name = "fake"
    resumable = True
    schema = Schema([Field("body.G", default=1e4, unit="Pa", low=0, low_open=True, doc="shear modulus")])

    def __init__(self):
        self.refuse = self.diverge = None
        self.calls = 0

    def run(self, config, out, options):
        self.calls += 1
        if self.refuse is not None:
            raise self.refuse
        hook = out.checkpoints.hook(lambda: {})
        hook(types.SimpleNamespace(time=1.0), {"stats": {"steps": 1}})  # one accepted step, as integrate reports it
        if self.diverge is not None:
            raise self.diverge
        out.write_csv("timeseries.csv", {"t_s": [0.0, 1.0]})
        return {"headline": config["body"]["G"]}


@pytest.fixture
def fake(use_scenarios):
    scenario = Resumable()
    use_scenarios(fake=scenario)
    return scenario


# --- 1. --resume of a complete run -------------------------------------------------------------


def test_resume_of_a_complete_run_says_so(fake, tmp_path, capsys):
    out = tmp_path / "res"
    assert main(["run", "fake", "--out", str(out)]) == 0
    capsys.readouterr()
    assert_one_line_error(capsys, ["run", "fake", "--resume", str(out)],
                          rf"^gelsurf: error: '{re.escape(str(out))}' holds a complete run: nothing to resume")
    assert summary(out)["status"] == "complete" and fake.calls == 1


# --- 2. a run refused before its first step leaves a folder that a corrected run reuses ------------


def test_a_run_refused_before_its_first_step_can_be_rerun_without_force(fake, tmp_path, capsys):
    out = tmp_path / "res"
    fake.refuse = ConfigError("bc[2]: boundary 'nope' is not in the mesh")
    assert_one_line_error(capsys, ["run", "fake", "--out", str(out)], r"boundary 'nope' is not in the mesh")
    refused = summary(out)
    assert refused["status"] == "failed" and refused[BEFORE_FIRST_STEP] is True and refused["files"] == []
    assert main(["status", str(out)]) == 0
    assert "a new run may reuse the folder without --force" in capsys.readouterr().out
    fake.refuse = None
    assert main(["run", "fake", "--out", str(out)]) == 0  # corrected: no --force needed
    done = summary(out)
    assert done["status"] == "complete" and BEFORE_FIRST_STEP not in done and not (out / LOCK).exists()


def test_a_run_that_failed_after_a_step_still_needs_force(fake, tmp_path, capsys):
    out = tmp_path / "res"
    fake.diverge = ConvergenceError("time step 2 did not converge after 5 cuts")
    assert_one_line_error(capsys, ["run", "fake", "--out", str(out)], r"time step 2 did not converge")
    assert summary(out)["status"] == "failed" and BEFORE_FIRST_STEP not in summary(out)
    fake.diverge = None
    assert_one_line_error(capsys, ["run", "fake", "--out", str(out)],
                          r"already holds a result \(summary\.json, status failed\); use --force")
    assert main(["run", "fake", "--out", str(out), "--force"]) == 0


def test_the_lock_still_keeps_a_second_run_out_of_a_refused_folder(fake, tmp_path, capsys):
    out = tmp_path / "res"
    fake.refuse = ConfigError("refused")
    assert main(["run", "fake", "--out", str(out)]) == 2
    (out / LOCK).write_text(f"{os.getpid()}\n")  # a live process holds the folder
    fake.refuse = None
    capsys.readouterr()
    assert_one_line_error(capsys, ["run", "fake", "--out", str(out)], r"is in use by another gelsurf run \(pid \d+")
    assert summary(out)["status"] == "failed" and fake.calls == 1


def test_a_model_file_refused_by_the_pre_run_checks_is_rerun_without_force(tmp_path, capsys):
    out = tmp_path / "capsule"
    base = ["run", "model", "--config", str(CAPSULE), *SHORT, "--out", str(out)]
    assert_one_line_error(capsys, [*base, "--set", 'bc.3.on="side|nope"'],
                          r"Bath names boundary 'nope', which the mesh does not have \(it has: axis, end, side, zsym\)")
    assert summary(out)[BEFORE_FIRST_STEP] is True
    assert main(base) == 0
    assert summary(out)["status"] == "complete"


# --- 3. gelsurf status on a folder that is no result folder -----------------------------------


def complete_run(folder, **info):
    with ResultDir(folder, info=info) as out:
        out.complete({})


def test_status_of_a_folder_holding_results_but_none_of_its_own_is_refused(tmp_path, capsys):
    for name in ("a", "b"):
        complete_run(tmp_path / name)
    (tmp_path / "c").mkdir()
    assert_one_line_error(capsys, ["status", str(tmp_path)],
                          rf"'{re.escape(str(tmp_path))}' is not a gelsurf result folder: it has no summary\.json "
                          r"\(of its sub-folders, a, b hold a result: give one of them")


def test_status_lists_the_sub_folders_of_a_sweep_only(tmp_path, capsys):
    run = tmp_path / "run"
    complete_run(run)
    complete_run(run / "inner")  # a result inside a plain run's folder is not one of its runs
    assert main(["status", str(run)]) == 0
    assert [line.split(": ")[0] for line in capsys.readouterr().out.splitlines()] == [str(run)]
    sweep = tmp_path / "sweep"
    complete_run(sweep, sweep={"key": "body.G", "values": [1.0, 2.0]})
    for name in ("body.G=1.0", "body.G=2.0", "other"):
        complete_run(sweep / name)
    assert main(["status", str(sweep)]) == 0
    assert [line.split(": ")[0] for line in capsys.readouterr().out.splitlines()] == [
        str(sweep), str(sweep / "body.G=1.0"), str(sweep / "body.G=2.0")]


def test_status_of_a_design_lists_its_evaluations(tmp_path, capsys):
    design = tmp_path / "design"
    design.mkdir()
    assert_one_line_error(capsys, ["status", str(design)], r"not a gelsurf result folder: neither it nor a sub-folder")
    (design / "design_request.json").write_text("{}")
    assert_one_line_error(capsys, ["status", str(design)], r"is a design folder with no evaluation yet")
    for name in ("h1", "h2"):
        complete_run(design / "evaluations" / name)
    assert main(["status", str(design)]) == 0
    assert [line.split(": ")[:2] for line in capsys.readouterr().out.splitlines()] == [
        [str(design / "evaluations" / "h1"), "complete"], [str(design / "evaluations" / "h2"), "complete"]]


# --- 4. design.json's best, by key --------------------------------------------------------------


class Bowl:
    name = "bowl"
    schema = Schema([Field("toy.x", default=0.5), Field("toy.y", default=1.0, low=0, low_open=True)])

    def run(self, cfg, out, options):
        return {"misfit": (cfg["toy"]["x"] - 0.3) ** 2 + (cfg["toy"]["y"] - 2.0) ** 2}


def test_design_json_best_is_keyed_by_the_configuration_key(tmp_path, monkeypatch):
    from gelsurf.scenarios import SCENARIOS

    monkeypatch.setitem(SCENARIOS, "bowl", Bowl())
    out = tmp_path / "d"
    vary = ["toy.x=0:1", "toy.y=log:0.5:8"]
    assert main(["design", "bowl", *(f"--vary={v}" for v in vary), "--objective", "misfit", "--budget", "8",
                 "--out", str(out)]) == 0
    result = json.loads((out / "design.json").read_text())
    assert list(result["best"]) == ["toy.x", "toy.y"]
    assert result["bounds"] == {"toy.x": {"low": 0.0, "high": 1.0, "log": False},
                                "toy.y": {"low": 0.5, "high": 8.0, "log": True}}
    assert result["vary"] == vary
    best = min((e for e in result["evaluations"] if e["objective"] is not None), key=lambda e: e["objective"])
    assert result["best"] == best["parameters"]


# --- 5. --mesh for a model file -----------------------------------------------------------------


@pytest.mark.parametrize("argv", [
    ["run", "model", "--config", str(CAPSULE), "--mesh", "fine"],
    ["run", "model", "--config", str(CAPSULE), "--mesh", "default", "--sweep", "materials.gel.G=1e4,2e4"],
    ["run", "model", "--resume", "somewhere", "--mesh", "fine"],
    ["design", "model", "--config", str(CAPSULE), "--vary", "materials.gel.G=1e4:2e4", "--objective",
     "volume_ratio", "--mesh", "fine"],
])
def test_mesh_levels_are_refused_for_a_model_file(tmp_path, monkeypatch, capsys, argv):
    monkeypatch.chdir(tmp_path)
    level = argv[argv.index("--mesh") + 1]
    assert_one_line_error(capsys, argv, rf"--mesh {level}: scenario 'model' takes its mesh from its configuration "
                                        r"\(\[mesh\] file\), which has no mesh levels: leave out --mesh")
    assert list(tmp_path.iterdir()) == []


def test_the_library_refuses_a_mesh_level_for_a_model_file_too(tmp_path):
    from gelsurf import runner

    with pytest.raises(ConfigError, match=r"--mesh coarse: scenario 'model'"):
        runner.run("model", None, tmp_path / "x", runner.RunOptions(mesh="coarse"))
    assert not (tmp_path / "x").exists()


# --- 6, 7. run --help: the scenario names, and --native-code as measured ---------------------------


def run_help(capsys):
    assert main(["run", "--help"]) == 0
    return " ".join(capsys.readouterr().out.split())  # argparse's line breaks undone


def test_run_help_lists_the_scenarios(capsys):
    from gelsurf.scenarios import SCENARIOS

    text = run_help(capsys)
    listed = re.search(r"SCENARIO the scenario: (.*?) \(", text).group(1)
    assert listed.split(", ") == list(SCENARIOS)


def test_the_parser_does_not_import_the_scenarios():
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]))
    code = "import sys; from gelsurf.cli import build_parser; build_parser(); print('gelsurf.scenarios' in sys.modules)"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert proc.returncode == 0 and proc.stdout.strip() == "False", proc.stderr


def test_native_code_help_quotes_the_benchmark(capsys):
    text = run_help(capsys)
    native = re.search(r"--native-code (.*?) --threads", text).group(1)
    assert "2x" not in native and "faster" not in native
    bench = (ROOT / "BENCHMARKS.md").read_text()
    section = " ".join(bench[bench.index("## Assembly: native code and threads"):].split("\n## ")[0].split())
    interpreted, compiled = re.search(r"([\d.]+) s interpreted, ([\d.]+) s native", section).groups()
    assert f"assembles in {float(compiled):.2f} s against {float(interpreted):.2f} s" in native
    plain, cached = re.search(r"compile takes (\d+–\d+) s per process without a compiler cache, (\d+–\d+) s with",
                              section).groups()
    assert f"compile of {plain.replace('–', '-')} s" in native
    assert f"({cached.replace('–', '-')} s with ccache" in native


# --- 8. the documents say what the commands do --------------------------------------------------


def test_the_model_file_doc_gives_no_unbenchmarked_run_times():
    text = (ROOT / "docs" / "model-file.md").read_text()
    assert not re.search(r"#\s*about [\d.]+\s*(s|min)\b", text)


def test_run_help_and_docs_state_the_reuse_rule(capsys):
    text = run_help(capsys)
    assert re.search(r"--force overwrite an existing result; not needed for a folder whose run failed before its "
                     r"first time step", text)
    doc = " ".join((ROOT / "docs" / "command-line.md").read_text().split())
    assert "a run that failed before its first time step" in doc and '"before_first_step": true' in doc
    assert "so `gelsurf run model` (and `gelsurf design model`) refuses `--mesh`" in doc


@pytest.mark.slow
def test_the_readme_demo_section_is_what_make_demo_writes(tmp_path):
    """The Makefile's demo command, run: the README's file table names its files (and no
    timeseries.csv), and the gallery caption quotes its own (coarse mesh) numbers."""
    make = re.search(r"^demo:.*\n\t\$\(BIN\)/gelsurf (.*)$", (ROOT / "Makefile").read_text(), re.M).group(1)
    argv = make.split()
    assert argv[:4] == ["run", "drug-release", "--mesh", "coarse"]
    readme = (ROOT / "README.md").read_text()
    first_run = readme[readme.index("## The first run"):readme.index("## The Python API")]
    assert "`gelsurf run drug-release --mesh coarse --out demo-output`" in first_run
    assert "timeseries.csv" not in first_run
    out = tmp_path / "demo-output"
    assert main([*argv[:argv.index("--out")], "--out", str(out)]) == 0
    s = summary(out)
    written = set(s["files"]) | {"summary.json"}
    for cell in re.findall(r"^\| (`[^|]+`) \|", first_run, re.M):
        for name in re.findall(r"`([^`]+)`", cell):
            stem = name.split("*")[0].rstrip("_") if "*" in name else name
            assert any(f == stem or f.startswith(stem) for f in written) or name == ".pvd", (name, written)
    caption = re.search(r"^\*`make demo`.*\*$", readme, re.M).group(0)
    assert "coarse mesh" in caption
    continuous, onoff = (float(x) for x in re.search(r"([\d.]+) % \(continuous\) and ([\d.]+) % \(on-off\)",
                                                        caption).groups())
    assert continuous == round(s["released_percent"]["continuous"]["36"], 1)
    assert onoff == round(s["released_percent"]["onoff"]["36"], 1)
