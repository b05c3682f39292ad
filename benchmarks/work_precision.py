"""Work-precision on the open peers' gel cube (docs/theory.md#work-precision): time against error,
gelsurf and the two peers side by side, in one run on one machine.

    PEER_REPO=<git dir of SolidMechanicsCoupledTheories/example_codes> \\
    FENICSX_REPO=<git dir of SolidMechanicsCoupledTheories/FEniCSx_codes> \\
        python benchmarks/work_precision.py [--peer N:DT ...] [--fenicsx-peer N:DT[:CELL] ...]
                                            [--gelsurf boxes=N,dt=S[,KEY=VALUE...] ...]
                                            [--reference BOXES:ORDER ...] [--reference-dt S]
                                            [--reference-grid DT0:GROWTH] [--space-from JSON]
                                            [--reference-from JSON] [--out docs/work_precision.json]

The three codes solve the same equations: the legacy-FEniCS peer's (GEL2_3d_swell.py, run
unchanged but for diagnostics by ../shared/peers/run_peer_gel2.sh; tetrahedra), the FEniCSx
peer's (GEL02_3d_swell.ipynb, the same authors' port, run by
../shared/peers/run_peer_fenicsx_gel02.sh; hexahedra as published, CELL=tetrahedron on request)
and gelsurf's ``benchmarks/gel2_cube.py --peer-model`` (gelsurf.compressible, mobility c D/RT C^-1).
``--peer`` or ``--fenicsx-peer`` without runs leaves that peer out (and its repository unneeded).
The error of a run is the largest relative error of V/L^3 and of the corner stretch over
t = 0.5, 1, ..., 3 h (a peer run whose grid misses a time is compared at the times it
has), against a reference: gelsurf's sdirk2 on the next-to-last of a sequence of ever more
accurate meshes and orders, on a grid of growing steps; its space error is bounded from the
sequence's distances at a fixed step, its time error from a run on twice its steps (see
:func:`reference_solution`), and the bound must be at least 10 times below the smallest
error it judges (``reference_ok``).  ``--space-from`` takes the sequence's histories, and
``--reference-from`` the whole reference, from an earlier output (they are gelsurf's
converged solution, not timings).  Every run is a separate process, timed two ways: whole
(``wall_s``: start-up, meshing and form compilation included) and its time-stepping loop alone
(``loop_s``, first step to last: the peers' ``loop_wall_s`` of their SUMMARY line, gelsurf's
``wall_time_s``, which excludes its ``setup_s``).  The peers' forms (FFC, FFCx) are compiled
once beforehand by a small run of each (their caches), which is not counted, and so are
gelsurf's native forms where a gelsurf run asks for them (kept by ccache where it is installed,
``apt-get install ccache``; without it every native run compiles its forms, about 25 s).

The JSON:

- ``reference``: times_h, volume_ratio, corner_stretch, how, mesh_error, time_error,
  error_bound, distances, runs, time_runs, command (:func:`reference_solution`);
- ``runs``: one a run, each with ``code`` ("peer": the legacy-FEniCS peer, "fenicsx-peer",
  "gelsurf"), ``settings`` (the peers': boxes, dt_s, steps, newton_iterations, and the FEniCSx
  peer's cell; gelsurf's: its options, dofs, steps, newton_iterations), ``command``, ``wall_s``,
  ``loop_s``, ``max_rel_error``, ``history``; gelsurf's also ``setup_s``, ``time_split_s`` (its
  loop's assembly, factorisation, solve, residual and other seconds) and
  ``other_ms_per_iteration`` (the loop's time outside those, per Newton iteration);
- ``speedups``: at each peer's published run present in the race (legacy 10^3, FEniCSx 5^3
  hexahedra, both 200 s steps), the fastest gelsurf run (least ``wall_s``) whose error is at
  most that run's, and the ratios peer/gelsurf of ``wall_s`` and of ``loop_s``
  (:func:`speedups`; gelsurf fields null where no gelsurf run is as accurate);
- ``reference_ok``, ``started``, ``machine``, ``command``.

Beside it a PNG: error against ``wall_s`` and against ``loop_s``, log-log.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PEERS = {"peer": "run_peer_gel2.sh", "fenicsx-peer": "run_peer_fenicsx_gel02.sh"}  # in ../shared/peers
PUBLISHED = {"peer": {"boxes": 10, "dt_s": 200.0}, "fenicsx-peer": {"boxes": 5, "dt_s": 200.0, "cell": "hexahedron"}}
TIMES_H = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0)
DIAG = re.compile(r"^DIAG t=([\d.]+) .*?stretch_corner=([\d.]+) vol_ratio=([\d.]+)", re.M)


def gelsurf_command(boxes, dt, scheme="sdirk2", order=2, tolerance=None, newton_tolerance=None, native=False,
                    growth=1.0, threads=None, out="OUT.json", quadrature=None):
    """argv (from the repository root) of one gelsurf run of the peer's equations."""
    argv = [sys.executable, "benchmarks/gel2_cube.py", "--peer-model", "--boxes", str(boxes), "--dt", f"{dt:g}",
            "--scheme", scheme, "--order", str(order), "--out", str(out)]
    argv += ["--dt-growth", f"{growth:g}"] if growth != 1.0 else []
    argv += ["--tolerance", f"{tolerance:g}"] if tolerance else []
    argv += ["--newton-tolerance", f"{newton_tolerance:g}"] if newton_tolerance else []
    argv += ["--threads", str(threads)] if threads else []
    argv += ["--integration-order", str(quadrature)] if quadrature else []
    return argv + (["--native-code"] if native else [])


