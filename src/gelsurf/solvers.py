"""Linear solvers for Newton's tangent, chosen by problem size (``solver="auto"``) or by name: a direct
factorisation (:mod:`gelsurf.direct`), GMRES with a block preconditioner, or MUMPS through PETSc.

``factor(mat, freedofs)`` returns an operator ``K^-1`` (``du.data = op * r``) that Newton keeps
while it reuses the tangent (its chord method): the direct path keeps the factorisation, the
iterative path its matrix and preconditioner.

The iterative path (:class:`Iterative`) solves ``K du = r`` by GMRES (ngsolve.krylovspace,
right-preconditioned: relative tolerance ``rtol`` on the true residual ``|r - K du|`` over the
free DOFs, default 1e-10, at most ``maxiter`` = 300 iterations) with a multiplicative block
preconditioner over the fields of the u–mu(–membrane) tangent ``[[A, B^T], [B, -dt K]]``:

1. the membranes' surface fields (delta, and mu_s on a resistive interface): the exact
   factorisation of their block of the tangent (surface-sized; they are strongly coupled to u
   through J_s, so they are solved first and again last, as in a block LDU);
2. the displacement: a preconditioner (``u_preconditioner``, NGSolve "bddc" by default) of an
   auxiliary linear-elastic form of the reference state, with the shear modulus G/lambda_o and
   the drained longitudinal modulus (d mu/dJ)/Omega of :mod:`gelsurf.linear_poroelasticity`;
   set up once per problem and reused for every tangent (for P2 in 3-D the BDDC wirebasket
   holds the vertex and edge DOFs, so this is in effect a sparse Cholesky factorisation of the
   SPD auxiliary form, made once; "h1amg" on the P2 VectorH1 form needed ~300 GMRES iterations);
3. the chemical potential: the Schur complement ``-(dt K + B A^-1 B^T)`` approximated by
   ``-(dt K + beta M)``, ``beta = mu_scale^2 / (Omega d mu/dJ)`` (M the P1 mass matrix, K the
   mobility Laplacian at the current J), with NGSolve's "h1amg"; rebuilt with each fresh
   tangent (with the mu-mu part of the interface exchange on a resistive S).

GMRES that does not reach ``rtol`` in ``maxiter`` iterations is not trusted: that tangent is
factorised directly instead (counted in ``fallbacks``), so Newton's convergence test
(``|du.r| <= tolerance``) always sees an accurate correction.  Measured: BENCHMARKS.md, "Solvers".
"""

from __future__ import annotations

import warnings

import ngsolve as ng
import numpy as np

from . import forms, parallel
from .direct import Direct, ShapedLikeK, default_inverse, small_factorisation
from .errors import ConfigError
from .krylov import BlockSequence, GmresInverse
from .layout import as_mask

SOLVERS = ("auto", "direct", "iterative", "petsc-mumps", "petsc-iterative")

# "auto" takes the iterative path for 3-D problems of at least this many unknowns: below it the
# direct factorisation is faster per Newton iteration, near it its memory reaches 24 GiB, where
# the iterative path needs less than half (BENCHMARKS.md, "Solvers and scaling").
AUTO_MIN_DOFS = 250_000
# u–p–mu's iterative path (gelsurf.amg_blocks) is faster than its direct solve at 417 285 DOFs
# (403 s against 453 s, 1 211 against 7 925 MiB) and slower below (1.3x at 215 941): "auto" takes it
# from this many unknowns on (docs/u_p_mu_solvers_20.json, BENCHMARKS.md "Iterative solves of u–p–μ").
AUTO_MIN_DOFS_U_P_MU = 400_000


def check(name=None):
    """``name`` if it is one of :data:`SOLVERS` (None: "auto"), else a ConfigError naming the choices."""
    name = "auto" if name is None else name
    if name not in SOLVERS:
        raise ConfigError(f"solver = {name!r} is not one of {', '.join(map(repr, SOLVERS))}")
    return name


def choose(name, ndof, dim=3, formulation="u-mu"):
    """"direct", "iterative", "petsc-mumps" or "petsc-iterative" for a problem of ``ndof`` unknowns
    on a ``dim``-D mesh in ``formulation`` by ``name``, one of :data:`SOLVERS` (None: "auto", from
    :data:`AUTO_MIN_DOFS` or :data:`AUTO_MIN_DOFS_U_P_MU` unknowns in 3-D).  Under MPI "auto" is
    "petsc-mumps" where PETSc is installed (the tangent factorised in parallel, docs/mpi.md), else
    "direct" (UMFPACK on the matrix gathered to rank 0); "iterative"'s preconditioners work on
    serial matrices only, "petsc-iterative" (u–p–mu) on distributed ones."""
    name = check(name)
    if name.startswith("petsc-") and petsc_bridge() is None:
        raise ConfigError(f"solver {name!r} needs PETSc's petsc4py and ngspetsc "
                          "(docs/mpi.md: make test-petsc, or the site's PETSc on a cluster)")
    if parallel.world() is not None:
        if name == "iterative":
            raise ConfigError("solver 'iterative' runs on one MPI rank only; under mpiexec use 'direct', "
                              "'petsc-mumps' or 'auto'")
        return ("petsc-mumps" if petsc_bridge() else "direct") if name == "auto" else name
    if name == "auto":
        least = AUTO_MIN_DOFS_U_P_MU if formulation == "u-p-mu" else AUTO_MIN_DOFS
        return "iterative" if dim == 3 and ndof >= least else "direct"
    return name


