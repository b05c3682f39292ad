"""``gelsurf design``: bounded optimisation over a scenario's keys finds a known optimum,
counts a failed run as a bad point, reuses complete evaluations, and refuses bad requests clearly."""

import json
import os
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from gelsurf import geometry
from gelsurf.cli import main
from gelsurf.config import Field, Schema
from gelsurf.errors import GelsurfError
from gelsurf.scenarios import SCENARIOS

OPTIMUM = {"toy.x": 0.3, "toy.y": 0.02}


@dataclass(frozen=True)
class Toy:
    """A scenario whose summary's ``misfit`` is a smooth bowl with its minimum at OPTIMUM (y on a log
    scale); its run fails for x > 0.9."""

    name: str = "toy"
    schema: Schema = Schema([Field("toy.x", default=0.5), Field("toy.y", default=1.0, low=0, low_open=True)])

    def run(self, cfg, out, options):
        import math

        x, y = cfg["toy"]["x"], cfg["toy"]["y"]
        if x > 0.9:
            raise GelsurfError(f"toy: no run at x = {x}")
        return {"misfit": (x - OPTIMUM["toy.x"]) ** 2 + 0.1 * math.log(y / OPTIMUM["toy.y"]) ** 2 + 1.0}


@pytest.fixture
def toy(monkeypatch):
    monkeypatch.setitem(SCENARIOS, "toy", Toy())


@dataclass(frozen=True)
class MeshedToy(Toy):
    """The toy, whose run meshes a cube first (as a scenario meshes its body) and records the mesh it got."""

    name: str = "meshed-toy"
    meshes: tuple = ([],)

    def run(self, cfg, out, options):
        self.meshes[0].append(geometry.box(1e-3, 1e-3, 1e-3, maxh=5e-4))
        return super().run(cfg, out, options)


def design(folder, *extra):
    return main(["design", "toy", "--vary", "toy.x=0:1", "--vary", "toy.y=log:1e-3:1", "--objective", "misfit",
                 "--out", str(folder), *extra])


def test_the_design_finds_the_optimum_and_keeps_every_evaluation(tmp_path, toy):
    assert design(tmp_path / "d") == 0
    result = json.loads((tmp_path / "d" / "design.json").read_text())
    best = result["best"]
    assert best["toy.x"] == pytest.approx(OPTIMUM["toy.x"], abs=0.01)  # 1 % of the range
    assert abs(__import__("math").log10(best["toy.y"] / OPTIMUM["toy.y"])) < 0.03  # 1 % of 3 decades
    assert result["objective"] == pytest.approx(1.0, abs=1e-4)
    evaluations = result["evaluations"]
    assert result["evaluation_count"] == len(evaluations) <= 40
    assert all(e["parameters"]["toy.x"] <= 1 and 1e-3 <= e["parameters"]["toy.y"] <= 1 for e in evaluations)
    for e in evaluations:  # each a normal result folder
        summary = json.loads((tmp_path / "d" / e["directory"] / "summary.json").read_text())
        assert summary["status"] == ("complete" if e["objective"] is not None else "failed")
    assert (tmp_path / "d" / "design.png").stat().st_size > 0


def test_two_starting_points_reach_the_same_optimum(tmp_path, toy):
    bests = []
    for k, start in enumerate((["toy.x=0.05", "toy.y=0.5"], ["toy.x=0.85", "toy.y=0.002"])):
        assert design(tmp_path / f"d{k}", *(a for s in start for a in ("--start", s))) == 0
        result = json.loads((tmp_path / f"d{k}" / "design.json").read_text())
        assert result["evaluations"][0]["parameters"] == pytest.approx(
            {key: float(value) for key, value in (s.split("=") for s in start)}, rel=1e-12)
        bests.append(result["best"])
    assert bests[0]["toy.x"] == pytest.approx(bests[1]["toy.x"], abs=0.01)
    assert abs(__import__("math").log10(bests[0]["toy.y"] / bests[1]["toy.y"])) < 0.03


def test_a_failed_run_is_a_bad_point_not_a_crash(tmp_path, toy):
    """Over x in [0.8, 1] the runs above 0.9 fail: they are recorded as failed, and the best design is the
    lowest x, the nearest to the bowl's centre."""
    assert main(["design", "toy", "--vary", "toy.x=0.8:1", "--objective", "misfit", "--out", str(tmp_path / "d")]) == 0
    result = json.loads((tmp_path / "d" / "design.json").read_text())
    failed = [e for e in result["evaluations"] if e["objective"] is None]
    assert failed and all(e["parameters"]["toy.x"] > 0.9 and e["status"] == "failed: toy: no run at x = "
                          f"{e['parameters']['toy.x']}" for e in failed)
    assert result["best"]["toy.x"] == pytest.approx(0.8, abs=0.002)


