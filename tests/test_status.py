"""``gelsurf status`` on folders made by :class:`ResultDir` and then left as a
process leaves them: complete, failed, partial, still running here or on another host, dead
(also when its pid now belongs to another process), and a sweep's folder with its runs.
The end-to-end SIGKILL case, resumed bit for bit, is in test_checkpoint.py."""

import json
import os
import re
import socket
import subprocess
import sys

import pytest

from gelsurf import status
from gelsurf.cli import main
from gelsurf.output import PROCESS_KEYS, SUMMARY, ResultDir, process_alive, process_started


def edit_summary(folder, **items):
    path = folder / SUMMARY
    path.write_text(json.dumps({**json.loads(path.read_text()), **items}))


def left_running(folder, **items):
    """A folder whose run is still "running" (its ResultDir never finished), the summary
    edited by ``items``."""
    out = ResultDir(folder, info={"scenario": "free-swelling"})
    out.progress(12.5)
    out.progress(25.0, mode="onoff")
    edit_summary(folder, **items)
    return out


def dead_pid():
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    return int(proc.stdout)


def test_summary_names_its_process_and_each_step_refreshes_it(tmp_path):
    out = ResultDir(tmp_path / "run")
    first = json.loads((tmp_path / "run" / SUMMARY).read_text())
    assert set(PROCESS_KEYS) <= set(first) and "last_converged_time_s" not in first
    assert first["pid"] == os.getpid() and first["host"] == socket.gethostname()
    out.progress(7.0, mode="continuous")
    running = json.loads((tmp_path / "run" / SUMMARY).read_text())
    assert running["status"] == "running" and running["last_converged_time_s"] == 7.0
    assert running["mode"] == "continuous"
    assert running["updated"] >= first["updated"]
    out.fail("it broke")
    failed = json.loads((tmp_path / "run" / SUMMARY).read_text())
    assert failed["last_converged_time_s"] == 7.0 and failed["finished"] == failed["updated"]


def test_this_process_is_alive_and_a_finished_or_reused_pid_is_not():
    me = os.getpid()
    assert process_alive(me) and process_alive(me, process_started(me))
    assert not process_alive(dead_pid())
    if process_started(me) is not None:  # Linux: a pid that now names a later process
        assert not process_alive(me, process_started(me) - 1)


def test_complete_failed_and_partial(tmp_path):
    with ResultDir(tmp_path / "done") as out:
        out.complete({})
    assert status.of_folder(tmp_path / "done").state == "complete"
    with ResultDir(tmp_path / "bad") as out:
        out.progress(3.0)
        out.fail("time step from t = 3 s could not be made to converge")
    bad = status.of_folder(tmp_path / "bad")
    assert (bad.state, bad.last_converged_time_s) == ("failed", 3.0)
    assert "could not be made to converge" in bad.detail and "t = 3 s" in bad.detail
    with ResultDir(tmp_path / "cut") as out:
        out.partial("interrupted by SIGTERM", 40.0, resume="gelsurf run free-swelling --resume cut")
    cut = status.of_folder(tmp_path / "cut")
    expected = ("partial", 40.0, "gelsurf run free-swelling --resume cut")
    assert (cut.state, cut.last_converged_time_s, cut.resume) == expected


def test_running_here_on_another_host_and_dead(tmp_path):
    left_running(tmp_path / "live")
    live = status.of_folder(tmp_path / "live")
    assert (live.state, live.last_converged_time_s) == ("running", 25.0) and f"pid {os.getpid()}" in live.detail
    left_running(tmp_path / "away", host=socket.gethostname() + "-elsewhere")
    away = status.of_folder(tmp_path / "away")
    assert away.state == "running" and "not this host" in away.detail
    left_running(tmp_path / "dead", pid=dead_pid(), mpi_ranks=3)
    dead = status.of_folder(tmp_path / "dead")
    assert dead.state == "stopped" and dead.resume is None  # no checkpoint was written
    assert "killed or crashed after the step to t = 25 s, mode onoff" in dead.detail
    assert "cannot be resumed" in dead.detail


def test_a_pid_reused_by_another_process_is_stopped(tmp_path):
    if process_started(os.getpid()) is None:
        pytest.skip("no process start times on this system")
    left_running(tmp_path / "reused", pid_started=process_started(os.getpid()) - 1)
    assert status.of_folder(tmp_path / "reused").state == "stopped"


def test_a_sweep_folder_gives_one_line_per_run(tmp_path, capsys):
    sweep = left_running(tmp_path / "sweep", pid=dead_pid(), sweep={"key": "body.G", "values": [1.0, 2.0]})
    with ResultDir(sweep.path / "body.G=1.0") as out:
        out.complete({})
    left_running(sweep.path / "body.G=2.0", pid=dead_pid())
    (sweep.path / "not-a-run").mkdir()
    assert main(["status", str(sweep.path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [re.match(r"(.*): (\w+): ", line).groups() for line in lines] == [
        (str(sweep.path), "stopped"), (str(sweep.path / "body.G=1.0"), "complete"),
        (str(sweep.path / "body.G=2.0"), "stopped")]
    assert "resume each of its runs that is not complete" in lines[0]


@pytest.mark.parametrize("make, message", [
    (lambda p: None, r"no such result folder"),
    (lambda p: p.mkdir(), r"is not a gelsurf result folder: neither it nor a sub-folder has a summary\.json"),
    (lambda p: (p.mkdir(), (p / SUMMARY).write_text("{not json")), r"cannot be read as a gelsurf summary"),
    (lambda p: (p.mkdir(), (p / SUMMARY).write_text('{"status": "sleeping"}')), r"unknown status 'sleeping'"),
])
def test_a_folder_that_is_no_result_is_one_clear_error(tmp_path, capsys, make, message):
    folder = tmp_path / "x"
    make(folder)
    assert main(["status", str(folder)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("gelsurf: error: ")
    assert re.search(message, err[0]) and str(folder) in err[0]
