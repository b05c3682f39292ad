"""Scaling of one Newton iteration with the number of unknowns, both linear-solver paths.

    python benchmarks/scaling.py [--n 6,8,12,16,20,26,33] [--direct-max 12] [--threads]

The case is the coated cube of ``benchmarks/run.py`` "free_swelling_coated_cube" (the
free-swelling scenario with ``membrane.coated=true``: G = 10 kPa, chi = 0.2, lambda_o = 1.5,
1 mm cube, 1/8 by symmetry, a membrane h = 10 µm of the same gel on the three bath faces, bath
ramped to -50 J/mol over 0.1 L^2/c_v) on a structured mesh of n^3 boxes x 6 tets (instead of
Netgen's, so that the sizes are exact).  Each size, in a process of its own: the first
``--iterations`` Newton iterations (each with a fresh tangent) of the first backward-Euler step
(dt = 1e-3 L^2/c_v), then the wall seconds per Newton iteration split into tangent assembly, factorisation /
preconditioner set-up, solve and residual, GMRES iterations and fallbacks, and the peak RSS.
Writes benchmarks/results/scaling.json and docs/scaling.png (log-log, fitted exponents).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
FIT_MIN_DOFS = 1e4  # the exponents are fitted from here on (the range starts at 1e4)


def coated_cube(n, solver, L=1e-3):
    """(problem, tau): the coated cube on n^3 boxes with the given linear solver."""
    from gelsurf.body import BodyMaterial
    from gelsurf.boundary import Bath, Symmetry
    from gelsurf.equilibrium import bath_potential, reference_stretch
    from gelsurf.geometry import structured_box
    from gelsurf.history import Constant, Exponential
    from gelsurf.linear_poroelasticity import consolidation_coefficient
    from gelsurf.membrane import Membrane
    from gelsurf.problem import GelProblem

    G, chi, lo, omega, T, D = 1e4, 0.2, 1.5, 6e-5, 298.0, 1e-9
    props = dict(G=G, chi=chi, omega=omega, T=T)
    mu0 = bath_potential(lo, **props)
    tau = L**2 / consolidation_coefficient(lambda_o=lo, D=D, **props)
    faces = "xmax|ymax|zmax"
    membrane = Membrane(faces, Gs=G, lambda_so=reference_stretch(mu0, **props), h=1e-5, Ds=D, omega=omega,
                        chi_s=chi)
    bcs = [Symmetry("xmin", "x"), Symmetry("ymin", "y"), Symmetry("zmin", "z"),
           Bath(faces, Exponential(mu0, -50.0, 0.1 * tau))]
    problem = GelProblem(structured_box(L, L, L, n, n, n), BodyMaterial(G=G, lambda_o=lo, D=D, chi=chi), bcs,
                         temperature=Constant(T), mu_initial=mu0, membrane=membrane, solver=solver)
    return problem, tau


def measure(n, solver, newton_iterations, threads):
    import ngsolve as ng

    started = time.perf_counter()
    problem, tau = coated_cube(n, solver)
    setup = time.perf_counter() - started
    from gelsurf.newton import NewtonFailure

    problem.newton_options["max_iterations"] = newton_iterations
    tangent = problem.tangent  # a failed step replaces it
    t0 = time.perf_counter()
    with (ng.TaskManager() if threads > 1 else _null()):
        try:  # the first backward-Euler step, cut off after ``newton_iterations`` iterations
            iterations = problem.advance(1e-3 * tau)
        except NewtonFailure:
            iterations = newton_iterations
    assemblies = tangent.assemblies
    wall = time.perf_counter() - t0
    seconds = dict(tangent.seconds)
    linear = problem.linear_solver
    return {"n": n, "solver": linear.name, "threads": threads, "dofs": problem.space.ndof,
            "membrane_dofs": problem.space.components[2].ndof, "newton_iterations": iterations,
            "tangent_assemblies": assemblies, "setup_s": setup, "wall_s": wall, "split_s": seconds,
            "s_per_newton_iteration": wall / max(iterations, 1),
            "gmres_iterations": list(getattr(linear, "iterations", [])),
            "fallbacks": getattr(linear, "fallbacks", 0),
            "fallback_s": getattr(linear, "fallback_seconds", 0.0),
            "peak_memory_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


class _null:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def fit(points):
    """Exponent and prefactor of y = a x^k by least squares in log-log."""
    import numpy as np

    x, y = np.log([p[0] for p in points]), np.log([p[1] for p in points])
    if len(x) < 2:
        return None
    k, loga = np.polyfit(x, y, 1)
    return float(k), float(np.exp(loga))


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    for solver, marker in (("direct", "o"), ("iterative", "s")):
        pts = sorted((r["dofs"], r["s_per_newton_iteration"], r["peak_memory_MiB"]) for r in rows
                     if r["solver"] == solver and r["threads"] == 1)
        if not pts:
            continue
        for ax, col, what in ((ax1, 1, "s / Newton iteration"), (ax2, 2, "peak RSS [MiB]")):
            f = fit([(p[0], p[col]) for p in pts if p[0] >= FIT_MIN_DOFS])
            label = solver + (f" (exponent {f[0]:.2f} from 1e4 DOFs)" if f else "")
            ax.loglog([p[0] for p in pts], [p[col] for p in pts], marker + "-", label=label)
            ax.set_xlabel("DOFs")
            ax.set_ylabel(what)
            ax.grid(True, which="both", alpha=0.3)
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            ax.yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            ax.legend()
    ax1.set_title("coated cube: time per Newton iteration")
    ax2.set_title("peak memory")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", default="6,9,13,18,24", help="boxes per side, comma-separated")
    parser.add_argument("--direct-max", type=int, default=13, help="largest n for the direct path")
    parser.add_argument("--iterations", type=int, default=2, help="Newton iterations measured per size")
    parser.add_argument("--threads-n", type=int, default=0, help="n at which 1 vs 2 threads are compared (0: none)")
    parser.add_argument("--replot", action="store_true", help="only redraw docs/scaling.png from scaling.json")
    parser.add_argument("--one", nargs=3, metavar=("N", "SOLVER", "THREADS"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        n, solver, threads = int(args.one[0]), args.one[1], int(args.one[2])
        print(json.dumps(measure(n, solver, args.iterations, threads)), flush=True)
        return 0
    if args.replot:
        plot(json.loads((RESULTS / "scaling.json").read_text())["rows"], ROOT / "docs" / "scaling.png")
        return 0
    rows = []
    runs = [(n, s, 1) for n in map(int, args.n.split(",")) for s in ("direct", "iterative")
            if s == "iterative" or n <= args.direct_max]
    if args.threads_n:
        runs += [(args.threads_n, s, 2) for s in ("direct", "iterative")]
    for n, solver, threads in runs:
        env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
        out = subprocess.run([sys.executable, __file__, "--one", str(n), solver, str(threads), "--iterations",
                              str(args.iterations)], capture_output=True, text=True, env=env)
        if out.returncode != 0:
            print(f"n={n} {solver}: failed\n{out.stderr[-2000:]}", file=sys.stderr)
            continue
        row = json.loads(out.stdout.strip().splitlines()[-1])
        rows.append(row)
        print(f"n={n:3d} {solver:9s} threads={threads} dofs={row['dofs']:8d} its={row['newton_iterations']:3d} "
              f"s/it={row['s_per_newton_iteration']:.3f} gmres={row['gmres_iterations']} "
              f"fallbacks={row['fallbacks']} RSS={row['peak_memory_MiB']:.0f} MiB split={row['split_s']}", flush=True)
    fits = {}
    for solver in ("direct", "iterative"):
        pts = [r for r in rows if r["solver"] == solver and r["threads"] == 1 and r["dofs"] >= FIT_MIN_DOFS]
        t = fit([(r["dofs"], r["s_per_newton_iteration"]) for r in pts])
        m = fit([(r["dofs"], r["peak_memory_MiB"]) for r in pts])
        fits[solver] = {"time_exponent": t and t[0], "memory_exponent": m and m[0]}
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "scaling.json").write_text(json.dumps({"rows": rows, "fits": fits, "fit_min_dofs": FIT_MIN_DOFS,
                                                      "uptime": os.getloadavg()},
                                                     indent=1))
    plot(rows, ROOT / "docs" / "scaling.png")
    print(json.dumps(fits))
    return 0


if __name__ == "__main__":
    sys.exit(main())
