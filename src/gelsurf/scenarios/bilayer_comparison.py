"""``gelsurf run bilayer-comparison``: stretch Lambda_o and curvature kappa of the crawler's
axis against the coating's chi_s from three models (the paper's Figure `fig:compmemb3d`,
docs/theory.md#crawler): (a) the analytic plane-bending bilayer (:mod:`gelsurf.bilayer`),
(b) a full-3-D bilayer, the coating meshed as a gel layer of thickness beta h0,
(c) the membrane model, body of height (1 - beta) h0 whose bottom face is a swelling
material surface of thickness h = beta h0.

Equilibrium states, free of friction: the beam (quarter: symmetry planes x = 0 mid-length
and y = 0 mid-width) rests on a frictionless substrate along its bottom end edge, and
every other face is in the bath mu_e.  chi_s follows the crawler's law, linear in T
(docs/theory.md#crawler: 0.1 per K from 0.2 at 298 K), so the path chi_s = 0.2 -> 0.5 is a slow
temperature ramp; each chi_s is held for 1e4 diffusion times h0^2/D, so that the state
is the equilibrium to ~1e-8 (backward Euler with dt >> h0^2/D is a quasi-static solve).

The axis is the fibre y = 0, z = h0/2 of the whole height (in the membrane model 0.8 h0 -
h0/2 above the body's bottom).  Lambda_o is its deformed length over the central half of
the beam per reference length; kappa the curvature of a circle fitted to it there
(positive when the beam arches with its ends down, the coated side concave, as in
:mod:`gelsurf.bilayer`).

Checkpoints (:mod:`gelsurf.checkpoint`): the FE models run one after the other ("membrane",
then "full3d"); a checkpoint holds the running model, its problem state and the
(Lambda_o, kappa) recorded so far, and the results and cost of the models already
finished, so a resumed run continues the running model and never solves a finished one
again.  When a model finishes (and checkpoints are written every N > 0 steps) a checkpoint
is written at the start of the next, so a run stopped before the next model's first
checkpoint does not repeat the end of the finished one either.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np

from .. import geometry, parallel
from ..bilayer import bilayer_axis
from ..body import BodyMaterial
from ..boundary import Bath, EdgeSupport, Symmetry
from ..chi import ConstantChi, LinearChi
from ..config import Field, Schema, toml_text
from ..errors import ConfigError
from ..history import Constant, PiecewiseLinear
from ..membrane import Membrane
from ..problem import GelProblem
from ..stepping import StepControl, integrate
from . import beam_axis, plots
from .base import Scenario
from .common import CRAWLER_BEAM_SECTIONS, crawler_beam_fields, crawler_reference_stretches

MESH_MAXH = {"coarse": 1e-3, "default": 5e-4, "fine": 2.5e-4}  # times h0 / 2 mm
BATH_FACES = "anterior|side_back|top|bottom"
HOLD_DIFFUSION_TIMES = 1e4


def _chi_values(value, key):
    if not (isinstance(value, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        raise ConfigError(f"{key} = {toml_text(value)}: expected an array of numbers")
    values = [float(v) for v in value]
    if not values or any(not 0 <= v < 1 for v in values) or values != sorted(set(values)):
        raise ConfigError(f"{key} = {toml_text(value)}: expected increasing values in [0, 1)")
    return values


SCHEMA = Schema(
    [
        *crawler_beam_fields(),
        Field("comparison.chi_s", "chi_list", default=[0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5], parse=_chi_values,
              doc="coating mixing parameters compared (increasing)"),
        Field("model.full3d", bool, default=True, doc="also solve the full-3-D bilayer (the expensive model)"),
    ],
    sections={**CRAWLER_BEAM_SECTIONS, "comparison": "chi_s values", "model": "which models"},
)


@dataclass(frozen=True)
class Setup:
    """What the three models share: materials, reference stretches and the chi_s path."""

    cfg: dict
    lambda_o: float
    lambda_so: float
    chi_s_law: LinearChi

    @property
    def temperatures(self):
        c = self.cfg["coating"]
        return [c["T_0"] + (chi - c["chi_0"]) / c["slope"] for chi in self.cfg["comparison"]["chi_s"]]


def _setup(cfg):
    c = cfg["coating"]
    if cfg["comparison"]["chi_s"][0] < c["chi_0"]:
        raise ConfigError(f"comparison.chi_s starts below coating.chi_0 = {c['chi_0']}: the path rises from the "
                          f"reference state")
    return Setup(cfg, *crawler_reference_stretches(cfg), LinearChi(chi_0=c["chi_0"], T_0=c["T_0"], slope=c["slope"]))


def _path(setup):
    """The temperature history through the chi_s values: a ramp to each, then a hold of
    HOLD_DIFFUSION_TIMES h0^2/D; returns (history, hold ends)."""
    cfg = setup.cfg
    hold = HOLD_DIFFUSION_TIMES * cfg["beam"]["height"] ** 2 / cfg["body"]["D"]
    times, values, ends = [0.0], [cfg["coating"]["T_0"]], []
    for T in setup.temperatures:
        if T != values[-1]:
            times.append(times[-1] + hold)
            values.append(T)
        times.append(times[-1] + hold)
        values.append(T)
        ends.append(times[-1])
    return PiecewiseLinear(tuple(times), tuple(values)), ends


def build_problem(setup, model, options):
    cfg = setup.cfg
    b, c, beam = cfg["body"], cfg["coating"], cfg["beam"]
    L, width, h0, beta = beam["length"], beam["width"], beam["height"], beam["beta"]
    maxh = MESH_MAXH[options.mesh] * h0 / 2e-3
    body = BodyMaterial(G=b["G"], lambda_o=setup.lambda_o, D=b["D"], omega=b["omega"], chi=ConstantChi(b["chi"]))
    bcs = [Symmetry("posterior", "x"), Symmetry("side_front", "y"), EdgeSupport("contact_anterior", "z"),
           Bath(BATH_FACES, Constant(cfg["bath"]["mu_e"]))]
    history, ends = _path(setup)
    common = dict(temperature=history, mu_initial=cfg["bath"]["mu_e"], solver=options.solver,
                  native_code=options.native_code)
    if model == "full3d":
        mesh = geometry.beam_bilayer(L / 2, width / 2, h0, beta * h0, maxh=maxh)
        layer = BodyMaterial(G=c["Gs"], lambda_o=setup.lambda_so, D=b["D"], omega=b["omega"], chi=setup.chi_s_law)
        return GelProblem(mesh, {"body": body, "coating": layer}, bcs, **common), h0 / 2, ends
    mesh = geometry.beam(L / 2, width / 2, (1 - beta) * h0, maxh=maxh)
    membrane = Membrane("bottom", Gs=c["Gs"], lambda_so=setup.lambda_so, h=beta * h0, Ds=b["D"], omega=b["omega"],
                        chi_s=setup.chi_s_law)
    return GelProblem(mesh, body, bcs, membrane=membrane, **common), h0 / 2 - beta * h0, ends


def axis_stretch_and_curvature(problem, z_axis, length, samples=41):
    """(Lambda_o, kappa) of the deformed fibre y = 0, z = z_axis over the central half of a
    beam of ``length`` whose x = 0 face is its mid-length symmetry plane (see module doc)."""
    X = np.linspace(0.0, length / 4, samples)
    x, z = beam_axis.axis_points(problem, z_axis, X)
    return beam_axis.stretch_and_curvature(X, x, z, mirrored=True)


def _solve(setup, model, options, ck=None, finished=None):
    """The FE model's (Lambda_o, kappa) at every chi_s, with its size and cost.  ``ck``: the
    run's Checkpoints or None; ``finished``: the results and costs of the models solved before
    (see :func:`_model_state`), kept in each checkpoint."""
    started = time.perf_counter()
    problem, z_axis, ends = build_problem(setup, model, options)
    length = setup.cfg["beam"]["length"]
    results = []

    def record(p):
        if any(abs(p.time - t) <= 1e-9 * t for t in ends):
            results.append(axis_stretch_and_curvature(p, z_axis, length))

    saved = ck.resumed["current"] if ck and ck.resumed and ck.resumed["model"] == model else None
    if saved:
        problem.restore_state(saved["problem"])
        results.extend(tuple(r) for r in saved["results"])
    current = lambda: {"problem": problem.checkpoint_state(), "results": results}  # noqa: E731
    hook = ck.hook(lambda: {"model": model, "finished": finished, "current": current()}, resume=saved is not None,
                   model=model) if ck else None
    span = ends[0] if len(ends) == 1 else ends[1] - ends[0]  # the path's time per chi_s (ramp and hold)
    stats = integrate(problem, ends[-1], StepControl(dt_initial=span / 4, dt_max=span / 2), stops=ends,
                      on_step=record, progress=sys.stderr, checkpoint=hook, threads=options.threads)
    cost = {"elements": parallel.mesh_size(problem.mesh)["elements"], "dofs": problem.space.ndofglobal,
            "steps": stats.steps,
            "rejected_steps": stats.rejected, "newton_iterations": stats.newton_iterations,
            "tangent_assemblies": stats.tangent_assemblies, "wall_time_s": time.perf_counter() - started}
    return results, cost


def _model_state(solved):
    """A finished model's (results, cost) as plain data for a checkpoint."""
    results, cost = solved
    return {"results": [tuple(r) for r in results], "cost": dict(cost)}


