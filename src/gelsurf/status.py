"""``gelsurf status DIR``: what became of the run in a result folder, of every run of a sweep
(``DIR/KEY=VALUE/``, its folder's summary.json says "sweep") and of every evaluation of a design
(``DIR/evaluations/*/``).  A folder that is none of these is refused, whatever its sub-folders hold.

summary.json says ``running`` until its run ends (:class:`gelsurf.output.ResultDir`); a
process killed by SIGKILL, or a machine that went down, never changes it.  So a
``running`` summary is checked against the process that wrote it (its ``pid``, ``host``
and ``pid_started``): alive, the run is ``running``; gone, it is ``stopped``, and its
checkpoint says where ``--resume`` continues from.
"""

from __future__ import annotations

import dataclasses
import json
import shlex
import socket
from pathlib import Path

from . import checkpoint
from .errors import GelsurfError
from .output import BEFORE_FIRST_STEP, LOCK, SUMMARY, lock_owner, process_alive

STATES = ("running", "stopped", "partial", "failed", "complete")


@dataclasses.dataclass(frozen=True)
class RunStatus:
    """The state (one of :data:`STATES`) of the run in ``folder``, a sentence on it, its
    last converged time (s, if known) and the command that continues it (if any)."""

    folder: Path
    state: str
    detail: str
    last_converged_time_s: float | None = None
    resume: str | None = None

    def line(self) -> str:
        return f"{self.folder}: {self.state}: {self.detail}"


def _time(t) -> str:
    return f"t = {t:.6g} s" if isinstance(t, (int, float)) else "an unknown time"


def _checkpoint_time(folder: Path) -> float | None:
    """The time of the newest whole checkpoint in ``folder`` (rank 0's under MPI), or None."""
    for name in checkpoint.names(0):
        try:
            return checkpoint.read(folder / name)[0]["where"]["time_s"]
        except (checkpoint.CheckpointError, KeyError, TypeError):
            continue
    return None


def _alive(folder: Path, summary: dict) -> bool | None:
    """Whether the process that writes ``folder`` lives: None if it ran on another host."""
    pid = summary.get("pid")
    if pid is None:  # written by a gelsurf older than the pid in summary.json: ask the lock
        return lock_owner(folder / LOCK) is not None
    if summary.get("host") != socket.gethostname():
        return None
    return process_alive(int(pid), summary.get("pid_started"))


def _stopped(folder: Path, summary: dict) -> RunStatus:
    t = summary.get("last_converged_time_s")
    stage = "".join(f", {k} {summary[k]}" for k in ("mode", "model") if k in summary)
    where = f"killed or crashed after the step to {_time(t)}{stage} (summary updated {summary.get('updated', '?')})"
    if "sweep" in summary:
        return RunStatus(folder, "stopped", f"{where}; a sweep is not resumed as a whole: resume each of its "
                                            "runs that is not complete, as listed", t)
    t_saved = _checkpoint_time(folder)
    if t_saved is None:
        return RunStatus(folder, "stopped", f"{where}; it wrote no checkpoint, so it cannot be resumed: run it "
                                            "again (--force)", t)
    resume = checkpoint.resume_command(summary.get("scenario", "SCENARIO"), shlex.quote(str(folder)),
                                       int(summary.get("mpi_ranks", 1)))
    return RunStatus(folder, "stopped", f"{where}; resume with: {resume} (it continues from the checkpoint "
                                        f"at {_time(t_saved)})", t, resume)


