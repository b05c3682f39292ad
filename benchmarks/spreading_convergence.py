"""Mesh and time-step convergence of the spreading sweep (docs/spreading.md):

    python benchmarks/spreading_convergence.py [--model axisymmetric|3d] [--out FILE]

Runs the default sweep (Ds/D = 1, 10, 100, 1000; ``gelsurf run spreading``) on the meshes
coarse, default and fine, on two finer ones (the skin and the edge halved again; then the
steps halved too), one after the other on a quiet machine, and records per run J_max, the
front radius, the membrane share, the uptake, the DOFs, the steps and the run's wall time.
``--model 3d`` does the same for the 3-D quarter (``model.axisymmetric = false``) on the meshes
coarse and default, ``--model 3d-fine`` on the fine one for Ds = D and 10^3 D.  It writes
docs/spreading_convergence.json (docs/spreading_convergence_3d.json, ..._3d-fine.json).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

KEYS = ("J_max", "front_radius_um", "membrane_share", "uptake_over_V", "membrane_compression_N_m", "dofs", "steps",
        "rejected_steps", "solve_wall_time_s")
FINER = ["--set=mesh.skin=3.125e-08", "--set=mesh.edge=5e-08"]
SETTINGS = {  # name, --mesh level, more arguments of gelsurf run
    "axisymmetric": [
        ("coarse", "coarse", []), ("default", "default", []), ("fine", "fine", []),
        ("finer: skin and edge halved", "fine", FINER),
        ("finer, steps halved", "fine", FINER + ["--set=time.outputs=40"]),
    ],
    "3d": [("coarse", "coarse", []), ("default", "default", [])],
    "3d-fine": [("fine, Ds = D and 10^3 D", "fine", ["--sweep=membrane.Ds_over_D=1,1000"])],
}


def sweep(folder, level, more, model):
    """The sweep's runs on one mesh: the command, its wall time and each run's numbers."""
    command = ["gelsurf", "run", "spreading", "--mesh", level,
               f"--set=model.axisymmetric={'true' if model == 'axisymmetric' else 'false'}"] + more
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m"] + command + ["--out", str(folder)], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - started
    runs = json.loads((folder / "summary.json").read_text())["runs"]
    return {"command": command, "wall_s": wall,
            "runs": [{"Ds_over_D": r["Ds_over_D"], **{k: r[k] for k in KEYS}, "mesh": r["mesh"]} for r in runs]}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", choices=sorted(SETTINGS), default="axisymmetric")
    parser.add_argument("--out")
    args = parser.parse_args()
    args.out = args.out or f"docs/spreading_convergence{'' if args.model == 'axisymmetric' else '_' + args.model}.json"
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, (name, level, more) in enumerate(SETTINGS[args.model]):
            rows.append({"name": name, **sweep(Path(tmp) / f"s{k}", level, more, args.model)})
            print(json.dumps({"name": name, "J_max": [r["J_max"] for r in rows[-1]["runs"]],
                              "wall_s": rows[-1]["wall_s"]}), flush=True)
    Path(args.out).write_text(json.dumps({"model": args.model, "settings": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
