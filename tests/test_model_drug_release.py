"""The model file (docs/theory.md#model-file) carries solutes: drug-release's disk, written as a model
file on the scenario's own mesh, releases the scenario's percentages, continuous and on-off."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from gelsurf.cli import main
from gelsurf.config import load_config
from gelsurf.output import ResultDir
from gelsurf.runner import RunOptions
from gelsurf.scenarios import SCENARIOS
from gelsurf.scenarios.drug_release import HOUR, REPORT_HOURS, mesh_and_symmetry

# every test runs the drug-release scenario and its model file
pytestmark = pytest.mark.slow

LEVEL = "coarse"


@pytest.fixture(scope="module")
def drug_release(tmp_path_factory):
    """drug-release on its coarse mesh: the summary, and the mesh saved as Netgen .vol."""
    folder = tmp_path_factory.mktemp("drug-release")
    scenario = SCENARIOS["drug-release"]
    cfg = load_config(scenario.schema, None, [])
    with ResultDir(folder / "run") as out:
        summary = scenario.run(cfg, out, RunOptions(mesh=LEVEL))
        out.complete(summary)
    mesh, _ = mesh_and_symmetry(cfg, LEVEL)
    mesh.ngmesh.Save(str(folder / "disk.vol"))
    return cfg, summary, folder / "disk.vol"


def disk_model(cfg, mesh, temperature):
    """drug-release's disk as a model file: its materials, coating, drug, bath and steps."""
    b, m, d, t, o = (cfg[k] for k in ("body", "membrane", "drug", "time", "onoff"))
    chi_s = m["chi_s"]
    law = f'{{ law = "tanh", chi_L = {chi_s.chi_L!r}, chi_H = {chi_s.chi_H!r}, T_t = {chi_s.T_t!r}, ' \
          f'delta_T = {chi_s.delta_T!r} }}'
    windows = [o["off_at"] - 0.5 * HOUR, o["off_at"], o["on_at"], o["on_at"] + 0.5 * HOUR]
    outputs = sorted({h * HOUR for h in REPORT_HOURS} | set(windows) - {t["t_end"]})
    return f'''
[mesh]
file = "{mesh}"
axisymmetric = true

[materials.default]
G = {b["G"]!r}
chi = {float(b["chi"](298.0))!r}
lambda_o = {b["lambda_o"]!r}
omega = {b["omega"]!r}
D = {b["D"]!r}

[[membrane]]
on = "top|rim"
Gs = {m["Gs"]!r}
chi_s = {law}
lambda_so = {m["lambda_so"]!r}
h = {m["h"]!r}
Ds = {m["Ds"]!r}

[[bc]]
type = "symmetry"
on = "axis"
axis = "r"

[[bc]]
type = "symmetry"
on = "zsym"
axis = "y"

[[bc]]
type = "bath"
on = "top|rim"

[solute.drug]
D = {d["D"]!r}
k = {d["D"] / m["h"]!r}
n = {d["n"]!r}

[model]
solute_order = 2

[temperature]
T = {temperature}

[time]
t_end = {t["t_end"]!r}
dt_initial = {t["dt_initial"]!r}
dt_max = {t["dt_max"]!r}
solute_step = {t["solute_step"]!r}
solute_scheme = "{t["solute_scheme"]}"
outputs = {outputs!r}
'''


def onoff_temperature(o):
    times = [0.0, o["off_at"], o["off_at"] + o["switch_time"], o["on_at"], o["on_at"] + o["switch_time"]]
    temps = [o["T_on"], o["T_on"], o["T_off"], o["T_off"], o["T_on"]]
    return f'{{ kind = "linear", t = {times!r}, value = {temps!r} }}'


@pytest.mark.parametrize("mode", ["continuous", "onoff"])
def test_the_disk_as_a_model_file_releases_as_drug_release(tmp_path, drug_release, mode):
    cfg, summary, mesh = drug_release
    o = cfg["onoff"]
    temperature = repr(o["T_on"]) if mode == "continuous" else onoff_temperature(o)
    path = tmp_path / "disk.toml"
    path.write_text(disk_model(cfg, mesh, temperature))
    assert main(["run", "model", "--config", str(path), "--out", str(tmp_path / "out")]) == 0
    result = json.loads((tmp_path / "out" / "summary.json").read_text())
    with open(tmp_path / "out" / "timeseries.csv", newline="") as fh:
        rows = {round(float(row["t_s"]) / HOUR, 9): float(row["drug_released_percent"]) for row in csv.DictReader(fh)}
    expected = summary["released_percent"][mode]
    for hour in REPORT_HOURS:
        assert rows[hour] == pytest.approx(expected[str(hour)], rel=1e-6)
    assert result["solutes"]["drug"]["released_percent"] == pytest.approx(expected["36"], rel=1e-6)
    assert 5 < expected["6"] < expected["36"] < 99  # a release under way: not a comparison of resting states
    if mode == "onoff":  # the coating closed while warm: released at less than half the rate before
        off, on = o["off_at"] / HOUR, o["on_at"] / HOUR
        assert (rows[on] - rows[off]) / (on - off) < 0.5 * (rows[off] - rows[off - 6]) / 6
    assert np.isfinite(result["membranes"][0]["thickness_stretch_mean"])



