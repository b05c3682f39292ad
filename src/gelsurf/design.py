"""``gelsurf design SCENARIO``: the paper's "effective design tool" (its conclusion).

It varies configuration keys within bounds (``--vary KEY=LOW:HIGH``, ``KEY=log:LOW:HIGH``) to
minimise an objective of a scenario's results, on the keys scaled to [0, 1]: a misfit to a
target (a curve, a value) by bounded least squares (scipy's trust-region reflective method,
its forward differences run side by side: in this process and in worker processes), any
other objective by scipy's bounded Powell method (derivative free).  The processes stay for
the whole design and each meshes once (:func:`gelsurf.geometry.reusing`): an evaluation
costs its run alone.  Every evaluation is a normal result folder
under ``DIR/evaluations/``, named by the hash of its configuration: a repeated or resumed
design reuses the runs it finds complete.  A run that fails is a bad point, never a crash.
``DIR/design.json`` holds the best design, every evaluation and the optimiser's status;
``DIR/design.png`` the objective against evaluation (and the best curve beside the target,
or the scan of a single key).
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import multiprocessing
import os
import signal
import time
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np

from . import geometry, runner
from .checkpoint import Interrupted, config_hash
from .config import load_raw
from .errors import ConfigError, GelsurfError
from .output import write_json

FAILED = 1e30  # the objective of an evaluation whose run failed
REQUEST = "design_request.json"  # the design's arguments, for --resume
EVALUATIONS = "evaluations"  # the folder of the evaluations' result folders
KEYS = {"scenario", "vary", "objective", "target", "config", "set", "mesh", "budget", "start", "method",
        "jobs"}  # of a request


@dataclass(frozen=True)
class Variable:
    """A varied key between ``low`` and ``high``, on a log scale if ``log``."""

    key: str
    low: float
    high: float
    log: bool = False

    def at(self, u):
        """The key's value at ``u`` in [0, 1]."""
        return float(self.low * (self.high / self.low) ** u if self.log else self.low + u * (self.high - self.low))

    def unit(self, value):
        """The ``u`` in [0, 1] where the key is ``value`` (inside the bounds)."""
        if not self.low <= value <= self.high:
            raise ConfigError(f"--start {self.key}={value!r} is outside --vary's bounds [{self.low:g}, {self.high:g}]")
        return math.log(value / self.low) / math.log(self.high / self.low) if self.log else \
            (value - self.low) / (self.high - self.low)


def parse_vary(text, schema):
    """``"KEY=LOW:HIGH"`` or ``"KEY=log:LOW:HIGH"`` as a :class:`Variable` of a numeric key of ``schema``."""
    key, sep, rest = text.partition("=")
    parts = rest.split(":")
    log = parts[0] == "log"
    parts = parts[1:] if log else parts
    try:
        low, high = (float(p) for p in parts)
    except ValueError:
        raise ConfigError(f"--vary {text!r}: expected KEY=LOW:HIGH or KEY=log:LOW:HIGH, e.g. "
                          f"--vary onoff.off_at=3.6e4:5e4") from None
    field = schema.field(key.strip()) if sep else None
    if field is None or field.kind not in (float, "history", "chi_law"):  # a history or a chi law may be a number
        raise ConfigError(f"--vary {text!r}: {key.strip()!r} is not a number key of this scenario "
                          f"(gelsurf run SCENARIO --help-config lists them)")
    if not low < high or (log and not low > 0):
        raise ConfigError(f"--vary {text!r}: needs LOW < HIGH" + (" and LOW > 0 on a log scale" if log else ""))
    for value in (low, high):
        field.check(value, key.strip())
    return Variable(key.strip(), low, high, log)