def of_folder(folder) -> RunStatus:
    """The :class:`RunStatus` of the result folder ``folder`` (GelsurfError if it has no
    readable summary.json)."""
    folder = Path(folder)
    try:
        summary = json.loads((folder / SUMMARY).read_text())
        state = summary["status"]
    except FileNotFoundError:
        raise GelsurfError(f"'{folder}' is not a gelsurf result folder: it has no {SUMMARY}") from None
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise GelsurfError(f"'{folder / SUMMARY}' cannot be read as a gelsurf summary ({err})") from None
    t = summary.get("last_converged_time_s")
    if state == "complete":
        return RunStatus(folder, state, f"finished {summary.get('finished', '?')}")
    if state == "failed" and summary.get(BEFORE_FIRST_STEP) is True:
        return RunStatus(folder, state, f"{summary.get('reason', 'no reason recorded')} (before its first time "
                                        f"step: no result, a new run may reuse the folder without --force)", t)
    if state == "failed":
        return RunStatus(folder, state, f"{summary.get('reason', 'no reason recorded')} (last converged "
                                        f"state at {_time(t)})", t)
    if state == "partial":
        resume = summary.get("resume")
        return RunStatus(folder, state, f"{summary.get('reason', 'stopped')} at {_time(t)}"
                                        + (f"; resume with: {resume}" if resume else ""), t, resume)
    if state != "running":
        raise GelsurfError(f"'{folder / SUMMARY}' has an unknown status {state!r}")
    alive = _alive(folder, summary)
    if alive is None:
        return RunStatus(folder, state, f"by pid {summary['pid']} on host {summary.get('host')}, which is not "
                                        f"this host, so it is not checked; last converged at {_time(t)}, "
                                        f"updated {summary.get('updated', '?')}", t)
    if alive:
        return RunStatus(folder, state, f"pid {summary.get('pid', '?')}, last converged at {_time(t)}, "
                                        f"updated {summary.get('updated', '?')}", t)
    return _stopped(folder, summary)


def _has_summary(folder: Path) -> bool:
    try:
        return (folder / SUMMARY).is_file()
    except OSError:  # a folder this user may not enter
        return False


def _subfolders(folder: Path) -> list[Path]:
    try:
        return sorted(p for p in folder.iterdir() if p.is_dir())
    except OSError as err:
        raise GelsurfError(f"cannot read the folder '{folder}': {err.strerror or err}") from None


def _sweep_key(folder: Path) -> str | None:
    """The key of the sweep whose summary.json is in ``folder``, or None if that is no sweep's."""
    try:
        sweep = json.loads((folder / SUMMARY).read_text()).get("sweep")
    except (OSError, ValueError, AttributeError):
        return None
    return sweep.get("key") if isinstance(sweep, dict) and isinstance(sweep.get("key"), str) else None


def report(folder) -> list[RunStatus]:
    """The status of the result folder ``folder``, followed, for a sweep's folder (its summary.json
    has "sweep"), by that of each of its runs ``KEY=VALUE/`` in order of their names; for a design's
    folder (it holds ``design_request.json``, no summary.json), that of each of its evaluations.
    A GelsurfError if ``folder`` is neither.
    """
    from .design import EVALUATIONS, REQUEST

    folder = Path(folder)
    if not folder.is_dir():
        raise GelsurfError(f"'{folder}': no such result folder")
    if (folder / SUMMARY).exists():
        own = of_folder(folder)
        key = _sweep_key(folder)
        runs = [p for p in _subfolders(folder) if p.name.startswith(f"{key}=") and _has_summary(p)] if key else []
        return [own, *(of_folder(p) for p in runs)]
    if (folder / REQUEST).is_file():
        evaluations = folder / EVALUATIONS
        runs = [p for p in _subfolders(evaluations) if _has_summary(p)] if evaluations.is_dir() else []
        if not runs:
            raise GelsurfError(f"'{folder}' is a design folder with no evaluation yet (none in {evaluations})")
        return [of_folder(p) for p in runs]
    held = [p for p in _subfolders(folder) if _has_summary(p)]
    if not held:
        raise GelsurfError(f"'{folder}' is not a gelsurf result folder: neither it nor a sub-folder has a {SUMMARY}")
    names = ", ".join(p.name for p in held[:3]) + (f" and {len(held) - 3} more" if len(held) > 3 else "")
    raise GelsurfError(f"'{folder}' is not a gelsurf result folder: it has no {SUMMARY} (of its sub-folders, "
                       f"{names} {'holds' if len(held) == 1 else 'hold'} a result: give one of them, e.g. "
                       f"gelsurf status {shlex.quote(str(held[0]))})")
