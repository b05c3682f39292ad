"""What the coated layer can absorb: uptake fraction f against supply time tau (docs/spreading.md):

    python benchmarks/spreading_map.py [--out docs/spreading_map.json] [--mesh default] [--jobs 2] [--replot]

For each tau one ``gelsurf run spreading --set supply.duration=TAU --sweep
supply.uptake_fraction=...`` (Ds = D, axisymmetric), ``--jobs`` of them side by side.  Each
point is "runs" (to tau, status complete) or "stalls" (status failed: the supply outran
absorption), with J_max at tau or at the stall.  The JSON holds the points and the
consolidation estimate; docs/spreading_map.png draws them (``--replot``: from the JSON as it is).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

TAUS_S = [0.1, 1.0, 10.0, 100.0, 1000.0, 10000.0]
FRACTIONS = [1e-4, 5e-4, 0.002, 0.01, 0.04, 0.125]
# The consolidation estimate (docs/spreading.md): the supply f V / (pi a^2 tau) of liquid fills a
# laterally confined skin of depth sqrt(D0 J tau) (its consolidation coefficient grows as D0 J)
# swollen to J, so J is reached at t = tau by f = (pi a^2 / V) sqrt(J^3 D0 tau), while that
# depth is below the thickness H.
D0 = 3e-14  # m^2/s, c_v per unit J under confinement
J_LINES = (2.0, 10.0, 50.0)
A, V, H = 10e-6, (100e-6) ** 2 * 12.5e-6, 12.5e-6


def estimate(tau, j):
    """The uptake fraction whose skin reaches J = j at t = tau by the consolidation estimate."""
    return math.pi * A**2 / V * math.sqrt(j**3 * D0 * tau)


def sweep(folder, tau, mesh):
    command = ["gelsurf", "run", "spreading", "--mesh", mesh, "--set=membrane.Ds_over_D=1",
               f"--set=supply.duration={tau!r}", "--sweep=supply.uptake_fraction=" + ",".join(map(repr, FRACTIONS))]
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-m"] + command + ["--out", str(folder)],
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - started
    if done.returncode not in (0, 2):  # 2: some fractions stalled, which is what the map is for
        raise SystemExit(f"{' '.join(command)} exited {done.returncode}")
    points = []
    for f in FRACTIONS:
        summary = json.loads((folder / f"supply.uptake_fraction={f!r}" / "summary.json").read_text())
        runs = summary["status"] == "complete"
        points.append({"tau_s": tau, "uptake_fraction": f, "outcome": "runs" if runs else "stalls",
                       "J_max": summary["J_max"], "stopped_at_s": None if runs else summary["stopped_at_s"],
                       "uptake_over_V": summary["uptake_over_V"],
                       "membrane_share": summary.get("membrane_share")})
    return {"command": command, "wall_s": wall, "points": points}


def plot(data, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.4, 4.6))
    points = [p for s in data["sweeps"] for p in s["points"]]
    for outcome, marker, colour in (("runs", "o", "tab:blue"), ("stalls", "x", "tab:red")):
        chosen = [p for p in points if p["outcome"] == outcome]
        ax.scatter([p["tau_s"] for p in chosen], [p["uptake_fraction"] for p in chosen], marker=marker, c=colour,
                   s=60, label=f"{outcome} to τ" if outcome == "runs" else "stalls")
    for p in points:
        ax.annotate(f"{p['J_max']:.3g}", (p["tau_s"], p["uptake_fraction"]), textcoords="offset points",
                    xytext=(6, 4), fontsize=7)
    for j, style in zip(J_LINES, (":", "--", "-.")):
        taus = [min(TAUS_S) / 2, H**2 / (D0 * j)]  # up to where the skin reaches the bottom
        ax.plot(taus, [estimate(t, j) for t in taus], "k" + style, lw=1, label=f"estimate: J = {j:g} at τ")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_ylim(min(FRACTIONS) / 2, 1.0)
    ax.set_xlabel("supply time τ [s]")
    ax.set_ylabel("uptake fraction f (of V)")
    ax.set_title("spreading, Ds = D: labels are J_max (at τ or at the stall)", fontsize=9)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1))
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/spreading_map.json")
    parser.add_argument("--mesh", default="default")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--replot", action="store_true", help="redraw the PNG from the JSON, without runs")
    args = parser.parse_args()
    out = Path(args.out)
    if args.replot:
        plot(json.loads(out.read_text()), out.with_suffix(".png"))
        return
    with tempfile.TemporaryDirectory() as tmp, ThreadPoolExecutor(args.jobs) as pool:
        sweeps = list(pool.map(lambda k: sweep(Path(tmp) / f"tau{k}", TAUS_S[k], args.mesh), range(len(TAUS_S))))
    data = {"mesh": args.mesh, "Ds_over_D": 1, "model": "axisymmetric", "fractions": FRACTIONS, "taus_s": TAUS_S,
            "estimate": {"how": "f = (pi a^2 / V) sqrt(J^3 D0 tau), the skin of the consolidation estimate at J, "
                                "drawn while sqrt(D0 J tau) < H", "D0_m2_s": D0, "J": list(J_LINES)},
            "sweeps": sweeps}
    out.write_text(json.dumps(data, indent=1) + "\n")
    plot(data, out.with_suffix(".png"))


if __name__ == "__main__":
    main()
