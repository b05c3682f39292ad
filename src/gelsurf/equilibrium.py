"""Free-swelling equilibrium `eq:chemeq2` as algebra.

Both lines of `eq:chemeq2` have one form: the body line with ``(G, chi,
lambda_o, Omega)``, the membrane line with ``(Gs, chi_s, lambda_so, Omega)``
(the molar volume ``Omega``, *not* ``Omega_s``).  ``lambda`` is the stretch
from the reference state, ``s = lambda * lambda_o`` the total stretch from the
dry state and ``xi = s**3 - 1`` the solvent volume per dry volume.

With constant ``chi`` the left side rises from -inf (dry) to a single positive
maximum and decays to 0+ as ``s -> inf``.  So ``mu_e <= 0`` has one root, while
``0 < mu_e < max`` has two: a minimum of the grand potential and, at larger
stretch, a maximum beyond which the gel would swell without bound (the grand
potential is unbounded below).  The minimum is returned, a metastable state.
"""

from __future__ import annotations

import numpy as np

from .errors import ConfigError
from .flory_rehner import R_GAS, body_grand_energy, mixing_potential

S_MAX = 1.0e3  # largest total stretch from dry that the root scan explores
_POINTS_PER_DECADE = 64  # density of the log-spaced scan in xi = s^3 - 1
_LOG_TINY = np.log(np.finfo(float).tiny)


def _potential_of_xi(xi, G, chi, omega, T):
    """Left side of `eq:chemeq2` times RT, as a function of ``xi = s^3 - 1`` (J/mol)."""
    return R_GAS * T * mixing_potential(xi, chi) + G * omega / np.cbrt(1 + xi)


def chemical_potential(stretch, *, G, chi, lambda_o, omega, T):
    """``mu_e`` (J/mol) of free swelling at stretch ``lambda`` from the reference (`eq:chemeq2`)."""
    return _potential_of_xi((stretch * lambda_o) ** 3 - 1, G, chi, omega, T)


def bath_potential(lambda_o, *, G, chi, omega, T):
    """Bath potential in equilibrium with the reference state: `eq:chemeq2` at ``lambda = 1``."""
    return chemical_potential(1.0, G=G, chi=chi, lambda_o=lambda_o, omega=omega, T=T)


def grand_potential(total_stretch, mu_e, *, G, chi, omega, T):
    """Grand potential per dry volume of a free isotropic state at total stretch ``s``:
    ``(G/2)(3 s^2 - 3) + (RT/Omega) mixing_energy(s^3 - 1, chi) - mu_e (s^3 - 1)/Omega``
    (J/m^3); stationary in ``s`` exactly at the roots of `eq:chemeq2`."""
    s = np.asarray(total_stretch, dtype=float)
    return body_grand_energy(3 * s**2, s**3, mu_e, G=G, chi=chi, lambda_o=1.0, omega=omega, T=T)


def _check_inputs(mu_e, G, chi, lambda_o, omega, T):
    values = dict(mu_e=mu_e, G=G, chi=chi, lambda_o=lambda_o, omega=omega, T=T)
    for name, v in values.items():
        if not np.isfinite(v):
            raise ConfigError(f"free swelling: {name} = {v} is not a finite number")
    for name, v, ok, need in (
        ("G", G, G >= 0, ">= 0"),
        ("lambda_o", lambda_o, lambda_o >= 1, ">= 1"),
        ("omega", omega, omega > 0, "> 0"),
        ("T", T, T > 0, "> 0"),
    ):
        if not ok:
            raise ConfigError(f"free swelling: {name} = {v} must be {need}")


def bisect_roots(residual, a, b, fa, fb):
    """The roots of ``residual`` in the brackets ``[a, b]`` (arrays; its values ``fa``, ``fb``
    there differ in sign) to the last bit: bisected until ``a`` and ``b`` are neighbouring
    floats, then the end where ``|residual|`` is smaller."""
    while True:
        m = 0.5 * (a + b)
        inside = (a < m) & (m < b)
        if not inside.any():
            return np.where(np.abs(fa) <= np.abs(fb), a, b)
        fm = residual(m)
        right = inside & (np.sign(fm) == np.sign(fa))  # the sign changes in [m, b]
        left = inside & ~right
        a, fa = np.where(right, m, a), np.where(right, fm, fa)
        b, fb = np.where(left, m, b), np.where(left, fm, fb)


