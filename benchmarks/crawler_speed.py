"""The crawler's advance per cycle and per hour against its cycle period (docs/design.md):

    python benchmarks/crawler_speed.py [--out docs/crawler_speed.json] [--mesh coarse] [--count 2]

Each period is a ``gelsurf run crawler`` of ``--count`` cycles (the ratchet, membrane model);
the advance is the last cycle's, the speed that advance over the period.  The JSON records, per
period, the advance of every cycle, the speed and the wall time; docs/crawler_speed.png shows them.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PERIODS_S = [60.0, 600.0, 3600.0, 3.6e4, 3.6e5, 4e6, 4e7, 4e8, 4e9]


def run(folder, period, mesh, count):
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m", "gelsurf", "run", "crawler", "--mesh", mesh, "--out", str(folder),
                    f"--set=cycle.period={period!r}", f"--set=cycle.count={count}"], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    summary = json.loads((folder / "summary.json").read_text())
    advance = summary["advance_per_cycle_mm"]
    return {"period_s": period, "advances_mm": summary["advances_mm"], "advance_per_cycle_mm": advance,
            "speed_mm_per_h": advance / (period / 3600), "wall_s": time.perf_counter() - started}


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    periods = [r["period_s"] for r in rows]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 3.8))
    ax.semilogx(periods, [r["advance_per_cycle_mm"] for r in rows], "o-")
    ax.set_xlabel("cycle period [s]")
    ax.set_ylabel("advance per cycle [mm]")
    bx.loglog(periods, [r["speed_mm_per_h"] for r in rows], "o-")
    bx.set_xlabel("cycle period [s]")
    bx.set_ylabel("speed [mm/h]")
    for axis in (ax, bx):
        axis.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/crawler_speed.json")
    parser.add_argument("--mesh", default="coarse")
    parser.add_argument("--count", type=int, default=2)
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, period in enumerate(PERIODS_S):
            rows.append(run(Path(tmp) / f"p{i}", period, args.mesh, args.count))
            print(json.dumps(rows[-1]), flush=True)
    out = Path(args.out)
    out.write_text(json.dumps({"mesh": args.mesh, "cycles": args.count, "model": "membrane, ratchet",
                               "runs": rows}, indent=1) + "\n")
    plot(rows, out.with_suffix(".png"))


if __name__ == "__main__":
    main()
