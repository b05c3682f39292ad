"""Forward sensitivities with directional friction (gelsurf.sensitivity, docs/theory.md#sensitivities):
the stick/slide states held, against central differences of whole runs.

A beam swells on a substrate as its bath is raised over 1000 s (backward Euler, 40 fixed steps).
Its posterior contact edge sticks under a finite friction; its anterior one sticks in the first
step and then slides forward against a line load and a viscous force that is comparable with it
(the velocity's history term of the tangent-linear equation matters: without it the slide's
derivative is 15-27 % off).  The differences are of runs that take the same steps in the same
stick/slide states, which is asserted: the derivative holds those states fixed."""

import dataclasses

import numpy as np
import pytest

from gelsurf import geometry
from gelsurf.body import BodyMaterial
from gelsurf.boundary import Bath, DirectionalFriction, EdgeSupport, Symmetry
from gelsurf.equilibrium import bath_potential
from gelsurf.friction import FORWARD, STICK
from gelsurf.history import PiecewiseLinear
from gelsurf.problem import GelProblem
from gelsurf.sensitivity import Sensitivities
from gelsurf.stepping import StepControl, integrate

L, B, H = 4e-3, 0.5e-3, 1e-3
GEL = BodyMaterial(G=1e4, lambda_o=1.5, D=1e-9, omega=6e-5, chi=0.2)
FORCE = 2e-3 * GEL.G * H  # N/m
NAMES = ("body.chi", "body.D", "body.G")
STEP = 1e-4  # relative step of the central differences


@pytest.fixture(scope="module")
def mesh():
    return geometry.beam(L, B, H, maxh=5e-4)


def _run(mesh, body):
    """(step times with both edges' states, anterior face's int u_x and the volume per step, their
    derivatives by NAMES) of the swelling beam with ``body``.  Every run carries the sensitivities,
    so that all take the same Newton iterations (the sensitivities' factorisation is their first
    chord) and so the same steps."""
    mu0 = bath_potential(GEL.lambda_o, G=GEL.G, chi=0.2, omega=GEL.omega, T=298.0)
    bath = Bath("anterior|posterior|side_back|top|bottom", PiecewiseLinear((0.0, 1e3), (mu0, 0.5 * mu0)))
    frictions = [DirectionalFriction("contact_posterior", FORCE, FORCE, viscosity=1e4),
                 DirectionalFriction("contact_anterior", 0.5 * FORCE, np.inf, viscosity=1e4)]
    supports = [Symmetry("side_front", "y")] + [EdgeSupport(f.edge, "z") for f in frictions]
    problem = GelProblem(mesh, body, supports + frictions + [bath], differentiable=NAMES)
    sens = Sensitivities(problem, NAMES)

    def slide(gf):
        return problem.displacement(gf)[0]

    steps, values, slopes = [], [], []

    def record(p):
        sens.update()
        steps.append((round(p.time, 9), *p.contacts.states))
        values.append([p.integrate(slide(p.state), boundary="anterior"), p.integrate(p.volume_ratio(p.state))])
        slopes.append([sens.of(slide, boundary="anterior"), sens.of(p.volume_ratio)])

    integrate(problem, 1e3, StepControl(dt_initial=25.0, dt_max=25.0), on_step=record)
    return steps, np.array(values), np.array(slopes)


@pytest.mark.slow  # seven runs with sensitivities
def test_friction_sensitivities_equal_central_differences(mesh):
    steps, _, slopes = _run(mesh, GEL)
    assert len(steps) == 40
    assert steps[0][1:] == (STICK, STICK) and steps[-1][1:] == (STICK, FORWARD)  # the anterior edge switched
    for j, name in enumerate(NAMES):
        attribute = name.split(".")[1]
        value = float(GEL.chi(298.0)) if attribute == "chi" else getattr(GEL, attribute)
        runs = [_run(mesh, dataclasses.replace(GEL, **{attribute: value * (1 + sign * STEP)})) for sign in (1, -1)]
        for other, _, _ in runs:
            assert other == steps  # the same steps in the same stick/slide states
        difference = (runs[0][1] - runs[1][1]) / (2 * STEP * value)
        for q in range(2):  # the slide, the volume
            error = np.abs(slopes[:, q, j] - difference[:, q]).max() / np.abs(difference[:, q]).max()
            assert error <= 1e-6, (name, q, error)