def _xi_roots(mu_e, G, chi, omega, T):
    """All roots ``xi`` of `eq:chemeq2` with ``s`` in (1, S_MAX], ascending."""
    rt = R_GAS * T
    # mu(xi)/RT <= log(xi) + 1 + max(chi, 0) + G Omega/RT, so the residual is negative below:
    log_lo = mu_e / rt - 1 - max(chi, 0.0) - G * omega / rt - np.log(2.0)
    if log_lo < _LOG_TINY:
        network = G * omega / rt
        cause = ("mu_e is too negative" if mu_e / rt <= -max(network, chi, 0.0) else
                 "the network is too stiff for its solvent (G Omega/RT too large)" if network >= max(chi, 0.0) else
                 "chi is too large")
        raise ConfigError(
            f"free swelling: at mu_e = {mu_e:.6g} J/mol the gel is dry to machine precision: {cause} "
            f"(mu_e/RT = {mu_e / rt:.4g}, G Omega/RT = {network:.4g} with G = {G:g} Pa, Omega = {omega:g} m^3/mol, "
            f"T = {T:g} K; chi = {chi:g})"
        )
    log_hi = 3 * np.log(S_MAX)
    if log_lo >= log_hi:  # the residual is negative up to the largest stretch explored
        raise ConfigError(
            f"free swelling: no equilibrium for mu_e = {mu_e:.6g} J/mol (mu_e/RT = {mu_e / rt:.4g}; G = {G:g} Pa, "
            f"chi = {chi:g}, T = {T:g} K, Omega = {omega:g} m^3/mol): the gel would swell without bound "
            f"(beyond a stretch of {S_MAX:g} from dry)"
        )
    n = max(2, int(np.ceil((log_hi - log_lo) / np.log(10) * _POINTS_PER_DECADE)))
    xi = np.exp(np.linspace(log_lo, log_hi, n))

    def residual(x):
        return _potential_of_xi(x, G, chi, omega, T) - mu_e

    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # a number too large: the message says so
        f = residual(xi)
    if not np.all(np.isfinite(f)):
        raise ConfigError(f"free swelling: eq:chemeq2 is not finite for G = {G:g} Pa, chi = {chi:g}, "
                          f"Omega = {omega:g} m^3/mol, T = {T:g} K, mu_e = {mu_e:.6g} J/mol (a number too large)")
    brackets = np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0)
    roots = [*xi[f == 0], *bisect_roots(residual, xi[brackets], xi[brackets + 1], f[brackets], f[brackets + 1])]
    if not roots:
        raise ConfigError(
            f"free swelling: no equilibrium for mu_e = {mu_e} J/mol (G = {G} Pa, chi = {chi}, "
            f"T = {T} K, Omega = {omega} m^3/mol): the largest free-swelling potential is "
            f"{f.max() + mu_e:.6g} J/mol, so the gel would swell without bound"
        )
    return np.sort(np.asarray(roots))


def swelling_roots(mu_e, *, G, chi, lambda_o, omega, T):
    """All stretches ``lambda`` (from the reference) solving `eq:chemeq2` with total stretch
    in (1, S_MAX], ascending.  Scalar inputs; raises ConfigError if there is none."""
    _check_inputs(mu_e, G, chi, lambda_o, omega, T)
    return np.cbrt(1 + _xi_roots(mu_e, G, chi, omega, T)) / lambda_o


def _stretch(mu_e, G, chi, lambda_o, omega, T):
    _check_inputs(mu_e, G, chi, lambda_o, omega, T)
    s = np.cbrt(1 + _xi_roots(mu_e, G, chi, omega, T))
    if s.size > 1:
        s = s[np.argmin(grand_potential(s, mu_e, G=G, chi=chi, omega=omega, T=T))]
    return float(np.atleast_1d(s)[0]) / lambda_o


def swelling_stretch(mu_e, *, G, chi, lambda_o, omega, T):
    """Free-swelling stretch ``lambda`` from the reference for bath ``mu_e`` (`eq:chemeq2`);
    among several roots the one of lowest :func:`grand_potential`.  Broadcasts over all
    arguments; scalars in, float out."""
    args = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (mu_e, G, chi, lambda_o, omega, T)))
    out = np.empty(args[0].shape)
    for idx in np.ndindex(out.shape):
        out[idx] = _stretch(*(float(a[idx]) for a in args))
    return float(out) if out.ndim == 0 else out


def reference_stretch(mu_e, *, G, chi, omega, T):
    """Initial swelling stretch ``lambda_o`` from dry in equilibrium with bath ``mu_e``."""
    return swelling_stretch(mu_e, G=G, chi=chi, lambda_o=1.0, omega=omega, T=T)