def describe(name=None):
    """What factorises the tangents of a run with the solver ``name`` (None: "auto"), as
    summary.json's "linear_solver" records it: the name asked for, the sparse factorisation of the
    direct path ("mumps", "pardiso" or "umfpack"; under MPI "petsc-mumps", or "umfpack" of the
    matrix gathered to rank 0), and what takes the small tangents instead ("pardiso" or "dense
    LU") up to how many free DOFs (none under MPI)."""
    requested, kind = check(name), choose(name, 0)
    if parallel.world() is not None:
        return {"requested": requested, "factorisation": "petsc-mumps" if kind.startswith("petsc-") else "umfpack",
                "small_factorisation": None, "small_max_free_dofs": 0}
    small, pardiso, dense = small_factorisation()
    return {"requested": requested, "factorisation": default_inverse(), "small_factorisation": small,
            "small_max_free_dofs": max(pardiso, dense)}


def petsc_bridge():
    """ngsPETSc (NGSolve's bridge to PETSc, with petsc4py), or None where it is not installed."""
    try:
        with warnings.catch_warnings():  # it warns that SLEPc, which gelsurf does not use, is missing
            warnings.simplefilter("ignore")
            import ngsPETSc
    except ImportError:
        return None
    return ngsPETSc


class Iterative:
    """GMRES with the block preconditioner of the module docstring, for a
    :class:`gelsurf.problem.GelProblem` ``problem``."""

    name = "iterative"

    def __init__(self, problem, rtol=1e-10, maxiter=300, u_preconditioner="bddc"):
        self.problem, self.rtol, self.maxiter = problem, rtol, maxiter
        self.u_preconditioner = u_preconditioner
        self.iterations, self.fallbacks, self.fallback_seconds = [], 0, 0.0
        self._u = None  # (form, preconditioner) of the auxiliary elasticity, built on first use

    # --- the blocks ----------------------------------------------------------------

    def _mask(self, freedofs, components):
        """BitArray over the product space: the free DOFs of ``components``."""
        free = as_mask(freedofs)
        mask = np.zeros(len(free), dtype=bool)
        for k in components:
            where = self.problem.layout.field_slice(k)
            mask[where] = free[where]
        bits = ng.BitArray(len(free))
        bits.Clear()
        for i in np.flatnonzero(mask):
            bits.Set(int(i))
        return bits

    def _embedding(self, k):
        where = self.problem.layout.field_slice(k)
        return ng.la.Embedding(self.problem.space.ndof, ng.IntRange(where.start, where.stop))

    def auxiliary_elasticity(self, symmetric=True, space=None):
        """The auxiliary linear-elastic form of the displacement block (item 2 above), not assembled
        (:func:`gelsurf.forms.auxiliary_elasticity`)."""
        return forms.auxiliary_elasticity(self.problem, symmetric, space)

    def _u_block(self):
        if self._u is None:
            a = self.auxiliary_elasticity()
            pre = ng.Preconditioner(a, self.u_preconditioner)
            a.Assemble()
            self._u = (a, pre, self._embedding(0))
        a, pre, E = self._u
        return E @ pre @ E.T

    def schur_approximation(self, symmetric=True):
        """The form dt K + beta M that stands for minus the Schur complement (item 3 above), not
        assembled (:func:`gelsurf.forms.schur_approximation`)."""
        return forms.schur_approximation(self.problem, self.problem.params, symmetric)

    def _mu_block(self):
        s = self.schur_approximation()
        pre = ng.Preconditioner(s, "h1amg" if self.problem.space.components[1].ndof > 2000 else "direct")
        s.Assemble()
        E = self._embedding(1)
        return E @ (-1 * pre) @ E.T, (s, pre)

    # --- the solver ----------------------------------------------------------------

    def factor(self, mat, freedofs):
        p = self.problem
        blocks, keep = [], []
        surface = list(range(2, len(p.space.components)))
        if surface:
            blocks.append(Direct().factor(mat, self._mask(freedofs, surface)))
        blocks.append(self._u_block())
        mu, mu_forms = self._mu_block()
        blocks.append(mu)
        keep.append(mu_forms)
        if surface:
            blocks.append(blocks[0])
        pre = BlockSequence(mat, blocks, keep)
        return GmresInverse(self, mat, pre, freedofs)


