"""Boundary conditions (paper §`sec:weakform`).  Those of the body name a boundary region
of the mesh ("xmax" or a union "xmax|ymax"); unmentioned boundaries are traction free
and impermeable.  Those on the membrane's edge ∂S (:class:`EdgeBath`, :class:`EdgeFlux`)
name an edge region of the mesh (in the axisymmetric section: a named point); an
unmentioned part of ∂S has no surface flux across it (which is also the symmetry condition)."""

from __future__ import annotations

from dataclasses import dataclass, field

from .history import Constant

AXES = {"x": 0, "y": 1, "z": 2, "r": 0}


def _require_axis(axis, what):
    """A ConfigError naming ``what`` (e.g. "symmetry axis 'q' on 'xmin'") unless ``axis`` is in AXES."""
    if axis not in AXES:
        from .errors import ConfigError

        raise ConfigError(f"{what} must be one of x, y, z, r")


@dataclass(frozen=True)
class Symmetry:
    """Zero normal displacement on a plane ``axis = const`` (also the axis r = 0)."""

    boundary: str
    axis: str

    def __post_init__(self):
        _require_axis(self.axis, f"symmetry axis {self.axis!r} on {self.boundary!r}")


@dataclass(frozen=True)
class EdgeSupport:
    """Zero displacement component ``axis`` on an edge region of the mesh: a line support
    (a beam resting on a frictionless substrate along that edge)."""

    edge: str
    axis: str

    def __post_init__(self):
        _require_axis(self.axis, f"support axis {self.axis!r} on edge {self.edge!r}")


@dataclass(frozen=True)
class DirectionalFriction:
    """Directional dry friction on an edge resting on a substrate (docs/theory.md#directional-friction): sliding in
    +``axis`` is resisted by ``forward``, sliding in -``axis`` by ``backward`` (N per
    metre of reference edge length); ``backward = math.inf`` blocks it (with
    ``forward = 0``: the ideal ratchet).  A sliding edge also feels a viscous force
    ``viscosity * velocity`` (N s/m^2), a regularisation that makes the motion unique
    when every edge slides at once (equal forward and backward friction).  The edge
    sticks or slides as a whole; see :mod:`gelsurf.friction`."""

    edge: str
    forward: float
    backward: float
    axis: str = "x"
    viscosity: float = 0.0

    def __post_init__(self):
        from .errors import ConfigError

        _require_axis(self.axis, f"friction axis {self.axis!r} on edge {self.edge!r}")
        for name in ("forward", "backward", "viscosity"):
            value = getattr(self, name)
            if not value >= 0 or (name != "backward" and value == float("inf")):
                raise ConfigError(f"friction {name} = {value!r} on edge {self.edge!r} must be a number >= 0"
                                  + (" (or inf)" if name == "backward" else ""))


@dataclass(frozen=True)
class Clamp:
    """Prescribed displacement ``value`` (a tuple, or an NGSolve coefficient function of x, y, z)."""

    boundary: str
    value: object = None


@dataclass(frozen=True)
class Traction:
    """Dead load ``t(t) = vector * scale(t)`` per unit reference area (`eq:balforcesweak`)."""

    boundary: str
    vector: tuple
    scale: object = field(default=Constant(1.0))


@dataclass(frozen=True)
class Bath:
    """Instantaneous chemical equilibrium with a bath: ``mu = mu_e(t)`` on the boundary."""

    boundary: str
    mu_e: object


@dataclass(frozen=True)
class Flux:
    """Prescribed solvent inflow ``q(t) = -h.m`` (mol per unit reference area and time)."""

    boundary: str
    q: object


@dataclass(frozen=True)
class EdgeBath:
    """Prescribed membrane chemical potential ``mu_s = mu_e(t)`` on the edge ``edge`` of ∂S."""

    edge: str
    mu_e: object


@dataclass(frozen=True)
class EdgeFlux:
    """Prescribed surface inflow ``q(t) = -h_s.nu`` across the edge ``edge`` of ∂S into S
    (mol per unit reference length of ∂S and time; `eq:fluxsurf`, `eq:localmassbalsurf`)."""

    edge: str
    q: object