def _columns(path, *keys):
    """The columns ``keys`` of the CSV file ``path``, as arrays."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return tuple(np.array([float(r[k]) for r in rows]) for k in keys)


def _target(path):
    """(hours, percent) of a target CSV with the columns ``time_h,released_percent``."""
    if path is None:
        raise ConfigError("this objective needs --target FILE.csv (columns time_h,released_percent)")
    try:
        hours, percent = _columns(path, "time_h", "released_percent")
    except (OSError, KeyError, ValueError, TypeError) as err:
        raise ConfigError(f"--target {path}: expected a CSV file with the columns time_h,released_percent "
                          f"({type(err).__name__}: {err})") from None
    if hours.size == 0:
        raise ConfigError(f"--target {path}: no rows")
    return hours, percent


def _onoff_curve(folder):
    """(hours, released percent) of the on-off mode of the drug-release run in ``folder``."""
    return _columns(Path(folder) / "release_onoff.csv", "t_h", "released_percent")


def _onoff_misfit(folder, target):
    """The on-off released percent of the drug-release run in ``folder`` minus the target's, at its hours."""
    return np.interp(target[0], *_onoff_curve(folder)) - target[1]


def _summary_value(summary, key):
    """The number at the dotted ``key`` of a summary."""
    value = summary
    for part in key.split("."):
        if not isinstance(value, dict) or part not in value:
            raise ConfigError(f"--objective {key}: summary.json has no {key!r}")
        value = value[part]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"--objective {key}: summary.json's {key!r} is not a number")
    return float(value)


def _number(text, name):
    try:
        return float(text)
    except ValueError:
        raise ConfigError(f"--objective {name!r}: {text!r} is not a number") from None


def _curvature_at(summary, chi_s):
    """The membrane model's curvature (1/m) at the coating's ``chi_s`` in a bilayer-comparison summary."""
    for row in summary["rows"]:
        if abs(row["chi_s"] - chi_s) <= 1e-12:
            return row["membrane"]["kappa_per_m"]
    listed = ", ".join(f"{row['chi_s']:g}" for row in summary["rows"])
    raise ConfigError(f"--objective curvature: chi_s = {chi_s:g} is not one of comparison.chi_s ({listed})")


class Objective(NamedTuple):
    """``measure(folder, summary)``: the number to minimise or, if ``residual``, the misfits
    whose root mean square is minimised (by least squares); ``settings``: the (key, value)
    pairs every evaluation is run with (what the measure does not read need not be run)."""

    measure: Callable
    residual: bool = False
    settings: tuple = ()

    def value(self, measured):
        return float(np.sqrt(np.mean(np.square(measured)))) if self.residual else float(measured)


def _hit(value_of, wanted, name, label):
    """The :class:`Objective` of ``value_of(summary)`` hitting ``wanted``: its relative misfit."""
    if wanted == 0:
        raise ConfigError(f"--objective {name!r}: the misfit is relative, {label} must not be 0")
    return Objective(lambda folder, summary: np.array([value_of(summary) / wanted - 1]), residual=True)


def objective(scenario, name, target_path=None):
    """The :class:`Objective` of ``--objective name``: drug-release's ``release_profile`` (the
    misfits, in percentage points, of the on-off released percent to the target CSV at its
    hours) and ``released_at`` (their largest magnitude); the crawler's ``speed`` (its last
    cycle's advance per hour, mm/h) and ``advance_per_cycle`` (mm), both maximised (their
    negatives are the objective); bilayer-comparison's ``curvature=KAPPA@CHI_S`` (the membrane
    model's kappa at chi_s relative to KAPPA, minus 1); for every scenario any number of
    summary.json by its dotted key: ``KEY`` minimises it, ``max:KEY`` maximises it,
    ``KEY=VALUE`` hits VALUE (the relative misfit)."""
    if scenario == "crawler" and name in ("speed", "advance_per_cycle"):  # maximised: their negatives minimised
        per_cycle = lambda summary: _summary_value(summary, "advance_per_cycle_mm")  # noqa: E731
        if name == "speed":
            return Objective(lambda folder, summary: -per_cycle(summary) / (_summary_value(summary, "period_s") / 3600))
        return Objective(lambda folder, summary: -per_cycle(summary))
    if scenario == "drug-release" and name in ("release_profile", "released_at"):
        target, onoff_only = _target(target_path), (("model.modes", "onoff"),)
        if name == "release_profile":
            return Objective(lambda folder, summary: _onoff_misfit(folder, target), residual=True, settings=onoff_only)
        return Objective(lambda folder, summary: float(np.max(np.abs(_onoff_misfit(folder, target)))),
                         settings=onoff_only)
    key, sep, wanted = name.partition("=")
    if scenario == "bilayer-comparison" and key == "curvature":
        kappa, at, chi_s = wanted.partition("@")
        if not (sep and at):
            raise ConfigError(f"--objective {name!r}: expected curvature=KAPPA@CHI_S, e.g. curvature=40@0.5")
        chi_s = _number(chi_s, name)
        return _hit(lambda summary: _curvature_at(summary, chi_s), _number(kappa, name), name, "KAPPA")
    if sep:
        return _hit(lambda summary: _summary_value(summary, key), _number(wanted, name), name, "VALUE")
    if key.startswith("max:"):
        return Objective(lambda folder, summary: -_summary_value(summary, key[4:]))
    return Objective(lambda folder, summary: _summary_value(summary, key))


