"""``gelsurf run model --config FILE.toml``: a user's own gel (SPEC §7).

The file names a mesh (Gmsh ``.msh`` or Netgen ``.vol``, :mod:`gelsurf.mesh_files`), a
material per region of it, a membrane on named boundaries, boundary conditions by name
(symmetry, clamp, traction, bath, flux), the temperature's history and the time span; see
docs/model-file.md.  The body starts in its reference state, in equilibrium with the bath
potential of `eq:chemeq2` at lambda = 1 (every material's must agree).  Outputs: summary.json
(``volume_m3``, ``volume_ratio``, ``solvent_mol``, per membrane ``thickness_stretch_mean``),
timeseries.csv of the same at the recorded times, VTK fields and a PNG of the histories.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import ngsolve as ng
import numpy as np

from .. import parallel
from ..boundary import Bath, Clamp, Flux, Symmetry, Traction
from ..config import Field, Schema
from ..errors import ConfigError
from ..history import history_from_config
from ..mesh_files import UNITS, load_mesh
from ..problem import GelProblem, reference_bath
from ..stepping import StepControl, integrate, time_split
from . import plots
from .common import body_fields, body_material, coating, membrane_fields, time_stepping, time_tolerance_field
from .fields import FieldWriter

CONDITIONS = ("symmetry", "clamp", "traction", "bath", "flux")
# the keys each kind of condition needs, and may have, besides type and on
NEEDS = {"symmetry": ("axis",), "clamp": (), "traction": ("traction",), "bath": ("mu_e",), "flux": ("q",)}
MAY = {"traction": ("scale",)}


def _triple(value, key, what):
    if not (isinstance(value, list) and len(value) == 3
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        raise ConfigError(f"{key} = {value!r}: expected an array of 3 numbers ({what})")
    return tuple(float(v) for v in value)


def _vector(value, key):
    """A traction vector: an array of 3 numbers (Pa); in 2-D the third is ignored."""
    return _triple(value, key, "Pa, e.g. [0, 0, -1e3]")


def _point(value, key):
    """A probe's point: an array of 3 coordinates in the mesh's unit (r, z, 0 in a section)."""
    return _triple(value, key, "in the mesh's unit, e.g. [0, 0, 1]")


SCHEMA = Schema(
    [
        Field("mesh.file", str, path=True, doc="mesh file: Gmsh .msh (2.2 or 4.1) or Netgen .vol, relative to the "
                                                "TOML file"),
        Field("mesh.unit", str, default="m", choices=tuple(UNITS), doc="length unit of the mesh file"),
        Field("mesh.axisymmetric", bool, default=False, doc="a 2-D mesh of the r-z section (x = r, y = z)"),
        Field("model.order", int, default=2, low=2, high=5, doc="displacement order, the chemical potential's one lower"),
        *body_fields(table="materials.*"),
        Field("membrane.*.on", str, doc="the membrane's boundaries, joined by |"),
        *membrane_fields("membrane.*"),
        Field("bc.*.type", str, choices=CONDITIONS, doc="the kind of condition"),
        Field("bc.*.on", str, doc="its boundaries, joined by |"),
        Field("bc.*.axis", str, default=None, choices=("x", "y", "z", "r"), doc="symmetry: the normal axis"),
        Field("bc.*.traction", "vector", default=None, unit="Pa", parse=_vector, doc="traction: the dead load t"),
        Field("bc.*.scale", "history", default=None, parse=history_from_config,
              doc="traction: its factor in time (default 1)"),
        Field("bc.*.mu_e", "history", default=None, unit="J/mol", parse=history_from_config,
              doc="bath: chemical potential, a number or a history table"),
        Field("bc.*.q", "history", default=None, unit="mol/(m^2 s)", parse=history_from_config,
              doc="flux: solvent inflow per reference area, a number or a history table"),
        Field("probe.*.point", "point", parse=_point,
              doc="a point whose u, mu and J go to timeseries.csv as NAME_u_x, ..., NAME_mu, NAME_J (mesh units)"),
        Field("temperature.T", "history", default=298.0, unit="K", parse=history_from_config,
              doc="temperature, a number or a history table"),
        Field("time.t_end", unit="s", low=0, low_open=True, doc="end time"),
        Field("time.dt_initial", default=None, unit="s", low=0, low_open=True,
              doc="first step and first recorded time (default 1e-4 t_end)"),
        Field("time.outputs", int, default=40, low=2, high=10000, doc="recorded times, spaced geometrically"),
        time_tolerance_field(),
    ],
    sections={"mesh": "the mesh file", "materials": "one table per region of the mesh: [materials.NAME]",
              "membrane": "swelling material surfaces: [[membrane]]", "bc": "boundary conditions: [[bc]]",
              "probe": "named points: [probe.NAME]", "temperature": "the temperature", "time": "time span"},
    arrays=("membrane", "bc"),
)


def _materials(cfg, mesh):
    """{region: BodyMaterial} for the mesh's regions; every region needs a table and every table a region."""
    regions = sorted(set(mesh.GetMaterials()))
    given = cfg["materials"]
    if missing := [r for r in regions if r not in given]:
        raise ConfigError(f"region {missing[0]!r} of the mesh has no material: add [materials.{missing[0]}] "
                          f"(the mesh's regions: {', '.join(regions)})")
    if stray := [name for name in given if name not in regions]:
        raise ConfigError(f"materials.{stray[0]}: the mesh has no region {stray[0]!r} (its regions: "
                          f"{', '.join(regions)})")
    return {name: body_material(given[name]) for name in regions}


