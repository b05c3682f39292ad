"""Prescribed time histories (temperature T(t), bath potential mu_e(t)) as data, never code.

Each history is a frozen dataclass callable on a float (float out) or an ndarray of
times, with ``breakpoints()`` listing the times of its kinks and jumps, for time
stepping to land on them, and ``range_values()`` the numbers that bound its values at
every time (as (key suffix, number) pairs, for a configuration field's range,
:meth:`gelsurf.config.Field.check_parsed`): a linear or steps table never leaves its
values' range, an exponential never leaves [start, end].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import toml_text
from .errors import ConfigError, finite_number


def _out(x):
    x = np.asarray(x, dtype=float)
    return float(x) if x.ndim == 0 else x



def _table(times, values, where_t, where_v):
    """Validated ``(times, values)`` tuples: equal non-zero length, finite, strictly increasing times."""
    for seq, where in ((times, where_t), (values, where_v)):
        if isinstance(seq, (str, bytes)) or not hasattr(seq, "__len__"):
            raise ConfigError(f"{where} = {toml_text(seq)} must be a list of numbers")
    if len(times) == 0 or len(times) != len(values):
        raise ConfigError(f"{where_t} and {where_v} must be non-empty and of equal length "
                          f"({len(times)} vs {len(values)})")
    t = tuple(finite_number(x, f"{where_t}[{i}]") for i, x in enumerate(times))
    v = tuple(finite_number(x, f"{where_v}[{i}]") for i, x in enumerate(values))
    if any(b <= a for a, b in zip(t, t[1:])):
        raise ConfigError(f"{where_t} = {list(t)} must be strictly increasing")
    return t, v


@dataclass(frozen=True)
class Constant:
    """``value`` at all times."""

    value: float

    def __call__(self, t):
        return _out(np.full(np.shape(t), self.value))

    def breakpoints(self):
        return ()

    def range_values(self):
        return [("", self.value)]


@dataclass(frozen=True)
class _Table:
    """A validated table ``(times, values)``."""

    times: tuple
    values: tuple

    def __post_init__(self):
        t, v = _table(self.times, self.values, "times", "values")
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "values", v)

    def range_values(self):
        return [(f".value[{i}]", v) for i, v in enumerate(self.values)]


@dataclass(frozen=True)
class PiecewiseLinear(_Table):
    """Linear interpolation of ``(times, values)``, constant outside ``[times[0], times[-1]]``."""

    def __call__(self, t):
        return _out(np.interp(t, self.times, self.values))

    def breakpoints(self):
        return self.times


@dataclass(frozen=True)
class Steps(_Table):
    """Piecewise constant: ``values[i]`` on ``[times[i], times[i+1])``, ``values[0]`` before
    ``times[0]``, ``values[-1]`` after ``times[-1]``."""

    def __call__(self, t):
        i = np.searchsorted(self.times, t, side="right") - 1
        return _out(np.asarray(self.values)[np.clip(i, 0, None)])

    def breakpoints(self):
        return self.times[1:]

    def jumps(self):
        """The times where the value is discontinuous."""
        return self.times[1:]


@dataclass(frozen=True)
class Exponential:
    """``end + (start - end) exp(-t/tau)`` (peer benchmark bath: ``mu0 exp(-t/400 s)``)."""

    start: float
    end: float
    tau: float

    def __post_init__(self):
        if not self.tau > 0:
            raise ConfigError(f"tau = {self.tau} must be > 0")

    def __call__(self, t):
        return _out(self.end + (self.start - self.end) * np.exp(-np.asarray(t, dtype=float) / self.tau))

    def breakpoints(self):
        return ()

    def range_values(self):
        return [(".start", self.start), (".end", self.end)]


_TABLE_KINDS = {"linear": PiecewiseLinear, "steps": Steps}


def _check_keys(value, expected, name, kind):
    unknown = sorted(set(value) - set(expected) - {"kind"})
    if unknown:
        raise ConfigError(f"{name}.{unknown[0]}: unknown key for kind {kind!r} (expected {', '.join(expected)})")
    missing = [k for k in expected if k not in value]
    if missing:
        raise ConfigError(f"{name}.{missing[0]}: missing for kind {kind!r}")


def history_from_config(value, name):
    """A history from configuration data: a number, a table ``{kind = "linear"|"steps",
    t = [...], value = [...]}`` or ``{kind = "exponential", start, end, tau}``.
    Errors name ``name`` and the offending key."""
    if not isinstance(value, dict):
        return Constant(finite_number(value, name))
    kind = value.get("kind")
    if kind in _TABLE_KINDS:
        _check_keys(value, ("t", "value"), name, kind)
        t, v = _table(value["t"], value["value"], f"{name}.t", f"{name}.value")
        return _TABLE_KINDS[kind](t, v)
    if kind == "exponential":
        _check_keys(value, ("start", "end", "tau"), name, kind)
        params = {k: finite_number(value[k], f"{name}.{k}") for k in ("start", "end", "tau")}
        try:
            return Exponential(**params)
        except ConfigError as err:
            raise ConfigError(f"{name}.{err}") from None
    raise ConfigError(f"{name}.kind = {toml_text(kind)}: expected one of exponential, linear, steps")
