"""How MUMPS's factorisation of the tangent grows with the mesh (the scale plan of docs/mpi.md):
the coated cube of benchmarks/mpi_smoke.py at ``--divisions`` d = 6, 8, 11, 14, ... elements
along an edge, one tangent (the first Newton iteration of a 1e-3 tau step from the reference
state), factorised once by MUMPS through PETSc on one process.

    python benchmarks/mumps_growth.py [--divisions 6 8 11 14] [--out docs/mumps_growth.json]

Recorded per mesh, from MUMPS's own statistics: DOFs, the entries in the factors (INFOG(29)),
the floating-point operations of the elimination (RINFOG(3)), the memory it allocated
(INFO(16), MB), and the wall time of the factorisation (one BLAS thread).  Needs the PETSc
route (docs/mpi.md).  The fitted exponents (entries and flops against DOFs) feed the scale
plan in docs/mpi.md.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import ngsolve as ng
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import mpi_smoke  # noqa: E402

from gelsurf.newton import one_blas_thread  # noqa: E402
from gelsurf.output import write_json  # noqa: E402
from gelsurf.solvers import PetscMumps  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "docs" / "mumps_growth.json"


def one_mesh(divisions):
    mesh = ng.Mesh(mpi_smoke.cube_geometry().GenerateMesh(maxh=mpi_smoke.L / divisions))
    p, tau = mpi_smoke.coated_cube(mesh, solver="petsc-mumps")
    p.linearise_step(1e-3 * tau)
    solver = PetscMumps()
    with one_blas_thread():
        started = time.perf_counter()
        solver.factor(p.form.mat, p.freedofs())
        wall = time.perf_counter() - started
    F = solver.current_factorisation[0].getPC().getFactorMatrix()
    return {"divisions": divisions, "elements": mesh.ne, "dofs": p.space.ndof,
            "factor_entries": int(F.getMumpsInfog(29)), "flops": float(F.getMumpsRinfog(3)),
            "factor_MB": int(F.getMumpsInfo(16)), "factorisation_s": wall}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--divisions", type=int, nargs="+", default=[6, 8, 11, 14])
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    rows = []
    for d in args.divisions:
        rows.append(one_mesh(d))
        print(rows[-1], flush=True)
    n = np.log([r["dofs"] for r in rows])
    fit = {key: float(np.polyfit(n, np.log([r[key] for r in rows]), 1)[0])
           for key in ("factor_entries", "flops", "factor_MB", "factorisation_s")}
    print("exponents against DOFs:", fit)
    write_json(args.out, {"case": "coated cube (benchmarks/mpi_smoke.py), one tangent, petsc-mumps, 1 process",
                          "rows": rows, "exponents_against_dofs": fit,
                          "command": ["python", "benchmarks/mumps_growth.py", "--divisions", *map(str, args.divisions)],
                          "machine": f"{platform.machine()} {os.cpu_count()} cores, "
                                     f"Python {platform.python_version()}, NGSolve {ng.__version__}"})
    return 0


if __name__ == "__main__":
    sys.exit(main())
