"""Result folders that never look complete when they are not.

Every file is written atomically (temporary file in the same folder, fsync,
``os.replace``), so a reader sees the old file or the new one, never half of
one, also after a crash of the machine.  The refreshes of a running summary after
each step (:meth:`ResultDir.progress`) and the VTK files skip the fsync: a reader
still sees a whole file, but a crash of the machine (not of the process) may lose
them, or, on a file system that does not write a renamed file's data first, leave
them empty (``gelsurf status`` then says the summary cannot be read; ``--resume``
still continues from the checkpoint, which is durable).  ``summary.json`` says
``"status": "running"`` from the moment a run starts, and only :meth:`ResultDir.complete`
turns it into ``"complete"`` (for a summary whose numbers are finite: one that is not is a
failed run); a run that raises (or ends without completing) leaves ``"failed"`` with a
``"reason"``, one stopped by a signal ``"partial"`` (:meth:`ResultDir.partial`).
A process killed outright (SIGKILL, a crash) leaves ``"running"``: the summary names
the process that wrote it (``pid``, ``host``, ``pid_started``) and when (``updated``,
refreshed after every accepted step by :meth:`ResultDir.progress`), so that
:mod:`gelsurf.status` can tell a live run from a dead one.  A lock file holding the pid
keeps two runs out of one folder.  Under MPI only rank 0 writes (:mod:`gelsurf.parallel`).
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import datetime as dt
import json
import math
import os
import socket
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from . import parallel
from .errors import GelsurfError

SUMMARY = "summary.json"
LOCK = ".gelsurf.lock"
# what summary.json says of the process that writes it, and when it last did: not results
PROCESS_KEYS = ("pid", "host", "pid_started", "updated")
# true in the summary of a run that failed before its first time step: it holds no result, and a
# new run may reuse its folder without force (set by gelsurf.runner)
BEFORE_FIRST_STEP = "before_first_step"


def to_jsonable(obj: Any) -> Any:
    """``obj`` as strict-JSON data: NumPy scalars/arrays -> numbers/lists, non-finite floats
    -> None (null), paths and dates -> strings, dataclasses -> dicts.  TypeError otherwise."""
    if isinstance(obj, (str, bool, int)) or obj is None:
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, (np.ndarray, np.generic)):
        return to_jsonable(obj.tolist())
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, (dt.date, dt.time)):
        return obj.isoformat()
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return to_jsonable(dataclasses.asdict(obj))
    raise TypeError(f"cannot write {type(obj).__name__} to JSON: {obj!r}")


def first_non_finite(obj: Any, allowed=frozenset(), key: str = "") -> tuple[str, float] | None:
    """(dotted key, number) of the first number in ``obj`` (nested dicts and lists, NumPy
    scalars and arrays) that is not finite, or None; an infinity in ``allowed`` is accepted."""
    if isinstance(obj, dict):
        items = ((f"{key}.{k}" if key else str(k), v) for k, v in obj.items())
    elif isinstance(obj, (list, tuple, np.ndarray)):
        items = ((f"{key}[{i}]", v) for i, v in enumerate(obj))
    elif isinstance(obj, (float, np.floating)):
        number = float(obj)
        return None if math.isfinite(number) or number in allowed else (key, number)
    else:
        return None
    for child_key, value in items:
        if (found := first_non_finite(value, allowed, child_key)) is not None:
            return found
    return None


def _numbers(obj: Any):
    """Every float of ``obj`` (nested dicts and lists)."""
    if isinstance(obj, dict):
        obj = list(obj.values())
    if isinstance(obj, (list, tuple)):
        for value in obj:
            yield from _numbers(value)
    elif isinstance(obj, (float, np.floating)):
        yield float(obj)


class NonFiniteResult(GelsurfError):
    """A run's result holds a number that is not finite: the run failed (see :meth:`ResultDir.complete`)."""


def _now() -> str:
    return dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")


UNFINISHED_WRITE = ".*.tmp"  # the temporary file of an atomic_write, while (or if killed while) writing


