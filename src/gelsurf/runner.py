"""Running a scenario as library code: one run into a result folder (:func:`run`), the
continuation of an interrupted run from its checkpoint (:func:`resume`), and one run per value
of a configuration key (:func:`sweep`).  The command line (:mod:`gelsurf.cli`) and the design
tool (:mod:`gelsurf.design`) call these.

What a run computes is its configuration (a scenario's :class:`~gelsurf.config.Schema`); how it
is carried out (mesh level, linear solver, machine code, threads, checkpoints, overwriting) is a
:class:`RunOptions`, passed explicitly down to the scenario's ``run(cfg, out, options)``.

A scenario is an object with ``name``, ``schema`` and ``run`` (the registered ones derive from
:class:`gelsurf.scenarios.base.Scenario`, registry ``gelsurf.scenarios.SCENARIOS``).  Every run
writes a :class:`~gelsurf.output.ResultDir`: its summary.json says "complete", "failed" or
"partial" (stopped by SIGINT or SIGTERM after a converged step, see :mod:`gelsurf.checkpoint`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import difflib
import importlib
import json
import sys
from dataclasses import dataclass
from pathlib import Path

from . import checkpoint, parallel, solvers
from .checkpoint import Checkpoints, Interrupted
from .config import Schema, load_raw, parse_override
from .errors import ConfigError, GelsurfError
from .output import BEFORE_FIRST_STEP, SUMMARY, ResultDir

MESH_LEVELS = ("coarse", "default", "fine")


@dataclass(frozen=True)
class RunOptions:
    """How a scenario is run, as opposed to what it computes (its configuration).

    Parameters
    ----------
    mesh : str
        Mesh refinement level, one of :data:`MESH_LEVELS`.
    solver : str or None
        Linear solver of the Newton tangent, one of :data:`gelsurf.solvers.SOLVERS`; None is "auto".
    native_code : bool
        Compile the forms' integrands to machine code (:mod:`gelsurf.native`).
    threads : int or None
        Threads of every time step (1: sequential); None: all cores from
        :data:`gelsurf.stepping.TASK_MANAGER_MIN_DOFS` unknowns on, sequential below.
    checkpoint_every : int
        A resumable scenario writes a checkpoint every this many accepted time steps (0: only
        when stopped by SIGINT or SIGTERM).
    force : bool
        Overwrite a result already in the result folder.
    """

    mesh: str = "default"
    solver: str | None = None
    native_code: bool = False
    threads: int | None = None
    checkpoint_every: int = checkpoint.DEFAULT_EVERY
    force: bool = False


def scenarios() -> dict:
    """The registry ``gelsurf.scenarios.SCENARIOS`` ({name: scenario}), imported on the first call
    (it imports NGSolve); a :class:`~gelsurf.errors.GelsurfError` if no scenarios are installed."""
    try:
        return importlib.import_module("gelsurf.scenarios").SCENARIOS
    except ModuleNotFoundError as err:
        if err.name != "gelsurf.scenarios":
            raise
        raise GelsurfError("no scenarios are installed (module gelsurf.scenarios is missing)") from None


def find_scenario(name: str):
    """The registered scenario ``name`` (registry: ``gelsurf.scenarios.SCENARIOS``).

    Parameters
    ----------
    name : str
        The scenario's name, as ``gelsurf run NAME`` takes it; an unknown one is a
        :class:`~gelsurf.errors.GelsurfError` suggesting the closest.
    """
    registry = scenarios()
    if name not in registry:
        close = difflib.get_close_matches(name, list(registry), n=1)
        hint = f"did you mean '{close[0]}'? " if close else ""
        raise GelsurfError(f"unknown scenario '{name}'; {hint}available: {', '.join(sorted(registry)) or 'none'}")
    return registry[name]


def _scenario_of(scenario):
    return find_scenario(scenario) if isinstance(scenario, str) else scenario


def check_mesh_level(scenario, mesh: str | None) -> None:
    """Refuse a mesh level (``--mesh``; None: not given) for a scenario whose configuration names
    its own mesh file (a ``mesh.file`` key: the model file), which has no mesh levels."""
    if mesh is not None and "mesh.file" in scenario.schema.fields:
        raise ConfigError(f"--mesh {mesh}: scenario '{scenario.name}' takes its mesh from its configuration "
                          f"([mesh] file), which has no mesh levels: leave out --mesh (refine the mesh file "
                          f"instead)")


def _default_mesh(options: RunOptions):
    """``options.mesh`` if it is not the default level, else None (for :func:`check_mesh_level`)."""
    return None if options.mesh == "default" else options.mesh


def run(scenario, raw: dict | None = None, folder=None, options: RunOptions = RunOptions()) -> dict:
    """Run ``scenario`` once into the result folder ``folder``; returns its summary.json contents.

    A resumable scenario checkpoints every ``options.checkpoint_every`` steps and stops cleanly
    on SIGINT or SIGTERM (status "partial", then :class:`~gelsurf.checkpoint.Interrupted` is
    raised).  A run that fails leaves status "failed" and its error propagates; one that failed
    before its first time step (a resumable scenario's, else one that wrote no file) also records
    ``before_first_step``, and a new run may reuse its folder without ``force``.

    Parameters
    ----------
    scenario : Scenario or str
        The scenario, or its registered name.
    raw : dict or None
        Its configuration as :func:`gelsurf.config.load_raw` gives it (recorded in summary.json
        as "parameters"); None: the schema's defaults.
    folder : str or Path or None
        The result folder (default: ``SCENARIO-output``).
    options : RunOptions
        How the run is carried out.
    """
    scenario = _scenario_of(scenario)
    check_mesh_level(scenario, _default_mesh(options))
    raw = load_raw(scenario.schema) if raw is None else raw
    folder = f"{scenario.name}-output" if folder is None else folder
    return _run(scenario, raw, scenario.schema.parse(raw), folder, options)


def _run(scenario, raw: dict, config: dict, path, options: RunOptions, saved=None) -> dict:
    """:func:`run` with the configuration parsed (``config``), continuing from ``saved`` (a
    :func:`checkpoint.latest` result) if given."""
    info = {"scenario": scenario.name, "mesh_level": options.mesh, "parameters": raw,
            "linear_solver": solvers.describe(options.solver)}
    if parallel.ranks() > 1:
        info["mpi_ranks"] = parallel.ranks()
    resumable = getattr(scenario, "resumable", False)
    every = options.checkpoint_every
    with ResultDir(path, force=options.force, resume=saved is not None,
                   info=dict(info, resumed_from=saved[0]["where"]) if saved else info) as out:
        if saved:
            out.files = list(saved[0]["files"])
        if resumable:
            out.checkpoints = Checkpoints(out, dict(info, checkpoint_every=every), saved)
        try:
            with out.checkpoints.catch_signals() if resumable else contextlib.nullcontext():
                summary = scenario.run(config, out, options)
        except Interrupted as stop:
            out.partial(**stop.summary)
            raise
        except BaseException:
            if not saved and not (out.checkpoints.stepped if resumable else out.files):
                out.info[BEFORE_FIRST_STEP] = True  # the failed summary says so: the folder may be reused
            raise
        out.complete(summary)
    if resumable:
        out.checkpoints.remove()
    if parallel.is_root():
        print(f"gelsurf: {scenario.name} complete, results in {out.path}")
    return json.loads((out.path / SUMMARY).read_text())


def _recorded_status(folder: Path) -> str | None:
    """The status summary.json records in ``folder``, or None if it has none that can be read."""
    try:
        return json.loads((folder / SUMMARY).read_text()).get("status")
    except (OSError, ValueError, AttributeError):
        return None


def _flat(data: dict, prefix: str = "") -> dict:
    """A nested configuration as {dotted key: value}."""
    flat = {}
    for key, value in data.items():
        flat.update(_flat(value, f"{prefix}{key}.") if isinstance(value, dict) else {prefix + key: value})
    return flat


def resume(scenario, folder, options: RunOptions = RunOptions(), *, config_file=None, overrides=(),
           mesh: str | None = None, checkpoint_every: int | None = None) -> dict:
    """Continue the run in ``folder`` from its newest usable checkpoint, with the configuration,
    mesh level and checkpoint interval recorded there; returns its summary.json contents.  The
    resumed run is the same bit for bit as one never interrupted.

    Parameters
    ----------
    scenario : Scenario or str
        The scenario the run was started with (or its registered name); it must be resumable.
    folder : str or Path
        The run's result folder.
    options : RunOptions
        How the run goes on; its ``mesh`` and ``checkpoint_every`` are replaced by the recorded ones.
    config_file, overrides
        A TOML file and ``KEY=VALUE`` overrides (as :func:`gelsurf.config.load_raw` takes them);
        if given, the configuration they make must be the recorded one.
    mesh, checkpoint_every
        If given, they must equal the recorded ones.
    """
    scenario, folder = _scenario_of(scenario), Path(folder)
    if not getattr(scenario, "resumable", False):
        raise ConfigError(f"scenario '{scenario.name}' writes no checkpoints, so it cannot be resumed")
    check_mesh_level(scenario, mesh)
    if not folder.is_dir():
        raise ConfigError(f"--resume {folder}: no such result folder")
    if _recorded_status(folder) == "complete":
        raise ConfigError(f"'{folder}' holds a complete run: nothing to resume (run it again with --force "
                          f"to overwrite it)")
    meta, content, name, problems = checkpoint.latest(folder)
    for problem in problems:  # under MPI each rank's own files
        print(f"gelsurf: warning: {problem}; resuming from {folder / name}", file=sys.stderr)
    recorded_run = meta["run"]
    if recorded_run["scenario"] != scenario.name:
        raise ConfigError(f"--resume {folder}: it holds a '{recorded_run['scenario']}' run, not '{scenario.name}'")
    for flag, given, recorded in (("--mesh", mesh, recorded_run["mesh_level"]),
                                  ("--checkpoint-every", checkpoint_every, recorded_run["checkpoint_every"])):
        if given is not None and given != recorded:
            raise ConfigError(f"--resume {folder}: the run was started with {flag} {recorded}, not {given}")
    raw = recorded_run["parameters"]
    if config_file is not None or overrides:
        given, recorded = _flat(load_raw(scenario.schema, config_file, overrides)), _flat(raw)
        for key in sorted(set(given) | set(recorded)):
            if given.get(key) != recorded.get(key):
                raise ConfigError(f"--resume {folder}: {key} = {given.get(key)!r} differs from the run's "
                                  f"{key} = {recorded.get(key)!r}; resume without --config and --set to continue "
                                  f"with the recorded configuration")
    options = dataclasses.replace(options, mesh=recorded_run["mesh_level"],
                                  checkpoint_every=recorded_run["checkpoint_every"])
    return _run(scenario, raw, scenario.schema.parse(raw), folder, options, (meta, content, name))


def sweep_values(text: str) -> tuple[str, list]:
    """``"KEY=V1,V2,..."`` -> (KEY, values).

    Each Vi is read like a ``--set`` value (a TOML literal, else a plain string); the list is
    split on the commas outside quotes and brackets, so ``s='a,b',"c"`` and ``t=[1,2],[3]``
    give two values each.

    Parameters
    ----------
    text : str
        The key and its comma-separated values, as ``gelsurf run --sweep`` takes them.
    """
    key, sep, rest = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"--sweep {text!r}: expected KEY=V1,V2,..., e.g. --sweep body.G=1e4,2e4")
    parts, start, depth, quote, escaped = [], 0, 0, None, False
    for i, ch in enumerate(rest):
        if quote:  # inside '...' or "..." (where a backslash escapes the next character)
            if escaped:
                escaped = False
            elif ch == "\\" and quote == '"':
                escaped = True
            elif ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth = max(depth - 1, 0)
        elif ch == "," and depth == 0:
            parts.append(rest[start:i].strip())
            start = i + 1
    parts.append(rest[start:].strip())
    if parts == [""]:
        raise ConfigError(f"--sweep {key}: give at least one value, e.g. --sweep {key}=V1,V2")
    if "" in parts:
        raise ConfigError(f"--sweep {key}={rest}: empty value in the list")
    return key, [parse_override(f"{key}={part}")[1] for part in parts]


def default_sweep(scenario, overrides=()):
    """The scenario's default sweep (KEY, values), or None: none, or its key is fixed by one of
    ``overrides`` (then one plain run, as asked).

    Parameters
    ----------
    scenario : Scenario
        The scenario; its ``default_sweep`` (if any) is a (KEY, values) pair.
    overrides : list of str
        The ``KEY=VALUE`` overrides of the run.
    """
    default = getattr(scenario, "default_sweep", None)
    if default and default[0] not in (parse_override(text)[0] for text in overrides):
        return default[0], list(default[1])
    return None


def sweep(scenario, key: str, values: list, folder=None, options: RunOptions = RunOptions(), *,
          config_file=None, overrides=()) -> dict:
    """Run ``scenario`` once per value of ``key``, each into its own result folder
    ``FOLDER/KEY=VALUE/``; returns the sweep's summary.json contents.

    ``FOLDER`` is a result folder too: its summary.json holds ``"sweep"`` and ``"runs"`` (each
    run's status and its summary without "parameters") and whatever ``scenario.combine(runs,
    out)`` returns.  Every value is checked before anything runs.  A run that fails for a reason
    of its own (a GelsurfError: it does not converge, its supply is not taken up) is listed with
    status "failed" and its reason, and the others still run; the sweep is then failed, names
    those runs (a GelsurfError), and is not combined.  Anything else (a bug, an interrupt) stops
    the sweep at once, marks it failed naming the value, and propagates.

    Parameters
    ----------
    scenario : Scenario or str
        The scenario, or its registered name.
    key : str
        The dotted configuration key to vary.
    values : list
        Its values, each checked by the key's field.
    folder : str or Path or None
        The sweep's result folder (default: ``SCENARIO-output``).
    options : RunOptions
        How every run is carried out.
    config_file, overrides
        A TOML file and ``KEY=VALUE`` overrides (as :func:`gelsurf.config.load_raw` takes them);
        the swept value is applied after the overrides.
    """
    scenario = _scenario_of(scenario)
    check_mesh_level(scenario, _default_mesh(options))
    schema: Schema = scenario.schema
    plans = []  # (checked value, folder name, raw, config)
    for value in values:
        raw = load_raw(schema, config_file, [*overrides, (key, value)])
        config = schema.parse(raw)
        checked = schema.field(key).check(value, key)
        label = ("true" if value else "false") if isinstance(value, bool) else str(value)
        name = f"{key}={label}".translate(str.maketrans({"/": "_", "\\": "_", "\0": "_", "'": "", '"': ""}))
        if any(checked == p[0] or name == p[1] for p in plans):
            raise ConfigError(f"--sweep {key}: value {label} is given twice")
        plans.append((checked, name, raw, config))
    if not plans:
        raise ConfigError(f"--sweep {key}: give at least one value")
    out_dir = Path(folder or f"{scenario.name}-output")
    runs: list[dict] = []  # shared with the summary, so a failed sweep still lists the runs done
    info = {"scenario": scenario.name, "mesh_level": options.mesh,
            "sweep": {"key": key, "values": [p[0] for p in plans]}, "runs": runs}
    with ResultDir(out_dir, force=options.force, info=info) as out:
        for value, name, raw, config in plans:
            try:
                summary = _run(scenario, raw, config, out_dir / name, options)
            except GelsurfError as err:
                runs.append({"value": value, "directory": name, "status": "failed", "reason": str(err)})
                if parallel.is_root():
                    print(f"gelsurf: run {name} failed: {err}", file=sys.stderr)
                continue
            except BaseException as err:
                reason = (str(err) if isinstance(err, Interrupted) else "interrupted"
                          if isinstance(err, KeyboardInterrupt) else f"{type(err).__name__}: {err}")
                out.fail(f"run {name} failed: {reason}")
                raise
            runs.append({"value": value, "directory": name, "status": "complete", **{
                k: v for k, v in summary.items() if k not in ("parameters", "status", "value", "directory")}})
        if failed := [r["directory"] for r in runs if r["status"] == "failed"]:
            which = f"{len(failed)} of {len(runs)} runs failed"
            out.fail(f"{which}: {', '.join(failed)}")
            raise GelsurfError(f"sweep over {key}: {which} ({', '.join(failed)}; each one's reason is in its "
                               f"summary.json), results in {out.path}")
        combine = getattr(scenario, "combine", None)
        out.complete(dict((combine(runs, out) if combine else None) or {}))
    if parallel.is_root():
        print(f"gelsurf: {scenario.name} sweep over {key} complete ({len(runs)} runs), results in {out.path}")
    return parallel.on_root(lambda: json.loads((out.path / SUMMARY).read_text()))
