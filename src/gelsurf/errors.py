"""User-facing errors: each carries one clear message and ends the CLI with a non-zero exit."""

import math
import numbers


class GelsurfError(Exception):
    """Base class of every error that is the user's to fix (bad input, unreadable mesh,
    a run that cannot converge).  The CLI prints ``str(err)`` and exits with status 2."""


class ConfigError(GelsurfError):
    """A configuration key or value is unknown, missing, of the wrong type or out of range."""


class MeshError(GelsurfError):
    """A mesh cannot be read, or names a boundary/region that does not exist."""


class ConvergenceError(GelsurfError):
    """A time step could not be made to converge within the allowed step cuts."""


class RunStopped(GelsurfError):
    """A run that cannot go on for a reason of its physics (e.g. a supply the gel cannot take
    up); ``details`` go into its failed summary.json beside the reason."""

    def __init__(self, message: str, details: dict):
        super().__init__(message)
        self.details = details


def require_bounds(obj, section, bounds):
    """ConfigError unless every ``getattr(obj, name)`` is finite and above its bound:
    ``bounds`` maps name -> (low, strict); ``low = None`` only asks for finiteness."""
    for name, (low, strict) in bounds.items():
        value = getattr(obj, name)
        ok = math.isfinite(value) and (low is None or (value > low if strict else value >= low))
        if not ok:
            rule = "" if low is None else f" {'>' if strict else '>='} {low:g}"
            raise ConfigError(f"{section}.{name} = {value!r} must be a finite number{rule}")


def finite_number(value, where):
    """``float(value)``, or ConfigError naming ``where`` unless value is a finite real
    (bools are not numbers; ints too large for a float are refused)."""
    try:
        ok = not isinstance(value, bool) and isinstance(value, numbers.Real) and math.isfinite(value)
    except OverflowError:
        ok = False
    if not ok:
        shown = ("true" if value else "false") if isinstance(value, bool) else repr(value)  # TOML's words
        shown = shown if len(shown) <= 40 else shown[:37] + "..."
        raise ConfigError(f"{where} = {shown} must be a finite number")
    return float(value)