def atomic_write(path, write: Callable, binary: bool = False, durable: bool = True) -> None:
    """Write ``path`` by ``write(fh)`` into a temporary file renamed over it; ``durable``: on
    the disk (fsync) before the rename, so that a crash of the machine leaves the old file or
    the new one."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o644)
        with os.fdopen(fd, "wb") if binary else os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            write(fh)
            fh.flush()
            if durable:
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_json(path, obj: Any, durable: bool = True) -> None:
    """Write ``obj`` as strict, indented JSON, atomically (``durable``: see :func:`atomic_write`)."""
    text = json.dumps(to_jsonable(obj), indent=2, allow_nan=False) + "\n"
    atomic_write(path, lambda fh: fh.write(text), durable=durable)


def write_csv(path, columns: dict[str, Any]) -> None:
    """Write equally long 1-D columns (header = the dict's keys), atomically; floats keep
    full precision."""
    cols = {str(k): np.asarray(v) for k, v in columns.items()}
    if not cols or any(c.ndim != 1 for c in cols.values()) or len({len(c) for c in cols.values()}) != 1:
        raise ValueError(f"write_csv needs equally long 1-D columns, got shapes "
                         f"{ {k: c.shape for k, c in cols.items()} }")

    def write(fh):
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(cols)
        writer.writerows(zip(*(c.tolist() for c in cols.values())))

    atomic_write(path, write)


def save_figure(fig, path, **savefig_kwargs) -> None:
    """``fig.savefig`` atomically; the format follows the file's suffix."""
    fmt = Path(path).suffix.lstrip(".") or "png"
    atomic_write(path, lambda fh: fig.savefig(fh, format=fmt, **savefig_kwargs), binary=True)


def process_started(pid: int) -> int | None:
    """When process ``pid`` started (clock ticks after boot, Linux ``/proc``), None where
    unknown; with the pid it names one process, as pids are reused."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            return int(fh.read().rsplit(")", 1)[1].split()[19])  # field 22, starttime
    except (OSError, ValueError, IndexError):
        return None


def process_alive(pid: int, started: int | None = None) -> bool:
    """Whether process ``pid`` (of this host) is alive, and is the one that started at
    ``started`` (:func:`process_started`) if that is known."""
    try:
        os.kill(pid, 0)
    except PermissionError:  # alive, owned by someone else
        pass
    except (OSError, OverflowError, ValueError):
        return False
    return started is None or process_started(pid) in (None, started)


def lock_owner(lock: Path) -> int | None:
    """Pid of the live process holding ``lock``, or None if the lock is stale or unreadable."""
    try:
        pid = int(lock.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None
    return pid if process_alive(pid) else None


class ResultDir:
    """One run's output folder.  Use as a context manager::

        with ResultDir(out, force=args.force, info={"scenario": name}) as rd:
            rd.write_csv("timeseries.csv", {...})
            rd.complete({"released_percent": 42.0})

    ``info`` is written into every state of summary.json (running, failed, partial, complete),
    with :data:`PROCESS_KEYS`.  ``resume=True`` reopens the folder of a run that did not
    complete, to continue it.
    """

    def __init__(self, path, force: bool = False, info: dict | None = None, resume: bool = False):
        self.path = Path(path)
        self.info = dict(info or {})
        self.status = "running"
        self.files: list[str] = []
        self._lock = self.path / LOCK
        self._writer = parallel.is_root()  # under MPI, rank 0 writes; the others only name files
        self._t0 = time.perf_counter()
        self._started = _now()
        self._process = {"pid": os.getpid(), "host": socket.gethostname(), "pid_started": process_started(os.getpid())}
        self._progress: dict = {}
        parallel.on_root(lambda: self._open(force, resume))

    def _open(self, force: bool, resume: bool) -> None:
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise GelsurfError(f"cannot create result folder '{self.path}': {err.strerror or err}") from None
        self._take_lock()
        for unfinished in self.path.glob(UNFINISHED_WRITE):  # left by a killed run; the lock is ours now
            unfinished.unlink(missing_ok=True)
        try:
            summary = self.path / SUMMARY
            if summary.exists() and (resume or not force):
                try:
                    recorded = json.loads(summary.read_text())
                    old = recorded.get("status", "unknown")
                except (OSError, ValueError, AttributeError):
                    recorded, old = {}, "unreadable"
                if resume and old == "complete":
                    raise GelsurfError(f"result folder '{self.path}' holds a complete result: nothing to resume")
                if not resume and not (old == "failed" and recorded.get(BEFORE_FIRST_STEP) is True):
                    hint = ", or --resume to continue it" if old in ("partial", "running") else ""
                    raise GelsurfError(f"result folder '{self.path}' already holds a result "
                                       f"(summary.json, status {old}); use --force to overwrite it{hint}")
            self._write_summary({})
        except BaseException:
            self._lock.unlink(missing_ok=True)
            raise

    def _take_lock(self) -> None:
        try:
            fd, tmp = tempfile.mkstemp(dir=self.path, prefix=".gelsurf.", suffix=".pid")
            with os.fdopen(fd, "w") as fh:
                fh.write(f"{os.getpid()}\n")
            try:
                for _ in range(2):
                    try:
                        os.link(tmp, self._lock)  # atomic create-with-content
                        return
                    except FileExistsError:
                        if (pid := lock_owner(self._lock)) is not None:
                            raise GelsurfError(f"result folder '{self.path}' is in use by another gelsurf "
                                               f"run (pid {pid}, lock file {LOCK})") from None
                        self._lock.unlink(missing_ok=True)  # stale: its process is gone
            finally:
                os.unlink(tmp)
        except OSError as err:
            raise GelsurfError(f"cannot lock result folder '{self.path}': {err.strerror or err}") from None
        raise GelsurfError(f"cannot lock result folder '{self.path}': lock file {LOCK} keeps reappearing")

    def _write_summary(self, items: dict, durable: bool = True) -> None:
        if not self._writer:
            return
        progress = self._progress if self.status != "complete" else {}
        summary = {"status": self.status, **self.info, **progress, **items}
        summary["status"] = self.status
        summary["started"] = self._started
        summary.update(self._process, updated=_now())
        if self.status != "running":
            summary["finished"] = summary["updated"]
            summary["wall_time_s"] = time.perf_counter() - self._t0
            summary["files"] = sorted(set(self.files))
        write_json(self.path / SUMMARY, summary, durable)

    def progress(self, time_s: float, **details) -> None:
        """Record a converged state at ``time_s`` (``details`` such as mode="onoff" say of
        which stage) in the running summary: ``last_converged_time_s`` and ``updated``, without
        fsync (one write per step; the summary that ends the run is durable)."""
        self._progress = {"last_converged_time_s": time_s, **details}
        if self.status == "running":
            self._write_summary({}, durable=False)

    def file(self, name: str) -> Path:
        """Path of an output file in the folder (recorded in the summary's "files")."""
        if name == SUMMARY:
            raise ValueError("summary.json is written by ResultDir.complete()")
        self.files.append(name)
        return self.path / name

    def write_json(self, name: str, obj: Any) -> None:
        path = self.file(name)
        if self._writer:
            write_json(path, obj)

    def write_csv(self, name: str, columns: dict[str, Any]) -> None:
        path = self.file(name)
        if self._writer:
            write_csv(path, columns)

    @property
    def writes(self) -> bool:
        """Whether this process writes the folder's files (rank 0 under MPI)."""
        return self._writer

    def save_figure(self, fig, name: str, **savefig_kwargs) -> None:
        path = self.file(name)
        if self._writer:
            save_figure(fig, path, **savefig_kwargs)

    def complete(self, summary: dict) -> None:
        """Write the final summary with status "complete" and release the folder.  A summary
        holding a number that is not finite is no result: NonFiniteResult (a GelsurfError)
        names it and the last converged time, and the folder stays running (a ``with`` block
        then marks it failed with that reason).  An infinity is accepted only where the run's
        configuration holds one too (``info["parameters"]``, e.g. a friction force ``inf``:
        blocked, echoed in the summary)."""
        allowed = frozenset(v for v in _numbers(self.info.get("parameters", {})) if math.isinf(v))
        found = first_non_finite(summary, allowed)
        if found is not None:
            key, number = found
            at = self._progress.get("last_converged_time_s")
            when = f" (the last converged state was at t = {at:.6g} s)" if at is not None else ""
            raise NonFiniteResult(f"the run's result {key} = {number} is not a finite number{when}: "
                                  f"no valid result, the run failed")
        self._finish("complete", summary)

    def fail(self, reason: str, **items) -> None:
        """Write status "failed" with ``reason`` (and ``items``) and release the folder."""
        self._finish("failed", {"reason": reason, **items})

    def partial(self, reason: str, last_converged_time_s: float, **items) -> None:
        """Write status "partial" (stopped early, its last converged state kept, e.g. in a
        checkpoint) with ``reason`` and ``last_converged_time_s``, and release the folder."""
        self._finish("partial", {"reason": reason, "last_converged_time_s": last_converged_time_s, **items})

    def _finish(self, status: str, items: dict) -> None:
        if self.status != "running":
            raise RuntimeError(f"result folder '{self.path}' is already {self.status}")
        self.status = status
        try:
            self._write_summary(items)
        except BaseException:
            self.status = "running"
            raise
        if self._writer:
            self._lock.unlink(missing_ok=True)

    def __enter__(self) -> ResultDir:
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        if self.status == "running":
            if exc is None:
                self.fail("the run ended without completing")
            elif isinstance(exc, KeyboardInterrupt):
                self.fail("interrupted")
            elif isinstance(exc, GelsurfError):
                self.fail(str(exc), **getattr(exc, "details", {}))
            else:
                self.fail(f"{type(exc).__name__}: {exc}")
        return False
