"""Pieces that every scenario's configuration shares."""

from __future__ import annotations

from ..body import BodyMaterial
from ..chi import chi_law_from_config
from ..config import Field
from ..equilibrium import bath_potential, reference_stretch
from ..errors import ConfigError
from ..flory_rehner import R_GAS
from ..membrane import Membrane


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


def coating(cfg, region, mu_e, T):
    """The :class:`Membrane` of a configuration's ``membrane`` table on ``region``.  Its
    reference state is in equilibrium with the body's bath ``mu_e`` (SPEC §2.2): without
    ``membrane.lambda_so`` it is computed, a given one that disagrees is refused."""
    m = cfg["membrane"]
    props = dict(G=m["Gs"], chi=float(m["chi_s"](T)), omega=cfg["body"]["omega"], T=T)
    lambda_so = m["lambda_so"]
    if lambda_so is None:
        lambda_so = reference_stretch(mu_e, **props)
    elif abs(bath_potential(lambda_so, **props) - mu_e) > 1e-6 * R_GAS * T:
        raise ConfigError(f"membrane.lambda_so = {lambda_so!r} is not in equilibrium with the body's reference bath "
                          f"(mu_e = {mu_e:.6g} J/mol needs lambda_so = {reference_stretch(mu_e, **props):.6g})")
    return Membrane(region, Gs=m["Gs"], lambda_so=float(lambda_so), h=m["h"], Ds=m["Ds"],
                    omega=cfg["body"]["omega"], chi_s=m["chi_s"])