def run_gelsurf(boxes, dt, scheme="sdirk2", order=2, tolerance=None, newton_tolerance=None, native=False, growth=1.0,
                threads=None, quadrature=None):
    """(record, history) of one gelsurf run, timed as a whole process."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run.json"
        argv = gelsurf_command(boxes, dt, scheme, order, tolerance, newton_tolerance, native, growth, threads, out,
                               quadrature)
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]))
        start = time.perf_counter()
        subprocess.run(argv, cwd=ROOT, env=env, check=True, capture_output=True, text=True)
        wall = time.perf_counter() - start
        result = json.loads(out.read_text())
    settings = {"boxes": boxes, "dt_s": dt, "dt_growth": growth, "scheme": scheme, "order": order,
                "time_tolerance": tolerance,
                "newton_tolerance": result["tolerance"], "integration_order": quadrature, "native_code": native,
                "threads": result["threads"],
                "dofs": result["dofs"],
                "steps": result["steps"], "newton_iterations": result["newton_iterations"]}
    command = [Path(argv[0]).name, *argv[1:]]
    command[command.index("--out") + 1] = f"work_precision_gelsurf_{boxes}_{dt:g}.json"
    split = result["time_split_s"]
    record = {"code": "gelsurf", "settings": settings, "command": command, "wall_s": wall,
              "loop_s": result["wall_time_s"], "setup_s": result["setup_s"], "time_split_s": split,
              "other_ms_per_iteration": 1e3 * split["other"] / max(result["newton_iterations"], 1)}
    return record, result["history"]


def peer_log(log):
    """(history at the report times, SUMMARY fields as strings, steps) of a peer runner's run.log:
    its DIAG lines (one a converged step) and its SUMMARY line."""
    rows = [(float(t), float(s), float(v)) for t, s, v in DIAG.findall(log)]
    t = np.array([r[0] for r in rows])
    keep = [(h, i) for h in TIMES_H for i in np.flatnonzero(np.abs(t - 3600 * h) < 1e-6)[:1]]
    history = {"times_h": [h for h, _ in keep], "volume_ratio": [rows[i][2] for _, i in keep],
               "corner_stretch": [rows[i][1] for _, i in keep]}
    summary = dict(item.split("=", 1) for item in re.search(r"^SUMMARY (.*)$", log, re.M).group(1).split())
    return history, summary, len(rows)


def run_peer(code, boxes, dt, repo, cell="hexahedron"):
    """(record, history) of one run of the peer ``code`` (a key of PEERS) through its runner, timed as a
    whole process; ``cell`` is the FEniCSx peer's.  A run that stops before 3 h (its Newton failed) is an error."""
    extra = {"WRITE_XDMF": "0"} if code == "peer" else {"CELL": cell, "WRITE": "0"}
    script = Path("..") / "shared" / "peers" / PEERS[code]
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, PEER_REPO=str(repo), DT=f"{dt:g}", WORKDIR=tmp, **extra)
        start = time.perf_counter()
        subprocess.run(["bash", str(ROOT / script), str(boxes)], env=env, check=True, capture_output=True, text=True)
        wall = time.perf_counter() - start
        history, summary, steps = peer_log((Path(tmp) / "run.log").read_text())
    if float(summary["final_t"]) < 3600 * TIMES_H[-1] - 1e-6:
        raise SystemExit(f"work_precision.py: {code} {boxes}^3 dt {dt:g} s stopped at t = {summary['final_t']} s")
    settings = {"boxes": boxes, "dt_s": dt, **({"cell": summary["cell"]} if code != "peer" else {}), "steps": steps,
                "newton_iterations": int(summary["newton_total"])}
    command = ["env", "PEER_REPO=<git dir>", f"DT={dt:g}", *(f"{k}={v}" for k, v in extra.items()), "bash",
               str(script), str(boxes)]
    return {"code": code, "settings": settings, "command": command, "wall_s": wall,
            "loop_s": float(summary["loop_wall_s"])}, history


