"""Calibrate the paper's gel to a swelling curve that another code made.

    .venv/bin/python examples/peer-curve-fit/fit.py [--boxes 2] [--order 3] [--out DIR]

The data, ``fenicsx_gel02_volume.csv``: V/L^3 at 0.5, 1, ..., 3 h of the FEniCSx peer's
published cube (04_gel_mechanics/GEL02_3d_swell.ipynb of SolidMechanicsCoupledTheories/
FEniCSx_codes, 5^3 Q2/Q1 hexahedra, 200 s steps), as this project's work-precision race ran
it (docs/work_precision.json, BENCHMARKS.md).  That code solves other equations (compressible
constituents, a -G ln J network, the current-metric mobility) for a gel of G = 1 MPa,
chi = 0.1, D = 5e-9 m^2/s swelling from nearly dry (phi0 = 0.999) in a bath
mu0 exp(-t/400 s).

The model: the paper's incompressible gel on the same 1/8 cube (side 2.5 mm), G, Omega and
lambda_o as the peer's, backward Euler on the peer's 200 s steps; the bath starts at the
paper's reference bath of the start values (data, held fixed).  Fitted: chi and D, with the
exact Jacobian of gelsurf.sensitivity.  Written: ``fit.json`` (values, errors, intervals,
singular values, the curves) and ``fit.png`` (the fit, its residuals, the confidence ellipse).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
from pathlib import Path

import numpy as np

from gelsurf import Bath, BodyMaterial, Exponential, GelProblem, StepControl, Symmetry, bath_potential
from gelsurf.fit import least_squares, plot
from gelsurf.geometry import structured_box
from gelsurf.sensitivity import along

HERE = Path(__file__).resolve().parent
SIDE, T, DT = 2.5e-3, 298.0, 200.0
START = BodyMaterial(G=1e6, lambda_o=0.999 ** (-1 / 3), D=5e-9, omega=1e-4, chi=0.1)  # the peer's gel
NAMES = ("chi", "D")


def observed_curve():
    with open(HERE / "fenicsx_gel02_volume.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return np.array([float(r["t_h"]) for r in rows]), np.array([float(r["volume_ratio"]) for r in rows])


def model(boxes, order, times_h):
    """``values -> (V/L^3 at times_h, its Jacobian)`` of the paper's gel on the peer's cube."""
    mu0 = bath_potential(START.lambda_o, G=START.G, chi=float(START.chi(T)), omega=START.omega, T=T)

    def run(values):
        body = dataclasses.replace(START, **dict(zip(NAMES, values)))
        names = tuple(f"body.{n}" for n in NAMES)
        problem = GelProblem(structured_box(SIDE, SIDE, SIDE, boxes, boxes, boxes), body,
                             [Symmetry("xmin", "x"), Symmetry("ymin", "y"), Symmetry("zmin", "z"),
                              Bath("xmax|ymax|zmax", Exponential(mu0, 0.0, 400.0))],
                             order=order, mu_initial=mu0, differentiable=names)
        grid = DT * np.arange(1, round(3600.0 * times_h[-1] / DT) + 1)  # the peer's steps, landed on after a cut
        _, volumes, slopes = along(problem, names, problem.volume_ratio, grid, StepControl(dt_initial=DT, dt_max=DT))
        at = np.isin(np.round(grid), np.round(3600.0 * np.asarray(times_h)))  # the report times among them
        return volumes[at] / SIDE**3, slopes[at] / SIDE**3

    return run


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--boxes", type=int, default=2)
    parser.add_argument("--order", type=int, default=3)
    parser.add_argument("--out", type=Path, default=Path("peer-curve-fit"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    times_h, observed = observed_curve()
    run = model(args.boxes, args.order, times_h)
    start = np.array([float(START.chi(T)), START.D])
    fit = least_squares(run, NAMES, start, observed, lower=[-1.0, start[1] / 10], upper=[1.0, start[1] * 10])
    predicted, _ = run(fit.values)
    result = {"data": "FEniCSx peer GEL02, 5^3 hexahedra, 200 s steps (fenicsx_gel02_volume.csv)",
              "model": f"paper's gel, {args.boxes}^3 boxes P{args.order}, backward Euler 200 s",
              "start": dict(zip(NAMES, start.tolist())), "fit": fit.as_dict(), "times_h": times_h.tolist(),
              "observed": observed.tolist(), "fitted": predicted.tolist()}
    (args.out / "fit.json").write_text(json.dumps(result, indent=1) + "\n")
    plot(fit, times_h, observed, predicted, args.out / "fit.png", xlabel="t [h]", ylabel="V/L³")
    for name, value, (low, high) in zip(NAMES, fit.values, fit.intervals):
        print(f"{name} = {value:.6g}  ({100 * fit.confidence:g} %: {low:.6g} ... {high:.6g})")
    print(fit.warning or f"residual norm {fit.residual_norm:.3g} over {observed.size} values, "
          f"{fit.evaluations} runs; {args.out / 'fit.json'}, {args.out / 'fit.png'}")


if __name__ == "__main__":
    main()
