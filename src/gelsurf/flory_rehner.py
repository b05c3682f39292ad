"""Flory–Rehner free energy of the body and of the swelling material surface.

One source for both worlds: every function here is plain arithmetic plus a
logarithm, so it accepts NumPy arrays (the algebraic core) *and* NGSolve
coefficient functions (the finite-element forms, which differentiate them
symbolically).

Notation (paper, `eq:flory3d`): the swelling ratio from the dry state is
``s3 = Jo * J = 1 + xi`` with ``xi = Omega * Jo * c`` the solvent volume per
dry polymer volume, ``Jo = lambda_o**3``.  The swelling constraint
`eq:swellingconstr` ties ``c`` to ``J``; `eq:areaconstraint` ties ``c_s`` to
``delta * J_s`` in the same way (with ``Omega_s = Omega / h``).
"""

from __future__ import annotations

import numpy as np

R_GAS = 8.314462618  # J / (mol K)


def log_any(x):
    """Natural log for NumPy values and NGSolve coefficient functions alike."""
    if type(x).__module__.startswith("ngsolve"):
        import ngsolve

        return ngsolve.log(x)
    return np.log(x)


# --- mixing part (dimensionless, per dry volume) ---------------------------------


def mixing_energy(xi, chi):
    """Flory–Huggins mixing energy ``xi log(xi/(1+xi)) + chi xi/(1+xi)`` (bracket of `eq:flory3d`)."""
    return xi * log_any(xi / (1 + xi)) + chi * xi / (1 + xi)


def mixing_potential(xi, chi):
    """``d(mixing_energy)/d(xi)``: the mixing chemical potential over RT (`eq:constbody`, `eq:constmusurf`)."""
    return log_any(xi / (1 + xi)) + 1 / (1 + xi) + chi / (1 + xi) ** 2


# --- concentrations from the swelling constraints --------------------------------


def reference_concentration(lambda_o, omega):
    """``c_o = (lambda_o^3 - 1)/(Omega lambda_o^3)``: solvent per reference volume (body) or,
    with ``omega = Omega_s = Omega/h``, per reference area (membrane, `eq:swellingconstrsurf`)."""
    jo = lambda_o**3
    return (jo - 1) / (omega * jo)


def concentration(volume_ratio, lambda_o, omega):
    """``c = c_o + (J - 1)/Omega`` (`eq:swellingconstr`); for the membrane pass
    ``volume_ratio = delta * J_s`` and ``omega = Omega_s`` (`eq:areaconstraint`)."""
    return reference_concentration(lambda_o, omega) + (volume_ratio - 1) / omega


def volume_ratio(c, lambda_o, omega):
    """Inverse of :func:`concentration`: ``J = 1 + Omega (c - c_o)``."""
    return 1 + omega * (c - reference_concentration(lambda_o, omega))


# --- body (per unit reference volume) --------------------------------------------


def body_energy(I1, J, *, G, chi, lambda_o, omega, T):
    """Body free energy `eq:flory3d` with ``c`` eliminated by `eq:swellingconstr`.

    ``I1 = F:F`` (``tr C``), ``J = det F``.  Returns J/m^3.
    """
    jo = lambda_o**3
    elastic = 0.5 * G / jo * (lambda_o**2 * I1 - 3)
    return elastic + R_GAS * T / (omega * jo) * mixing_energy(jo * J - 1, chi)


def body_chemical_potential_mixing(J, *, chi, lambda_o, T):
    """``d psi / d c`` at fixed F (the constitutively determinate part of `eq:constbody`_2), J/mol."""
    return R_GAS * T * mixing_potential(lambda_o**3 * J - 1, chi)


def body_pressure(mu, J, *, chi, lambda_o, omega, T):
    """Solvent pressure ``p = (mu - d psi/d c)/Omega`` from `eq:constbody`_2, Pa."""
    return (mu - body_chemical_potential_mixing(J, chi=chi, lambda_o=lambda_o, T=T)) / omega


def body_grand_energy(I1, J, mu, *, G, chi, lambda_o, omega, T):
    """``W(F, mu) = psi(F, c(J)) - mu c(J)``: the energy whose F-derivative is the stress
    ``S = dpsi/dF - p J F^{-T}`` of `eq:constbody` (with ``p`` from ``mu``), and whose
    mu-derivative is ``-c``.  Basis of the u–mu mixed form."""
    psi = body_energy(I1, J, G=G, chi=chi, lambda_o=lambda_o, omega=omega, T=T)
    return psi - mu * concentration(J, lambda_o, omega)


def body_stress(F, mu, *, G, chi, lambda_o, omega, T):
    """First Piola–Kirchhoff stress `eq:constbody`_1 for NumPy arrays ``F[..., 3, 3]``."""
    F = np.asarray(F, dtype=float)
    J = np.linalg.det(F)
    p = body_pressure(mu, J, chi=chi, lambda_o=lambda_o, omega=omega, T=T)
    FinvT = np.swapaxes(np.linalg.inv(F), -1, -2)
    return G / lambda_o * F - (p * J)[..., None, None] * FinvT


# --- membrane (per unit reference area) ------------------------------------------


def membrane_energy(I1s, delta, Js, *, Gs, chi_s, lambda_so, h, omega, T):
    """Membrane free energy psi_s (the paper's thickness integral of `eq:flory3d`) with
    ``c_s`` eliminated by `eq:areaconstraint`.  ``I1s = tr C_s``.  Returns J/m^2."""
    jso = lambda_so**3
    omega_s = omega / h
    elastic = 0.5 * Gs * h / jso * (lambda_so**2 * (I1s + delta**2) - 3)
    return elastic + R_GAS * T / (omega_s * jso) * mixing_energy(jso * delta * Js - 1, chi_s)


def membrane_pressure(delta, Js, *, Gs, lambda_so, h, c_n=0.0):
    """Surface solvent pressure `eq:constsurfpress`: ``p_s = (Gs/lambda_so) h delta/Js - c_n/Js``."""
    return Gs / lambda_so * h * delta / Js - c_n / Js


def membrane_chemical_potential(delta, Js, *, Gs, chi_s, lambda_so, h, omega, T, c_n=0.0):
    """Surface chemical potential `eq:constmusurf` (J/mol)."""
    xi = lambda_so**3 * delta * Js - 1
    p_s = membrane_pressure(delta, Js, Gs=Gs, lambda_so=lambda_so, h=h, c_n=c_n)
    return R_GAS * T * mixing_potential(xi, chi_s) + omega / h * p_s


def membrane_grand_energy(I1s, delta, Js, mu, *, Gs, chi_s, lambda_so, h, omega, T, c_n=0.0):
    """``W_s = psi_s - mu c_s - c_n delta``: stationary in delta exactly when the thickness
    balance `eq:balathick` holds with ``mu_s = mu`` (`eq:contcond`)."""
    psi = membrane_energy(I1s, delta, Js, Gs=Gs, chi_s=chi_s, lambda_so=lambda_so, h=h, omega=omega, T=T)
    return psi - mu * concentration(delta * Js, lambda_so, omega / h) - c_n * delta