def _conditions(cfg):
    """The boundary conditions of ``[[bc]]``, each checked for its keys; a boundary in two
    conditions that cannot hold together is refused."""
    bcs, kinds = [], {}
    for k, bc in enumerate(cfg["bc"], 1):
        kind, on = bc["type"], bc["on"]
        for key in ("axis", "traction", "scale", "mu_e", "q"):
            if key in NEEDS[kind] and bc[key] is None:
                raise ConfigError(f"bc.{k}: a {kind} condition needs bc.{k}.{key}")
            if bc[key] is not None and key not in NEEDS[kind] + MAY.get(kind, ()):
                raise ConfigError(f"bc.{k}.{key}: a {kind} condition takes no {key}")
        for name in on.split("|"):
            kinds.setdefault(name, []).append((kind, k))
        if kind == "symmetry":
            bcs.append(Symmetry(on, bc["axis"]))
        elif kind == "clamp":
            bcs.append(Clamp(on))
        elif kind == "traction":
            bcs.append(Traction(on, bc["traction"], **({"scale": bc["scale"]} if bc["scale"] else {})))
        elif kind == "bath":
            bcs.append(Bath(on, bc["mu_e"]))
        else:
            bcs.append(Flux(on, bc["q"]))
    clashes = [({"bath", "flux"}, "a bath fixes mu, a flux its gradient"),
               ({"clamp", "traction"}, "a clamp fixes u, a traction loads it"),
               ({"clamp", "symmetry"}, "a clamp already fixes every component")]
    for name, held in kinds.items():
        types = [kind for kind, _ in held]
        for pair, why in clashes:
            if pair <= set(types):
                first, second = (k for kind, k in held if kind in pair)
                raise ConfigError(f"boundary {name!r} is in bc.{first} and bc.{second}: {' and '.join(sorted(pair))} "
                                  f"cannot both hold ({why})")
        for kind in ("bath", "flux", "traction"):
            if types.count(kind) > 1:
                first, second = [k for t, k in held if t == kind][:2]
                raise ConfigError(f"boundary {name!r} is in two {kind} conditions, bc.{first} and bc.{second}")
    return bcs


RIGID = {3: [("translation along x", (1, 0, 0)), ("translation along y", (0, 1, 0)),
             ("translation along z", (0, 0, 1)), ("rotation about the x axis", (0, -ng.z, ng.y)),
             ("rotation about the y axis", (ng.z, 0, -ng.x)), ("rotation about the z axis", (-ng.y, ng.x, 0))],
         2: [("translation along the axis (z)", (0, 1))]}


def _free_motions(problem):
    """The rigid-body motions that no displacement condition removes: those that vanish (in the
    least-squares sense, to 1e-8 of their size) at every fixed displacement DOF."""
    V = problem.space.components[0]
    fixed = ~np.array(problem.space.FreeDofs(), dtype=bool)[: V.ndof]
    dim = 2 if problem.kin.axisymmetric else 3
    size = max(np.ptp(problem.mesh.ngmesh.Coordinates(), axis=0))
    names = [name for name, _ in RIGID[dim]]
    columns = []
    mode = ng.GridFunction(V)
    for _, field in RIGID[dim]:
        mode.Set(ng.CF(tuple(f / size if isinstance(f, ng.CoefficientFunction) else f for f in field)))
        values = mode.vec.FV().NumPy()
        columns.append(values[fixed] / max(np.linalg.norm(values), 1e-300))
    matrix = np.array(columns).T
    if matrix.shape[0] == 0:
        return names
    _, singular, vt = np.linalg.svd(matrix, full_matrices=True)
    rank = int(np.sum(singular > 1e-8 * max(singular.max(), 1e-300)))
    free = vt[rank:]
    return [" + ".join(n for n, c in zip(names, vector) if abs(c) > 0.1 * abs(vector).max()) for vector in free]


