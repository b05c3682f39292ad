"""Result folders: atomic files, honest status in summary.json, one run per folder."""

import json
import os
import subprocess
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pytest

from gelsurf.errors import ConvergenceError, GelsurfError
from gelsurf.output import LOCK, ResultDir, save_figure, to_jsonable, write_csv, write_json


def summary(folder):
    return json.loads((folder / "summary.json").read_text())


def test_atomic_writes_leave_only_the_files(tmp_path):
    write_json(tmp_path / "a.json", {"x": np.float64(1.5), "v": np.arange(3), "bad": float("nan")})
    write_csv(tmp_path / "t.csv", {"t": np.array([0.0, 0.1]), "n": [1, 2]})
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    save_figure(fig, tmp_path / "f.png")
    plt.close(fig)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "f.png", "t.csv"]
    assert json.loads((tmp_path / "a.json").read_text()) == {"x": 1.5, "v": [0, 1, 2], "bad": None}
    assert (tmp_path / "t.csv").read_text() == "t,n\n0.0,1\n0.1,2\n"
    assert (tmp_path / "f.png").read_bytes().startswith(b"\x89PNG")


def test_failed_write_keeps_old_file_and_no_temp(tmp_path):
    target = tmp_path / "a.json"
    write_json(target, {"ok": 1})
    with pytest.raises(TypeError, match="cannot write object"):
        write_json(target, {"ok": object()})
    with pytest.raises(ValueError, match="equally long"):
        write_csv(tmp_path / "t.csv", {"a": [1, 2], "b": [1]})

    class Broken:  # fails half-way through writing
        def savefig(self, fh, **kwargs):
            fh.write(b"half a PNG")
            raise RuntimeError("renderer crashed")

    with pytest.raises(RuntimeError, match="renderer crashed"):
        save_figure(Broken(), target)
    assert json.loads(target.read_text()) == {"ok": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]


def test_json_is_strict():
    text = json.dumps(to_jsonable({"a": np.array([1.0, np.inf]), "b": np.int32(3), 1: (np.bool_(True),)}),
                      allow_nan=False)
    assert json.loads(text) == {"a": [1.0, None], "b": 3, "1": [True]}


def test_lifecycle_running_then_complete(tmp_path):
    folder = tmp_path / "out"
    with ResultDir(folder, info={"scenario": "demo"}) as rd:
        assert summary(folder)["status"] == "running"
        assert (folder / LOCK).read_text().strip() == str(os.getpid())
        rd.write_csv("ts.csv", {"t": [0.0, 1.0]})
        rd.complete({"value": np.float64(2.0)})
    s = summary(folder)
    assert s["status"] == "complete" and s["scenario"] == "demo" and s["value"] == 2.0
    assert s["files"] == ["ts.csv"] and s["wall_time_s"] >= 0
    assert not (folder / LOCK).exists()


def test_exception_marks_failed_with_reason_and_reraises(tmp_path):
    with pytest.raises(ConvergenceError):
        with ResultDir(tmp_path) as rd:
            rd.write_json("partial.json", [1])
            raise ConvergenceError("step 3 did not converge")
    s = summary(tmp_path)
    assert s["status"] == "failed" and s["reason"] == "step 3 did not converge"
    assert not (tmp_path / LOCK).exists()


def test_bug_and_missing_complete_are_failed_too(tmp_path):
    with pytest.raises(ZeroDivisionError):
        with ResultDir(tmp_path / "a"):
            _ = 1 / 0
    assert summary(tmp_path / "a")["reason"] == "ZeroDivisionError: division by zero"
    with ResultDir(tmp_path / "b"):
        pass
    assert summary(tmp_path / "b")["status"] == "failed"


def test_unserialisable_summary_is_not_complete(tmp_path):
    with pytest.raises(TypeError):
        with ResultDir(tmp_path) as rd:
            rd.complete({"oops": object()})
    s = summary(tmp_path)
    assert s["status"] == "failed" and s["reason"].startswith("TypeError")


def test_locked_folder_refuses_second_run(tmp_path):
    with ResultDir(tmp_path):
        with pytest.raises(GelsurfError, match=rf"'{tmp_path}' is in use by another gelsurf run \(pid {os.getpid()}"):
            ResultDir(tmp_path, force=True)
        assert summary(tmp_path)["status"] == "running"  # the refused run did not touch it


