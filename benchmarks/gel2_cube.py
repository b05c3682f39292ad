"""Side by side with the open peer: free swelling of a nearly dry gel cube.

    python benchmarks/gel2_cube.py [--boxes 10] [--dt 200] [--dt-growth 1] [--order 2] [--scheme euler|sdirk2]
                                   [--tolerance TOL] [--newton-tolerance TOL] [--integration-order Q]
                                   [--native-code] [--peer-model]
                                   [--threads N] [--solvers] [--out FILE]
    python benchmarks/run.py --case gel2_cube

The peer is GEL2_3d_swell.py of SolidMechanicsCoupledTheories/example_codes (legacy
FEniCS, MUMPS; ../shared/peers/gel2-cube.md beside the repository), about 11 min on this 2-core machine.
Its problem in gelsurf's variables (SI units):

- 1/8 cube of side L = 2.5 mm, 10 x 10 x 10 boxes of 6 tetrahedra (6000 tets, 1331
  vertices, the same diagonal split as the peer's BoxMesh); zero normal displacement on
  xmin, ymin, zmin; xmax, ymax, zmax traction free and in the bath.  P2 displacement,
  P1 chemical potential (GelProblem's Taylor-Hood pair).
- G = 1 MPa of the dry network (`eq:flory3d`), chi = 0.1, Omega = 1e-4 m^3/mol,
  D = 5e-9 m^2/s, T = 298 K, lambda_o = phi0^(-1/3), phi0 = 0.999.
- Bath mu_e(t) = mu0 exp(-t/400 s) (:class:`gelsurf.history.Exponential`, exact), with
  mu0 = bath_potential(lambda_o), the potential of `eq:chemeq2` that the stress-free
  reference state is in equilibrium with.  The peer's mu0/RT = ln(1-phi0)+phi0+chi phi0^2
  lacks the elastic term G Omega/(RT lambda_o) = 0.040 (its network is stress free at
  F = I through a -G ln J term, so its initial pressure is zero).
- 0 ... 3 h on the peer's grid of 200 s steps (54): every 200 s interval is tried as one
  backward-Euler step first; where Newton fails (the first three intervals on 10^3 boxes,
  from the nearly dry state) integrate() cuts it and regrows dt within the interval.

Outputs: the volume ratio V/L^3 = int J dV / L^3 (J = det F from the initial, nearly dry
state, as the peer's; relative to the dry network it is 1/phi0 = 1.001 times larger) and
the corner stretch 1 + u_i(L, L, L)/L (mean over i = x, y, z) against time.

Where the models differ (beyond gelsurf's incompressible constituents, the peer's bulk
modulus being 1000 G): the peer's mobility is c D/(RT) C^-1 (gelsurf's `eq:flux3d`: c D/RT
I, referential), and its network energy carries -G ln J, so that its free-swelling limit in
pure solvent is V/L^3 = 5.50 against gelsurf's 4.47 (`eq:chemeq2`).  ``--peer-model`` takes
the peer's equations instead (:mod:`gelsurf.compressible`, ``mobility="current"``, K = 1000 G;
mu0 = the peer's, the mixing part alone); its Arruda-Boyce network with locking stretch 100
is taken as the neo-Hookean one it approaches (they differ by < 2e-4 in stress here).

``history`` in the JSON holds V/L^3 and the corner stretch at t = 0.5, 1, ..., 3 h, the
times at which the work-precision benchmark compares runs (benchmarks/work_precision.py).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import sys
import time
from pathlib import Path

import ngsolve as ng
import numpy as np

from gelsurf import compressible, schemes, stepping
from gelsurf.body import BodyMaterial
from gelsurf.boundary import Bath, Symmetry
from gelsurf.equilibrium import bath_potential, swelling_stretch
from gelsurf.geometry import structured_box
from gelsurf.history import Exponential
from gelsurf.output import write_json
from gelsurf.problem import GelProblem
from gelsurf.solvers import describe
from gelsurf.stepping import RunStats, StepControl, integrate, time_split

RESULTS = Path(__file__).resolve().parent / "results"
SIDE = 2.5e-3  # m
G, CHI, OMEGA, D, T = 1.0e6, 0.1, 1.0e-4, 5.0e-9, 298.0
PHI0 = 0.999
LAMBDA_O = PHI0 ** (-1 / 3)
TAU_BATH, DT, T_END = 400.0, 200.0, 3 * 3600.0
K_PEER = 1000 * G  # the peer's bulk modulus
REPORT_TIMES_H = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0)
# Newton stops at |du.r| <= TOLERANCE^2 G V/lambda_o (GelProblem's rule, here 1.6e-20 J):
# errors of ~1e-9 in strain and in mu/RT, as tight as the peer's residual reduction by 1e-8
# of steps whose strain increments are <= 0.1.  1e-8 and 1e-10 change V/L^3 at 3 h by < 1e-5
# (3^3 boxes, measured).
TOLERANCE = 1e-9
def body(peer_model=False):
    """The paper's gel, or with ``peer_model`` the peer's equations (compressible, current metric)."""
    options = {"mobility": "current", "bulk_modulus": K_PEER} if peer_model else {}
    return BodyMaterial(G=G, lambda_o=LAMBDA_O, D=D, omega=OMEGA, chi=CHI, **options)


def mu0(peer_model=False):
    """Bath potential at t = 0: in equilibrium with the reference state (`eq:chemeq2`, lambda
    = 1), or the peer's RT (ln(1 - phi0) + phi0 + chi phi0^2)."""
    if peer_model:
        return compressible.bath_potential(LAMBDA_O, chi=CHI, T=T)
    return bath_potential(LAMBDA_O, G=G, chi=CHI, omega=OMEGA, T=T)


