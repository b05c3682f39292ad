"""Krylov iterations on the u–p–mu tangent with a block preconditioner, against the u–mu tangent's
with ``gelsurf.solvers.Iterative``, across mesh sizes and bulk stiffnesses (docs/theory.md#the-u-p-mu-formulation).

The problem: the 1/8 cube (symmetry planes, P2 displacement on n^3 structured boxes) whose outer
faces' bath is lowered to half the reference potential (tau_ramp = tau/50), linearised as the next
backward-Euler step of tau/100 would be after three such steps (the swelling transient).  The
stiffness ratio (lambda + 2 mu)/mu = (d mu/dJ)/(Omega G/lambda_o) of the reference state is set by the
shear modulus G (``--ratios``: the G that gives each).

u–p–mu: GMRES (scipy, no restart) on the condensed tangent in (u, p, mu), right-hand side random,
preconditioned block lower-triangularly with factorised blocks:

- u: the auxiliary elasticity of the network alone, 2 (G/lambda_o) eps:eps, by NGSolve's BDDC (on P2,
  whose wirebasket is every DOF: in effect its Cholesky factorisation);
- (p, mu): the tangent's own (p, mu) block with -(Omega-scaled) M_p lambda_o/G added to its p block
  (the displacement's Schur complement, -B A^-1 B^T ~ -M_p/(G/lambda_o)), factorised (SuperLU).

With ``--amg``, u–p–mu is preconditioned as the iterative solver does it (gelsurf.amg_blocks: a
block symmetric Gauss–Seidel sweep u, (p, mu), u, each block by one V-cycle of smoothed aggregation).

u–mu: ``Iterative`` as it is (GMRES, BDDC on the drained elasticity, h1amg or a factorisation on
dt K + beta M), on the u–mu tangent of the same state.

Recorded per case: iterations to 1e-6 and to 1e-10 of the right-hand side (300 = not converged),
the free DOFs, the wall time.

    python benchmarks/u_p_mu_blocks.py [--boxes 2 4 8 12] [--ratios 3 556 1e4] [--amg] [--out docs/u_p_mu_blocks.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import ngsolve as ng
import numpy as np
import scipy.optimize
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from gelsurf import flory_rehner as fr
from gelsurf.amg_blocks import BlockAMG
from gelsurf.body import BodyMaterial
from gelsurf.boundary import Bath, Symmetry
from gelsurf.equilibrium import bath_potential
from gelsurf.geometry import structured_box
from gelsurf.history import Exponential
from gelsurf.layout import as_mask
from gelsurf.linear_poroelasticity import consolidation_coefficient
from gelsurf.problem import GelProblem
from gelsurf.solvers import Iterative
from gelsurf.stepping import StepControl, integrate

CHI, LO, OMEGA, T, D, L = 0.2, 1.5, 6e-5, 298.0, 1e-9, 2e-4
MAXITER = 300


def stiffness_ratio(G):
    """(lambda + 2 mu)/mu of the reference state of the gel of shear modulus G (Pa)."""
    jo, xi = LO**3, LO**3 - 1
    slope = fr.R_GAS * T * jo * (1 + xi - 2 * CHI * xi) / (xi * (1 + xi) ** 3) + OMEGA * G / LO
    return slope / OMEGA / (G / LO)


def shear_modulus(ratio):
    """The G whose :func:`stiffness_ratio` is ``ratio``."""
    return 10 ** scipy.optimize.brentq(lambda lg: np.log(stiffness_ratio(10**lg) / ratio), -2, 12, xtol=1e-12)


def linearised(n, G, formulation):
    """The problem after three transient steps (direct solves), linearised for the next."""
    mu0 = bath_potential(LO, G=G, chi=CHI, omega=OMEGA, T=T)
    tau = L**2 / consolidation_coefficient(G=G, chi=CHI, lambda_o=LO, omega=OMEGA, T=T, D=D)
    problem = GelProblem(structured_box(L, L, L, n, n, n), BodyMaterial(G=G, lambda_o=LO, D=D, chi=CHI),
                         [Symmetry("xmin", "x"), Symmetry("ymin", "y"), Symmetry("zmin", "z"),
                          Bath("xmax|ymax|zmax", Exponential(mu0, mu0 / 2, 0.02 * tau))],
                         formulation=formulation, solver="direct")
    integrate(problem, 0.03 * tau, StepControl(dt_initial=0.01 * tau, dt_max=0.01 * tau))  # cut where it must
    problem.linearise_step(0.01 * tau)
    return problem


def gmres_counts(A, apply_preconditioner, size, seed=0):
    """Iterations of right-preconditioned GMRES (scipy's on A P, no restart, so that it measures the
    true residual) to 1e-6 and 1e-10 of |b| (b random; MAXITER: not reached)."""
    b = np.random.default_rng(seed).standard_normal(size)
    AP = spla.LinearOperator((size, size), matvec=lambda y: A @ apply_preconditioner(y))
    residuals = []
    spla.gmres(AP, b, rtol=1e-10, restart=MAXITER, maxiter=1, callback=residuals.append, callback_type="pr_norm")
    residuals = np.array(residuals)

    def reached(tol):
        hit = np.flatnonzero(residuals <= tol)
        return int(hit[0]) + 1 if hit.size else MAXITER

    return reached(1e-6), reached(1e-10)


def sparse(mat, keep):
    """The rows and columns ``keep`` of an NGSolve sparse matrix, as scipy CSR."""
    rows, cols, values = (a.NumPy() for a in mat.COO())
    return sp.csr_matrix((values, (rows, cols)), shape=(mat.height, mat.width))[keep][:, keep].tocsr()


def preconditioned_counts(K, pre, free):
    """:func:`gmres_counts` of the free block of the NGSolve matrix ``K`` with the NGSolve
    preconditioner ``pre`` (acting on full vectors); and the number of free DOFs."""
    every = np.flatnonzero(as_mask(free))
    x, y = K.CreateColVector(), K.CreateColVector()

    def precondition(rhs):
        x.FV().NumPy()[:] = 0
        x.FV().NumPy()[every] = rhs
        y.data = pre * x
        return y.FV().NumPy()[every].copy()

    return gmres_counts(sparse(K, every), precondition, len(every)), len(every)


def u_p_mu_case(n, G, amg=False):
    problem = linearised(n, G, "u-p-mu")
    if amg:  # the solver's own preconditioner (gelsurf.amg_blocks)
        free = problem.freedofs() & problem.space.FreeDofs(True)
        return preconditioned_counts(problem.form.mat, BlockAMG(problem).factor(problem.form.mat, free).pre, free)
    free = as_mask(problem.space.FreeDofs(True))
    offsets = np.cumsum([0] + [c.ndof for c in problem.space.components])
    dofs = [np.flatnonzero(free[offsets[k]:offsets[k + 1]]) + offsets[k] for k in (0, problem.layout.pressure, 1)]
    every = np.concatenate(dofs)
    Af = sparse(problem.form.mat, every)
    nu = len(dofs[0])
    shear = G / LO
    V = problem.space.components[0]
    u, v = V.TnT()
    eps = lambda w: 0.5 * (ng.Grad(w) + ng.Grad(w).trans)  # noqa: E731
    aux = ng.BilinearForm(V, symmetric=True)
    aux += 2 * shear * ng.InnerProduct(eps(u), eps(v)) * ng.dx
    bddc = ng.Preconditioner(aux, "bddc")
    aux.Assemble()
    Q = problem.space.components[problem.layout.pressure]
    p, q = Q.TnT()
    Mp = sparse(ng.BilinearForm(p * q * ng.dx).Assemble().mat, dofs[1] - offsets[problem.layout.pressure])
    pm = (Af[nu:, nu:] - sp.block_diag([Mp * problem.pressure_scale**2 / shear,
                                        sp.csr_matrix((len(dofs[2]), len(dofs[2])))])).tocsc()
    below = Af[nu:, :nu]
    x, y = ng.BaseVector(V.ndof), ng.BaseVector(V.ndof)
    ui = dofs[0]
    pm_solve = spla.splu(pm).solve

    def u_solve(r):
        x.FV().NumPy()[:] = 0
        x.FV().NumPy()[ui] = r
        y.data = bddc * x
        return y.FV().NumPy()[ui].copy()

    def precondition(rhs):
        out = np.empty_like(rhs)
        out[:nu] = u_solve(rhs[:nu])
        out[nu:] = pm_solve(rhs[nu:] - below @ out[:nu])
        return out

    return gmres_counts(Af, precondition, len(every)), len(every)


def u_mu_case(n, G):
    problem = linearised(n, G, "u-mu")
    free = problem.space.FreeDofs()
    return preconditioned_counts(problem.form.mat, Iterative(problem).factor(problem.form.mat, free).pre, free)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--boxes", type=int, nargs="+", default=[2, 4, 8, 12])
    parser.add_argument("--ratios", type=float, nargs="+", default=[3.0, 556.0, 1e4])
    parser.add_argument("--amg", action="store_true",
                        help="u-p-mu by the iterative solver's own preconditioner (gelsurf.amg_blocks); u-mu is then "
                             "left out")
    parser.add_argument("--out", default="docs/u_p_mu_blocks.json")
    args = parser.parse_args(argv)
    runs = [("u-p-mu", lambda n, G: u_p_mu_case(n, G, amg=True))] if args.amg else \
        [("u-p-mu", u_p_mu_case), ("u-mu", u_mu_case)]
    ng.SetNumThreads(1)
    cases = []
    for ratio in args.ratios:
        G = shear_modulus(ratio)
        for n in args.boxes:
            for formulation, case in runs:
                start = time.perf_counter()
                (to_1e6, to_1e10), dofs = case(n, G)
                record = {"formulation": formulation, "blocks": "amg" if args.amg else "factorised", "boxes": n,
                          "stiffness_ratio": stiffness_ratio(G), "G_Pa": G,
                          "free_dofs": dofs, "iterations_1e-6": to_1e6, "iterations_1e-10": to_1e10,
                          "wall_s": time.perf_counter() - start}
                cases.append(record)
                print(json.dumps(record), flush=True)
    out = {"command": ["python", "benchmarks/u_p_mu_blocks.py", *(argv if argv is not None else sys.argv[1:])],
           "machine": {"processor": platform.processor() or platform.machine(), "python": platform.python_version()},
           "max_iterations": MAXITER, "cases": cases}
    Path(args.out).write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
