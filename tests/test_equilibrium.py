"""Free-swelling equilibrium `eq:chemeq2` solved as algebra."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from gelsurf import flory_rehner as fr
from gelsurf.equilibrium import (
    bath_potential,
    chemical_potential,
    grand_potential,
    reference_stretch,
    swelling_roots,
    swelling_stretch,
)
from gelsurf.errors import ConfigError

OMEGA, T = 6e-5, 298.0
RT = fr.R_GAS * T
MAT = dict(G=1.0e4, chi=0.2, omega=OMEGA, T=T)


def test_chemical_potential_hand_value():
    """eq:chemeq2 at s = lambda lambda_o = 1.5, written out by hand."""
    s = 1.5
    hand = RT * (np.log((s**3 - 1) / s**3) + 1 / s**3 + 0.2 / s**6) + 1.0e4 * OMEGA / s
    assert chemical_potential(1.2, lambda_o=1.25, **MAT) == pytest.approx(hand, rel=1e-13)
    assert bath_potential(1.5, **MAT) == pytest.approx(hand, rel=1e-13)
    assert bath_potential(1.5, **MAT) == pytest.approx(-92.6214, abs=1e-4)


def test_round_trip_reference_state():
    mu = bath_potential(1.5, **MAT)
    assert swelling_stretch(mu, lambda_o=1.5, **MAT) == pytest.approx(1.0, abs=1e-13)
    assert reference_stretch(mu, **MAT) == pytest.approx(1.5, rel=1e-13)


def test_pure_solvent_reference_stretch():
    """mu_e = 0 (crawler, docs/theory.md#reference-state-and-bath): lambda_o solves eq:chemeq2 with lambda = 1."""
    lo = reference_stretch(0.0, **MAT)
    assert abs(bath_potential(lo, **MAT)) < 1e-12 * RT
    assert lo == pytest.approx(4.16812, rel=1e-5)


def test_root_is_relative_to_reference():
    """lambda * lambda_o is the total stretch, whatever the reference."""
    mu = -40.0
    s = reference_stretch(mu, **MAT)
    for lo in (1.1, 1.5, 2.0):
        assert swelling_stretch(mu, lambda_o=lo, **MAT) * lo == pytest.approx(s, rel=1e-13)


def test_same_material_body_and_membrane_same_stretch():
    """Paper's remark after eq:chemeq2, checked against the membrane constitutive law itself:
    mu_s(delta = lam_s, J_s = lam_s^2) = mu_e solved directly with flory_rehner."""
    mu = -60.0
    lam = swelling_stretch(mu, lambda_o=1.5, **MAT)

    def membrane_residual(lam_s):
        return fr.membrane_chemical_potential(
            lam_s, lam_s**2, Gs=MAT["G"], chi_s=MAT["chi"], lambda_so=1.5, h=1e-6, omega=OMEGA, T=T
        ) - mu

    lam_s = brentq(membrane_residual, 0.7, 2.0, xtol=1e-15)
    assert lam_s == pytest.approx(lam, rel=1e-12)


def test_different_membrane_material_satisfies_membrane_law():
    mu, Gs, chi_s, lso, h = -60.0, 3.0e4, 0.45, 1.3, 2e-4
    lam_s = swelling_stretch(mu, G=Gs, chi=chi_s, lambda_o=lso, omega=OMEGA, T=T)
    mu_s = fr.membrane_chemical_potential(lam_s, lam_s**2, Gs=Gs, chi_s=chi_s, lambda_so=lso, h=h, omega=OMEGA, T=T)
    assert mu_s == pytest.approx(mu, rel=1e-11)
    assert lam_s != pytest.approx(swelling_stretch(mu, lambda_o=1.5, **MAT), rel=1e-3)


def test_grand_potential_stationary_exactly_at_chemeq2():
    """d g/d s = (3 s^2/Omega) (mu(s) - mu_e), FD check at arbitrary s."""
    mu, d = -30.0, 1e-7
    for s in (1.3, 2.0, 3.1):
        fd = (grand_potential(s + d, mu, **MAT) - grand_potential(s - d, mu, **MAT)) / (2 * d)
        exact = 3 * s**2 / OMEGA * (chemical_potential(s, lambda_o=1.0, **MAT) - mu)
        assert fd == pytest.approx(exact, rel=1e-6)


@settings(max_examples=150, deadline=None)
@given(
    G=st.floats(1e3, 1e6),
    chi=st.floats(0.0, 0.5),
    lo=st.floats(1.05, 3.0),
)
def test_round_trip_property(G, chi, lo):
    mat = dict(G=G, chi=chi, omega=OMEGA, T=T)
    # a reference beyond the peak of mu(s) is an unstable state (a maximum of g); skip it
    slope = (bath_potential(lo * (1 + 1e-6), **mat) - bath_potential(lo * (1 - 1e-6), **mat)) / 2e-6
    assume(slope > 1e-3 * RT)
    mu = bath_potential(lo, **mat)
    assert swelling_stretch(mu, lambda_o=lo, **mat) == pytest.approx(1.0, abs=1e-10)
    assert reference_stretch(mu, **mat) == pytest.approx(lo, rel=1e-10)


def test_monotone_in_bath_potential_below_half():
    mu = np.linspace(-500.0, 0.0, 41)
    for chi in (0.0, 0.2, 0.45):
        lam = swelling_stretch(mu, G=1e4, chi=chi, lambda_o=1.5, omega=OMEGA, T=T)
        assert lam.shape == mu.shape
        assert np.all(np.diff(lam) > 0)


def test_vectorised_over_mu_and_chi():
    mu = np.array([-100.0, -20.0])
    chi = np.array([[0.1], [0.3]])
    lam = swelling_stretch(mu, G=1e4, chi=chi, lambda_o=1.5, omega=OMEGA, T=T)
    assert lam.shape == (2, 2)
    assert lam[1, 0] == swelling_stretch(-100.0, G=1e4, chi=0.3, lambda_o=1.5, omega=OMEGA, T=T)
    assert isinstance(swelling_stretch(-100.0, lambda_o=1.5, **MAT), float)
    assert lam[1, 0] < lam[0, 0]  # poorer solvent, less swelling


def test_chi_06_two_roots_selected_minimises_grand_potential():
    """chi = 0.6: for 0 < mu_e < max mu(s) there are two roots, a minimum and a maximum of g."""
    mat = dict(G=1.0e4, chi=0.6, omega=OMEGA, T=T)
    roots = swelling_roots(1.0, lambda_o=1.0, **mat)
    assert len(roots) == 2
    for s in roots:
        assert chemical_potential(s, lambda_o=1.0, **mat) == pytest.approx(1.0, rel=1e-9)
    g = grand_potential(roots, 1.0, **mat)
    chosen = swelling_stretch(1.0, lambda_o=1.0, **mat)
    assert chosen == roots[np.argmin(g)] == roots[0]
    d = 1e-4  # chosen root is a local minimum of g, the other one a local maximum
    g_pm = [grand_potential(np.array([s - d, s + d]), 1.0, **mat) for s in roots]
    assert np.all(g_pm[0] > g[0]) and np.all(g_pm[1] < g[1])
    # for mu_e <= 0 a single root
    assert len(swelling_roots(-1.0, lambda_o=1.0, **mat)) == 1
    assert len(swelling_roots(0.0, lambda_o=1.0, **mat)) == 1


def test_very_negative_bath_nearly_dry():
    """mu_e/RT -> -inf: xi -> exp(mu_e/RT - 1 - chi - G Omega/RT) (eq:chemeq2 at small xi)."""
    mu = -15 * RT
    s = reference_stretch(mu, **MAT)
    xi = np.exp(mu / RT - 1 - 0.2 - 1e4 * OMEGA / RT)
    assert s**3 - 1 == pytest.approx(xi, rel=1e-6)


def test_no_root_is_a_clear_error():
    with pytest.raises(ConfigError, match=r"mu_e = 1\.0 J/mol.*swell without bound"):
        swelling_stretch(1.0, lambda_o=1.5, **MAT)
    with pytest.raises(ConfigError, match="lambda_o = 0.9"):
        swelling_stretch(-10.0, G=1e4, chi=0.2, lambda_o=0.9, omega=OMEGA, T=T)
    with pytest.raises(ConfigError, match="G = -1"):
        swelling_stretch(-10.0, G=-1.0, chi=0.2, lambda_o=1.5, omega=OMEGA, T=T)
    with pytest.raises(ConfigError, match="mu_e = nan"):
        swelling_stretch(np.nan, lambda_o=1.5, **MAT)