def equilibrium_volume_ratio(mu_e=0.0, peer_model=False):
    """Free-swelling V/L^3 in a bath ``mu_e`` (`eq:chemeq2`, or the peer's equations): the long-time limit."""
    if peer_model:
        return compressible.free_swelling(mu_e, G=G, chi=CHI, K=K_PEER, omega=OMEGA, T=T)[0] ** 3
    return swelling_stretch(mu_e, G=G, chi=CHI, lambda_o=LAMBDA_O, omega=OMEGA, T=T) ** 3


def problem(boxes=10, side=SIDE, tolerance=TOLERANCE, peer_model=False, order=2, scheme="euler", time_tolerance=None,
            native_code=False, integration_order=None):
    """The peer's cube: ``boxes``^3 boxes of 6 tets, symmetry on the min faces, bath on the max
    faces; displacement of ``order`` (chemical potential one lower); ``scheme``,
    ``time_tolerance``, ``native_code`` and ``integration_order`` as :class:`GelProblem`'s."""
    mesh = structured_box(side, side, side, boxes, boxes, boxes)
    bcs = [Symmetry("xmin", "x"), Symmetry("ymin", "y"), Symmetry("zmin", "z"),
           Bath("xmax|ymax|zmax", Exponential(mu0(peer_model), 0.0, TAU_BATH))]
    return GelProblem(mesh, body(peer_model), bcs, tolerance=tolerance, order=order, time_scheme=scheme,
                      time_tolerance=time_tolerance, native_code=native_code, integration_order=integration_order)


def corner_stretch(p, side=SIDE):
    """Mean of 1 + u_i(L, L, L)/L over the three axes."""
    return 1 + float(np.mean(p.displacement()(p.mesh(side, side, side)))) / side


def step_grid(dt, growth, t_end=T_END):
    """The times between 0 and ``t_end`` at which steps of ``dt``, each ``growth`` times the one
    before, end (the last step is shortened to land on t_end; growth 1: the peer's grid)."""
    times, t, h = [], 0.0, dt
    while t + h < t_end * (1 - 1e-9):
        t += h
        times.append(t)
        h *= growth
    return np.array(times)


def swell(p, t_end=T_END, dt=DT, side=SIDE, on_step=None, growth=1.0, threads=None):
    """Integrate on the peer's grid of ``dt`` steps, or with ``growth`` on a grid of steps that
    grow by that factor (:func:`step_grid`), or, if ``p`` has a time tolerance, from dt by its
    error estimate, each step on ``threads`` threads (None: as :func:`integrate` chooses);
    records the histories (and at each accepted step calls ``on_step(p)``); returns (RunStats,
    history dict of every step)."""
    history = {"t_s": [0.0], "volume_ratio": [p.volume() / side**3], "corner_stretch": [corner_stretch(p, side)],
               "newton_iterations": [0], "assemblies": [0]}
    stats = RunStats()

    def record(q):
        history["t_s"].append(q.time)
        history["volume_ratio"].append(q.volume() / side**3)
        history["corner_stretch"].append(corner_stretch(q, side))
        history["newton_iterations"].append(stats.newton_iterations - sum(history["newton_iterations"]))
        history["assemblies"].append(q.last_assemblies)
        if on_step is not None:
            on_step(q)

    if p.time_tolerance:
        control, restarts = StepControl(dt_initial=dt), ()
    elif growth == 1.0:
        control, restarts = StepControl(dt_initial=dt, dt_max=dt), dt * np.arange(1, round(t_end / dt))
    else:  # each grid interval is tried as one step first
        control, restarts = StepControl(dt_initial=t_end), step_grid(dt, growth, t_end)
    integrate(p, t_end, control, restarts=restarts, stops=3600.0 * np.array(REPORT_TIMES_H), on_step=record,
              stats=stats, threads=threads)
    return stats, history


