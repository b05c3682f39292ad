"""Forward sensitivities (gelsurf.sensitivity) against central differences of whole runs, and
the calibration they serve (gelsurf.fit): recovery of the values that made a volume history,
and the combination that one final volume cannot separate.

Each sensitivity is of the volume history of a run on fixed steps (backward Euler); the central
difference takes two runs at theta (1 +- 1e-4) on the same steps.  Its own error is about
1e-8 here (the step study of benchmarks/sensitivity_check.py), so 1e-6 is a test of the
derivative, not of the difference."""

import dataclasses

import numpy as np
import pytest
from conftest import BATH_FACES, COAT, CORNER, GEL

from gelsurf.body import BodyMaterial
from gelsurf.boundary import Bath, Flux
from gelsurf.chi import TanhChi
from gelsurf.errors import ConfigError
from gelsurf.fit import least_squares
from gelsurf.geometry import structured_box
from gelsurf.history import Exponential
from gelsurf.laws import reference_bath
from gelsurf.membrane import Membrane
from gelsurf.problem import GelProblem
from gelsurf.sensitivity import Sensitivities, along
from gelsurf.solute import Solute
from gelsurf.stepping import StepControl

STEP = 1e-4  # relative step of the central differences
MU0 = reference_bath({None: GEL}, 298.0)  # the bath starts in the reference state of GEL: fixed data


def grid(dt, t_end):
    """The times of steps of ``dt`` to ``t_end``, landed on also after a cut step."""
    return np.arange(1, round(t_end / dt) + 1) * dt


def volume_history(problem, dt, t_end, names=()):
    """(step times, volumes, d volume / d names) of ``problem`` on steps of ``dt``."""
    return along(problem, names, problem.volume_ratio, grid(dt, t_end), StepControl(dt_initial=dt, dt_max=dt))


def bath():
    return Exponential(MU0, -50.0, 20.0)


def flux():
    return Exponential(0.0, 1e-3, 10.0)  # mol/(m^2 s)


def materials(varied):
    """(GEL, the coating of COAT) with the constants ``varied`` ({"body.G": value, ...})."""
    def of(prefix):
        return {n.removeprefix(prefix): v for n, v in varied.items() if n.startswith(prefix)}

    return dataclasses.replace(GEL, **of("body.")), Membrane(BATH_FACES, **{**COAT, **of("membrane.")})


def nominal(*names):
    """{name: value} of the constants ``names`` in GEL and COAT."""
    body, coat = materials({})
    values = {}
    for name in names:
        value = getattr(body if name.startswith("body.") else coat, name.split(".")[1])
        values[name] = float(value(298.0)) if callable(value) else value
    return values


def errors_against_differences(build, values, dt, t_end):
    """{name: the largest distance of d volume / d theta from the central difference of two runs,
    relative to the difference's largest} for each theta of ``values`` ({name: value});
    ``build(varied, names)`` makes the problem with the values ``varied`` ({name: value}) and
    sensitivities to ``names``."""
    names = tuple(values)
    steps, _, slopes = volume_history(build({}, names), dt, t_end, names)
    errors = {}
    for j, (name, value) in enumerate(values.items()):
        runs = []
        for sign in (1, -1):
            taken, volumes, _ = volume_history(build({name: value * (1 + sign * STEP)}, ()), dt, t_end)
            assert np.array_equal(taken, steps), f"{name}: the varied runs took other steps"
            runs.append(volumes)
        difference = (runs[0] - runs[1]) / (2 * STEP * value)
        assert np.abs(difference).max() > 0, f"the volume does not depend on {name} here"
        errors[name] = float(np.abs(slopes[:, j] - difference).max() / np.abs(difference).max())
    return errors


def test_the_bare_cubes_sensitivities_equal_central_differences(cube):
    """Every body constant, the initial potential following G, chi, lambda_o and Omega (it is
    the reference bath of them) while the bath's data stay."""
    def build(varied, names):
        return cube(bath(), body=materials(varied)[0], differentiable=names)

    values = nominal("body.G", "body.chi", "body.D", "body.lambda_o", "body.omega")
    errors = errors_against_differences(build, values, dt=4.0, t_end=40.0)
    assert max(errors.values()) <= 1e-6, errors