def max_rel_error(history, reference):
    """Largest relative error of V/L^3 and of the corner stretch at the history's report times."""
    errors = []
    for h, v, s in zip(history["times_h"], history["volume_ratio"], history["corner_stretch"]):
        k = reference["times_h"].index(h)
        errors += [abs(v / reference["volume_ratio"][k] - 1), abs(s / reference["corner_stretch"][k] - 1)]
    return max(errors)


def reference_solution(meshes, dt, grid, space_runs=None):
    """The reference and its error bound, from gelsurf's sdirk2.

    Space: the runs on ``meshes`` (a list of (boxes, order), each more accurate than the one
    before) at the fixed step ``dt``, or the histories ``space_runs`` of such runs made
    before (a dict by mesh name, as this function returns them).  Their distances d_k
    contract by rho = d_(n-1)/d_n; the error of the next-to-last mesh is then below
    d_n rho/(rho - 1) (a geometric series; d_n if rho < 2 is not shown).  Time: on that
    next-to-last mesh, on the growing step grid ``grid``
    = (dt0, R) (gel2_cube's ``--dt --dt-growth``) and on the grid of twice its steps (2 dt0,
    1 + 2 (R - 1)); sdirk2 is of order 2, so the finer run's time error is a third of
    their distance.  The reference is the finer run of the time pair."""
    names = [f"{n}^3 P{order}" for n, order in meshes]
    if space_runs is None:
        space_runs = {name: run_gelsurf(n, dt, "sdirk2", order)[1] for name, (n, order) in zip(names, meshes)}
    distances = [max_rel_error(space_runs[a], space_runs[b]) for a, b in zip(names[:-1], names[1:])]
    rho = distances[-2] / distances[-1] if len(distances) > 1 else 0.0
    space = distances[-1] * (rho / (rho - 1) if rho >= 2 else 1.0)
    boxes, order = meshes[-2]
    dt0, growth = grid
    with ThreadPoolExecutor(2) as pool:  # not timed: the two runs side by side
        pair = [pool.submit(run_gelsurf, boxes, step, "sdirk2", order, growth=rate)
                for step, rate in ((dt0, growth), (2 * dt0, 1 + 2 * (growth - 1)))]
        (fine_record, fine), (_, coarse) = (job.result() for job in pair)
    time_error = max_rel_error(coarse, fine) / 3
    how = (f"gelsurf, the peer's equations, sdirk2, on {names[-2]} boxes, steps from {dt0:g} s growing by {growth:g}; "
           f"error bound = space ({space:.2g}: along {', '.join(names)} at dt = {dt:g} s the distances are "
           f"{', '.join(f'{d:.2g}' for d in distances)}, contracting by {rho:.2g}) + time ({time_error:.2g}: a third "
           f"of the distance from twice the steps)")
    return {"times_h": list(TIMES_H), "volume_ratio": fine["volume_ratio"], "corner_stretch": fine["corner_stretch"],
            "how": how, "mesh_error": space, "time_error": time_error, "error_bound": space + time_error,
            "distances": distances, "runs": space_runs, "time_runs": {"fine": fine, "coarse": coarse},
            "command": fine_record["command"]}


