"""Flory–Rehner energies: derivatives, free swelling (`eq:pressfreeswell`, `eq:chemeq2`), constraints."""

import numpy as np
import pytest

from gelsurf import flory_rehner as fr
from gelsurf.equilibrium import chemical_potential

BODY = dict(G=1.0e4, chi=0.2, lambda_o=1.5, omega=6e-5, T=298.0)
MEMB = dict(Gs=2.0e4, chi_s=0.35, lambda_so=1.3, h=1e-6, omega=6e-5, T=298.0)
F0 = np.array([[1.10, 0.05, -0.02], [0.03, 0.95, 0.04], [-0.01, 0.02, 1.05]])


def W_of_F(F, mu):
    return fr.body_grand_energy(np.sum(F * F), np.linalg.det(F), mu, **BODY)


def fd_gradient(f, x, h):
    g = np.zeros_like(x)
    for idx in np.ndindex(x.shape):
        e = np.zeros_like(x)
        e[idx] = h
        g[idx] = (f(x + e) - f(x - e)) / (2 * h)
    return g


def test_body_stress_is_dW_dF():
    mu = -80.0
    S = fr.body_stress(F0, mu, **BODY)
    S_fd = fd_gradient(lambda F: W_of_F(F, mu), F0, 1e-6)
    assert np.max(np.abs(S - S_fd)) < 1e-6 * np.max(np.abs(S))
    assert np.max(np.abs(S)) > 1e2  # a genuinely stressed state


def test_body_stress_vectorised_over_points():
    Fs = np.stack([F0, np.eye(3) * 1.02, F0.T])
    S = fr.body_stress(Fs, -50.0, **BODY)
    for k in range(3):
        assert np.allclose(S[k], fr.body_stress(Fs[k], -50.0, **BODY), rtol=1e-14, atol=0)


def test_dW_dmu_is_minus_concentration():
    mu, dmu = -80.0, 1e-3
    dW = (W_of_F(F0, mu + dmu) - W_of_F(F0, mu - dmu)) / (2 * dmu)
    c = fr.concentration(np.linalg.det(F0), BODY["lambda_o"], BODY["omega"])
    assert dW == pytest.approx(-c, rel=1e-7)


@pytest.mark.parametrize("lam", [0.8, 1.0, 1.37])
def test_free_swelling_stress_vanishes_at_chemeq2(lam):
    mu = chemical_potential(lam, **BODY)
    S = fr.body_stress(lam * np.eye(3), mu, **BODY)
    assert np.max(np.abs(S)) < 1e-12 * BODY["G"]
    # any other bath leaves a stress of order Delta mu / Omega
    S_off = fr.body_stress(lam * np.eye(3), mu + 1.0, **BODY)
    assert np.max(np.abs(S_off)) > 0.5 / BODY["omega"] * lam**2


@pytest.mark.parametrize("lam", [0.9, 1.0, 1.2])
def test_free_swelling_pressure(lam):
    """`eq:pressfreeswell`: p = G/(lambda_o lambda)."""
    mu = chemical_potential(lam, **BODY)
    p = fr.body_pressure(mu, lam**3, chi=BODY["chi"], lambda_o=BODY["lambda_o"], omega=BODY["omega"], T=BODY["T"])
    assert p == pytest.approx(BODY["G"] / (BODY["lambda_o"] * lam), rel=1e-9)


def test_membrane_dW_ddelta_is_chemical_potential_mismatch():
    """dW_s/d delta = (J_s/Omega_s)(mu_s - mu) - c_n: stationary iff mu_s == mu (`eq:balathick`)."""
    I1s, delta, Js, mu, c_n = 2.3, 1.07, 1.12, -60.0, 0.3
    omega_s = MEMB["omega"] / MEMB["h"]
    for cn in (0.0, c_n):
        dd = 1e-6

        def W(d, cn=cn):
            return fr.membrane_grand_energy(I1s, d, Js, mu, c_n=cn, **MEMB)

        dW = (W(delta + dd) - W(delta - dd)) / (2 * dd)
        mu_s = fr.membrane_chemical_potential(delta, Js, c_n=cn, **MEMB)
        expected = Js / omega_s * (mu_s - mu)
        assert dW == pytest.approx(expected, rel=1e-6)
        # the stationary point: with mu = mu_s the derivative vanishes
        W0 = lambda d, mu_s=mu_s, cn=cn: fr.membrane_grand_energy(I1s, d, Js, mu_s, c_n=cn, **MEMB)  # noqa: E731
        assert abs((W0(delta + dd) - W0(delta - dd)) / (2 * dd)) < 1e-7 * abs(expected)


@pytest.mark.parametrize("lam_s", [0.85, 1.0, 1.25])
def test_membrane_free_swelling_is_membrane_line_of_chemeq2(lam_s):
    """F_s = lam_s, delta = lam_s: mu_s is the membrane line of `eq:chemeq2` (with Omega, not
    Omega_s), p_s = Gs h/(lambda_so lam_s) (`eq:pressfreeswell`), W_s is stationary in both
    the in-plane stretch and delta."""
    mu_line = chemical_potential(lam_s, G=MEMB["Gs"], chi=MEMB["chi_s"], lambda_o=MEMB["lambda_so"],
                                 omega=MEMB["omega"], T=MEMB["T"])
    mu_s = fr.membrane_chemical_potential(lam_s, lam_s**2, **MEMB)
    assert mu_s == pytest.approx(mu_line, rel=1e-12)
    p_s = fr.membrane_pressure(lam_s, lam_s**2, Gs=MEMB["Gs"], lambda_so=MEMB["lambda_so"], h=MEMB["h"])
    assert p_s == pytest.approx(MEMB["Gs"] * MEMB["h"] / (MEMB["lambda_so"] * lam_s), rel=1e-14)

    def W(lam, delta):
        return fr.membrane_grand_energy(2 * lam**2, delta, lam**2, mu_line, **MEMB)

    d = 1e-6
    d_lam = (W(lam_s + d, lam_s) - W(lam_s - d, lam_s)) / (2 * d)
    d_delta = (W(lam_s, lam_s + d) - W(lam_s, lam_s - d)) / (2 * d)
    scale = MEMB["Gs"] * MEMB["h"]  # in-plane tension scale, N/m
    assert abs(d_lam) < 1e-6 * scale
    assert abs(d_delta) < 1e-6 * scale
    # a different bath gives a non-zero tension
    W_off = lambda lam: fr.membrane_grand_energy(2 * lam**2, lam_s, lam**2, mu_line + 10.0, **MEMB)  # noqa: E731
    assert abs((W_off(lam_s + d) - W_off(lam_s - d)) / (2 * d)) > 0.1 * scale


def test_concentration_and_volume_ratio_are_inverse():
    J = np.array([0.7, 1.0, 2.5])
    c = fr.concentration(J, 1.5, 6e-5)
    assert np.allclose(fr.volume_ratio(c, 1.5, 6e-5), J, rtol=1e-13)
    # c_o = (lo^3 - 1)/(Omega lo^3) at J = 1, hand value for lo = 1.5
    assert fr.concentration(1.0, 1.5, 6e-5) == pytest.approx((3.375 - 1) / (6e-5 * 3.375), rel=1e-14)


def test_mixing_potential_is_derivative_of_mixing_energy():
    xi, chi, d = np.array([0.05, 1.0, 7.0]), 0.45, 1e-6
    fd = (fr.mixing_energy(xi + d, chi) - fr.mixing_energy(xi - d, chi)) / (2 * d)
    assert np.allclose(fr.mixing_potential(xi, chi), fd, rtol=1e-7)
