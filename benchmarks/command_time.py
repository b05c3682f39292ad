"""Whole-command wall time of ``gelsurf`` commands, as a user waits for them (start-up, meshing,
the run, its files and figures, the interpreter's exit).

    python benchmarks/command_time.py [--repeat 3] [--out FILE.json] -- run drug-release [--mesh coarse ...]

Each repeat is its own process (``python -m gelsurf ARGS --out TMP --force``), timed whole; its
user and system CPU time come from ``resource.getrusage(RUSAGE_CHILDREN)``, so that a busy
machine shows as wall time above CPU time.  The JSON holds every repeat (wall_s, cpu_s, the
run's own ``solve_wall_time_s`` and ``timings.json`` split), the machine and the load average
before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def timed_run(args):
    """One whole ``python -m gelsurf ARGS --out TMP --force``: its record."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "gelsurf", *args, "--out", str(out), "--force"],
                              capture_output=True, text=True)
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if proc.returncode != 0:
            raise SystemExit(f"command_time.py: gelsurf {' '.join(args)} failed:\n{proc.stderr[-2000:]}")
        summary = json.loads((out / "summary.json").read_text())
        timings = out / "timings.json"
        split = json.loads(timings.read_text())["time_split_s"] if timings.exists() else None
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu, "solve_wall_time_s": summary.get("solve_wall_time_s"),
            "time_split_s": split, "steps": summary.get("steps"), "newton_iterations": summary.get("newton_iterations")}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3, help="processes, one after the other")
    parser.add_argument("--out", type=Path, help="JSON file (default: print only)")
    parser.add_argument("command", nargs=argparse.REMAINDER, help="-- then gelsurf's arguments, without --out")
    args = parser.parse_args(argv)
    command = [a for a in args.command if a != "--"]
    if not command:
        parser.error("give the gelsurf command after --, e.g. -- run drug-release")
    load_before = os.getloadavg()
    runs = [timed_run(command) for _ in range(args.repeat)]
    result = {"command": ["gelsurf", *command], "runs": runs, "wall_s_min": min(r["wall_s"] for r in runs),
              "cpu_s_min": min(r["cpu_s"] for r in runs), "load_average_before": load_before,
              "load_average_after": os.getloadavg(), "started": time.strftime("%Y-%m-%d %H:%M"),
              "machine": f"{platform.machine()} {os.cpu_count()} cores, Python {platform.python_version()}"}
    if args.out:
        args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps({k: result[k] for k in ("command", "wall_s_min", "cpu_s_min", "load_average_before",
                                              "load_average_after")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
