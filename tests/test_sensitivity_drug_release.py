"""Sensitivities of the drug's released percent (gelsurf.sensitivity with a solute) against
central differences of whole runs: drug-release's coated disk (coarse, axisymmetric) in both
modes, on fixed 600 s steps, switched off at 2 h and on at 4 h, to 5 h.

The drug's own constants (D, the permeability k, the exponent n) enter its matrix; the gel's
reach it through the coating's swelling J_s delta in the permeability.  The step of the
differences: for the drug's constants 1e-4 (their error then about 1e-8).  The gel's move the
release little: a relative change of 1e-4 in the body's D moves it by 8e-10 points, against a
round-off of about 4e-14 points in the released percent, so that no single central difference
comes within 1e-6 of the derivative.  For the body's D it errs by 2.4e-6 at a step of 1e-3
(round-off) and by 1.6e-3, 3.9e-4, 9.7e-5, 2.5e-5 at 4e-2, 2e-2, 1e-2, 5e-3 (truncation, as the
step squared).  Extrapolated from the steps 4e-2 and 2e-2, (4 d(h/2) - d(h))/3, whose truncation
falls as the step^4, it errs by 3e-7 (membrane h: 2e-7): the gel's are tested so, to 1e-6."""

import numpy as np
import pytest

from gelsurf.config import load_raw
from gelsurf.scenarios import drug_release
from gelsurf.sensitivity import Sensitivities
from gelsurf.stepping import StepControl, integrate

H = 3600.0
SETTINGS = [("onoff.off_at", 2 * H), ("onoff.on_at", 4 * H), ("drug.k", 2e-6)]  # k given: it does not follow D
TIMES = [1 * H, 2.5 * H, 4.5 * H, 5 * H]
# the sensitivity's name: (the scenario's key, its value)
DRUG = {"solute[drug].D": ("drug.D", 2e-12), "solute[drug].k": ("drug.k", 2e-6), "solute[drug].n": ("drug.n", 10.0)}
GEL = {"membrane.h": ("membrane.h", 1e-6), "body.D": ("body.D", 1e-9)}


def release(mode, varied=(), names=()):
    """(the step times, the released percent at TIMES, its derivatives by ``names``) of ``mode``
    with the keys ``varied`` ((key, value) pairs) set."""
    cfg = drug_release.SCHEMA.parse(load_raw(drug_release.SCHEMA, None, [*SETTINGS, *varied]))
    mesh, symmetry = drug_release.mesh_and_symmetry(cfg, "coarse")
    history = drug_release.histories(cfg)[mode]
    problem = drug_release.build_problem(cfg, mesh, symmetry, history,
                                         differentiable=[n for n in names if not n.startswith("solute")])
    sens = Sensitivities(problem, names) if names else None
    volume, steps, released, slopes = problem.integrate(1.0), [], [], []

    def record(p):
        if sens:
            sens.update()
        steps.append(p.time)
        if np.any(np.isclose(p.time, TIMES)):
            released.append(100 * (1 - p.solutes[0].amount() / volume))
            if sens:
                slopes.append(-100 * sens.solute_amount("drug") / volume)

    stops = sorted({*TIMES, *getattr(history, "breakpoints", tuple)()})
    integrate(problem, TIMES[-1], StepControl(dt_initial=600.0, dt_max=600.0, growth=1.0), stops=stops,
              on_step=record)
    return np.array(steps), np.array(released), np.array(slopes)


def errors(mode, constants, step, extrapolated=False):
    """{name: the largest distance of d released / d theta from the central difference of two
    runs at theta (1 +- step), relative to the difference's largest}; ``extrapolated``: from the
    differences at ``step`` and ``step / 2``, (4 d(step/2) - d(step)) / 3."""
    names = tuple(constants)
    steps, _, slopes = release(mode, names=names)
    found = {}
    for j, (name, (key, value)) in enumerate(constants.items()):
        differences = []
        for h in (step, step / 2) if extrapolated else (step,):
            runs = []
            for sign in (1, -1):
                taken, released, _ = release(mode, [(key, value * (1 + sign * h))])
                assert np.array_equal(taken, steps), f"{name}: the varied runs took other steps"
                runs.append(released)
            differences.append((runs[0] - runs[1]) / (2 * h * value))
        difference = (4 * differences[1] - differences[0]) / 3 if extrapolated else differences[0]
        assert np.abs(difference).max() > 0
        found[name] = float(np.abs(slopes[:, j] - difference).max() / np.abs(difference).max())
    return found


@pytest.mark.parametrize("mode", ["continuous", "onoff"])
def test_the_released_percents_sensitivities_to_the_drugs_constants_equal_central_differences(mode):
    """In the continuous mode the coating stays at J_s delta = 1, where n has no effect."""
    constants = DRUG if mode == "onoff" else {n: v for n, v in DRUG.items() if not n.endswith(".n")}
    found = errors(mode, constants, step=1e-4)
    assert max(found.values()) <= 1e-6, found


def test_the_released_percents_sensitivities_to_the_gels_constants_equal_central_differences():
    """On-off: the switches move the coating, whose swelling sets the permeability."""
    found = errors("onoff", GEL, step=4e-2, extrapolated=True)
    assert max(found.values()) <= 1e-6, found


COATING_LAW = {"law": "tanh", "chi_L": 0.2, "chi_H": 0.6, "T_t": 301.0, "delta_T": 0.5}  # drug-release's chi_s(T)


def test_the_released_percents_sensitivities_to_the_coatings_chi_law_equal_central_differences():
    """On-off: the numbers of the coating's chi_s(T) law (eq:chib), read by the forms through
    chi_s at each solve's temperature (dR/dchi_s times dchi_s/dNUMBER there); the transition
    temperature T_t and width delta_T move the release by the closing coating.  T_t's step is
    1e-4 of delta_T, its natural scale (1e-4 of T_t itself errs by (0.03 K / 0.5 K)^2)."""
    numbers = ("T_t", "delta_T", "chi_H")
    names = tuple(f"membrane.chi_s.{n}" for n in numbers)
    steps, _, slopes = release("onoff", [("membrane.chi_s", COATING_LAW)], names=names)
    found = {}
    for j, (name, number) in enumerate(zip(names, numbers)):
        step = 1e-4 * COATING_LAW["delta_T" if number == "T_t" else number]
        runs = []
        for sign in (1, -1):
            law = dict(COATING_LAW, **{number: COATING_LAW[number] + sign * step})
            taken, released, _ = release("onoff", [("membrane.chi_s", law)])
            assert np.array_equal(taken, steps), f"{name}: the varied runs took other steps"
            runs.append(released)
        difference = (runs[0] - runs[1]) / (2 * step)
        assert np.abs(difference).max() > 0
        found[name] = float(np.abs(slopes[:, j] - difference).max() / np.abs(difference).max())
    assert max(found.values()) <= 1e-6, found