def test_a_resumed_design_reuses_its_complete_evaluations(tmp_path, toy, capsys):
    assert design(tmp_path / "d", "--budget", "12") == 0
    first = json.loads((tmp_path / "d" / "design.json").read_text())
    capsys.readouterr()
    assert main(["design", "toy", "--resume", str(tmp_path / "d")]) == 0
    again = json.loads((tmp_path / "d" / "design.json").read_text())
    assert again["best"] == first["best"] and again["objective"] == first["objective"]
    assert all(e["cached"] for e in again["evaluations"] if e["objective"] is not None)
    assert "(cached)" in capsys.readouterr().out
    (tmp_path / "d" / "design_request.json").write_text('{"scenario": "toy"}')
    assert main(["design", "toy", "--resume", str(tmp_path / "d")]) == 2
    assert "design_request.json is not a design request (it lacks budget, config" in capsys.readouterr().err


def test_a_builder_within_reusing_returns_the_mesh_it_made_for_the_same_arguments():
    meshes = {}
    with geometry.reusing(meshes):
        first = geometry.disk_section(5e-3, 1e-3, maxh=5e-4, surface_maxh=2e-4)
        assert geometry.disk_section(5e-3, 1e-3, maxh=5e-4, surface_maxh=2e-4) is first
        other = geometry.disk_section(5e-3, 1e-3, maxh=5e-4, surface_maxh=1e-4)
        assert other is not first and other.nv > first.nv  # finer on top and rim: a mesh of its own
    assert len(meshes) == 2
    assert geometry.disk_section(5e-3, 1e-3, maxh=5e-4, surface_maxh=2e-4) is not first  # outside: made anew
    with geometry.reusing(meshes):
        assert geometry.disk_section(5e-3, 1e-3, maxh=5e-4, surface_maxh=2e-4) is first


def test_a_designs_evaluations_mesh_once_and_a_new_design_meshes_anew(tmp_path, monkeypatch):
    toy = MeshedToy()
    monkeypatch.setitem(SCENARIOS, toy.name, toy)
    for k in range(2):
        assert main(["design", toy.name, "--vary", "toy.x=0:1", "--objective", "misfit", "--budget", "6",
                     "--out", str(tmp_path / f"d{k}")]) == 0
    first, second = toy.meshes[0][:6], toy.meshes[0][6:]
    assert len(first) == len(second) == 6
    assert all(m is first[0] for m in first) and all(m is second[0] for m in second)
    assert second[0] is not first[0]


