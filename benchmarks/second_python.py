"""The direct solver on each supported Python: the same runs under several interpreters, each in
the environment `make` builds for it, side by side.

    python benchmarks/second_python.py --python .venv/bin/python .venv-3.13/bin/python \
        [--out docs/second_python.json]

For each interpreter: its Python and NumPy, the direct solver it takes by default
(:func:`gelsurf.direct.default_inverse`), and two runs with its defaults, each its own process:

- the peer's cube, 5^3 boxes (``benchmarks/gel2_cube.py --peer-model --boxes 5``): V/L^3 and
  the corner stretch at 0.5, 1, ..., 3 h;
- the default drug release (``gelsurf run drug-release``): every column of its two release CSVs.

Each run records the wall time of its factorisations (Newton's own timer) and their number.
Against the first interpreter: the largest difference of each run's results, relative to each
quantity's (column's) largest value, and the ratio of factorisation times.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PROBE = ("import sys, numpy; from gelsurf import direct; "
         "print(sys.version.split()[0], numpy.__version__, direct.default_inverse())")


def _run(argv):
    """Run ``argv`` from the repository root with this checkout's sources first on the path."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]))
    return subprocess.run(argv, cwd=ROOT, env=env, check=True, capture_output=True, text=True).stdout


def cube(python, tmp):
    out = Path(tmp) / "cube.json"
    start = time.perf_counter()
    _run([python, "benchmarks/gel2_cube.py", "--peer-model", "--boxes", "5", "--out", str(out)])
    wall = time.perf_counter() - start
    result = json.loads(out.read_text())
    return {"wall_s": wall, "factorisation_s": result["time_split_s"]["factorisation"],
            "factorisations": result["factorisations"], "newton_iterations": result["newton_iterations"],
            "dofs": result["dofs"],
            "results": {k: result["history"][k] for k in ("volume_ratio", "corner_stretch")}}


def drug_release(python, tmp):
    folder = Path(tmp) / "drug-release"
    start = time.perf_counter()
    _run([python, "-m", "gelsurf.cli", "run", "drug-release", "--out", str(folder), "--force"])
    wall = time.perf_counter() - start
    summary = json.loads((folder / "summary.json").read_text())
    timings = json.loads((folder / "timings.json").read_text())
    results = {}
    for csv in sorted(folder.glob("release_*.csv")):
        table = np.genfromtxt(csv, delimiter=",", names=True)
        results.update({f"{csv.stem}.{name}": table[name].tolist() for name in table.dtype.names})
    return {"wall_s": wall, "factorisation_s": timings["time_split_s"]["factorisation"],
            "tangent_assemblies": summary["tangent_assemblies"], "newton_iterations": summary["newton_iterations"],
            "dofs": summary["dofs"], "linear_solver": summary["linear_solver"], "results": results}


def largest_difference(a, b):
    """The largest |a - b| over every quantity, each relative to its largest |a|."""
    worst = 0.0
    for key, x in a.items():
        x, y = np.asarray(x, float), np.asarray(b[key], float)
        scale = np.nanmax(np.abs(x))
        if x.shape != y.shape:
            return float("inf")
        if scale > 0:
            worst = max(worst, float(np.nanmax(np.abs(x - y)) / scale))
    return worst


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--python", nargs="+", required=True, help="interpreters; the first is the reference")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "second_python.json")
    args = parser.parse_args(argv)
    interpreters = []
    for python in args.python:
        version, numpy_version, solver = _run([python, "-c", PROBE]).split()
        with tempfile.TemporaryDirectory() as tmp:
            runs = {"cube_5": cube(python, tmp), "drug_release": drug_release(python, tmp)}
        interpreters.append({"python": version, "numpy": numpy_version, "direct_solver": solver, "runs": runs})
        print(f"Python {version}, NumPy {numpy_version}, {solver}: "
              + ", ".join(f"{k} factorisation {v['factorisation_s']:.3f} s" for k, v in runs.items()), flush=True)
    reference = interpreters[0]
    for other in interpreters[1:]:
        other["against_first"] = {
            name: {"largest_relative_difference": largest_difference(run["results"], other["runs"][name]["results"]),
                   "factorisation_ratio": other["runs"][name]["factorisation_s"] / run["factorisation_s"]}
            for name, run in reference["runs"].items()}
        print(json.dumps(other["against_first"], indent=1))
    record = {"interpreters": interpreters, "started": time.strftime("%Y-%m-%d %H:%M"),
              "machine": f"{os.uname().machine} {os.cpu_count()} cores",
              "command": ["python", "benchmarks/second_python.py", "--python", *[
                  str(Path(p)) if not Path(p).is_absolute() else Path(p).name for p in args.python]]}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
