"""Command line: ``gelsurf equilibrium``, ``gelsurf bilayer``, ``gelsurf run SCENARIO``.

Every user error (a :class:`GelsurfError`, or bad usage) ends with one line
``gelsurf: error: <message>`` on stderr and exit status 2; Ctrl-C exits 130;
anything else is a bug and shows its traceback (exit 1).
"""

from __future__ import annotations

import argparse
import difflib
import importlib
import json
import sys

from .config import Field, Schema, load_raw
from .errors import ConfigError, GelsurfError
from .output import ResultDir, to_jsonable

MESH_LEVELS = ("coarse", "default", "fine")

# Flags of the algebraic commands, checked like configuration keys (paper, table tabparam1).
_FLAGS = {
    "--G": Field("G", default=1e4, unit="Pa", low=0, low_open=True, doc="shear modulus of the dry body network"),
    "--Gs": Field("Gs", default=1e4, unit="Pa", low=0, low_open=True, doc="shear modulus of the dry coating"),
    "--chi": Field("chi", default=0.2, doc="body solvent-polymer mixing parameter"),
    "--omega": Field("omega", default=6e-5, unit="m^3/mol", low=0, low_open=True, doc="solvent molar volume"),
    "--T": Field("T", default=298.0, unit="K", low=0, low_open=True, doc="temperature"),
    "--lambda-o": Field("lambda_o", default=None, low=1, low_open=True, doc="body swelling stretch from dry"),
    "--lambda-so": Field("lambda_so", default=None, low=1, low_open=True, doc="coating swelling stretch from dry"),
    "--mu-e": Field("mu_e", default=None, unit="J/mol", doc="bath chemical potential"),
    "--chi-s": Field("chi_s", doc="coating mixing parameter(s), comma separated"),
    "--chi-s-ref": Field("chi_s_ref", default=0.2, doc="coating mixing parameter of the reference state"),
    "--h0": Field("h0", default=2e-3, unit="m", low=0, low_open=True, doc="total beam height"),
    "--b": Field("b", default=1e-3, unit="m", low=0, low_open=True, doc="beam width"),
    "--beta": Field("beta", default=0.1, low=0, high=1, low_open=True, high_open=True,
                    doc="coating fraction of the height"),
}


class _Parser(argparse.ArgumentParser):
    """Usage errors become GelsurfError, so they print as one line like every user error."""

    def error(self, message):
        raise GelsurfError(f"{message} (see '{self.prog} --help')")


def _number(flag: str):
    """argparse type: a float (or comma list of floats) checked by the flag's Field."""
    field = _FLAGS[flag]

    def convert(text: str):
        try:
            values = [float(part) for part in text.split(",")]
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if len(values) > 1 and flag != "--chi-s":
            raise argparse.ArgumentTypeError(f"{text!r}: give one number")
        checked = [field.check(v, label=flag) for v in values]
        return checked if flag == "--chi-s" else checked[0]

    convert.__name__ = "number"
    return convert


def _add(parser, *flags, **defaults):
    for flag in flags:
        field = _FLAGS[flag]
        default = defaults.get(field.name, field.default)
        unit = f" [{field.unit}]" if field.unit else ""
        shown = "" if default is None else f" (default {default:g})" if isinstance(default, float) \
            else f" (default {default})"
        parser.add_argument(flag, dest=field.name, type=_number(flag), default=default,
                            metavar="X", help=f"{field.doc}{unit}{shown}")


