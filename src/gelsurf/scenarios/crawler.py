"""``gelsurf run crawler``: the temperature-activated crawler (the paper's subsection
"Temperature-activated crawler", Figure `fig:crawler`; docs/theory.md#crawler).

A gel beam (L x b x h0, the coating included: docs/theory.md#crawler) whose bottom is coated with a
thermo-responsive gel, modelled as a swelling material surface of thickness h = beta h0
on the bottom face of a body of height (1 - beta) h0 (``model.coating = "membrane"``), or
meshed as a gel layer of that thickness (``"layer"``, full 3-D); half of the width is
meshed (the symmetry plane y = 0).  It rests on a directional substrate along its two bottom end
edges (posterior x = 0, anterior x = L): no vertical motion there, and directional dry
friction along x (:class:`gelsurf.boundary.DirectionalFriction`, by default the ideal
ratchet).  Every face but the symmetry plane is in the bath mu_e = 0.  T rises linearly
from T_0 to T_max in half a period and falls back in the other half; chi_s follows it
(0.1 per K, docs/theory.md#crawler).  The coating shrinks, the beam arches with its ends down; the
posterior edge slides forward, and on cooling the anterior does: the beam advances.

Default period: quasi-static (see docs/crawler.md).  The body's poroelastic time over its
height, ~h0^2 RT / (D G Omega) ~ 1e7 s here, is far longer than the membrane's (in the
bath, it follows T at once), so a cycle of hours bends an undrained body; the default
period makes every state the equilibrium at its temperature, the states that
``bilayer-comparison`` and the analytic model describe.
"""

from __future__ import annotations

import math
import sys
import time

import ngsolve as ng
import numpy as np

from .. import geometry, parallel
from ..body import BodyMaterial
from ..boundary import Bath, DirectionalFriction, EdgeSupport, Symmetry
from ..chi import ConstantChi, LinearChi
from ..config import Field, Schema, toml_text
from ..errors import ConfigError
from ..history import Constant, PiecewiseLinear
from ..membrane import Membrane
from ..problem import GelProblem
from ..stepping import StepControl, integrate, time_split
from . import beam_axis, plots
from .base import Scenario
from .common import (
    CRAWLER_BEAM_SECTIONS,
    crawler_beam_fields,
    crawler_reference_stretches,
    temperature_field,
    time_field,
)
from .fields import FieldWriter

MESH_MAXH = {"coarse": 1e-3, "default": 5e-4, "fine": 2.5e-4}  # times h0 / 2 mm
EDGES = {"posterior": "contact_posterior", "anterior": "contact_anterior"}
BATH_FACES = "posterior|anterior|side_back|top|bottom"
AXIS_SAMPLES = 81
CURVATURE_WINDOW = 4  # samples either side: 2 mm of the default beam, two elements of the default mesh
SNAPSHOTS = (0.0, 0.25, 0.5, 0.75, 1.0)  # of the last cycle, in t/tau


def _friction_force(value, key):
    """A friction force per length: a number >= 0, or inf (TOML ``inf`` or "inf")."""
    if isinstance(value, str) and value.strip().lower() in ("inf", "infinity"):
        return math.inf
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
        raise ConfigError(f"{key} = {toml_text(value)}: expected a force per length >= 0 (N/m) or inf")
    return float(value)


SCHEMA = Schema(
    [
        *crawler_beam_fields(),
        temperature_field("cycle.T_max", 300.0, "peak temperature"),
        time_field("cycle.period", 4e9, "period tau of one temperature cycle (default: quasi-static, see "
                                        "docs/crawler.md)"),
        Field("cycle.count", int, default=1, low=1, high=1000, doc="number of cycles (at most 1000)"),
        Field("cycle.steps", int, default=24, low=4, high=100000, doc="time steps per cycle (at most 1e5)"),
        Field("friction.forward", "force", default=0.0, parse=_friction_force, unit="N/m",
              doc="friction force per edge length against forward (+x) sliding"),
        Field("friction.backward", "force", default=math.inf, parse=_friction_force, unit="N/m",
              doc="friction force per edge length against backward sliding (inf: blocked, the ratchet)"),
        Field("friction.viscosity_number", default=1e-4, low=0, high=1e6,
              doc="viscous regularisation of sliding: viscosity = number G h0 tau / L (N s/m^2; at most 1e6, "
                  "where the viscosity holds the edges fast)"),
        Field("model.coating", str, default="membrane", choices=("membrane", "layer"),
              doc="the coating as a swelling material surface, or meshed as a gel layer (full 3-D)"),
    ],
    sections={**CRAWLER_BEAM_SECTIONS, "cycle": "the temperature cycle", "friction": "the directional substrate",
              "model": "the coating's model"},
)