def at_report_times(history):
    """``history`` (of :func:`swell`) at t = 0.5, 1, ..., 3 h: times_h, volume_ratio, corner_stretch."""
    t = np.asarray(history["t_s"])
    index = [int(np.argmin(np.abs(t - 3600.0 * h))) for h in REPORT_TIMES_H]
    if any(abs(t[i] - 3600.0 * h) > 1e-6 for i, h in zip(index, REPORT_TIMES_H)):
        raise RuntimeError("the run did not land on every report time")
    return {"times_h": list(REPORT_TIMES_H), "volume_ratio": [history["volume_ratio"][i] for i in index],
            "corner_stretch": [history["corner_stretch"][i] for i in index]}


def _threads_of_steps(p, threads=None):
    """The threads that the steps of ``p`` ran on (gelsurf.stepping's choice, or ``threads``)."""
    with stepping.step_threads(p, threads):
        return ng.GetNumThreads()  # 1 outside a TaskManager


def compare_solvers(p, solvers=("mumps", "mumps, analysis kept", "pardiso", "pardiso, analysis kept", "umfpack",
                                 "umfpack raw", "superlu", "sparsecholesky")):
    """Factorisation and back-substitution times (s) of the tangent at ``p``'s state for each
    direct solver, one BLAS thread, with the relative residual of the solve.  "mumps", "pardiso"
    and "umfpack" are gelsurf's :class:`gelsurf.direct.Direct` (MUMPS with METIS and PARDISO,
    analysis included; ", analysis kept": a second factorisation on that analysis, as Newton's
    next tangent; UMFPACK of the equilibrated tangent); the others are NGSolve's ``Inverse``
    of the raw tangent: sparsecholesky factorises the lower triangle only (LDL^T), while the
    tangent of the u-mu form is indefinite and, through the mobility c(J), nonsymmetric."""
    from threadpoolctl import threadpool_limits

    from gelsurf.direct import Direct

    form, free = p.form, p.space.FreeDofs()
    form.AssembleLinearization(p.state.vec)
    r, du, check = (p.state.vec.CreateVector() for _ in range(3))
    form.Apply(p.state.vec, r)
    mask = np.array(free, dtype=bool)
    out, kept = {}, None
    with threadpool_limits(1, user_api="blas"):
        for name in solvers:
            try:
                wall, cpu = time.perf_counter(), time.process_time()
                if name.split(",")[0] in ("mumps", "pardiso", "umfpack"):
                    if "," not in name:  # a fresh solver; ", analysis kept" factorises again with it
                        kept = Direct(name)
                    inverse = kept.factor(form.mat, free)
                else:
                    inverse = form.mat.Inverse(free, inverse=name.split()[0])
                factor = (time.perf_counter() - wall, time.process_time() - cpu)
                wall = time.perf_counter()
                du.data = inverse * r
                solve = time.perf_counter() - wall
            except Exception as err:  # not built in, or not available on this machine
                out[name] = {"error": str(err).strip().splitlines()[0]}
                continue
            check.data = form.mat * du - r
            residual = np.linalg.norm(check.FV().NumPy()[mask]) / np.linalg.norm(r.FV().NumPy()[mask])
            out[name] = {"factorisation_wall_s": factor[0], "factorisation_cpu_s": factor[1], "solve_wall_s": solve,
                         "relative_residual": float(residual)}
    return out


