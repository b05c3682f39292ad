"""A bath that jumps at t = 0 (docs/theory.md#reference-state-and-bath): which constant baths off the
reference run on a coarse ball, and how the jump's history converges to a fast ramp's as the mesh is
refined.

    python benchmarks/bath_jump.py [--out docs/bath_jump.json]

The ball is examples/coated-sphere's octant (radius R = 1 mm) without its coating, meshed from
sphere.geo at the sizes given (second order): G = 1e4 Pa, chi = 0.2, lambda_o = 1.5 (reference bath
-92.62 J/mol), D = 1e-9 m^2/s, T = 298 K; tau = R^2/c_v.  "jumps": a constant mu_e for 4 tau from
steps of 1e-3 tau asked for, on the coarse mesh (size 0.5 mm), by backward Euler and by sdirk2 with
time.tolerance = 1e-3: status, first step, steps, Newton iterations, the final stretch's error against
`eq:chemeq2` (and that stretch), the reason of a failure.  "refinement": per mesh size (and its
elements), mu_e = -50 J/mol as a jump and as an exponential ramp from the reference of tau/1000
(from steps of a hundredth of that), both with steps of at most the jump's first step: that step
and |V_jump - V_ramp| / (V_inf - V_0) at TIMES.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gelsurf.cli import main as gelsurf
from gelsurf.config import load_config
from gelsurf.equilibrium import bath_potential, swelling_stretch
from gelsurf.linear_poroelasticity import consolidation_coefficient
from gelsurf.scenarios import model

SPHERE = Path(__file__).resolve().parents[1] / "examples" / "coated-sphere" / "sphere.geo"
GEL = dict(G=1e4, chi=0.2, lambda_o=1.5, omega=6e-5, T=298.0)
D = 1e-9
MU0 = float(bath_potential(GEL["lambda_o"], **{k: v for k, v in GEL.items() if k != "lambda_o"}))
TAU = 1e-6 / consolidation_coefficient(D=D, **GEL)  # R^2/c_v
TIMES = [0.5 * TAU, TAU, 1.5 * TAU, 2 * TAU]  # compared; t_end = 4 tau is recorded too
JUMPS = [-5000.0, -2000.0, -1000.0, -500.0, -200.0, -50.0, -20.0]
SDIRK2_JUMPS = [-500.0, -200.0, -50.0]
SIZES = [0.5, 0.25, 0.125]


def stretch(mu_e):
    """`eq:chemeq2`'s stretch from the reference in the bath mu_e."""
    return swelling_stretch(mu_e, **GEL)


# sphere.geo meshed in a process of its own: Gmsh's .geo parser, once it has met a file it refuses
# in this process (tests/test_bad_input_mesh.py gives it some), refuses every later one too.
MESH_SPHERE = """
import sys
import gmsh
gmsh.initialize(readConfigFiles=False, interruptible=False)
gmsh.option.setNumber("General.Terminal", 0)
gmsh.open(sys.argv[1])
gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)  # else the OCC points' sizes set the size
gmsh.option.setNumber("Mesh.MeshSizeMax", float(sys.argv[2]))
gmsh.model.mesh.generate(3)
gmsh.write(sys.argv[3])
gmsh.finalize()
"""


def octant(folder, size):
    """sphere.geo meshed with elements of at most ``size`` (mm), second order; the .msh path."""
    path = folder / f"octant-{size}.msh"
    subprocess.run([sys.executable, "-c", MESH_SPHERE, str(SPHERE), repr(size), str(path)], check=True)
    return path


def ball(folder, name, mesh, mu_e, *, dt_initial, dt_max=None, extra=""):
    """The octant's model file: symmetric, in the bath mu_e (a number or a history's TOML) on its
    curved face, for 4 tau, recording TIMES; ``extra`` is added to its [time]."""
    path = folder / f"{name}.toml"
    path.write_text(
        f'[mesh]\nfile = "{mesh.name}"\nunit = "mm"\n[materials.gel]\nG = {GEL["G"]}\nchi = {GEL["chi"]}\n'
        f'lambda_o = {GEL["lambda_o"]}\nomega = {GEL["omega"]}\nD = {D}\n'
        + "".join(f'[[bc]]\ntype = "symmetry"\non = "{a}sym"\naxis = "{a}"\n' for a in "xyz")
        + f'[[bc]]\ntype = "bath"\non = "surface"\nmu_e = {mu_e}\n'
        + f"[time]\nt_end = {4 * TAU!r}\ndt_initial = {dt_initial!r}\noutputs = {TIMES!r}\n"
        + (f"dt_max = {dt_max!r}\n" if dt_max else "") + extra)
    return path


