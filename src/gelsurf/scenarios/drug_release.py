"""``gelsurf run drug-release``: drug release from a hydrogel disk with a thermo-responsive
coating (the paper's subsection "Drug release from a hydrogel disk"; docs/theory.md#solutes).

A disk (10 mm x 1 mm, fully coated: S = top and rim) prepared at lambda_o = lambda_so =
1.5 sits in the bath it was prepared in; the drug (c = 1 at t = 0) leaves through S by
`eq:drugflux`, with a permeability that follows the coating's swelling J_s delta.  The
coating's chi_s(T) is the tanh law `eq:chib`: at 298 K it is open, at 303 K it shrinks
and nearly closes.  Two modes are run (``model.modes``): continuous (298 K) and on-off (303 K
from 12 h to 24 h).  The switches take ``onoff.switch_time`` (1 min by default) instead of being
instantaneous: from the closed to the open coating in one step Newton's method does not
converge on the finer meshes, at any dt (measured), and a minute is 1e-3 of the period
(an instantaneous ``onoff.history`` steps table gives the same release curves to 0.005 %
on the coarse mesh, where it converges).  Until the switch-off both modes are one problem
with one history, so when both run with these switches the on-off run continues the continuous
run's state at ``onoff.off_at`` (:class:`Branch`) instead of solving its first 12 h again.
"""

from __future__ import annotations

import sys
import time
from dataclasses import asdict
from typing import NamedTuple

import numpy as np

from .. import geometry, parallel
from ..boundary import Bath, Symmetry
from ..checkpoint import continue_fields
from ..config import Field, Schema
from ..equilibrium import bath_potential
from ..errors import ConfigError
from ..history import Constant, PiecewiseLinear, history_from_config
from ..problem import GelProblem
from ..solute import Solute
from ..stepping import RunStats, StepControl, integrate, time_split
from . import plots
from .base import Scenario
from .common import (
    FIRST_STEP_RULE,
    STEP_SIZE_RULES,
    body_fields,
    body_material,
    bounded,
    chi_field,
    coating,
    formulation_field,
    temperature_field,
    time_field,
    time_stepping,
    time_tolerance_field,
)
from .fields import FieldWriter

HOUR = 3600.0
REPORT_HOURS = (6, 12, 18, 24, 30, 36)
RATE_WINDOW_H = 0.5
# (maxh, maxh on top and rim) per level; the axisymmetric section, then the 1/8 disk.
MESHES = {True: {"coarse": (5e-4, 2e-4), "default": (2.5e-4, 1e-4), "fine": (2.5e-4, 5e-5)},
          False: {"coarse": (1e-3, 4e-4), "default": (1e-3, 2e-4), "fine": (5e-4, 1e-4)}}

SCHEMA = Schema(
    [
        *body_fields(),
        bounded("membrane.Gs", "modulus", "coating shear modulus (dry)", default=1e4),
        chi_field("membrane.chi_s", {"law": "tanh", "chi_L": 0.2, "chi_H": 0.6, "T_t": 301.0, "delta_T": 0.5},
                  "coating mixing parameter chi_s(T), eq:chib"),
        bounded("membrane.lambda_so", "stretch", "coating reference stretch", default=1.5),
        bounded("membrane.h", "thickness", "coating thickness", default=1e-6),
        bounded("membrane.Ds", "diffusivity_or_0", "coating solvent diffusivity", default=1e-9),
        bounded("drug.D", "diffusivity", "drug diffusivity in the gel", default=2e-12),
        bounded("drug.k", "permeability", "coating permeability at J_s delta = 1 (default D/h)", default=None),
        bounded("drug.n", "exponent", "exponent of J_s delta in eq:drugflux", default=10.0),
        bounded("drug.c_ext", "concentration", "external drug concentration (0: perfect sink; the drug starts at 1)",
                default=0.0),
        Field("drug.order", int, default=None, low=1, high=4,
              doc="polynomial order of the drug field (default 2 axisymmetric, 3 in 3-D)"),
        Field("geometry.radius", default=5e-3, unit="m", low=1e-6, high=1, doc="disk radius"),
        Field("geometry.thickness", default=1e-3, unit="m", low=1e-6, high=1, doc="disk thickness"),
        Field("model.axisymmetric", bool, default=True, doc="solve the r-z section (false: the 1/8 disk in 3-D)"),
        Field("model.modes", str, default="both", choices=("both", "continuous", "onoff"),
              doc="the modes run (a design on the on-off curve needs only that one)"),
        temperature_field("onoff.T_on", 298.0, "temperature while releasing"),
        temperature_field("onoff.T_off", 303.0, "temperature while off"),
        time_field("onoff.off_at", 12 * HOUR, "switch-off time"),
        time_field("onoff.on_at", 24 * HOUR, "switch-on time"),
        time_field("onoff.switch_time", 60.0, "duration of a switch"),
        bounded("onoff.history", "temperature",
                "T(t) of the on-off mode as a table {kind = 'linear'|'steps', t = [...], value = [...]} "
                "(replaces the switches above; off_at and on_at still place the rate windows; each of its values)",
                default=None, kind="history", parse=history_from_config),
        time_field("time.t_end", 36 * HOUR, "end time (>= 36 h)"),
        time_field("time.dt_max", 3600.0, "largest gel time step"),
        time_field("time.solute_step", 300.0, "largest drug time step"),
        Field("time.solute_scheme", str, default="bdf2", choices=("euler", "bdf2"),
              doc="drug time stepping: backward Euler or BDF2"),
        time_field("time.dt_initial", 10.0, "first step, and first step after each switch"),
        time_tolerance_field(),
        formulation_field(),
    ],
    sections={"body": "the gel disk", "membrane": "the thermo-responsive coating", "drug": "the drug",
              "onoff": "the on-off temperature history", "geometry": "the disk", "time": "time span and steps"},
    rules=(FIRST_STEP_RULE, *STEP_SIZE_RULES),
)


