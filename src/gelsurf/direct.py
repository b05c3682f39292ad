"""Direct factorisations of Newton's tangent (docs/theory.md#the-u-mu-formulation): PARDISO for small
tangents where py-mkl-pardiso is installed (else a dense LU), MUMPS, PARDISO or UMFPACK for larger
ones, on the free block, equilibrated, each keeping its analysis while the sparsity stays; and
the BLAS threads they run on."""

from __future__ import annotations

import functools
import importlib.util
import sys
import warnings
from typing import NamedTuple

import ngsolve as ng
import numpy as np
from threadpoolctl import ThreadpoolController

from .errors import ConfigError
from .layout import as_mask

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


class ShapedLikeK(ng.BaseMatrix):
    """An operator with the shape and the vectors of the matrix ``self.K``."""

    def Height(self):
        return self.K.height

    def Width(self):
        return self.K.width

    def CreateColVector(self):
        return self.K.CreateColVector()

    def CreateRowVector(self):
        return self.K.CreateRowVector()


class _Factorisation(ShapedLikeK):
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
