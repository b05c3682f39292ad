"""Admissibility: each check of GelProblem.admissible() (J > 0, c > 0, finite; on
the membrane delta > 0, J_s > 0, c_s > 0) is forced on a manufactured state, and the message
names the quantity, the time and the worst point; a run whose step cuts are exhausted fails
with that message.  Which bound a diverging Newton iterate crosses first depends on round-off
(it differs between CPUs and library builds), so the runs into an extreme bath assert
what is guaranteed: one of the bounds, the time, and a place inside the body."""

import json
import re

import ngsolve as ng
import numpy as np
import pytest

from gelsurf import geometry
from gelsurf.body import BodyMaterial
from gelsurf.boundary import Bath, Symmetry
from gelsurf.cli import main
from gelsurf.equilibrium import bath_potential, reference_stretch
from gelsurf.errors import ConvergenceError
from gelsurf.history import Constant
from gelsurf.membrane import Membrane
from gelsurf.output import ResultDir
from gelsurf.problem import GelProblem
from gelsurf.stepping import StepControl, integrate

L = 1e-3
MU0 = bath_potential(1.5, G=1e4, chi=0.2, omega=6e-5, T=298.0)
WHERE = r"at \(x, y, z\) = \(([-0-9.e]+), ([-0-9.e]+), ([-0-9.e]+)\) m \(reference\), (region|boundary) '(\w+)'"
NUMBER = r"-?[\d.]+(?:e[-+]\d+)?"
# every bound that admissible() names (problem.py), body first, then membrane
BOUND = "|".join([r"J = \S+ is not finite", rf"J = {NUMBER} <= 0",
                  rf"c <= 0 \(J = {NUMBER} <= 1/lambda_o\^3 = 0\.2963\)",
                  r"delta = \S+, J_s = \S+ not finite", rf"delta = {NUMBER} <= 0", rf"J_s = {NUMBER} <= 0",
                  rf"c_s <= 0 \(delta J_s = {NUMBER} <= 1/lambda_so\^3 = {NUMBER}\)"])
INADMISSIBLE = rf"inadmissible (membrane )?state in the step from t = 0 s: (?:{BOUND}) {WHERE}"


def cube(mu_e=MU0, Gs=1e4, h=1e-6):
    """The 1/8 cube (coarse) coated on its bath faces."""
    lambda_so = float(reference_stretch(MU0, G=Gs, chi=0.2, omega=6e-5, T=298.0))
    membrane = Membrane("xmax|ymax|zmax", Gs=Gs, lambda_so=lambda_so, h=h, Ds=1e-9, omega=6e-5, chi_s=0.2)
    bcs = [Symmetry("xmin", "x"), Symmetry("ymin", "y"), Symmetry("zmin", "z"), Bath("xmax|ymax|zmax", Constant(mu_e))]
    return GelProblem(geometry.box(L, L, L, maxh=L / 2), BodyMaterial(G=1e4, lambda_o=1.5, D=1e-9), bcs,
                      mu_initial=MU0, membrane=membrane)


@pytest.fixture(scope="module")
def problem():
    return cube()


def why(problem, displacement=None, **fields):
    """admissible()'s message for a manufactured state (the reference state otherwise)."""
    problem.state.vec[:] = 0
    problem.state.components[2].Set(1.0, ng.BND, definedon=problem.mesh.Boundaries("xmax|ymax|zmax"))
    if displacement is not None:
        problem.state.components[0].Set(ng.CF(displacement))
    if "delta" in fields:
        problem.state.components[2].Set(fields["delta"], ng.BND, definedon=problem.mesh.Boundaries("xmax|ymax|zmax"))
    ok, message = problem.admissible()
    assert not ok
    return message


def test_reference_state_is_admissible(problem):
    problem.state.vec.data = problem.previous.vec
    assert problem.admissible() == (True, "")


def test_inverted_body_names_J_and_the_worst_point(problem):
    # u_x = -x^2/L: J = 1 - 2x/L, worst (most negative) at the largest x
    message = why(problem, (-ng.x**2 / L, 0, 0))
    assert message.startswith("inadmissible state in the step from t = 0 s: J = -")
    x, y, z, kind, region = re.search(WHERE, message).groups()
    assert "<= 0" in message and kind == "region" and region == "default"
    assert float(x) > 0.9 * L  # the point really is where J is worst


def test_dry_body_names_c(problem):
    message = why(problem, (-0.8 * ng.x, 0, 0))  # J = 0.2 < 1/lambda_o^3
    assert re.search(r"c <= 0 \(J = 0\.2 <= 1/lambda_o\^3 = 0\.2963\) " + WHERE, message), message