class PetscMumps:
    """MUMPS through PETSc: each rank hands its part of the tangent to PETSc (ngsPETSc's
    ``Matrix``), which assembles one distributed AIJ matrix over the free DOFs that MUMPS
    factorises in parallel, so that no rank holds the whole matrix (serially, PETSc's
    sequential MUMPS).  A factorisation destroys the one before, on every rank at once
    (destroying PETSc objects is collective); an operator returned earlier then refuses to solve."""

    name = "petsc-mumps"

    def __init__(self):
        self.factorisations = 0
        self.factor_MB = 0  # the largest memory MUMPS allocated on this rank for a factorisation (its INFO(16))
        self.current_factorisation = None  # the PETSc objects of the last factorisation: KSP, matrix, vectors, scatter

    def factor(self, mat, freedofs):
        from petsc4py import PETSc

        bridge = petsc_bridge()
        self.release()
        self.factorisations += 1
        dofs = getattr(mat, "row_pardofs", None)  # None for a serial matrix
        A = bridge.Matrix(mat, (dofs, freedofs, None)).mat
        ksp = PETSc.KSP().create(comm=A.getComm())
        ksp.setOperators(A)
        ksp.setType("preonly")
        ksp.getPC().setType("lu")
        ksp.getPC().setFactorSolverType("mumps")
        ksp.setFromOptions()  # PETSc's options database (PETSC_OPTIONS): MUMPS's ICNTL, or another package
        ksp.setUp()  # the factorisation
        if ksp.getPC().getFactorSolverType() == "mumps":
            self.factor_MB = max(self.factor_MB, ksp.getPC().getFactorMatrix().getMumpsInfo(16))
        x, b = A.createVecs()
        mapping = bridge.VectorMapping((dofs, freedofs, {"bsize": [1]}))
        self.current_factorisation = (ksp, A, x, b, mapping.sVec, mapping.pVec, mapping.ngsToPETScScat)
        return _PetscSolve(self, mat, mapping)

    def release(self):
        """Destroy the PETSc objects of the last factorisation (on every rank at once: collective)."""
        for obj in self.current_factorisation or ():
            obj.destroy()
        self.current_factorisation = None


class _PetscSolve(ShapedLikeK):
    """``K^-1`` by the PETSc factorisation of ``owner`` (a :class:`PetscMumps`), zero on the fixed
    DOFs, until it factorises the next tangent or is released."""

    def __init__(self, owner, K, mapping):
        super().__init__()
        self.owner, self.K, self.mapping, self.current = owner, K, mapping, owner.current_factorisation

    def Mult(self, r, x):
        if self.owner.current_factorisation is not self.current:
            raise RuntimeError("this factorisation was released or replaced by a later one of the same solver")
        ksp, _, px, pb = self.current[:4]
        self.mapping.petscVec(r, pb)
        ksp.solve(pb, px)
        self.mapping.ngsVec(px, x)
        if hasattr(x, "SetParallelStatus"):
            x.SetParallelStatus(ng.la.PARALLEL_STATUS.CUMULATED)


def make(name, problem):
    """The linear solver object for ``problem`` by ``name`` (None: "auto", see :func:`choose`).  The
    iterative path of the u–p–mu formulation is :class:`gelsurf.amg_blocks.BlockAMG`, for a body
    without membranes; a compressible body (whose concentration field the block preconditioners do
    not know) and u–p–mu with membranes are solved directly."""
    kind = choose(name, problem.space.ndof, problem.mesh.dim,
                  "u-p-mu" if problem.layout.pressure is not None else "u-mu")
    if kind in ("iterative", "petsc-iterative") and problem.layout.pressure is not None and problem.layout.membranes:
        if check(name) == kind:
            raise ConfigError(f"solver {kind!r} in formulation 'u-p-mu' is built for a body without membranes "
                              "(their thickness stretch defeats its block preconditioner); take 'direct' or "
                              "'auto', or formulation 'u-mu'")
        kind = "direct"
    if kind == "petsc-iterative" and problem.layout.pressure is None:
        raise ConfigError("solver 'petsc-iterative' is built for formulation 'u-p-mu' (model.formulation); "
                          "u-mu takes 'petsc-mumps', 'direct' or 'iterative'")
    if kind == "iterative" and problem.layout.pressure is not None:
        from .amg_blocks import BlockAMG

        return BlockAMG(problem)
    if kind == "petsc-iterative":
        from .petsc_blocks import PetscBlockAMG

        return PetscBlockAMG(problem, petsc_bridge(), PetscMumps)
    if kind == "iterative" and problem.layout.concentration is not None:
        if check(name) == "iterative":
            raise ConfigError("solver 'iterative' is built for the paper's incompressible constituents; a "
                              "compressible body (finite body.bulk_modulus) takes 'direct' or 'auto'")
        kind = "direct"
    if kind == "iterative":
        return Iterative(problem)
    return PetscMumps() if kind == "petsc-mumps" else Direct()