def histories(cfg):
    """{mode: T(t)} of the modes that ``model.modes`` runs (ConfigError for switches out of order)."""
    o = cfg["onoff"]
    if not o["off_at"] + o["switch_time"] < o["on_at"]:
        raise ConfigError(f"onoff.on_at = {o['on_at']!r} must come after onoff.off_at + onoff.switch_time")
    if not cfg["time"]["t_end"] >= 36 * HOUR:
        raise ConfigError(f"time.t_end = {cfg['time']['t_end']!r} s: the release is reported to 36 h (129600 s)")
    times = (0.0, o["off_at"], o["off_at"] + o["switch_time"], o["on_at"], o["on_at"] + o["switch_time"])
    if o["history"] is None and not (times[1] < times[2] and times[3] < times[4]):
        raise ConfigError(f"onoff.switch_time = {o['switch_time']!r} s is too short to be resolved at "
                          f"onoff.off_at = {o['off_at']!r} s (give a steps table in onoff.history for a sudden switch)")
    temps = (o["T_on"], o["T_on"], o["T_off"], o["T_off"], o["T_on"])
    onoff = o["history"] if o["history"] is not None else PiecewiseLinear(times, temps)
    both = {"continuous": Constant(o["T_on"]), "onoff": onoff}
    modes = cfg["model"]["modes"]
    return both if modes == "both" else {modes: both[modes]}


def mesh_and_symmetry(cfg, level):
    g, axisymmetric = cfg["geometry"], cfg["model"]["axisymmetric"]
    maxh, surface = MESHES[axisymmetric][level]
    maxh = min(maxh, g["thickness"] / 2)
    surface = min(surface, g["thickness"] / 4, maxh)
    if axisymmetric:
        mesh = geometry.disk_section(g["radius"], g["thickness"], maxh=maxh, surface_maxh=surface)
        return mesh, [Symmetry("axis", "r"), Symmetry("zsym", "y")]
    mesh = geometry.disk_eighth(g["radius"], g["thickness"], maxh=maxh, surface_maxh=surface)
    return mesh, [Symmetry("xsym", "x"), Symmetry("ysym", "y"), Symmetry("zsym", "z")]


def build_problem(cfg, mesh, symmetry, temperature, *, solver=None, native_code=False, differentiable=()):
    """The coated disk in its bath (mu_e from body.lambda_o, docs/theory.md#reference-state-and-bath),
    carrying the drug (``solver``, ``native_code``, ``differentiable``: GelProblem's)."""
    m, d = cfg["membrane"], cfg["drug"]
    T0 = float(temperature(0.0))
    body = body_material(cfg["body"])
    mu_e = bath_potential(body.lambda_o, G=body.G, chi=float(body.chi(T0)), omega=body.omega, T=T0)
    membrane = coating(cfg["membrane"], "top|rim", mu_e, T0, body.omega)
    drug = Solute(D=d["D"], k=d["k"] if d["k"] is not None else d["D"] / m["h"], n=d["n"], c_ext=d["c_ext"],
                  name="drug")
    problem = GelProblem(mesh, body, symmetry + [Bath("top|rim", Constant(mu_e))],
                         axisymmetric=cfg["model"]["axisymmetric"], temperature=temperature, mu_initial=mu_e,
                         membrane=membrane, solutes=[drug], solute_step=cfg["time"]["solute_step"],
                         solute_order=d["order"] or (2 if cfg["model"]["axisymmetric"] else 3),
                         solute_scheme=cfg["time"]["solute_scheme"], solver=solver, native_code=native_code,
                         differentiable=differentiable, formulation=cfg["model"]["formulation"],
                         **time_stepping(cfg))
    return problem


