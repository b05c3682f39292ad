"""The analytic plane-bending bilayer model (crawler section of the paper)."""

import numpy as np
import pytest
from scipy.integrate import quad

from gelsurf.bilayer import bilayer_axis
from gelsurf.equilibrium import bath_potential, reference_stretch
from gelsurf.errors import ConfigError

OMEGA, T = 6e-5, 298.0
GEOM = dict(h0=2e-3, b=1e-3, beta=0.1)
LO = reference_stretch(0.0, G=1e4, chi=0.2, omega=OMEGA, T=T)  # crawler: mu_e = 0
CRAWLER = dict(G=1e4, Gs=1e4, chi=0.2, lambda_o=LO, lambda_so=LO, mu_e=0.0, omega=OMEGA, T=T, **GEOM)


def resultants(ax, G, Gs, h0, b, beta):
    """Force and moment of sigma(z) over the section, by quadrature."""
    z_i = -h0 / 2 + beta * h0

    def lam(z):
        return ax.Lambda_o * (1 + z * ax.Lambda_o * ax.kappa)

    def sig_s(z):
        return 3 * Gs * (lam(z) / ax.lambda_fs - 1)

    def sig(z):
        return 3 * G * (lam(z) / ax.lambda_f - 1)

    N = b * (quad(sig_s, -h0 / 2, z_i, epsabs=0)[0] + quad(sig, z_i, h0 / 2, epsabs=0)[0])
    M = b * (quad(lambda z: z * sig_s(z), -h0 / 2, z_i, epsabs=0)[0]
             + quad(lambda z: z * sig(z), z_i, h0 / 2, epsabs=0)[0])
    return N, M


def test_same_material_no_bending():
    ax = bilayer_axis(**{**CRAWLER, "chi_s": 0.2})
    assert ax.lambda_f == pytest.approx(1.0, abs=1e-13)
    assert ax.lambda_fs == ax.lambda_f
    assert ax.Lambda_o == pytest.approx(ax.lambda_f, rel=1e-14)
    assert abs(ax.kappa) < 1e-10


def test_reference_bath_of_different_materials_no_bending():
    """Body and coating each in equilibrium with the same bath at the reference: no bending,
    even with different moduli and chi."""
    mu = bath_potential(1.5, G=1e4, chi=0.2, omega=OMEGA, T=T)
    lso = reference_stretch(mu, G=4e4, chi=0.45, omega=OMEGA, T=T)
    ax = bilayer_axis(G=1e4, Gs=4e4, chi=0.2, chi_s=0.45, lambda_o=1.5, lambda_so=lso, mu_e=mu, omega=OMEGA, T=T,
                      **GEOM)
    assert ax.lambda_f == pytest.approx(1.0, abs=1e-12) and ax.lambda_fs == pytest.approx(1.0, abs=1e-12)
    assert ax.Lambda_o == pytest.approx(1.0, abs=1e-12)
    assert abs(ax.kappa) * GEOM["h0"] < 1e-12


def test_soft_coating_limit():
    """Gs -> 0: the body swells freely; deviations scale linearly with Gs."""
    mu = bath_potential(1.5, G=1e4, chi=0.2, omega=OMEGA, T=T) - 30.0
    base = dict(G=1e4, chi=0.2, chi_s=0.4, lambda_o=1.5, lambda_so=1.5, mu_e=mu, omega=OMEGA, T=T, **GEOM)
    dev = []
    for Gs in (1e-2, 5e-3):
        ax = bilayer_axis(Gs=Gs, **base)
        assert ax.lambda_fs < ax.lambda_f < 1.0
        dev.append((ax.Lambda_o - ax.lambda_f, ax.kappa))
        assert abs(ax.Lambda_o - ax.lambda_f) < 1e-5 and abs(ax.kappa) * GEOM["h0"] < 1e-5
    assert dev[0][0] / dev[1][0] == pytest.approx(2.0, rel=1e-3)
    assert dev[0][1] / dev[1][1] == pytest.approx(2.0, rel=1e-3)