def run(boxes=10, threads=None, solvers=False, progress=True, dt=DT, peer_model=False, order=2, scheme="euler",
        time_tolerance=None, newton_tolerance=None, native_code=False, growth=1.0, integration_order=None):
    """The benchmark: the record written to JSON (``newton_tolerance`` None: GelProblem's default,
    TOLERANCE or under a ``time_tolerance`` a hundredth of it)."""
    started = time.perf_counter()
    p = problem(boxes, tolerance=newton_tolerance, peer_model=peer_model, order=order, scheme=scheme,
                time_tolerance=time_tolerance, native_code=native_code, integration_order=integration_order)
    setup = time.perf_counter() - started
    t0, u0 = time.perf_counter(), resource.getrusage(resource.RUSAGE_SELF)

    def report(q):
        if progress:
            print(f"  t = {q.time:7.1f} s  V/L^3 = {q.volume() / SIDE**3:.5f}  "
                  f"wall {time.perf_counter() - t0:6.1f} s", file=sys.stderr, flush=True)

    stats, history = swell(p, dt=dt, on_step=report, growth=growth, threads=threads)
    wall, u1 = time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_SELF)
    split = time_split(wall, stats)  # Newton's own timers, as the scenarios' timings.json
    on_grid = [i for i, t in enumerate(history["t_s"]) if abs(t / dt - round(t / dt)) < 1e-9]
    result = {
        "case": "gel2_cube",
        "peer": "SolidMechanicsCoupledTheories/example_codes 03_gel_mechanics/GEL2_3d_swell.py "
                "(FEniCS 2019, MUMPS): 31 776 DOFs, 145 Newton iterations, ~11 min here with field output off",
        "model": (f"3-D, 1/8 cube, P{order} displacement / P{order - 1} chemical potential, "
                  + ("the peer's equations: compressible (K = 1000 G, P1 concentration), mobility c D/RT C^-1"
                     if peer_model else "incompressible constituents")),
        "peer_model": peer_model, "order": order, "time_scheme": scheme, "time_tolerance": time_tolerance,
        "mesh": {"boxes": boxes, "elements": p.mesh.ne, "vertices": p.mesh.nv, "side_m": SIDE},
        "dofs": p.space.ndof,
        "material": {"G_Pa": G, "chi": CHI, "omega_m3_per_mol": OMEGA, "D_m2_per_s": D, "T_K": T,
                     "phi0": PHI0, "lambda_o": LAMBDA_O, "mu0_J_per_mol": mu0(peer_model), "bath_tau_s": TAU_BATH,
                     **({"K_Pa": K_PEER} if peer_model else {})},
        "dt_s": dt, "t_end_s": T_END, "tolerance": schemes.newton_tolerance(newton_tolerance, time_tolerance),
        "newton_tolerance_J": p.tolerance,
        "native_code": native_code, "dt_growth": growth, "integration_order": integration_order,
        "steps": stats.steps, "rejected_steps": stats.rejected, "newton_iterations": stats.newton_iterations,
        "tangent_assemblies": int(sum(history["assemblies"])), "factorisations": p.linear_solver.factorisations,
        "linear_solver": describe(),
        "setup_s": setup, "wall_time_s": wall,
        "user_time_s": u1.ru_utime - u0.ru_utime, "system_time_s": u1.ru_stime - u0.ru_stime,
        "time_split_s": split,
        "peak_memory_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "threads": _threads_of_steps(p, threads), "cores": os.cpu_count(),
        "final_volume_ratio": history["volume_ratio"][-1], "final_corner_stretch": history["corner_stretch"][-1],
        "history": at_report_times(history),
        "history_of_steps": history,
        "history_on_peer_grid": {k: [v[i] for i in on_grid] for k, v in history.items()},
        "machine": f"{platform.machine()} {platform.processor() or ''} {os.cpu_count()} cores, "
                   f"Python {platform.python_version()}, NGSolve {ng.__version__}",
    }
    if solvers:
        result["solver_comparison"] = compare_solvers(p)
    return result


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--boxes", type=int, default=10, help="boxes per edge (peer: 10)")
    parser.add_argument("--dt", type=float, default=DT, help=f"the grid of time steps, s (peer: {DT:g})")
    parser.add_argument("--order", type=int, default=2, help="displacement order (chemical potential: one lower)")
    parser.add_argument("--dt-growth", type=float, default=1.0,
                        help="each step of the grid this many times the one before (default 1: the peer's grid)")
    parser.add_argument("--scheme", choices=("euler", "sdirk2"), default="euler", help="time scheme (default euler)")
    parser.add_argument("--tolerance", type=float, help="sdirk2: step by the error estimate to this tolerance")
    parser.add_argument("--newton-tolerance", type=float,
                        help=f"Newton's tolerance, in strain (default {TOLERANCE:g}, see TOLERANCE; with --tolerance "
                             "a hundredth of it)")
    parser.add_argument("--integration-order", type=int,
                        help="quadrature order of the forms (default twice --order; GelProblem's integration_order)")
    parser.add_argument("--native-code", action="store_true", help="compile the forms to machine code (gelsurf.native)")
    parser.add_argument("--peer-model", action="store_true", help="the peer's equations (compressible, current metric)")
    parser.add_argument("--threads", type=int, help="run every step on N threads (default: all cores from "
                        "10 000 DOFs on, sequential below: gelsurf.stepping)")
    parser.add_argument("--solvers", action="store_true", help="also time each direct solver on the final tangent")
    parser.add_argument("--out", type=Path, help="JSON file (default benchmarks/results/gel2_cube.json)")
    args = parser.parse_args(argv)
    result = run(args.boxes, args.threads, args.solvers, dt=args.dt, peer_model=args.peer_model, order=args.order,
                 scheme=args.scheme, time_tolerance=args.tolerance, newton_tolerance=args.newton_tolerance,
                 native_code=args.native_code, growth=args.dt_growth, integration_order=args.integration_order)
    out = args.out or RESULTS / ("gel2_cube.json" if args.boxes == 10 else f"gel2_cube-{args.boxes}.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    write_json(out, result)
    print(json.dumps({k: v for k, v in result.items() if not k.startswith("history")}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
