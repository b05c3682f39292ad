"""The swelling material surface: a thin gel membrane on part S of the body's boundary.

Never meshed through its thickness: S carries the surface deformation ``F^ = P^T + grad_s u``
(u continuous up to S), the latent thickness stretch ``delta`` and, through the continuity
of chemical potential `eq:contcond`, the body's own mu as ``mu_s``.  The energy is the
paper's psi_s (`eq:flory3d` integrated through the thickness) with c_s eliminated by
`eq:areaconstraint`; its delta-stationarity is the thickness balance `eq:balathick`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

from .chi import ConstantChi
from .errors import ConfigError


@dataclass(frozen=True)
class Membrane:
    """A gel membrane on the boundary region ``region`` ("top" or "top|rim").

    ``Gs``, ``chi_s`` (a chi(T) law or number), ``lambda_so`` (reference swelling stretch
    from dry), ``h`` (reference thickness, m), ``Ds`` (surface diffusivity of the solvent,
    `eq:fluxsurf`), ``omega`` (solvent molar volume; Omega_s = Omega/h), ``c_n`` (normal
    thickness load of `eq:balathick`, N/m^2), ``k`` (interface resistance of the paper's
    Remark after `eq:fluxsurf`, (mu|S - mu_s) = k h.m, in J s m^2/mol^2; 0 = continuity
    `eq:contcond`)."""

    region: str
    Gs: float
    lambda_so: float
    h: float
    Ds: float
    omega: float = 6e-5
    chi_s: Callable = field(default=ConstantChi(0.2))
    c_n: float = 0.0
    k: float = 0.0

    def __post_init__(self):
        if not callable(self.chi_s):
            object.__setattr__(self, "chi_s", ConstantChi(float(self.chi_s)))
        for name, low in (("Gs", 0.0), ("h", 0.0), ("omega", 0.0), ("lambda_so", 1.0)):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > low):
                raise ConfigError(f"membrane.{name} = {value!r} must be a finite number > {low:g}")
        if not (math.isfinite(self.Ds) and self.Ds >= 0):
            raise ConfigError(f"membrane.Ds = {self.Ds!r} must be a finite number >= 0")
        if not (math.isfinite(self.k) and self.k >= 0):
            raise ConfigError(f"membrane.k = {self.k!r} must be a finite number >= 0")
        if not math.isfinite(self.c_n):
            raise ConfigError(f"membrane.c_n = {self.c_n!r} must be finite")

    @property
    def omega_s(self):
        """Equivalent molar volume ``Omega_s = Omega / h`` (`eq:areaconstraint`)."""
        return self.omega / self.h
