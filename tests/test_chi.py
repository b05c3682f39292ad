"""chi(T) laws: `eq:chib` (docs/theory.md#thermo-responsive-coating), the crawler's linear law
(docs/theory.md#crawler), config parsing."""

import math

import numpy as np
import pytest

from gelsurf.chi import ConstantChi, LinearChi, TanhChi, chi_law_from_config
from gelsurf.errors import ConfigError

PAPER = TanhChi(chi_L=0.2, chi_H=0.6, T_t=301.0, delta_T=0.5)


def test_tanh_limits_follow_the_equation():
    """chi -> chi_L = 0.2 below T_t (298 K: swollen), chi_H = 0.6 above (303 K: shrunk)."""
    assert PAPER(298.0) == pytest.approx(0.2, abs=1e-5)
    assert PAPER(303.0) == pytest.approx(0.6, abs=1e-3)
    assert PAPER(250.0) == pytest.approx(0.2, abs=1e-15)
    assert PAPER(350.0) == pytest.approx(0.6, abs=1e-15)


def test_tanh_midpoint_and_hand_value():
    assert PAPER(301.0) == pytest.approx(0.4, abs=1e-15)
    # one delta_T above: 0.4 + 0.2 tanh(1)
    assert PAPER(301.5) == pytest.approx(0.4 + 0.2 * math.tanh(1.0), rel=1e-15)
    assert PAPER(303.0) == pytest.approx(0.4 + 0.2 * math.tanh(4.0), rel=1e-15)


def test_laws_on_arrays_and_floats():
    T = np.array([298.0, 301.0, 304.0])
    for law in (PAPER, LinearChi(0.2, 298.0, 0.1), ConstantChi(0.3)):
        out = law(T)
        assert isinstance(out, np.ndarray) and out.shape == (3,)
        assert isinstance(law(300.0), float)
        assert out[1] == law(301.0)
    assert np.all(ConstantChi(0.3)(T) == 0.3)


def test_linear_crawler_law():
    law = LinearChi(chi_0=0.2, T_0=298.0, slope=0.1)
    assert law(298.0) == pytest.approx(0.2, abs=1e-15)
    assert law(300.0) == pytest.approx(0.4, abs=1e-13)
    assert law(299.0) == pytest.approx(0.3, abs=1e-13)


def test_from_config():
    assert chi_law_from_config(0.2) == ConstantChi(0.2)
    assert chi_law_from_config(1) == ConstantChi(1.0)
    law = chi_law_from_config({"law": "tanh", "chi_L": 0.2, "chi_H": 0.6, "T_t": 301, "delta_T": 0.5})
    assert law == PAPER
    law = chi_law_from_config({"law": "linear", "chi_0": 0.2, "T_0": 298.0, "slope": 0.1})
    assert law(300.0) == pytest.approx(0.4)


@pytest.mark.parametrize(
    "value, match",
    [
        ({"law": "tanh", "chi_L": 0.2, "chi_H": 0.6, "T_t": 301, "delta_T": 0.5, "chiL": 0.1}, r"chi_s\.chiL"),
        ({"law": "tanh", "chi_L": 0.2, "chi_H": 0.6, "T_t": 301}, r"chi_s\.delta_T"),
        ({"law": "tanh", "chi_L": 0.2, "chi_H": 0.6, "T_t": 301, "delta_T": 0.0}, r"chi_s\.delta_T = 0\.0"),
        ({"law": "tanh", "chi_L": float("nan"), "chi_H": 0.6, "T_t": 301, "delta_T": 0.5}, r"chi_s\.chi_L"),
        ({"law": "linear", "chi_0": "0.2", "T_0": 298.0, "slope": 0.1}, r"chi_s\.chi_0"),
        ({"law": "cubic"}, r"chi_s\.law = 'cubic'"),
        ({"chi_0": 0.2}, r"chi_s\.law"),
        (float("inf"), r"chi_s = inf"),
        (True, r"chi_s = true must be a finite number"),
        ("0.2", r"chi_s = '0.2'"),
    ],
)
def test_bad_config_names_the_key(value, match):
    with pytest.raises(ConfigError, match=match):
        chi_law_from_config(value, name="chi_s")