class Crawler(Scenario):
    name = "crawler"
    schema = SCHEMA
    resumable = True  # uses out.checkpoints (gelsurf.checkpoint)

    def run(self, cfg, out, options):
        started = time.perf_counter()
        problem, temperature = build_problem(cfg, options)
        beam, cyc = cfg["beam"], cfg["cycle"]
        L, tau = beam["length"], cyc["period"]
        z_axis = beam["height"] / 2 - (beam["beta"] * beam["height"] if problem.membranes else 0.0)  # mid-height
        X = np.linspace(0.0, L, AXIS_SAMPLES)
        central = slice(AXIS_SAMPLES // 4, AXIS_SAMPLES - AXIS_SAMPLES // 4)
        series = {k: [] for k in ("t_s", "t_over_tau", "T_K", "chi_s", "x_p_m", "x_a_m", "Lambda_o", "kappa_per_m")}
        snapshots, peaks = {}, []
        last = cyc["count"] - 1
        fields = FieldWriter(problem, out.file("fields"),
                             extra={"longitudinal_stretch": _longitudinal_stretch(problem)})
        written = []

        def record(p):
            x, z = beam_axis.axis_points(p, z_axis, X)
            stretch, kappa = beam_axis.stretch_and_curvature(X[central], x[central], z[central])
            phase = p.time / tau
            # the coating's chi_s (0 for the layer model)
            chi_s = float(p.laws.membranes[0].chi_s.Get()) if p.membranes else 0.0
            for key, value in (("t_s", p.time), ("t_over_tau", phase), ("T_K", float(p.laws.T.Get())),
                               ("chi_s", chi_s), ("x_p_m", p.contacts.position(EDGES["posterior"])),
                               ("x_a_m", p.contacts.position(EDGES["anterior"])), ("Lambda_o", stretch),
                               ("kappa_per_m", kappa)):
                series[key].append(value)
            if abs(phase % 1.0 - 0.5) < 1e-9:  # a peak
                peaks.append({"t_over_tau": phase, "Lambda_o": stretch, "kappa_per_m": kappa,
                              "X_m": X.tolist(), "x_m": x.tolist(), "z_m": z.tolist()})
            for s in SNAPSHOTS:
                if abs(phase - (last + s)) < 1e-9:
                    snapshots[s] = _side_view(p, X, beam)
                    fields.write(p.time)
                    written.append(p.time)

        ck = getattr(out, "checkpoints", None)
        saved = ck.resumed if ck else None
        if saved:
            from ..checkpoint import continue_fields

            problem.restore_state(saved["problem"])
            series.update(saved["series"])
            snapshots.update({float(k): v for k, v in saved["snapshots"].items()})
            peaks.extend(saved["peaks"])
            written.extend(saved["fields"])
            continue_fields(fields, out.file("fields"), written)
        else:
            record(problem)
        hook = ck.hook(lambda: {"problem": problem.checkpoint_state(), "series": series, "peaks": peaks,
                                "snapshots": {str(k): v for k, v in snapshots.items()}, "fields": written},
                       resume=saved is not None) if ck else None
        stops = [tau * (k + s) for k in range(cyc["count"]) for s in (0.25, 0.5, 0.75, 1.0)]
        dt = tau / cyc["steps"]
        stats = integrate(problem, tau * cyc["count"], StepControl(dt_initial=dt, dt_max=dt), stops=stops,
                          on_step=record, progress=sys.stderr, checkpoint=hook, threads=options.threads)

        middle = (np.array(series["x_p_m"]) + np.array(series["x_a_m"])) / 2  # between the contact edges
        ends = [int(np.argmin(abs(np.array(series["t_over_tau"]) - k))) for k in range(cyc["count"] + 1)]
        advances = np.diff(middle[ends])
        depth = z_axis  # the contact edges lie z_axis below the axis
        peak_rows = []
        for peak in peaks:
            chord = beam_axis.predicted_chord(peak["Lambda_o"], peak["kappa_per_m"], L, depth)
            k = int(np.argmin(abs(np.array(series["t_over_tau"]) - peak["t_over_tau"])))
            peak_rows.append({"t_over_tau": peak["t_over_tau"], "Lambda_o": peak["Lambda_o"],
                              "kappa_per_m": peak["kappa_per_m"], "predicted_chord_shortening_mm": 1e3 * (L - chord),
                              "chord_shortening_mm": 1e3 * (L - (series["x_a_m"][k] - series["x_p_m"][k]))})
        out.write_csv("crawler.csv", series)
        last_peak = peaks[-1]
        x, z = np.array(last_peak["x_m"]), np.array(last_peak["z_m"])
        out.write_csv("axis_at_peak.csv", {"X_m": last_peak["X_m"], "x_m": x, "z_m": z,
                                           "curvature_per_m": beam_axis.local_curvature(x, z, CURVATURE_WINDOW)})
        plots.crawler(series, snapshots, L, out, "crawler.png")
        wall = None if saved else time.perf_counter() - started
        out.write_json("timings.json", {"time_split_s": time_split(wall, stats)})
        return {
            "advance_per_cycle_mm": 1e3 * float(advances[-1]),
            "advance_over_L": float(advances[-1] / L),
            "advances_mm": (1e3 * advances).tolist(),
            "peaks": peak_rows,
            **dict(zip(("lambda_o", "lambda_so"), crawler_reference_stretches(cfg))),
            "model": f"coating as a {cfg['model']['coating']}",
            "friction": {"forward_N_per_m": cfg["friction"]["forward"], "backward_N_per_m": cfg["friction"]["backward"],
                         "viscosity_N_s_per_m2": problem.contacts.edges[0].friction.viscosity,
                         "active_set_passes": problem.contacts.switches},
            "period_s": tau,
            "mesh": {"level": options.mesh, **parallel.mesh_size(problem.mesh)},
            "dofs": problem.space.ndofglobal,
            "steps": stats.steps,
            "rejected_steps": stats.rejected,
            "newton_iterations": stats.newton_iterations,
            "tangent_assemblies": stats.tangent_assemblies,
            "solve_wall_time_s": wall,
        }


def build_problem(cfg, options):
    """The crawler on the half-width beam (membrane or layer model), and its T history."""
    b, c, beam, cyc, fr = cfg["body"], cfg["coating"], cfg["beam"], cfg["cycle"], cfg["friction"]
    L, h0, beta, mu_e = beam["length"], beam["height"], beam["beta"], cfg["bath"]["mu_e"]
    T0, tau = c["T_0"], cyc["period"]
    if not cyc["T_max"] > T0:
        raise ConfigError(f"cycle.T_max = {cyc['T_max']} must exceed coating.T_0 = {T0}: "
                          "the coating shrinks on heating")
    if not (fr["forward"] < fr["backward"] or fr["viscosity_number"] > 0):
        raise ConfigError("friction.viscosity_number must be > 0 when friction.forward >= friction.backward: "
                          "then both edges can slide at once")
    chi_s = LinearChi(chi_0=c["chi_0"], T_0=T0, slope=c["slope"])
    lambda_o, lambda_so = crawler_reference_stretches(cfg)
    body = BodyMaterial(G=b["G"], lambda_o=lambda_o, D=b["D"], omega=b["omega"], chi=ConstantChi(b["chi"]))
    times = [tau * (k + s) for k in range(cyc["count"]) for s in (0.0, 0.5)] + [tau * cyc["count"]]
    temperature = PiecewiseLinear(tuple(times), tuple(T0 if i % 2 == 0 else cyc["T_max"] for i in range(len(times))))
    viscosity = fr["viscosity_number"] * b["G"] * h0 * tau / L
    bcs = ([Symmetry("side_front", "y"), Bath(BATH_FACES, Constant(mu_e))]
           + [EdgeSupport(edge, "z") for edge in EDGES.values()]
           + [DirectionalFriction(edge, fr["forward"], fr["backward"], viscosity=viscosity) for edge in EDGES.values()])
    maxh = MESH_MAXH[options.mesh] * h0 / 2e-3
    common = dict(temperature=temperature, mu_initial=mu_e, solver=options.solver, native_code=options.native_code)
    if cfg["model"]["coating"] == "layer":
        mesh = geometry.beam_bilayer(L, beam["width"] / 2, h0, beta * h0, maxh=maxh)
        layer = BodyMaterial(G=c["Gs"], lambda_o=lambda_so, D=b["D"], omega=b["omega"], chi=chi_s)
        return GelProblem(mesh, {"body": body, "coating": layer}, bcs, **common), temperature
    membrane = Membrane("bottom", Gs=c["Gs"], lambda_so=lambda_so, h=beta * h0, Ds=b["D"], omega=b["omega"],
                        chi_s=chi_s)
    mesh = geometry.beam(L, beam["width"] / 2, (1 - beta) * h0, maxh=maxh)
    return GelProblem(mesh, body, bcs, membrane=membrane, **common), temperature


def _longitudinal_stretch(problem):
    """lambda = |F e_x|: the stretch of the beam's longitudinal fibres (the colour of `fig:crawler`)."""
    F = problem.deformation_gradient()
    return ng.sqrt(F[0, 0] ** 2 + F[1, 0] ** 2 + F[2, 0] ** 2)


def _side_view(problem, X, beam):
    """Deformed (x, z) and longitudinal stretch on a grid of the symmetry face y = 0."""
    Z = np.linspace(0.0, (1 - (beam["beta"] if problem.membranes else 0.0)) * beam["height"], 7)
    points = [(xj, 0.0, zi) for zi in Z for xj in X]
    values = parallel.point_values(problem.mesh, [problem.displacement(), _longitudinal_stretch(problem)], points)
    grid = lambda column: values[:, column].reshape(len(Z), len(X))  # noqa: E731
    return {"x_m": X[None, :] + grid(0), "z_m": Z[:, None] + grid(2), "stretch": grid(3)}


SCENARIO = Crawler()
