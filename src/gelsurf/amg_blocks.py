"""The iterative solver of the u–p–mu tangent: GMRES with a block preconditioner of algebraic
multigrid (pyamg's smoothed aggregation), whose iterations do not grow with the drained bulk
stiffness and only slowly with the mesh (docs/theory.md#the-u-p-mu-formulation).

The tangent, condensed statically (the concentration xi eliminated element by element, see
:class:`gelsurf.newton.Condensed`), couples the displacement u, the pressure p and the chemical
potential mu.  One application of the preconditioner is a block symmetric Gauss–Seidel sweep
(:class:`gelsurf.krylov.BlockSequence`) u, (p, mu), u:

- u: one V-cycle of smoothed aggregation on the network's elasticity ``2 (G/lambda_o) eps:eps``
  of the reference state (:func:`gelsurf.forms.network_elasticity`), given its rigid-body modes;
  set up once per problem.  With p a field the u block carries no drained
  bulk stiffness, which is what defeats multigrid on u–mu's displacement block;
- (p, mu): one V-cycle on the symmetric part of minus the tangent's own (p, mu) block, with
  ``s^2 M_p / (G/lambda_o)`` added to its p block (the displacement's Schur complement
  ``-B A^-1 B^T`` through the pressure mass matrix M_p, s the pressure's scale), given each
  field's constants; set up anew with each fresh tangent.

Membranes take the direct path (:func:`gelsurf.solvers.make`).  Their thickness stretch is so
strongly coupled to u (through J_s delta) that no sweep over u and delta apart converges; and
where the membrane's volume ratio J_s delta is the unknown instead, the u block still defeats
this sweep: the network's elasticity lacks the membrane's in-plane stiffness, and the tangent's
own u block, which holds it, is indefinite at a fixed pressure (its dilatations): multigrid on
either needs ever more iterations as the mesh is refined.

GMRES runs to ``rtol`` on the true residual and falls back to a factorisation where it misses it
(:class:`gelsurf.krylov.GmresInverse`).  Measured: BENCHMARKS.md, "Iterative solves of u–p–μ".
"""

from __future__ import annotations

import ngsolve as ng
import numpy as np
import scipy.sparse as sp

from . import forms
from .direct import ShapedLikeK
from .krylov import BlockSequence, GmresInverse
from .layout import DISPLACEMENT, POTENTIAL, as_mask

# pyamg's coarsest level (solved by its dense or sparse LU) holds at most this many unknowns
MAX_COARSE = 500


def rigid_body_modes(space):
    """The rigid-body displacements on the VectorH1 ``space``, as the columns of an array over its
    DOFs: three translations and three rotations in 3-D; in the axisymmetric (r, z) plane, the
    translations and the in-plane rotation (near-null vectors, not all of them null there)."""
    x, y, z = ng.x, ng.y, ng.z
    modes = ([(1, 0, 0), (0, 1, 0), (0, 0, 1), (-y, x, 0), (0, -z, y), (z, 0, -x)] if space.mesh.dim == 3
             else [(1, 0), (0, 1), (-y, x)])
    gf, columns = ng.GridFunction(space), []
    for mode in modes:
        gf.Set(ng.CF(mode))
        columns.append(gf.vec.FV().NumPy().copy())
    return np.column_stack(columns)


def scipy_csr(mat):
    """An NGSolve sparse matrix as scipy CSR, sharing its memory: valid while ``mat`` lives."""
    values, columns, rows = mat.CSR()
    return sp.csr_matrix((values, columns, rows), shape=(mat.height, mat.width))


def v_cycle(A, near_null):
    """One V-cycle of smoothed aggregation on the symmetric positive (semi-)definite ``A`` (scipy
    CSR) with the near-null space ``near_null`` (columns), as a callable on numpy vectors."""
    import pyamg  # a 0.06 s import that only the iterative path needs

    return pyamg.smoothed_aggregation_solver(A, B=near_null, max_coarse=MAX_COARSE).aspreconditioner(cycle="V")