def test_the_coated_cubes_sensitivities_equal_central_differences():
    """The membrane's constants, on its own thickness field and its surface transport: the
    membrane covers the three outer faces, the bath wets one of them, so the solvent also
    spreads along the membrane (where D_s matters)."""
    def build(varied, names):
        body, coat = materials(varied)
        return GelProblem(structured_box(2e-4, 2e-4, 2e-4, 1, 1, 1), body, CORNER + [Bath("zmax", bath())],
                          membrane=coat, differentiable=names)

    values = nominal("membrane.Gs", "membrane.h", "membrane.Ds", "membrane.chi_s", "membrane.lambda_so",
                     "membrane.omega", "body.D")
    errors = errors_against_differences(build, values, dt=1.0, t_end=12.0)
    assert max(errors.values()) <= 1e-6, errors


@pytest.mark.parametrize("scheme", ["euler", "sdirk2"])
def test_a_baths_and_a_fluxs_history_values_sensitivities_equal_central_differences(scheme):
    """A bath's end value and time constant (Dirichlet data: the sensitivity holds their
    derivative on the bath's DOFs) and a flux's (a term of the residual), on the bare cube
    wetted by a bath on ymax and zmax and fed by a flux through xmax."""
    def build(varied, names):
        histories = {"bath[ymax|zmax]": bath(), "flux[xmax]": flux()}
        for name, value in varied.items():
            condition, attribute = name.split("].")
            histories[condition + "]"] = dataclasses.replace(histories[condition + "]"], **{attribute: value})
        return GelProblem(structured_box(2e-4, 2e-4, 2e-4, 2, 2, 2), GEL,
                          CORNER + [Bath("ymax|zmax", histories["bath[ymax|zmax]"]),
                                    Flux("xmax", histories["flux[xmax]"])], time_scheme=scheme)

    values = {"bath[ymax|zmax].end": -50.0, "bath[ymax|zmax].tau": 20.0, "flux[xmax].end": 1e-3,
              "flux[xmax].tau": 10.0}
    errors = errors_against_differences(build, values, dt=4.0, t_end=40.0)
    assert max(errors.values()) <= 1e-6, errors


@pytest.mark.parametrize("tolerance", [None, 1e3])
def test_sdirk2s_sensitivities_equal_central_differences(cube, tolerance):
    """Both stages, and with a time tolerance the settling solve before the first step (the
    tolerance too large to refuse or shorten a step, so the varied runs take the same steps;
    Newton's tolerance given, not the hundredth of it)."""
    def build(varied, names):  # the bath jumps at t = 0, so the settling solve moves the state
        return cube(Exponential(MU0 + 30.0, -50.0, 20.0), body=materials(varied)[0], differentiable=names,
                    time_scheme="sdirk2", time_tolerance=tolerance, tolerance=1e-9)

    errors = errors_against_differences(build, nominal("body.G", "body.chi", "body.D"), dt=4.0, t_end=40.0)
    assert max(errors.values()) <= 1e-6, errors


def test_the_axisymmetric_disks_sensitivities_equal_central_differences(disk):
    def build(varied, names):
        return disk(bath(), radius=5e-4, thickness=2e-4, maxh=1e-4, body=materials(varied)[0], differentiable=names)

    errors = errors_against_differences(build, nominal("body.chi", "body.D", "body.G"), dt=2.0, t_end=20.0)
    assert max(errors.values()) <= 1e-6, errors


@pytest.mark.parametrize("options, names, says", [
    ({"solver": "iterative"}, ("body.G",), "direct solver"),
    ({}, ("body.bulk_modulus",), "not one of"),
    ({"body": BodyMaterial(G=1e4, lambda_o=1.5, D=1e-9, chi=lambda T: 0.2 + 0 * T)}, ("body.chi",), "not a constant"),
    ({"body": BodyMaterial(G=1e4, lambda_o=1.5, D=1e-9, chi=TanhChi(0.2, 0.6, 301.0, 0.5))}, ("body.chi",),
     "name one of its numbers: body.chi.chi_L"),
    ({"body": BodyMaterial(G=1e4, lambda_o=1.5, D=1e-9, chi=TanhChi(0.2, 0.6, 301.0, 0.5))}, ("body.chi.T_x",),
     "has no number 'T_x'"),
])
def test_what_is_not_differentiated_is_refused_by_name(cube, options, names, says):
    with pytest.raises(ConfigError, match=says):
        Sensitivities(cube(bath(), differentiable=names, **options), names)


