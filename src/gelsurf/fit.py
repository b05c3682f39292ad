"""Calibration: least squares with an exact Jacobian, and what the data determine
(docs/theory.md#calibration).

:func:`least_squares` fits a model's parameters to observed values with the Jacobian that the
model gives with its values (:class:`gelsurf.sensitivity.Sensitivities`).  At the optimum, the
Jacobian's singular values say which combinations of the parameters the data determine: the
covariance ``s^2 (J^T J)^-1`` (``s^2`` from the residual) gives standard errors and
confidence intervals, and a combination whose singular value is below ``rank_tolerance`` times
the largest (or that the data cannot see at all, with fewer values than parameters) is named as
undetermined, the parameters in it without a finite standard error.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.optimize
import scipy.stats

from .errors import ConfigError, ConvergenceError

# A combination of parameters (relative changes) is undetermined below this share of the
# largest singular value of the scaled Jacobian.
RANK_TOLERANCE = 1e-6
# A parameter takes part in an undetermined combination where its weight in it exceeds this.
PART = 0.05
# The fit stops once its last step moved every parameter by less than this share of the
# parameter's standard error there: no further step changes the estimate by what the data can
# tell, and on a misfit whose floor is the runs' own round-off (a weakly determined combination)
# the optimiser would otherwise crawl along that floor for tens of runs.
PRECISION = 1e-3
# A combination whose standard deviation (in changes relative to the start values) exceeds this
# is undetermined too: the data leave it open by more than the parameters' own size, and a
# linearised interval would be a false precision.
SPREAD = 1.0


@dataclass
class Fit:
    """The result of :func:`least_squares`: the ``values`` of ``names``, their ``covariance``,
    ``standard_errors`` and ``intervals`` (at ``confidence``; inf where undetermined), the
    scaled Jacobian's ``singular_values`` (relative to the largest), the ``undetermined``
    combinations ({name: weight} of relative changes, unit length) and a ``warning`` naming them
    (None without), the residual's norm, the model evaluations and the optimiser's message."""

    names: tuple
    values: np.ndarray
    covariance: np.ndarray
    standard_errors: np.ndarray
    intervals: np.ndarray
    confidence: float
    singular_values: np.ndarray
    undetermined: list = field(default_factory=list)
    warning: str | None = None
    residual_norm: float = 0.0
    evaluations: int = 0
    message: str = ""

    def as_dict(self):
        """Plain data for a JSON file."""
        return {"parameters": {n: {"value": float(v), "standard_error": float(e), "interval": [float(a), float(b)]}
                               for n, v, e, (a, b) in zip(self.names, self.values, self.standard_errors,
                                                          self.intervals)},
                "confidence": self.confidence, "covariance": self.covariance.tolist(),
                "singular_values_relative": self.singular_values.tolist(), "undetermined": self.undetermined,
                "warning": self.warning, "residual_norm": self.residual_norm, "evaluations": self.evaluations,
                "message": self.message}


def least_squares(model, names, start, observed, *, lower=None, upper=None, confidence=0.95,
                  rank_tolerance=RANK_TOLERANCE, tolerance=1e-10, max_evaluations=100):
    """Fit ``names`` (values ``start``, all nonzero) so that ``model(values) -> (predicted,
    jacobian)`` matches ``observed`` (m values; the Jacobian m x k) in least squares.

    The parameters are varied relative to ``start`` (each as ``value / start``), between
    ``lower`` and ``upper`` (arrays of values, or None).  A trial point whose run does not
    converge (ConvergenceError) counts as an infinite misfit, which makes the optimiser shorten
    its step; at the start it is raised.  Returns a :class:`Fit`."""
    names, start = tuple(names), np.asarray(start, dtype=float)
    observed = np.asarray(observed, dtype=float)
    if len(names) != start.size or not np.all(start != 0) or not np.all(np.isfinite(start)):
        raise ConfigError(f"fit: give one finite, nonzero start value per parameter ({len(names)} names, "
                          f"start {start.tolist()})")
    cache, calls = {}, 0
    # the residuals in units of the largest observed value: the optimiser's tolerances are
    # relative, and the covariance does not change (it scales with them as J^T J does)
    unit = float(np.abs(observed).max()) or 1.0

    def evaluate(x):
        nonlocal calls
        key = tuple(x)
        if key not in cache:
            cache.clear()
            calls += 1
            try:
                predicted, jacobian = model(x * start)
            except ConvergenceError:  # a trial point the run cannot reach: the optimiser shortens its step
                if calls == 1:
                    raise
                cache[key] = (np.full(observed.size, np.inf), np.zeros((observed.size, len(names))))
                return cache[key]
            cache[key] = ((np.asarray(predicted, dtype=float) - observed) / unit,
                          np.asarray(jacobian, dtype=float).reshape(observed.size, len(names)) * start / unit)
        return cache[key]

    previous = [np.ones(start.size)]

    def settled(intermediate_result):  # the name by which scipy passes its OptimizeResult
        """StopIteration once the last step moved every relative parameter by less than PRECISION
        times its standard error at the new point."""
        x = intermediate_result.x
        step, previous[0] = np.abs(x - previous[0]), x.copy()
        residual, jacobian = evaluate(x)
        _, _, _, dof, _, scaled = _relative_covariance(residual, jacobian, rank_tolerance)
        if dof > 0 and np.all(step <= PRECISION * np.sqrt(np.clip(np.diag(scaled), 0, None))):
            raise StopIteration

    bounds = (-np.inf if lower is None else np.asarray(lower) / start,
              np.inf if upper is None else np.asarray(upper) / start)
    bounds = tuple(np.broadcast_to(b, start.shape) for b in bounds)
    low, high = np.minimum(*bounds), np.maximum(*bounds)  # a negative start flips its bounds
    result = scipy.optimize.least_squares(lambda x: evaluate(x)[0], np.ones(start.size),
                                          jac=lambda x: evaluate(x)[1], bounds=(low, high),
                                          xtol=tolerance, ftol=tolerance, gtol=tolerance,
                                          max_nfev=max_evaluations, callback=settled)
    residual, jacobian = evaluate(result.x)
    message = (f"the last step moved every parameter by less than {PRECISION:g} of its standard error"
               if result.status == -2 else result.message)
    return _statistics(names, result.x * start, start, residual * unit, jacobian * unit, confidence,
                       rank_tolerance, calls, message)


def _relative_covariance(residual, jacobian, rank_tolerance):
    """(the singular values of ``jacobian`` (m x k; as many as parameters), its right singular
    vectors, which of them the data see (above ``rank_tolerance`` times the largest), the residual's
    degrees of freedom, its variance ``s^2``, the covariance ``s^2 (J^T J)^+`` over the seen ones)."""
    m, k = jacobian.shape
    _, sigma, vt = np.linalg.svd(jacobian, full_matrices=True)
    sigma = np.concatenate([sigma, np.zeros(k - sigma.size)])  # fewer values than parameters
    largest = sigma.max() if sigma.size and sigma.max() > 0 else 1.0
    kept = sigma > rank_tolerance * largest
    dof = m - int(kept.sum())
    s2 = float(residual @ residual) / dof if dof > 0 else np.nan
    inverse = np.where(kept, 1.0 / np.where(kept, sigma, 1.0) ** 2, 0.0)
    return sigma, vt, kept, dof, s2, (vt.T * inverse) @ vt * s2


def _statistics(names, values, start, residual, jacobian, confidence, rank_tolerance, evaluations, message):
    """The :class:`Fit` at the optimum: covariance from the scaled Jacobian's SVD."""
    m, k = jacobian.shape
    sigma, vt, kept, dof, s2, scaled = _relative_covariance(residual, jacobian, rank_tolerance)  # relative parameters
    largest = sigma.max() if sigma.size and sigma.max() > 0 else 1.0
    covariance = scaled * np.outer(start, start)
    errors = np.sqrt(np.clip(np.diag(covariance), 0, None))
    # a combination the data see, but so faintly that its standard deviation exceeds SPREAD
    spread = np.sqrt(s2) / np.where(kept, sigma, np.inf) if dof > 0 else np.zeros(k)
    free = ~kept | (spread > SPREAD)
    undetermined = []
    for v in vt[free]:  # unit rows
        v = v if v[np.argmax(np.abs(v))] > 0 else -v
        undetermined.append({n: float(w) for n, w in zip(names, v) if abs(w) > PART})
        for j, w in enumerate(v):
            if abs(w) > PART:
                errors[j] = np.inf
    if dof <= 0:
        errors[:] = np.inf
    half = scipy.stats.t.ppf(0.5 + confidence / 2, max(dof, 1)) * errors
    intervals = np.column_stack([values - half, values + half])
    warning = None
    if undetermined:
        listed = "; ".join(" ".join(f"{w:+.3g} d{n}/{n}" for n, w in c.items()) for c in undetermined)
        warning = (f"the data do not determine {len(undetermined)} combination(s) of the parameters (relative "
                   f"changes that the fit does not see, or not to {100 * SPREAD:g} %): {listed}")
    elif dof <= 0:
        warning = f"{m} values for {k} parameters: no residual is left to estimate the errors from"
    return Fit(names, values, covariance, errors, intervals, confidence, sigma / largest, undetermined, warning,
               float(np.linalg.norm(residual)), evaluations, str(message))


