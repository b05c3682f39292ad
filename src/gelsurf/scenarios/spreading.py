"""``gelsurf run spreading``: spreading versus absorption of a liquid on a coated gel layer
(docs/theory.md#spreading, the paper's subsection "Spreading and absorption of a liquid on the surface of a
gel layer").

A layer L x L x L/8 (quarter by symmetry, or its axisymmetric equal-area section), bonded to
a rigid impermeable substrate, lateral faces traction-free and impermeable, coated on top by
a swelling material surface of thickness h.  A uniform solvent supply q_e on the disc
r < a of the surface for t < tau, sized so that the layer takes up ``supply.uptake_fraction``
of its reference volume V (0.2 % by default, docs/theory.md#spreading).  Reference state: equilibrium with
a pure-solvent bath (mu_e = 0), so lambda_o and lambda_so are computed (docs/theory.md#reference-state-and-bath).

Outputs per run: J on the top surface (radially, along y = 0) and through the thickness (on
the axis) at t = tau; the split of the taken-up solvent between membrane and body over time;
the radius the surface front reaches (where the membrane's excess solvent c_s - c_so falls
to ``output.front_level`` of its value on the axis); J_max.

**Attainability.**  The paper's V/8 in 1 s drives the gel far beyond what it can absorb:
Newton stalls at t = 0.09 s with J_max = 14 under the disc (docs/spreading.md, its map of f
against tau).  Such a supply is accepted; the run then stops with one clear error
(:class:`RunStopped`) that names the map's admissible fraction for its tau, its results up to
the stop kept and its summary "failed" with the time and J_max there.

**Not the paper's model in one respect:** the coating carries a surface tension
(``membrane.surface_tension``, water's 0.072 N/m by default), without which the compressed,
bending-free membrane wrinkles at the element size (docs/spreading.md); 0 gives the paper's model.
"""

from __future__ import annotations

import math
import sys
import time

import ngsolve as ng
import numpy as np

from .. import flory_rehner as fr
from .. import geometry, parallel
from ..body import BodyMaterial
from ..boundary import Clamp, Flux, Symmetry
from ..config import Field, Schema
from ..equilibrium import reference_stretch
from ..errors import ConfigError, ConvergenceError, RunStopped
from ..history import Constant, Steps
from ..membrane import Membrane
from ..problem import GelProblem
from ..stepping import StepControl, integrate, time_split
from . import plots
from .base import Scenario
from .common import (
    bounded,
    chi_field,
    formulation_field,
    series_checkpoints,
    temperature_field,
    time_field,
    time_stepping,
    time_tolerance_field,
)
from .fields import FieldWriter

# mesh level -> (skin / thickness, edge / disc radius, sectors of the 3-D quarter), docs/spreading.md
MESH_SIZES = {"coarse": (0.02, 0.05, 4), "default": (0.01, 0.02, 6), "fine": (0.005, 0.01, 8)}
SURFACE = "top|supply"


def _even(n, key):
    """``n``, if it is even (the square's corner is then a node of the quarter's outer ring)."""
    if n % 2:
        raise ConfigError(f"{key} = {n!r} must be even")
    return n


def _supply_on_the_layer(checked):
    a, L = checked["supply"]["radius"], checked["geometry"]["L"]
    if not a < L / 2:  # checked with the configuration: before a sweep's runs, and before the mesh
        raise ConfigError(f"supply.radius = {a!r} must be smaller than half the layer, L/2 = {L / 2!r}")


_supply_on_the_layer.__doc__ = "supply.radius < geometry.L / 2 (the disc lies on the layer)"

