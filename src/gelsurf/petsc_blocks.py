"""The u–p–mu iterative solver on PETSc, serially or distributed over MPI ranks (``solver =
"petsc-iterative"``): the block preconditioner of :mod:`gelsurf.amg_blocks` built from the same
description on PETSc's PCFIELDSPLIT, so that no rank holds the whole tangent.

- the fields: u, and (p, mu) together, as two index sets of PETSc's numbering of the free DOFs;
- the sweep: symmetric multiplicative (u, then (p, mu), then u), the residual between the blocks
  by the tangent itself;
- u: one V-cycle of PETSc's smoothed-aggregation AMG (GAMG) on the network's elasticity
  ``2 (G/lambda_o) eps:eps`` (:func:`gelsurf.forms.network_blocks`), given its rigid-body modes;
  converted and set up once, at the first tangent, and kept as long as the free DOFs stay;
- (p, mu): one V-cycle of GAMG on the symmetric part of minus the tangent's own (p, mu) block with
  ``s^2 M_p / (G/lambda_o)`` added to its p block, given each field's constants.  The system's
  (p, mu) rows are negated for it (``D K x = D r``), so that the block the sweep inverts is that
  positive one (serially, :class:`gelsurf.amg_blocks.BlockAMG` negates the cycle instead).

GMRES (right-preconditioned, so that its tolerance is on the true residual) runs to ``rtol``; where
it misses it, the tangent is factorised by MUMPS instead (:class:`gelsurf.solvers.PetscMumps`), for
this and every later solve with it.  A tangent's PETSc objects are destroyed collectively, on
every rank at once, when the next is set up.
"""

from __future__ import annotations

import ngsolve as ng
import numpy as np

from . import forms
from .amg_blocks import rigid_body_modes
from .direct import ShapedLikeK
from .layout import DISPLACEMENT, POTENTIAL, as_mask


