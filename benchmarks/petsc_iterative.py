"""GMRES with an algebraic multigrid on the displacement block, on PETSc:
how many iterations the indefinite swelling tangent needs as the mesh is refined.

    python benchmarks/petsc_iterative.py [--divisions 6 8 11] [--out docs/petsc_iterative.json]

The tangent is the coated cube's (benchmarks/mpi_smoke.py) in its swelling transient: after
steps to 2e-3 tau from the reference state, the first Newton iteration of the next 1e-3 tau step,
where the bath has compressed the layer under the membrane.  It is solved, on one process, by
right-preconditioned GMRES (restart 300, relative residual 1e-8, at most 300 iterations) with
PETSc's PCFIELDSPLIT: a Schur complement factorisation over the fields (u; mu and the
membrane's fields), PETSc's "selfp" approximation of the Schur complement factorised by MUMPS,
and for the u block one V-cycle of BoomerAMG (hypre) or of GAMG, each given the six rigid-body
modes of u as the near-null space, or (as a check of the rest) MUMPS's LU.  The same is done
at the reference state, where the u block is positive definite.  Recorded per mesh, state and
preconditioner: the GMRES iterations
and the largest error of a field (relative to the field's largest value) against MUMPS's
direct solve of the same system.  The system is scaled symmetrically by its diagonal first (the
u rows are ~1e6 times the others), so that the relative residual weighs every field.  Needs the PETSc
route (docs/mpi.md).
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
from gelsurf.solvers import petsc_bridge  # noqa: E402
from gelsurf.stepping import StepControl, integrate  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "docs" / "petsc_iterative.json"
# Translations and rotations about the axes.
RIGID_MODES = [(1, 0, 0), (0, 1, 0), (0, 0, 1), (-ng.y, ng.x, 0), (0, -ng.z, ng.y), (ng.z, 0, -ng.x)]
U_PRECONDITIONERS = {"boomeramg": {"pc_type": "hypre", "pc_hypre_type": "boomeramg"},
                     "gamg": {"pc_type": "gamg"}, "lu": {"pc_type": "lu", "pc_factor_mat_solver_type": "mumps"}}


def swelling_tangent(divisions, swelling=True, coated=True):
    """(problem, tangent, residual, free DOFs) of the coated (or bare) cube in its swelling
    transient (or, ``swelling=False``, at the reference state)."""
    mesh = ng.Mesh(mpi_smoke.cube_geometry().GenerateMesh(maxh=mpi_smoke.L / divisions))
    mu0, tau = mpi_smoke.bath_and_time()
    p = mpi_smoke.make_problem(mesh, coated, mu0, -50.0, 0.1 * tau, solver="petsc-mumps")
    if swelling:
        integrate(p, 2e-3 * tau, StepControl(dt_initial=1e-3 * tau, growth=1.0))
    r = p.linearise_step(1e-3 * tau)
    return p, p.form.mat, r, p.freedofs()


def rigid_body_modes(p, free_u):
    """The six rigid-body modes of u (translations, rotations about the axes) as the u block's
    DOF values (NGSolve's hierarchical P2 basis: the vertex values; the edge DOFs are 0 for a
    linear field), orthonormalised."""
    gf = ng.GridFunction(p.space)
    columns = []
    for mode in RIGID_MODES:
        gf.vec[:] = 0
        gf.components[0].Set(ng.CoefficientFunction(mode))
        columns.append(gf.vec.FV().NumPy()[free_u].copy())
    q, _ = np.linalg.qr(np.array(columns).T)
    return q.T


def solve(p, K, r, free, u_pre):
    from petsc4py import PETSc

    bridge = petsc_bridge()
    A = bridge.Matrix(K, (None, free, None)).mat
    scale = A.getDiagonal()  # S A S with S = |diag A|^-1/2: the u rows are ~1e6 times the others
    d = np.abs(scale.getArray())
    scale.setArray(np.where(d > 0, 1 / np.sqrt(np.where(d > 0, d, 1)), 1.0))
    A.diagonalScale(scale, scale)
    mapping = bridge.VectorMapping((None, free, {"bsize": [1]}))
    mask = np.array(free, dtype=bool)
    offsets = np.cumsum([0] + [c.ndof for c in p.space.components])
    component = np.searchsorted(offsets, np.arange(len(mask)), side="right") - 1
    number = np.cumsum(mask) - 1  # PETSc's numbering of the free DOFs (serial)
    u_free = mask & (component == 0)
    is_u = PETSc.IS().createGeneral(number[u_free].astype(PETSc.IntType))
    is_rest = PETSc.IS().createGeneral(number[mask & (component > 0)].astype(PETSc.IntType))
    modes = []
    for values in rigid_body_modes(p, u_free):
        v = PETSc.Vec().createSeq(int(u_free.sum()))
        v.setArray(values)
        modes.append(v)
    is_u.compose("nearnullspace", PETSc.NullSpace().create(vectors=modes))
    options = PETSc.Options()
    options.clear()
    settings = {"ksp_type": "gmres", "ksp_gmres_restart": 300, "ksp_rtol": 1e-8, "ksp_max_it": 300,
                "ksp_pc_side": "right", "pc_type": "fieldsplit", "pc_fieldsplit_type": "schur",
                "pc_fieldsplit_schur_fact_type": "full", "pc_fieldsplit_schur_precondition": "selfp",
                "fieldsplit_u_ksp_type": "preonly", "fieldsplit_rest_ksp_type": "preonly",
                "fieldsplit_rest_pc_type": "lu", "fieldsplit_rest_pc_factor_mat_solver_type": "mumps",
                **{f"fieldsplit_u_{k}": v for k, v in U_PRECONDITIONERS[u_pre].items()}}
    for key, value in settings.items():
        options[key] = value
    ksp = PETSc.KSP().create()
    ksp.setOperators(A)
    ksp.getPC().setType("fieldsplit")
    ksp.getPC().setFieldSplitIS(("u", is_u), ("rest", is_rest))
    ksp.setFromOptions()
    b = mapping.petscVec(r)
    b.pointwiseMult(b, scale)
    x = b.duplicate()
    started = time.perf_counter()
    ksp.solve(b, x)
    wall = time.perf_counter() - started
    direct = PETSc.KSP().create()
    direct.setOperators(A)
    direct.setType("preonly")
    direct.getPC().setType("lu")
    direct.getPC().setFactorSolverType("mumps")
    exact = b.duplicate()
    direct.solve(b, exact)
    x.pointwiseMult(x, scale)
    exact.pointwiseMult(exact, scale)
    xa, ea = x.getArray(), exact.getArray()
    fields = component[mask]
    error = max(float(np.abs(xa[fields == k] - ea[fields == k]).max() / np.abs(ea[fields == k]).max())
                for k in np.unique(fields))
    for name in settings:
        options.delValue(name)
    return {"iterations": ksp.getIterationNumber(), "converged_reason": int(ksp.getConvergedReason()),
            "relative_error": float(error), "solve_s": wall}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--divisions", type=int, nargs="+", default=[6, 8, 11])
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    rows = []
    with one_blas_thread():
        for d in args.divisions:
            for state in ("reference", "swelling"):
                p, K, r, free = swelling_tangent(d, swelling=state == "swelling")
                for name in U_PRECONDITIONERS:
                    rows.append({"divisions": d, "dofs": p.space.ndof, "state": state, "u_preconditioner": name,
                                 **solve(p, K, r, free, name)})
                    print(rows[-1], flush=True)
    write_json(args.out, {"case": "coated cube (benchmarks/mpi_smoke.py), swelling tangent, 1 process",
                          "rows": rows, "command": ["python", "benchmarks/petsc_iterative.py", "--divisions",
                                                    *map(str, args.divisions)],
                          "machine": f"{platform.machine()} {os.cpu_count()} cores, "
                                     f"Python {platform.python_version()}, NGSolve {ng.__version__}"})
    return 0


if __name__ == "__main__":
    sys.exit(main())
