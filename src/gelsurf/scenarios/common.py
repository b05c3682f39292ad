"""Pieces that every scenario's configuration shares."""

from __future__ import annotations

from ..body import MOBILITIES, BodyMaterial
from ..chi import chi_law_from_config
from ..config import Field
from ..equilibrium import bath_potential, reference_stretch
from ..errors import ConfigError
from ..flory_rehner import R_GAS
from ..membrane import Membrane


def body_fields(*, G=1e4, chi=0.2, lambda_o=1.5, omega=6e-5, D=1e-9, table="body"):
    """The keys of the gel of `eq:flory3d`, `eq:flux3d` in ``table`` (``body.*``, or e.g.
    ``materials.*`` for a table per region) with the given defaults."""
    return [
        Field(f"{table}.G", default=G, unit="Pa", low=0, low_open=True, doc="shear modulus of the dry network"),
        Field(f"{table}.chi", "chi_law", default=chi, parse=chi_law_from_config,
              doc="mixing parameter chi (or a chi(T) law)"),
        Field(f"{table}.lambda_o", default=lambda_o, low=1, low_open=True,
              doc="swelling stretch of the reference state"),
        Field(f"{table}.omega", default=omega, unit="m^3/mol", low=0, low_open=True, doc="solvent molar volume"),
        Field(f"{table}.D", default=D, unit="m^2/s", low=0, low_open=True, doc="solvent diffusivity"),
        Field(f"{table}.mobility", str, default="reference", choices=MOBILITIES,
              doc="solvent mobility c D/RT in the reference metric (eq:flux3d) or c D/RT C^-1 (current, the peer's)"),
    ]


def membrane_fields(table="membrane"):
    """The keys of a swelling material surface in ``table`` (``membrane``, or ``membrane.*`` of an
    array of tables): Gs, chi_s, lambda_so, h, Ds (as :func:`coating` takes them)."""
    return [
        Field(f"{table}.Gs", default=1e4, unit="Pa", low=0, low_open=True, doc="membrane shear modulus (dry)"),
        Field(f"{table}.chi_s", "chi_law", default=0.2, parse=chi_law_from_config, doc="membrane mixing parameter"),
        Field(f"{table}.lambda_so", default=None, low=1, low_open=True,
              doc="membrane reference stretch (default: in equilibrium with the body's reference bath)"),
        Field(f"{table}.h", default=1e-5, unit="m", low=0, low_open=True, doc="membrane reference thickness"),
        Field(f"{table}.Ds", default=1e-9, unit="m^2/s", low=0, doc="membrane solvent diffusivity"),
    ]


def time_tolerance_field():
    """``time.tolerance``: the steps sized by sdirk2's estimate of their time error, or as by default."""
    return Field("time.tolerance", default=None, low=0, low_open=True,
                 doc="time error allowed per step, relative to each field's size: sdirk2 (order 2) with steps sized "
                     "by its error estimate (default none: backward Euler, steps grown while Newton converges easily)")


def time_stepping(cfg):
    """GelProblem's ``time_scheme`` and ``time_tolerance`` for a configuration's ``time.tolerance``."""
    tolerance = cfg["time"]["tolerance"]
    return {} if tolerance is None else {"time_scheme": "sdirk2", "time_tolerance": tolerance}


def body_material(b):
    """The :class:`BodyMaterial` of a parsed table of :func:`body_fields`' keys (``cfg["body"]``)."""
    return BodyMaterial(G=b["G"], lambda_o=b["lambda_o"], D=b["D"], omega=b["omega"], chi=b["chi"],
                        mobility=b["mobility"])


def coating(m, region, mu_e, T, omega, name="membrane"):
    """The :class:`Membrane` of a parsed table ``m`` of :func:`membrane_fields`' keys (named
    ``name`` in messages) on ``region``, for the body's solvent volume ``omega``.  Its reference
    state is in equilibrium with the body's bath ``mu_e`` (docs/theory.md#reference-state-and-bath):
    without ``lambda_so`` it is computed, a given one that disagrees is refused."""
    props = dict(G=m["Gs"], chi=float(m["chi_s"](T)), omega=omega, T=T)
    lambda_so = m["lambda_so"]
    if lambda_so is None:
        lambda_so = reference_stretch(mu_e, **props)
    elif abs(bath_potential(lambda_so, **props) - mu_e) > 1e-6 * R_GAS * T:
        raise ConfigError(f"{name}.lambda_so = {lambda_so!r} is not in equilibrium with the body's reference bath "
                          f"(mu_e = {mu_e:.6g} J/mol needs lambda_so = {reference_stretch(mu_e, **props):.6g})")
    return Membrane(region, Gs=m["Gs"], lambda_so=float(lambda_so), h=m["h"], Ds=m["Ds"], omega=omega,
                    chi_s=m["chi_s"])


