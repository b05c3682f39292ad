"""Checkpoints of a run, and a clean stop on SIGTERM/SIGINT.

A checkpoint is one ``.npz`` file in the result folder: the state's arrays (``a0``,
``a1``, ...), ``meta`` (JSON: format version, the run's scenario, mesh level, parameters
and their hash, the content with references to the arrays) and ``sha256`` (of meta and
arrays), checked on reading, so a damaged or truncated file is refused, never loaded.
The newest is ``checkpoint.npz``, the one before ``checkpoint.prev.npz`` (the fallback);
both are written atomically, so a SIGKILL always leaves a whole one.  Under MPI every rank
writes its own pair (:func:`names`), valid for a resume on as many ranks (the mesh is then
split alike), and the ranks agree on when to stop.

:func:`gelsurf.stepping.integrate` calls a :class:`Hook` at its start and after every
accepted step.  It records the converged time in summary.json
(:meth:`gelsurf.output.ResultDir.progress`); every ``every`` steps it writes a checkpoint
and drops the reused factorisations (``problem.restore_state``), as a resumed run starts
without them: a run resumed from such a checkpoint repeats the uninterrupted run bit for
bit.  The first SIGTERM/SIGINT makes the hook write a checkpoint after the current step and
raise :class:`Interrupted`; a second one raises KeyboardInterrupt at once.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import hashlib
import json
import os
import signal
import zipfile
from pathlib import Path

import numpy as np

from . import parallel
from .errors import GelsurfError
from .output import atomic_write

VERSION = 1
LATEST, PREVIOUS = "checkpoint.npz", "checkpoint.prev.npz"
DEFAULT_EVERY = 10


def names(rank: int = 0) -> tuple[str, str]:
    """(newest, previous) checkpoint file names of MPI rank ``rank`` (rank 0 and serial runs:
    LATEST, PREVIOUS; under MPI each rank saves its own part of the state)."""
    return (LATEST, PREVIOUS) if rank == 0 else (f"checkpoint.rank{rank}.npz", f"checkpoint.rank{rank}.prev.npz")


class CheckpointError(GelsurfError):
    """A checkpoint is missing, damaged, or does not fit the run that should continue from it."""


class Interrupted(KeyboardInterrupt):
    """A run stopped by signal ``signum`` after a converged step; ``summary`` holds the
    partial summary's items (reason, last_converged_time_s, checkpoint, resume)."""

    def __init__(self, signum: int, message: str, summary: dict):
        super().__init__(message)
        self.signum, self.summary = signum, summary


def config_hash(run: dict) -> str:
    """SHA-256 of what makes two runs the same: scenario, mesh level, parameters."""
    key = {k: run.get(k) for k in ("scenario", "mesh_level", "parameters")}
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()


# --- the file ----------------------------------------------------------------------------


def _encode(obj, arrays: dict):
    """``obj`` as JSON data, its arrays moved to ``arrays`` (tuples and dicts with keys
    other than strings survive the round trip)."""
    if isinstance(obj, np.ndarray):
        name = f"a{len(arrays)}"
        arrays[name] = np.ascontiguousarray(obj)
        return {"$array": name}
    if isinstance(obj, tuple):
        return {"$tuple": [_encode(v, arrays) for v in obj]}
    if isinstance(obj, list):
        return [_encode(v, arrays) for v in obj]
    if isinstance(obj, dict):
        if all(isinstance(k, str) and not k.startswith("$") for k in obj):
            return {k: _encode(v, arrays) for k, v in obj.items()}
        return {"$items": [[_encode(k, arrays), _encode(v, arrays)] for k, v in obj.items()]}
    if isinstance(obj, np.generic):
        return obj.item()
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    raise TypeError(f"cannot checkpoint a {type(obj).__name__}")


def _decode(obj, arrays: dict):
    if isinstance(obj, list):
        return [_decode(v, arrays) for v in obj]
    if isinstance(obj, dict):
        if "$array" in obj:
            return arrays[obj["$array"]]
        if "$tuple" in obj:
            return tuple(_decode(v, arrays) for v in obj["$tuple"])
        if "$items" in obj:
            return {_decode(k, arrays): _decode(v, arrays) for k, v in obj["$items"]}
        return {k: _decode(v, arrays) for k, v in obj.items()}
    return obj


