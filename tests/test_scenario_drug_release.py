"""``gelsurf run drug-release``: the paper's qualitative findings on the quick
axisymmetric model (coarse mesh), and bad input."""

import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import brentq

from gelsurf import flory_rehner as fr
from gelsurf.chi import TanhChi
from gelsurf.config import load_config
from gelsurf.equilibrium import bath_potential
from gelsurf.output import ResultDir
from gelsurf.runner import RunOptions
from gelsurf.scenarios import SCENARIOS

# every test runs the drug-release scenario (the module fixture's run, or runs of its own)
pytestmark = pytest.mark.slow

HOURS = ("6", "12", "18", "24", "30", "36")


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    scenario = SCENARIOS["drug-release"]
    with ResultDir(tmp_path_factory.mktemp("drug") / "out") as out:
        result = scenario.run(load_config(scenario.schema), out, RunOptions(mesh="coarse"))
        out.complete(result)
    return result


def test_release_curves_have_the_specified_keys_and_rise(summary):
    for mode in ("continuous", "onoff"):
        values = [summary["released_percent"][mode][h] for h in HOURS]
        assert all(0 < a < b < 100 for a, b in zip(values, values[1:]))
    assert set(summary["release_rate_percent_per_h"]["onoff"]) >= {"before_off", "during_off", "after_on"}


def test_time_tolerance_gives_the_release_of_the_default_steps(summary, tmp_path):
    """time.tolerance = 1e-3 (sdirk2, steps by its error estimate) and the default backward-Euler
    steps are two time discretisations of one problem: their released percent agrees within
    3e-3 points at every reported hour of both modes (measured: 6e-4, at the switch-off)."""
    scenario = SCENARIOS["drug-release"]
    with ResultDir(tmp_path / "out") as out:
        adaptive = scenario.run(load_config(scenario.schema, overrides=["time.tolerance=1e-3"]), out,
                                RunOptions(mesh="coarse"))
        out.complete(adaptive)
    for mode in ("continuous", "onoff"):
        for h in HOURS:
            assert adaptive["released_percent"][mode][h] == pytest.approx(summary["released_percent"][mode][h],
                                                                           rel=0, abs=3e-3), (mode, h)


def test_both_modes_agree_until_the_switch_off(summary):
    """Until 12 h both modes are one problem (the on-off run continues the continuous run's state
    from there; that it is the same as solving them apart is tested below); the switch-off then
    slows the release."""
    for h in ("6", "12"):
        assert summary["released_percent"]["onoff"][h] == pytest.approx(summary["released_percent"]["continuous"][h],
                                                                          rel=1e-12, abs=0)
    assert summary["released_percent"]["onoff"]["24"] < summary["released_percent"]["continuous"]["24"] - 3


def test_one_mode_alone_is_that_mode_of_both(summary, tmp_path):
    """model.modes = "onoff" runs the on-off disk only, from t = 0: its release, rates and the
    coating's J_s delta while off are those of the run of both modes, whose on-off run starts
    from the continuous run's state at the switch-off (the same problem, to round-off)."""
    scenario = SCENARIOS["drug-release"]
    with ResultDir(tmp_path / "out") as out:
        alone = scenario.run(load_config(scenario.schema, overrides=['model.modes="onoff"']), out,
                             RunOptions(mesh="coarse"))
        out.complete(alone)
    assert list(alone["released_percent"]) == ["onoff"] and list(alone["steps"]) == ["onoff"]
    assert alone["steps"]["onoff"] > summary["steps"]["onoff"]  # its first 12 h solved again
    for h in HOURS:
        assert alone["released_percent"]["onoff"][h] == pytest.approx(summary["released_percent"]["onoff"][h],
                                                                       rel=1e-10, abs=0)
    rates = summary["release_rate_percent_per_h"]["onoff"]
    assert alone["release_rate_percent_per_h"]["onoff"] == pytest.approx(rates, rel=1e-8)
    assert alone["membrane_Js_delta"] == pytest.approx({"303": summary["membrane_Js_delta"]["303"]}, rel=1e-10)
    assert (tmp_path / "out" / "release_onoff.csv").exists()
    assert not (tmp_path / "out" / "release_continuous.csv").exists()


def test_off_period_lowers_the_rate_and_release_resumes_faster(summary):
    """The paper's findings: the shrunk coating (303 K) slows the release; at switch-on the
    drug that equalised during the off period leaves faster than before the switch-off
    (coarse axisymmetric run: 2.38, 1.04, 2.93 %/h)."""
    r = summary["release_rate_percent_per_h"]["onoff"]
    assert r["during_off"] < 0.6 * r["before_off"]
    assert r["after_on"] > 1.1 * r["before_off"]


