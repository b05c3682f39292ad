"""The gel body: its material and its kinematics (3-D or axisymmetric)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import ngsolve as ng

from .chi import ConstantChi
from .errors import ConfigError, require_bounds

MOBILITIES = ("reference", "current")


@dataclass(frozen=True)
class BodyMaterial:
    """Flory–Rehner gel (`eq:flory3d`) with solvent mobility ``c D / RT`` (`eq:flux3d`).

    ``chi`` is a chi(T) law (a number is taken as constant).  ``lambda_o`` is the
    swelling stretch of the reference state from the dry state.

    Options for the open peer's equations (not the paper's): ``mobility = "current"``
    takes ``c D / RT C^-1`` (the current metric) instead of the paper's referential
    ``"reference"``; a finite ``bulk_modulus`` K (Pa) makes the constituents compressible,
    with the peer's neo-Hookean network (:mod:`gelsurf.compressible`: the mesh is then the
    network's natural state, holding ``lambda_o^3 - 1`` of solvent per volume at t = 0)."""

    G: float
    lambda_o: float
    D: float
    omega: float = 6e-5
    chi: Callable = field(default=ConstantChi(0.2))
    mobility: str = "reference"
    bulk_modulus: float = math.inf

    def __post_init__(self):
        if not callable(self.chi):
            object.__setattr__(self, "chi", ConstantChi(float(self.chi)))
        require_bounds(self, "body", {"G": (0.0, True), "D": (0.0, True), "omega": (0.0, True),
                                      "lambda_o": (1.0, True)})
        if self.mobility not in MOBILITIES:
            raise ConfigError(f"body.mobility = {self.mobility!r} is not one of {', '.join(map(repr, MOBILITIES))}")
        if not float(self.bulk_modulus) > 0:
            raise ConfigError(f"body.bulk_modulus = {self.bulk_modulus!r} must be > 0 Pa "
                              "(inf: incompressible constituents)")


class BodyRegions:
    """Different gels on the mesh's material regions (e.g. a body and its coating meshed as
    a gel layer: the paper's full-3-D bilayer): ``materials`` maps every region name of
    the mesh to a :class:`BodyMaterial`.  ``G``, ``lambda_o``, ``D`` and ``omega`` are
    coefficient functions constant on each region; ``mobility`` and ``bulk_modulus`` are
    one for all."""

    def __init__(self, mesh, materials: dict):
        regions = set(mesh.GetMaterials())
        unknown = sorted(set(materials) - regions)
        missing = sorted(regions - set(materials))
        if unknown or missing:
            raise ConfigError(f"body materials: the mesh has regions {sorted(regions)}"
                              + (f"; no region {unknown[0]!r}" if unknown else f"; no material for {missing[0]!r}"))
        self.materials = dict(materials)
        for name in ("G", "lambda_o", "D", "omega"):
            setattr(self, name, mesh.MaterialCF({r: getattr(m, name) for r, m in self.materials.items()}))
        for name in ("mobility", "bulk_modulus"):  # one model for the whole body
            values = {getattr(m, name) for m in self.materials.values()}
            if len(values) > 1:
                raise ConfigError(f"body materials: {name} must be the same in every region, got {sorted(values)}")
            setattr(self, name, values.pop())


class Kinematics:
    """Deformation gradient of a displacement field, always as a 3x3 tensor.

    In the axisymmetric mode the mesh lives in the r–z plane (mesh x = r, y = z),
    ``u = (u_r, u_z)`` and the hoop stretch ``1 + u_r/r`` completes F; volumes carry
    the weight ``2 pi r``."""

    def __init__(self, mesh, axisymmetric: bool):
        if axisymmetric and mesh.dim != 2:
            raise ConfigError("the axisymmetric mode needs a 2-D mesh of the r–z section")
        if not axisymmetric and mesh.dim != 3:
            raise ConfigError("the 3-D mode needs a 3-D mesh")
        self.axisymmetric = axisymmetric
        self.weight = 2 * math.pi * ng.x if axisymmetric else ng.CF(1.0)

    def F(self, u):
        if not self.axisymmetric:
            return ng.Id(3) + ng.Grad(u)
        g = ng.Grad(u)
        hoop = 1 + u[0] / ng.x
        return ng.CF((1 + g[0, 0], g[0, 1], 0, g[1, 0], 1 + g[1, 1], 0, 0, 0, hoop), dims=(3, 3))

    def surface_F(self, u):
        """``F^ = P^T + grad_s u`` on a boundary, as a 3x3 tensor (rank 2 on the tangent
        plane); in the axisymmetric mode the hoop stretch completes it."""
        d = 2 if self.axisymmetric else 3
        n = ng.specialcf.normal(d)
        Fs = ng.Id(d) - ng.OuterProduct(n, n) + ng.Grad(u).Trace()
        if not self.axisymmetric:
            return Fs
        hoop = 1 + u[0] / ng.x
        return ng.CF((Fs[0, 0], Fs[0, 1], 0, Fs[1, 0], Fs[1, 1], 0, 0, 0, hoop), dims=(3, 3))

    def surface_grad(self, scalar):
        """Surface gradient of a scalar field on a boundary (zero hoop component in 2-D)."""
        g = ng.grad(scalar).Trace()
        return ng.CF((g[0], g[1], 0)) if self.axisymmetric else g

    def grad(self, scalar):
        """Reference gradient of a scalar field, with a zero hoop component in 2-D."""
        g = ng.grad(scalar)
        return ng.CF((g[0], g[1], 0)) if self.axisymmetric else g


def area_stretch(Fs):
    """``J_s = sqrt(det C_s)`` from the 3x3 ``F^``: the second invariant of ``C_s = F^T F^``,
    whose third eigenvalue (along the reference normal) is zero."""
    C = Fs.trans * Fs
    I1 = ng.Trace(C)
    return ng.sqrt(0.5 * (I1**2 - ng.Trace(C * C)))

