"""``gelsurf run model --config FILE.toml``: a user's own gel (docs/theory.md#model-file).

The file names a mesh (Gmsh ``.msh`` or Netgen ``.vol``, :mod:`gelsurf.mesh_files`), a
material per region of it, membranes on named boundaries, boundary conditions by name (on
boundaries: symmetry, clamp, traction, bath, flux; on edges: supports, friction, baths and
fluxes of a membrane's edge), solutes released through the membranes (`eq:drugflux`), the
temperature's history and the time span; see docs/model-file.md.  The body starts in its
reference state, in equilibrium with the bath potential of `eq:chemeq2` at lambda = 1 (every
material's must agree).  Outputs: summary.json (``volume_m3``, ``volume_ratio``,
``solvent_mol``, per membrane ``thickness_stretch_mean``, per solute ``released_percent``),
timeseries.csv of the same at the recorded times, VTK fields and a PNG of the histories.
"""

from __future__ import annotations

import sys
import time
from typing import NamedTuple

import ngsolve as ng
import numpy as np

from .. import parallel
from ..boundary import AXES, Bath, Clamp, DirectionalFriction, EdgeBath, EdgeFlux, EdgeSupport, Flux, Symmetry, Traction
from ..config import REQUIRED, Field, Schema, toml_text
from ..equilibrium import swelling_stretch
from ..errors import ConfigError, ConvergenceError, MeshError
from ..flory_rehner import R_GAS
from ..history import Constant, history_from_config
from ..linear_poroelasticity import consolidation_coefficient
from ..mesh_files import UNITS, load_mesh
from ..problem import GelProblem, reference_bath
from ..solute import Solute
from ..stepping import StepControl, integrate, time_split
from . import plots
from .base import Scenario
from .common import (
    FIRST_STEP_RULE,
    STEP_SIZE_RULES,
    body_fields,
    body_material,
    bounded,
    coating,
    formulation_field,
    membrane_fields,
    series_checkpoints,
    time_field,
    time_stepping,
    time_tolerance_field,
)
from .fields import FieldWriter

# the kinds of condition: on boundaries, then on edges (of the mesh: supports and friction; of a
# membrane's boundary ∂S: edge_bath and edge_flux)
CONDITIONS = ("symmetry", "clamp", "traction", "bath", "flux", "edge_support", "friction", "edge_bath", "edge_flux")
ON_EDGES = ("edge_support", "friction", "edge_bath", "edge_flux")
# the keys each kind of condition needs, and may have, besides type and on
NEEDS = {"symmetry": ("axis",), "clamp": (), "traction": ("traction",), "bath": (), "flux": ("q",),
         "edge_support": ("axis",), "friction": ("axis", "forward", "backward"), "edge_bath": (), "edge_flux": ("q",)}
MAY = {"traction": ("scale",), "bath": ("mu_e",), "edge_bath": ("mu_e",), "friction": ("viscosity",)}
KEYS = ("axis", "traction", "scale", "mu_e", "q", "forward", "backward", "viscosity")


