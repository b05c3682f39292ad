"""Which algebraic multigrid can stand for the displacement block of the tangent on PETSc (a
``petsc-iterative`` solver)?  Part 1, the block alone; part 2, inside the block preconditioner.  The block
preconditioner of ``gelsurf.solvers.Iterative`` needs an approximate inverse of an auxiliary linear
elasticity on the P2 displacement space, with the gel's drained moduli: the shear modulus
G/lambda_o and the longitudinal modulus (d mu/dJ)/Omega of the reference state, which for the
default body is about 555 times the shear modulus (nearly incompressible: at fixed mu the solvent
cannot leave).  Serially it is a BDDC preconditioner whose P2 wirebasket is every DOF (in effect a
Cholesky factorisation, gathered to rank 0 under MPI).

Here that elasticity (1/8 cube, symmetry planes, maxh = L / divisions) is solved by CG (relative
residual 1e-8, random right-hand side, at most 500 iterations), preconditioned by:

- ``gamg-p2``: one V-cycle of PETSc's GAMG on the P2 matrix (NGSolve's hierarchical basis), given the
  six rigid-body modes;
- ``two-level``: a P2 -> P1 two-level cycle: ``sweeps`` Gauss–Seidel sweeps on the P2 matrix (point-wise,
  or one block sweep over vertex patches: a vertex's DOFs with those of its edges), the P1
  matrix solved on the vertex DOFs (exactly, by one V-cycle of GAMG with the rigid-body modes, or
  by one of hypre's BoomerAMG), and ``sweeps`` backward sweeps;

at the ratio (lambda + 2 mu)/mu of 3 (compressible) and of the gel.  Recorded: CG iterations.

Part 2: the tangent of the bare and the coated cube (benchmarks/petsc_iterative.py's, at the
reference state and in the swelling transient) solved by ``Iterative``'s GMRES (1e-10, at most
300 iterations) with its block preconditioner as it is (u: BDDC, mu: NGSolve's h1amg), and with
the u block one V-cycle of GAMG (rigid-body modes) or a two-level cycle, and the mu block one
V-cycle of BoomerAMG, the pieces that work on distributed matrices; and, to tell the blocks'
errors apart, with the tangent's own u block factorised in place of the auxiliary elasticity.
Recorded: GMRES iterations (300 = not converged) and the largest error relative to the direct
solve.  Needs the PETSc route (docs/mpi.md); one process.

    python benchmarks/u_block_amg.py [--divisions 4 8 12] [--coupled-divisions 4 6 8] [--out docs/u_block_amg.json]
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
from pathlib import Path

import ngsolve as ng
from ngsolve.krylovspace import CGSolver

sys.path.insert(0, str(Path(__file__).resolve().parent))
import mpi_smoke  # noqa: E402  (the cube and the default body)
import petsc_iterative  # noqa: E402  (the coupled tangents)

from gelsurf.direct import Direct, ShapedLikeK  # noqa: E402
from gelsurf.output import write_json  # noqa: E402
from gelsurf.solvers import Iterative, petsc_bridge  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "docs" / "u_block_amg.json"
SYMMETRY = {"dirichletx": "xmin", "dirichlety": "ymin", "dirichletz": "zmin"}


class PetscPC(ShapedLikeK):
    """One application of a PETSc preconditioner (``options``) built on the NGSolve matrix ``mat``
    over ``free``, with ``modes`` (NGSolve vectors) as its near-null space."""

    def __init__(self, mat, free, options, modes=()):
        from petsc4py import PETSc

        super().__init__()
        bridge = petsc_bridge()
        self.K, self.mapping = mat, bridge.VectorMapping((None, free, {"bsize": [1]}))
        A = bridge.Matrix(mat, (None, free, None)).mat
        if modes:
            vectors = [self.mapping.petscVec(m) for m in modes]
            for i, v in enumerate(vectors):  # PETSc wants an orthonormal basis
                for w in vectors[:i]:
                    v.axpy(-v.dot(w), w)
                v.scale(1 / v.norm())
            A.setNearNullSpace(PETSc.NullSpace().create(vectors=vectors))
        prefix = f"u_block_{id(self)}_"
        database = PETSc.Options()
        for key, value in options.items():
            database[prefix + key] = value
        self.pc = PETSc.PC().create()
        self.pc.setOptionsPrefix(prefix)
        self.pc.setOperators(A)
        self.pc.setFromOptions()
        self.pc.setUp()
        self.x, self.y = A.createVecs()

    def Mult(self, r, x):
        self.mapping.petscVec(r, self.x)
        self.pc.apply(self.x, self.y)
        self.mapping.ngsVec(self.y, x)


class TwoLevel(ShapedLikeK):
    """A symmetric two-level cycle for the P2 matrix ``A``: ``sweeps`` Gauss–Seidel sweeps (point-wise, or
    over ``blocks`` of DOFs), the coarse correction ``P coarse P^T`` (``P`` the P1 -> P2 interpolation),
    ``sweeps`` backward sweeps."""

    def __init__(self, A, free, P, coarse, sweeps, blocks=None):
        super().__init__()
        self.K, self.P, self.coarse, self.sweeps = A, P, coarse, sweeps
        self.smoother = A.CreateSmoother(free) if blocks is None else A.CreateBlockSmoother(blocks)
        self.project = ng.Projector(free, True)
        self.res, self.correction = A.CreateColVector(), A.CreateColVector()

    def Mult(self, r, x):
        x[:] = 0
        for _ in range(self.sweeps):
            self.smoother.Smooth(x, r)
        self.res.data = self.project * (r - self.K * x)
        self.correction.data = self.P @ self.coarse @ self.P.T * self.res
        x.data += self.project * self.correction
        for _ in range(self.sweeps):
            self.smoother.SmoothBack(x, r)


def rigid_modes(space):
    """The six rigid-body modes interpolated in ``space`` (NGSolve vectors)."""
    modes = []
    for mode in petsc_iterative.RIGID_MODES:
        g = ng.GridFunction(space)
        g.Set(ng.CoefficientFunction(mode))
        modes.append(g.vec)
    return modes


def vertex_patches(space):
    """The free DOFs of each vertex and of its edges: the blocks of a vertex-patch smoother."""
    free = space.FreeDofs()
    blocks = []
    for vertex in space.mesh.vertices:
        dofs = set(space.GetDofNrs(vertex)).union(*(space.GetDofNrs(edge) for edge in vertex.edges))
        blocks.append(sorted(i for i in dofs if free[i]))
    return blocks


def elasticity(space, ratio):
    """The assembled matrix of 2 mu eps:eps + lambda tr eps tr eps on ``space``, mu = 1."""
    u, v = space.TnT()
    a = ng.BilinearForm(space)
    a += (2 * ng.InnerProduct(ng.Sym(ng.Grad(u)), ng.Sym(ng.Grad(v)))
          + (ratio - 2) * ng.Trace(ng.Grad(u)) * ng.Trace(ng.Grad(v))) * ng.dx
    a.Assemble()
    return a


def gel_ratio():
    """(lambda + 2 mu)/mu of the auxiliary elasticity of gelsurf's Iterative for the default body."""
    mesh = ng.Mesh(mpi_smoke.cube_geometry().GenerateMesh(maxh=mpi_smoke.L))
    mu0, tau = mpi_smoke.bath_and_time()
    shear, longitudinal, _ = mpi_smoke.make_problem(mesh, False, mu0, -50.0, tau).laws.body.reference_moduli()
    centre = mesh(*(0.5 * mpi_smoke.L,) * 3)
    return float(ng.CoefficientFunction(longitudinal / shear)(centre))