_MESHES: dict = {}  # the meshes of this process's evaluations (geometry.reusing), kept while the design runs


def _evaluate_run(scenario_name, mesh, raw, folder):
    """Run one evaluation of ``scenario_name`` into ``folder``, its progress into ``folder``.log
    (in this process or a worker), on the mesh this process made before for the same geometry:
    (its summary or None, None or why it failed, its wall time)."""
    started, scenario, folder = time.perf_counter(), runner.find_scenario(scenario_name), Path(folder)
    options = runner.RunOptions(mesh=mesh, force=True, checkpoint_every=0)
    folder.parent.mkdir(parents=True, exist_ok=True)
    with open(folder.with_suffix(".log"), "w") as log, contextlib.redirect_stdout(log), \
            contextlib.redirect_stderr(log), geometry.reusing(_MESHES):
        try:
            summary, error = runner.run(scenario, raw, folder, options), None
        except GelsurfError as err:  # a configuration the run refuses, too, is a bad point
            summary, error = None, str(err)
        except Interrupted as stop:
            if multiprocessing.parent_process() is None:
                raise  # in the design's own process: the design stops
            log.flush()  # a worker that the stopped design terminated: its run is partial, it ends quietly
            os._exit(128 + stop.signum)
    return summary, error, time.perf_counter() - started


