"""Mixing parameter laws ``chi(T)``: constant, `eq:chib` (tanh) and linear (crawler, docs/theory.md#crawler).

Each law is a frozen dataclass callable on a float (float out) or an ndarray of
temperatures in K; ``range_values()`` lists its chi values as (key suffix, number) pairs,
for a configuration field's range (:meth:`gelsurf.config.Field.check_parsed`): the
constant, the tanh law's chi_L and chi_H (chi stays between them), the linear law's chi_0.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, is_dataclass

import numpy as np

from .config import toml_text
from .errors import ConfigError, finite_number

# K: the range of a law's T_t and T_0, and of every temperature key (gelsurf.scenarios.common.RANGES)
T_RANGE = (1.0, 1e4)


def _check_temperature(name, value):
    low, high = T_RANGE
    if not low <= value <= high:
        raise ConfigError(f"{name} = {value} is out of range: must be in [{low:g}, {high:g}] K")


def _out(x):
    x = np.asarray(x, dtype=float)
    return float(x) if x.ndim == 0 else x


@dataclass(frozen=True)
class ConstantChi:
    """``chi(T) = value``."""

    value: float

    def __call__(self, T):
        return _out(np.full(np.shape(T), self.value))

    def range_values(self):
        return [("", self.value)]


@dataclass(frozen=True)
class TanhChi:
    """`eq:chib`: ``chi(T) = (chi_L + chi_H)/2 - (chi_L - chi_H)/2 tanh((T - T_t)/delta_T)``;
    ``chi -> chi_L`` below ``T_t`` and ``chi -> chi_H`` above (docs/theory.md#thermo-responsive-coating)."""

    chi_L: float
    chi_H: float
    T_t: float
    delta_T: float

    def __post_init__(self):
        if not self.delta_T > 0:
            raise ConfigError(f"delta_T = {self.delta_T} must be > 0")
        _check_temperature("T_t", self.T_t)

    def range_values(self):
        return [(".chi_L", self.chi_L), (".chi_H", self.chi_H)]

    def __call__(self, T):
        T = np.asarray(T, dtype=float)
        mean, half = 0.5 * (self.chi_L + self.chi_H), 0.5 * (self.chi_L - self.chi_H)
        return _out(mean - half * np.tanh((T - self.T_t) / self.delta_T))


@dataclass(frozen=True)
class LinearChi:
    """``chi(T) = chi_0 + slope (T - T_0)`` (crawler: 0.2 + 0.1/K (T - 298 K))."""

    chi_0: float
    T_0: float
    slope: float

    def __post_init__(self):
        _check_temperature("T_0", self.T_0)

    def __call__(self, T):
        return _out(self.chi_0 + self.slope * (np.asarray(T, dtype=float) - self.T_0))

    def range_values(self):
        return [(".chi_0", self.chi_0)]


_LAWS = {"tanh": TanhChi, "linear": LinearChi}



def chi_law_from_config(value, name="chi"):
    """A chi law from configuration data: a number (constant) or a table
    ``{law = "tanh", chi_L, chi_H, T_t, delta_T}`` / ``{law = "linear", chi_0, T_0, slope}``.
    Errors name ``name`` and the offending key."""
    if not isinstance(value, dict):
        return ConstantChi(finite_number(value, name))
    law = value.get("law")
    if not isinstance(law, str) or law not in _LAWS:
        raise ConfigError(f"{name}.law = {toml_text(law)}: expected one of {', '.join(sorted(_LAWS))}")
    cls = _LAWS[law]
    keys = [f.name for f in fields(cls)]
    unknown = sorted(set(value) - set(keys) - {"law"})
    if unknown:
        raise ConfigError(f"{name}.{unknown[0]}: unknown key for law {law!r} (expected {', '.join(keys)})")
    missing = [k for k in keys if k not in value]
    if missing:
        raise ConfigError(f"{name}.{missing[0]}: missing for law {law!r}")
    params = {k: finite_number(value[k], f"{name}.{k}") for k in keys}
    try:
        return cls(**params)
    except ConfigError as err:
        raise ConfigError(f"{name}.{err}") from None


def numbers(law):
    """The names of the numbers of ``law`` (its dataclass fields; none for another callable)."""
    return [f.name for f in fields(law)] if is_dataclass(law) else []