class _Block(ShapedLikeK):
    """``x = 0``, ``x[dofs] = solve(r[dofs])``: an approximate inverse of the block ``dofs`` of
    ``K`` acting on full vectors."""

    def __init__(self, K, dofs, solve):
        super().__init__()
        self.K, self.dofs, self.solve = K, dofs, solve

    def Mult(self, r, x):
        out = x.FV().NumPy()
        out[:] = 0
        out[self.dofs] = self.solve(r.FV().NumPy()[self.dofs])


class BlockAMG:
    """GMRES with the block preconditioner of the module docstring, for a
    :class:`gelsurf.problem.GelProblem` ``problem`` in the u–p–mu formulation, to the relative
    tolerance ``rtol`` in at most ``maxiter`` iterations.

    ``rtol`` is an inexact Newton's forcing term: Newton's residual is exact, so the corrections
    need not be: the iterative and direct paths end at the same state (to 1e-13 in
    docs/u_p_mu_solvers.json), with fewer than half of the iterations that 1e-10 takes."""

    name = "iterative"
    # Newton assembles a fresh tangent at every iteration rather than reuse one (its chord method):
    # a GMRES solve costs as much with a kept tangent as with a new one, and full Newton needs
    # fewer solves (docs/u_p_mu_solvers.json: 15 iterations where the direct path's chord takes 19-21)
    fresh_tangents = True

    def __init__(self, problem, rtol=1e-4, maxiter=300):
        self.problem, self.rtol, self.maxiter = problem, rtol, maxiter
        self.iterations, self.fallbacks, self.fallback_seconds = [], 0, 0.0
        self._mass = None  # s^2 M_p / (G/lambda_o) as scipy CSR, assembled on first use
        # the u cycle now, before any tangent exists: its set-up's transient memory (pyamg's products
        # of the largest block) then never adds to the tangent's
        self._u = None  # (free u DOFs, V-cycle) of the network's elasticity
        self._u_cycle(self._dofs(as_mask(problem.freedofs() & problem.space.FreeDofs(True)), DISPLACEMENT))

    def _dofs(self, free, index):
        """The free DOFs of field ``index`` (indices into the product space)."""
        where = self.problem.layout.field_slice(index)
        return np.flatnonzero(free[where]) + where.start

    def _u_cycle(self, u):
        """The V-cycle on :func:`gelsurf.forms.network_elasticity` at the free u DOFs ``u`` (u is
        the product space's first field): the cycle keeps its own copy of them, the form is dropped."""
        if self._u is None or not np.array_equal(self._u[0], u):
            modes = rigid_body_modes(self.problem.space.components[DISPLACEMENT])
            form = forms.network_elasticity(self.problem).Assemble()
            self._u = (u, v_cycle(scipy_csr(form.mat)[u][:, u], modes[u]))
        return self._u[1]

    def _pressure_mass(self, pressure):
        """:func:`gelsurf.forms.pressure_mass` at the free pressure DOFs ``pressure``."""
        if self._mass is None:
            form = forms.pressure_mass(self.problem).Assemble()
            self._mass = scipy_csr(form.mat).copy()
        offset = self.problem.layout.field_slice(self.problem.layout.pressure).start
        return self._mass[pressure - offset][:, pressure - offset]

    def factor(self, mat, freedofs):
        p = self.problem
        layout, free = p.layout, as_mask(freedofs)
        u = self._dofs(free, DISPLACEMENT)
        pressure, potential = self._dofs(free, layout.pressure), self._dofs(free, POTENTIAL)
        pm = np.concatenate([pressure, potential])
        block = -scipy_csr(mat)[pm][:, pm]
        stand_in = sp.block_diag([self._pressure_mass(pressure), sp.csr_matrix((len(potential),) * 2)])
        block = 0.5 * (block + block.T) + stand_in
        constants = np.zeros((len(pm), 2))
        constants[:len(pressure), 0] = constants[len(pressure):, 1] = 1.0
        pm_cycle = v_cycle(block.tocsr(), constants)
        u_cycle = self._u_cycle(u)
        u_block = _Block(mat, u, lambda r: u_cycle @ r)
        blocks = [u_block, _Block(mat, pm, lambda r: -(pm_cycle @ r)), u_block]
        return GmresInverse(self, mat, BlockSequence(mat, blocks), freedofs)
