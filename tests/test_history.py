"""Prescribed time histories: values, extrapolation, breakpoints, config parsing."""

import math

import numpy as np
import pytest

from gelsurf.errors import ConfigError
from gelsurf.history import Constant, Exponential, PiecewiseLinear, Steps, history_from_config


def test_constant():
    h = Constant(298.0)
    assert h(5.0) == 298.0 and isinstance(h(5.0), float)
    assert np.all(h(np.arange(3.0)) == 298.0)
    assert h.breakpoints() == ()


def test_piecewise_linear_crawler_cycle():
    """T: 298 -> 300 K over tau/2 and back (docs/theory.md#crawler), tau = 60 s."""
    h = PiecewiseLinear([0.0, 30.0, 60.0], [298.0, 300.0, 298.0])
    assert h(15.0) == pytest.approx(299.0, abs=1e-13)
    assert h(45.0) == pytest.approx(299.0, abs=1e-13)
    assert h(30.0) == 300.0
    assert h(-5.0) == 298.0 and h(100.0) == 298.0  # constant extrapolation
    assert np.allclose(h(np.array([0.0, 7.5, 52.5])), [298.0, 298.5, 298.5], rtol=0, atol=1e-13)
    assert h.breakpoints() == (0.0, 30.0, 60.0)


def test_steps_on_off_release():
    """298 K for 12 h, 303 K for 12 h, back to 298 K (the on-off drug release)."""
    h12 = 12 * 3600.0
    h = Steps([0.0, h12, 2 * h12], [298.0, 303.0, 298.0])
    assert h(h12 - 1e-6) == 298.0
    assert h(h12) == 303.0  # right-continuous: value[i] on [t_i, t_{i+1})
    assert h(1.5 * h12) == 303.0
    assert h(2 * h12) == 298.0 and h(1e9) == 298.0 and h(-1.0) == 298.0
    assert list(h(np.array([0.0, h12, 2 * h12]))) == [298.0, 303.0, 298.0]
    assert h.breakpoints() == (h12, 2 * h12)


def test_exponential_peer_bath():
    mu0 = -1234.0
    h = Exponential(start=mu0, end=0.0, tau=400.0)
    assert h(0.0) == mu0
    assert h(400.0) == pytest.approx(mu0 / math.e, rel=1e-15)
    assert abs(h(1e5)) < 1e-100
    h2 = Exponential(start=1.0, end=3.0, tau=2.0)
    assert h2(2.0) == pytest.approx(3.0 - 2.0 / math.e, rel=1e-15)
    assert h.breakpoints() == ()


def test_from_config():
    assert history_from_config(298, "T") == Constant(298.0)
    h = history_from_config({"kind": "linear", "t": [0, 1], "value": [0.0, 2.0]}, "T")
    assert isinstance(h, PiecewiseLinear) and h(0.25) == 0.5
    h = history_from_config({"kind": "steps", "t": [0, 1], "value": [5.0, 7.0]}, "T")
    assert isinstance(h, Steps) and h(1.0) == 7.0
    h = history_from_config({"kind": "exponential", "start": -10.0, "end": 0.0, "tau": 400}, "mu_e")
    assert h == Exponential(-10.0, 0.0, 400.0)


@pytest.mark.parametrize(
    "value, match",
    [
        ({"kind": "linear", "t": [0, 1], "value": [1.0, 2.0], "times": [0]}, r"T\.times: unknown key"),
        ({"kind": "linear", "t": [0, 1]}, r"T\.value: missing"),
        ({"kind": "linear", "t": [0, 1, 1], "value": [1, 2, 3]},
         r"T\.t = \[0\.0, 1\.0, 1\.0\] must be strictly increasing"),
        ({"kind": "steps", "t": [0, 1], "value": [1.0]}, r"T\.t and T\.value .* equal length"),
        ({"kind": "steps", "t": [], "value": []}, r"T\.t and T\.value must be non-empty"),
        ({"kind": "steps", "t": [0, 1], "value": [1.0, "hot"]}, r"T\.value\[1\] = 'hot'"),
        ({"kind": "linear", "t": "0 1", "value": [1.0, 2.0]}, r"T\.t = '0 1' must be a list"),
        ({"kind": "exponential", "start": 1.0, "end": 0.0, "tau": -4.0}, r"T\.tau = -4\.0 must be > 0"),
        ({"kind": "exponential", "start": 1.0, "end": 0.0}, r"T\.tau: missing"),
        ({"kind": "sine", "t": [0]}, r"T\.kind = 'sine'"),
        ({"t": [0], "value": [1]}, r"T\.kind = not given"),
        (float("nan"), r"T = nan"),
        ("298*2", r"T = '298\*2'"),  # data, never eval
    ],
)
def test_bad_config_names_the_key(value, match):
    with pytest.raises(ConfigError, match=match):
        history_from_config(value, "T")


def test_direct_construction_validates():
    with pytest.raises(ConfigError, match="strictly increasing"):
        PiecewiseLinear([1.0, 0.0], [0.0, 1.0])
    with pytest.raises(ConfigError, match="tau"):
        Exponential(1.0, 0.0, 0.0)