class Branch:
    """Where the on-off mode starts when it shares the continuous mode's history until ``at``
    (``onoff.off_at``, with the built-in switches): the continuous run keeps its state there
    (``state``: problem, series, snapshots and field-file times, as a checkpoint holds them) and
    writes the on-off mode's field files until then; the on-off run continues from that state."""

    def __init__(self, at):
        self.at, self.state = at, None


class Mode(NamedTuple):
    """One run of the disk: the problem at its end, the recorded series, the c_dr snapshots
    (by hour) and the stepping statistics."""

    problem: GelProblem
    series: dict
    snapshots: dict
    stats: object


def _run_mode(cfg, mesh, symmetry, temperature, out, name, snapshot_hours, options, ck=None, finished=None,
              branch=None):
    """Run one mode with the run's ``options``; ``ck``: the run's Checkpoints or None, ``finished``:
    the states of the modes run before (see :func:`_mode_state`), kept in each checkpoint; ``branch``:
    the :class:`Branch` that the continuous mode keeps and the on-off mode starts from, or None."""
    problem = build_problem(cfg, mesh, symmetry, temperature, solver=options.solver, native_code=options.native_code)
    drug, volume = problem.solutes[0], problem.integrate(1.0)
    o = cfg["onoff"]
    t_end = cfg["time"]["t_end"]
    # the steps land on the reported hours, the snapshots, the switches and the rate windows;
    # the curves record every step
    switches = list(temperature.breakpoints()) if hasattr(temperature, "breakpoints") else []
    window = RATE_WINDOW_H * HOUR
    stops = sorted({h * HOUR for h in REPORT_HOURS + snapshot_hours} | set(switches)
                   | {o["off_at"] - window, o["off_at"], o["on_at"], o["on_at"] + window})
    area = problem.integrate(1.0, boundary="top|rim")
    membrane_stretch = problem.area_stretch() * problem.thickness_stretch()  # of the current state, made once
    series = {k: [] for k in ("t_h", "T", "released_percent", "Js_delta_mean")}
    snapshots = {}
    fields_base = out.file(f"fields_{name}")
    fields = FieldWriter(problem, fields_base)
    written = []  # times of the VTK files
    keeps = branch is not None and name == "continuous"  # the state at branch.at, for the on-off mode
    if keeps:
        heir_base = out.file("fields_onoff")
        heir_fields = FieldWriter(problem, heir_base)  # the on-off mode's files until the branch

    def current():
        return {"problem": problem.checkpoint_state(), "series": series, "snapshots": snapshots, "fields": written}

    def record(p):
        series["t_h"].append(p.time / HOUR)
        series["T"].append(float(p.laws.T.Get()))
        series["released_percent"].append(100 * (1 - drug.amount() / volume))
        series["Js_delta_mean"].append(p.integrate(membrane_stretch, boundary="top|rim") / area)
        hour = round(p.time / HOUR, 9)
        if hour in snapshot_hours:
            snapshots[hour] = plots.section_values(p, drug.c)
            fields.write(p.time)
            written.append(p.time)
            if keeps and p.time <= branch.at:
                heir_fields.write(p.time)
        if keeps and hour == round(branch.at / HOUR, 9):
            branch.state = {**current(), "series": {k: list(v) for k, v in series.items()},
                            "snapshots": dict(snapshots), "fields": list(written)}

    saved = ck.resumed["current"] if ck and ck.resumed and ck.resumed["mode"] == name else None
    if keeps and saved:
        branch.state = ck.resumed.get("branch")
    start = saved or (branch.state if branch is not None and name == "onoff" else None)
    if start:
        problem.restore_state(start["problem"])
        series.update({k: list(v) for k, v in start["series"].items()})
        snapshots.update(start["snapshots"])
        written.extend(start["fields"])
        continue_fields(fields, fields_base, written)
        if keeps:
            continue_fields(heir_fields, heir_base, [t for t in written if t <= branch.at])
    else:
        record_start = {"t_h": 0.0, "T": float(temperature(0.0)), "released_percent": 0.0, "Js_delta_mean": 1.0}
        for key, value in record_start.items():
            series[key].append(value)
        fields.write(0.0)
        written.append(0.0)
        if keeps:
            heir_fields.write(0.0)
    kept = lambda: branch.state if branch is not None else None  # noqa: E731
    hook = ck.hook(lambda: {"mode": name, "finished": finished, "current": current(), "branch": kept()},
                   resume=saved is not None, mode=name) if ck else None
    control = StepControl(dt_initial=cfg["time"]["dt_initial"], dt_max=cfg["time"]["dt_max"])
    stats = integrate(problem, t_end, control, stops=stops, restarts=switches, on_step=record, progress=sys.stderr,
                      checkpoint=hook, threads=options.threads)
    return Mode(problem, series, snapshots, stats)