def test_coating_swelling_matches_its_constrained_equilibrium(summary):
    """J_s delta of the coating on the body (J_s ~ 1, set by the disk): at 298 K the
    reference state; at 303 K delta solves mu_s(delta, J_s = 1) = mu_e (`eq:constmusurf`)."""
    mu_e = bath_potential(1.5, G=1e4, chi=0.2, omega=6e-5, T=298.0)
    chi_303 = TanhChi(0.2, 0.6, 301.0, 0.5)(303.0)
    delta = brentq(lambda d: fr.membrane_chemical_potential(d, 1.0, Gs=1e4, chi_s=chi_303, lambda_so=1.5, h=1e-6,
                                                             omega=6e-5, T=303.0) - mu_e, 0.35, 2.0)
    assert summary["membrane_Js_delta"]["298"] == pytest.approx(1.0, abs=1e-5)
    assert summary["membrane_Js_delta"]["303"] == pytest.approx(delta, rel=1e-3)


@pytest.mark.parametrize("override, key", [("onoff.on_at=1000.0", "onoff.on_at"), ("time.t_end=3600.0", "time.t_end"),
                                           ("membrane.lambda_so=1.7", "membrane.lambda_so"),
                                           ("drug.D=-1.0", "drug.D")])
def test_bad_input_is_one_clear_error(tmp_path, override, key):
    done = subprocess.run([sys.executable, "-m", "gelsurf", "run", "drug-release", "--mesh", "coarse",
                           "--out", str(tmp_path / "out"), "--set", override], capture_output=True, text=True)
    assert done.returncode == 2
    assert key in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "out" / "summary.json").exists() or \
        json.loads((tmp_path / "out" / "summary.json").read_text())["status"] != "complete"


def test_eighth_disk_in_3d_and_axisymmetric_section_release_alike():
    """A smaller, faster coated disk (R = 1 mm, 0.5 mm thick, D_d = 1e-11) as a 1/8 disk in
    3-D and as its r–z section, on the scenario's coarse meshes with a P3 drug: released
    percent agrees within 0.02 % absolute at 0.25, 0.5 and 1 h (measured 0.003 %; with
    the P2 drug of the axisymmetric default it is 0.2 % off at this coarse surface size)."""
    from gelsurf.history import Constant
    from gelsurf.scenarios import drug_release as dr
    from gelsurf.stepping import StepControl, integrate

    released = {}
    for axisymmetric in (True, False):
        cfg = load_config(dr.SCHEMA, None, [f"model.axisymmetric={str(axisymmetric).lower()}",
                                            "geometry.radius=1e-3", "geometry.thickness=5e-4", "drug.D=1e-11",
                                            "drug.order=3"])
        mesh, symmetry = dr.mesh_and_symmetry(cfg, "coarse")
        problem = dr.build_problem(cfg, mesh, symmetry, Constant(298.0))
        volume, drug = problem.integrate(1.0), problem.solutes[0]
        released[axisymmetric] = []
        for hours in (0.25, 0.5, 1.0):
            integrate(problem, hours * 3600, StepControl(dt_initial=1.0, dt_max=60.0))
            released[axisymmetric].append(100 * (1 - drug.amount() / volume))
    assert released[True][-1] > 20  # a real release
    np.testing.assert_allclose(released[False], released[True], rtol=0, atol=0.02)


def test_instantaneous_switches_as_a_steps_table_give_the_same_release(summary, tmp_path):
    """The paper's instantaneous switches, as TOML data (a steps table), on the coarse mesh
    where Newton converges through them: the release curve equals the default one-minute
    switches' to 0.02 % absolute (measured 0.005 %)."""
    scenario = SCENARIOS["drug-release"]
    table = "{kind = 'steps', t = [0.0, 43200.0, 86400.0], value = [298.0, 303.0, 298.0]}"
    with ResultDir(tmp_path / "out") as out:
        steps = scenario.run(load_config(scenario.schema, None, [f"onoff.history={table}"]), out,
                             RunOptions(mesh="coarse"))
        out.complete(steps)
    for h in HOURS:
        assert steps["released_percent"]["onoff"][h] == pytest.approx(summary["released_percent"]["onoff"][h],
                                                                        abs=0.02)


def test_the_u_p_mu_formulation_gives_the_release_of_u_mu(summary, tmp_path):
    """The coated disk in the u–p–mu formulation (the axisymmetric section, a membrane, a solute and
    the on-off temperature): the same problem discretised otherwise, so the same release within
    the mesh error (the coarse mesh is within 0.01 points of the fine one; measured 4.9e-5 points
    apart, the coating's J_s delta 3e-8 apart while off)."""
    scenario = SCENARIOS["drug-release"]
    with ResultDir(tmp_path / "out") as out:
        mixed = scenario.run(load_config(scenario.schema, overrides=['model.formulation="u-p-mu"']), out,
                             RunOptions(mesh="coarse"))
        out.complete(mixed)
    assert mixed["dofs"] > summary["dofs"]  # c and p are fields
    for mode in ("continuous", "onoff"):
        for h in HOURS:
            assert mixed["released_percent"][mode][h] == pytest.approx(summary["released_percent"][mode][h],
                                                                        rel=0, abs=1e-3), (mode, h)
    assert mixed["membrane_Js_delta"] == pytest.approx(summary["membrane_Js_delta"], rel=1e-6)