SCHEMA = Schema(
    [
        bounded("body.G", "modulus", "shear modulus of the dry network", default=4e4),
        chi_field("body.chi", 0.2, "mixing parameter chi"),
        bounded("body.omega", "molar_volume", "solvent molar volume", default=6e-5),
        bounded("body.D", "diffusivity", "solvent diffusivity of the body", default=1e-10),
        bounded("bath.mu_e", "potential", "reference bath (lambda_o, lambda_so in equilibrium with it)", default=0.0),
        bounded("membrane.Gs", "modulus", "membrane shear modulus (dry)", default=4e4),
        chi_field("membrane.chi_s", 0.2, "membrane mixing parameter"),
        bounded("membrane.h", "thickness", "membrane reference thickness", default=1e-6),
        Field("membrane.surface_tension", default=0.072, unit="N/m", low=0, high=1e3,
              doc="tension gamma of the coating's outer face (water's; not in the paper, whose 0 lets the "
                  "compressed membrane wrinkle at the element size: docs/spreading.md; at most 1e3 N/m, "
                  "2000 times mercury's)"),
        Field("membrane.Ds_over_D", default=1.0, low=0, low_open=True, high=1e6,
              doc="surface diffusivity Ds in units of D (at most 1e6)"),
        Field("supply.uptake_fraction", default=0.002, low=0, low_open=True, high=10,
              doc="solvent volume supplied over tau, in units of the layer's reference volume V (the paper's: 1/8; "
                  "at most 10)"),
        Field("supply.radius", default=10e-6, unit="m", low=0, low_open=True, doc="radius a of the supply disc"),
        time_field("supply.duration", 1.0, "supply time tau"),
        Field("geometry.L", default=100e-6, unit="m", low=1e-6, high=1, doc="edge length of the full layer"),
        Field("geometry.thickness", default=12.5e-6, unit="m", low=1e-6, high=1, doc="layer thickness (L/8)"),
        Field("model.axisymmetric", bool, default=True,
              doc="solve the axisymmetric section of equal area (radius L/sqrt(pi)); false: the 3-D quarter"),
        Field("mesh.skin", default=None, unit="m", low=0, low_open=True,
              doc="element height at the top surface (default by --mesh: H/50, H/100, H/200)"),
        Field("mesh.edge", default=None, unit="m", low=0, low_open=True,
              doc="element width at the disc's edge r = a (default by --mesh: a/20, a/50, a/100)"),
        Field("mesh.growth", default=1.2, low=1, low_open=True, high=2,
              doc="largest ratio of neighbouring element sizes away from the skin and the edge"),
        Field("mesh.sectors", int, default=None, low=2, high=1000, parse=_even,
              doc="3-D quarter: elements around the quarter (even, at most 1000; default by --mesh: 4, 6, 8)"),
        temperature_field("temperature.T", 298.0, "temperature"),
        Field("time.outputs", int, default=20, low=2, high=1000, doc="number of recorded times in [0, tau]"),
        time_tolerance_field(),
        formulation_field(),
        Field("solver.stall_factor", default=1e4, low=1, high=1e12,
              doc="Newton also stops on a stalled |du.r| below this times its tolerance (gelsurf.newton; at most "
                  "1e12)"),
        Field("output.front_level", default=0.05, low=0, low_open=True, high=1, high_open=True,
              doc="the front is where c_s - c_so falls to this fraction of its value on the axis"),
    ],
    sections={"body": "the gel", "bath": "reference bath", "membrane": "the coating (swelling surface)",
              "supply": "the liquid supply on the disc", "geometry": "layer size", "model": "model",
              "mesh": "mesh grading", "temperature": "temperature", "time": "time", "solver": "Newton",
              "output": "post-processing"},
    rules=[_supply_on_the_layer],
)


def mesh_sizes(cfg, level):
    """(skin, edge, growth, sectors) of the graded mesh: the configured ones, else by level."""
    m, a = cfg["mesh"], cfg["supply"]["radius"]
    skin, edge, sectors = MESH_SIZES[level]
    return (m["skin"] or skin * cfg["geometry"]["thickness"], m["edge"] or edge * a, m["growth"],
            m["sectors"] or sectors)


def _mesh(cfg, level):
    """The axisymmetric section of equal area or the 3-D quarter, graded towards the top surface
    (the swollen skin) and towards the disc's edge (the jump of the supply), and its supports."""
    g, a = cfg["geometry"], cfg["supply"]["radius"]
    H = g["thickness"]
    skin, edge, growth, sectors = mesh_sizes(cfg, level)
    if not edge < a:
        raise ConfigError(f"mesh.edge = {edge!r} must be smaller than supply.radius = {a!r}")
    if not skin < H:
        raise ConfigError(f"mesh.skin = {skin!r} must be smaller than geometry.thickness = {H!r}")
    z = geometry.graded_nodes(H, [(H, skin)], growth=growth, maxh=H / 4)
    if cfg["model"]["axisymmetric"]:
        radius = g["L"] / math.sqrt(math.pi)
        r = geometry.graded_nodes(radius, [(0.0, 10 * edge), (a, edge)], growth=growth, maxh=H / 3)
        return (geometry.graded_layer_section(radius, H, a, r_nodes=r, z_nodes=z),
                [Symmetry("axis", "r"), Clamp("bottom")])
    r = geometry.graded_nodes(g["L"] / 2, [(0.0, 10 * edge), (a, edge)], growth=growth, maxh=H / 3)
    mesh = geometry.graded_layer_quarter(g["L"] / 2, H, a, r_nodes=r, z_nodes=z, arc_elements=sectors)
    return mesh, [Symmetry("xsym", "x"), Symmetry("ysym", "y"), Clamp("bottom")]