def _mode_state(mode):
    """A mode as plain data for a checkpoint (see :mod:`gelsurf.checkpoint`)."""
    return {"problem": mode.problem.checkpoint_state(), "series": mode.series, "snapshots": mode.snapshots,
            "stats": asdict(mode.stats)}


def _restore_mode(cfg, mesh, symmetry, temperature, saved, options):
    """A finished mode from its :func:`_mode_state`, its problem built with the run's ``options``."""
    problem = build_problem(cfg, mesh, symmetry, temperature, solver=options.solver, native_code=options.native_code)
    problem.restore_state(saved["problem"])
    return Mode(problem, saved["series"], saved["snapshots"], RunStats(**saved["stats"]))


def _at(series, hours):
    return float(np.interp(hours, series["t_h"], series["released_percent"]))


class DrugRelease(Scenario):
    name = "drug-release"
    schema = SCHEMA
    resumable = True  # uses out.checkpoints (gelsurf.checkpoint)

    def run(self, cfg, out, options):
        started = time.perf_counter()
        by_mode = histories(cfg)
        mesh, symmetry = mesh_and_symmetry(cfg, options.mesh)
        snapshot_hours = (6.0, 12.0, 24.0, 36.0)
        ck = getattr(out, "checkpoints", None)
        saved = ck.resumed["finished"] if ck and ck.resumed else {}
        results, finished = {}, {}  # finished: the states of the modes done, for the checkpoints
        o = cfg["onoff"]
        branch = Branch(o["off_at"]) if list(by_mode) == ["continuous", "onoff"] and o["history"] is None else None
        for name, history in by_mode.items():
            results[name] = (_restore_mode(cfg, mesh, symmetry, history, saved[name], options) if name in saved else
                             _run_mode(cfg, mesh, symmetry, history, out, name, snapshot_hours, options, ck, finished,
                                       branch))
            if ck:
                finished[name] = _mode_state(results[name])
        w = RATE_WINDOW_H
        off_h, on_h = o["off_at"] / HOUR, o["on_at"] / HOUR
        js_delta = lambda s, h: float(np.interp(h, s["t_h"], s["Js_delta_mean"]))  # noqa: E731
        rates, membrane_js_delta = {}, {}  # of the modes run
        if "continuous" in results:
            membrane_js_delta[f"{o['T_on']:g}"] = js_delta(results["continuous"].series, on_h)
        if "onoff" in results:
            onoff = results["onoff"].series
            rates["onoff"] = {"before_off": (_at(onoff, off_h) - _at(onoff, off_h - w)) / w,
                              "during_off": (_at(onoff, on_h) - _at(onoff, off_h)) / (on_h - off_h),
                              "after_on": (_at(onoff, on_h + w) - _at(onoff, on_h)) / w,
                              "window_h": w}
            membrane_js_delta[f"{o['T_off']:g}"] = js_delta(onoff, on_h)
        for name, mode in results.items():
            out.write_csv(f"release_{name}.csv", mode.series)
        plots.drug_release({n: r.series for n, r in results.items()}, {n: r.snapshots for n, r in results.items()},
                           out, "drug_release.png")
        problem = next(iter(results.values())).problem
        # the time split (both modes) goes to a file of its own: summary.json stays the same,
        # bit for bit, for a resumed run (only its wall-clock keys differ)
        wall = None if ck and ck.resumed else time.perf_counter() - started
        stats = [r.stats for r in results.values()]
        out.write_json("timings.json", {"time_split_s": time_split(wall, *stats),
                                        "solute_s": sum(s.solute_s for s in stats)})
        return {
            "model": "axisymmetric" if cfg["model"]["axisymmetric"] else "3-D (1/8 disk)",
            "released_percent": {name: {str(h): _at(r.series, h) for h in REPORT_HOURS} for name, r in results.items()},
            "release_rate_percent_per_h": rates,
            "membrane_Js_delta": membrane_js_delta,
            "bath_mu_e": problem.mu_initial,
            "mesh": {"level": options.mesh, **parallel.mesh_size(mesh)},
            "dofs": problem.space.ndofglobal,
            "drug_dofs": problem.solutes[0].space.ndofglobal,
            "steps": {name: r.stats.steps for name, r in results.items()},
            "rejected_steps": {name: r.stats.rejected for name, r in results.items()},
            "newton_iterations": {name: r.stats.newton_iterations for name, r in results.items()},
            "tangent_assemblies": {name: r.stats.tangent_assemblies for name, r in results.items()},
            "solve_wall_time_s": time.perf_counter() - started,
        }


SCENARIO = DrugRelease()