def plot(fit, x, observed, predicted, path, *, xlabel="t", ylabel="value"):
    """The fit (``predicted`` and ``observed`` against ``x``; or several curves, each a dict
    {label: values} at ``x``), its residuals, and the confidence ellipse of each pair of
    parameters (the covariance's, at the fit's confidence; none for a pair without finite
    errors) in the figure file ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pairs = [(i, j) for i in range(len(fit.names)) for j in range(i + 1, len(fit.names))]
    fig, axes = plt.subplots(1, 2 + len(pairs), figsize=(4.2 * (2 + len(pairs)), 3.6), squeeze=False)
    axes = axes[0]
    observed, predicted = ((c if isinstance(c, dict) else {"": c}) for c in (observed, predicted))
    axes[1].axhline(0, color="0.6", lw=0.8)
    for k, (label, values) in enumerate(observed.items()):
        axes[0].plot(x, values, "o", color=f"C{k}", label=f"observed {label}".strip())
        axes[0].plot(x, predicted[label], "-", color=f"C{k}", label=f"fitted {label}".strip())
        axes[1].plot(x, np.asarray(predicted[label]) - np.asarray(values), "o-", color=f"C{k}")
    axes[0].set(xlabel=xlabel, ylabel=ylabel, title="fit")
    axes[0].legend()
    axes[1].set(xlabel=xlabel, ylabel="fitted - observed", title=f"residuals (norm {fit.residual_norm:.3g})")
    radius = np.sqrt(scipy.stats.chi2.ppf(fit.confidence, 2))
    for ax, (i, j) in zip(axes[2:], pairs):
        ax.plot(fit.values[i], fit.values[j], "k+")
        block = fit.covariance[np.ix_([i, j], [i, j])]
        if np.all(np.isfinite(fit.standard_errors[[i, j]])):
            w, v = np.linalg.eigh(block)
            angle = np.linspace(0, 2 * np.pi, 200)
            ring = (v * np.sqrt(np.clip(w, 0, None)) * radius) @ np.vstack([np.cos(angle), np.sin(angle)])
            ax.plot(fit.values[i] + ring[0], fit.values[j] + ring[1])
            title = f"{100 * fit.confidence:g} % confidence"
        else:
            title = "not determined"
        ax.set(xlabel=fit.names[i], ylabel=fit.names[j], title=title)
        ax.ticklabel_format(style="sci", scilimits=(-3, 4))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