def iterations(divisions, ratio):
    """{preconditioner: CG iterations} on the mesh of ``divisions`` at ``ratio``."""
    mesh = ng.Mesh(mpi_smoke.cube_geometry().GenerateMesh(maxh=mpi_smoke.L / divisions))
    V, V1 = ng.VectorH1(mesh, order=2, **SYMMETRY), ng.VectorH1(mesh, order=1, **SYMMETRY)
    a2, a1 = elasticity(V, ratio), elasticity(V1, ratio)
    modes = [rigid_modes(V), rigid_modes(V1)]
    P = ng.ConvertOperator(V1, V)
    gamg = {"pc_type": "gamg"}
    coarse = {"exact": a1.mat.Inverse(V1.FreeDofs(), inverse="umfpack"),
              "gamg": PetscPC(a1.mat, V1.FreeDofs(), gamg, modes[1]),
              "boomeramg": PetscPC(a1.mat, V1.FreeDofs(), {"pc_type": "hypre", "pc_hypre_type": "boomeramg"})}
    preconditioners = {"gamg-p2": PetscPC(a2.mat, V.FreeDofs(), gamg, modes[0])}
    for name, inverse in coarse.items():
        for sweeps in (1, 3):
            preconditioners[f"two-level, P1 {name}, {sweeps} sweeps"] = TwoLevel(a2.mat, V.FreeDofs(), P, inverse,
                                                                                 sweeps)
        preconditioners[f"two-level, P1 {name}, 1 vertex-patch sweep"] = TwoLevel(
            a2.mat, V.FreeDofs(), P, inverse, 1, vertex_patches(V))
    rhs = a2.mat.CreateColVector()
    rhs.SetRandom()
    rhs.data = ng.Projector(V.FreeDofs(), True) * rhs
    counts = {}
    for name, pre in preconditioners.items():
        cg = CGSolver(a2.mat, pre, tol=1e-8, maxiter=500)
        cg.Solve(rhs=rhs)
        counts[name] = cg.iterations
    return V.ndof, counts


