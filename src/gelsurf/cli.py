"""Command line: ``gelsurf equilibrium``, ``gelsurf bilayer``, ``gelsurf run SCENARIO``
(one run, or with ``--sweep KEY=V1,V2,...`` one run per value; ``--resume DIR``
continues an interrupted run from its checkpoint), ``gelsurf design SCENARIO``, ``gelsurf
status DIR`` (what became of the runs in a result folder).  This module parses and prints;
runs are made by :mod:`gelsurf.runner`, designs by :mod:`gelsurf.design`.

Every user error (a :class:`GelsurfError`, or bad usage) ends with one line
``gelsurf: error: <message>`` on stderr and exit status 2.  A run stopped by SIGINT
or SIGTERM after a converged step (status "partial", see :mod:`gelsurf.checkpoint`)
exits 130 or 143; a Ctrl-C elsewhere exits 130; anything else is a bug and shows its
traceback (exit 1).
"""

from __future__ import annotations

import argparse
import json
import sys
import textwrap
import traceback
from pathlib import Path

from . import checkpoint, parallel, runner, solvers, stepping
from .checkpoint import Interrupted
from .config import Field, Schema, load_raw
from .errors import ConfigError, GelsurfError
from .output import to_jsonable
from .runner import MESH_LEVELS, RunOptions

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


def _whole(least: int):
    """argparse type: a whole number >= ``least``."""

    def convert(text: str) -> int:
        if not (text.strip().isdigit() and int(text) >= least):
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number >= {least}")
        return int(text)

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


class _Unbroken(argparse.HelpFormatter):
    """Help text wrapped between words only, so that no name (bilayer-comparison) is split at its hyphen."""

    def _split_lines(self, text, width):
        return textwrap.wrap(" ".join(text.split()), width, break_on_hyphens=False)


class _ScenarioNames:
    """The registered scenarios' names, as ``run --help`` prints them: the registry (which imports
    NGSolve) is read only when the help is printed."""

    def __str__(self) -> str:
        try:
            return ", ".join(runner.scenarios())
        except GelsurfError:
            return "none (module gelsurf.scenarios is missing)"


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


def _options(args) -> RunOptions:
    """The :class:`RunOptions` of ``gelsurf run``'s flags (a flag left out: its default)."""
    every = checkpoint.DEFAULT_EVERY if args.checkpoint_every is None else args.checkpoint_every
    return RunOptions(mesh=args.mesh or "default", solver=args.solver, native_code=args.native_code,
                      threads=args.threads, checkpoint_every=every, force=args.force)


def _cmd_run(args) -> int:
    """``gelsurf run``: one run, a sweep (``--sweep``, or the scenario's default sweep) or the
    continuation of a run (``--resume``), by :mod:`gelsurf.runner` with the flags' RunOptions."""
    parallel.check_launch()
    scenario = runner.find_scenario(args.scenario)
    schema: Schema = scenario.schema
    default = getattr(scenario, "default_sweep", None)
    if args.help_config:
        if not parallel.is_root():  # under mpiexec: one listing
            return 0
        print(f"configuration keys of scenario '{scenario.name}' (TOML tables [section], or --set KEY=VALUE):")
        print(schema.describe())
        if default:
            print(f"default sweep (without --sweep): {default[0]} = {', '.join(map(str, default[1]))}")
        return 0
    runner.check_mesh_level(scenario, args.mesh)
    if args.solver or parallel.ranks() > 1:  # refused before the result folder is made; PETSc, if
        solvers.choose(args.solver, 0)      # chosen, is initialised on every rank at once
    options = _options(args)
    if args.resume is not None:
        folder = Path(args.resume)
        if args.sweep:
            raise ConfigError("--resume continues one run, not a --sweep: resume each of the sweep's runs "
                              "(--resume DIR/KEY=VALUE)")
        if args.out is not None and Path(args.out).resolve() != folder.resolve():
            raise ConfigError(f"--resume {folder} continues the run in {folder}: leave out --out {args.out}")
        runner.resume(scenario, folder, options, config_file=args.config, overrides=args.set, mesh=args.mesh,
                      checkpoint_every=args.checkpoint_every)
        return 0
    if len(args.sweep) > 1:
        raise ConfigError("give --sweep once: a sweep varies one key")
    planned = runner.sweep_values(args.sweep[0]) if args.sweep else runner.default_sweep(scenario, args.set)
    if planned:
        runner.sweep(scenario, *planned, args.out, options, config_file=args.config, overrides=args.set)
        return 0
    runner.run(scenario, load_raw(schema, args.config, args.set), args.out, options)
    return 0


