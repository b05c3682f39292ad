"""``gelsurf fit``: a model file's constants fitted to measured columns of its timeseries.csv,
by least squares with the exact Jacobian (docs/calibration.md; docs/theory.md#sensitivities,
docs/theory.md#calibration).

Each trial point is one run of the model file (:mod:`gelsurf.scenarios.model`) with
:class:`gelsurf.sensitivity.Sensitivities` to the varied keys.  The run lands on the model's
recorded times and on the target's, so at the fitted values it takes the steps of
``gelsurf run model`` when the target's times are among those.  The columns are weighted by
``--weight`` (default: one over the root mean square of the target's column, so that columns
of different units count alike); the covariance is that of the weighted residual.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .config import load_raw
from .design import parse_start, parse_vary
from .errors import ConfigError
from .fit import least_squares, plot
from .laws import DIFFERENTIABLE
from .output import write_json
from .scenarios import model
from .sensitivity import Sensitivities
from .stepping import integrate

COLUMNS = ("volume_m3", "volume_ratio", "solvent_mol", "membrane_1_thickness_stretch_mean")
OBJECTIVE = "fit:"


def slopes(problem, solutes):
    """{column of timeseries.csv: its derivatives (an array) as a function of the problem's
    :class:`Sensitivities`} for the columns of :func:`gelsurf.scenarios.model.columns` that the fit
    differentiates, ``problem`` in its reference state (``solutes``: the model file's {name: Solute})."""
    volume0 = problem.volume()

    def solvent(s):
        total = s.of(problem.concentration)
        for i, m in enumerate(problem.membranes):
            total = total + s.of(lambda x, i=i: problem.surface_concentration_on(i, x), boundary=m.region)
        return total

    out = {"volume_m3": lambda s: s.of(problem.volume_ratio),
           "volume_ratio": lambda s: s.of(problem.volume_ratio) / volume0, "solvent_mol": solvent}
    if problem.membranes:
        region = problem.membranes[0].region
        area = problem.integrate(1.0, boundary=region)
        out["membrane_1_thickness_stretch_mean"] = lambda s: s.of(problem.thickness_stretch, boundary=region) / area
    for name, field in zip(solutes, problem.solutes):
        amount = field.amount()
        out[f"{name}_released_percent"] = \
            lambda s, field=field, amount=amount: -100 * s.solute_amount(field.solute.name) / amount
    return out


def sensitivity_name(key, cfg):
    """The :class:`Sensitivities` name of the model-file ``key`` in the parsed model file ``cfg``:
    ``materials.NAME.X`` (one material), ``membrane.1.X`` (one membrane), ``solute.NAME.X``,
    ``bc.K.q`` of a flux or ``bc.K.mu_e`` of a bath (a number)."""
    parts = key.split(".")
    listed = (f"materials.NAME.{{{','.join(n[5:] for n in DIFFERENTIABLE if n.startswith('body.'))}}}, "
              f"membrane.1.{{{','.join(n[9:] for n in DIFFERENTIABLE if n.startswith('membrane.'))}}}, "
              "solute.NAME.{D,k,n}, bc.K.q of a flux, bc.K.mu_e of a bath")
    if len(parts) == 3 and parts[0] == "materials" and f"body.{parts[2]}" in DIFFERENTIABLE:
        if len(cfg["materials"]) > 1:
            raise ConfigError(f"--vary {key}: the fit differentiates a model of one material "
                              f"(this one has {', '.join(sorted(cfg['materials']))})")
        return f"body.{parts[2]}"
    if len(parts) == 3 and parts[0] == "membrane" and f"membrane.{parts[2]}" in DIFFERENTIABLE:
        if len(cfg["membrane"]) > 1:
            raise ConfigError(f"--vary {key}: the fit differentiates a model of at most one membrane")
        return f"membrane.{parts[2]}"
    if len(parts) == 3 and parts[0] == "solute" and parts[2] in ("D", "k", "n"):
        return f"solute[solute.{parts[1]}].{parts[2]}"
    if len(parts) == 3 and parts[0] == "bc" and parts[2] in ("q", "mu_e") and parts[1].isdigit():
        kind = {"q": "flux", "mu_e": "bath"}[parts[2]]
        k = int(parts[1])
        if not 1 <= k <= len(cfg["bc"]) or cfg["bc"][k - 1]["type"] != kind:
            raise ConfigError(f"--vary {key}: [[bc]] number {k} is not a {kind}")
        return f"{kind}[{cfg['bc'][k - 1]['on']}].value"
    raise ConfigError(f"--vary {key}: not a constant that gelsurf fit differentiates ({listed})")


def _fixed_baths(cfg, names):
    """ConfigError if a bath at the reference state (no mu_e) would move with a varied constant:
    the sensitivities hold the boundary data fixed."""
    if not any(n.startswith(("body.", "membrane.")) for n in names):
        return
    for k, bc in enumerate(cfg["bc"], 1):
        if bc["type"] in ("bath", "edge_bath") and bc["mu_e"] is None:
            raise ConfigError(f"bc.{k}: a {bc['type']} without mu_e holds the reference bath, which moves with the "
                              f"constants fitted; give its mu_e (J/mol) to fit them")


def read_target(path, names):
    """(times, {column: values}) of the target CSV ``path``: a column ``t_s`` and each of ``names``."""
    try:
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
        times = np.array([float(r["t_s"]) for r in rows])
        values = {n: np.array([float(r[n]) for r in rows]) for n in names}
    except (OSError, KeyError, ValueError, TypeError) as err:
        raise ConfigError(f"--target {path}: expected a CSV file with the columns t_s,{','.join(names)} "
                          f"({type(err).__name__}: {err})") from None
    if times.size == 0:
        raise ConfigError(f"--target {path}: no rows")
    bad = [n for n, v in (("t_s", times), *values.items()) if not np.all(np.isfinite(v))]
    if bad or not np.all(times > 0) or not np.all(np.diff(times) > 0):
        raise ConfigError(f"--target {path}: " + (f"column {bad[0]} has a value that is not a number" if bad else
                                                  "t_s must be positive and increasing"))
    return times, values


class ModelRun:
    """``values -> (the columns at the target's times, their Jacobian)`` of a model file, the
    columns stacked and weighted: the ``model`` that :func:`gelsurf.fit.least_squares` takes."""

    def __init__(self, config, overrides, keys, names, times, weights):
        self.schema = model.SCHEMA
        self.config, self.overrides, self.keys, self.names = config, list(overrides), keys, names
        self.times, self.weights = times, weights
        self.curves = {}  # the last run's columns (unweighted)

    def __call__(self, values):
        cfg = self.schema.parse(load_raw(self.schema, self.config, [*self.overrides, *zip(self.keys, values)]))
        if self.times[-1] > cfg["time"]["t_end"] * (1 + 1e-12):
            raise ConfigError(f"--target: its last time {self.times[-1]:g} s is after time.t_end = "
                              f"{cfg['time']['t_end']:g} s")
        setup = model.build(cfg, differentiable=[n for n in self.names if n in DIFFERENTIABLE])
        problem = setup.problem
        sens = Sensitivities(problem, self.names)
        value_of, slope_of = model.columns(problem, setup.solutes), slopes(problem, setup.solutes)
        if missing := [n for n in self.weights if n not in slope_of]:
            raise ConfigError(f"--objective fit:{missing[0]}: not a column gelsurf fit differentiates in this model "
                              f"(it has {', '.join(slope_of)})")
        values_at, slopes_at = {n: [] for n in self.weights}, {n: [] for n in self.weights}

        def record(p):
            sens.update()
            if np.any(np.isclose(p.time, self.times, rtol=1e-12, atol=0)):
                for n in self.weights:
                    values_at[n].append(value_of[n](p))
                    slopes_at[n].append(slope_of[n](sens))

        control, recorded, breaks = model.plan(cfg, setup)
        integrate(problem, self.times[-1], control, stops=sorted({*recorded, *self.times, *breaks}),
                  restarts=breaks, on_step=record)
        self.curves = {n: np.array(v) for n, v in values_at.items()}
        predicted = np.concatenate([self.curves[n] * w for n, w in self.weights.items()])
        jacobian = np.concatenate([np.array(slopes_at[n]) * w for n, w in self.weights.items()])
        return predicted, jacobian


def _objective_columns(text):
    if not text or not text.startswith(OBJECTIVE) or not text[len(OBJECTIVE):]:
        raise ConfigError(f"--objective {text!r}: expected fit:COLUMN or fit:COLUMN,COLUMN (timeseries.csv's "
                          f"columns: {', '.join(COLUMNS)})")
    names = [n.strip() for n in text[len(OBJECTIVE):].split(",")]
    for name in names:
        if name not in COLUMNS and not name.endswith("_released_percent"):
            raise ConfigError(f"--objective fit:{name}: not a column gelsurf fit differentiates (one of "
                              f"{', '.join(COLUMNS)}, NAME_released_percent of a solute)")
    if len(set(names)) < len(names):
        raise ConfigError(f"--objective {text!r}: a column is named twice")
    return names


def _weights(texts, names, observed):
    weights = {n: 1 / max(float(np.sqrt(np.mean(observed[n] ** 2))), 1e-300) for n in names}
    for text in texts:
        key, sep, value = text.partition("=")
        try:
            weight = float(value)
        except ValueError:
            weight = float("nan")
        if not sep or key not in weights or not np.isfinite(weight) or weight <= 0:
            raise ConfigError(f"--weight {text!r}: expected COLUMN=W, W > 0, COLUMN one of {', '.join(names)}")
        weights[key] = weight
    return weights


def run(args):
    """``gelsurf fit``: the fit asked for by ``args``; writes DIR/fit.json and DIR/fit.png."""
    if args.scenario != "model":
        raise ConfigError(f"gelsurf fit {args.scenario}: the fit differentiates model files (gelsurf fit model "
                          f"--config FILE.toml); for a scenario's keys use gelsurf design")
    if args.config is None:
        raise ConfigError("gelsurf fit model needs --config FILE.toml (the model file)")
    if not args.vary or args.target is None:
        raise ConfigError("gelsurf fit needs --vary KEY=LOW:HIGH (one or more), --objective fit:COLUMN and "
                          "--target FILE.csv")
    if not 0 < args.confidence < 1:
        raise ConfigError(f"--confidence {args.confidence!r}: must be in (0, 1), e.g. 0.95")
    schema = model.SCHEMA
    variables = [parse_vary(text, schema) for text in args.vary]
    keys = [v.key for v in variables]
    if len(set(keys)) < len(keys):
        raise ConfigError("--vary: a key is given twice")
    wanted = _objective_columns(args.objective)
    times, observed = read_target(args.target, wanted)
    weights = _weights(args.weight, wanted, observed)
    raw = load_raw(schema, args.config, args.set)
    cfg = schema.parse(raw)
    names = [sensitivity_name(k, cfg) for k in keys]
    _fixed_baths(cfg, names)
    starts = dict(parse_start(text) for text in args.start)
    if stray := sorted(set(starts) - set(keys)):
        raise ConfigError(f"--start {stray[0]}: not a key of --vary")
    start = []
    for v in variables:
        value = starts.get(v.key, _given(raw, v.key))
        if value is None or not v.low <= value <= v.high or value == 0:
            raise ConfigError(f"--vary {v.key}: its start {value!r} (the model file's, or --start) must be a "
                              f"nonzero number within [{v.low:g}, {v.high:g}]")
        start.append(value)
    model_run = ModelRun(args.config, args.set, keys, names, times, weights)
    stacked = np.concatenate([observed[n] * w for n, w in weights.items()])
    fit = least_squares(model_run, keys, start, stacked, lower=[v.low for v in variables],
                        upper=[v.high for v in variables], confidence=args.confidence)
    model_run(fit.values)  # the curves at the fitted values
    out = Path(args.out or "model-fit")
    out.mkdir(parents=True, exist_ok=True)
    result = {"config": str(Path(args.config).resolve()), "set": args.set, "vary": args.vary,
              "objective": args.objective, "target": str(Path(args.target).resolve()),
              "sensitivity_names": dict(zip(keys, names)), "start": dict(zip(keys, start)), **fit.as_dict(),
              "times_s": times.tolist(),
              "columns": {n: {"weight": w, "observed": observed[n].tolist(), "fitted": model_run.curves[n].tolist()}
                          for n, w in weights.items()}}
    scale = weights if len(wanted) > 1 else {wanted[0]: 1.0}  # several columns: drawn weighted, as fitted
    plot(fit, times, {n: observed[n] * w for n, w in scale.items()},
         {n: model_run.curves[n] * w for n, w in scale.items()}, out / "fit.png", xlabel="t [s]",
         ylabel="column x its weight" if len(wanted) > 1 else wanted[0])
    write_json(out / "fit.json", result)
    for key, value, (low, high) in zip(keys, fit.values, fit.intervals):
        print(f"{key} = {value:.6g}  ({100 * fit.confidence:g} %: {low:.6g} ... {high:.6g})")
    if fit.warning:
        print(f"gelsurf fit: warning: {fit.warning}")
    print(f"gelsurf fit: {fit.evaluations} runs, residual norm {fit.residual_norm:.3g}; results in {out}")
    return 0


def _given(raw, key):
    """The number at the dotted ``key`` of a raw model file (None if it is not a number there)."""
    value = raw
    for part in key.split("."):
        if isinstance(value, list) and part.isdigit() and 1 <= int(part) <= len(value):
            value = value[int(part) - 1]
        elif isinstance(value, dict) and part in value:
            value = value[part]
        else:
            return None
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None