def run(path):
    """``gelsurf run model`` of ``path``: (exit code, summary, the volume ratios V/V0 at TIMES and
    t_end, or None if it failed)."""
    out = path.with_suffix("")
    code = gelsurf(["run", "model", "--config", str(path), "--out", str(out), "--force"])
    summary = json.loads((out / "summary.json").read_text())
    if code != 0:
        return code, summary, None
    with open(out / "timeseries.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    times = np.array([float(row["t_s"]) for row in rows])
    if not np.allclose(times, TIMES + [4 * TAU], rtol=1e-9, atol=0):
        raise AssertionError(f"{path}: recorded at {times}, not at TIMES and t_end")
    return code, summary, np.array([float(row["volume_ratio"]) for row in rows])


def jump_and_ramp(folder, size):
    """(first step, jump's volume ratios, ramp's) on the mesh of ``size``: mu_e = -50 J/mol constant,
    and an exponential ramp to it from the reference bath of tau/1000 (from steps of a hundredth of
    that), both with steps of at most the jump's first step (the bath elements' consolidation time)."""
    mesh = octant(folder, size)
    setup = model.build(load_config(model.SCHEMA, ball(folder, f"jump-{size}", mesh, -50.0, dt_initial=1e-3 * TAU)))
    first = model.bath_consolidation_time(setup.problem, setup.materials)
    ramp = f'{{ kind = "exponential", start = {MU0!r}, end = -50.0, tau = {1e-3 * TAU!r} }}'
    histories = []
    for name, mu_e, dt_initial in ((f"jump-{size}", -50.0, 1e-3 * TAU), (f"ramp-{size}", ramp, 1e-5 * TAU)):
        code, summary, ratios = run(ball(folder, name, mesh, mu_e, dt_initial=dt_initial, dt_max=first))
        if code != 0:
            raise AssertionError(f"{name}: {summary['reason']}")
        histories.append(ratios)
    return first, *histories


def differences(jumped, ramped):
    """|V_jump - V_ramp| at TIMES, relative to the swelling V_inf/V0 - 1 of mu_e = -50 J/mol."""
    return np.abs(jumped - ramped)[:len(TIMES)] / (stretch(-50.0) ** 3 - 1)


def jump_row(folder, mesh, mu_e, tolerance):
    """One constant bath's run on the coarse mesh (sdirk2 with ``tolerance``, else backward Euler)."""
    extra = f"tolerance = {tolerance}\n" if tolerance else ""
    started = time.perf_counter()
    code, summary, ratios = run(ball(folder, f"constant-{mu_e}-{tolerance}", mesh, mu_e, dt_initial=1e-3 * TAU,
                                     extra=extra))
    row = {"mu_e": mu_e, "time_tolerance": tolerance, "stretch_chemeq2": stretch(mu_e), "status": summary["status"],
           "wall_time_s": time.perf_counter() - started}
    if code == 0:
        row.update(first_step_s=summary["first_step_s"], steps=summary["steps"],
                   rejected_steps=summary["rejected_steps"], newton_iterations=summary["newton_iterations"],
                   stretch_error=ratios[-1] ** (1 / 3) / stretch(mu_e) - 1)
    else:
        row["reason"] = summary["reason"]
    return row


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/bath_jump.json"))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        mesh = octant(folder, SIZES[0])
        jumps = []
        for mu_e, tolerance in [(m, None) for m in JUMPS] + [(m, 1e-3) for m in SDIRK2_JUMPS]:
            jumps.append(jump_row(folder, mesh, mu_e, tolerance))
            print(json.dumps(jumps[-1]), file=sys.stderr, flush=True)
        refinement = []
        for size in SIZES:
            first, jumped, ramped = jump_and_ramp(folder, size)
            elements = json.loads((folder / f"jump-{size}" / "summary.json").read_text())["mesh"]["elements"]
            refinement.append({"size_mm": size, "elements": elements, "first_step_s": first,
                               "first_step_tau": first / TAU, "times_tau": [t / TAU for t in TIMES],
                               "difference": differences(jumped, ramped).tolist(),
                               "stretch_error_jump": jumped[-1] ** (1 / 3) / stretch(-50.0) - 1,
                               "stretch_error_ramp": ramped[-1] ** (1 / 3) / stretch(-50.0) - 1})
            print(json.dumps(refinement[-1]), file=sys.stderr, flush=True)
    args.out.write_text(json.dumps({"command": "python benchmarks/bath_jump.py", "tau_s": TAU, "mu_reference": MU0,
                                    "jumps": jumps, "refinement": refinement}, indent=2) + "\n")


if __name__ == "__main__":
    main()
