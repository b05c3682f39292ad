"""Pieces that every scenario's configuration shares."""

from __future__ import annotations

from ..body import MOBILITIES, BodyMaterial
from ..chi import T_RANGE, chi_law_from_config
from ..config import REQUIRED, Field, not_above, not_below
from ..equilibrium import bath_potential, reference_stretch
from ..errors import ConfigError
from ..flory_rehner import R_GAS
from ..layout import FORMULATIONS
from ..membrane import Membrane

# The range of each kind of physical input: stated in --help-config (the range, and in the
# key's description why) and checked as the configuration is read.  Beyond them the
# algebra of eq:chemeq2 or the solves overflow, or report nonsense, long before a state is
# reached: the bounds are generous, physical ones.
RANGES = {
    "modulus": (dict(unit="Pa", low=1, high=1e12),
                "from 1 Pa, softer than any gel network, to 1e12 Pa, twice diamond's shear modulus"),
    "chi": (dict(low=-10, high=10), "within +-10: real polymer-solvent pairs lie within about [-1, 3]"),
    "stretch": (dict(low=1, low_open=True, high=100),
                "at most 100: a million times the dry volume, beyond any gel's swelling"),
    "molar_volume": (dict(unit="m^3/mol", low=1e-6, high=1e-2), "1 to 10^4 cm^3/mol: water's is 18"),
    "diffusivity": (dict(unit="m^2/s", low=0, low_open=True, high=1e-3),
                    "at most 1e-3 m^2/s: a hundred times a gas's"),
    "diffusivity_or_0": (dict(unit="m^2/s", low=0, high=1e-3), "at most 1e-3 m^2/s: a hundred times a gas's"),
    "thickness": (dict(unit="m", low=1e-9, high=1.0), "from a nanometre, a molecular layer, to a metre"),
    "temperature": (dict(unit="K", low=T_RANGE[0], high=T_RANGE[1]),
                    "1 K to 1e4 K: any solvent is liquid well inside"),
    "time": (dict(unit="s", low=0, low_open=True, high=1e15), "at most 1e15 s, 30 million years"),
    "potential": (dict(unit="J/mol", low=-1e7, high=1e7),
                  "within +-1e7 J/mol, 4000 RT at 298 K: below -700 RT a gel is dry to machine precision"),
    "exponent": (dict(low=-100, high=100), "within +-100: (J_s delta)^100 of a membrane swollen by 1.5 is 4e17"),
    "permeability": (dict(unit="m/s", low=0, high=1e4), "at most 1e4 m/s: a gas's diffusivity over a nanometre"),
    "concentration": (dict(low=0, high=1e12), "0 to 1e12, in the unit c is given in (a solid holds ~1e5 mol/m^3)"),
    "flux": (dict(unit="mol/(m^2 s)", low=-1e6, high=1e6), "within +-1e6 mol/(m^2 s): water flowing at 18 m/s"),
    "factor": (dict(low=-1e6, high=1e6), "within +-1e6"),
    "traction": (dict(unit="Pa", low=-1e12, high=1e12), "each within +-1e12 Pa, as the moduli"),
    "viscosity": (dict(unit="N s/m^2", low=0, high=1e15),
                  "at most 1e15 N s/m^2, five million times pitch's viscosity (2e8 Pa s)"),
    "tolerance": (dict(low=0, low_open=True, high=1), "at most 1: a relative error of 100 %"),
}


def bounded(name, what, doc, default=REQUIRED, kind=float, parse=None, **field):
    """The :class:`Field` ``name`` of a physical input of kind ``what`` (a key of
    :data:`RANGES`): its unit and range, and ``doc`` followed by why the range is what it is."""
    limits, why = RANGES[what]
    return Field(name, kind, default=default, doc=f"{doc} ({why})", parse=parse, **{**limits, **field})


def temperature_field(name, default, doc):
    """A temperature key (K), a number."""
    return bounded(name, "temperature", doc, default=default)


def time_field(name, default, doc):
    """A time key (s) > 0, a number (``default=None``: optional)."""
    return bounded(name, "time", doc, default=default)


def chi_field(name, default, doc):
    """A mixing parameter: a number or a chi(T) law (chi.chi_law_from_config), its chi values bounded."""
    return bounded(name, "chi", doc, default=default, kind="chi_law", parse=chi_law_from_config)


FIRST_STEP_RULE = not_above("time.dt_initial", "time.dt_max", "the first step cannot exceed the largest")
# Steps that could not reach time.t_end in a run of reasonable length: the steps grow by a factor
# from the first, the largest bounds their number, the solute takes sub-steps of at most its own.
STEP_SIZE_RULES = (
    not_below("time.dt_initial", "time.t_end", 1e-9, "the steps would grow from it for long"),
    not_below("time.dt_max", "time.t_end", 1e-4, "more than 10 000 steps"),
    not_below("time.solute_step", "time.t_end", 1e-4, "more than 10 000 solute sub-steps"),
)


def body_fields(*, G=1e4, chi=0.2, lambda_o=1.5, omega=6e-5, D=1e-9, table="body"):
    """The keys of the gel of `eq:flory3d`, `eq:flux3d` in ``table`` (``body.*``, or e.g.
    ``materials.*`` for a table per region) with the given defaults."""
    return [
        bounded(f"{table}.G", "modulus", "shear modulus of the dry network", default=G),
        chi_field(f"{table}.chi", chi, "mixing parameter chi, or a chi(T) law"),
        bounded(f"{table}.lambda_o", "stretch", "swelling stretch of the reference state", default=lambda_o),
        bounded(f"{table}.omega", "molar_volume", "solvent molar volume", default=omega),
        bounded(f"{table}.D", "diffusivity", "solvent diffusivity", default=D),
        Field(f"{table}.mobility", str, default="reference", choices=MOBILITIES,
              doc="solvent mobility c D/RT in the reference metric (eq:flux3d) or c D/RT C^-1 (current, the peer's)"),
    ]


