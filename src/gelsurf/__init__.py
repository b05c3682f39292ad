"""gelsurf: polymer gels with swelling material surfaces (coupled large-deformation
elasticity and solvent transport in a body and in a membrane on its boundary).

The public API is importable from the package itself::

    from gelsurf import BodyMaterial, Bath, Exponential, GelProblem, StepControl, Symmetry, integrate

:class:`Sensitivities` follows a run's derivative with respect to material constants, which
:func:`gelsurf.fit.least_squares` calibrates with (docs/calibration.md).

A problem is a mesh (:mod:`gelsurf.geometry`, :func:`load_mesh`), a body material, boundary
conditions and, optionally, membranes and solutes; :func:`integrate` steps it in time.  The
analytic references (free-swelling equilibrium, the bilayer's axis) need no mesh.
"""

from . import geometry
from .bilayer import BilayerAxis, bilayer_axis
from .body import BodyMaterial
from .boundary import Bath, Clamp, DirectionalFriction, EdgeBath, EdgeFlux, EdgeSupport, Flux, Symmetry, Traction
from .chi import ConstantChi, LinearChi, TanhChi
from .equilibrium import (
    bath_potential,
    chemical_potential,
    grand_potential,
    reference_stretch,
    swelling_roots,
    swelling_stretch,
)
from .errors import ConfigError, ConvergenceError, GelsurfError, MeshError, RunStopped
from .history import Constant, Exponential, PiecewiseLinear, Steps
from .membrane import Membrane
from .mesh_files import load_mesh
from .problem import GelProblem
from .sensitivity import Sensitivities
from .solute import Solute
from .stepping import RunStats, StepControl, integrate

__version__ = "0.1.0"

__all__ = [
    # the problem and its parts
    "GelProblem", "BodyMaterial", "Membrane", "Solute",
    # boundary conditions: on faces, then on the membrane's edges and on mesh edges
    "Bath", "Flux", "Symmetry", "Clamp", "Traction",
    "EdgeBath", "EdgeFlux", "EdgeSupport", "DirectionalFriction",
    # time histories (T, mu_e, q, loads) and chi(T) laws
    "Constant", "PiecewiseLinear", "Steps", "Exponential",
    "ConstantChi", "TanhChi", "LinearChi",
    # time stepping
    "StepControl", "RunStats", "integrate",
    # sensitivities of a run to material constants (gelsurf.fit calibrates with them)
    "Sensitivities",
    # meshes
    "geometry", "load_mesh",
    # analytic references: free-swelling equilibrium (eq:chemeq2) and the bilayer's axis
    "swelling_stretch", "reference_stretch", "bath_potential", "chemical_potential", "grand_potential",
    "swelling_roots", "bilayer_axis", "BilayerAxis",
    # errors the user can fix
    "GelsurfError", "ConfigError", "MeshError", "ConvergenceError", "RunStopped",
]
