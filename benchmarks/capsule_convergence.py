"""The drug-capsule example (examples/drug-capsule) under mesh and time refinement: is the
released percent that docs/model-file.md reports converged?

    python benchmarks/capsule_convergence.py [--out docs/capsule_convergence.json]

Each run is the example's model file with the mesh sizes of capsule.geo divided by ``m`` (Gmsh,
second order, as the example) and its steps (dt_initial, dt_max, solute_step) divided by ``k``.
The JSON records, per run, the released percent at 12, 24 and 36 h, the DOFs, steps and wall time.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import gmsh

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "drug-capsule"
RUNS = [(1, 1), (2, 1), (4, 1), (2, 2), (4, 2)]  # (mesh divisor m, step divisor k)
HOURS = (12, 24, 36)


def mesh(folder, m):
    """capsule.geo meshed with its sizes divided by ``m``; the .msh path."""
    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.open(str(EXAMPLE / "capsule.geo"))
        for key in ("SizeMin", "SizeMax"):
            gmsh.model.mesh.field.setNumber(2, key, gmsh.model.mesh.field.getNumber(2, key) / m)
        gmsh.model.mesh.generate(2)
        path = folder / f"capsule-{m}.msh"
        gmsh.write(str(path))
    finally:
        gmsh.finalize()
    return path


def run(folder, m, k):
    out = folder / f"run-{m}-{k}"
    sets = [f"mesh.file={mesh(folder, m)}", f"time.dt_initial={10.0 / k}", f"time.dt_max={3600.0 / k}",
            f"time.solute_step={300.0 / k}", "time.outputs=[43200.0, 86400.0]"]
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m", "gelsurf", "run", "model", "--config", str(EXAMPLE / "capsule.toml"),
                    "--out", str(out), *(a for s in sets for a in ("--set", s))], check=True,
                   stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - started
    summary = json.loads((out / "summary.json").read_text())
    rows = (out / "timeseries.csv").read_text().splitlines()
    header = rows[0].split(",")
    released = {round(float(r.split(",")[0]) / 3600): float(r.split(",")[header.index("drug_released_percent")])
                for r in rows[1:]}
    return {"mesh_divisor": m, "step_divisor": k, "released_percent": {str(h): released[h] for h in HOURS},
            "dofs": summary["dofs"], "elements": summary["mesh"]["elements"], "steps": summary["steps"],
            "wall_time_s": wall}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/capsule_convergence.json"))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        runs = []
        for m, k in RUNS:
            runs.append(run(Path(tmp), m, k))
            print(json.dumps(runs[-1]), flush=True)
    args.out.write_text(json.dumps({"command": "python benchmarks/capsule_convergence.py", "runs": runs}, indent=2)
                        + "\n")


if __name__ == "__main__":
    main()
