"""Is a distributed factorisation reproducible (can a resume on several ranks be bit for bit)?
The coated cube's tangent (benchmarks/mpi_smoke.py, one step of 1e-3 tau into its swelling), on
as many ranks as mpiexec starts, is factorised and solved several times in one run by gelsurf's
``PetscMumps`` (the same matrix and right-hand side, bit for bit), with each of PETSc's
distributed direct packages and options (set through PETSc's options database, as
``PETSC_OPTIONS`` would).  Recorded per variant: how many bitwise distinct solutions the solves gave
(over all ranks), their largest difference from the first relative to its largest entry, and
each solve's relative residual.

    mpiexec -n 3 python benchmarks/petsc_determinism.py [--divisions 6] [--solves 6] [--out FILE]

Needs the PETSc route (docs/mpi.md, ``make test-petsc`` builds it).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import platform
import sys
from pathlib import Path

import ngsolve as ng
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import mpi_smoke  # noqa: E402  (the coated cube: geometry and problem)

from gelsurf import parallel  # noqa: E402
from gelsurf.output import write_json  # noqa: E402
from gelsurf.solvers import PetscMumps  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "docs" / "petsc_determinism.json"
VARIANTS = {
    "mumps": {},
    "mumps, sequential analysis, METIS": {"mat_mumps_icntl_28": "1", "mat_mumps_icntl_7": "5"},
    "superlu_dist": {"pc_factor_mat_solver_type": "superlu_dist"},
    "superlu_dist, MMD ordering, serial symbolic, no refinement": {
        "pc_factor_mat_solver_type": "superlu_dist", "mat_superlu_dist_colperm": "MMD_AT_PLUS_A",
        "mat_superlu_dist_parsymbfact": "0", "mat_superlu_dist_iterrefine": "0", "mat_superlu_dist_equil": "0"},
}


def repeated_solves(K, r, free, options, times):
    """(distinct solutions, largest difference from the first relative to its largest entry,
    relative residuals) of ``times`` factorisations and solves of ``K x = r`` with PETSc options
    ``options``."""
    from petsc4py import PETSc

    database = PETSc.Options()
    for key, value in options.items():
        database[key] = value
    fixed = ~np.array(free, dtype=bool)
    rhs = r.CreateVector()
    rhs.data = r
    rhs.FV().NumPy()[fixed] = 0
    solver, solutions, residuals = PetscMumps(), [], []
    for _ in range(times):
        x, check = r.CreateVector(), r.CreateVector()
        x.data = solver.factor(K, free) * r
        check.data = r - K * x
        check.FV().NumPy()[fixed] = 0  # a DISTRIBUTED vector: each rank zeroes its own parts
        residuals.append(ng.Norm(check) / ng.Norm(rhs))
        solutions.append(x.FV().NumPy().copy())
    solver.release()
    for key in options:
        database.delValue(key)
    fingerprints = {"".join(parallel.gather(hashlib.sha1(x.tobytes()).hexdigest())) for x in solutions}
    largest = parallel.maximum(float(np.abs(solutions[0]).max(initial=0)))
    difference = max(parallel.maximum(float(np.abs(x - solutions[0]).max(initial=0))) for x in solutions) / largest
    return len(fingerprints), difference, residuals


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--divisions", type=int, default=6, help="elements along an edge: maxh = L / divisions")
    parser.add_argument("--solves", type=int, default=6, help="factorisations and solves per variant")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    mesh = parallel.mesh(lambda: mpi_smoke.cube_geometry().GenerateMesh(maxh=mpi_smoke.L / args.divisions))
    problem, tau = mpi_smoke.coated_cube(mesh, solver="petsc-mumps")
    problem.advance(1e-3 * tau)
    r = problem.linearise_step(1e-3 * tau)
    rows = []
    for name, options in VARIANTS.items():
        distinct, difference, residuals = repeated_solves(problem.form.mat, r, problem.freedofs(), options,
                                                          args.solves)
        rows.append({"variant": name, "petsc_options": options, "solves": args.solves, "distinct_solutions": distinct,
                     "largest_relative_difference": difference, "relative_residuals": residuals})
        if parallel.is_root():
            print(rows[-1], flush=True)
    if parallel.is_root():
        from petsc4py import PETSc

        write_json(args.out, {"case": "coated cube (benchmarks/mpi_smoke.py), the tangent of its second step",
                              "divisions": args.divisions, "dofs": problem.space.ndofglobal, "ranks": parallel.ranks(),
                              "rows": rows, "petsc": ".".join(map(str, PETSc.Sys.getVersion())),
                              "machine": f"{platform.machine()} {os.cpu_count()} cores, Python "
                                         f"{platform.python_version()}, NGSolve {ng.__version__}",
                              "command": ["mpiexec", "-n", str(parallel.ranks()), "python",
                                          "benchmarks/petsc_determinism.py", "--divisions", str(args.divisions),
                                          "--solves", str(args.solves)]})
    return 0


if __name__ == "__main__":
    sys.exit(main())