@pytest.mark.parametrize("argv, message", [
    (["--vary", "toy.x=1:0", "--objective", "misfit"], "--vary 'toy.x=1:0': needs LOW < HIGH"),
    (["--vary", "toy.x=0-1", "--objective", "misfit"], "expected KEY=LOW:HIGH or KEY=log:LOW:HIGH"),
    (["--vary", "toy.z=0:1", "--objective", "misfit"], "'toy.z' is not a number key of this scenario"),
    (["--vary", "toy.y=log:0:1", "--objective", "misfit"], "needs LOW < HIGH and LOW > 0 on a log scale"),
    (["--vary", "toy.x=0:1"], "gelsurf design needs --vary KEY=LOW:HIGH (one or more) and --objective NAME"),
    (["--vary", "toy.x=0:1", "--objective", "misfit=0"], "VALUE must not be 0"),
    (["--vary", "toy.x=0:1", "--objective", "misfit", "--start", "toy.x=2"], "--start toy.x=2.0 is outside"),
    (["--vary", "toy.x=0:1", "--objective", "misfit", "--start", "toy.y=0.5"], "--start toy.y: not a key of --vary"),
    (["--vary", "toy.x=0:1", "--objective", "misfit", "--method", "least-squares"], "misfit is not a misfit"),
])
def test_a_bad_design_request_is_one_clear_error(tmp_path, toy, capsys, argv, message):
    assert main(["design", "toy", "--out", str(tmp_path / "d"), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_an_objective_the_runs_lack_fails_every_evaluation_clearly(tmp_path, toy, capsys):
    code = main(["design", "toy", "--vary", "toy.x=0:1", "--objective", "nothing", "--budget", "3",
                 "--out", str(tmp_path / "d")])
    assert code == 2
    assert "every one of the" in capsys.readouterr().err


def test_the_crawlers_objectives_maximise_its_advance_per_hour_and_per_cycle():
    from gelsurf.design import objective

    summary = {"advance_per_cycle_mm": 1.5, "period_s": 7200.0}
    assert objective("crawler", "speed").measure(None, summary) == pytest.approx(-0.75)  # mm per hour, negated
    assert objective("crawler", "advance_per_cycle").measure(None, summary) == pytest.approx(-1.5)


def test_the_bilayers_curvature_objective_is_the_membrane_models_relative_misfit_at_its_chi_s():
    from gelsurf.design import objective

    rows = [{"chi_s": 0.2, "membrane": {"kappa_per_m": 0.0}}, {"chi_s": 0.5, "membrane": {"kappa_per_m": 44.0}}]
    goal = objective("bilayer-comparison", "curvature=40@0.5")
    assert goal.residual and goal.measure(None, {"rows": rows}) == pytest.approx([0.1])
    with pytest.raises(GelsurfError, match=r"chi_s = 0.45 is not one of comparison.chi_s \(0.2, 0.5\)"):
        objective("bilayer-comparison", "curvature=40@0.45").measure(None, {"rows": rows})
    for bad in ("curvature=40", "curvature=x@0.5", "curvature=0@0.5"):
        with pytest.raises(GelsurfError, match="curvature"):
            objective("bilayer-comparison", bad)


def test_drug_release_objectives_need_a_target(tmp_path, capsys):
    assert main(["design", "drug-release", "--vary", "onoff.off_at=3.6e4:5e4", "--objective", "release_profile",
                 "--out", str(tmp_path / "d")]) == 2
    assert "needs --target FILE.csv" in capsys.readouterr().err


def test_a_model_design_recovers_the_flux_that_made_a_volume_and_resumes_after_sigterm(tmp_path):
    """The model file (a coarse cube taking up solvent through a face at a flux q): the flux that
    swelled it to a volume ratio is found again from that ratio, within 1 % of the flux's range
    (whose centre is not the answer), by least squares.  The same design stopped by SIGTERM after two
    evaluations, then resumed, reuses them and makes the uninterrupted design's evaluations and finds its flux."""
    side = 1e-3
    geometry.box(side, side, side, maxh=side / 2).ngmesh.Save(str(tmp_path / "cube.vol"))
    q = 3e-4
    (tmp_path / "cube.toml").write_text(
        '[mesh]\nfile = "cube.vol"\n[materials.default]\n'
        + "".join(f'[[bc]]\ntype = "symmetry"\non = "{a}min"\naxis = "{a}"\n' for a in "xyz")
        + f'[[bc]]\ntype = "flux"\non = "xmax"\nq = {q}\n[time]\nt_end = 300.0\ndt_initial = 30.0\noutputs = 2\n')
    assert main(["run", "model", "--config", str(tmp_path / "cube.toml"), "--out", str(tmp_path / "ref")]) == 0
    ratio = json.loads((tmp_path / "ref" / "summary.json").read_text())["volume_ratio"]
    assert ratio > 1.005  # it swelled (by Omega q A t / V = 0.54 %)
    argv = ["design", "model", "--config", str(tmp_path / "cube.toml"), "--vary", "bc.4.q=0:8e-4",
            "--objective", f"volume_ratio={ratio!r}", "--budget", "30"]
    assert main([*argv, "--out", str(tmp_path / "d")]) == 0
    result = json.loads((tmp_path / "d" / "design.json").read_text())
    assert result["best"]["bc.4.q"] == pytest.approx(q, abs=0.01 * 8e-4)
    assert result["optimizer"]["method"].startswith("least squares")
    assert result["evaluation_count"] > 3  # so that the SIGTERM below comes while the design still runs

    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(__file__).parents[1] / "src"),
                                                       os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen([sys.executable, "-m", "gelsurf", *argv, "--out", str(tmp_path / "s")], env=env,
                            text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    for line in proc.stdout:
        if line.startswith("gelsurf design: 2:"):
            proc.send_signal(signal.SIGTERM)
            break
    _, err = proc.communicate()
    assert proc.returncode == 143
    assert "design stopped by SIGTERM after" in err and f"--resume {tmp_path / 's'}" in err
    assert "Traceback" not in err and err.count("\n") == 1
    assert not (tmp_path / "s" / "design.json").exists()  # nothing looks complete
    assert main(["design", "model", "--resume", str(tmp_path / "s")]) == 0
    resumed = json.loads((tmp_path / "s" / "design.json").read_text())
    assert all(e["cached"] for e in resumed["evaluations"][:2])
    flux = lambda design: [e["parameters"]["bc.4.q"] for e in design["evaluations"]]  # noqa: E731
    assert flux(resumed) == pytest.approx(flux(result), rel=1e-9)


def numbers(summary, prefix=""):
    """The numbers of a summary by dotted key, but for the wall times and the process's id."""
    found = {}
    for key, value in summary.items():
        if isinstance(value, dict):
            found.update(numbers(value, f"{prefix}{key}."))
        elif isinstance(value, (int, float)) and key not in ("solve_wall_time_s", "wall_time_s", "pid", "pid_started"):
            found[prefix + key] = value
    return found


def test_a_release_curve_gives_back_the_switching_times_that_made_it(tmp_path):
    """drug-release, coarse mesh: the on-off curve of a run switched off at 10 h and on at 20 h is
    the target; least squares finds both times again within 1 % of their ranges, from the centre
    of the box (its differences side by side in this process and a worker) and from a corner of it
    (with two workers: each trial point run together with its differences).
    The corner design's last evaluation, run in a worker that had run others on the mesh it kept,
    is the cold ``gelsurf run`` of its configuration: the gel's numbers (steps, Newton iterations,
    J_s delta) bit for bit, the drug's to round-off (1e-10), as between two cold runs (NGSolve's
    sparse Cholesky varies in the last bits, tests/test_reliability_determinism.py)."""
    true = {"onoff.off_at": 10 * 3600.0, "onoff.on_at": 20 * 3600.0}
    ranges = {"onoff.off_at": (6 * 3600.0, 16 * 3600.0), "onoff.on_at": (18 * 3600.0, 30 * 3600.0)}
    assert main(["run", "drug-release", "--mesh", "coarse", "--out", str(tmp_path / "truth"),
                 *(f"--set={k}={v!r}" for k, v in true.items())]) == 0
    hours, percent = np.loadtxt(tmp_path / "truth" / "release_onoff.csv", delimiter=",", skiprows=1,
                                usecols=(0, 2), unpack=True)
    target = np.arange(1.0, 37.0)
    np.savetxt(tmp_path / "target.csv", np.column_stack([target, np.interp(target, hours, percent)]),
               delimiter=",", header="time_h,released_percent", comments="")
    vary = [f"--vary={k}={lo!r}:{hi!r}" for k, (lo, hi) in ranges.items()]
    for name, jobs, start in (("centre", "2", []),
                              ("corner", "3", ["--start=onoff.off_at=54000", "--start=onoff.on_at=68400"])):
        assert main(["design", "drug-release", "--mesh", "coarse", "--objective", "release_profile", "--target",
                     str(tmp_path / "target.csv"), "--jobs", jobs, *vary, *start, "--out", str(tmp_path / name)]) == 0
        result = json.loads((tmp_path / name / "design.json").read_text())
        best = result["best"]
        for key, (lo, hi) in ranges.items():
            assert abs(best[key] - true[key]) < 0.01 * (hi - lo), (name, key, best[key])
        assert result["objective"] < 0.05  # percentage points, root mean square over the 36 hours
    last = result["evaluations"][-1]
    assert not last["cached"] and len(result["evaluations"]) > 6  # over two batches of three: its worker ran before
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(__file__).parents[1] / "src"),
                                                       os.environ.get("PYTHONPATH", "")]))
    subprocess.run([sys.executable, "-m", "gelsurf", "run", "drug-release", "--mesh", "coarse", "--out",
                    str(tmp_path / "cold"), "--set=model.modes='onoff'",
                    *(f"--set={k}={v!r}" for k, v in last["parameters"].items())],
                   env=env, check=True, capture_output=True)
    folders = (tmp_path / "corner" / last["directory"], tmp_path / "cold")
    warm, cold = (json.loads((folder / "summary.json").read_text()) for folder in folders)
    assert warm["parameters"] == cold["parameters"] and warm["status"] == cold["status"] == "complete"
    assert list(warm["released_percent"]) == ["onoff"]  # the curve the objective reads, and only it, was run
    assert numbers(warm) == pytest.approx(numbers(cold), rel=1e-10, abs=0)
    gel = ("steps", "rejected_steps", "newton_iterations", "tangent_assemblies", "membrane_Js_delta")
    assert [warm[key] for key in gel] == [cold[key] for key in gel]
    warm_curve, cold_curve = (np.loadtxt(folder / "release_onoff.csv", delimiter=",", skiprows=1) for folder in folders)
    np.testing.assert_allclose(warm_curve, cold_curve, rtol=1e-10, atol=1e-12)  # percent: 0 at t = 0 in both