def membrane_fields(table="membrane"):
    """The keys of a swelling material surface in ``table`` (``membrane``, or ``membrane.*`` of an
    array of tables): Gs, chi_s, lambda_so, h, Ds (as :func:`coating` takes them)."""
    return [
        bounded(f"{table}.Gs", "modulus", "membrane shear modulus (dry)", default=1e4),
        chi_field(f"{table}.chi_s", 0.2, "membrane mixing parameter"),
        bounded(f"{table}.lambda_so", "stretch",
                "membrane reference stretch (default: in equilibrium with the body's reference bath)", default=None),
        bounded(f"{table}.h", "thickness", "membrane reference thickness", default=1e-5),
        bounded(f"{table}.Ds", "diffusivity_or_0", "membrane solvent diffusivity", default=1e-9),
    ]


def time_tolerance_field():
    """``time.tolerance``: the steps sized by sdirk2's estimate of their time error, or as by default."""
    return bounded("time.tolerance", "tolerance",
                   "time error allowed per step, relative to each field's size: sdirk2 (order 2) with steps sized "
                   "by its error estimate (default none: backward Euler, steps grown while Newton converges easily)",
                   default=None)


def formulation_field():
    """``model.formulation``: the fields the body is solved for (docs/theory.md#the-u-p-mu-formulation)."""
    return Field("model.formulation", str, default="u-mu", choices=FORMULATIONS,
                 doc="u-mu: displacement and chemical potential, c from J; u-p-mu: also c and the swelling "
                     "constraint's pressure p (the constraint held by p)")


def time_stepping(cfg):
    """GelProblem's ``time_scheme`` and ``time_tolerance`` for a configuration's ``time.tolerance``."""
    tolerance = cfg["time"]["tolerance"]
    return {} if tolerance is None else {"time_scheme": "sdirk2", "time_tolerance": tolerance}


def body_material(b):
    """The :class:`BodyMaterial` of a parsed table of :func:`body_fields`' keys (``cfg["body"]``)."""
    return BodyMaterial(G=b["G"], lambda_o=b["lambda_o"], D=b["D"], omega=b["omega"], chi=b["chi"],
                        mobility=b["mobility"])


def coating(m, region, mu_e, T, omega, name="membrane", bath_of="the body"):
    """The :class:`Membrane` of a parsed table ``m`` of :func:`membrane_fields`' keys (named
    ``name`` in messages; ``bath_of`` names what sets the bath) on ``region``, for the body's solvent
    volume ``omega``.  Its reference
    state is in equilibrium with the body's bath ``mu_e`` (docs/theory.md#reference-state-and-bath):
    without ``lambda_so`` it is computed, a given one that disagrees is refused."""
    props = dict(G=m["Gs"], chi=float(m["chi_s"](T)), omega=omega, T=T)
    given = (f"{name}.Gs = {m['Gs']:g} Pa and {name}.chi_s = {props['chi']:g} at {T:g} K, in the reference bath "
             f"of {bath_of}, mu_e = {mu_e:.6g} J/mol")
    try:
        needed = reference_stretch(mu_e, **props)
    except ConfigError as err:  # no swollen state of the membrane in that bath
        needed, why = None, str(err).removeprefix("free swelling: ")
    lambda_so = m["lambda_so"]
    if lambda_so is None and needed is None:
        raise ConfigError(f"{name}: no reference state of the membrane with {given}: {why}")
    if lambda_so is None:
        lambda_so = needed
    elif abs(bath_potential(lambda_so, **props) - mu_e) > 1e-6 * R_GAS * T:
        need = f"needs lambda_so = {needed:.6g}" if needed is not None else f"admits no lambda_so: {why}"
        raise ConfigError(f"{name}.lambda_so = {lambda_so!r} is not in equilibrium with its reference bath "
                          f"(with {given}, it {need})")
    return Membrane(region, Gs=m["Gs"], lambda_so=float(lambda_so), h=m["h"], Ds=m["Ds"], omega=omega,
                    chi_s=m["chi_s"])


def crawler_beam_fields():
    """The keys that the crawler and bilayer-comparison share (docs/theory.md#crawler): the
    body's gel, the coating's linear chi_s(T), the bath (lambda_o, lambda_so follow from it,
    docs/theory.md#reference-state-and-bath) and the beam, whose height includes the coating."""
    return [
        bounded("body.G", "modulus", "shear modulus of the dry body network", default=1e4),
        bounded("body.chi", "chi", "body mixing parameter", default=0.2),
        bounded("body.omega", "molar_volume", "solvent molar volume", default=6e-5),
        bounded("body.D", "diffusivity", "solvent diffusivity (body and coating)", default=1e-9),
        bounded("coating.Gs", "modulus", "shear modulus of the dry coating", default=1e4),
        bounded("coating.chi_0", "chi", "coating chi_s at T_0 (the reference state)", default=0.2),
        temperature_field("coating.T_0", 298.0, "reference temperature"),
        Field("coating.slope", default=0.1, unit="1/K", low=0, low_open=True, high=10,
              doc="d chi_s / dT (docs/theory.md#crawler; at most 10/K: half the range of chi in a kelvin)"),
        bounded("bath.mu_e", "potential", "bath chemical potential (lambda_o, lambda_so follow)", default=0.0),
        Field("beam.length", default=20e-3, unit="m", low=1e-6, high=1, doc="beam length L"),
        Field("beam.width", default=1e-3, unit="m", low=1e-6, high=1, doc="beam width b"),
        Field("beam.height", default=2e-3, unit="m", low=1e-6, high=1, doc="total height h0, coating included"),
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
