"""GMRES on Newton's tangent with a block preconditioner, shared by the iterative solvers of both
formulations (:class:`gelsurf.solvers.Iterative`, :class:`gelsurf.amg_blocks.BlockAMG`).

:class:`BlockSequence` applies approximate inverses of the tangent's blocks one after another (a
block Gauss–Seidel sweep); :class:`GmresInverse` is ``K^-1`` by right-preconditioned GMRES with it,
and falls back to a direct factorisation where GMRES misses its tolerance, so that Newton's
convergence test always sees an accurate correction.
"""

from __future__ import annotations

import time

import numpy as np

from .direct import Direct, ShapedLikeK


class BlockSequence(ShapedLikeK):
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


class GmresInverse(ShapedLikeK):
    """``K^-1`` by GMRES with the preconditioner ``pre`` to ``owner.rtol`` in at most
    ``owner.maxiter`` iterations (each solve's count appended to ``owner.iterations``).  When GMRES
    misses the tolerance, K is factorised (``owner.fallbacks`` counts it) and that factorisation
    serves this and every later solve with K."""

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