def _digest(text: str, arrays: dict) -> str:
    h = hashlib.sha256(text.encode())
    for name in sorted(arrays):
        a = arrays[name]
        h.update(f"{name}:{a.dtype.str}:{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def write(path, content, meta: dict) -> None:
    """Write ``content`` (nested dicts/lists/tuples of numbers, strings and arrays) with
    ``meta`` to the checkpoint file ``path``, atomically."""
    arrays: dict = {}
    text = json.dumps({**meta, "version": VERSION, "content": _encode(content, arrays)})  # keeps dict order
    blob = {"meta": np.frombuffer(text.encode(), np.uint8),
            "sha256": np.frombuffer(_digest(text, arrays).encode(), np.uint8), **arrays}
    atomic_write(path, lambda fh: np.savez(fh, **blob), binary=True)


def read(path) -> tuple[dict, object]:
    """(meta, content) of the checkpoint file ``path``; CheckpointError naming the file and
    what is wrong with it unless it is whole, of this format version and self-consistent."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            blob = {name: data[name] for name in data.files}
        text, digest = blob.pop("meta").tobytes().decode(), blob.pop("sha256").tobytes().decode()
    except FileNotFoundError:
        raise CheckpointError(f"{path} does not exist") from None
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, UnicodeDecodeError) as err:
        raise CheckpointError(f"{path} is damaged or not a checkpoint ({type(err).__name__}: {err})") from None
    if _digest(text, blob) != digest:
        raise CheckpointError(f"{path} is damaged: its SHA-256 does not match its content")
    meta = json.loads(text)
    if meta.get("version") != VERSION:
        raise CheckpointError(f"{path} has checkpoint format version {meta.get('version')!r}; "
                              f"this gelsurf reads version {VERSION}")
    if meta.get("config_hash") != config_hash(meta.get("run", {})):
        raise CheckpointError(f"{path} is damaged: its configuration hash does not match its configuration")
    return meta, _decode(meta.pop("content"), blob)


def latest(folder) -> tuple[dict, object, str, list[str]]:
    """(meta, content, file name, problems with newer files) of the newest usable checkpoint
    in ``folder``; CheckpointError listing what is wrong with each if there is none.  Under
    MPI each rank reads its own files and all take the newest save that every rank has whole
    (a run killed while the ranks were writing leaves some of them one save ahead)."""
    order = names(parallel.rank())
    problems, usable = {}, {}  # name -> what is wrong with it; save count -> (meta, content, name)
    for name in order:
        try:
            meta, content = read(Path(folder) / name)
            usable.setdefault(meta.get("count", 0), (meta, content, name))
        except CheckpointError as err:
            problems[name] = str(err)
    everyone = parallel.gather({count: saved[0].get("ranks", 1) for count, saved in usable.items()})
    written = {ranks for saves in everyone for ranks in saves.values()}
    if written and parallel.ranks() not in written:
        n = max(written)
        how = f"with mpiexec -n {n}" if n > 1 else "without mpiexec"
        raise CheckpointError(f"'{folder}' was checkpointed by {n} MPI rank{'s' * (n > 1)}: resume it {how}")
    common = set.intersection(*(set(saves) for saves in everyone))
    if not common:
        where = f" that all {parallel.ranks()} MPI ranks share" if parallel.ranks() > 1 else ""
        raise CheckpointError(f"'{folder}' has no usable checkpoint{where}: "
                              f"{'; '.join(problems.values()) or 'the ranks saved different steps'}")
    meta, content, name = usable[max(common)]
    problems = [problems[n] for n in order[:order.index(name)] if n in problems]  # newer files refused
    return meta, content, name, problems


def copy_into(vector, array, what: str) -> None:
    """Copy a saved ``array`` into an NGSolve ``vector``; CheckpointError if the sizes differ."""
    values = vector.FV().NumPy()
    if np.shape(array) != values.shape:
        raise CheckpointError(f"the checkpoint's {what} has {np.size(array)} values, this problem's "
                              f"{values.size}: it was written for another mesh or discretisation")
    values[:] = array


# --- one run's checkpoints -----------------------------------------------------------------


class Checkpoints:
    """The checkpoints of the run in the ResultDir ``out``.  ``run`` identifies it (scenario,
    mesh_level, parameters, checkpoint_every = the ``every`` steps between checkpoints, 0:
    only on a signal).  ``saved`` is (meta, content, file name) of the checkpoint it resumes
    from, or None for a fresh run (which removes any old checkpoints in the folder).
    Scenarios read :attr:`resumed` (their saved state, or None) and ask :meth:`hook`;
    :attr:`stepped` says whether this run has taken an accepted time step."""

    def __init__(self, out, run: dict, saved=None):
        self.out, self.run, self.every = out, dict(run), int(run["checkpoint_every"])
        self.stop: int | None = None
        self.stepped = False
        self.resumed = saved[1]["scenario"] if saved else None
        self._stepping = saved[1]["stepping"] if saved else None
        self._names = names(parallel.rank())
        self._rotate = saved is not None and saved[2] == self._names[0]  # else the newest is stale or damaged
        self._count = saved[0].get("count", 0) if saved else 0  # saves so far: the same on every rank
        if saved is None:
            self.remove()

    def hook(self, collect, resume: bool = False, **details) -> Hook:
        """The hook for one integrate() call: ``collect()`` returns the scenario's state to save;
        ``resume``: this call continues the saved one; ``details`` (e.g. mode="onoff") go into
        messages and the partial summary."""
        return Hook(self, collect, self._stepping if resume else None, details)

    def save(self, content, time_s: float, details: dict) -> None:
        folder = self.out.path
        newest, previous = self._names
        if self._rotate and (folder / newest).exists():
            os.replace(folder / newest, folder / previous)
        self._count += 1
        meta = {"run": self.run, "config_hash": config_hash(self.run), "files": sorted(set(self.out.files)),
                "where": {"time_s": time_s, **details}, "count": self._count, "ranks": parallel.ranks(),
                "written": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")}
        write(folder / newest, content, meta)
        self._rotate = True

    def remove(self) -> None:
        """Delete the folder's checkpoints (a complete run no longer needs them): each MPI
        rank its own."""
        for name in self._names:
            (self.out.path / name).unlink(missing_ok=True)

    @contextlib.contextmanager
    def catch_signals(self):
        """Within: the first SIGINT/SIGTERM sets :attr:`stop` (the hook then stops the run after
        its current step), a second raises KeyboardInterrupt."""
        def handler(signum, frame):
            if self.stop is not None:
                raise KeyboardInterrupt(f"second {signal.Signals(signum).name}")
            self.stop = signum

        previous = {}
        try:
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous[sig] = signal.signal(sig, handler)
        except ValueError:  # not the main thread: signals stay as they are
            pass
        try:
            yield self
        finally:
            for sig, old in previous.items():
                signal.signal(sig, old)

    def interrupted(self, time_s: float, details: dict) -> Interrupted:
        name = signal.Signals(self.stop).name
        folder = self.out.path
        resume = resume_command(self.run["scenario"], folder, parallel.ranks())
        where = "".join(f", {k} {v}" for k, v in details.items())
        message = (f"interrupted by {name} at t = {time_s:.6g} s{where}; the last converged state is in "
                   f"{folder / LATEST}; continue with: {resume}")
        return Interrupted(self.stop, message, {"reason": f"interrupted by {name}", "last_converged_time_s": time_s,
                                                **details, "checkpoint": LATEST, "resume": resume})


def resume_command(scenario: str, folder, ranks: int = 1) -> str:
    """The command that continues the run of ``scenario`` in ``folder`` (on ``ranks`` MPI ranks)."""
    launch = f"mpiexec -n {ranks} " if ranks > 1 else ""
    return f"{launch}gelsurf run {scenario} --resume {folder}"


class Hook:
    """What :func:`gelsurf.stepping.integrate` calls (with its own state ``stepping``) at its
    start (``stepped=False``) and after every accepted step.  :attr:`stepping` is the saved
    state to continue from, or None."""

    def __init__(self, checkpoints: Checkpoints, collect, stepping, details):
        self.checkpoints, self.collect, self.stepping, self.details = checkpoints, collect, stepping, details

    def __call__(self, problem, stepping: dict, stepped: bool = True) -> None:
        ck = self.checkpoints
        ck.stepped = ck.stepped or stepped
        ck.out.progress(problem.time, **self.details)  # summary.json: alive, and how far
        stop = ck.stop  # read once: a signal may set it at any moment
        if parallel.ranks() > 1:  # a signal that reached any rank stops all of them after this step
            stop = max(s or 0 for s in parallel.gather(stop)) or None
        due = stepped and ck.every > 0 and stepping["stats"]["steps"] % ck.every == 0
        if due or stop is not None:
            ck.save({"scenario": self.collect(), "stepping": stepping}, problem.time, self.details)
        if due:  # drop the reused factorisations, as the run resumed from this checkpoint has none
            problem.restore_state(problem.checkpoint_state())
        if stop is not None:
            ck.stop = stop
            raise ck.interrupted(problem.time, self.details)


def continue_fields(writer, base, times) -> None:
    """Make a :class:`gelsurf.scenarios.fields.FieldWriter` of a resumed run number its files
    on after the ``times`` the interrupted run wrote to ``base*``: it writes them again
    (the writer counts the writes), the interrupted run's files moved aside meanwhile."""
    base = Path(base)
    aside = base.parent / f".{base.name}.resume"

    def move_aside():
        aside.mkdir(exist_ok=True)
        for path in [*base.parent.glob(f"{base.name}.*"), *base.parent.glob(f"{base.name}_*")]:
            if not (aside / path.name).exists():  # else the copy aside is the original (a resume cut short)
                os.replace(path, aside / path.name)

    def move_back():
        for path in aside.iterdir():
            os.replace(path, base.parent / path.name)
        aside.rmdir()

    parallel.on_root(move_aside)  # under MPI: rank 0 moves the files, every rank writes its part
    for t in times:
        writer.write(t)
    parallel.barrier()
    parallel.on_root(move_back)
