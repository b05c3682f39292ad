"""Memory and time per rank of the distributed solves: the coated cube of
benchmarks/mpi_smoke.py (1/8 cube, membrane on the bath faces) with ``--divisions`` elements
along an edge, ``--steps`` backward-Euler steps of 1e-3 tau (cut where Newton fails), factorised by MUMPS through PETSc
(``solver="petsc-mumps"``), on 1, 2, 3, ... ranks; with ``--solver petsc-iterative`` the bare cube in
the u–p–mu formulation, solved by GMRES with PETSc's PCFIELDSPLIT and GAMG (gelsurf.petsc_blocks).

    python benchmarks/petsc_ranks.py [--divisions 14] [--steps 2] [--ranks 1 2 3] [--solver petsc-mumps]
        [--out FILE]

Needs the PETSc route (docs/mpi.md, ``make test-petsc`` builds it: Debian's PETSc and Open MPI).
Each rank count runs in its own ``mpiexec -n N`` (1: no launcher), so that peak memory is that
run's own.  Recorded per rank: peak resident memory (max RSS, MiB), the largest memory MUMPS
allocated for one factorisation (its INFO(16), MB), the elements it holds, and the time split of
the steps (assembly, factorisation, back-substitution, residual).  Rank 0 generates the mesh
and distributes it (NGSolve keeps no elements on rank 0), so its peak holds the whole mesh
once; MUMPS uses every rank of the communicator for the factorisation, rank 0 included.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

import ngsolve as ng

sys.path.insert(0, str(Path(__file__).resolve().parent))
import mpi_smoke  # noqa: E402  (the coated cube: geometry and problem)

from gelsurf import parallel  # noqa: E402
from gelsurf.output import write_json  # noqa: E402
from gelsurf.stepping import RunStats, StepControl, integrate, time_split  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "docs" / "petsc_ranks.json"


def one_run(divisions, steps, solver):
    """This process's part of one run (under mpiexec, or alone): a dict per rank, on rank 0."""
    started = time.perf_counter()
    mesh = parallel.mesh(lambda: mpi_smoke.cube_geometry().GenerateMesh(maxh=mpi_smoke.L / divisions))
    if solver == "petsc-mumps":
        problem, tau = mpi_smoke.coated_cube(mesh, solver=solver)
    else:  # the bare cube in u-p-mu, whose iterative path takes no membranes
        mu0, tau = mpi_smoke.bath_and_time()
        problem = mpi_smoke.make_problem(mesh, False, mu0, -50.0, 0.1 * tau, solver=solver, formulation="u-p-mu")
    setup = time.perf_counter() - started
    stats = RunStats()  # one thread per rank; steps cut where Newton fails (the bath's first jump)
    integrate(problem, steps * 1e-3 * tau, StepControl(dt_initial=1e-3 * tau, growth=1.0), stats=stats)
    wall = time.perf_counter() - started
    mine = {"elements": mesh.ne, "peak_memory_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "mumps_factor_MB": getattr(problem.linear_solver, "factor_MB", None), "setup_s": setup, "wall_s": wall,
            "time_split_s": {k: v for k, v in time_split(wall, stats).items() if k != "by_rank"}}
    every = parallel.gather(mine)
    return {"ranks": parallel.ranks(), "dofs": problem.space.ndofglobal, "steps": stats.steps,
            "rejected_steps": stats.rejected, "newton_iterations": stats.newton_iterations,
            "factorisations": getattr(problem.linear_solver, "factorisations", None),
            "gmres_iterations": getattr(problem.linear_solver, "iterations", None), "volume_m3": problem.volume(),
            "by_rank": every}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--divisions", type=int, default=14, help="elements along an edge: maxh = L / divisions")
    parser.add_argument("--steps", type=int, default=2, help="backward-Euler steps of 1e-3 tau")
    parser.add_argument("--ranks", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--solver", choices=["petsc-mumps", "petsc-iterative"], default="petsc-mumps")
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--one", action="store_true", help=argparse.SUPPRESS)  # a run of its own (internal)
    args = parser.parse_args(argv)
    if args.one:
        result = one_run(args.divisions, args.steps, args.solver)
        if parallel.is_root():
            print("RESULT " + json.dumps(result), flush=True)
        return 0
    runs = []
    for ranks in args.ranks:
        command = [sys.executable, __file__, "--one", "--divisions", str(args.divisions), "--steps", str(args.steps),
                   "--solver", args.solver]
        launcher = ["mpiexec", "-n", str(ranks)] if ranks > 1 else []
        started = time.perf_counter()
        proc = subprocess.run(launcher + command, capture_output=True, text=True,
                              env=dict(os.environ, OMP_NUM_THREADS="1"))
        if proc.returncode != 0:
            sys.exit(f"petsc_ranks: the run on {ranks} ranks failed:\n{proc.stderr[-3000:]}")
        line = next(out for out in proc.stdout.splitlines() if out.startswith("RESULT "))
        runs.append(dict(json.loads(line[7:]), command_wall_s=time.perf_counter() - started))
        print(json.dumps({k: v for k, v in runs[-1].items() if k != "by_rank"}), flush=True)
        for k, rank in enumerate(runs[-1]["by_rank"]):
            print(f"  rank {k}: {rank['elements']} elements, peak {rank['peak_memory_MiB']:.0f} MiB, "
                  f"MUMPS factor {rank['mumps_factor_MB']} MB, split {rank['time_split_s']}", flush=True)
    case = "coated cube" if args.solver == "petsc-mumps" else "bare cube, u-p-mu"
    write_json(args.out, {"case": f"{case} (benchmarks/mpi_smoke.py), {args.solver}", "divisions": args.divisions,
                          "steps": args.steps, "machine": f"{platform.machine()} {os.cpu_count()} cores, "
                          f"Python {platform.python_version()}, NGSolve {ng.__version__}", "runs": runs,
                          "command": ["python", "benchmarks/petsc_ranks.py", "--divisions", str(args.divisions),
                                      "--steps", str(args.steps), "--ranks", *map(str, args.ranks),
                                      "--solver", args.solver]})
    return 0


if __name__ == "__main__":
    sys.exit(main())