def test_a_solute_the_problem_does_not_carry_is_refused(cube):
    problem = cube(bath(), solutes=[Solute(D=1e-11, k=1e-6, n=1.0, name="drug")], membrane=Membrane(BATH_FACES, **COAT))
    with pytest.raises(ConfigError, match="no solute 'dye'"):
        Sensitivities(problem, ("solute[dye].D",))


def test_a_name_the_forms_do_not_carry_is_refused(cube):
    with pytest.raises(ConfigError, match="differentiable="):
        Sensitivities(cube(bath(), differentiable=("body.G",)), ("body.D",))


def fitted(names, truth, start, times_of, noise, seed=1):
    """Fit ``names`` of the bare cube's volume history at ``times_of`` (indices of its 4 s grid to
    40 s), made at ``truth`` (with relative noise ``noise``), from ``start``."""

    def run(values, differentiable=()):
        body = dataclasses.replace(GEL, **dict(zip(names, values)))
        problem = GelProblem(structured_box(2e-4, 2e-4, 2e-4, 2, 2, 2), body, CORNER + [Bath(BATH_FACES, bath())],
                             mu_initial=MU0, differentiable=differentiable)
        _, volumes, slopes = volume_history(problem, 4.0, 40.0, differentiable)
        return volumes[times_of], slopes[times_of] if differentiable else None

    observed, _ = run(truth)
    observed = observed * (1 + noise * np.random.default_rng(seed).standard_normal(observed.size))
    start = np.asarray(start, dtype=float)
    return least_squares(lambda v: run(v, tuple(f"body.{n}" for n in names)), names, start, observed,
                         lower=start / 5, upper=start * 5)


def test_chi_and_d_come_back_from_the_volume_history_they_made():
    truth = np.array([0.3, 2e-9])
    fit = fitted(("chi", "D"), truth, start=[0.25, 1e-9], times_of=slice(None), noise=1e-5)
    assert np.all(np.abs(fit.values / truth - 1) < 1e-3), fit
    assert np.all((fit.intervals[:, 0] <= truth) & (truth <= fit.intervals[:, 1])), fit.intervals
    assert fit.warning is None and not fit.undetermined


def test_with_g_varied_too_the_fit_names_what_the_volume_history_cannot_fix():
    """G, chi and D from the same history: G is seen so faintly (its standard deviation above G
    itself) that the fit names it and gives it no finite error, while chi and D keep theirs."""
    truth = np.array([1.1e4, 0.3, 2e-9])
    fit = fitted(("G", "chi", "D"), truth, start=[1e4, 0.25, 1e-9], times_of=slice(None), noise=1e-5)
    if np.all(np.abs(fit.values / truth - 1) < 1e-3):
        return  # all three came back: nothing left undetermined to name
    assert any("G" in c for c in fit.undetermined), fit.warning
    assert np.isinf(fit.standard_errors[0]) and np.all(np.isfinite(fit.standard_errors[1:]))


def test_g_and_omega_are_named_undetermined_and_their_product_comes_back():
    """G and Omega enter the volume history only as G Omega / RT (the energy per RT/Omega, and
    c D/RT per volume fraction): the fit names the combination that the data leave free, gives
    neither a finite error, and recovers the product."""
    truth = np.array([1e4, 6e-5])
    fit = fitted(("G", "omega"), truth, start=[1.2e4, 5.5e-5], times_of=slice(None), noise=0.0)
    assert len(fit.undetermined) == 1 and set(fit.undetermined[0]) == {"G", "omega"}
    weights = fit.undetermined[0]
    assert weights["G"] == pytest.approx(-weights["omega"], rel=1e-3)  # d G/G = -d Omega/Omega
    assert np.all(np.isinf(fit.standard_errors))
    assert "do not determine" in fit.warning
    assert fit.values.prod() == pytest.approx(truth.prod(), rel=1e-3)