def test_non_finite_state_is_named(problem):
    problem.state.vec.data = problem.previous.vec  # the reference state, with one NaN displacement
    problem.state.vec.FV().NumPy()[7] = np.nan
    ok, message = problem.admissible()
    assert not ok and re.search(r"J = nan is not finite " + WHERE, message), message


@pytest.mark.parametrize("delta, pattern", [(-0.5, r"delta = -0\.5 <= 0"),
                                            (0.2, r"c_s <= 0 \(delta J_s = 0\.2 <= 1/lambda_so\^3 = 0\.\d+\)")])
def test_membrane_thickness_and_concentration_are_named_with_the_face(problem, delta, pattern):
    message = why(problem, delta=delta)
    assert message.startswith("inadmissible membrane state in the step from t = 0 s: ")
    assert re.search(pattern + " " + WHERE, message), message
    x, y, z, kind, face = re.search(WHERE, message).groups()
    axis = "xyz".index(face[0])
    assert kind == "boundary" and face in ("xmax", "ymax", "zmax") and float((x, y, z)[axis]) == pytest.approx(L)


def test_collapsed_membrane_names_J_s(problem, monkeypatch):
    """(J_s = 0 without J <= 0 nearby cannot be made of a P2 displacement: the J_s that the
    check evaluates is set.)"""
    monkeypatch.setitem(problem.admissibility.fields, "J_s", ng.CF(0.0))
    message = why(problem)
    assert re.search(r"J_s = 0 <= 0 " + WHERE, message), message


def test_axisymmetric_message_gives_r_and_z():
    mesh = geometry.disk_section(1e-3, 5e-4, maxh=2.5e-4)
    p = GelProblem(mesh, BodyMaterial(G=1e4, lambda_o=1.5, D=1e-9), [Symmetry("axis", "r")], axisymmetric=True)
    p.state.components[0].Set(ng.CF((-0.9 * ng.x, 0)))  # hoop and radial stretch 0.1
    ok, message = p.admissible()
    assert not ok and re.search(r"c <= 0 .* at \(r, z\) = \(", message), message


def assert_names_a_bound_and_a_place_in_the_body(reason):
    """``reason`` names one of admissible()'s bounds, t = 0 and a point of the body: inside
    the cube for the body, on a coated face (xmax, ymax, zmax) for the membrane."""
    found = re.search(INADMISSIBLE, reason)
    assert found, reason
    membrane, x, y, z, kind, place = found.groups()
    xyz = [float(v) for v in (x, y, z)]
    assert all(-1e-3 * L <= v <= 1.001 * L for v in xyz), reason  # printed to 4 digits
    if membrane:
        assert kind == "boundary" and place in ("xmax", "ymax", "zmax"), reason
        assert xyz["xyz".index(place[0])] == pytest.approx(L, rel=1e-3), reason
    else:
        assert kind == "region" and place == "default", reason


# (mu_e = -300 J/mol in 1 s, Gs = 1e3 Pa, was here: on one CPU Newton stopped after 25 iterations
# before it left the admissible states; which of the two comes first is round-off's choice there)
@pytest.mark.parametrize("mu_e, dt, Gs, h", [(-3000.0, 100.0, 1e5, 1e-6), (-30000.0, 1.0, 1e3, 1e-6),
                                             (-3000.0, 1.0, 1e5, 1e-4)])
def test_too_large_step_into_an_extreme_bath_fails_naming_time_quantity_and_place(tmp_path, mu_e, dt, Gs, h):
    """One step of dt into a bath of mu_e, no cuts allowed: Newton ends in an inadmissible
    state, and the failed summary's reason says which, when and where."""
    problem = cube(mu_e, Gs, h)
    with pytest.raises(ConvergenceError):
        with ResultDir(tmp_path / "out") as out:
            integrate(problem, dt, StepControl(dt_initial=dt, max_cuts=0))
            out.complete({})
    reason = json.loads((tmp_path / "out" / "summary.json").read_text())["reason"]
    assert reason.startswith("time step from t = 0 s could not be made to converge after 0 step cuts "
                             f"(last dt = {dt:g} s): inadmissible "), reason
    assert_names_a_bound_and_a_place_in_the_body(reason)


def test_cli_run_into_an_extreme_bath_fails_with_the_place(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["run", "free-swelling", "--mesh", "coarse", "--out", str(out), "--set", "bath.mu_e=-20000",
            "--set", "bath.ramp_time=1e-3", "--set", "time.t_end=100.0"]
    assert main(argv) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if not line.startswith("  t = ")]
    assert len(err) == 1 and err[0].startswith("gelsurf: error: time step from t = 0 s could not be made to converge "
                                               "after 12 step cuts")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and err[0] == f"gelsurf: error: {summary['reason']}"
    assert_names_a_bound_and_a_place_in_the_body(summary["reason"])
