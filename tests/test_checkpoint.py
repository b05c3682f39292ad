"""Checkpoint and resume: a run stopped by SIGTERM, SIGINT or SIGKILL and resumed
reproduces the uninterrupted run bit for bit; a damaged checkpoint is refused, never loaded."""

import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gelsurf import checkpoint
from gelsurf.checkpoint import LATEST, PREVIOUS, CheckpointError
from gelsurf.cli import main
from gelsurf.output import PROCESS_KEYS

SRC = str(Path(__file__).resolve().parents[1] / "src")
# a short coarse free-swelling run: ~25 accepted steps, a checkpoint every 3
FREE = ["run", "free-swelling", "--mesh", "coarse", "--set", "time.t_end=2e4", "--set", "time.outputs=10",
        "--checkpoint-every", "3"]
TIMING = {"started", "finished", "wall_time_s", "solve_wall_time_s", "resumed_from.time_s", "resumed_from.mode",
          *PROCESS_KEYS}


def start(argv):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([SRC, os.environ.get("PYTHONPATH", "")]))
    return subprocess.Popen([sys.executable, "-m", "gelsurf", *argv], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def wait_for_checkpoint(proc, folder, steps, mode=None):
    """Poll until ``folder`` holds a readable checkpoint of at least ``steps`` steps (in ``mode``)."""
    while proc.poll() is None:
        try:
            meta, content, _, _ = checkpoint.latest(folder)
        except CheckpointError:
            pass
        else:
            if content["stepping"]["stats"]["steps"] >= steps and meta["where"].get("mode") == mode:
                return meta
        time.sleep(0.05)
    pytest.fail(f"the run ended (exit {proc.returncode}) before a checkpoint of {steps} steps: {proc.stderr.read()}")


def summary(folder):
    return json.loads((Path(folder) / "summary.json").read_text())


def sigterm_from_outside(argv, out, steps=3):
    """Start ``gelsurf argv``, send it SIGTERM once ``out`` holds a checkpoint of ``steps``
    steps; assert the clean stop (exit 143, one message naming the resume command, a
    partial summary) and return that summary."""
    proc = start(argv)
    wait_for_checkpoint(proc, out, steps=steps)
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate()
    assert proc.returncode == 143
    assert "interrupted by SIGTERM" in stderr and f"--resume {out}" in stderr and "Traceback" not in stderr
    partial = summary(out)
    assert partial["status"] == "partial" and partial["reason"] == "interrupted by SIGTERM"
    return partial


def sigterm_after(patch, steps, **details):
    """Make the run send itself SIGTERM right after the first checkpoint of at least ``steps``
    accepted steps whose details (e.g. model="full3d") match; ``patch`` is a monkeypatch."""
    real = checkpoint.Checkpoints.save

    def save(self, content, time_s, where):
        real(self, content, time_s, where)
        stepping = content["stepping"]
        done = stepping["stats"]["steps"] if stepping else 0
        if all(where.get(k) == v for k, v in details.items()) and done >= steps and self.stop is None:
            os.kill(os.getpid(), signal.SIGTERM)

    patch.setattr(checkpoint.Checkpoints, "save", save)


def flat(data, prefix=""):
    out = {}
    for key, value in data.items():
        out.update(flat(value, f"{prefix}{key}.") if isinstance(value, dict) else {prefix + key: value})
    return out


def assert_same_results(folder, reference, csvs, drug=None):
    """Bit for bit: the CSV files are byte-identical and every summary number is equal; except
    that the ``drug`` columns and summary keys (released percent) agree to 1e-10: NGSolve's
    sparse Cholesky solve, which the drug uses, varies in the last bits from run to run
    (two uninterrupted runs differ so too, see test_reliability_determinism.py)."""
    for name in csvs:
        got, want = (np.genfromtxt(Path(f) / name, delimiter=",", names=True) for f in (folder, reference))
        assert got.dtype.names == want.dtype.names and got.shape == want.shape, name
        for column in got.dtype.names:
            if drug and column in drug:
                np.testing.assert_allclose(got[column], want[column], rtol=1e-10, atol=0, err_msg=column)
            else:
                assert np.array_equal(got[column], want[column]), (name, column)
        if not drug:
            assert (Path(folder) / name).read_bytes() == (Path(reference) / name).read_bytes(), name
    got, want = flat(summary(folder)), flat(summary(reference))
    assert got["status"] == "complete" and set(got) - TIMING == set(want) - TIMING
    for key in set(want) - TIMING:
        if drug and key.split(".")[0] in drug:
            assert got[key] == pytest.approx(want[key], rel=1e-10), key
        else:
            assert got[key] == want[key], key
    assert sorted(p.name for p in Path(folder).iterdir()) == sorted(p.name for p in Path(reference).iterdir())


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted run (checkpointing like the interrupted ones)."""
    out = tmp_path_factory.mktemp("ref") / "out"
    assert main([*FREE, "--out", str(out)]) == 0
    assert not (out / LATEST).exists() and not (out / PREVIOUS).exists()  # a complete run drops them
    return out


@pytest.fixture(scope="module")
def killed(tmp_path_factory):
    """A run killed by SIGKILL after its second checkpoint (kept pristine: tests copy it)."""
    out = tmp_path_factory.mktemp("killed") / "out"
    proc = start([*FREE, "--out", str(out)])
    wait_for_checkpoint(proc, out, steps=6)
    proc.kill()
    assert proc.wait() == -signal.SIGKILL
    return out


def copy(folder, tmp_path):
    return Path(shutil.copytree(folder, tmp_path / "run"))


def test_sigterm_writes_a_partial_result_and_the_resumed_run_is_bit_for_bit(reference, tmp_path, capsys):
    out = tmp_path / "run"
    partial = sigterm_from_outside([*FREE, "--out", str(out)], out)
    meta, content = checkpoint.read(out / LATEST)
    assert partial["last_converged_time_s"] == meta["where"]["time_s"] == content["scenario"]["problem"]["time"]
    assert 0 < partial["last_converged_time_s"] < 2e4
    assert partial["checkpoint"] == LATEST and partial["files"] == ["fields"]
    assert main(["run", "free-swelling", "--resume", str(out)]) == 0
    assert_same_results(out, reference, ["timeseries.csv"])
    assert summary(out)["resumed_from"]["time_s"] == partial["last_converged_time_s"]
    assert not (out / LATEST).exists()


def test_sigint_exits_130_with_a_partial_result(tmp_path):
    out = tmp_path / "run"
    proc = start([*FREE, "--out", str(out)])
    wait_for_checkpoint(proc, out, steps=3)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate()
    assert proc.returncode == 130 and "interrupted by SIGINT" in stderr
    assert summary(out)["status"] == "partial" and summary(out)["reason"] == "interrupted by SIGINT"
    checkpoint.read(out / LATEST)  # readable


def test_sigkill_leaves_readable_checkpoints_and_the_resumed_run_is_bit_for_bit(killed, reference, tmp_path):
    out = copy(killed, tmp_path)
    assert summary(out)["status"] == "running"  # nothing ran after the SIGKILL
    newest, older = checkpoint.read(out / LATEST), checkpoint.read(out / PREVIOUS)
    steps = [c["stepping"]["stats"]["steps"] for _, c in (newest, older)]
    assert steps[0] >= 6 and steps[1] == steps[0] - 3
    assert not list(out.glob(".*.tmp"))  # no half-written file
    assert main(["run", "free-swelling", "--resume", str(out)]) == 0  # takes over the dead run's lock
    assert_same_results(out, reference, ["timeseries.csv"])


def test_status_says_running_while_the_process_lives_and_stopped_with_the_resume_command_after_sigkill(
        reference, tmp_path, capsys):
    """``gelsurf status``: while another process runs into the folder, "running" with its pid;
    after SIGKILL (summary.json still says "running"), "stopped" with the last converged time
    and the command that resumes it, which then completes bit for bit."""
    out = tmp_path / "run"
    proc = start([*FREE, "--out", str(out)])
    meta = wait_for_checkpoint(proc, out, steps=6)
    assert main(["status", str(out)]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith(f"{out}: running: pid {proc.pid}, last converged at t = "), line
    proc.kill()
    assert proc.wait() == -signal.SIGKILL
    last = summary(out)
    assert last["status"] == "running" and last["pid"] == proc.pid
    assert last["last_converged_time_s"] >= meta["where"]["time_s"] > 0  # refreshed after every step
    assert main(["status", str(out)]) == 0
    line = capsys.readouterr().out.strip()
    found = re.fullmatch(rf"{re.escape(str(out))}: stopped: killed or crashed after the step to t = (\S+) s "
                         r"\(summary updated [^)]+\); resume with: (gelsurf run free-swelling --resume \S+) "
                         r"\(it continues from the checkpoint at t = (\S+) s\)", line)
    assert found, line
    t_last, command, t_saved = found.groups()
    assert float(t_last) == pytest.approx(last["last_converged_time_s"], rel=1e-5)
    assert float(t_saved) == pytest.approx(checkpoint.read(out / LATEST)[0]["where"]["time_s"], rel=1e-5)
    assert main(shlex.split(command)[1:]) == 0
    assert_same_results(out, reference, ["timeseries.csv"])
    capsys.readouterr()
    assert main(["status", str(out)]) == 0
    assert capsys.readouterr().out.startswith(f"{out}: complete: finished ")


def test_damaged_newest_checkpoint_is_refused_and_the_previous_one_used(killed, reference, tmp_path, capsys):
    out = copy(killed, tmp_path)
    data = bytearray((out / LATEST).read_bytes())
    data[len(data) // 2] ^= 0xFF  # one flipped byte inside the arrays
    (out / LATEST).write_bytes(bytes(data))
    assert main(["run", "free-swelling", "--resume", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"warning: {out / LATEST} is damaged" in err and f"resuming from {out / PREVIOUS}" in err
    assert_same_results(out, reference, ["timeseries.csv"])  # the previous checkpoint is exact too


def test_no_usable_checkpoint_is_one_clear_error_and_nothing_is_touched(killed, tmp_path, capsys):
    out = copy(killed, tmp_path)
    (out / LATEST).write_bytes((out / LATEST).read_bytes()[:1000])  # truncated
    (out / PREVIOUS).write_text("not a checkpoint")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert main(["run", "free-swelling", "--resume", str(out)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"gelsurf: error: '{out}' has no usable checkpoint: ")
    assert f"{out / LATEST} is damaged or not a checkpoint" in err[0] and f"{out / PREVIOUS} is damaged" in err[0]
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_checksum_catches_a_changed_array(tmp_path):
    """A file whose zip container is intact but whose content changed is refused too."""
    path = tmp_path / "c.npz"
    checkpoint.write(path, {"x": np.arange(4.0), "t": (1.5, {2.0: "a"})},
                     {"run": {}, "config_hash": checkpoint.config_hash({})})
    meta, content = checkpoint.read(path)
    assert content["t"] == (1.5, {2.0: "a"}) and content["x"].tolist() == [0, 1, 2, 3]  # round trip
    with np.load(path) as data:
        blob = {k: data[k] for k in data.files}
    blob["a0"] = blob["a0"] + np.array([0, 0, 0, 1e-12])
    np.savez(path, **blob)
    with pytest.raises(CheckpointError, match="SHA-256 does not match"):
        checkpoint.read(path)


@pytest.mark.parametrize("argv, pattern", [
    (["--set", "body.G=2e4"], r"body\.G = 20000\.0 differs from the run's body\.G = 10000\.0; resume without"),
    (["--mesh", "default"], r"started with --mesh coarse, not default"),
    (["--checkpoint-every", "5"], r"started with --checkpoint-every 3, not 5"),
    (["--out", "elsewhere"], r"leave out --out elsewhere"),
    (["--sweep", "body.G=1,2"], r"not a --sweep"),
])
def test_resume_refuses_a_different_configuration(killed, tmp_path, capsys, argv, pattern):
    out = copy(killed, tmp_path)
    assert main(["run", "free-swelling", "--resume", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gelsurf: error: ") and len(err.splitlines()) == 1
    assert re.search(pattern, err), err
    assert summary(out)["status"] == "running"  # untouched


def test_resume_refuses_another_scenario_a_complete_run_and_a_missing_folder(killed, reference, tmp_path, capsys):
    out = copy(killed, tmp_path)
    for argv, message in ((["run", "drug-release", "--resume", str(out)], "holds a 'free-swelling' run"),
                          (["run", "free-swelling", "--resume", str(reference)], "holds a complete run: nothing"),
                          (["run", "free-swelling", "--resume", str(tmp_path / "nope")], "no such result folder")):
        assert main(argv) == 2
        assert message in capsys.readouterr().err
    # given the recorded configuration again, the resume is accepted
    same = ["--set", "time.t_end=2e4", "--set", "time.outputs=10", "--mesh", "coarse", "--checkpoint-every", "3"]
    assert main(["run", "free-swelling", "--resume", str(out), *same]) == 0


def test_fresh_run_into_a_partial_folder_needs_force_and_drops_old_checkpoints(killed, tmp_path, capsys):
    out = copy(killed, tmp_path)
    argv = ["run", "free-swelling", "--mesh", "coarse", "--set", "time.t_end=200.0", "--out", str(out)]
    assert main(argv) == 2
    assert "use --force to overwrite it, or --resume to continue it" in capsys.readouterr().err
    assert main([*argv, "--force", "--checkpoint-every", "0"]) == 0
    assert not (out / LATEST).exists() and not (out / PREVIOUS).exists()


DRUG_RELEASE = ["run", "drug-release", "--mesh", "coarse", "--set", "geometry.radius=2e-3", "--set",
                "time.dt_max=14400.0", "--set", "time.solute_step=1800.0", "--set", "time.dt_initial=60.0"]


@pytest.fixture(scope="module")
def drug_release_reference(tmp_path_factory):
    """An uninterrupted run of :data:`DRUG_RELEASE` (~60 steps, 10 between checkpoints)."""
    reference = tmp_path_factory.mktemp("drug") / "ref"
    assert main([*DRUG_RELEASE, "--out", str(reference)]) == 0
    return reference


@pytest.mark.parametrize("mode, steps", [("onoff", 10), ("continuous", 20)])
def test_drug_release_resumed_in_either_mode_reproduces_the_run(drug_release_reference, tmp_path, mode, steps):
    """Killed during the on-off mode, the checkpoint keeps the finished continuous mode; killed
    during the continuous mode after the switch-off, it keeps the state the on-off mode starts
    from.  Resumed, the gel is bit for bit, the drug to round-off (as between two uninterrupted
    runs), and so are the on-off mode's field files written before the switch-off."""
    out = tmp_path / "run"
    proc = start([*DRUG_RELEASE, "--out", str(out)])
    meta = wait_for_checkpoint(proc, out, steps=steps, mode=mode)
    proc.kill()
    proc.wait()
    _, content = checkpoint.read(out / LATEST)
    saved = content["scenario"]
    assert saved["mode"] == meta["where"]["mode"] == mode
    assert list(saved["finished"]) == (["continuous"] if mode == "onoff" else [])
    if mode == "continuous":
        assert saved["current"]["problem"]["time"] > saved["branch"]["problem"]["time"] == 12 * 3600.0
    assert main(["run", "drug-release", "--resume", str(out)]) == 0
    assert_same_results(out, drug_release_reference, ["release_continuous.csv", "release_onoff.csv"],
                        drug={"released_percent", "release_rate_percent_per_h"})
    for name in ("fields_onoff.vtu", "fields_onoff_step00001.vtu", "fields_onoff.pvd"):
        assert (out / name).read_bytes() == (drug_release_reference / name).read_bytes(), name
