"""Checkpoint and resume of ``run bilayer-comparison``: its two FE models run one
after the other; a run stopped in either resumes from its last checkpoint without solving a
finished model again, and reproduces the uninterrupted run's rows (measured: bit for bit;
1e-10 asserted)."""

import signal

import pytest
from test_checkpoint import flat, sigterm_after, sigterm_from_outside, summary

from gelsurf import checkpoint
from gelsurf.checkpoint import LATEST, PREVIOUS
from gelsurf.cli import main
from gelsurf.output import PROCESS_KEYS
from gelsurf.scenarios import bilayer_comparison

# coarse meshes, two chi_s: 8 accepted steps per model (~2 s membrane, ~4 s full-3-D),
# a checkpoint every 3
ARGV = ["run", "bilayer-comparison", "--mesh", "coarse", "--set", "comparison.chi_s=[0.2, 0.3]",
        "--checkpoint-every", "3"]


def assert_same_rows(folder, reference):
    """The resumed run's summary as the uninterrupted one's: the rows (Lambda_o, kappa) to
    1e-10, the counts (DOFs, steps, Newton iterations) exactly; wall times aside."""
    got, want = flat(summary(folder)), flat(summary(reference))
    assert got["status"] == "complete"
    keys = {k for k in want if not k.endswith("wall_time_s") and k not in ("started", "finished", *PROCESS_KEYS)}
    assert keys <= set(got)
    for key in keys:
        if key == "rows":
            assert len(got[key]) == len(want[key]) == 2
            for g, w in zip(got[key], want[key]):
                assert flat(g).keys() == flat(w).keys()
                for k, v in flat(w).items():
                    assert flat(g)[k] == pytest.approx(v, rel=1e-10, abs=0), k
        else:
            assert got[key] == want[key], key
    assert {p.name for p in folder.iterdir()} == {p.name for p in reference.iterdir()}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted run (checkpointing like the interrupted ones)."""
    out = tmp_path_factory.mktemp("ref") / "out"
    assert main([*ARGV, "--out", str(out)]) == 0
    assert not (out / LATEST).exists() and not (out / PREVIOUS).exists()
    rows = summary(out)["rows"]
    assert rows[1]["full3d"]["kappa_per_m"] > 0 and rows[1]["membrane"]["kappa_per_m"] > 0  # it did bend
    return out


@pytest.mark.parametrize("steps", [3, 0], ids=["during-full3d", "between-the-models"])
def test_stopped_in_the_second_model_resumes_without_solving_the_first_again(reference, tmp_path, monkeypatch,
                                                                          capsys, steps):
    out = tmp_path / "run"
    with monkeypatch.context() as patch:
        sigterm_after(patch, steps, model="full3d")
        assert main([*ARGV, "--out", str(out)]) == 128 + signal.SIGTERM
    assert "interrupted by SIGTERM" in capsys.readouterr().err
    partial = summary(out)
    assert partial["status"] == "partial" and partial["model"] == "full3d"
    meta, content = checkpoint.read(out / LATEST)
    saved = content["scenario"]
    assert saved["model"] == meta["where"]["model"] == "full3d" and list(saved["finished"]) == ["membrane"]
    assert content["stepping"]["stats"]["steps"] >= steps  # where the second model stopped
    assert partial["last_converged_time_s"] == meta["where"]["time_s"] == saved["current"]["problem"]["time"]
    assert (partial["last_converged_time_s"] > 0) == (steps > 0)

    built = []  # the models whose problems the resumed run sets up
    real_problem = bilayer_comparison.build_problem
    monkeypatch.setattr(bilayer_comparison, "build_problem",
                        lambda setup, model, options: built.append(model) or real_problem(setup, model, options))
    assert main(["run", "bilayer-comparison", "--resume", str(out)]) == 0
    assert built == ["full3d"]  # the membrane model is not solved again ...
    resumed = summary(out)
    assert resumed["models"]["membrane"] == saved["finished"]["membrane"]["cost"]  # ... its cost is the saved one
    assert resumed["resumed_from"] == meta["where"]
    assert_same_rows(out, reference)


def test_sigterm_gives_a_partial_result_that_resumes(reference, tmp_path):
    """A real SIGTERM from outside, during the first (membrane) model."""
    out = tmp_path / "run"
    partial = sigterm_from_outside([*ARGV, "--out", str(out)], out)
    assert partial["model"] == "membrane" and partial["checkpoint"] == LATEST
    meta, content = checkpoint.read(out / LATEST)
    saved = content["scenario"]
    assert saved["model"] == "membrane" and saved["finished"] == {}
    assert partial["last_converged_time_s"] == meta["where"]["time_s"] == saved["current"]["problem"]["time"]
    assert 0 < partial["last_converged_time_s"]
    # resumed, it runs through both models to the uninterrupted result
    assert main(["run", "bilayer-comparison", "--resume", str(out)]) == 0
    assert_same_rows(out, reference)
