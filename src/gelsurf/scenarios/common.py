"""Pieces that every scenario's configuration shares."""

from __future__ import annotations

from ..body import BodyMaterial
from ..chi import chi_law_from_config
from ..config import Field


def body_fields(*, G=1e4, chi=0.2, lambda_o=1.5, omega=6e-5, D=1e-9):
    """The ``body.*`` keys (the gel of `eq:flory3d`, `eq:flux3d`) with the given defaults."""
    return [
        Field("body.G", default=G, unit="Pa", low=0, low_open=True, doc="shear modulus of the dry network"),
        Field("body.chi", "chi_law", default=chi, parse=chi_law_from_config, doc="mixing parameter chi (or a chi(T) law)"),
        Field("body.lambda_o", default=lambda_o, low=1, low_open=True, doc="swelling stretch of the reference state"),
        Field("body.omega", default=omega, unit="m^3/mol", low=0, low_open=True, doc="solvent molar volume"),
        Field("body.D", default=D, unit="m^2/s", low=0, low_open=True, doc="solvent diffusivity"),
    ]


def body_material(cfg):
    """The :class:`BodyMaterial` of a parsed configuration's ``body`` table."""
    b = cfg["body"]
    return BodyMaterial(G=b["G"], lambda_o=b["lambda_o"], D=b["D"], omega=b["omega"], chi=b["chi"])