def _materials(cfg):
    b, m, T = cfg["body"], cfg["membrane"], cfg["temperature"]["T"]
    mu_e = cfg["bath"]["mu_e"]
    chi, chi_s = float(b["chi"](T)), float(m["chi_s"](T))
    lo = reference_stretch(mu_e, G=b["G"], chi=chi, omega=b["omega"], T=T)
    lso = reference_stretch(mu_e, G=m["Gs"], chi=chi_s, omega=b["omega"], T=T)
    body = BodyMaterial(G=b["G"], lambda_o=float(lo), D=b["D"], omega=b["omega"], chi=b["chi"])
    membrane = Membrane(SURFACE, Gs=m["Gs"], lambda_so=float(lso), h=m["h"], Ds=m["Ds_over_D"] * b["D"],
                        omega=b["omega"], chi_s=m["chi_s"], surface_tension=m["surface_tension"])
    return body, membrane, mu_e


class _Probe:
    """Point values of a field on the reference mesh (NaN outside)."""

    def __init__(self, mesh, points):
        self.mesh, self.points = mesh, points

    def __call__(self, cf, vb=ng.VOL):
        return parallel.point_values(self.mesh, [cf], self.points, vb=vb, outside=float("nan"))[:, 0]


def front_radius(r, excess, level):
    """The largest r at which ``excess`` (ordered by r, excess[0] on the axis) is still at
    least ``level`` times excess[0], linearly interpolated to the crossing."""
    excess = np.asarray(excess, float)
    ref = excess[0]
    if not ref > 0:
        return 0.0
    above = np.flatnonzero(excess >= level * ref)
    k = int(above[-1])
    if k == len(r) - 1:
        return float(r[-1])
    e0, e1 = excess[k] - level * ref, excess[k + 1] - level * ref
    return float(r[k] + (r[k + 1] - r[k]) * e0 / (e0 - e1))


# The map of what the default layer takes up (Ds = D, default mesh; benchmarks/spreading_map.py,
# docs/spreading_map.json): supply time tau [s] -> the largest mapped uptake fraction that runs to tau
ABSORBED_ON_MAP = {0.1: 0.04, 1.0: 0.04, 10.0: 0.04, 100.0: 0.01, 1000.0: 0.125, 10000.0: 0.125}


def absorbed_on_map(tau):
    """(tau_map, f) of :data:`ABSORBED_ON_MAP` for the longest mapped supply time tau_map <= tau
    (the shortest one below the map): the largest fraction of the map taken up in tau_map."""
    tau_map = max((t for t in ABSORBED_ON_MAP if t <= tau), default=min(ABSORBED_ON_MAP))
    return tau_map, ABSORBED_ON_MAP[tau_map]


def _outrun(cfg, series, out, err):
    """The :class:`RunStopped` of a supply that the gel does not take up (Newton stalled)."""
    sup = cfg["supply"]
    t, J, uptake = series["t"][-1], series["J_max"][-1], series["uptake_over_V"][-1]
    tau_map, f_map = absorbed_on_map(sup["duration"])
    return RunStopped(
        f"spreading: the supply outruns absorption: supply.uptake_fraction = {sup['uptake_fraction']:g} of V in "
        f"supply.duration = {sup['duration']:g} s is more than this gel takes up. The run stopped at "
        f"t = {t:.3g} s with J_max = {J:.3g} (uptake {uptake:.3g} of V so far); its results up to then are in "
        f"{out.path}. On the map of the default layer (Ds = D, docs/spreading.md), fractions up to {f_map:g} "
        f"are taken up in {tau_map:g} s",
        {"stopped_at_s": t, "J_max": J, "uptake_over_V": uptake, "stall": str(err),
         "absorbed_on_map": {"supply_duration_s": tau_map, "uptake_fraction": f_map}})