def test_stale_lock_is_taken_over(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()
    (tmp_path / LOCK).write_text(dead + "\n")
    with ResultDir(tmp_path) as rd:
        assert (tmp_path / LOCK).read_text().strip() == str(os.getpid())
        rd.complete({})


def test_a_killed_runs_unfinished_writes_are_removed_when_the_folder_is_reopened(tmp_path):
    with ResultDir(tmp_path) as rd:
        rd.partial("interrupted by SIGKILL", 1.0)
    (tmp_path / ".summary.json.x1y2z3.tmp").write_text('{"status": "runn')  # killed mid-write
    (tmp_path / "notes.tmp").write_text("the user's")
    with ResultDir(tmp_path, resume=True) as rd:
        rd.complete({})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.tmp", "summary.json"]


def test_existing_result_refused_without_force(tmp_path):
    with ResultDir(tmp_path) as rd:
        rd.complete({"value": 1})
    with pytest.raises(GelsurfError, match=rf"'{tmp_path}' already holds a result .*status complete.*--force"):
        ResultDir(tmp_path)
    assert summary(tmp_path)["value"] == 1 and not (tmp_path / LOCK).exists()
    with ResultDir(tmp_path, force=True) as rd:
        assert summary(tmp_path)["status"] == "running"
        rd.complete({"value": 2})
    assert summary(tmp_path)["value"] == 2


def test_folder_that_is_a_file(tmp_path):
    (tmp_path / "f").write_text("")
    with pytest.raises(GelsurfError, match="cannot create result folder"):
        ResultDir(tmp_path / "f")


def test_partial_status_records_the_last_converged_time_and_can_be_resumed(tmp_path):
    with ResultDir(tmp_path, info={"scenario": "demo"}) as rd:
        rd.write_csv("ts.csv", {"t": [0.0]})
        rd.partial("interrupted by SIGTERM", 12.5, checkpoint="checkpoint.npz")
    s = summary(tmp_path)
    assert s["status"] == "partial" and s["reason"] == "interrupted by SIGTERM" and s["last_converged_time_s"] == 12.5
    assert s["checkpoint"] == "checkpoint.npz" and s["files"] == ["ts.csv"] and s["scenario"] == "demo"
    assert not (tmp_path / LOCK).exists()
    with pytest.raises(GelsurfError,
                       match=r"status partial\); use --force to overwrite it, or --resume to continue it"):
        ResultDir(tmp_path)
    with ResultDir(tmp_path, resume=True) as rd:  # reopened to continue
        assert summary(tmp_path)["status"] == "running"
        rd.complete({"value": 3})
    assert summary(tmp_path)["value"] == 3
    with pytest.raises(GelsurfError, match="holds a complete result: nothing to resume"):
        ResultDir(tmp_path, resume=True)


def test_only_the_refreshes_of_a_running_summary_skip_fsync_and_an_empty_summary_can_be_resumed(tmp_path,
                                                                                               monkeypatch):
    """The summary that opens and the one that ends a run are on the disk before their rename; the
    refresh after each step is not (docs/reliability.md#signals).  A summary left empty (a crash of
    the machine on a file system that does not write a renamed file's data first) does not keep
    ``--resume`` out."""
    synced = []
    monkeypatch.setattr(os, "fsync", lambda fd: synced.append(os.readlink(f"/proc/self/fd/{fd}")))
    with ResultDir(tmp_path, info={"scenario": "demo"}) as rd:
        rd.progress(1.0)
        rd.progress(2.0)
        assert summary(tmp_path)["last_converged_time_s"] == 2.0 and len(synced) == 1
        rd.write_csv("ts.csv", {"t": [0.0]})
        rd.partial("interrupted by SIGTERM", 2.0)
    assert [os.path.basename(p).split(".")[1] for p in synced] == ["summary", "ts", "summary"]
    (tmp_path / "summary.json").write_text("")
    with ResultDir(tmp_path, resume=True) as rd:
        rd.complete({"value": 4})
    assert summary(tmp_path)["value"] == 4
