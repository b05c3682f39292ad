"""A gel of compressible constituents: the open peer's model (GEL2_3d_swell.py of
SolidMechanicsCoupledTheories/example_codes, after Chester & Anand), not the paper's.

The paper's constituents are incompressible (`eq:swellingconstr` ties c to J).  Here the
mixture has a bulk modulus K: with ``xi = Omega c`` the solvent volume per volume of the
mesh (c per mesh volume) and ``J_e = J / (1 + xi)`` the elastic volume change,

    S  = G (F - F^-T) - J p F^-T,     p = -K ln(J_e) / J_e,               (stress, pressure)
    mu = RT mixing_potential(xi, chi) + Omega J_e p,                      (chemical potential)

a neo-Hookean network with the -G ln J term, stress free at F = I: the mesh is the
network's natural state, which holds ``xi = lambda_o^3 - 1`` of solvent at t = 0 (the
peer's phi0 = lambda_o^-3).  The peer's pressure equation is solved pointwise here (it
interpolates p in P1).  As K -> oo, J_e -> 1 and c -> (J - 1)/Omega.  These equations are
not the derivatives of one energy (they differ from those of ``K (1 + xi) (ln J_e)^2 / 2``
by ``Omega K (ln J_e)^2 / 2`` in mu); they are the peer's, as it solves them.

Every function is plain arithmetic plus a logarithm, for NumPy values and NGSolve
coefficient functions alike (see :mod:`gelsurf.flory_rehner`).
"""

from __future__ import annotations

import numpy as np

from .errors import ConfigError
from .flory_rehner import R_GAS, log_any, mixing_energy, mixing_potential


def initial_concentration(lambda_o, omega):
    """Solvent per mesh volume at t = 0, ``(lambda_o^3 - 1)/Omega`` (mol/m^3)."""
    return (lambda_o**3 - 1) / omega


def elastic_volume_ratio(J, c, omega):
    """``J_e = J / (1 + Omega c)``."""
    return J / (1 + omega * c)


def pressure(J, c, *, K, omega):
    """``p = -K ln(J_e) / J_e`` (Pa), the peer's pressure equation ``p J_e / K + ln J_e = 0``."""
    Je = elastic_volume_ratio(J, c, omega)
    return -K * log_any(Je) / Je


def network_energy(I1, J, *, G):
    """``G/2 (I1 - 3 - 2 ln J)`` per mesh volume (J/m^3)."""
    return 0.5 * G * (I1 - 3 - 2 * log_any(J))


def volumetric_energy(J, c, *, K, omega):
    """``K (1 + Omega c) (ln J_e)^2 / 2`` per mesh volume (J/m^3): its J-derivative is ``-p``, its
    c-derivative the peer's ``Omega J_e p`` plus ``Omega K (ln J_e)^2 / 2`` (see above)."""
    return 0.5 * K * (1 + omega * c) * log_any(elastic_volume_ratio(J, c, omega)) ** 2


def potential_excess(J, c, *, K, omega):
    """``Omega K (ln J_e)^2 / 2`` (J/mol): by how much the c-derivative of
    :func:`volumetric_energy` exceeds the peer's volumetric potential ``Omega J_e p``."""
    return 0.5 * omega * K * log_any(elastic_volume_ratio(J, c, omega)) ** 2


def mixing_energy_density(c, *, chi, omega, T):
    """``RT/Omega mixing_energy(Omega c, chi)`` per mesh volume (J/m^3); its c-derivative is
    ``RT mixing_potential(Omega c, chi)``."""
    return R_GAS * T / omega * mixing_energy(omega * c, chi)


def chemical_potential(J, c, *, chi, K, omega, T):
    """``mu = RT mixing_potential(Omega c, chi) + Omega J_e p`` (J/mol)."""
    Je = elastic_volume_ratio(J, c, omega)
    return R_GAS * T * mixing_potential(omega * c, chi) + omega * Je * pressure(J, c, K=K, omega=omega)


def bath_potential(lambda_o, *, chi, T):
    """The peer's initial and bath potential ``RT (ln(1 - phi0) + phi0 + chi phi0^2)``,
    ``phi0 = lambda_o^-3``: the mixing part alone (its initial pressure is left out)."""
    return R_GAS * T * mixing_potential(lambda_o**3 - 1, chi)


def free_swelling(mu_e, *, G, chi, K, omega, T):
    """(lambda, c): the stretch from the mesh (network natural) state and the solvent per
    mesh volume of a free, stress-free isotropic gel in a bath ``mu_e``: the roots of
    ``G (lambda^2 - 1) + K (1 + Omega c) ln J_e = 0`` (zero stress) and of
    ``mu_e = mu(J, c)``, ``J = lambda^3``."""

    from .equilibrium import bisect_roots

    def root(f, a, b):  # the root of f in [a, b] (values of opposite signs there), to the last bit
        a, b = np.atleast_1d(a), np.atleast_1d(b)
        return bisect_roots(f, a, b, f(a), f(b))

    def solvent_at(lam):  # the zero-stress xi for a stretch: J_e from the stress balance
        # G(lam^2-1) + K (1+xi) ln(lam^3/(1+xi)) = 0: decreasing in xi for xi > lam^3/e - 1
        f = lambda xi: G * (lam**2 - 1) + K * (1 + xi) * np.log(lam**3 / (1 + xi))  # noqa: E731
        return root(f, lam**3 / np.e - 1, lam**3 * 10)

    def residual(log_lam):
        lam = np.exp(log_lam)
        xi = solvent_at(lam)
        return chemical_potential(lam**3, xi / omega, chi=chi, K=K, omega=omega, T=T) - mu_e

    # xi -> 0+ and mu -> -oo as lambda -> 1+ (no solvent: the network's natural state)
    low, high = 1e-12, np.log(1e2)
    if not residual(high) > 0:
        raise ConfigError(f"free swelling of the compressible gel: no stretch below 100 balances mu_e = {mu_e:g} J/mol")
    lam = float(np.exp(root(residual, low, high))[0])
    return lam, float(solvent_at(lam)[0] / omega)
