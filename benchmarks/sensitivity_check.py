"""Forward sensitivities: their agreement with central differences against the step, what they
cost, and a calibration with them against one by finite differences.

    python benchmarks/sensitivity_check.py [--out docs/sensitivity_check.json] [--parts PART ...]

- **Step study.** On the coated 1/8 cube (the membrane on its three outer faces, the bath on
  one, backward Euler on fixed steps), d volume / d theta along the run against central
  differences of two whole runs at theta (1 +- h), h = 1e-2 ... 1e-7: the difference's
  truncation error falls as h^2 down to the floor of Newton's tolerance.
- **Cost.** The wall time of the bare cube's run (6^3 boxes, P2/P1) with 0, 1, 2 and 5
  sensitivities, and of the coated cube's (4^3 boxes) with 0 and 9, against the target
  (1 + 0.25 n) times the run alone (the quickest of two, taking turns).
- **Calibration.** chi and D of the bare cube (2 x 2 x 2 boxes) from its volume history (made at
  chi = 0.3, D = 2e-9 with 1e-5 relative noise), and chi, D and G of it (G = 1e4), by
  gelsurf.fit.least_squares twice from the same start: with the exact Jacobian, and with a
  forward-difference one (k + 1 runs per Jacobian, relative step 1e-6), the same optimiser and
  stopping rule: evaluations, runs, wall time and the values found.
- **Release.** drug-release's on-off mode (coarse mesh, its own steps): the run alone and with
  the sensitivities to the drug's D, k and n (which the gel does not read: only the drug's
  are stepped); and those three fitted to its release curve at 1, 2, ..., 36 h (1e-4 relative
  noise) both ways.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import time
from pathlib import Path

import numpy as np

from gelsurf.body import BodyMaterial
from gelsurf.boundary import Bath, Symmetry
from gelsurf.config import load_raw
from gelsurf.fit import least_squares
from gelsurf.geometry import structured_box
from gelsurf.history import Exponential
from gelsurf.laws import reference_bath
from gelsurf.membrane import Membrane
from gelsurf.problem import GelProblem
from gelsurf.scenarios import drug_release
from gelsurf.sensitivity import Sensitivities, along
from gelsurf.stepping import StepControl, integrate

GEL = BodyMaterial(G=1e4, lambda_o=1.5, D=1e-9, chi=0.2)
COAT = Membrane("xmax|ymax|zmax", Gs=2e4, lambda_so=1.5, h=1e-5, Ds=1e-9, chi_s=0.2)
CORNER = [Symmetry("xmin", "x"), Symmetry("ymin", "y"), Symmetry("zmin", "z")]
SIDE = 2e-4
HOUR = 3600.0
MU0 = reference_bath({None: GEL}, 298.0)
NAMES_BODY = ("body.G", "body.chi", "body.D", "body.lambda_o", "body.omega")
NAMES_MEMBRANE = ("membrane.Gs", "membrane.h", "membrane.Ds", "membrane.chi_s")


def bath():
    return Exponential(MU0, -50.0, 20.0)


def history(problem, dt, t_end, names=()):
    """(volumes, d volumes / d names, wall time) of ``problem`` on steps of ``dt``."""
    start = time.perf_counter()
    _, volumes, slopes = along(problem, names, problem.volume_ratio, np.arange(1, round(t_end / dt) + 1) * dt,
                               StepControl(dt_initial=dt, dt_max=dt))
    return volumes, slopes, time.perf_counter() - start


def coated(body=GEL, coat=COAT, names=()):
    return GelProblem(structured_box(SIDE, SIDE, SIDE, 1, 1, 1), body, CORNER + [Bath("zmax", bath())],
                      membrane=coat, differentiable=names)


def step_study(steps=(1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7)):
    names = ("body.chi", "body.D", "membrane.Gs", "membrane.Ds")
    _, slopes, _ = history(coated(names=names), 1.0, 12.0, names)
    out = {}
    for j, name in enumerate(names):
        of, attribute = name.split(".")
        material = GEL if of == "body" else COAT
        value = getattr(material, attribute)
        value = float(value(298.0)) if callable(value) else value
        errors = []
        for h in steps:
            runs = []
            for sign in (1, -1):
                varied = dataclasses.replace(material, **{attribute: value * (1 + sign * h)})
                runs.append(history(coated(**{"body" if of == "body" else "coat": varied}), 1.0, 12.0)[0])
            difference = (runs[0] - runs[1]) / (2 * h * value)
            errors.append(float(np.abs(slopes[:, j] - difference).max() / np.abs(difference).max()))
        out[name] = {"relative_step": list(steps), "largest_relative_difference": errors}
    return out


def cost(repeats=2):
    """Wall times of the bare cube (6^3 boxes) with 0, 1, 2 and 5 sensitivities (the body's
    constants) and of the coated cube (4^3 boxes) with 0 and 9 (the body's and the membrane's):
    the quickest of ``repeats``, the runs of each problem taking turns."""
    rows = []
    for boxes, coat, counts in ((6, None, (0, 1, 2, 5)), (4, COAT, (0, 9))):
        walls = {n: [] for n in counts}
        for _ in range(repeats):
            for n in counts:
                names = (NAMES_BODY + NAMES_MEMBRANE)[:n]
                problem = GelProblem(structured_box(SIDE, SIDE, SIDE, boxes, boxes, boxes), GEL,
                                     CORNER + [Bath("xmax|ymax|zmax", bath())], membrane=coat, differentiable=names)
                walls[n].append(history(problem, 4.0, 40.0, names)[2])
        for n in counts:
            rows.append({"boxes": boxes, "coated": coat is not None, "sensitivities": n,
                         "names": list((NAMES_BODY + NAMES_MEMBRANE)[:n]), "dofs": problem.space.ndof,
                         "wall_s": min(walls[n]), "walls_s": walls[n], "over_forward": min(walls[n]) / min(walls[0]),
                         "target": 1 + 0.25 * n})
    return rows


# The relative step of the forward differences: their truncation (~ the step) and their noise
# (Newton's tolerance over the step, ~1e-12 / step of a volume) balance about here.
DIFFERENCE_STEP = 1e-6


def by_differences(run, runs):
    """The model ``values -> (predicted, Jacobian)`` of ``run`` with a forward-difference Jacobian
    (k + 1 runs); ``runs`` counts them."""
    def model(values):
        runs[0] += 1 + len(values)
        base = run(values)[0]
        columns = []
        for i, v in enumerate(values):
            varied = np.array(values, dtype=float)
            varied[i] = v * (1 + DIFFERENCE_STEP)
            columns.append((run(varied)[0] - base) / (v * DIFFERENCE_STEP))
        return base, np.column_stack(columns)

    return model


def compare(run, names, truth, start, noise, seed=1):
    """A fit of ``names`` to ``run``'s output made at ``truth`` (relative noise ``noise``), from
    ``start``, by gelsurf.fit.least_squares twice: with the exact Jacobian (``run(values, True)``
    gives it) and with forward differences (:func:`by_differences`), the same optimiser and
    stopping rule: evaluations, runs, wall times, values."""
    observed = run(truth)[0]
    observed = observed * (1 + noise * np.random.default_rng(seed).standard_normal(observed.size))
    start = np.asarray(start)
    out = {"truth": dict(zip(names, truth)), "start": dict(zip(names, start.tolist())), "noise": noise,
           "difference_step": DIFFERENCE_STEP}
    for label, model, runs in (("exact_jacobian", lambda v: run(v, True)[:2], None),
                               ("forward_differences", None, [0])):
        model = model or by_differences(run, runs)
        began = time.perf_counter()
        fit = least_squares(model, names, start, observed, lower=start / 5, upper=start * 5)
        out[label] = {"values": dict(zip(names, fit.values.tolist())), "evaluations": fit.evaluations,
                      "runs": fit.evaluations if runs is None else runs[0], "wall_s": time.perf_counter() - began,
                      "message": fit.message, "fit": fit.as_dict()}
    out["time_ratio"] = out["forward_differences"]["wall_s"] / out["exact_jacobian"]["wall_s"]
    return out


def calibration(names=("chi", "D"), truth=(0.3, 2e-9), start=(0.25, 1e-9)):
    """``names`` of the bare 2^3 cube from its volume history at 4, 8, ..., 40 s."""
    def run(values, exact=False):
        differentiable = tuple(f"body.{n}" for n in names) if exact else ()
        body = dataclasses.replace(GEL, **dict(zip(names, values)))
        problem = GelProblem(structured_box(SIDE, SIDE, SIDE, 2, 2, 2), body, CORNER + [Bath("xmax|ymax|zmax", bath())],
                             mu_initial=MU0, differentiable=differentiable)
        volumes, slopes, _ = history(problem, 4.0, 40.0, differentiable)
        return volumes, slopes

    return compare(run, names, truth=truth, start=start, noise=1e-5)


def calibration_with_G():
    """chi, D and G of the same history: G is weakly determined beside them."""
    return calibration(("chi", "D", "G"), (0.3, 2e-9, 1e4), (0.25, 1e-9, 1.5e4))


RELEASE = ("D", "k", "n")  # the drug's constants (drug-release's drug.D, drug.k, drug.n)


def release(values, exact=False):
    """(the on-off released percent of drug-release at 1, 2, ..., 36 h, coarse mesh, its own
    steps, with the drug's D, k, n at ``values``; its derivatives by them if ``exact``; the wall time)."""
    began = time.perf_counter()
    cfg = drug_release.SCHEMA.parse(load_raw(drug_release.SCHEMA, None,
                                             [(f"drug.{n}", v) for n, v in zip(RELEASE, values)]))
    mesh, symmetry = drug_release.mesh_and_symmetry(cfg, "coarse")
    onoff = drug_release.histories(cfg)["onoff"]
    problem = drug_release.build_problem(cfg, mesh, symmetry, onoff)
    sens = Sensitivities(problem, [f"solute[drug].{n}" for n in RELEASE]) if exact else None
    hours, volume, released, slopes = np.arange(1, 37) * HOUR, problem.integrate(1.0), [], []

    def record(p):
        if sens:
            sens.update()
        if np.any(np.isclose(p.time, hours)):
            released.append(100 * (1 - p.solutes[0].amount() / volume))
            if sens:
                slopes.append(-100 * sens.solute_amount("drug") / volume)

    switches = list(onoff.breakpoints())
    control = StepControl(dt_initial=cfg["time"]["dt_initial"], dt_max=cfg["time"]["dt_max"])
    integrate(problem, hours[-1], control, stops=sorted({*hours, *switches}), restarts=switches, on_step=record)
    return np.array(released), np.array(slopes), time.perf_counter() - began


def release_cost(repeats=3):
    """The on-off release run alone and with the sensitivities to the drug's three constants (the
    quickest of ``repeats``)."""
    truth = (2e-12, 2e-6, 10.0)
    release(truth)  # the first run of a process pays for what later ones find made
    walls = {False: [], True: []}
    for _ in range(repeats):  # taking turns, so that the machine's moods fall on both
        for exact in walls:
            walls[exact].append(release(truth, exact)[2])
    alone, exact = min(walls[False]), min(walls[True])
    return {"run_s": alone, "with_3_sensitivities_s": exact, "over_forward": exact / alone, "target": 1 + 0.25 * 3}


def release_calibration():
    """The drug's D, k and n from the on-off release curve (1e-4 relative noise)."""
    return compare(release, RELEASE, truth=(2e-12, 2e-6, 10.0), start=(3e-12, 1.5e-6, 8.0), noise=1e-4)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="docs/sensitivity_check.json")
    parts = {"step_study": step_study, "cost": cost, "calibration": calibration,
             "calibration_with_G": calibration_with_G, "release_cost": release_cost,
             "release_calibration": release_calibration}
    parser.add_argument("--parts", nargs="*", choices=list(parts), default=list(parts),
                        help="measure these only (the others are kept from --out if it exists)")
    args = parser.parse_args()
    result = json.loads(Path(args.out).read_text()) if Path(args.out).exists() else {}
    result.update({"command": "python benchmarks/sensitivity_check.py", "machine": f"{platform.machine()} "
                   f"{platform.python_version()}"})
    for part in args.parts:
        measure = parts[part]
        result[part] = measure()
        print(part, json.dumps(result[part])[:400], flush=True)
    Path(args.out).write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