def _worker_started():
    """A worker ignores Ctrl-C: the design stops its workers with SIGTERM."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class _Budget(Exception):
    """The design has made its ``--budget`` evaluations."""


STEP = 0.01  # forward-difference step of least squares, in the keys scaled to [0, 1]


def _differences(u):
    """The points of the forward differences of :data:`STEP` at ``u`` (backward at the upper
    bound), and their steps."""
    steps = [STEP if x + STEP <= 1 else -STEP for x in u]
    return [np.array(u) + np.eye(len(u))[i] * h for i, h in enumerate(steps)], steps


class Design:
    """One design: evaluations of ``scenario`` with the ``variables`` set, cached under ``out``,
    ``jobs`` of them at a time (if ``jobs`` > 1, one in this process and the others in
    ``jobs`` - 1 worker processes, kept for the whole design)."""

    def __init__(self, scenario, variables, objective, request, out, jobs=1):
        self.scenario, self.variables, self.objective = scenario, variables, objective
        self.request, self.out, self.jobs = request, Path(out), jobs
        self.evaluations, self.seen, self.pool = [], {}, None

    def evaluate(self, points):
        """(objective, measured) at each scaled point (run, or read from a complete run of
        the same configuration), the new runs ``jobs`` at a time: this process runs every
        ``jobs``-th, the workers the others meanwhile."""
        points = [tuple(float(min(max(x, 0.0), 1.0)) for x in u) for u in points]
        new = list(dict.fromkeys(u for u in points if u not in self.seen))
        if len(self.evaluations) + len(new) > self.request["budget"]:
            raise _Budget
        todo = []
        for u in new:
            values = {v.key: v.at(x) for v, x in zip(self.variables, u)}
            raw = load_raw(self.scenario.schema, self.request["config"],
                           [*self.request["set"], *self.objective.settings, *values.items()])
            folder = self.out / EVALUATIONS / config_hash(
                {"scenario": self.scenario.name, "mesh_level": self.request["mesh"], "parameters": raw})[:16]
            summary = json.loads((folder / "summary.json").read_text()) if (folder / "summary.json").exists() else {}
            todo.append((u, values, raw, folder, summary if summary.get("status") == "complete" else None))
        runs = [(self.scenario.name, self.request["mesh"], raw, folder) for _, _, raw, folder, done in todo if not done]
        if self.jobs > 1 and len(runs) > 1:
            if self.pool is None:  # spawned: a forked NGSolve process deadlocks (measured)
                self.pool = ProcessPoolExecutor(self.jobs - 1, mp_context=multiprocessing.get_context("spawn"),
                                                initializer=_worker_started)
            theirs = {i: self.pool.submit(_evaluate_run, *run) for i, run in enumerate(runs) if i % self.jobs}
            mine = {i: _evaluate_run(*run) for i, run in enumerate(runs) if i not in theirs}
            ran = iter([mine[i] if i in mine else self._result(theirs[i]) for i in range(len(runs))])
        else:
            ran = (_evaluate_run(*run) for run in runs)
        for u, values, _raw, folder, done in todo:
            self._record(u, values, folder, *((done, None, 0.0) if done else next(ran)), cached=done is not None)
        return [self.seen[u] for u in points]

    def _result(self, future):
        """What a worker's run gave; a worker that died makes its run a failed one."""
        try:
            return future.result()
        except BrokenProcessPool as err:
            self.pool = None  # a new one for the next points
            return None, f"its worker process died ({err})", None

    def _stop_workers(self):
        """Terminate the worker processes: their runs stop after their current step."""
        if self.pool is not None:
            for process in multiprocessing.active_children():  # the pool's workers (Python 3.14: terminate_workers)
                process.terminate()
            self.pool.shutdown(cancel_futures=True)
            self.pool = None

    def _record(self, u, values, folder, summary, error, wall, cached):
        value, measured = FAILED, None
        if error is None:
            try:
                measured = self.objective.measure(folder, summary)
                value = self.objective.value(measured)
            except (GelsurfError, FileNotFoundError) as err:
                error = str(err)
        status = "complete" if error is None else f"failed: {error}"
        self.evaluations.append({"parameters": values, "objective": None if error else value, "status": status,
                                 "cached": cached, "wall_time_s": wall,
                                 "directory": str(folder.relative_to(self.out))})
        shown = ", ".join(f"{k}={v:.6g}" for k, v in values.items())
        print(f"gelsurf design: {len(self.evaluations)}: {shown} -> " + (f"{value:.6g}" if error is None else status)
              + (" (cached)" if cached else f" ({wall:.1f} s)" if wall is not None else ""), flush=True)
        self.seen[u] = (value if math.isfinite(value) else FAILED, measured)

    def _powell(self, x0):
        from scipy.optimize import minimize

        return minimize(lambda u: self.evaluate([u])[0][0], x0, method="Powell", bounds=[(0.0, 1.0)] * len(x0),
                        options={"maxfev": self.request["budget"], "xtol": 1e-4, "ftol": 1e-10})

    def _least_squares(self, x0):
        """scipy's trust-region reflective least squares; each Jacobian by :func:`_differences`,
        its points evaluated side by side.  The starting point's differences run with it (its
        Jacobian is always asked next), and so do each trial point's where that takes no more
        rounds of ``jobs`` runs than the differences alone (k keys, k not a multiple of ``jobs``):
        its Jacobian is asked next if the step is taken; a step not taken wastes them."""
        from scipy.optimize import least_squares

        bad = None  # the misfits of a point whose run failed, once the starting point has given their shape

        def fun(u):
            nonlocal bad
            measured = self.evaluate([u, *_differences(u)[0]] if bad is None or len(u) % self.jobs else [u])[0][1]
            if bad is None:
                if measured is None:
                    raise GelsurfError(f"design: the starting point's run failed "
                                       f"({self.evaluations[0]['status']}); give another --start")
                bad = np.full(np.shape(measured), 1e15)
            return bad if measured is None else measured

        def jac(u):
            f = fun(u)  # evaluated already
            points, steps = _differences(u)
            columns = [(m - f) / h if m is not None else np.zeros_like(f)  # a failed point: no slope that way
                       for h, (_, m) in zip(steps, self.evaluate(points))]
            return np.column_stack(columns)

        return least_squares(fun, x0, jac=jac, bounds=(0.0, 1.0), method="trf", xtol=1e-3, ftol=1e-10, gtol=1e-10)

    def optimise(self, method, start):
        """The optimisation by ``method`` ("least-squares" or "powell") from ``start`` ({key: value};
        the centre of the box for the keys it lacks), within the request's budget."""
        x0 = np.array([v.unit(start[v.key]) if v.key in start else 0.5 for v in self.variables])
        try:
            result = (self._least_squares if method == "least-squares" else self._powell)(x0)
            success, message = bool(result.success), str(result.message)
        except _Budget:
            success, message = False, f"the budget of {self.request['budget']} evaluations is spent"
        except Interrupted as stop:
            self._stop_workers()
            name = signal.Signals(stop.signum).name
            raise Interrupted(stop.signum, f"design stopped by {name} after {len(self.evaluations)} "
                                           f"evaluation{'' if len(self.evaluations) == 1 else 's'}; "
                                           f"continue with: gelsurf design {self.scenario.name} --resume {self.out}",
                              {}) from None
        finally:
            if self.pool is not None:
                self.pool.shutdown()
            _MESHES.clear()
        done = [e for e in self.evaluations if e["objective"] is not None]
        if not done:
            raise GelsurfError(f"design: every one of the {len(self.evaluations)} evaluations failed "
                               f"(the first: {self.evaluations[0]['status']})")
        best = min(done, key=lambda e: e["objective"])
        described = (f"least squares (scipy.optimize.least_squares, trf, bounded; forward differences of {STEP} "
                     f"of each range, {self.jobs} at a time)" if method == "least-squares"
                     else "Powell (scipy.optimize.minimize, bounded)")
        return {"best": best["parameters"], "objective": best["objective"], "best_directory": best["directory"],
                "evaluations": self.evaluations, "evaluation_count": len(self.evaluations),
                "optimizer": {"method": described, "success": success, "message": message,
                              "budget": self.request["budget"], "jobs": self.jobs}}