def _print_table(rows, header=None) -> None:
    rows = [tuple(header)] + rows if header else rows
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for row in rows:
        print("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip())


def _cmd_equilibrium(args) -> int:
    from . import equilibrium

    material = dict(G=args.G, chi=args.chi, omega=args.omega, T=args.T)
    result = dict(material, lambda_o=args.lambda_o, mu_e=args.mu_e)
    if args.lambda_o is None and args.mu_e is None:
        raise ConfigError("give --lambda-o (prints mu_e), --mu-e (prints lambda_o) or both (prints lambda)")
    if args.mu_e is None:
        result["mu_e"] = float(equilibrium.bath_potential(args.lambda_o, **material))
    elif args.lambda_o is None:
        result["lambda_o"] = float(equilibrium.reference_stretch(args.mu_e, **material))
    else:
        result["lambda"] = float(equilibrium.swelling_stretch(args.mu_e, lambda_o=args.lambda_o, **material))
    if args.json:
        print(json.dumps(to_jsonable(result)))
        return 0
    given = {"lambda_o": args.lambda_o, "mu_e": args.mu_e}
    labels = {"G": ("G", "Pa", "shear modulus (dry network)"), "chi": ("chi", "", "mixing parameter"),
              "omega": ("Omega", "m^3/mol", "solvent molar volume"), "T": ("T", "K", "temperature"),
              "lambda_o": ("lambda_o", "", "reference stretch from dry"),
              "mu_e": ("mu_e", "J/mol", "bath chemical potential"),
              "lambda": ("lambda", "", "free-swelling stretch from the reference")}
    rows = []
    for key, value in result.items():
        name, unit, doc = labels[key]
        computed = key == "lambda" or (key in given and given[key] is None)
        rows.append((name, f"{value:.6g}", unit, doc + ("  <- computed" if computed else "")))
    _print_table(rows)
    return 0


def _cmd_bilayer(args) -> int:
    from . import bilayer, equilibrium

    common = dict(omega=args.omega, T=args.T)
    lambda_o, lambda_so = args.lambda_o, args.lambda_so
    if lambda_o is None:
        lambda_o = equilibrium.reference_stretch(args.mu_e, G=args.G, chi=args.chi, **common)
    if lambda_so is None:
        lambda_so = equilibrium.reference_stretch(args.mu_e, G=args.Gs, chi=args.chi_s_ref, **common)
    inputs = dict(G=args.G, Gs=args.Gs, chi=args.chi, chi_s_ref=args.chi_s_ref, mu_e=args.mu_e,
                  lambda_o=float(lambda_o), lambda_so=float(lambda_so), h0=args.h0, b=args.b,
                  beta=args.beta, **common)
    rows = []
    for chi_s in args.chi_s:
        axis = bilayer.bilayer_axis(G=args.G, Gs=args.Gs, chi=args.chi, chi_s=chi_s, lambda_o=lambda_o,
                                    lambda_so=lambda_so, mu_e=args.mu_e, h0=args.h0, b=args.b,
                                    beta=args.beta, **common)
        rows.append({"chi_s": chi_s, "Lambda_o": float(axis.Lambda_o), "kappa": float(axis.kappa),
                     "lambda_f": float(axis.lambda_f), "lambda_fs": float(axis.lambda_fs)})
    if args.json:
        print(json.dumps(to_jsonable(dict(inputs, rows=rows))))
        return 0
    print(f"lambda_o = {lambda_o:.6g}, lambda_so = {lambda_so:.6g} (reference stretches from dry), "
          f"mu_e = {args.mu_e:g} J/mol")
    _print_table([tuple(f"{r[k]:.6g}" for k in r) for r in rows],
                 header=("chi_s", "Lambda_o", "kappa [1/m]", "lambda_f", "lambda_fs"))
    return 0


def _scenario(name: str):
    """The registered scenario ``name`` (registry: ``gelsurf.scenarios.SCENARIOS``)."""
    try:
        registry = importlib.import_module("gelsurf.scenarios").SCENARIOS
    except ModuleNotFoundError as err:
        if err.name != "gelsurf.scenarios":
            raise
        raise GelsurfError("no scenarios are installed (module gelsurf.scenarios is missing)") from None
    if name not in registry:
        close = difflib.get_close_matches(name, list(registry), n=1)
        hint = f"did you mean '{close[0]}'? " if close else ""
        raise GelsurfError(f"unknown scenario '{name}'; {hint}available: {', '.join(sorted(registry)) or 'none'}")
    return registry[name]


def _cmd_run(args) -> int:
    scenario = _scenario(args.scenario)
    schema: Schema = scenario.schema
    if args.help_config:
        print(f"configuration keys of scenario '{scenario.name}' (TOML tables [section], or --set KEY=VALUE):")
        print(schema.describe())
        return 0
    raw = load_raw(schema, args.config, args.set)
    config = schema.parse(raw)
    out_dir = args.out or f"{scenario.name}-output"
    info = {"scenario": scenario.name, "mesh_level": args.mesh, "parameters": raw}
    with ResultDir(out_dir, force=args.force, info=info) as out:
        summary = scenario.run(config, out, args.mesh)
        out.complete(summary)
    print(f"gelsurf: {scenario.name} complete, results in {out.path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="gelsurf", description="Polymer gels with swelling material surfaces.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    eq = sub.add_parser("equilibrium", help="free-swelling equilibrium (eq:chemeq2) as algebra",
                        description="Given --lambda-o prints mu_e; given --mu-e prints lambda_o; "
                                    "given both prints the free-swelling stretch lambda.")
    _add(eq, "--G", "--chi", "--omega", "--T", "--lambda-o", "--mu-e")
    eq.add_argument("--json", action="store_true", help="print one JSON object")
    eq.set_defaults(func=_cmd_equilibrium)

    bl = sub.add_parser("bilayer", help="plane-bending bilayer: axis stretch and curvature vs chi_s",
                        description="Lambda_o and kappa of the coated beam for each --chi-s; the "
                                    "reference stretches follow from --mu-e unless given.")
    _add(bl, "--G", "--Gs", "--chi", "--chi-s", "--chi-s-ref", "--mu-e", "--omega", "--T",
         "--h0", "--b", "--beta", "--lambda-o", "--lambda-so", chi_s="0.2,0.3,0.4", mu_e=0.0)
    bl.add_argument("--json", action="store_true", help="print one JSON object")
    bl.set_defaults(func=_cmd_bilayer)

    run = sub.add_parser("run", help="run a scenario into a result folder")
    run.add_argument("scenario", metavar="SCENARIO")
    run.add_argument("--config", metavar="FILE.toml", help="TOML configuration file")
    run.add_argument("--out", metavar="DIR", help="result folder (default: SCENARIO-output)")
    run.add_argument("--mesh", choices=MESH_LEVELS, default="default", help="mesh refinement level")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="override one configuration key (TOML literal), e.g. --set body.G=2e4")
    run.add_argument("--force", action="store_true", help="overwrite an existing result")
    run.add_argument("--help-config", action="store_true", help="list the scenario's configuration keys")
    run.set_defaults(func=_cmd_run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except GelsurfError as err:
        message = " ".join(line.strip() for line in str(err).splitlines() if line.strip())
        print(f"gelsurf: error: {message or type(err).__name__}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("gelsurf: interrupted", file=sys.stderr)
        return 130
    except SystemExit as exit_:  # --help
        return exit_.code if isinstance(exit_.code, int) else 0


if __name__ == "__main__":
    sys.exit(main())