@pytest.mark.parametrize("chi_s", [0.3, 0.4, 0.5])
def test_resultants_vanish_by_quadrature(chi_s):
    ax = bilayer_axis(**{**CRAWLER, "chi_s": chi_s, "Gs": 2.5e4})
    N, M = resultants(ax, 1e4, 2.5e4, **GEOM)
    # scale: the force the coating alone would carry if held at the body's free stretch
    N_scale = 3 * 2.5e4 * abs(ax.lambda_f / ax.lambda_fs - 1) * GEOM["b"] * GEOM["beta"] * GEOM["h0"]
    assert abs(N) < 1e-11 * N_scale
    assert abs(M) < 1e-11 * N_scale * GEOM["h0"]


def test_equal_halves_closed_form():
    """beta = 1/2, equal moduli, h0 = 2, b = 1: with p = 1/lambda_f, q = 1/lambda_fs the linear
    equations give Lambda_o = 8 (p + q)/(4 (p + q)^2 - 3 (p - q)^2),
    Lambda_1 = -3 (p - q)/(2 (p + q)) Lambda_o (worked by hand)."""
    ax = bilayer_axis(**{**CRAWLER, "chi_s": 0.35, "h0": 2.0, "b": 1.0, "beta": 0.5})
    p, q = 1 / ax.lambda_f, 1 / ax.lambda_fs
    Lo = 8 * (p + q) / (4 * (p + q) ** 2 - 3 * (p - q) ** 2)
    L1 = -3 * (p - q) / (2 * (p + q)) * Lo
    assert ax.Lambda_o == pytest.approx(Lo, rel=1e-13)
    assert ax.kappa == pytest.approx(L1 / Lo**2, rel=1e-12)


def test_small_misfit_is_timoshenko():
    """Small misfit eps = 1 - lambda_fs/lambda_f, equal moduli: Timoshenko's bimetal
    curvature kappa = 6 eps (1 + m)^2 / (h0 [3 (1 + m)^2 + (1 + m)(m^2 + 1/m)]), m = t_s/t."""
    ax = bilayer_axis(**{**CRAWLER, "chi_s": 0.2 + 1e-5})
    eps = 1 - ax.lambda_fs / ax.lambda_f
    assert 1e-6 < eps < 1e-4
    m = GEOM["beta"] / (1 - GEOM["beta"])
    k_timo = 6 * eps * (1 + m) ** 2 / (GEOM["h0"] * (3 * (1 + m) ** 2 + (1 + m) * (m**2 + 1 / m)))
    assert ax.kappa * ax.Lambda_o == pytest.approx(k_timo, rel=5 * eps)


def test_shrinking_coating_bends_coated_side_inward():
    """chi_s = 0.4 > chi = 0.2: the coating shrinks, the bottom is shorter, kappa > 0, Lambda_o < 1."""
    ax = bilayer_axis(**{**CRAWLER, "chi_s": 0.4})
    assert ax.lambda_f == pytest.approx(1.0, abs=1e-13)
    assert ax.lambda_fs < 1.0
    assert ax.lambda_fs < ax.Lambda_o < 1.0
    assert ax.kappa > 0
    lam = lambda z: ax.Lambda_o * (1 + z * ax.Lambda_o * ax.kappa)  # noqa: E731
    assert lam(-GEOM["h0"] / 2) < lam(GEOM["h0"] / 2)


def test_vectorised_over_chi_s_and_monotone():
    chi_s = np.array([0.2, 0.3, 0.4, 0.5])
    ax = bilayer_axis(**{**CRAWLER, "chi_s": chi_s})
    assert ax.Lambda_o.shape == ax.kappa.shape == ax.lambda_fs.shape == (4,)
    single = bilayer_axis(**{**CRAWLER, "chi_s": 0.4})
    assert ax.kappa[2] == pytest.approx(single.kappa, rel=1e-14)
    assert np.all(np.diff(ax.Lambda_o) < 0) and np.all(np.diff(ax.kappa) > 0)


@pytest.mark.parametrize("key, bad", [("h0", 0.0), ("b", -1.0), ("beta", 1.0)])
def test_bad_geometry(key, bad):
    with pytest.raises(ConfigError, match=key):
        bilayer_axis(**{**CRAWLER, "chi_s": 0.3, key: bad})
