"""MPI smoke test (not part of the pytest suite): gelsurf's own GelProblem, a few
backward-Euler steps of the free-swelling cube (1/8 by symmetry, optionally coated),
solved serially and on an NGSolve distributed mesh, and the two results compared.

    mpiexec -n 2 python benchmarks/mpi_smoke.py            # free swelling
    mpiexec -n 2 python benchmarks/mpi_smoke.py --coated   # with the membrane on the bath faces
    mpiexec -n 3 python benchmarks/mpi_smoke.py            # mesh really split over ranks 1 and 2
    python benchmarks/mpi_smoke.py                         # one process: both runs serial

Needs ngsolve/netgen-mesher wheels (built with MPI, run-time dispatch to MPICH or Open
MPI) plus ``pip install mpi4py mpich``; see docs/mpi.md.  Rank 0 first solves the
reference on its own copy of the mesh (``comm=MPI.COMM_SELF``, the other ranks wait),
then the same mesh is generated again and distributed with ``ngmesh.Distribute(comm)``
(NGSolve keeps no elements on rank 0: with 2 ranks rank 1 holds the whole mesh, the
distributed code paths run all the same; a real split needs 3 or more ranks).

GelProblem is used unchanged (its ``admissible()`` reduces over the ranks); the serial
reference factorises with MUMPS or UMFPACK ("direct"), the distributed run takes the solver
that "auto" picks under MPI: MUMPS through PETSc where PETSc is installed, else UMFPACK on
the parallel matrix gathered to rank 0, as "masterinverse" does.  After
the steps the last tangent is also solved by GMRes with a BDDC preconditioner and
compared with the direct solve.

Prints one line per compared quantity and exits 1 if any relative difference exceeds
``--rtol`` (default 1e-8; measured differences are ~1e-13).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from mpi4py import MPI

# isort: split
# mpi4py comes before netgen and NGSolve, so that it initialises MPI
import netgen.meshing
import ngsolve as ng
from netgen.occ import Box, OCCGeometry, Pnt, X, Y, Z
from ngsolve.krylovspace import GMResSolver

from gelsurf.body import BodyMaterial
from gelsurf.boundary import Bath, Symmetry
from gelsurf.equilibrium import bath_potential, reference_stretch
from gelsurf.history import Exponential
from gelsurf.linear_poroelasticity import consolidation_coefficient
from gelsurf.membrane import Membrane
from gelsurf.problem import GelProblem
from gelsurf.sensitivity import Sensitivities

COMM = MPI.COMM_WORLD
L = 1e-3  # cube side (m)
BATH = "xmax|ymax|zmax"
BODY = dict(G=1e4, lambda_o=1.5, D=1e-9, chi=0.2, omega=6e-5)
T = 298.0


def cube_geometry():
    shape = Box(Pnt(0, 0, 0), Pnt(L, L, L))
    faces = shape.faces
    for face, name in zip((faces.Min(X), faces.Max(X), faces.Min(Y), faces.Max(Y), faces.Min(Z), faces.Max(Z)),
                          ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")):
        face.name = name
    return OCCGeometry(shape, dim=3)


def make_problem(mesh, coated, mu0, mu1, ramp, solver=None, differentiable=(), formulation="u-mu"):
    body = BodyMaterial(**BODY)
    bcs = [Symmetry("xmin", "x"), Symmetry("ymin", "y"), Symmetry("zmin", "z"),
           Bath(BATH, Exponential(mu0, mu1, ramp))]
    membrane = None
    if coated:
        lambda_so = float(reference_stretch(mu0, G=1e4, chi=0.2, omega=BODY["omega"], T=T))
        membrane = Membrane(BATH, Gs=1e4, lambda_so=lambda_so, h=1e-5, Ds=1e-9, omega=BODY["omega"], chi_s=0.2)
    return GelProblem(mesh, body, bcs, mu_initial=mu0, membrane=membrane, solver=solver, differentiable=differentiable,
                      formulation=formulation)


def bath_and_time():
    """(mu0, tau): the bath's initial potential, that of the reference state (`eq:chemeq2`), and the
    consolidation time L^2 / c_v."""
    props = dict(G=BODY["G"], chi=BODY["chi"], omega=BODY["omega"], T=T)
    return (bath_potential(BODY["lambda_o"], **props),
            L**2 / consolidation_coefficient(lambda_o=BODY["lambda_o"], D=BODY["D"], **props))


def coated_cube(mesh, solver=None):
    """(problem, tau): the coated cube on ``mesh``, its bath ramped from mu0 to -50 J/mol over 0.1 tau."""
    mu0, tau = bath_and_time()
    return make_problem(mesh, True, mu0, -50.0, 0.1 * tau, solver=solver), tau


def run_steps(problem, steps, dt, names=()):
    """``steps`` steps of dt, 2 dt, 4 dt, ... (the first steps of gelsurf's own stepping), with
    the sensitivities to ``names``: (Newton iterations, bath inflow, d volume / d names)."""
    iterations, inflow = [], 0.0
    sens = Sensitivities(problem, names) if names else None
    for k in range(steps):
        iterations.append(problem.advance(dt * 2**k))
        inflow += problem.last_inflow  # through the bath: a reduction of the residual over the ranks
        if sens:
            sens.update()
    return iterations, inflow, sens.of(problem.volume_ratio) if sens else np.zeros(0)


def vertex_values(problem):
    """(points, u, mu) at this rank's mesh vertices (reference coordinates)."""
    mesh = problem.mesh
    if mesh.nv == 0:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    pts = np.array([v.point for v in mesh.vertices])
    mpts = mesh(pts[:, 0], pts[:, 1], pts[:, 2])
    u = np.asarray(problem.displacement()(mpts)).reshape(-1, 3)
    mu = np.asarray(problem.chemical_potential()(mpts)).ravel()
    return pts, u, mu


def bddc_check(problem):
    """Solve K du = r with the last assembled tangent K (form.mat) by the direct solver
    Newton used and by GMRes + BDDC; returns (relative difference, GMRes iterations)."""
    form = problem.form
    r = problem.state.vec.CreateVector()
    form.Apply(problem.state.vec, r)
    if ng.Norm(r) == 0:  # a converged state can have an exactly zero residual
        r.SetRandom()
    direct = r.CreateVector()
    direct.data = form.mat.Inverse(problem.space.FreeDofs(), inverse="masterinverse") * r
    pre = problem._bddc
    pre.Update()
    solver = GMResSolver(form.mat, pre.mat, tol=1e-12, maxiter=200)
    du = r.CreateVector()
    du.data = solver * r
    diff = r.CreateVector()
    diff.data = du - direct
    return ng.Norm(diff) / ng.Norm(direct), solver.iterations


def summary(problem, stepped, seconds):
    iterations, inflow, slopes = stepped
    return {"iterations": iterations, "volume": problem.volume(), "solvent": problem.total_solvent(), "inflow": inflow,
            "slopes": slopes, "ndof": problem.space.ndofglobal, "seconds": seconds}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--coated", action="store_true",
                        help="membrane (swelling material surface) on the bath faces")
    parser.add_argument("--divisions", type=int, default=4, help="maxh = L / divisions (default 4)")
    parser.add_argument("--steps", type=int, default=3, help="backward-Euler steps (default 3)")
    parser.add_argument("--rtol", type=float, default=1e-8, help="largest accepted relative difference")
    parser.add_argument("--sensitivities", action="store_true",
                        help="with the sensitivities of the volume to the body's G, chi and D (and the coating's Gs)")
    args = parser.parse_args()
    names = (("body.G", "body.chi", "body.D") + (("membrane.Gs",) if args.coated else ())) if args.sensitivities \
        else ()
    rank, size = COMM.rank, COMM.size
    geo = cube_geometry()
    (mu0, tau), mu1 = bath_and_time(), -50.0
    ramp, dt = 0.1 * tau, 1e-3 * tau
    maxh = L / args.divisions

    # serial reference on rank 0 (the others wait in Mesh.Receive / the barrier)
    serial = None
    if rank == 0:
        mesh = ng.Mesh(geo.GenerateMesh(maxh=maxh, comm=MPI.COMM_SELF))
        problem = make_problem(mesh, args.coated, mu0, mu1, ramp, solver="direct",  # PETSc stays untouched
                               differentiable=names)
        started = time.perf_counter()
        serial = summary(problem, run_steps(problem, args.steps, dt, names), time.perf_counter() - started)
        serial["elements"] = mesh.ne
        serial_problem = problem

    # distributed run
    if rank == 0:
        ngmesh = geo.GenerateMesh(maxh=maxh)  # not comm=COMM: Distribute then hangs
        if size > 1:
            ngmesh = ngmesh.Distribute(COMM)
    else:
        ngmesh = netgen.meshing.Mesh.Receive(COMM)
    mesh = ng.Mesh(ngmesh)
    elements = COMM.allreduce(mesh.ne)
    local = COMM.gather(mesh.ne)
    problem = make_problem(mesh, args.coated, mu0, mu1, ramp, differentiable=names)
    problem._bddc = ng.Preconditioner(problem.form, "bddc")  # updated with every tangent assembly
    COMM.Barrier()
    started = time.perf_counter()
    distributed = summary(problem, run_steps(problem, args.steps, dt, names), time.perf_counter() - started)
    distributed["elements"] = elements
    bddc_diff, bddc_its = bddc_check(problem)

    pts, u, mu = vertex_values(problem)
    gathered = COMM.gather((pts, u, mu))
    if rank != 0:
        return 0
    pts = np.concatenate([g[0] for g in gathered])
    u = np.concatenate([g[1] for g in gathered])
    mu = np.concatenate([g[2] for g in gathered])
    mpts = serial_problem.mesh(pts[:, 0], pts[:, 1], pts[:, 2])
    u_ref = np.asarray(serial_problem.displacement()(mpts)).reshape(-1, 3)
    mu_ref = np.asarray(serial_problem.chemical_potential()(mpts)).ravel()

    mode = "coated" if args.coated else "free swelling"
    print(f"gelsurf MPI smoke test: {mode} cube, {args.steps} steps from dt = {dt:.4g} s (doubling), "
          f"ngsolve {ng.__version__}, {MPI.Get_library_version().splitlines()[0].strip()}")
    print(f"ranks: {size}; elements per rank {local} (serial mesh {serial['elements']} elements); "
          f"global DOFs serial {serial['ndof']}, distributed {distributed['ndof']}")
    print(f"linear solver: serial {type(serial_problem.linear_solver).__name__}, "
          f"distributed {type(problem.linear_solver).__name__}")
    print(f"Newton iterations per step: serial {serial['iterations']}, distributed {distributed['iterations']}")
    print(f"wall time of the steps: serial {serial['seconds']:.2f} s, distributed {distributed['seconds']:.2f} s")
    rows = [
        ("volume", abs(distributed["volume"] / serial["volume"] - 1), f"{serial['volume']:.12e} m^3"),
        ("total solvent", abs(distributed["solvent"] / serial["solvent"] - 1), f"{serial['solvent']:.12e} mol"),
        ("inflow from the bath", abs(distributed["inflow"] / serial["inflow"] - 1), f"{serial['inflow']:.12e} mol"),
        ("u at vertices", float(np.max(np.abs(u - u_ref)) / np.max(np.abs(u_ref))),
         f"max |u| {np.max(np.abs(u_ref)):.6e} m"),
        ("mu at vertices", float(np.max(np.abs(mu - mu_ref)) / np.max(np.abs(mu_ref))),
         f"max |mu| {np.max(np.abs(mu_ref)):.6e} J/mol"),
        ("GMRes+BDDC vs direct", bddc_diff, f"{bddc_its} GMRes iterations, last tangent"),
    ]
    for name, slope, reference in zip(names, distributed["slopes"], serial["slopes"]):
        rows.append((f"d volume / d {name}", abs(slope / reference - 1), f"{reference:.12e}"))
    ok = (serial["elements"] == elements and serial["ndof"] == distributed["ndof"]
          and serial["iterations"] == distributed["iterations"])
    for name, rel, note in rows:
        good = rel <= args.rtol
        ok &= good
        print(f"  {name:22s} relative difference {rel:.2e}  {'ok' if good else 'FAIL'}   ({note})")
    print("PASS" if ok else "FAIL", f"(rtol {args.rtol:g})")
    return 0 if ok else 1


if __name__ == "__main__":
    try:
        code = main()
    except Exception:  # one rank failing would leave the others waiting forever
        import traceback

        traceback.print_exc()
        sys.stderr.flush()
        COMM.Abort(2)
    code = COMM.bcast(code, root=0)
    sys.exit(code)
