"""The spreading supply on a 1-D column (docs/spreading.md): a 1 um x 1 um x 12.5 um column of
the spreading layer's gel, laterally confined (rollers), clamped at the bottom, with the
paper's supply q = 0.829 mol/(m^2 s) (f = 1/8) over its whole top, with (default) or without the
membrane.  It shows that the stall of the disc runs does not need the disc: the supply
swells a skin at the top without bound.

    python benchmarks/spreading_column.py [WIDTH [NZ [NEWTON_OPTIONS_JSON [--bare]]]]
"""
import json
import sys
import time

import ngsolve as ng
from netgen.occ import Box, OCCGeometry, Pnt

from gelsurf import geometry
from gelsurf.body import BodyMaterial
from gelsurf.boundary import Clamp, Flux, Symmetry
from gelsurf.equilibrium import reference_stretch
from gelsurf.errors import ConvergenceError
from gelsurf.history import Constant
from gelsurf.membrane import Membrane
from gelsurf.problem import GelProblem
from gelsurf.stepping import StepControl, integrate

H = 12.5e-6
w = float(sys.argv[1]) if len(sys.argv) > 1 and sys.argv[1] != "--bare" else 1e-6
G, Om, T, D = 4e4, 6e-5, 298.0, 1e-10
lo = float(reference_stretch(0.0, G=G, chi=0.2, omega=Om, T=T))
nz = int(sys.argv[2]) if len(sys.argv) > 2 and sys.argv[2] != "--bare" else 25
shape = Box(Pnt(0, 0, 0), Pnt(w, w, H))
geometry._name_faces(shape, geometry.BOX_FACES)
for f in shape.faces:
    if abs(f.center.z - H) < 1e-12:
        f.maxh = H / nz
mesh = ng.Mesh(OCCGeometry(shape).GenerateMesh(maxh=w, grading=0.3))
body = BodyMaterial(G=G, lambda_o=lo, D=D, omega=Om, chi=0.2)
mem = Membrane("zmax", Gs=G, lambda_so=lo, h=1e-6, Ds=D, omega=Om, chi_s=0.2)
q = 0.829  # mol/m^2/s, the paper's supply on the disc
bcs = [Symmetry("xmin", "x"), Symmetry("xmax", "x"), Symmetry("ymin", "y"), Symmetry("ymax", "y"), Clamp("zmin"),
       Flux("zmax", Constant(q))]
bare = "--bare" in sys.argv
args = [a for a in sys.argv[1:] if a != "--bare"]
opts = json.loads(args[2]) if len(args) > 2 else {}
p = GelProblem(mesh, body, bcs, membrane=None if bare else mem, mu_initial=0.0, newton_options=opts)
print("dofs", p.space.ndof, "elements", mesh.ne, flush=True)
def rec(pr):
    J = pr.sampler.at_quadrature_points(pr.volume_ratio())
    if pr.time > rec.next:
        extra = ("" if bare else
                 f" Js_delta={pr.sampler.at_surface_points(pr.thickness_stretch() * pr.area_stretch()).max():.3f}")
        print(f"t={pr.time:.4g} J_max={J.max():.3f}{extra}", flush=True)
        rec.next *= 1.5
rec.next = 1e-4
t0 = time.time()
try:
    integrate(p, 1.0, StepControl(dt_initial=1e-5, dt_max=0.02), on_step=rec)
    print("reached t=1", flush=True)
except ConvergenceError as e:
    print("FAILED", str(e)[:300])
print("wall", time.time() - t0)
