"""The swelling material surface: a thin gel membrane on part S of the body's boundary.

Never meshed through its thickness: S carries the surface deformation ``F^ = P^T + grad_s u``
(u continuous up to S), the latent thickness stretch ``delta`` and, through the continuity
of chemical potential `eq:contcond`, the body's own mu as ``mu_s``.  The energy is the
paper's psi_s (`eq:flory3d` integrated through the thickness) with c_s eliminated by
`eq:areaconstraint`; its delta-stationarity is the thickness balance `eq:balathick`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from .chi import ConstantChi
from .errors import require_bounds


@dataclass(frozen=True)
class Membrane:
    """A gel membrane on the boundary region ``region`` ("top" or "top|rim").

    ``Gs``, ``chi_s`` (a chi(T) law or number), ``lambda_so`` (reference swelling stretch
    from dry), ``h`` (reference thickness, m), ``Ds`` (surface diffusivity of the solvent,
    `eq:fluxsurf`), ``omega`` (solvent molar volume; Omega_s = Omega/h), ``c_n`` (normal
    thickness load of `eq:balathick`, N/m^2), ``k`` (interface resistance of the paper's
    Remark after `eq:fluxsurf`, (mu|S - mu_s) = k h.m, in J s m^2/mol^2; 0 = continuity
    `eq:contcond`), ``surface_tension`` (gamma of the membrane's outer face, N/m: the energy
    gamma J_s per reference area; not in the paper, 0 by default)."""

    region: str
    Gs: float
    lambda_so: float
    h: float
    Ds: float
    omega: float = 6e-5
    chi_s: Callable = field(default=ConstantChi(0.2))
    c_n: float = 0.0
    k: float = 0.0
    surface_tension: float = 0.0

    def __post_init__(self):
        if not callable(self.chi_s):
            object.__setattr__(self, "chi_s", ConstantChi(float(self.chi_s)))
        require_bounds(self, "membrane", {"Gs": (0.0, True), "h": (0.0, True), "omega": (0.0, True),
                                          "lambda_so": (1.0, True), "Ds": (0.0, False), "k": (0.0, False),
                                          "c_n": (None, False), "surface_tension": (0.0, False)})

    @property
    def omega_s(self):
        """Equivalent molar volume ``Omega_s = Omega / h`` (`eq:areaconstraint`)."""
        return self.omega / self.h
