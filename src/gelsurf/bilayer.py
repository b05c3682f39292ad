"""The paper's analytic plane-bending bilayer model of the crawler (after `fig:crawler`).

Section of width ``b`` and height ``h0``, ``z`` in ``[-h0/2, h0/2]`` from the axis
``z = 0``; the coating occupies the bottom ``[-h0/2, -h0/2 + beta h0]``.  Plane sections:
``lambda(z) = Lambda_o (1 + z Lambda_o kappa)``; stresses ``3G (lambda/lambda_f - 1)`` in the
body and ``3Gs (lambda/lambda_fs - 1)`` in the coating, with the free stretches from
`eq:chemeq2`.  Zero force and moment resultants give two linear equations in
``Lambda_o`` and ``Lambda_1 = kappa Lambda_o^2``.

Sign of ``kappa``: positive when fibres at larger ``z`` are longer, i.e. a coating that
shrinks more than the body (``lambda_fs < lambda_f``) gives ``kappa > 0``: the coated
bottom is the shorter, concave side, the beam arches with its ends down.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .equilibrium import swelling_stretch
from .errors import ConfigError


@dataclass(frozen=True)
class BilayerAxis:
    """Axis stretch ``Lambda_o`` and curvature ``kappa`` (1/m, reference length), and the free
    stretches ``lambda_f`` (body) and ``lambda_fs`` (coating) from the reference state."""

    Lambda_o: float | np.ndarray
    kappa: float | np.ndarray
    lambda_f: float | np.ndarray
    lambda_fs: float | np.ndarray


def _section(z1, z2, b):
    """Area, static moment and moment of inertia about ``z = 0`` of ``b x [z1, z2]``."""
    return b * (z2 - z1), b * (z2**2 - z1**2) / 2, b * (z2**3 - z1**3) / 3


def bilayer_axis(*, G, Gs, chi, chi_s, lambda_o, lambda_so, mu_e, omega, T, h0, b, beta):
    """Solve the paper's two resultant equations for ``(Lambda_o, kappa)``; broadcasts over
    ``chi_s`` (and the other material arguments)."""
    for name, v in (("h0", h0), ("b", b)):
        if not v > 0:
            raise ConfigError(f"bilayer: {name} = {v} must be > 0")
    if not 0 < beta < 1:
        raise ConfigError(f"bilayer: beta = {beta} must lie in (0, 1)")
    lambda_f = swelling_stretch(mu_e, G=G, chi=chi, lambda_o=lambda_o, omega=omega, T=T)
    lambda_fs = swelling_stretch(mu_e, G=Gs, chi=chi_s, lambda_o=lambda_so, omega=omega, T=T)
    z_i = -h0 / 2 + beta * h0  # body/coating interface
    A, S, I = _section(z_i, h0 / 2, b)
    A_s, S_s, I_s = _section(-h0 / 2, z_i, b)
    k, k_s = G / lambda_f, Gs / lambda_fs
    a11, a12, a22 = A * k + A_s * k_s, S * k + S_s * k_s, I * k + I_s * k_s
    r1, r2 = A * G + A_s * Gs, S * G + S_s * Gs
    det = a11 * a22 - a12**2
    Lambda_o = (r1 * a22 - r2 * a12) / det
    Lambda_1 = (a11 * r2 - a12 * r1) / det
    return BilayerAxis(Lambda_o, Lambda_1 / Lambda_o**2, lambda_f, lambda_fs)
