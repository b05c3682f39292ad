"""Linear solvers for Newton's tangent: a direct sparse factorisation (MUMPS, PARDISO or UMFPACK) or GMRES with a
block preconditioner, chosen by problem size (``solver="auto"``) or by name.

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

import functools
import importlib.util
import sys
import time
import warnings
from typing import NamedTuple

import ngsolve as ng
import numpy as np
from threadpoolctl import ThreadpoolController

from . import forms, parallel
from .errors import ConfigError
from .layout import as_mask

SOLVERS = ("auto", "direct", "iterative", "petsc-mumps")

# "auto" takes the iterative path for 3-D problems of at least this many unknowns: below it the
# direct factorisation is faster per Newton iteration, near it its memory reaches 24 GiB, where
# the iterative path needs less than half (BENCHMARKS.md, "Solvers and scaling").
AUTO_MIN_DOFS = 250_000


# The modules that bring BLAS libraries of their own, loaded when first needed: scipy's linear
# algebra (the dense LU of small tangents) and python-mumps (py-mkl-pardiso links its oneMKL
# statically, sequential).
BLAS_MODULES = ("scipy.linalg", "mumps")


def blas_controller():
    """The ThreadpoolController of the BLAS libraries loaded now (its scan costs ~2 ms, so it is
    made again only once one of :data:`BLAS_MODULES` has been loaded since): a controller limits
    only the libraries loaded when it was made, and a small factorisation on a BLAS of all cores
    takes 10-30 times longer."""
    return _controller(tuple(name in sys.modules for name in BLAS_MODULES))


@functools.cache
def _controller(loaded):
    return ThreadpoolController()


def blas_threads(n):
    """A ``with`` context in which BLAS runs on ``n`` threads."""
    return blas_controller().limit(limits=n, user_api="blas")


# Up to this many free DOFs the default direct solver takes PARDISO where py-mkl-pardiso is
# installed: the fastest factorisation of the peer cube's tangents there (one BLAS thread; 391 free
# DOFs: 1.6 ms against the dense LU's 4.6 and MUMPS's 4.4; 2 503: 32 ms against MUMPS's 59; at
# 3 971 MUMPS is ahead, 54 against 61 ms: docs/small_factorisations.json), and its import costs
# 0.01 s against 0.10 s for scipy's linear algebra (the dense LU's) and 0.12 s for python-mumps.
PARDISO_MAX_DOFS = 3000

# Without PARDISO, below this many free DOFs the default direct solver factorises the tangent as
# a dense matrix (LAPACK's LU): a 3-D tangent of high order that small is 20-40 % full, and the
# dense LU is ahead of MUMPS (179 free DOFs: 0.7 ms against 1.3; 335: 1.7 against 2.0; at 729,
# 17 against 12).
DENSE_MAX_DOFS = 500

# MUMPS factorises on the TaskManager's threads (its BLAS) from this many free DOFs on: smaller
# factorisations lose, as OpenBLAS's second thread spins on after each (BENCHMARKS.md, "Solvers
# and scaling").
BLAS_THREADS_MIN_DOFS = 20_000


class LinearSolverFailure(Exception):
    """A linear solve that did not converge."""


def check(name=None):
    """``name`` if it is one of :data:`SOLVERS` (None: "auto"), else a ConfigError naming the choices."""
    name = "auto" if name is None else name
    if name not in SOLVERS:
        raise ConfigError(f"solver = {name!r} is not one of {', '.join(map(repr, SOLVERS))}")
    return name


def choose(name, ndof, dim=3):
    """"direct", "iterative" or "petsc-mumps" for a problem of ``ndof`` unknowns on a ``dim``-D
    mesh by ``name``, one of :data:`SOLVERS` (None: "auto").  Under MPI "auto" is "petsc-mumps"
    where PETSc is installed (the tangent factorised in parallel, docs/mpi.md), else "direct"
    (UMFPACK on the matrix gathered to rank 0); the iterative path's preconditioner works on
    serial matrices only."""
    name = check(name)
    if name == "petsc-mumps" and petsc_bridge() is None:
        raise ConfigError("solver 'petsc-mumps' needs PETSc's petsc4py and ngspetsc "
                          "(docs/mpi.md: make test-petsc, or the site's PETSc on a cluster)")
    if parallel.world() is not None:
        if name == "iterative":
            raise ConfigError("solver 'iterative' runs on one MPI rank only; under mpiexec use 'direct', "
                              "'petsc-mumps' or 'auto'")
        return ("petsc-mumps" if petsc_bridge() else "direct") if name == "auto" else name
    if name == "auto":
        return "iterative" if dim == 3 and ndof >= AUTO_MIN_DOFS else "direct"
    return name


def describe(name=None):
    """What factorises the tangents of a run with the solver ``name`` (None: "auto"), as
    summary.json's "linear_solver" records it: the name asked for, the sparse factorisation of the
    direct path ("mumps", "pardiso" or "umfpack"; under MPI "petsc-mumps", or "umfpack" of the
    matrix gathered to rank 0), and what takes the small tangents instead ("pardiso" or "dense
    LU") up to how many free DOFs (none under MPI)."""
    requested, kind = check(name), choose(name, 0)
    if parallel.world() is not None:
        return {"requested": requested, "factorisation": "petsc-mumps" if kind == "petsc-mumps" else "umfpack",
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


def mumps_installed():
    """Whether python-mumps is installed (found without importing it: its import, with scipy's
    sparse module, costs ~0.2 s of a run whose tangents are all small enough for the dense LU)."""
    return importlib.util.find_spec("mumps") is not None


def pardiso_installed():
    """Whether py-mkl-pardiso (oneMKL's PARDISO: the ``pardiso`` extra) is installed."""
    return importlib.util.find_spec("pymklpardiso") is not None


def small_factorisation(inverse=None):
    """(what factorises the small tangents of ``Direct(inverse)``: "pardiso", "dense LU" or None,
    the most free DOFs PARDISO takes by size (0: none), the most the dense LU takes (0: none)):
    with ``inverse`` None, PARDISO up to :data:`PARDISO_MAX_DOFS` where it is installed, else the
    dense LU up to :data:`DENSE_MAX_DOFS`; a named solver takes every size."""
    if inverse is not None:
        return None, 0, 0
    if pardiso_installed():
        return "pardiso", PARDISO_MAX_DOFS, 0
    return "dense LU", 0, DENSE_MAX_DOFS


def default_inverse():
    """The default direct solver of a tangent too large for the dense LU: the fastest one installed
    (BENCHMARKS.md, "Direct solvers"): "mumps", else "pardiso", else NGSolve's "umfpack"."""
    return "mumps" if mumps_installed() else "pardiso" if pardiso_installed() else "umfpack"


# PARDISO's settings (oneMKL's iparm, 0-based) for the nonsymmetric tangent, equilibrated as for
# UMFPACK: METIS ordering (the wrapper's default is minimum degree, twice the time on the peer's
# cube), pivots perturbed at 1e-13, two steps of iterative refinement.  No scaling or weighted
# matching of its own: PARDISO computes them in the analysis from the values then, so that a kept
# analysis would make a factorisation depend on the run's history and a resumed run differ from
# the uninterrupted one.
PARDISO_IPARM = {1: 2, 7: 2, 9: 13}


def mumps_module():
    """python-mumps (MUMPS 5 with METIS, in a wheel: the ``mumps`` extra, ``pip install
    gelsurf[mumps]``), or None where it is not installed."""
    try:
        import mumps
    except ImportError:
        return None
    return mumps


class Direct:
    """A direct factorisation of the tangent, kept while Newton reuses it.

    By default (``inverse=None``) a tangent of at most :data:`PARDISO_MAX_DOFS` free DOFs is
    factorised by PARDISO where py-mkl-pardiso is installed; without it one of at most
    :data:`DENSE_MAX_DOFS` as a dense matrix (LAPACK's LU with partial pivoting).  A larger one
    is factorised by :func:`default_inverse`: MUMPS where python-mumps is installed, else PARDISO
    where py-mkl-pardiso is, else UMFPACK.

    ``inverse="mumps"``: MUMPS with METIS ordering, on the free rows and columns.  Its
    analysis (ordering and symbolic factorisation) is kept while the tangent's sparsity and
    the free DOFs stay the same, so a new tangent costs the numerical factorisation alone.
    From :data:`BLAS_THREADS_MIN_DOFS` free DOFs on, inside NGSolve's TaskManager, its BLAS
    runs on the TaskManager's threads, which wait meanwhile; else on one thread (Newton's
    rule).  It factorises the peer's cube in about half UMFPACK's time (BENCHMARKS.md,
    docs/direct_solvers_gel2_5.json).

    ``inverse="pardiso"``: oneMKL's PARDISO (:data:`PARDISO_IPARM`), sequential, on the free
    rows and columns of the tangent equilibrated as for UMFPACK (below); its analysis is kept as
    MUMPS's is.  A pivot it had to perturb (below 1e-13 of the equilibrated matrix's unit
    diagonal) makes the tangent singular, as a zero pivot does the dense LU's.

    ``inverse="umfpack"`` (the one NGSolve offers for a matrix gathered under MPI): a serial
    matrix K is factorised equilibrated, as ``S K S`` with ``S = |diag K|^(-1/2)`` (1 where
    the diagonal is 0), and ``K^-1 = S (S K S)^-1 S``: the displacement rows of the tangent
    are ~1e6 times larger than the chemical potential's, and UMFPACK's pivoting on the raw
    matrix filled it in 3-4x more (peer cube, 5^3 boxes at 1 h: factorisation 0.67 s -> 0.23 s,
    BENCHMARKS.md).  Under MPI NGSolve gathers the parallel matrix as it is.

    The free block's pattern (which entries of the matrix it keeps, and where) is found once
    per matrix and set of free DOFs: Newton assembles every tangent into the same matrix.
    Each factorisation replaces the one before: an operator returned earlier refuses to solve."""

    name = "direct"

    def __init__(self, inverse=None):
        self.pardiso_max_dofs, self.dense_max_dofs = small_factorisation(inverse)[1:]
        if self.dense_max_dofs:  # its dense LU's BLAS, loaded before Newton limits the BLAS threads
            import scipy.linalg  # noqa: F401
        self.inverse = inverse or default_inverse()
        if self.inverse == "mumps" and not mumps_installed():
            raise ConfigError("the MUMPS solver needs python-mumps: pip install 'gelsurf[mumps]'")
        if self.inverse == "pardiso" and not pardiso_installed():
            raise ConfigError("the PARDISO solver needs py-mkl-pardiso: pip install 'gelsurf[pardiso]'")
        self.analysis = None  # MUMPS, PARDISO: (solver, free block) of the last analysis
        self.block = None  # the free block of the last matrix factorised (see _free_block)
        self.factorisations = 0

    def factor(self, mat, freedofs):
        self.factorisations += 1
        if not isinstance(mat, ng.la.SparseMatrixd):
            return mat.Inverse(freedofs, inverse="umfpack" if self.inverse in ("mumps", "pardiso") else self.inverse)
        free = as_mask(freedofs)
        if self.inverse in ("mumps", "pardiso") or free.sum() <= max(self.dense_max_dofs, self.pardiso_max_dofs):
            block = self._free_block(mat, free)
            values = mat.AsVector().FV().NumPy()[block.keep]
            if block.size <= self.dense_max_dofs:
                return _dense_factorisation(self, mat, block, values)
            if self.inverse == "pardiso" or block.size <= self.pardiso_max_dofs:
                return self._pardiso_factor(mat, block, values)
            return self._mumps_factor(mat, block, values)
        rows, cols, values = (a.NumPy() for a in mat.COO())  # in the order of mat.AsVector()
        scale = _equilibration(rows, values, np.flatnonzero(rows == cols), mat.height)
        equilibrated = mat.CreateMatrix()
        equilibrated.AsVector().FV().NumPy()[:] = values * scale[rows] * scale[cols]
        S = ng.la.DiagonalMatrix(ng.BaseVector(scale))
        return S @ equilibrated.Inverse(freedofs, inverse=self.inverse) @ S

    def _free_block(self, mat, free):
        """The :class:`_FreeBlock` of ``mat`` on the ``free`` DOFs: the last one if it was of the
        same matrix (same pattern) and free DOFs."""
        block = self.block
        if block is None or block.matrix is not mat or block.nze != mat.nze or not np.array_equal(block.free, free):
            rows, cols, _ = (a.NumPy() for a in mat.COO())  # in the order of mat.AsVector()
            keep = free[rows] & free[cols]
            number = np.cumsum(free) - 1  # the free DOFs' numbers among themselves
            self.block = block = _FreeBlock(mat, mat.nze, free.copy(), keep, number[rows[keep]], number[cols[keep]],
                                            int(free.sum()))
        return block

    def _mumps_factor(self, mat, block, values):
        import scipy.sparse

        A = scipy.sparse.coo_array((values, (block.rows, block.cols)), shape=(block.size, block.size))
        kept = self.analysis
        if kept is None or kept[1] is not block:  # the analysis of another pattern or other free DOFs
            context = mumps_module().Context()
            context.analyze(A, ordering="metis")
            self.analysis = kept = (context, block)
        context = kept[0]
        with blas_threads(ng.GetNumThreads() if block.size >= BLAS_THREADS_MIN_DOFS else 1):
            context.factor(A, reuse_analysis=True)
        return _Factorisation(self, mat, lambda r: context.solve(r), block.free)

    def _pardiso_factor(self, mat, block, values):
        kept = self.analysis
        fresh = kept is None or kept[1] is not block  # then analyse this pattern: its entries in CSR order
        order, on_diagonal = ((np.lexsort((block.cols, block.rows)), np.flatnonzero(block.rows == block.cols))
                              if fresh else kept[2:])
        scale = _equilibration(block.rows, values, on_diagonal, block.size)
        equilibrated = (values * scale[block.rows] * scale[block.cols])[order]
        if fresh:
            import pymklpardiso

            csr = _CSR(np.searchsorted(block.rows[order], np.arange(block.size + 1)), block.cols[order],
                       equilibrated, (block.size, block.size))
            solver = pymklpardiso.PardisoSolver(csr, pymklpardiso.MTYPE_REAL_NONSYM, iparms=PARDISO_IPARM)
            self.analysis = (solver, block, order, on_diagonal)
        else:
            solver = kept[0]
            solver.refactor(equilibrated)
        perturbed = solver.get_iparm_value(13)
        if perturbed:
            raise LinearSolverFailure(f"singular tangent ({perturbed} pivot(s) of PARDISO's perturbed)")
        return _Factorisation(self, mat, lambda r: scale * solver.solve(scale * r), block.free)


def _equilibration(rows, values, on_diagonal, size):
    """``S = |diag K|^(-1/2)`` of a matrix of ``size`` rows given by its entries' ``rows`` and
    ``values`` (``on_diagonal``: the indices of the diagonal's), 1 where the diagonal is 0: ``S K S``
    has a unit diagonal, so that the pivots are of one size across the displacement's and the
    chemical potential's rows (~1e6 apart)."""
    diagonal = np.zeros(size)
    diagonal[rows[on_diagonal]] = np.abs(values[on_diagonal])
    scale = np.ones(size)
    scale[diagonal > 0] = diagonal[diagonal > 0] ** -0.5
    return scale


class _CSR(NamedTuple):
    """A sparse matrix in compressed rows, as PARDISO reads it."""

    indptr: np.ndarray
    indices: np.ndarray
    data: np.ndarray
    shape: tuple


class _FreeBlock(NamedTuple):
    """The free rows and columns of a sparse ``matrix`` (with ``nze`` entries): the mask ``keep``
    of its entries (in the order of ``matrix.AsVector()``) inside them, their ``rows`` and
    ``cols`` numbered among the ``size`` free DOFs of the mask ``free``."""

    matrix: object
    nze: int
    free: np.ndarray
    keep: np.ndarray
    rows: np.ndarray
    cols: np.ndarray
    size: int


class _ShapedLikeK(ng.BaseMatrix):
    """An operator with the shape and the vectors of the matrix ``self.K``."""

    def Height(self):
        return self.K.height

    def Width(self):
        return self.K.width

    def CreateColVector(self):
        return self.K.CreateColVector()

    def CreateRowVector(self):
        return self.K.CreateRowVector()


class _Factorisation(_ShapedLikeK):
    """``K^-1`` by a factorisation of its free block, solved by ``solve`` (zero on the fixed
    DOFs), valid until ``owner`` (a :class:`Direct`) factorises the next tangent."""

    def __init__(self, owner, K, solve, free):
        super().__init__()
        self.owner, self.K, self.solve, self.free = owner, K, solve, free
        self.number = owner.factorisations

    def Mult(self, r, x):
        if self.owner.factorisations != self.number:
            raise RuntimeError("this factorisation was replaced by a later one of the same solver")
        solution = x.FV().NumPy()
        solution[:] = 0
        solution[self.free] = self.solve(r.FV().NumPy()[self.free])


def _dense_factorisation(owner, K, block, values):
    """:class:`_Factorisation` by LAPACK's LU of the free block of ``K`` as a dense matrix."""
    import scipy.linalg

    dense = np.zeros((block.size, block.size))
    dense[block.rows, block.cols] = values
    with warnings.catch_warnings():  # a singular one is refused below, by its zero pivot
        warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
        lu = scipy.linalg.lu_factor(dense, overwrite_a=True, check_finite=False)  # on Newton's one BLAS thread
    if not np.all(np.isfinite(lu[0])) or np.any(np.diagonal(lu[0]) == 0):
        raise LinearSolverFailure("singular tangent (a zero pivot in its dense LU)")
    return _Factorisation(owner, K, lambda r: scipy.linalg.lu_solve(lu, r, check_finite=False), block.free)


class _Sequence(_ShapedLikeK):
    """x = 0; for each block b: x += P_b (r - K x): a multiplicative (block Gauss–Seidel)
    preconditioner with the approximate block inverses P_b (each acting on full vectors)."""

    def __init__(self, K, blocks, keep=()):
        super().__init__()
        self.K, self.blocks = K, blocks
        self.keep = keep  # what the blocks need alive (their forms and preconditioners)
        self.res, self.tmp = K.CreateColVector(), K.CreateColVector()

    def Mult(self, r, x):
        x[:] = 0
        for i, block in enumerate(self.blocks):
            if i == 0:
                self.res.data = r
            else:
                self.res.data = r - self.K * x
            self.tmp.data = block * self.res
            x.data += self.tmp


class _Solve(_ShapedLikeK):
    """``K^-1`` by GMRES with the preconditioner ``pre``.  When GMRES misses the tolerance, K is
    factorised (UMFPACK) and that factorisation serves this and every later solve with K."""

    def __init__(self, owner, K, pre, freedofs):
        super().__init__()
        self.owner, self.K, self.pre, self.freedofs = owner, K, pre, freedofs
        self.direct = None

    def Mult(self, r, x):
        from ngsolve.krylovspace import GMResSolver

        owner = self.owner
        if self.direct is None:  # right-preconditioned: K P y = r, x = P y, on the true residual
            gmres = GMResSolver(self.K @ self.pre, freedofs=self.freedofs, tol=owner.rtol, maxiter=owner.maxiter)
            y = gmres.Solve(rhs=r)
            x.data = self.pre * y
            owner.iterations.append(gmres.iterations)
            res = gmres.residuals
            if res and np.isfinite(res[-1]) and (res[0] == 0 or res[-1] <= owner.rtol * res[0]):
                return
            owner.fallbacks += 1
            start = time.perf_counter()
            self.direct = Direct().factor(self.K, self.freedofs)
            owner.fallback_seconds += time.perf_counter() - start
        x.data = self.direct * r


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

    def _offsets(self):
        sizes = [c.ndof for c in self.problem.space.components]
        return np.cumsum([0] + sizes)

    def _mask(self, freedofs, components):
        """BitArray over the product space: the free DOFs of ``components``."""
        offsets = self._offsets()
        free = as_mask(freedofs)
        mask = np.zeros(len(free), dtype=bool)
        for k in components:
            mask[offsets[k]:offsets[k + 1]] = free[offsets[k]:offsets[k + 1]]
        bits = ng.BitArray(len(free))
        bits.Clear()
        for i in np.flatnonzero(mask):
            bits.Set(int(i))
        return bits

    def _embedding(self, k):
        offsets = self._offsets()
        return ng.la.Embedding(int(offsets[-1]), ng.IntRange(int(offsets[k]), int(offsets[k + 1])))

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
        pre = _Sequence(mat, blocks, keep)
        return _Solve(self, mat, pre, freedofs)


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


class _PetscSolve(_ShapedLikeK):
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
    """The linear solver object for ``problem`` by ``name`` (None: "auto", see :func:`choose`); a
    compressible body or the u–p–mu formulation (whose concentration and pressure fields the block
    preconditioner does not know) is solved directly."""
    kind = choose(name, problem.space.ndof, problem.mesh.dim)
    if kind == "iterative" and problem.layout.concentration is not None:
        if check(name) == "iterative":
            raise ConfigError("solver 'iterative' is built for the paper's incompressible constituents in the u-mu "
                              "formulation; a compressible body (finite body.bulk_modulus) or formulation 'u-p-mu' "
                              "takes 'direct' or 'auto'")
        kind = "direct"
    if kind == "iterative":
        return Iterative(problem)
    return PetscMumps() if kind == "petsc-mumps" else Direct()