@contextlib.contextmanager
def _stopped_by_signals():
    """Within: SIGINT/SIGTERM between runs stop the design at once (a run stops after its step)."""
    def handler(signum, frame):
        raise Interrupted(signum, signal.Signals(signum).name, {})

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def _plot(result, path, variables, curve=None):
    """design.png: the objective against evaluation; beside it the best run's ``curve`` and the
    target ((hours, percent) pairs) if given, else for one key the objective against its value."""
    from .output import save_figure
    from .scenarios.plots import figure

    done = [e for e in result["evaluations"] if e["objective"] is not None]
    beside = curve is not None or len(variables) == 1
    fig = figure(figsize=(11 if beside else 6, 4))
    ax, *bx = fig.subplots(1, 2 if beside else 1, squeeze=False)[0]
    k = [i + 1 for i, e in enumerate(result["evaluations"]) if e["objective"] is not None]
    f = [e["objective"] for e in done]
    ax.plot(k, f, "o", ms=4, label="evaluation")
    ax.plot(k, np.minimum.accumulate(f), "-", label="best so far")
    ax.set_xlabel("evaluation")
    ax.set_ylabel("objective")
    if min(f) > 0:
        ax.set_yscale("log")
    ax.legend()
    if curve is not None:
        (t, released), (hours, percent) = curve
        bx[0].plot(t, released, "-", label="best design")
        bx[0].plot(hours, percent, "o", ms=3, label="target")
        bx[0].set_xlabel("time [h]")
        bx[0].set_ylabel("released [%] (on-off)")
        bx[0].legend()
    elif beside:
        (v,) = variables
        bx[0].plot([e["parameters"][v.key] for e in done], f, "o", ms=4)
        bx[0].set_xscale("log" if v.log else "linear")
        bx[0].set_xlabel(v.key)
        bx[0].set_ylabel("objective")
    fig.tight_layout()
    save_figure(fig, path, dpi=120)


