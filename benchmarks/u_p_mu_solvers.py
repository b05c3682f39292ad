"""The u–p–mu formulation's iterative solver (``gelsurf.amg_blocks.BlockAMG``) against its direct
solve, end to end, across mesh sizes and bulk stiffnesses: the swelling transient of
``u_p_mu_blocks.py`` (the bare 1/8 cube on n^3 boxes, P2, its bath lowered to half the reference
potential), three backward-Euler steps of tau/100, each case in a process of its own.

Recorded per case: the wall time of the steps, Newton's iterations and fresh tangents, GMRES's
iterations per solve (to 1e-10 of the residual), fallbacks to a factorisation, the peak resident
memory of the process, and the swelling stretch (V/V0)^(1/3) at the end, which both solvers must
give alike.

    python benchmarks/u_p_mu_solvers.py [--boxes 4 8 12 16] [--ratios 556] [--direct-max 16]
        [--out docs/u_p_mu_solvers.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from u_p_mu_blocks import CHI, LO, OMEGA, D, L, T, shear_modulus, stiffness_ratio  # noqa: E402


def case(n, ratio, solver):
    """One transient in this process; its record."""
    import ngsolve as ng

    from gelsurf.body import BodyMaterial
    from gelsurf.boundary import Bath, Symmetry
    from gelsurf.equilibrium import bath_potential
    from gelsurf.geometry import structured_box
    from gelsurf.history import Exponential
    from gelsurf.linear_poroelasticity import consolidation_coefficient
    from gelsurf.problem import GelProblem
    from gelsurf.stepping import StepControl, integrate

    ng.SetNumThreads(1)
    G = shear_modulus(ratio)
    mu0 = bath_potential(LO, G=G, chi=CHI, omega=OMEGA, T=T)
    tau = L**2 / consolidation_coefficient(G=G, chi=CHI, lambda_o=LO, omega=OMEGA, T=T, D=D)
    problem = GelProblem(structured_box(L, L, L, n, n, n), BodyMaterial(G=G, lambda_o=LO, D=D, chi=CHI),
                         [Symmetry("xmin", "x"), Symmetry("ymin", "y"), Symmetry("zmin", "z"),
                          Bath("xmax|ymax|zmax", Exponential(mu0, mu0 / 2, 0.02 * tau))],
                         formulation="u-p-mu", solver=solver)
    start = time.perf_counter()
    stats = integrate(problem, 0.03 * tau, StepControl(dt_initial=0.01 * tau, dt_max=0.01 * tau))
    wall = time.perf_counter() - start
    linear = problem.linear_solver
    iterations = list(getattr(linear, "iterations", []))
    return {"boxes": n, "solver": solver, "stiffness_ratio": stiffness_ratio(G), "G_Pa": G,
            "dofs": problem.space.ndof, "coupling_dofs": int(sum(problem.space.FreeDofs(True))),
            "steps": stats.steps, "newton_iterations": stats.newton_iterations, "wall_s": wall,
            "gmres_iterations": iterations, "gmres_mean": float(np.mean(iterations)) if iterations else None,
            "fallbacks": getattr(linear, "fallbacks", 0),
            "peak_rss_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "stretch": (problem.volume() / L**3) ** (1 / 3)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--boxes", type=int, nargs="+", default=[4, 8, 12, 16])
    parser.add_argument("--ratios", type=float, nargs="+", default=[556.0])
    parser.add_argument("--direct-max", type=int, default=16, help="the largest n solved directly too")
    parser.add_argument("--out", default="docs/u_p_mu_solvers.json")
    parser.add_argument("--case", nargs=3, help=argparse.SUPPRESS)  # n ratio solver: one case, its JSON on stdout
    args = parser.parse_args(argv)
    if args.case:
        print(json.dumps(case(int(args.case[0]), float(args.case[1]), args.case[2])))
        return
    cases = []
    for ratio in args.ratios:
        for n in args.boxes:
            for solver in ("iterative", "direct") if n <= args.direct_max else ("iterative",):
                out = subprocess.run([sys.executable, __file__, "--case", str(n), str(ratio), solver],
                                     check=True, capture_output=True, text=True).stdout
                record = json.loads(out.splitlines()[-1])
                cases.append(record)
                print(json.dumps({k: v for k, v in record.items() if k != "gmres_iterations"}), flush=True)
    command = ["python", "benchmarks/u_p_mu_solvers.py", *(argv if argv is not None else sys.argv[1:])]
    Path(args.out).write_text(json.dumps({"command": command, "machine": {
        "processor": platform.processor() or platform.machine(), "python": platform.python_version(),
        "threads": 1}, "cases": cases}, indent=1) + "\n")


if __name__ == "__main__":
    main()