class PetscBlockAMG:
    """GMRES with the PCFIELDSPLIT block preconditioner of the module docstring, for a
    :class:`gelsurf.problem.GelProblem` ``problem`` in the u–p–mu formulation, to the relative
    tolerance ``rtol`` (an inexact Newton's forcing term, as :class:`gelsurf.amg_blocks.BlockAMG`'s)
    in at most ``maxiter`` iterations; ``bridge`` is ngsPETSc, and ``fallback()`` makes the direct
    solver of a tangent that GMRES missed (:class:`gelsurf.solvers.PetscMumps`)."""

    name = "petsc-iterative"
    fresh_tangents = True  # as BlockAMG's: a solve costs the same with a kept tangent

    def __init__(self, problem, bridge, fallback, rtol=1e-4, maxiter=300):
        self.problem, self.bridge, self.fallback, self.rtol, self.maxiter = problem, bridge, fallback, rtol, maxiter
        self.iterations, self.fallbacks = [], 0
        self._kept = None  # (free DOFs, what stays from tangent to tangent, its near-null objects)
        self.current = None  # the PETSc objects of the last tangent, destroyed with the next
        self.direct = self.direct_inverse = None  # the factorisation of a tangent that GMRES missed

    def release(self):
        """Destroy the PETSc objects of the last tangent and of its fallback (collective)."""
        for obj in self.current or ():
            obj.destroy()
        self.current = None
        if self.direct is not None:
            self.direct.release()
        self.direct = self.direct_inverse = None

    def _fields(self, mapping, template):
        """The PETSc vector over the free DOFs whose entries are each DOF's field (0 u, 1 p, 2 mu,
        3 the rest), from an NGSolve vector shaped like ``template``."""
        p = self.problem
        marks = template.CreateVector()
        values = marks.FV().NumPy()
        values[:] = 3
        for field, k in ((0, DISPLACEMENT), (1, p.layout.pressure), (2, POTENTIAL)):
            values[p.layout.field_slice(k)] = field
        if hasattr(marks, "SetParallelStatus"):
            marks.SetParallelStatus(ng.la.PARALLEL_STATUS.CUMULATED)
        return mapping.petscVec(marks)

    def _near_null(self, PETSc, whole, part, keep):
        """A near-null space on the index set ``part``: the columns of ``whole`` (PETSc vectors
        over the free DOFs) restricted to it, orthonormalised; ``whole`` and the restricted vectors
        appended to ``keep`` (the space itself is the caller's)."""
        vectors = []
        for w in whole:
            piece = w.getSubVector(part)
            v = piece.copy()
            w.restoreSubVector(part, piece)
            for _ in range(2):  # Gram–Schmidt, twice for round-off
                for q in vectors:
                    v.axpy(-v.dot(q), q)
            v.scale(1 / v.norm())
            vectors.append(v)
        space = PETSc.NullSpace().create(vectors=vectors, comm=part.getComm())
        keep += [*whole, *vectors]
        return space

    def _network_blocks(self, PETSc, mat, freedofs, dofs, mapping):
        """What stays from tangent to tangent, built at the first: the field marks and index sets of
        u and (p, mu), the network's stand-ins (:func:`gelsurf.forms.network_blocks`) as PETSc
        matrices, the (p, mu) constants and the u block's GAMG, set up once.  Kept (``self._kept``)
        as long as the free DOFs stay."""
        free = as_mask(freedofs)
        if self._kept is not None and np.array_equal(self._kept[0], free):
            return self._kept[1]
        if self._kept is not None:  # the free DOFs changed (a friction edge sticks or slips)
            for obj in [*self._kept[1].values(), *self._kept[2]]:
                obj.destroy()
        p, keep = self.problem, []
        network = forms.network_blocks(p).Assemble()
        N = self.bridge.Matrix(network.mat, (dofs, freedofs, None)).mat  # the tangent's numbering
        fields = self._fields(mapping, mat.CreateColVector())
        start, _ = fields.getOwnershipRange()
        owned, comm = fields.getArray(), N.getComm()

        def index_set(mask):
            return PETSc.IS().createGeneral((start + np.flatnonzero(mask)).astype(PETSc.IntType), comm=comm)

        is_u, is_pm = index_set(owned == 0), index_set((owned == 1) | (owned == 2))
        signs = fields.duplicate()
        signs.setArray(np.where((owned == 1) | (owned == 2), -1.0, 1.0))
        # u: the network's elasticity, its near-null space the rigid-body modes, GAMG set up once
        P_u = N.createSubMatrix(is_u, is_u)
        modes, gf = [], mat.CreateColVector()
        for column in rigid_body_modes(p.space.components[DISPLACEMENT]).T:
            gf.FV().NumPy()[:] = 0
            gf.FV().NumPy()[:len(column)] = column  # u is the product space's first field
            if hasattr(gf, "SetParallelStatus"):
                gf.SetParallelStatus(ng.la.PARALLEL_STATUS.CUMULATED)
            modes.append(mapping.petscVec(gf))
        u_null = self._near_null(PETSc, modes, is_u, keep)
        P_u.setNearNullSpace(u_null)
        u_pc = PETSc.PC().create(comm=comm)
        u_pc.setOptionsPrefix("fieldsplit_u_")  # PETSC_OPTIONS reach it as they reach the sub-solvers
        u_pc.setOperators(P_u, P_u)
        u_pc.setType("gamg")
        u_pc.setFromOptions()
        u_pc.setUp()
        u_pc.setReusePreconditioner(True)
        constants = []
        for field in (1, 2):
            v = fields.duplicate()
            v.setArray((owned == field).astype(float))
            constants.append(v)
        pm_null = self._near_null(PETSc, constants, is_pm, keep)
        blocks = {"is_u": is_u, "is_pm": is_pm, "signs": signs, "P_u": P_u, "u_pc": u_pc,
                  "N_pm": N.createSubMatrix(is_pm, is_pm), "pm_null": pm_null}
        N.destroy()
        self._kept = (free, blocks, [fields, u_null, *keep])
        return blocks

    def factor(self, mat, freedofs):
        from petsc4py import PETSc

        self.release()
        dofs = getattr(mat, "row_pardofs", None)  # None for a serial matrix
        A = self.bridge.Matrix(mat, (dofs, freedofs, None)).mat
        mapping = self.bridge.VectorMapping((dofs, freedofs, {"bsize": [1]}))
        kept = self._network_blocks(PETSc, mat, freedofs, dofs, mapping)
        # the (p, mu) rows negated (D A x = D b): the block that GAMG then sees is minus the tangent's own,
        # positive where its own is negative; right-preconditioned GMRES's residual norm is unchanged
        A.diagonalScale(L=kept["signs"])
        # (p, mu): minus the tangent's own block (the negated rows' block), symmetrised, with s^2 M_p / (G/lambda_o)
        different = PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN
        A_pm = A.createSubMatrix(kept["is_pm"], kept["is_pm"])
        P_pm = A_pm.transpose()
        P_pm.axpy(1.0, A_pm, different)
        P_pm.scale(0.5)
        P_pm.axpy(1.0, kept["N_pm"], different)
        P_pm.setNearNullSpace(kept["pm_null"])
        ksp = PETSc.KSP().create(comm=A.getComm())
        ksp.setOperators(A)
        ksp.setType("gmres")
        ksp.setGMRESRestart(self.maxiter)
        ksp.setPCSide(PETSc.PC.Side.RIGHT)  # the tolerance on the true residual
        ksp.setTolerances(rtol=self.rtol, atol=0.0, max_it=self.maxiter)
        pc = ksp.getPC()
        pc.setType("fieldsplit")
        pc.setFieldSplitIS(("u", kept["is_u"]), ("pm", kept["is_pm"]))
        pc.setFieldSplitType(PETSc.PC.CompositeType.SYMMETRIC_MULTIPLICATIVE)
        pc.setUp()
        sub_u, sub_pm = pc.getFieldSplitSubKSP()
        sub_u.setPC(kept["u_pc"])  # the network's GAMG of the first tangent, not set up again
        sub_u.setOperators(kept["P_u"], kept["P_u"])
        sub_u.setType("preonly")
        sub_pm.setOperators(P_pm, P_pm)
        sub_pm.setType("preonly")
        sub_pm.getPC().setType("gamg")
        sub_pm.setFromOptions()  # PETSc's options database (PETSC_OPTIONS), prefix fieldsplit_pm_
        x, b = A.createVecs()
        self.current = (ksp, x, b, A, A_pm, P_pm)
        return _PetscGmres(self, mat, mapping, freedofs, kept["signs"])