def _probes(cfg, problem):
    """{column: function(problem) -> value} of the ``[probe.NAME]`` points: the displacement's
    components (m), mu (J/mol) and J there; a point outside the mesh is refused."""
    mesh, scale = problem.mesh, UNITS[cfg["mesh"]["unit"]]
    axes = ("r", "z") if problem.kin.axisymmetric else ("x", "y", "z")
    columns = {}
    for name, probe in cfg["probe"].items():
        xyz = [scale * c for c in probe["point"]][: mesh.dim]
        if not mesh.Contains(*xyz):
            raise ConfigError(f"probe.{name}.point = {list(probe['point'])}: the point lies outside the mesh")
        point = mesh(*xyz)
        for k, axis in enumerate(axes):
            columns[f"{name}_u_{axis}"] = lambda p, k=k, point=point: float(p.displacement()(point)[k])
        columns[f"{name}_mu"] = lambda p, point=point: float(p.chemical_potential()(point))
        columns[f"{name}_J"] = lambda p, point=point: float(p.volume_ratio()(point))
    return columns


@dataclass(frozen=True)
class Model:
    name: str = "model"
    schema: Schema = SCHEMA

    def run(self, cfg, out, mesh_level):
        started = time.perf_counter()
        mesh = load_mesh(cfg["mesh"]["file"], unit=cfg["mesh"]["unit"], axisymmetric=cfg["mesh"]["axisymmetric"])
        materials = _materials(cfg, mesh)
        temperature = cfg["temperature"]["T"]
        T0 = float(temperature(0.0))
        bcs = _conditions(cfg)
        if len(cfg["membrane"]) > 1:
            raise ConfigError(f"membrane.2: one [[membrane]] per model for now (it may name several boundaries, "
                              f"joined by |); the file has {len(cfg['membrane'])}")
        membrane = None
        if cfg["membrane"]:
            m = cfg["membrane"][0]
            membrane = coating(m, m["on"], reference_bath(materials, T0), T0, next(iter(materials.values())).omega,
                               name="membrane.1")
        body = materials if len(materials) > 1 else next(iter(materials.values()))
        problem = GelProblem(mesh, body, bcs, axisymmetric=cfg["mesh"]["axisymmetric"], temperature=temperature,
                             membrane=membrane, order=cfg["model"]["order"], **time_stepping(cfg))
        if free := _free_motions(problem):
            raise ConfigError(f"the model can move as a rigid body ({'; '.join(free)}): add symmetry or clamp "
                              f"conditions that remove it")
        t_end = cfg["time"]["t_end"]
        dt0 = cfg["time"]["dt_initial"] or 1e-4 * t_end
        histories = [temperature] + [h for bc in cfg["bc"] for h in (bc["mu_e"], bc["q"], bc["scale"]) if h]
        kinks = {float(t) for h in histories for t in getattr(h, "breakpoints", tuple)()}
        jumps = {float(t) for h in histories for t in getattr(h, "jumps", tuple)()}
        stops = np.geomspace(dt0, t_end, cfg["time"]["outputs"])
        volume0 = problem.volume()
        probes = _probes(cfg, problem)
        columns = (["t_s", "volume_m3", "volume_ratio", "solvent_mol"] + (["thickness_stretch_mean"] if membrane else [])
                   + list(probes))
        series = {k: [] for k in columns}
        fields = FieldWriter(problem, out.file("fields"))

        area = problem.integrate(1.0, boundary=membrane.region) if membrane else None  # reference area of S

        def thickness_mean(p):
            return p.integrate(p.thickness_stretch(), boundary=membrane.region) / area

        def record(p):
            if not np.any(np.isclose(p.time, stops, rtol=1e-9, atol=0)):
                return
            volume = p.volume()
            row = ([p.time, volume, volume / volume0, p.total_solvent()] + ([thickness_mean(p)] if membrane else [])
                   + [value(p) for value in probes.values()])
            for key, value in zip(columns, row):
                series[key].append(value)
            fields.write(p.time)

        stats = integrate(problem, t_end, StepControl(dt_initial=dt0), stops=sorted(set(stops) | kinks),
                          restarts=sorted(jumps), on_step=record, progress=sys.stderr)
        out.write_csv("timeseries.csv", series)
        plots.model(series, out, "model.png")
        summary = {
            "mu_e_reference": problem.mu_initial,
            "volume_m3": series["volume_m3"][-1], "volume_ratio": series["volume_ratio"][-1],
            "solvent_mol": series["solvent_mol"][-1],
            "membranes": [{"on": membrane.region, "thickness_stretch_mean": series["thickness_stretch_mean"][-1]}]
            if membrane else [],
            "mesh": {"file": cfg["mesh"]["file"], **parallel.mesh_size(mesh), "regions": sorted(materials)},
            "dofs": problem.space.ndofglobal, "steps": stats.steps, "rejected_steps": stats.rejected,
            "newton_iterations": stats.newton_iterations, "solve_wall_time_s": time.perf_counter() - started,
        }
        out.write_json("timings.json", {"time_split_s": time_split(time.perf_counter() - started, stats),
                                        "tangent_assemblies": stats.tangent_assemblies})
        return summary


SCENARIO = Model()