def test_a_model_stopped_by_sigterm_resumes_to_the_uninterrupted_run(tmp_path, monkeypatch):
    """The capsule example past its switch-off, stopped by SIGTERM after 12 steps and resumed: the
    gel's results are bit for bit those of the run without a stop, the drug's to round-off (as
    between two uninterrupted runs, see test_checkpoint.assert_same_results)."""
    from test_checkpoint import assert_same_results, sigterm_after

    example = Path(__file__).resolve().parents[1] / "examples" / "drug-capsule" / "capsule.toml"
    argv = ["run", "model", "--config", str(example), "--set", "time.t_end=50000.0", "--set", "time.outputs=6",
            "--checkpoint-every", "4"]
    reference, out = tmp_path / "reference", tmp_path / "run"
    assert main([*argv, "--out", str(reference)]) == 0
    with monkeypatch.context() as patch:
        sigterm_after(patch, steps=12)
        assert main([*argv, "--out", str(out)]) == 143
    assert json.loads((out / "summary.json").read_text())["status"] == "partial"
    assert main(["run", "model", "--resume", str(out)]) == 0
    assert_same_results(out, reference, ["timeseries.csv"], drug={"drug_released_percent", "solutes"})


def test_fit_gives_back_the_drugs_diffusivity_and_permeability_from_the_disks_release(tmp_path, drug_release):
    """gelsurf fit on the disk's model file (continuous): the drug's D and k from its released
    percent at the recorded hours (made at the true values, 1e-4 relative noise), started 50 % and
    30 % off.  Both true values lie inside their 95 % intervals; D is determined to 1e-3, while k,
    which hardly limits a release that the gel's diffusion sets, is known only to 5 % or worse
    (its singular value about 3e-4 of D's) and the fit says so."""
    cfg, _, mesh = drug_release
    path = tmp_path / "disk.toml"
    path.write_text(disk_model(cfg, mesh, repr(cfg["onoff"]["T_on"])))
    assert main(["run", "model", "--config", str(path), "--out", str(tmp_path / "truth")]) == 0
    with open(tmp_path / "truth" / "timeseries.csv", newline="") as fh:
        rows = [(float(r["t_s"]), float(r["drug_released_percent"])) for r in csv.DictReader(fh)]
    noise = 1 + 1e-4 * np.random.default_rng(3).standard_normal(len(rows))
    (tmp_path / "target.csv").write_text("t_s,drug_released_percent\n" + "".join(
        f"{t!r},{value * e!r}\n" for (t, value), e in zip(rows, noise)))
    D, h = cfg["drug"]["D"], cfg["membrane"]["h"]
    truth = {"solute.drug.D": D, "solute.drug.k": D / h}
    assert main(["fit", "model", "--config", str(path), "--vary", f"solute.drug.D={D / 4!r}:{D * 4!r}",
                 "--vary", f"solute.drug.k={D / h / 4!r}:{D / h * 4!r}", "--start", f"solute.drug.D={1.5 * D!r}",
                 "--start", f"solute.drug.k={0.7 * D / h!r}", "--objective", "fit:drug_released_percent",
                 "--target", str(tmp_path / "target.csv"), "--out", str(tmp_path / "fit")]) == 0
    result = json.loads((tmp_path / "fit" / "fit.json").read_text())
    for key, value in truth.items():
        found = result["parameters"][key]
        assert found["interval"][0] < value < found["interval"][1], key
    relative = {key: result["parameters"][key]["standard_error"] / value for key, value in truth.items()}
    assert relative["solute.drug.D"] < 1e-3 and relative["solute.drug.k"] > 0.05, relative
    assert result["parameters"]["solute.drug.D"]["value"] == pytest.approx(D, rel=3e-3)
    assert result["sensitivity_names"] == {key: f"solute[solute.drug].{key[-1]}" for key in truth}
