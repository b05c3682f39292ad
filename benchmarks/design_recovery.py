"""Which optimiser should ``gelsurf design`` use for a misfit to a release curve?  A target made
by drug-release at known switching times (off at 10 h, on at 20 h, coarse mesh) is fitted back
from the centre of the box, and from a second start, by each method:

    python benchmarks/design_recovery.py [--out docs/design_recovery.json] [--budget 40]

- ``powell``: scipy's bounded Powell method, one evaluation at a time;
- ``least-squares``, jobs 1 and 2: scipy's trust-region reflective least squares, its forward
  differences run one at a time or side by side in two worker processes.

The JSON records, per design, the evaluations, the wall time, the optimiser's message and the
error of each recovered switching time in % of its range.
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

HOUR = 3600.0
TRUE = {"onoff.off_at": 10 * HOUR, "onoff.on_at": 20 * HOUR}
VARY = {"onoff.off_at": (6 * HOUR, 16 * HOUR), "onoff.on_at": (18 * HOUR, 30 * HOUR)}
DESIGNS = [("powell", 1, None), ("least-squares", 1, None), ("least-squares", 2, None),
           ("least-squares", 2, {"onoff.off_at": 15 * HOUR, "onoff.on_at": 19 * HOUR})]


def gelsurf(*args, folder):
    """``gelsurf ARGS`` in a fresh process: its wall time."""
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m", "gelsurf", *args], check=True, cwd=folder, stdout=subprocess.DEVNULL)
    return time.perf_counter() - started


def target(folder):
    """target.csv: the on-off released percent of the run at TRUE, every hour from 1 h to 36 h."""
    gelsurf("run", "drug-release", "--mesh", "coarse", "--out", "truth",
            *(f"--set={k}={v!r}" for k, v in TRUE.items()), folder=folder)
    with open(folder / "truth" / "release_onoff.csv", newline="") as fh:
        rows = [(float(r["t_h"]), float(r["released_percent"])) for r in csv.DictReader(fh)]
    t, p = np.array(rows).T
    hours = np.arange(1.0, 37.0)
    with open(folder / "target.csv", "w") as fh:
        fh.write("time_h,released_percent\n" + "".join(f"{h:g},{v!r}\n" for h, v in zip(hours, np.interp(hours, t, p))))


def design(folder, name, method, jobs, start, budget):
    wall = gelsurf("design", "drug-release", "--mesh", "coarse", "--objective", "release_profile",
                   "--target", "target.csv", "--method", method, "--jobs", str(jobs), "--budget", str(budget),
                   "--out", name, *(f"--vary={k}={lo!r}:{hi!r}" for k, (lo, hi) in VARY.items()),
                   *(f"--start={k}={v!r}" for k, v in (start or {}).items()), folder=folder)
    result = json.loads((folder / name / "design.json").read_text())
    best = {text.partition("=")[0]: value for text, value in result["best"].items()}
    return {"method": method, "jobs": jobs, "start": start or "centre", "wall_s": wall,
            "evaluations": result["evaluation_count"], "objective": result["objective"],
            "message": result["optimizer"]["message"],
            "seconds_per_evaluation": wall / result["evaluation_count"],
            "best": best, "error_percent_of_range": {
                k: 100 * abs(best[k] - TRUE[k]) / (hi - lo) for k, (lo, hi) in VARY.items()}}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/design_recovery.json")
    parser.add_argument("--budget", type=int, default=40)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        target(folder)
        runs = []
        for i, (method, jobs, start) in enumerate(DESIGNS):
            runs.append(design(folder, f"d{i}", method, jobs, start, args.budget))
            print(json.dumps(runs[-1]), flush=True)
    Path(args.out).write_text(json.dumps({"true": TRUE, "vary": VARY, "mesh": "coarse", "budget": args.budget,
                                          "designs": runs}, indent=1) + "\n")


if __name__ == "__main__":
    main()
