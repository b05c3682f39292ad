"""Benchmarks (not tests): run each case, write one JSON per case into benchmarks/results/.

    python benchmarks/run.py [--mesh coarse|default|fine] [--case free_swelling_cube] [--ranks N]

Each JSON records the case, model, mesh, DOFs, steps, Newton iterations, wall time and
its split (the scenario's timings.json: tangent assembly, factorisation, back-substitution
"solve", residual, and "other", the rest of this JSON's wall time), peak memory (max RSS),
threads and ranks.  ``--ranks N`` runs each case under ``mpiexec -n N`` (the JSON is then
``<case>-<mesh>-mpiN.json``, its peak memory the largest rank's).
BENCHMARKS.md quotes these files.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from gelsurf import parallel
from gelsurf.config import load_config
from gelsurf.output import ResultDir, write_json
from gelsurf.runner import RunOptions
from gelsurf.scenarios import SCENARIOS
from gelsurf.stepping import SPLIT

RESULTS = Path(__file__).resolve().parent / "results"

CASES = {
    "free_swelling_cube": ("free-swelling", []),
    "free_swelling_coated_cube": ("free-swelling", ["membrane.coated=true"]),
    "free_swelling_disk_axisymmetric": ("free-swelling", ["geometry.shape='disk'", "model.axisymmetric=true"]),
    "free_swelling_disk_3d": ("free-swelling", ["geometry.shape='disk'"]),
    "drug_release_axisymmetric": ("drug-release", []),
    "drug_release_3d": ("drug-release", ["model.axisymmetric=false"]),
    "crawler_cycle": ("crawler", []),
    "crawler_cycle_layer": ("crawler", ["model.coating='layer'"]),
}
# Cases with a script of their own, run only when named (gel2_cube: the peer's cube, 20-40 min here).
SCRIPTS = {"gel2_cube": "gel2_cube.py"}
# headline numbers copied from each scenario's summary
HEADLINES = {"free-swelling": ("stretch_relative_error",),
             "drug-release": ("released_percent", "release_rate_percent_per_h", "drug_dofs"),
             "crawler": ("advance_per_cycle_mm", "advance_over_L", "peaks")}


def run_case(name, mesh):
    scenario_name, overrides = CASES[name]
    scenario = SCENARIOS[scenario_name]
    config = load_config(scenario.schema, None, overrides)
    tmp = Path(parallel.on_root(tempfile.mkdtemp))  # one folder for all MPI ranks
    try:
        started = time.perf_counter()
        with ResultDir(tmp / "out") as out:
            summary = scenario.run(config, out, RunOptions(mesh=mesh))
            out.complete(summary)
        wall = time.perf_counter() - started
        timings = parallel.on_root(lambda: json.loads((out.path / "timings.json").read_text()))
    finally:
        parallel.on_root(lambda: shutil.rmtree(tmp))
    split = timings["time_split_s"]
    split["other"] = wall - sum(split[k] for k in SPLIT)  # the rest of this wall time
    return {
        "case": name, "scenario": scenario_name, "overrides": overrides, "model": summary["model"],
        "mesh": summary["mesh"], "dofs": summary["dofs"], "steps": summary["steps"],
        "rejected_steps": summary["rejected_steps"], "newton_iterations": summary["newton_iterations"],
        "wall_time_s": wall, "time_split_s": split,
        **({"solute_time_s": timings["solute_s"]} if "solute_s" in timings else {}),
        "tangent_assemblies": summary.get("tangent_assemblies", timings.get("tangent_assemblies")),
        "peak_memory_MiB": parallel.maximum(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024),
        "threads": os.cpu_count(), "ranks": parallel.ranks(),
        **{key: summary[key] for key in HEADLINES[scenario_name]},
        "membrane_dofs": summary.get("membrane", {}).get("dofs", 0),
        "machine": f"{platform.machine()} {platform.processor() or ''} {os.cpu_count()} cores, "
                   f"Python {platform.python_version()}",
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--mesh", default="default", choices=("coarse", "default", "fine"))
    parser.add_argument("--case", action="append", choices=sorted(CASES) + sorted(SCRIPTS))
    parser.add_argument("--ranks", type=int, default=1, help="MPI ranks: run under mpiexec -n RANKS")
    args = parser.parse_args(argv)
    RESULTS.mkdir(exist_ok=True)
    # one case per process, so that peak memory is the case's own
    if args.case is None or len(args.case) > 1:
        for name in args.case or sorted(CASES):
            subprocess.run([sys.executable, __file__, "--mesh", args.mesh, "--case", name, "--ranks", str(args.ranks)],
                           check=True)
        return 0
    name = args.case[0]
    if name in SCRIPTS:
        return subprocess.run([sys.executable, str(Path(__file__).parent / SCRIPTS[name])]).returncode
    if args.ranks > 1 and parallel.ranks() == 1:  # start the ranks
        mpiexec = shutil.which("mpiexec", path=str(Path(sys.executable).parent)) or "mpiexec"
        return subprocess.run([mpiexec, "-n", str(args.ranks), sys.executable, __file__, "--mesh", args.mesh,
                               "--case", name, "--ranks", str(args.ranks)],
                              env=dict(os.environ, OMP_NUM_THREADS="1")).returncode
    result = run_case(name, args.mesh)
    if parallel.is_root():
        suffix = f"-mpi{parallel.ranks()}" if parallel.ranks() > 1 else ""
        write_json(RESULTS / f"{name}-{args.mesh}{suffix}.json", result)
        print(json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