def _best_curve(request, out, result):
    """(the best run's on-off release curve, the target) for drug-release's target objectives, else None."""
    if request["scenario"] != "drug-release" or request["objective"] not in ("release_profile", "released_at"):
        return None
    return _onoff_curve(out / result["best_directory"]), _target(request["target"])


def parse_start(text):
    """``"KEY=VALUE"`` of ``--start`` as (key, number)."""
    key, sep, value = text.partition("=")
    try:
        return key.strip(), float(value)
    except ValueError:
        raise ConfigError(f"--start {text!r}: expected KEY=VALUE with a number VALUE") from None


def run(args):
    """``gelsurf design``: the design asked for by ``args`` (or the one in ``--resume DIR``)."""
    if args.resume is not None:
        out = Path(args.resume)
        if not (out / REQUEST).exists():
            raise ConfigError(f"--resume {out}: no design there ({REQUEST} is missing)")
        try:
            request = json.loads((out / REQUEST).read_text())
        except (OSError, ValueError) as err:
            raise ConfigError(f"--resume {out}: cannot read {REQUEST} ({err})") from None
        if missing := sorted(KEYS - set(request) if isinstance(request, dict) else KEYS):
            raise ConfigError(f"--resume {out}: {REQUEST} is not a design request (it lacks {', '.join(missing)})")
    else:
        if not args.vary or args.objective is None:
            raise ConfigError("gelsurf design needs --vary KEY=LOW:HIGH (one or more) and --objective NAME")
        out = Path(args.out or f"{args.scenario}-design")
        request = {"scenario": args.scenario, "vary": args.vary, "objective": args.objective,
                   "target": str(Path(args.target).resolve()) if args.target else None,
                   "config": str(Path(args.config).resolve()) if args.config else None,
                   "set": args.set, "mesh": args.mesh or "default", "budget": args.budget,
                   "start": dict(parse_start(text) for text in args.start), "method": args.method, "jobs": args.jobs}
    scenario = runner.find_scenario(request["scenario"])
    if args.resume is None:
        runner.check_mesh_level(scenario, args.mesh)
    variables = [parse_vary(text, scenario.schema) for text in request["vary"]]
    goal = objective(scenario.name, request["objective"], request["target"])
    method = request["method"] or ("least-squares" if goal.residual else "powell")
    if method == "least-squares" and not goal.residual:
        raise ConfigError(f"--method least-squares: --objective {request['objective']} is not a misfit "
                          f"(release_profile, curvature=KAPPA@CHI_S or KEY=VALUE are)")
    # by default each trial point's k + 1 runs (it and its differences) in one round, up to two
    # processes per core (each on one BLAS thread): on two cores, two keys, 3 jobs took 30.6 s
    # against 37.9 s for 2 (docs/design_recovery.json)
    jobs = 1 if method == "powell" else request["jobs"] or min(len(variables) + 1, 2 * (os.cpu_count() or 1))
    if stray := sorted(set(request["start"]) - {v.key for v in variables}):
        raise ConfigError(f"--start {stray[0]}: not a key of --vary")
    for v in variables:  # a start outside the bounds: refused before the folder is made
        if v.key in request["start"]:
            v.unit(request["start"][v.key])
    load_raw(scenario.schema, request["config"], request["set"])  # a bad configuration: refused before any run
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / REQUEST, request)
    with _stopped_by_signals():
        result = Design(scenario, variables, goal, request, out, jobs).optimise(method, request["start"])
    result["vary"], result["objective_name"] = request["vary"], request["objective"]
    result["best"] = {v.key: result["best"][v.key] for v in variables}
    result["bounds"] = {v.key: {"low": v.low, "high": v.high, "log": v.log} for v in variables}
    write_json(out / "design.json", result)
    _plot(result, out / "design.png", variables, _best_curve(request, out, result))
    print(f"gelsurf design: best {result['best']} -> {result['objective']:.6g} after "
          f"{result['evaluation_count']} evaluations, results in {out}")
    return 0