class _PetscGmres(ShapedLikeK):
    """``K^-1`` by the PETSc GMRES of ``owner`` (a :class:`PetscBlockAMG`), zero on the fixed DOFs,
    until it sets up the next tangent."""

    def __init__(self, owner, K, mapping, freedofs, signs):
        super().__init__()
        self.owner, self.K, self.mapping, self.freedofs, self.signs = owner, K, mapping, freedofs, signs
        self.current = owner.current

    def Mult(self, r, x):
        owner = self.owner
        if owner.current is not self.current:
            raise RuntimeError("this tangent's solver was replaced by a later one")
        if owner.direct is not None:
            x.data = owner.direct_inverse * r
            return
        ksp, px, pb = self.current[:3]
        self.mapping.petscVec(r, pb)
        pb.pointwiseMult(pb, self.signs)
        ksp.solve(pb, px)
        owner.iterations.append(ksp.getIterationNumber())
        if ksp.getConvergedReason() > 0:
            self.mapping.ngsVec(px, x)
            if hasattr(x, "SetParallelStatus"):
                x.SetParallelStatus(ng.la.PARALLEL_STATUS.CUMULATED)
            return
        owner.fallbacks += 1
        owner.direct = owner.fallback()
        owner.direct_inverse = owner.direct.factor(self.K, self.freedofs)
        x.data = owner.direct_inverse * r