def _triple(value, key, what):
    if not (isinstance(value, list) and len(value) == 3
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        raise ConfigError(f"{key} = {toml_text(value)}: expected an array of 3 numbers ({what})")
    return tuple(float(v) for v in value)


def _vector(value, key):
    """A traction vector: an array of 3 numbers (Pa); in 2-D the third is ignored."""
    return _triple(value, key, "Pa, e.g. [0, 0, -1e3]")


def _resistance(value, key):
    """A friction force per edge length (N/m): a number >= 0, or inf (blocked)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
        raise ConfigError(f"{key} = {toml_text(value)}: expected a number >= 0 (N/m), or inf")
    return float(value)


def _output_times(value, key):
    """``time.outputs``: a count (spaced geometrically) or an array of times (s), increasing."""
    if isinstance(value, int) and not isinstance(value, bool):
        if not 2 <= value <= 10000:
            raise ConfigError(f"{key} = {value!r} is out of range: must be in [2, 10000]")
        return value
    if not (isinstance(value, list) and value and all(isinstance(t, (int, float)) and not isinstance(t, bool)
                                                      and 0 < t < float("inf") for t in value)):
        raise ConfigError(f"{key} = {toml_text(value)}: expected a count in [2, 10000] or an array of times > 0 (s)")
    if any(b <= a for a, b in zip(value, value[1:])):
        raise ConfigError(f"{key} = {value!r}: the times must increase")
    return [float(t) for t in value]


def _point(value, key):
    """A probe's point: an array of 3 coordinates in the mesh's unit (r, z, 0 in a section)."""
    return _triple(value, key, "in the mesh's unit, e.g. [0, 0, 1]")


SCHEMA = Schema(
    [
        Field("mesh.file", str, path=True, doc="mesh file: Gmsh .msh (2.2 or 4.1) or Netgen .vol, relative to the "
                                                "TOML file"),
        Field("mesh.unit", str, default="m", choices=tuple(UNITS), doc="length unit of the mesh file"),
        Field("mesh.axisymmetric", bool, default=False, doc="a 2-D mesh of the r-z section (x = r, y = z)"),
        Field("model.order", int, default=2, low=2, high=5,
              doc="displacement order, the chemical potential's one lower"),
        Field("model.solute_order", int, default=None, low=1, high=5, doc="order of the solutes' fields "
                                                                             "(default model.order)"),
        *body_fields(table="materials.*"),
        Field("membrane.*.on", str, doc="the membrane's boundaries, joined by |"),
        *membrane_fields("membrane.*"),
        Field("bc.*.type", str, choices=CONDITIONS, doc="the kind of condition"),
        Field("bc.*.on", str,
              doc="its boundaries (edges for edge_support, friction, edge_bath, edge_flux), joined by |"),
        Field("bc.*.axis", str, default=None, choices=("x", "y", "z", "r"),
              doc="symmetry: the normal axis; edge_support: the fixed component; friction: the sliding direction"),
        bounded("bc.*.traction", "traction", "traction: the dead load t", default=None, kind="vector",
                parse=_vector),
        bounded("bc.*.scale", "factor", "traction: its factor in time (default 1)", default=None, kind="history",
                parse=history_from_config),
        bounded("bc.*.mu_e", "potential", "bath, edge_bath: chemical potential, a number or a history table "
                                          "(default: the reference bath)",
                default=None, kind="history", parse=history_from_config),
        bounded("bc.*.q", "flux", "flux: solvent inflow per reference area (edge_flux: per reference length of the "
                                  "edge, mol/(m s)), a number or a history table",
                default=None, kind="history", parse=history_from_config),
        Field("bc.*.forward", "resistance", default=None, unit="N/m", parse=_resistance,
              doc="friction: force per edge length resisting sliding along +axis"),
        Field("bc.*.backward", "resistance", default=None, unit="N/m", parse=_resistance,
              doc="friction: force per edge length resisting sliding along -axis (inf: blocked)"),
        bounded("bc.*.viscosity", "viscosity", "friction: viscous force per sliding velocity (default 0)",
                default=None),
        bounded("solute.*.D", "diffusivity", "diffusivity of a solute carried by the gel"),
        bounded("solute.*.k", "permeability", "its permeability through the membranes at J_s delta = 1 "
                                              "(eq:drugflux; e.g. D/h)"),
        bounded("solute.*.n", "exponent", "exponent of J_s delta in eq:drugflux", default=10.0),
        bounded("solute.*.initial", "concentration", "its uniform initial concentration", default=1.0),
        bounded("solute.*.c_ext", "concentration", "its concentration outside (0: a perfect sink)", default=0.0),
        Field("probe.*.point", "point", parse=_point,
              doc="a point whose u, mu and J go to timeseries.csv as NAME_u_x, ..., NAME_mu, NAME_J (mesh units)"),
        bounded("temperature.T", "temperature", "temperature, a number or a history table (each of its values)",
                default=298.0, kind="history", parse=history_from_config),
        time_field("time.t_end", REQUIRED, "end time"),
        time_field("time.dt_initial", None, "first step and first recorded time (default 1e-4 t_end; after a "
                                            "bath's jump at least the bath elements' consolidation time)"),
        time_field("time.dt_max", None, "largest step (default none)"),
        Field("time.outputs", "outputs", default=40, parse=_output_times,
              doc="recorded times: a count, spaced geometrically from the first step, or an array of times (s); "
                  "t_end is always recorded"),
        time_field("time.solute_step", None,
                   "largest step of the solutes (sub-steps of the gel's; default: the gel's)"),
        Field("time.solute_scheme", str, default="bdf2", choices=("euler", "bdf2"),
              doc="the solutes' time stepping: backward Euler or BDF2"),
        time_tolerance_field(),
        formulation_field(),
    ],
    sections={"mesh": "the mesh file", "materials": "one table per region of the mesh: [materials.NAME]",
              "membrane": "swelling material surfaces: [[membrane]]", "bc": "boundary conditions: [[bc]]",
              "solute": "solutes released through the membranes: [solute.NAME]", "probe": "named points: [probe.NAME]",
              "temperature": "the temperature", "time": "time span"},
    arrays=("membrane", "bc"),
    rules=(FIRST_STEP_RULE, *STEP_SIZE_RULES),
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


def _condition(kind, bc, mu_reference):
    """The :mod:`gelsurf.boundary` condition of a checked ``[[bc]]`` table; a bath without mu_e
    holds the reference bath ``mu_reference``."""
    on, mu_e = bc["on"], Constant(mu_reference) if bc["mu_e"] is None else bc["mu_e"]
    if kind == "symmetry":
        return Symmetry(on, bc["axis"])
    if kind == "clamp":
        return Clamp(on)
    if kind == "traction":
        return Traction(on, bc["traction"], **({"scale": bc["scale"]} if bc["scale"] else {}))
    if kind == "edge_support":
        return EdgeSupport(on, bc["axis"])
    if kind == "friction":
        return DirectionalFriction(on, bc["forward"], bc["backward"], axis=bc["axis"], viscosity=bc["viscosity"] or 0.0)
    return {"bath": Bath, "flux": Flux, "edge_bath": EdgeBath, "edge_flux": EdgeFlux}[kind](
        on, mu_e if kind.endswith("bath") else bc["q"])


def conditions(cfg, mu_reference):
    """The boundary conditions of ``[[bc]]``, each checked for its keys; a boundary (or an edge)
    in two conditions that cannot hold together is refused."""
    bcs, kinds = [], {}
    for k, bc in enumerate(cfg["bc"], 1):
        kind = bc["type"]
        for key in KEYS:
            if key in NEEDS[kind] and bc[key] is None:
                raise ConfigError(f"bc.{k}: a {kind} condition needs bc.{k}.{key}")
            if bc[key] is not None and key not in NEEDS[kind] + MAY.get(kind, ()):
                raise ConfigError(f"bc.{k}.{key}: a {kind} condition takes no {key}")
        for name in boundary_names(f"bc.{k}.on", bc["on"]):
            kinds.setdefault((kind in ON_EDGES, name), []).append((kind, k, bc["axis"]))
        bcs.append(_condition(kind, bc, mu_reference))
    clashes = [({"bath", "flux"}, "a bath fixes mu, a flux its gradient"),
               ({"edge_bath", "edge_flux"}, "a bath fixes mu_s, a flux its gradient"),
               ({"clamp", "traction"}, "a clamp fixes u, a traction loads it"),
               ({"clamp", "symmetry"}, "a clamp already fixes every component")]
    for (edge, name), held in kinds.items():
        types = [kind for kind, _, _ in held]
        place = f"{'edge' if edge else 'boundary'} {name!r}"
        for pair, why in clashes:
            if pair <= set(types):
                first, second = (k for kind, k, _ in held if kind in pair)
                raise ConfigError(f"{place} is in bc.{first} and bc.{second}: {' and '.join(sorted(pair))} "
                                  f"cannot both hold ({why})")
        for kind in ("bath", "flux", "traction", "friction", "edge_bath", "edge_flux", "clamp"):
            if types.count(kind) > 1:
                first, second = [k for t, k, _ in held if t == kind][:2]
                raise ConfigError(f"{place} is in two {kind} conditions, bc.{first} and bc.{second}")
        for kind in ("symmetry", "edge_support"):  # one per component (the axes r and x are one)
            same = {}
            for t, k, axis in held:
                if t == kind:
                    same.setdefault(AXES[axis], []).append((k, axis))
            for (first, a), (second, b), *_ in (ks for ks in same.values() if len(ks) > 1):
                along = a if a == b else f"{a} (= {b})"
                raise ConfigError(f"{place} is in two {kind} conditions along {along}, bc.{first} and bc.{second}")
    return bcs


def boundary_names(key, text):
    """The names of ``text`` ("top|rim"), each named once; ConfigError naming ``key`` otherwise."""
    names = text.split("|")
    if "" in (n.strip() for n in names):
        raise ConfigError(f"{key} = {text!r} holds an empty name: join the mesh's names with '|', e.g. \"top|rim\"")
    if twice := sorted({n for n in names if names.count(n) > 1}):
        raise ConfigError(f"{key} = {text!r} names {twice[0]!r} twice")
    return names


def _jumps_at_start(cfg, mu_reference):
    """[(k, mu_e(0))] of the baths and edge baths bc.k whose mu_e at t = 0 differs from the
    reference bath by more than 1e-6 RT: the body starts there, so they jump at t = 0."""
    T0 = float(cfg["temperature"]["T"](0.0))
    return [(k, float(bc["mu_e"](0.0))) for k, bc in enumerate(cfg["bc"], 1)
            if bc["type"] in ("bath", "edge_bath") and bc["mu_e"] is not None
            and abs(float(bc["mu_e"](0.0)) - mu_reference) > 1e-6 * R_GAS * T0]


def _baths_jump(cfg, mu_reference):
    """Whether a bath on a boundary jumps: at t = 0 (:func:`_jumps_at_start`) or later (a steps table)."""
    return (any(cfg["bc"][k - 1]["type"] == "bath" for k, _ in _jumps_at_start(cfg, mu_reference))
            or any(bc["type"] == "bath" and getattr(bc["mu_e"], "jumps", tuple)() for bc in cfg["bc"]))


def bath_consolidation_time(problem, materials):
    """The longest consolidation time h^2/c_v of the body's elements at a bath: h is an element's
    height over its face on the bath (straight-sided), c_v its material's consolidation coefficient
    in the reference state at the initial temperature (docs/theory.md#reference-state-and-bath)."""
    mesh = problem.mesh
    T0 = float(problem.temperature(0.0))
    c_v = {name: consolidation_coefficient(G=m.G, chi=float(m.chi(T0)), lambda_o=m.lambda_o, omega=m.omega, T=T0,
                                           D=m.D) for name, m in materials.items()}
    baths = [mesh.Boundaries(bc.boundary).Mask() for bc in problem.bcs if isinstance(bc, Bath)]
    times = []
    for facet in mesh.Elements(ng.BND):
        if not any(mask[facet.index] for mask in baths):
            continue
        element = mesh[mesh[(facet.faces if mesh.dim == 3 else facet.edges)[0]].elements[0]]
        on = {v.nr for v in facet.vertices}
        corners = np.array([mesh[v].point for v in facet.vertices])
        apex = next(np.array(mesh[v].point) for v in element.vertices if v.nr not in on)
        if mesh.dim == 3:
            normal = np.cross(corners[1] - corners[0], corners[2] - corners[0])
        else:
            normal = np.array([corners[0][1] - corners[1][1], corners[1][0] - corners[0][0]])
        height = abs(np.dot(apex - corners[0], normal)) / np.linalg.norm(normal)
        times.append(height**2 / c_v[element.mat])
    return parallel.largest(times, mesh)


def _start_hint(cfg, materials, mu_reference, first_step):
    """Why a run whose baths jump at t = 0 found no admissible state after the jump, as text ("" if
    none jumps): a bath in which a material has no free-swelling equilibrium (`eq:chemeq2`), else
    sdirk2's settling into the jump, else the jump itself."""
    jumps = _jumps_at_start(cfg, mu_reference)
    if not jumps:
        return ""
    T0 = float(cfg["temperature"]["T"](0.0))
    for k, value in jumps:
        for name, m in materials.items():
            try:
                swelling_stretch(value, G=m.G, chi=float(m.chi(T0)), lambda_o=m.lambda_o, omega=m.omega, T=T0)
            except ConfigError as err:
                return f"bc.{k}.mu_e(0) = {value:.6g} J/mol, materials.{name}: {err}"
    named = ", ".join(f"bc.{k}.mu_e(0) = {value:.6g} J/mol" for k, value in jumps)
    given = ", ".join(f"materials.{name}" for name in materials)
    why = (("with time.tolerance the state first settles into the jump with no time for transport "
            "(docs/theory.md#time-schemes), which drains the bath's nodes at once; without time.tolerance "
            "the first step spans the bath's elements instead")
           if cfg["time"]["tolerance"] is not None else
           f"no admissible state follows it from a first step of {first_step:.3g} s down; ramp the bath from the "
           f"reference bath (docs/model-file.md)")
    return (f"{named} {'jumps' if len(jumps) == 1 else 'jump'} at t = 0 from the reference bath of the body's "
            f"materials ({given}), {mu_reference:.6g} J/mol: {why}")


RIGID = {3: [("translation along x", (1, 0, 0)), ("translation along y", (0, 1, 0)),
             ("translation along z", (0, 0, 1)), ("rotation about the x axis", (0, -ng.z, ng.y)),
             ("rotation about the y axis", (ng.z, 0, -ng.x)), ("rotation about the z axis", (-ng.y, ng.x, 0))],
         2: [("translation along the axis (z)", (0, 1))]}


def _free_motions(problem):
    """The rigid-body motions that no displacement condition removes: those that vanish (in the
    least-squares sense, to 1e-8 of their size) at every fixed displacement DOF, a friction
    edge's DOFs of its axis counted as fixed (it sticks unless pushed hard enough)."""
    V = problem.space.components[0]
    fixed = ~np.array(problem.space.FreeDofs(), dtype=bool)[: V.ndof]
    block = V.ndof // V.mesh.dim  # VectorH1's DOFs: one block per component
    for bc in problem.bcs:
        if isinstance(bc, DirectionalFriction):
            on_edge = np.array(V.components[0].GetDofs(problem.mesh.BBoundaries(bc.edge)), dtype=bool)
            fixed[AXES[bc.axis] * block:(AXES[bc.axis] + 1) * block] |= on_edge
    dim = 2 if problem.kin.axisymmetric else 3
    mesh = problem.mesh
    points = mesh.ngmesh.Coordinates()  # this rank's (none on rank 0 of a distributed mesh)
    size = max(parallel.largest(points[:, k], mesh) + parallel.largest(-points[:, k], mesh) for k in range(dim))
    names = [name for name, _ in RIGID[dim]]
    columns = []
    mode = ng.GridFunction(V)
    for _, field in RIGID[dim]:
        mode.Set(ng.CF(tuple(f / size if isinstance(f, ng.CoefficientFunction) else f for f in field)))
        values = mode.vec.FV().NumPy()
        columns.append(values[fixed] / max(np.sqrt(parallel.total(float(values @ values), mesh)), 1e-300))
    # every rank's rows (a DOF shared by ranks comes once per rank: the rank is the same)
    matrix = np.concatenate([np.reshape(part, (-1, len(names))) for part in parallel.gather(np.array(columns).T, mesh)])
    if matrix.shape[0] == 0:
        return names
    try:
        _, singular, vt = np.linalg.svd(matrix, full_matrices=True)
    except np.linalg.LinAlgError:
        raise MeshError("the mesh's node coordinates make its rigid motions incomputable "
                        "(look for nodes far from the others)") from None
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


def _membranes(cfg, mu_reference, T0, omega):
    """The :class:`Membrane` of each ``[[membrane]]``, its reference state in the reference bath."""
    bath_of = "the body's materials (" + ", ".join(f"materials.{name}" for name in cfg["materials"]) + ")"
    return [coating(m, "|".join(boundary_names(f"membrane.{k}.on", m["on"])), mu_reference, T0, omega,
                    name=f"membrane.{k}", bath_of=bath_of)
            for k, m in enumerate(cfg["membrane"], 1)]


def _solutes(cfg, membranes):
    """{name: Solute} of the ``[solute.NAME]`` tables; they leave through the membranes (eq:drugflux)."""
    solutes = {name: Solute(D=s["D"], k=s["k"], n=s["n"], initial=s["initial"], c_ext=s["c_ext"], name=f"solute.{name}")
               for name, s in cfg["solute"].items()}
    if solutes and not membranes:
        raise ConfigError(f"solute.{next(iter(solutes))}: a solute is released through the membranes "
                          f"(eq:drugflux), and the model has no [[membrane]]")
    return solutes


def _recorded_times(cfg, dt0, t_end):
    """The times of timeseries.csv and of the VTK fields: ``time.outputs`` (a count spaced
    geometrically from dt0, or the times given) and t_end."""
    outputs = cfg["time"]["outputs"]
    if isinstance(outputs, int):
        return list(np.geomspace(dt0, t_end, outputs))
    if outputs[-1] > t_end:
        raise ConfigError(f"time.outputs: {outputs[-1]!r} s is after time.t_end = {t_end!r} s")
    return sorted(set(outputs) | {t_end})


class Setup(NamedTuple):
    """A model file's problem, its solutes by name and its regions' materials."""

    problem: GelProblem
    solutes: dict
    materials: dict


def build(cfg, *, solver=None, native_code=False, differentiable=()):
    """The :class:`Setup` of a parsed model file: mesh, materials, conditions, membranes and
    solutes checked against each other, and no rigid-body freedom left (``solver``,
    ``native_code``, ``differentiable``: GelProblem's)."""
    mesh = load_mesh(cfg["mesh"]["file"], unit=cfg["mesh"]["unit"], axisymmetric=cfg["mesh"]["axisymmetric"])
    materials = _materials(cfg, mesh)
    temperature = cfg["temperature"]["T"]
    T0 = float(temperature(0.0))
    mu_reference = reference_bath(materials, T0)
    bcs = conditions(cfg, mu_reference)
    membranes = _membranes(cfg, mu_reference, T0, next(iter(materials.values())).omega)
    solutes = _solutes(cfg, membranes)
    body = materials if len(materials) > 1 else next(iter(materials.values()))
    t = cfg["time"]
    problem = GelProblem(mesh, body, bcs, axisymmetric=cfg["mesh"]["axisymmetric"], temperature=temperature,
                         membrane=membranes, order=cfg["model"]["order"],
                         solutes=list(solutes.values()), solute_step=t["solute_step"],
                         solute_order=cfg["model"]["solute_order"], solute_scheme=t["solute_scheme"],
                         solver=solver, native_code=native_code, differentiable=differentiable,
                         formulation=cfg["model"]["formulation"], **time_stepping(cfg))
    if free := _free_motions(problem):
        given = ", ".join(f"bc.{k} {bc['type']} on {bc['on']!r}" for k, bc in enumerate(cfg["bc"], 1))
        raise ConfigError(f"the model can move as a rigid body ({'; '.join(free)}): "
                          + (f"its conditions ({given}) do not hold it" if given else "it has no [[bc]] conditions")
                          + "; add [[bc]] symmetry or clamp conditions that remove it")
    return Setup(problem, solutes, materials)


def columns(problem, solutes):
    """{column of timeseries.csv: its value as a function of the problem}, but t_s and the probes,
    for ``problem`` in its reference state (``solutes``: the model file's {name: Solute})."""
    volume0 = problem.volume()
    values = {"volume_m3": lambda p: p.volume(), "volume_ratio": lambda p: p.volume() / volume0,
              "solvent_mol": lambda p: p.total_solvent()}
    for k, m in enumerate(problem.membranes, 1):
        area = problem.integrate(1.0, boundary=m.region)  # its reference area
        values[f"membrane_{k}_thickness_stretch_mean"] = \
            lambda p, m=m, area=area: p.integrate(p.thickness_stretch(), boundary=m.region) / area
    for name, field in zip(solutes, problem.solutes):
        amount = field.amount()  # its initial amount
        values[f"{name}_released_percent"] = lambda p, field=field, amount=amount: 100 * (1 - field.amount() / amount)
    return values


class Plan(NamedTuple):
    """How a model file's run steps: its :class:`StepControl`, the times it records
    (timeseries.csv, VTK) and its histories' breakpoints and jumps (landed on, and the steps
    start small after them)."""

    control: StepControl
    recorded: list
    breaks: list


def plan(cfg, setup):
    """The :class:`Plan` of the parsed model file ``cfg`` built as ``setup``."""
    problem, t = setup.problem, cfg["time"]
    t_end = t["t_end"]
    dt0 = t["dt_initial"] or 1e-4 * t_end
    if _baths_jump(cfg, problem.mu_initial):  # the first step spans the bath's elements
        dt0 = min(max(dt0, bath_consolidation_time(problem, setup.materials)), t["dt_max"] or t_end, t_end)
    histories = [cfg["temperature"]["T"]] + [h for bc in cfg["bc"] for h in (bc["mu_e"], bc["q"], bc["scale"])
                                              if h is not None]
    breaks = {float(b) for h in histories for b in (*getattr(h, "breakpoints", tuple)(),
                                                    *getattr(h, "jumps", tuple)())}
    return Plan(StepControl(dt_initial=dt0, dt_max=t["dt_max"] or float("inf")), _recorded_times(cfg, dt0, t_end),
                sorted(breaks))


class Model(Scenario):
    name = "model"
    schema = SCHEMA
    resumable = True  # uses out.checkpoints (gelsurf.checkpoint)

    def run(self, cfg, out, options):
        """Run the model file ``cfg`` (its mesh is its own: ``options.mesh`` is not used)."""
        started = time.perf_counter()
        setup = build(cfg, solver=options.solver, native_code=options.native_code)
        problem, solutes, t_end = setup.problem, setup.solutes, cfg["time"]["t_end"]
        membranes, mesh = problem.membranes, problem.mesh
        control, recorded, breaks = plan(cfg, setup)
        recorders = {"t_s": lambda p: p.time, **columns(problem, solutes), **_probes(cfg, problem)}
        series = {k: [] for k in recorders}
        fields_base = out.file("fields")
        fields, written = FieldWriter(problem, fields_base), [0.0]

        def record(p):
            if not np.any(np.isclose(p.time, recorded, rtol=1e-9, atol=0)):
                return
            for key, value in recorders.items():
                series[key].append(value(p))
            fields.write(p.time)
            written.append(p.time)

        hook, resumed = series_checkpoints(out, problem, series, [0.0], fields, fields_base, written)
        try:
            stats = integrate(problem, t_end, control, stops=sorted(set(recorded) | set(breaks)), restarts=breaks,
                              on_step=record, progress=sys.stderr, checkpoint=hook, threads=options.threads)
        except ConvergenceError as err:
            if problem.time > 0 or not (hint := _start_hint(cfg, setup.materials, problem.mu_initial,
                                                            control.dt_initial)):
                raise
            raise ConvergenceError(f"{err}; {hint}") from None
        out.write_csv("timeseries.csv", series)
        plots.model(series, out, "model.png")
        summary = {
            "mu_e_reference": problem.mu_initial, "first_step_s": control.dt_initial,
            "volume_m3": series["volume_m3"][-1], "volume_ratio": series["volume_ratio"][-1],
            "solvent_mol": series["solvent_mol"][-1],
            "membranes": [{"on": m.region, "thickness_stretch_mean": series[f"membrane_{k}_thickness_stretch_mean"][-1]}
                          for k, m in enumerate(membranes, 1)],
            "solutes": {name: {"released_percent": series[f"{name}_released_percent"][-1]} for name in solutes},
            "mesh": {"file": cfg["mesh"]["file"], **parallel.mesh_size(mesh), "regions": sorted(setup.materials)},
            "dofs": problem.space.ndofglobal, "steps": stats.steps, "rejected_steps": stats.rejected,
            "newton_iterations": stats.newton_iterations, "solve_wall_time_s": time.perf_counter() - started,
        }
        # the time split goes to a file of its own: summary.json stays the same, bit for bit, for a
        # resumed run (only its wall-clock keys differ)
        wall = None if resumed else time.perf_counter() - started
        out.write_json("timings.json", {"time_split_s": time_split(wall, stats),
                                        "tangent_assemblies": stats.tangent_assemblies})
        return summary


SCENARIO = Model()