class AmgBlocks(Iterative):
    """``Iterative`` with its u block ``u_block`` ("bddc" as it is, "gamg": one V-cycle of GAMG
    given the rigid-body modes, "two-level": the P2 -> P1 cycle with one vertex-patch sweep and
    GAMG on P1, "exact": the tangent's own u block factorised, in place of the auxiliary
    elasticity) and its mu block ``mu_block`` ("h1amg" as it is, "boomeramg": one V-cycle)."""

    def __init__(self, problem, u_block, mu_block):
        super().__init__(problem)
        self.u_choice, self.mu_choice = u_block, mu_block

    def factor(self, mat, freedofs):
        self._tangent = (mat, freedofs)
        return super().factor(mat, freedofs)

    def _u_block(self):
        if self.u_choice == "bddc":
            return super()._u_block()
        if self.u_choice == "exact":
            mat, freedofs = self._tangent
            return Direct().factor(mat, self._mask(freedofs, [0]))
        if self._u is None:
            V = self.problem.space.components[0]
            a = self.auxiliary_elasticity(symmetric=False)  # PETSc takes the whole matrix
            a.Assemble()
            if self.u_choice == "gamg":
                pre = PetscPC(a.mat, V.FreeDofs(), {"pc_type": "gamg"}, rigid_modes(V))
            else:
                V1 = ng.VectorH1(self.problem.mesh, order=1, **SYMMETRY)
                a1 = self.auxiliary_elasticity(symmetric=False, space=V1)
                a1.Assemble()
                coarse = PetscPC(a1.mat, V1.FreeDofs(), {"pc_type": "gamg"}, rigid_modes(V1))
                pre = TwoLevel(a.mat, V.FreeDofs(), ng.ConvertOperator(V1, V), coarse, 1, vertex_patches(V))
                pre.keep = (a1, coarse)
            self._u = (a, pre, self._embedding(0))
        a, pre, E = self._u
        return E @ pre @ E.T

    def _mu_block(self):
        if self.mu_choice == "h1amg":
            return super()._mu_block()
        s = self.schur_approximation(symmetric=False)
        s.Assemble()
        pre = PetscPC(s.mat, self.problem.space.components[1].FreeDofs(),
                      {"pc_type": "hypre", "pc_hypre_type": "boomeramg"})
        E = self._embedding(1)
        return E @ (-1 * pre) @ E.T, (s, pre)


def coupled(divisions, coated, swelling):
    """Rows of part 2 for one tangent."""
    p, K, r, free = petsc_iterative.swelling_tangent(divisions, swelling=swelling, coated=coated)
    exact = r.CreateVector()
    exact.data = Direct().factor(K, free) * r
    rows = []
    for u_block, mu_block in (("bddc", "h1amg"), ("bddc", "boomeramg"), ("gamg", "boomeramg"),
                              ("two-level", "boomeramg"), ("exact", "h1amg")):
        solver = AmgBlocks(p, u_block, mu_block)
        x = r.CreateVector()
        x.data = solver.factor(K, free) * r
        error = x - exact
        rows.append({"case": "coated" if coated else "bare", "state": "swelling" if swelling else "reference",
                     "divisions": divisions, "dofs": p.space.ndof, "u_block": u_block,
                     "mu_block": mu_block, "gmres_iterations": solver.iterations[0],
                     "converged": not solver.fallbacks,  # else Iterative fell back on a direct solve
                     "relative_error": None if solver.fallbacks else ng.Norm(error) / ng.Norm(exact)})
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--divisions", type=int, nargs="*", default=[4, 8, 12])
    parser.add_argument("--coupled-divisions", type=int, nargs="*", default=[4, 6, 8])
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    ng.SetNumThreads(1)
    rows, coupled_rows = [], []
    for ratio in (3.0, gel_ratio()):
        for d in args.divisions:
            dofs, counts = iterations(d, ratio)
            rows.append({"ratio": ratio, "divisions": d, "dofs": dofs, "cg_iterations": counts})
            print(rows[-1], flush=True)
    for coated in (False, True):
        for d in args.coupled_divisions:
            for swelling in (False, True):
                coupled_rows += coupled(d, coated, swelling)
                for row in coupled_rows[-5:]:
                    print(row, flush=True)
    write_json(args.out, {"case": "auxiliary elasticity of the displacement block, 1/8 cube, P2", "rows": rows,
                          "max_iterations": 500, "rtol": 1e-8, "coupled": coupled_rows,
                          "command": ["python", "benchmarks/u_block_amg.py", "--divisions", *map(str, args.divisions),
                                      "--coupled-divisions", *map(str, args.coupled_divisions)],
                          "machine": f"{platform.machine()} {os.cpu_count()} cores, "
                                     f"Python {platform.python_version()}, NGSolve {ng.__version__}"})
    return 0


if __name__ == "__main__":
    sys.exit(main())
