"""Which optimiser should ``gelsurf design`` use for a misfit to a release curve?  A target made
by drug-release at known switching times (off at 10 h, on at 20 h, coarse mesh) is fitted back
from the centre of the box, and from a second start, by each method:

    python benchmarks/design_recovery.py [--out docs/design_recovery.json] [--budget 40] [--repeats 1]

- ``powell``: scipy's bounded Powell method, one evaluation at a time;
- ``least-squares``, jobs 1, 2 and 3: scipy's trust-region reflective least squares, its forward
  differences run one at a time or side by side (the design's process and one or two workers;
  with 3, each trial point with its two differences).

The JSON records, per design, the evaluations, the wall time, the optimiser's message, the
error of each recovered switching time in % of its range, the processor time of the design
and its workers, what an evaluation cost (its wall time in the design, of that its run's own,
``solve_wall_time_s``, and the mean of the runs' timings.json split, with ``of_which_drug`` the
drug's part of its assembly, factorisation and solves) and the machine's load average before and
after; and what the target's run cost as a cold ``gelsurf run`` (a new interpreter: its wall
and processor time, and the run's own) and what a mesh and a problem cost (:func:`parts`).
With ``--repeats N`` each design runs N times and the quickest is kept (every wall time is
listed; the designs take turns): on a machine shared with others' work the quickest is the one
least slowed by it.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HOUR = 3600.0
TRUE = {"onoff.off_at": 10 * HOUR, "onoff.on_at": 20 * HOUR}
VARY = {"onoff.off_at": (6 * HOUR, 16 * HOUR), "onoff.on_at": (18 * HOUR, 30 * HOUR)}
CORNER = {"onoff.off_at": 15 * HOUR, "onoff.on_at": 19 * HOUR}
DESIGNS = [("powell", 1, None), ("least-squares", 1, None), ("least-squares", 2, None), ("least-squares", 2, CORNER),
           ("least-squares", 3, None), ("least-squares", 3, CORNER)]


def gelsurf(*args, folder):
    """``gelsurf ARGS`` in a fresh process: its wall time and the processor time of it and its
    workers (user and system: what the machine's other load does not lengthen)."""
    started, cpu = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([sys.executable, "-m", "gelsurf", *args], check=True, cwd=folder, stdout=subprocess.DEVNULL)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.perf_counter() - started, after.ru_utime + after.ru_stime - cpu.ru_utime - cpu.ru_stime


def load():
    """The machine's load average over the last minute."""
    return os.getloadavg()[0]


def target(folder):
    """target.csv: the on-off released percent of the run at TRUE, every hour from 1 h to 36 h;
    returns what that cold run cost."""
    wall, cpu = gelsurf("run", "drug-release", "--mesh", "coarse", "--out", "truth",
                        *(f"--set={k}={v!r}" for k, v in TRUE.items()), folder=folder)
    with open(folder / "truth" / "release_onoff.csv", newline="") as fh:
        rows = [(float(r["t_h"]), float(r["released_percent"])) for r in csv.DictReader(fh)]
    t, p = np.array(rows).T
    hours = np.arange(1.0, 37.0)
    with open(folder / "target.csv", "w") as fh:
        fh.write("time_h,released_percent\n" + "".join(f"{h:g},{v!r}\n" for h, v in zip(hours, np.interp(hours, t, p))))
    run = json.loads((folder / "truth" / "summary.json").read_text())["solve_wall_time_s"]
    return {"wall_s": wall, "cpu_s": cpu, "run_s": run}


def spread(values):
    """{mean, min, max} of ``values``."""
    return {"mean": float(np.mean(values)), "min": float(np.min(values)), "max": float(np.max(values))}


def design(folder, name, method, jobs, start, budget):
    before = load()
    wall, cpu = gelsurf("design", "drug-release", "--mesh", "coarse", "--objective", "release_profile",
                        "--target", "target.csv", "--method", method, "--jobs", str(jobs), "--budget", str(budget),
                        "--out", name, *(f"--vary={k}={lo!r}:{hi!r}" for k, (lo, hi) in VARY.items()),
                        *(f"--start={k}={v!r}" for k, v in (start or {}).items()), folder=folder)
    result = json.loads((folder / name / "design.json").read_text())
    best = {text.partition("=")[0]: value for text, value in result["best"].items()}
    ran = [e for e in result["evaluations"] if not e["cached"]]
    runs = [json.loads((folder / name / e["directory"] / "summary.json").read_text())["solve_wall_time_s"]
            for e in ran]
    timings = [json.loads((folder / name / e["directory"] / "timings.json").read_text()) for e in ran]
    split = {k: float(np.mean([t["time_split_s"][k] for t in timings])) for k in timings[0]["time_split_s"]}
    return {"method": method, "jobs": jobs, "start": start or "centre", "wall_s": wall, "cpu_s": cpu,
            "evaluations": result["evaluation_count"], "objective": result["objective"],
            "message": result["optimizer"]["message"],
            "seconds_per_evaluation": wall / result["evaluation_count"],
            "evaluation_wall_s": spread([e["wall_time_s"] for e in ran]), "run_s": spread(runs),
            "run_split_s": {**split, "of_which_drug": float(np.mean([t["solute_s"] for t in timings]))},
            "load_average": {"before": before, "after": load()},
            "best": best, "error_percent_of_range": {
                k: 100 * abs(best[k] - TRUE[k]) / (hi - lo) for k, (lo, hi) in VARY.items()}}


def parts(repeats=5):
    """What an evaluation's mesh and problem cost, in this process once it has made one of each
    (the quickest of ``repeats``): the coarse section meshed anew and kept
    (:func:`gelsurf.geometry.reusing`), and the problem (its forms built and compiled) made on it."""
    from gelsurf import geometry
    from gelsurf.config import load_config
    from gelsurf.history import Constant
    from gelsurf.scenarios import drug_release as dr

    cfg = load_config(dr.SCHEMA, None, [])

    def quickest(make):
        times = []
        for _ in range(repeats + 1):  # the first one warms up
            started = time.perf_counter()
            made = make()
            times.append(time.perf_counter() - started)
        return min(times[1:]), made

    made, (mesh, symmetry) = quickest(lambda: dr.mesh_and_symmetry(cfg, "coarse"))
    with geometry.reusing({}):
        kept, _ = quickest(lambda: dr.mesh_and_symmetry(cfg, "coarse"))
    built, _ = quickest(lambda: dr.build_problem(cfg, mesh, symmetry, Constant(298.0)))
    return {"mesh_made_s": made, "mesh_kept_s": kept, "problem_built_s": built}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/design_recovery.json")
    parser.add_argument("--budget", type=int, default=40)
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        cold = target(folder)
        repeats = [[] for _ in DESIGNS]  # the designs in turn, so that a spell of others' load slows no design alone
        for k in range(args.repeats):
            for i, (method, jobs, start) in enumerate(DESIGNS):
                repeats[i].append(design(folder, f"d{i}-{k}", method, jobs, start, args.budget))
                print(json.dumps(repeats[i][-1]), flush=True)
        runs = [{**min(made, key=lambda r: r["wall_s"]), "wall_s_repeats": [r["wall_s"] for r in made]}
                for made in repeats]
    Path(args.out).write_text(json.dumps({"true": TRUE, "vary": VARY, "mesh": "coarse", "budget": args.budget,
                                          "repeats": args.repeats,
                                          "cores": os.cpu_count(), "cold_run": cold, "parts": parts(),
                                          "designs": runs},
                                         indent=1) + "\n")


if __name__ == "__main__":
    main()
