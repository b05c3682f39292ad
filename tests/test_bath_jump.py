"""A bath that jumps at t = 0 (docs/theory.md#reference-state-and-bath): a model file with a constant
mu_e off the reference bath runs on a coarse second-order mesh to `eq:chemeq2`, and its history
converges to that of a fast exponential ramp from the reference bath as the mesh is refined.

The ball is benchmarks/bath_jump.py's: the octant (radius R = 1 mm) of examples/coated-sphere without
its coating, G = 1e4 Pa, chi = 0.2, lambda_o = 1.5 (reference bath -92.62 J/mol), D = 1e-9 m^2/s,
T = 298 K, and tau = R^2/c_v = 1.58e4 s its consolidation time."""

import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest
from test_bad_input_values import error_line

PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "bath_jump.py"
_spec = importlib.util.spec_from_file_location("bath_jump", PATH)
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)
TAU = bench.TAU


@pytest.mark.parametrize("mu_e", [-50.0, -500.0])
def test_a_constant_bath_off_the_reference_runs_to_chemeq2(tmp_path, mu_e):
    """A constant mu_e: the bath jumps at t = 0 by +42 J/mol (the ball swells by the stretch 1.092) or
    by -407 J/mol (it shrinks to 0.807), on a mesh whose elements at the bath are up to half the
    radius high.  The run completes, every state admissible, and ends at `eq:chemeq2`'s stretch
    (measured within 5e-7).  Its first step, the bath elements' consolidation time, is more than a
    hundred times the dt_initial asked for."""
    mesh = bench.octant(tmp_path, bench.SIZES[0])
    code, summary, ratios = bench.run(bench.ball(tmp_path, "jump", mesh, mu_e, dt_initial=1e-3 * TAU))
    assert code == 0 and summary["status"] == "complete"
    assert abs(bench.stretch(mu_e) - 1) > 0.09  # a real change of volume
    assert ratios[-1] ** (1 / 3) == pytest.approx(bench.stretch(mu_e), rel=1e-4)
    assert 100 * 1e-3 * TAU < summary["first_step_s"] < bench.TIMES[0]


def test_the_jump_converges_to_a_fast_ramp_as_the_mesh_is_refined(tmp_path):
    """The ramp of tau/1000 differs from the jump's exact history by about tau_r dV/dt, below 1e-4 of
    the swelling: the difference between the two runs is the jump run's backward-Euler lag behind
    its first step.  On the coarse mesh they agree to 1 % of the swelling from t = tau on and to
    0.2 % from 1.5 tau on (measured 0.85 %, 0.13 %, 0.020 % at tau, 1.5 tau, 2 tau).  On a mesh of
    half the size the first step (the bath elements' consolidation time h^2/c_v, with steps of at
    most that) falls to 0.49 of itself, and the lag at least as much: at every compared time the
    difference falls to less than 1.2 times that ratio (measured 0.12-0.37 of itself).  Both runs
    end at `eq:chemeq2` to 1e-4."""
    first_coarse, *coarse = bench.jump_and_ramp(tmp_path, bench.SIZES[0])
    first_fine, *fine = bench.jump_and_ramp(tmp_path, bench.SIZES[1])
    for ratios in (*coarse, *fine):
        assert ratios[-1] ** (1 / 3) == pytest.approx(bench.stretch(-50.0), rel=1e-4)
    d = bench.differences(*coarse)
    assert d[1] < 1e-2 and d[2:].max() < 2e-3
    ratio = first_fine / first_coarse
    assert ratio < 0.7  # the finer mesh's elements at the bath are lower
    assert np.all(bench.differences(*fine) < 1.2 * ratio * d)


@pytest.mark.parametrize("mu_e, extra, named", [
    (-5000.0, "", r"no admissible state follows it from a first step of 3\.8e\+03 s down; ramp the bath from the "
                  r"reference bath"),
    (-500.0, "tolerance = 1e-3\n", r"with time\.tolerance the state first settles into the jump with no time "
                                   r"for transport")])
def test_a_jump_that_leaves_no_admissible_state_is_named(capsys, tmp_path, mu_e, extra, named):
    """A bath of -5000 J/mol (2 RT below the reference: the gel nearly dry, its J 4 % above its dry
    bound) has no admissible state after its first step, the bath elements' consolidation time
    (3.8e3 s, not the 16 s asked for), nor after the cuts of it; under time.tolerance sdirk2 first
    settles the state into a jump of -407 J/mol with no time for transport, which drains the bath's
    nodes at once, and finds none.  The message names the bath's jump and why."""
    path = bench.ball(tmp_path, "jump", bench.octant(tmp_path, bench.SIZES[0]), mu_e, dt_initial=1e-3 * TAU,
                      extra=extra)
    line = error_line(capsys, ["run", "model", "--config", str(path), "--out", str(tmp_path / "out")])
    pattern = (rf"^gelsurf: error: time step from t = 0 s could not be made to converge .*; bc\.4\.mu_e\(0\) = "
               rf"{mu_e:g} J/mol jumps at t = 0 from the reference bath of the body's materials \(materials\.gel\), "
               rf"-92\.6214 J/mol: {named}")
    assert re.search(pattern, line), line