def crawler_beam_fields():
    """The keys that the crawler and bilayer-comparison share (docs/theory.md#crawler): the
    body's gel, the coating's linear chi_s(T), the bath (lambda_o, lambda_so follow from it,
    docs/theory.md#reference-state-and-bath) and the beam, whose height includes the coating."""
    return [
        Field("body.G", default=1e4, unit="Pa", low=0, low_open=True, doc="shear modulus of the dry body network"),
        Field("body.chi", default=0.2, doc="body mixing parameter"),
        Field("body.omega", default=6e-5, unit="m^3/mol", low=0, low_open=True, doc="solvent molar volume"),
        Field("body.D", default=1e-9, unit="m^2/s", low=0, low_open=True, doc="solvent diffusivity (body and coating)"),
        Field("coating.Gs", default=1e4, unit="Pa", low=0, low_open=True, doc="shear modulus of the dry coating"),
        Field("coating.chi_0", default=0.2, doc="coating chi_s at T_0 (the reference state)"),
        Field("coating.T_0", default=298.0, unit="K", low=0, low_open=True, doc="reference temperature"),
        Field("coating.slope", default=0.1, unit="1/K", low=0, low_open=True,
              doc="d chi_s / dT (docs/theory.md#crawler)"),
        Field("bath.mu_e", default=0.0, unit="J/mol", doc="bath chemical potential (lambda_o, lambda_so follow)"),
        Field("beam.length", default=20e-3, unit="m", low=0, low_open=True, doc="beam length L"),
        Field("beam.width", default=1e-3, unit="m", low=0, low_open=True, doc="beam width b"),
        Field("beam.height", default=2e-3, unit="m", low=0, low_open=True, doc="total height h0, coating included"),
        Field("beam.beta", default=0.1, low=0, high=0.5, low_open=True, high_open=True, doc="coating share of h0"),
    ]


CRAWLER_BEAM_SECTIONS = {"body": "the beam's gel", "coating": "the thermo-responsive coating", "bath": "the bath",
                         "beam": "geometry"}


def crawler_reference_stretches(cfg):
    """(lambda_o, lambda_so): the body's and the coating's swelling from dry in
    equilibrium with the bath at T_0 (docs/theory.md#reference-state-and-bath), for
    :func:`crawler_beam_fields`."""
    c, b, mu_e = cfg["coating"], cfg["body"], cfg["bath"]["mu_e"]
    return tuple(float(reference_stretch(mu_e, G=G, chi=chi, omega=b["omega"], T=c["T_0"]))
                 for G, chi in ((b["G"], b["chi"]), (c["Gs"], c["chi_0"])))


def series_checkpoints(out, problem, series, inflow, fields, fields_base, written=None):
    """For a scenario whose state is its problem, its recorded ``series`` (a dict of lists)
    and its accumulated ``inflow`` (a one-element list): resume them from the run's
    checkpoint if it is resumed (else write the t = 0 fields), and return the hook for
    :func:`gelsurf.stepping.integrate` (None without checkpoints) and whether it resumed.
    ``written``: the list of the times whose fields the scenario wrote ([0.0] and on), kept
    in the checkpoints (default: only t = 0 is written before the end)."""
    from ..checkpoint import continue_fields

    ck = getattr(out, "checkpoints", None)
    saved = ck.resumed if ck else None
    written = [0.0] if written is None else written
    if saved:
        problem.restore_state(saved["problem"])
        series.update(saved["series"])
        inflow[0] = saved["inflow"]
        written[:] = saved["written"]
        continue_fields(fields, fields_base, written)
    else:
        fields.write(0.0)
    hook = ck.hook(lambda: {"problem": problem.checkpoint_state(), "series": series, "inflow": inflow[0],
                            "written": written}, resume=saved is not None) if ck else None
    return hook, saved is not None