class BilayerComparison(Scenario):
    name = "bilayer-comparison"
    schema = SCHEMA
    resumable = True  # uses out.checkpoints (gelsurf.checkpoint)

    def run(self, cfg, out, options):
        started = time.perf_counter()
        setup = _setup(cfg)
        b, c, beam = cfg["body"], cfg["coating"], cfg["beam"]
        chis, temps = cfg["comparison"]["chi_s"], setup.temperatures
        analytic = bilayer_axis(G=b["G"], Gs=c["Gs"], chi=b["chi"], chi_s=np.array(chis), lambda_o=setup.lambda_o,
                                lambda_so=setup.lambda_so, mu_e=cfg["bath"]["mu_e"], omega=b["omega"],
                                T=np.array(temps), h0=beam["height"], b=beam["width"], beta=beam["beta"])
        models = ("membrane", "full3d") if cfg["model"]["full3d"] else ("membrane",)
        ck = getattr(out, "checkpoints", None)
        saved = ck.resumed["finished"] if ck and ck.resumed else {}
        solved, finished = {}, {}  # finished: the models done, for the checkpoints
        for k, m in enumerate(models):
            restored = m in saved
            if restored:
                solved[m] = ([tuple(r) for r in saved[m]["results"]], dict(saved[m]["cost"]))
            else:
                solved[m] = _solve(setup, m, options, ck, finished)
            if ck:
                finished[m] = _model_state(solved[m])
                following = models[k + 1] if k + 1 < len(models) else None
                if following and not restored and ck.every > 0:
                    # the next model starts from scratch: resuming from here skips this one entirely
                    ck.save({"scenario": {"model": following, "finished": finished, "current": None},
                             "stepping": None}, 0.0, {"model": following})
        rows = []
        for k, (chi, T) in enumerate(zip(chis, temps)):
            row = {"chi_s": chi, "T": T,
                   "analytic": {"Lambda_o": float(analytic.Lambda_o[k]), "kappa_per_m": float(analytic.kappa[k])}}
            for m, (results, _) in solved.items():
                row[m] = {"Lambda_o": results[k][0], "kappa_per_m": results[k][1]}
            rows.append(row)
        columns = {"chi_s": chis, "T": temps}
        for m in ("analytic",) + models:
            columns[f"Lambda_o_{m}"] = [r[m]["Lambda_o"] for r in rows]
            columns[f"kappa_{m}_per_m"] = [r[m]["kappa_per_m"] for r in rows]
        out.write_csv("comparison.csv", columns)
        plots.bilayer_comparison(columns, ("analytic",) + models, out, "bilayer_comparison.png")
        return {
            "rows": rows,
            "lambda_o": setup.lambda_o,
            "lambda_so": setup.lambda_so,
            "bath_mu_e": cfg["bath"]["mu_e"],
            "mesh": {"level": options.mesh, **{m: {"elements": cost["elements"]} for m, (_, cost) in solved.items()}},
            "models": {m: cost for m, (_, cost) in solved.items()},
            "dofs": {m: cost["dofs"] for m, (_, cost) in solved.items()},
            "steps": {m: cost["steps"] for m, (_, cost) in solved.items()},
            "newton_iterations": {m: cost["newton_iterations"] for m, (_, cost) in solved.items()},
            "solve_wall_time_s": time.perf_counter() - started,
        }


SCENARIO = BilayerComparison()
