"""``gelsurf run free-swelling``: a gel cube (1/8 by symmetry) or disk (1/8 or its
axisymmetric section), prepared in equilibrium with one bath, relaxes in another.

The end state is the free-swelling equilibrium `eq:chemeq2`; the run reports how
close the finite-element state came to it.  The new bath is reached through an
exponential ramp of time constant ``bath.ramp_time`` (default a tenth of the
consolidation time L^2/c_v), as when a bath is exchanged: a sudden jump cannot be
resolved by any mesh at t = 0+.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from .. import geometry, parallel
from ..boundary import Bath, Symmetry
from ..config import Field, Schema
from ..equilibrium import bath_potential, swelling_stretch
from ..errors import ConfigError
from ..history import Constant, Exponential
from ..linear_poroelasticity import consolidation_coefficient
from ..problem import GelProblem
from ..stepping import StepControl, integrate, time_split
from . import plots
from .base import Scenario
from .common import (
    body_fields,
    body_material,
    bounded,
    coating,
    formulation_field,
    membrane_fields,
    series_checkpoints,
    temperature_field,
    time_field,
    time_stepping,
    time_tolerance_field,
)
from .fields import FieldWriter

MESH_DIVISIONS = {"coarse": 3, "default": 5, "fine": 8}

SCHEMA = Schema(
    [
        *body_fields(),
        bounded("bath.mu_e", "potential", "chemical potential of the new bath", default=-50.0),
        time_field("bath.ramp_time", None, "time constant of the bath exchange (default 0.1 L^2/c_v)"),
        Field("membrane.coated", bool, default=False, doc="coat the bath faces with a swelling material surface"),
        *membrane_fields(),
        temperature_field("temperature.T", 298.0, "temperature"),
        Field("geometry.shape", str, default="cube", choices=("cube", "disk"), doc="body shape"),
        Field("geometry.size", default=1e-3, unit="m", low=1e-6, high=1, doc="cube side or disk radius"),
        Field("geometry.thickness", default=5e-4, unit="m", low=1e-6, high=1, doc="disk thickness"),
        Field("model.axisymmetric", bool, default=False, doc="disk only: solve the r-z section"),
        Field("model.order", int, default=2, low=2, high=5,
              doc="displacement order, the chemical potential's one lower (BENCHMARKS.md: on a few boxes P3-P4 "
                  "reach a given error far sooner than P2)"),
        time_field("time.t_end", None, "end time (default 4 L^2/c_v, L = cube side or disk radius)"),
        Field("time.outputs", int, default=40, low=2, high=1000, doc="number of recorded times"),
        time_tolerance_field(),
        formulation_field(),
    ],
    sections={"body": "the gel", "membrane": "the coating (swelling material surface)", "bath": "the new bath",
              "geometry": "shape and size", "time": "time span"},
)


def _mesh_and_bcs(cfg, level):
    shape, size, thick = cfg["geometry"]["shape"], cfg["geometry"]["size"], cfg["geometry"]["thickness"]
    n = MESH_DIVISIONS[level]
    axisymmetric = cfg["model"]["axisymmetric"]
    if shape == "cube":
        if axisymmetric:
            raise ConfigError("model.axisymmetric = true needs geometry.shape = 'disk'")
        mesh = geometry.box(size, size, size, maxh=size / n)
        sym = [Symmetry("xmin", "x"), Symmetry("ymin", "y"), Symmetry("zmin", "z")]
        return mesh, sym, "xmax|ymax|zmax", size
    half = thick / 2
    if axisymmetric:
        mesh = geometry.disk_section(size, thick, maxh=min(size / (2 * n), half / 2))
        sym = [Symmetry("axis", "r"), Symmetry("zsym", "y")]
    else:
        mesh = geometry.disk_eighth(size, thick, maxh=min(size / n, half))
        sym = [Symmetry("xsym", "x"), Symmetry("ysym", "y"), Symmetry("zsym", "z")]
    return mesh, sym, "top|rim", size


class FreeSwelling(Scenario):
    name = "free-swelling"
    schema = SCHEMA
    resumable = True  # uses out.checkpoints (gelsurf.checkpoint)

    def run(self, cfg, out, options):
        started = time.perf_counter()
        b, T = cfg["body"], cfg["temperature"]["T"]
        chi0 = float(b["chi"](T))
        body = body_material(cfg["body"])
        mesh, sym, bath_faces, length = _mesh_and_bcs(cfg, options.mesh)
        props = dict(G=body.G, chi=chi0, omega=body.omega, T=T)
        mu0 = bath_potential(body.lambda_o, **props)
        mu1 = cfg["bath"]["mu_e"]
        try:
            target = swelling_stretch(mu1, lambda_o=body.lambda_o, **props)
        except ConfigError as err:
            raise ConfigError(f"bath.mu_e = {mu1!r} with body.G, body.chi, body.omega, body.lambda_o as given: "
                              f"{err}") from None
        c_v = consolidation_coefficient(lambda_o=body.lambda_o, D=body.D, **props)
        if not c_v > 0:
            raise ConfigError(f"body.chi = {chi0!r} (with body.G, body.omega, body.lambda_o as given): the reference "
                              f"state is unstable (consolidation coefficient c_v = {c_v:.3g} m^2/s <= 0)")
        tau = length**2 / c_v
        ramp = cfg["bath"]["ramp_time"] or 0.1 * tau
        t_end = cfg["time"]["t_end"] or 4 * tau
        bath = Exponential(mu0, mu1, ramp)
        coated = cfg["membrane"]["coated"]
        membrane = coating(cfg["membrane"], bath_faces, mu0, T, body.omega) if coated else None
        problem = GelProblem(mesh, body, sym + [Bath(bath_faces, bath)], axisymmetric=cfg["model"]["axisymmetric"],
                             temperature=Constant(T), mu_initial=mu0, membrane=membrane, order=cfg["model"]["order"],
                             solver=options.solver, native_code=options.native_code,
                             formulation=cfg["model"]["formulation"], **time_stepping(cfg))

        volume0 = problem.integrate(1.0)  # the mesh's own reference volume
        stops = np.geomspace(1e-3 * tau, t_end, cfg["time"]["outputs"])
        fields_base = out.file("fields")
        fields = FieldWriter(problem, fields_base)
        series = {k: [] for k in ("t", "mu_bath", "volume_ratio", "stretch", "solvent", "inflow", "grand_potential")}
        solvent0 = problem.total_solvent()
        inflow = [0.0]

        def record(p):
            inflow[0] += p.last_inflow
            if not np.any(np.isclose(p.time, stops, rtol=1e-9, atol=0)):
                return
            ratio = p.volume() / volume0
            series["t"].append(p.time)
            series["mu_bath"].append(bath(p.time))
            series["volume_ratio"].append(ratio)
            series["stretch"].append(ratio ** (1 / 3))
            series["solvent"].append(p.total_solvent() - solvent0)
            series["inflow"].append(inflow[0])
            series["grand_potential"].append(p.grand_potential(bath(p.time)))

        hook, saved = series_checkpoints(out, problem, series, inflow, fields, fields_base)
        stats = integrate(problem, t_end, StepControl(dt_initial=1e-3 * tau), stops=stops, on_step=record,
                          progress=sys.stderr, checkpoint=hook, threads=options.threads)
        fields.write(problem.time)
        out.write_csv("timeseries.csv", series)
        plots.free_swelling(series, tau, target, out, "free_swelling.png")

        stretch = series["stretch"][-1]
        summary = {
            "model": "axisymmetric" if cfg["model"]["axisymmetric"] else "3-D",
            "shape": cfg["geometry"]["shape"],
            "mu_e_reference": mu0,
            "mu_e": mu1,
            "stretch_fe": stretch,
            "stretch_equilibrium": target,
            "stretch_relative_error": abs(stretch / target - 1),
            "consolidation_time_s": tau,
            "ramp_time_s": ramp,
            "t_end_s": t_end,
            "solvent_balance_error": abs(series["solvent"][-1] - inflow[0]) / max(abs(inflow[0]), 1e-300),
            "mesh": {"level": options.mesh, **parallel.mesh_size(mesh)},
            "dofs": problem.space.ndofglobal,
            "steps": stats.steps,
            "rejected_steps": stats.rejected,
            "newton_iterations": stats.newton_iterations,
            "solve_wall_time_s": time.perf_counter() - started,
        }
        if membrane is not None:
            summary["membrane"] = _membrane_summary(problem, membrane, mu1, T)
        # the time split goes to a file of its own: summary.json stays the same, bit for bit,
        # for a resumed run (only its wall-clock keys differ)
        wall = None if saved else time.perf_counter() - started
        out.write_json("timings.json", {"time_split_s": time_split(wall, stats),
                                        "tangent_assemblies": stats.tangent_assemblies})
        return summary


def _membrane_summary(problem, membrane, mu1, T):
    area = problem.integrate(1.0, boundary=membrane.region)
    mean = lambda cf: problem.integrate(cf, boundary=membrane.region) / area  # noqa: E731
    delta, Js = problem.thickness_stretch(), problem.area_stretch()
    free = swelling_stretch(mu1, G=membrane.Gs, chi=float(membrane.chi_s(T)), lambda_o=membrane.lambda_so,
                            omega=membrane.omega, T=T)
    return {"lambda_so": membrane.lambda_so, "thickness_stretch_mean": mean(delta), "area_stretch_mean": mean(Js),
            "Js_delta_mean": mean(Js * delta), "free_stretch_equilibrium": free,
            "dofs": problem.space.components[2].ndofglobal}


SCENARIO = FreeSwelling()