def speedups(runs):
    """At each peer's published run among ``runs`` (PUBLISHED), the fastest gelsurf run (least wall_s)
    whose error is at most the peer run's, and the ratios peer/gelsurf of wall_s and loop_s
    (gelsurf and the ratios null where no gelsurf run is as accurate)."""
    def brief(run):
        return {k: run[k] for k in ("code", "settings", "max_rel_error", "wall_s", "loop_s")}

    out = []
    for code, published in PUBLISHED.items():
        for peer in (r for r in runs if r["code"] == code
                     and all(r["settings"].get(k) == v for k, v in published.items())):
            rivals = [r for r in runs if r["code"] == "gelsurf" and r["max_rel_error"] <= peer["max_rel_error"]]
            best = min(rivals, key=lambda r: r["wall_s"], default=None)
            ratios = {f"{key[:-2]}_ratio": peer[key] / best[key] if best else None for key in ("wall_s", "loop_s")}
            out.append({"peer": brief(peer), "gelsurf": brief(best) if best else None, **ratios})
    return out


def _label(settings):
    """A run's settings, short: boxes, order or cell, step (growth), scheme, native."""
    s = settings
    label = f"{s['boxes']}³" + (f" P{s['order']}" if "order" in s else "") + (
        f" {s['cell'][:3]}" if "cell" in s else "") + f", {s['dt_s']:g} s"
    return label + (f"×{s['dt_growth']:g}ⁿ" if s.get("dt_growth", 1) != 1 else "") + (
        f", {s['scheme']}" if "scheme" in s else "") + (f", Q{s['integration_order']}" if s.get("integration_order")
                                                         else "") + (", native" if s.get("native_code") else "")


