"""Small-strain limit of the gel model about its reference state: the consolidation
coefficient and the classical uptake of a laterally confined slab (Terzaghi), the
analytic reference for the early-time square-root-of-time law."""

from __future__ import annotations

import numpy as np

from . import flory_rehner as fr


def oedometric_potential_slope(*, G, chi, lambda_o, omega, T):
    """``d mu / d J`` along drained uniaxial strain at zero axial stress (J/mol): from
    `eq:constbody` with F = diag(J, 1, 1), ``S_11 = 0`` gives ``p = G J/lambda_o``, so
    ``mu = dpsi/dc + Omega G J / lambda_o``; the slope is taken at J = 1."""
    jo = lambda_o**3
    xi = jo - 1
    mixing_curvature = (1 + xi - 2 * chi * xi) / (xi * (1 + xi) ** 3)
    return fr.R_GAS * T * jo * mixing_curvature + omega * G / lambda_o


def consolidation_coefficient(*, G, chi, lambda_o, omega, T, D):
    """``c_v = (Omega c_o D / RT) d mu/d J`` (m^2/s): the diffusivity of swelling in a confined slab."""
    c_o = fr.reference_concentration(lambda_o, omega)
    slope = oedometric_potential_slope(G=G, chi=chi, lambda_o=lambda_o, omega=omega, T=T)
    return omega * c_o * D / (fr.R_GAS * T) * slope


def slab_uptake_fraction(t, length, c_v, terms=200):
    """Fraction of the final uptake taken by a slab of thickness ``length`` open to the bath
    on one face and impermeable on the other, after a step of the bath at t = 0:
    ``1 - sum 8/((2n+1)^2 pi^2) exp(-(2n+1)^2 pi^2 c_v t / (4 L^2))``.  Early on it is
    ``2 sqrt(c_v t / (pi L^2))``."""
    t = np.asarray(t, dtype=float)
    k = 2 * np.arange(terms) + 1
    series = 8 / (k**2 * np.pi**2) * np.exp(-np.multiply.outer(t, k**2) * np.pi**2 * c_v / (4 * length**2))
    return 1 - series.sum(axis=-1)
