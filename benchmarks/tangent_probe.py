"""How much a hand-derived tangent could save (BENCHMARKS.md): on a 3-D cube (P2/P1, 17 407 DOFs)
the assembly of gelsurf's tangent (NGSolve's automatic linearisation of the energy) against a
residual, a constant-coefficient bilinear form on the same spaces, and a compiled bilinear
form with F-dependent coefficients of the tangent's shape (a lower bound for a hand-derived
tangent's cost).  Best of 3.

    python benchmarks/tangent_probe.py
"""
import time

import ngsolve as ng

from gelsurf import geometry
from gelsurf.body import BodyMaterial
from gelsurf.boundary import Bath, Symmetry
from gelsurf.history import Constant
from gelsurf.problem import GelProblem

mesh = geometry.box(1e-3, 1e-3, 1e-3, maxh=1.25e-4)
p = GelProblem(mesh, BodyMaterial(G=1e4, lambda_o=1.5, D=1e-9, chi=0.2),
               [Symmetry("xmin","x"), Symmetry("ymin","y"), Symmetry("zmin","z"),
                Bath("xmax|ymax|zmax", Constant(-50.0))])
print("ndof", p.space.ndof, "ne", mesh.ne)
def t(f, n=3):
    best = 1e9
    for _ in range(n):
        s = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - s)
    return best

print("AD tangent  ", t(lambda: p.form.AssembleLinearization(p.state.vec)))
r = p.state.vec.CreateVector()
print("residual    ", t(lambda: p.form.Apply(p.state.vec, r)))
(u, mu), (v, nu) = p.space.TnT()
a = ng.BilinearForm(p.space, symmetric=False)
G = 1e4
a += (G * ng.InnerProduct(ng.grad(u), ng.grad(v)) + G * ng.div(u) * ng.div(v) + mu * ng.div(v) + ng.div(u) * nu
      + 1e-3 * ng.grad(mu) * ng.grad(nu)) * ng.dx
print("linear bf   ", t(lambda: a.Assemble()))
F = ng.Id(3) + ng.grad(p.state.components[0])
Finv = ng.Inv(F)
a2 = ng.BilinearForm(p.space, symmetric=False)
a2 += (G * ng.InnerProduct(ng.grad(u) , ng.grad(v))
       + G * ng.InnerProduct(Finv.trans * ng.grad(u).trans, Finv * ng.grad(v)) * ng.Det(F)
       + mu * ng.Det(F) * ng.InnerProduct(Finv.trans, ng.grad(v))
       + ng.Det(F) * ng.InnerProduct(Finv.trans, ng.grad(u)) * nu
       + 1e-3 * ng.Det(F) * ng.grad(mu) * ng.grad(nu)).Compile() * ng.dx
print("coefficient bf (F-dependent, compiled)", t(lambda: a2.Assemble()))