def _cmd_design(args) -> int:
    from . import design

    return design.run(args)


def _cmd_fit(args) -> int:
    from . import calibration

    return calibration.run(args)


def _cmd_status(args) -> int:
    from . import status

    for run in status.report(args.folder):
        print(run.line())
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

    run = sub.add_parser("run", help="run a scenario (or a sweep over one key) into a result folder",
                         formatter_class=_Unbroken,
                         description="Run SCENARIO into the result folder DIR; with --sweep (or the "
                                     "scenario's default sweep) once per value into DIR/KEY=VALUE/, "
                                     "DIR/summary.json listing the runs.")
    names = run.add_argument("scenario", metavar="SCENARIO",
                             help="the scenario: %(scenarios)s ('model': your own model file, "
                                  "docs/model-file.md)")
    names.scenarios = _ScenarioNames()  # argparse fills %(scenarios)s from the argument's attributes
    run.add_argument("--config", metavar="FILE.toml", help="TOML configuration file")
    run.add_argument("--out", metavar="DIR", help="result folder (default: SCENARIO-output)")
    run.add_argument("--mesh", choices=MESH_LEVELS, help="mesh refinement level (default: default); not for "
                                                         "'model', whose model file brings its own mesh")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="override one configuration key (TOML literal), e.g. --set body.G=2e4")
    run.add_argument("--sweep", action="append", default=[], metavar="KEY=V1,V2,...",
                     help="run once per value (TOML literals, applied after --set) into DIR/KEY=VALUE/, "
                          "e.g. --sweep membrane.Ds_over_D=1,10,100 or --sweep geometry.shape='cube','disk'; "
                          "replaces the scenario's default sweep")
    run.add_argument("--force", action="store_true",
                     help="overwrite an existing result; not needed for a folder whose run failed before its "
                          "first time step (summary.json: before_first_step), which holds no result")
    run.add_argument("--checkpoint-every", type=_whole(0), metavar="N",
                     help=f"write a checkpoint (DIR/{checkpoint.LATEST}) every N accepted time steps "
                          f"(default {checkpoint.DEFAULT_EVERY}; 0: only when stopped by SIGINT/SIGTERM)")
    run.add_argument("--resume", metavar="DIR",
                     help="continue the interrupted run in DIR from its last checkpoint, with the "
                          "configuration recorded there")
    run.add_argument("--solver", choices=solvers.SOLVERS,
                     help="linear solver of the Newton tangent: direct (MUMPS, or UMFPACK), iterative (GMRES with a "
                          "block preconditioner), petsc-mumps (MUMPS through PETSc, distributed under mpiexec), "
                          "petsc-iterative (u-p-mu: GMRES with algebraic multigrid through PETSc) or "
                          f"auto (default: iterative from {solvers.AUTO_MIN_DOFS} DOFs in 3-D, "
                          f"{solvers.AUTO_MIN_DOFS_U_P_MU} in u-p-mu without membranes; under mpiexec "
                          "petsc-mumps where PETSc is installed, else direct)")
    run.add_argument("--native-code", action="store_true",
                     help="compile the forms to machine code: a tangent of a 5^3 cube assembles in 0.21 s "
                          "against 0.27 s (BENCHMARKS.md), for a C++ compile of 20-30 s when the run starts "
                          "(5-6 s with ccache installed), so it pays only in runs of minutes; needs a C++ compiler")
    run.add_argument("--threads", type=_whole(1), metavar="N",
                     help=f"run every time step on N threads (1: sequential; default: all cores from "
                          f"{stepping.TASK_MANAGER_MIN_DOFS} DOFs on, sequential below); the results are the same")
    run.add_argument("--help-config", action="store_true", help="list the scenario's configuration keys")
    run.set_defaults(func=_cmd_run)

    ds = sub.add_parser("design", help="optimise a scenario's keys for an objective (scipy, bounded)",
                        description="Vary keys of SCENARIO within bounds to minimise an objective of its results; "
                                    "every evaluation is a result folder under DIR/evaluations/ (reused when found "
                                    "complete), DIR/design.json the best design and every evaluation.")
    ds.add_argument("scenario", metavar="SCENARIO")
    ds.add_argument("--vary", action="append", default=[], metavar="KEY=LOW:HIGH",
                    help="a number key and its bounds (KEY=log:LOW:HIGH on a log scale); repeat for more keys")
    ds.add_argument("--objective", metavar="NAME",
                    help="drug-release: release_profile or released_at (with --target); crawler: speed or "
                         "advance_per_cycle; bilayer-comparison: curvature=KAPPA@CHI_S; every scenario: a "
                         "summary.json key KEY to minimise, max:KEY, or KEY=VALUE to hit")
    ds.add_argument("--target", metavar="FILE.csv", help="target curve: columns time_h,released_percent")
    ds.add_argument("--config", metavar="FILE.toml", help="TOML configuration file")
    ds.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one key, as for run")
    ds.add_argument("--mesh", choices=MESH_LEVELS, help="mesh refinement level (default: default)")
    ds.add_argument("--out", metavar="DIR", help="design folder (default: SCENARIO-design)")
    ds.add_argument("--resume", metavar="DIR", help="continue the design in DIR, reusing its complete evaluations")
    ds.add_argument("--budget", type=_whole(1), default=40, metavar="N", help="at most N evaluations (default 40)")
    ds.add_argument("--start", action="append", default=[], metavar="KEY=VALUE",
                    help="the starting value of a varied key (default: the middle of its range)")
    ds.add_argument("--method", choices=("least-squares", "powell"),
                    help="the optimiser (default: least-squares for a misfit to a target, else powell)")
    ds.add_argument("--jobs", type=_whole(1), metavar="N",
                    help="least squares: run N evaluations at a time in worker processes (default: one more "
                         "than the --vary keys, each trial point with its differences, up to twice the cores)")
    ds.set_defaults(func=_cmd_design)

    ft = sub.add_parser("fit", help="fit a model file's constants to measured columns, with their uncertainty",
                        description="Least squares with the exact Jacobian (sensitivities): the varied constants of "
                                    "a model file fitted to target columns of its timeseries.csv; DIR/fit.json holds "
                                    "the values, their covariance and confidence intervals, the Jacobian's singular "
                                    "values and the combinations the data do not determine, DIR/fit.png the fit, its "
                                    "residuals and the confidence ellipses.")
    ft.add_argument("scenario", metavar="SCENARIO", help="model (a model file, with --config)")
    ft.add_argument("--config", metavar="FILE.toml", help="the model file")
    ft.add_argument("--vary", action="append", default=[], metavar="KEY=LOW:HIGH",
                    help="a constant and its bounds: materials.NAME.{G,chi,D,lambda_o,omega}, "
                         "membrane.1.{Gs,chi_s,Ds,h,lambda_so,omega}, solute.NAME.{D,k,n}, bc.K.q (a flux), "
                         "bc.K.mu_e (a bath); repeat")
    ft.add_argument("--objective", metavar="fit:COLUMN[,COLUMN]",
                    help="the timeseries.csv columns fitted: volume_m3, volume_ratio, solvent_mol, "
                         "membrane_1_thickness_stretch_mean, NAME_released_percent")
    ft.add_argument("--target", metavar="FILE.csv", help="the measured values: a column t_s and each fitted column")
    ft.add_argument("--weight", action="append", default=[], metavar="COLUMN=W",
                    help="a column's weight (default: one over the root mean square of its target values)")
    ft.add_argument("--start", action="append", default=[], metavar="KEY=VALUE",
                    help="the starting value of a varied key (default: the model file's)")
    ft.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one key, as for run")
    ft.add_argument("--confidence", type=float, default=0.95, help="of the intervals (default 0.95)")
    ft.add_argument("--out", metavar="DIR", help="result folder (default: model-fit)")
    ft.set_defaults(func=_cmd_fit)

    st = sub.add_parser("status", help="running, stopped, partial, failed or complete: the runs in a result folder",
                        description="One line per run in DIR and its sub-folders (a sweep's runs): running (its "
                                    "process is alive), stopped (killed or crashed: the command that resumes it), "
                                    "partial, failed or complete, with the last converged time.")
    st.add_argument("folder", metavar="DIR")
    st.set_defaults(func=_cmd_status)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except GelsurfError as err:
        message = " ".join(line.strip() for line in str(err).splitlines() if line.strip())
        if parallel.is_root():  # under MPI every rank has the same error: print it once
            print(f"gelsurf: error: {message or type(err).__name__}", file=sys.stderr)
        return 2
    except Interrupted as stop:
        if parallel.is_root():
            print(f"gelsurf: {stop}", file=sys.stderr)
        return 128 + stop.signum
    except KeyboardInterrupt:
        print("gelsurf: interrupted", file=sys.stderr)
        return 130
    except SystemExit as exit_:  # --help
        return exit_.code if isinstance(exit_.code, int) else 0
    except Exception:  # a bug: under MPI the other ranks must not wait for this one forever
        if parallel.ranks() > 1:
            traceback.print_exc()
            parallel.abort(1)
        raise


if __name__ == "__main__":
    sys.exit(main())
