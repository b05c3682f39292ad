"""User-facing errors: each carries one clear message and ends the CLI with a non-zero exit."""


class GelsurfError(Exception):
    """Base class of every error that is the user's to fix (bad input, unreadable mesh,
    a run that cannot converge).  The CLI prints ``str(err)`` and exits with status 2."""


class ConfigError(GelsurfError):
    """A configuration key or value is unknown, missing, of the wrong type or out of range."""


class MeshError(GelsurfError):
    """A mesh cannot be read, or names a boundary/region that does not exist."""


class ConvergenceError(GelsurfError):
    """A time step could not be made to converge within the allowed step cuts."""