class Spreading(Scenario):
    name = "spreading"
    schema = SCHEMA
    default_sweep = ("membrane.Ds_over_D", (1, 10, 100, 1000))
    resumable = True  # uses out.checkpoints (gelsurf.checkpoint)

    def run(self, cfg, out, options):
        started = time.perf_counter()
        T, sup, g = cfg["temperature"]["T"], cfg["supply"], cfg["geometry"]
        a, tau, H = sup["radius"], sup["duration"], g["thickness"]
        body, membrane, mu_e = _materials(cfg)
        mesh, bcs = _mesh(cfg, options.mesh)
        axisym = cfg["model"]["axisymmetric"]
        full_volume = g["L"] ** 2 * H
        q = sup["uptake_fraction"] * full_volume / (body.omega * tau * math.pi * a**2)  # mol / (m^2 s)
        supply = Steps((0.0, tau), (q, 0.0))
        problem = GelProblem(mesh, body, bcs + [Flux("supply", supply)], axisymmetric=axisym,
                             temperature=Constant(T), mu_initial=mu_e, membrane=membrane,
                             newton_options={"update_tolerance": 1e-10,
                                             "stall_factor": cfg["solver"]["stall_factor"]},
                             solver=options.solver, native_code=options.native_code,
                             formulation=cfg["model"]["formulation"], **time_stepping(cfg))
        volume = problem.integrate(1.0)  # the model's reference volume (quarter or section)
        disc_area = problem.integrate(1.0, boundary="supply")
        cs0 = fr.concentration(1.0, membrane.lambda_so, membrane.omega_s)
        body0 = problem.integrate(problem.concentration())
        mem0 = problem.integrate(problem.surface_concentration(), boundary=SURFACE)

        def membrane_excess():
            return problem.integrate(problem.surface_concentration(), boundary=SURFACE) - mem0

        def body_excess():
            return problem.integrate(problem.concentration()) - body0

        stops = np.linspace(tau / cfg["time"]["outputs"], tau, cfg["time"]["outputs"])
        series = {k: [] for k in ("t", "supplied_over_V", "uptake_over_V", "membrane_over_V", "body_over_V",
                                  "membrane_share", "J_max", "Js_delta_max")}
        inflow = [0.0]

        def record(p):
            inflow[0] += p.last_inflow
            if np.any(np.isclose(p.time, stops, rtol=1e-9, atol=0)):
                sample(p)

        def sample(p):
            m_ex, b_ex = membrane_excess(), body_excess()
            series["t"].append(p.time)
            series["supplied_over_V"].append(body.omega * inflow[0] / volume)
            series["uptake_over_V"].append(body.omega * (m_ex + b_ex) / volume)
            series["membrane_over_V"].append(body.omega * m_ex / volume)
            series["body_over_V"].append(body.omega * b_ex / volume)
            series["membrane_share"].append(m_ex / (m_ex + b_ex) if m_ex + b_ex else 0.0)
            series["J_max"].append(parallel.largest(p.element_node_values(p.volume_ratio()), p.mesh))
            membrane_stretch = p.sampler.at_surface_points(p.thickness_stretch() * p.area_stretch())
            series["Js_delta_max"].append(parallel.largest(membrane_stretch, p.mesh))

        fields_base = out.file("fields")
        fields = FieldWriter(problem, fields_base)
        # (a resumed run: the excesses above are measured from the initial state, computed before this)
        hook, saved = series_checkpoints(out, problem, series, inflow, fields, fields_base)
        # a step that must fall below 1e-6 tau to converge: the skin's swelling runs away (`_outrun`)
        control = StepControl(dt_initial=1e-4 * tau, dt_max=tau / cfg["time"]["outputs"], dt_min=1e-6 * tau)
        try:
            stats = integrate(problem, tau, control, stops=stops, on_step=record, progress=sys.stderr,
                              checkpoint=hook, threads=options.threads)
        except ConvergenceError as err:  # the state is the last converged one: keep it, say why
            if not series["t"] or series["t"][-1] < problem.time:
                sample(problem)
            out.write_csv("timeseries.csv", series)
            fields.write(problem.time)
            raise _outrun(cfg, series, out, err) from None
        fields.write(problem.time)

        # profiles at t = tau: J on the top surface along y = 0 and through the thickness on the axis
        side = g["L"] / math.sqrt(math.pi) if axisym else g["L"] / 2
        r0 = 1e-3 * a  # just off the axis, where the axisymmetric hoop stretch u_r/r is 0/0
        r = np.linspace(r0, side * (1 - 1e-9), 401)
        z = np.linspace(0.0, H, 51)
        # 3-D: the ray y = r0 on the top face (y = 0 itself is the edge shared with ysym)
        top_pts = [(ri, H) if axisym else (ri, r0, H) for ri in r]
        axis_pts = [(r0, zi) if axisym else (r0, r0, zi) for zi in z]
        J = problem.volume_ratio()
        J_top = _Probe(mesh, top_pts)(J)
        J_axis = _Probe(mesh, axis_pts)(J)
        excess_s = _Probe(mesh, top_pts)(problem.surface_concentration() - cs0, ng.BND)
        front = front_radius(r, excess_s, cfg["output"]["front_level"])
        out.write_csv("timeseries.csv", series)
        out.write_csv("profile_top.csv", {"r_m": list(r), "J": list(J_top), "cs_excess_mol_m2": list(excess_s)})
        out.write_csv("profile_thickness.csv", {"z_m": list(z), "J": list(J_axis)})
        views = plots.spreading_views(problem, J, r, J_top)
        out.write_json("J_tau.json", {"r_m": list(r), "J_top": list(J_top), "z_m": list(z), "J_axis": list(J_axis),
                                      **views})
        plots.spreading_run(views, series, r, J_top, z, J_axis, cfg["membrane"]["Ds_over_D"], out, "spreading.png")

        J_max = series["J_max"][-1]
        uptake = series["uptake_over_V"][-1]
        S_s = problem.surface_fields()["S_s"]  # in-plane: rr and hoop (axisymmetric), xx and yy (3-D)
        in_plane = (S_s[0, 0], S_s[2, 2]) if axisym else (S_s[0, 0], S_s[1, 1])
        compression = max(parallel.largest(-problem.sampler.at_surface_points(N), mesh) for N in in_plane)
        summary = {
            "Ds_over_D": cfg["membrane"]["Ds_over_D"],
            "model": "axisymmetric" if axisym else "3-D quarter",
            "lambda_o": body.lambda_o,
            "lambda_so": membrane.lambda_so,
            "supply_q_mol_m2_s": q,
            "supply_liquid_rate_m_s": q * body.omega,
            "supply_disc_area_m2": disc_area,
            "uptake_fraction_target": sup["uptake_fraction"],
            "uptake_over_V": uptake,
            "supplied_over_V": series["supplied_over_V"][-1],
            "mass_balance_error": abs(uptake - series["supplied_over_V"][-1]) / series["supplied_over_V"][-1],
            "membrane_share": series["membrane_share"][-1],
            "J_max": J_max,
            "Js_delta_max": series["Js_delta_max"][-1],
            # a bending-free membrane wrinkles at the element size where compressed more than
            # gamma pulls (docs/spreading.md): stable while surface_tension > membrane_compression
            "membrane_compression_N_m": compression,
            "surface_tension_N_m": membrane.surface_tension,
            "J_top_axis": float(J_top[0]),
            "J_bottom_axis": float(J_axis[0]),
            "in_plane_uniformity": float((np.nanmean(J_top[r <= 2 * a]) - 1) / (J_top[0] - 1)) if J_top[0] > 1 else 1.0,
            "front_radius_um": front * 1e6,
            "mesh": {"level": options.mesh, **parallel.mesh_size(mesh),
                     **dict(zip(("skin_m", "edge_m", "growth", "sectors"), mesh_sizes(cfg, options.mesh)))},
            "dofs": problem.space.ndofglobal,
            "steps": stats.steps,
            "rejected_steps": stats.rejected,
            "newton_iterations": stats.newton_iterations,
            "solve_wall_time_s": None if saved else time.perf_counter() - started,
        }
        out.write_json("timings.json", {"time_split_s": time_split(summary["solve_wall_time_s"], stats),
                                        "tangent_assemblies": stats.tangent_assemblies})
        return summary

    def combine(self, runs, out):
        """The sweep's figures: the paper's fig:spread (spreading.png) and J_max, the front's radius
        and the membrane's share against Ds (spreading_sweep.png)."""
        plots.spreading(runs, out, "spreading.png")
        plots.spreading_sweep(runs, out, "spreading_sweep.png")
        return {"J_max_by_Ds": {str(r["Ds_over_D"]): r["J_max"] for r in runs},
                "front_radius_um_by_Ds": {str(r["Ds_over_D"]): r["front_radius_um"] for r in runs}}


SCENARIO = Spreading()