def plot(result, path):
    """Error against wall time and against loop time, log-log: every run a marker, each code's best
    error so far as a line (its work-precision front).  An error below the reference's bound is not
    resolved: drawn at the bound, as a downward triangle."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    bound = result["reference"]["error_bound"]
    fig, axes = plt.subplots(1, 2, figsize=(13.0, 5.2), sharey=True)
    codes = (("peer", "legacy-FEniCS peer", "s", "C0"), ("fenicsx-peer", "FEniCSx peer", "D", "C2"),
             ("gelsurf", "gelsurf", "o", "C1"))
    for ax, key, what in zip(axes, ("wall_s", "loop_s"), ("whole process", "time-stepping loop alone")):
        for code, name, marker, color in codes:
            runs = sorted((r for r in result["runs"] if r["code"] == code), key=lambda r: r[key])
            if not runs:
                continue
            times = [r[key] for r in runs]
            errors = [max(r["max_rel_error"], bound) for r in runs]
            ax.step(times, np.minimum.accumulate(errors), where="post", color=color, alpha=0.6,
                    label=f"{name}: best error so far")
            for k, (r, x, error) in enumerate(zip(runs, times, errors)):
                ax.plot(x, error, "v" if r["max_rel_error"] < bound else marker, color=color, ms=6)
                ax.annotate(_label(r["settings"]), (x, error), fontsize=6, xytext=(4, 2 - 8 * (k % 3)),
                            textcoords="offset points", color=color)
        ax.axhline(bound, color="gray", ls=":", label="reference's error bound")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"{key} (s): {what}, each run its own process")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("largest relative error of V/L³, corner stretch (0.5–3 h)")
    fig.suptitle("gel cube of the peers (GEL2_3d_swell.py, GEL02_3d_swell.ipynb), their equations: work–precision")
    fig.tight_layout()
    fig.savefig(path, dpi=130)


def _relative(argv):
    """``argv`` with paths inside the repository written relative to it (no machine's paths in the JSON)."""
    out = []
    for arg in argv:
        path = Path(arg)
        out.append(str(path.resolve().relative_to(ROOT)) if path.is_absolute() and ROOT in path.resolve().parents
                   else arg)
    return out


def _specs(texts, kinds):
    return [tuple(kind(v) if v != "" else None for kind, v in zip(kinds, text.split(":"))) for text in texts]


RUN_KEYS = {"boxes": int, "dt": float, "growth": float, "scheme": str, "order": int, "tolerance": float,
             "newton_tolerance": float, "threads": int, "quadrature": int}


def _gelsurf_spec(text):
    """``boxes=N,dt=S[,growth=R][,scheme=sdirk2|euler][,order=P][,tolerance=TOL][,newton_tolerance=TOL][,threads=N]
    [,quadrature=Q][,native]``
    -> run_gelsurf's keyword arguments (scheme sdirk2 and order 2 unless given)."""
    spec = {"scheme": "sdirk2", "order": 2}
    for item in text.split(","):
        key, _, value = item.partition("=")
        if key == "native" and not value:
            spec["native"] = True
        elif key in RUN_KEYS and value:
            spec[key] = RUN_KEYS[key](value)
        else:
            raise SystemExit(f"work_precision.py: gelsurf run {text!r}: {item!r} is not one of "
                             f"{', '.join(f'{k}=...' for k in RUN_KEYS)}, native")
    if "boxes" not in spec or "dt" not in spec:
        raise SystemExit(f"work_precision.py: gelsurf run {text!r}: give boxes= and dt=")
    return spec


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--peer", nargs="*", default=["3:200", "5:200", "8:200", "10:200", "5:100"],
                        help="legacy-FEniCS peer runs N:DT")
    parser.add_argument("--fenicsx-peer", nargs="*", default=["5:200"],
                        help="FEniCSx peer runs N:DT[:CELL] (CELL hexahedron, as published, or tetrahedron)")
    parser.add_argument("--gelsurf", nargs="*", default=["boxes=2,dt=100,growth=1.05,order=3,newton_tolerance=1e-5",
                                                         "boxes=3,dt=100,growth=1.05,order=3,newton_tolerance=1e-5"],
                        help="gelsurf runs, each boxes=N,dt=S[,growth=R][,scheme=sdirk2|euler][,order=P]"
                             "[,tolerance=TOL][,newton_tolerance=TOL][,threads=N][,quadrature=Q][,native]")
    parser.add_argument("--reference", nargs="*", default=["2:4", "3:4", "4:4"],
                        help="the reference's space sequence BOXES:ORDER, each more accurate than the one before")
    parser.add_argument("--reference-dt", type=float, default=100.0, help="their sdirk2 step (s)")
    parser.add_argument("--reference-grid", default="5:1.025",
                        help="DT0:GROWTH, the step grid of the reference run on the next-to-last mesh (and twice it)")
    parser.add_argument("--space-from", type=Path,
                        help="take the space sequence's histories from this earlier output instead of running them")
    parser.add_argument("--reference-from", type=Path,
                        help="take the whole reference of this earlier output instead of computing it")
    parser.add_argument("--peer-repo", default=os.environ.get("PEER_REPO"),
                        help="git dir of the legacy peer's repository (SolidMechanicsCoupledTheories/example_codes)")
    parser.add_argument("--fenicsx-repo", default=os.environ.get("FENICSX_REPO"),
                        help="git dir of the FEniCSx peer's repository (SolidMechanicsCoupledTheories/FEniCSx_codes)")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "work_precision.json")
    args = parser.parse_args(argv)
    if args.peer and not args.peer_repo:
        parser.error("the peer runs need --peer-repo or PEER_REPO "
                     "(the fetched SolidMechanicsCoupledTheories/example_codes)")
    if args.fenicsx_peer and not args.fenicsx_repo:
        parser.error("the FEniCSx peer runs need --fenicsx-repo or FENICSX_REPO "
                     "(the fetched SolidMechanicsCoupledTheories/FEniCSx_codes)")
    if any(text.count(":") > 1 and text.rsplit(":", 1)[1] not in ("hexahedron", "tetrahedron")
           for text in args.fenicsx_peer):
        parser.error(f"--fenicsx-peer {' '.join(args.fenicsx_peer)}: CELL is hexahedron or tetrahedron")
    started = time.strftime("%Y-%m-%d %H:%M")
    if args.reference_from:
        reference = json.loads(args.reference_from.read_text())["reference"]
    else:
        meshes = [tuple(int(v) for v in text.split(":")) for text in args.reference]
        grid = tuple(float(v) for v in args.reference_grid.split(":"))
        space_runs = json.loads(args.space_from.read_text())["reference"]["runs"] if args.space_from else None
        print(f"reference: {meshes} (boxes, order), dt {args.reference_dt:g} s; grid {grid}", file=sys.stderr,
              flush=True)
        reference = reference_solution(meshes, args.reference_dt, grid, space_runs)
    print(f"reference error bound {reference['error_bound']:.3g}", file=sys.stderr, flush=True)
    runs = []
    fenicsx = [(*spec, "hexahedron")[:3] for spec in _specs(args.fenicsx_peer, (int, float, str))]
    if args.peer:  # FEniCS and FEniCSx compile their forms on first use: warm their caches, uncounted
        run_peer("peer", 2, 3600.0, args.peer_repo)
    for cell in sorted({cell for _, _, cell in fenicsx}):
        run_peer("fenicsx-peer", 2, 3600.0, args.fenicsx_repo, cell)
    if any(_gelsurf_spec(text).get("native") for text in args.gelsurf):  # the same for gelsurf's native code,
        run_gelsurf(1, 3600.0, scheme="euler", native=True)  # kept by ccache where it is installed
    peers = [("peer", n, dt, args.peer_repo) for n, dt in _specs(args.peer, (int, float))]
    for code, boxes, dt, *rest in peers + [("fenicsx-peer", n, dt, args.fenicsx_repo, c) for n, dt, c in fenicsx]:
        record, history = run_peer(code, boxes, dt, *rest)
        runs.append({**record, "max_rel_error": max_rel_error(history, reference), "history": history})
        print(f"{code} {boxes}^3 dt {dt:g}: {record['wall_s']:.1f} s (loop {record['loop_s']:.1f} s), "
              f"error {runs[-1]['max_rel_error']:.3g}", file=sys.stderr, flush=True)
    for text in args.gelsurf:
        record, history = run_gelsurf(**_gelsurf_spec(text))
        runs.append({**record, "max_rel_error": max_rel_error(history, reference), "history": history})
        print(f"gelsurf {text}: {record['wall_s']:.1f} s (loop {record['loop_s']:.1f} s), "
              f"error {runs[-1]['max_rel_error']:.3g}", file=sys.stderr, flush=True)
    judged = min(r["max_rel_error"] for r in runs) if runs else float("nan")
    result = {"reference": reference, "runs": runs, "speedups": speedups(runs), "started": started,
              "reference_ok": reference["error_bound"] <= 0.1 * judged,
              "machine": f"{platform.machine()} {os.cpu_count()} cores, Python {platform.python_version()}",
              "command": ["python", "benchmarks/work_precision.py",
                          *_relative(argv if argv is not None else sys.argv[1:])]}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    if runs:
        plot(result, args.out.with_suffix(".png"))
    print(json.dumps({"runs": [{k: r[k] for k in ("code", "settings", "wall_s", "loop_s", "max_rel_error")}
                               for r in runs], "speedups": result["speedups"]}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
