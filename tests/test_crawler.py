"""``gelsurf run crawler`` (docs/theory.md#crawler): the ratchet's inch-worm kinematics,
the advance against the plane-bending prediction from (Lambda_o, kappa) at the peak,
zero advance under symmetric friction, finite directional friction in between, and a
run stopped by SIGTERM that resumes to the same result."""

import csv
import signal

import numpy as np
import pytest
from test_checkpoint import sigterm_after, summary

from gelsurf.cli import main
from gelsurf.scenarios import beam_axis

L = 20e-3
# coarse mesh, 12 steps per cycle, a checkpoint every 3 (the resumed run's too)
ARGV = ["run", "crawler", "--mesh", "coarse", "--set", "cycle.steps=12", "--checkpoint-every", "3"]


def run(tmp_path, *settings):
    out = tmp_path / "out"
    argv = [*ARGV, *(a for s in settings for a in ("--set", s)), "--out", str(out)]
    assert main(argv) == 0
    with open(out / "crawler.csv") as fh:
        rows = list(csv.DictReader(fh))
    series = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
    return summary(out), series


@pytest.fixture(scope="module")
def ratchet(tmp_path_factory):
    return run(tmp_path_factory.mktemp("ratchet"))


def test_ratchet_posterior_slides_while_heating_anterior_while_cooling(ratchet):
    """Forward free, backward blocked: heating bends the beam and shortens its chord, so the
    posterior edge slides forward and the anterior holds; cooling straightens it, the
    anterior slides forward and the posterior holds.  So the advance of one cycle is the
    chord shortening at the peak, and the beam is back straight at its reference length."""
    s, series = ratchet
    t, x_p, x_a = series["t_over_tau"], series["x_p_m"], series["x_a_m"]
    heating, cooling = t <= 0.5 + 1e-12, t >= 0.5 - 1e-12
    assert np.all(x_a[heating] == L)  # held, exactly
    assert np.all(np.diff(x_p[heating]) > 0)
    assert np.all(x_p[cooling] == x_p[cooling][0])
    assert np.all(np.diff(x_a[cooling]) > 0)
    peak = s["peaks"][0]
    assert peak["t_over_tau"] == 0.5
    assert x_a[-1] - x_p[-1] == pytest.approx(L, rel=1e-4)  # straight again (quasi-static lag ~1e-5)
    assert x_p[-1] == pytest.approx(1e-3 * peak["chord_shortening_mm"], rel=1e-12)
    assert s["advance_per_cycle_mm"] == pytest.approx(peak["chord_shortening_mm"], rel=1e-3)
    assert abs(series["kappa_per_m"][-1]) < 1e-2 * peak["kappa_per_m"]


def test_ratchet_advance_is_the_plane_bending_chord_shortening(ratchet):
    """The advance per cycle against the chord of the contact edges predicted from the
    axis' (Lambda_o, kappa) at the peak by plane sections (the paper's lambda(z)): it
    agrees up to the beam's end zones, of length ~h0 where the membrane's pull enters
    and the sections warp (h0 / L = 0.1 of the length); it is about L/10, as the paper
    reports (8 % of L here)."""
    s, _ = ratchet
    peak = s["peaks"][0]
    assert peak["kappa_per_m"] > 30 and 0.98 < peak["Lambda_o"] < 0.99
    predicted = peak["predicted_chord_shortening_mm"]
    assert s["advance_per_cycle_mm"] == pytest.approx(predicted, rel=0.1)
    assert 0.05 < s["advance_over_L"] < 0.15


def test_predicted_chord_of_a_straight_and_a_bent_fibre():
    # straight: only the stretch shortens the chord; a fibre below the axis of a bent beam
    # subtends the same angle on a smaller radius
    assert beam_axis.predicted_chord(0.99, 0.0, 1.0, 0.1) == pytest.approx(0.99)
    kappa, depth = 2.0, 0.05
    assert beam_axis.predicted_chord(1.0, kappa, 1.0, depth) == pytest.approx(2 * (0.5 - depth) * np.sin(1.0))


def test_stretch_and_curvature_of_a_circular_arc():
    R = 0.02
    X = np.linspace(-0.005, 0.005, 41)
    theta = X * 0.98 / R  # arc length 0.98 X
    stretch, kappa = beam_axis.stretch_and_curvature(X, R * np.sin(theta), R * np.cos(theta))
    assert stretch == pytest.approx(0.98, rel=1e-4)
    assert kappa == pytest.approx(1 / R, rel=1e-9)
    x, z = R * np.sin(theta), R * np.cos(theta)
    local = beam_axis.local_curvature(x, z, 3)
    # arc lengths measured along chords of angle a = 0.0123: short by a^2/24 = 6.3e-6
    assert np.isnan(local[:3]).all() and np.nanmax(abs(local * R - 1)) < 1e-5


@pytest.mark.slow  # a crawler run of its own
def test_symmetric_friction_gives_no_advance(tmp_path):
    """Equal forward and backward friction: the edges slide towards each other while the
    beam bends and apart while it straightens, by equal amounts (the total friction force
    vanishes, and the viscous regularisation splits the sliding evenly), so the middle
    between them stays put: the net advance vanishes.  (The beam ends the cycle a little
    short: friction holds it.)"""
    s, series = run(tmp_path, "friction.forward=0.005", "friction.backward=0.005")
    middle = (series["x_p_m"] + series["x_a_m"]) / 2
    assert np.max(abs(middle - L / 2)) < 1e-9 * L
    assert abs(s["advance_per_cycle_mm"]) < 1e-9 * L * 1e3
    assert series["x_p_m"].max() > 0.2e-3  # the edges did slide
    assert s["friction"]["active_set_passes"] > 0


@pytest.fixture(scope="module")
def directional(tmp_path_factory):
    """Forward friction 0.005 and 0.05 N/m, backward 0.5 N/m, which the beam cannot overcome
    (the membrane pulls with ~0.06 N/m of its width at the peak)."""
    return [run(tmp_path_factory.mktemp(f"f{f}"), f"friction.forward={f}", "friction.backward=0.5")
            for f in (0.005, 0.05)]


@pytest.mark.slow  # a crawler run of its own (module fixture)
def test_directional_friction_advances_less_the_more_it_resists_forward(directional, ratchet):
    """With finite forward friction the sliding edge must first overcome it: the beam still
    inches forward, the less the larger the forward friction; no edge ever moves back."""
    advances = [ratchet[0]["advance_per_cycle_mm"]] + [s["advance_per_cycle_mm"] for s, _ in directional]
    assert advances[0] > advances[1] > advances[2] > 0
    for _, series in directional:
        assert np.all(np.diff(series["x_p_m"]) >= 0) and np.all(np.diff(series["x_a_m"]) >= 0)


@pytest.mark.parametrize("setting, key", [("friction.backward='fast'", "friction.backward"),
                                          ("cycle.T_max=297.0", "cycle.T_max"),
                                          ("friction.viscosity_number=0.0", "friction.viscosity_number")])
def test_bad_crawler_settings_name_their_key(tmp_path, capsys, setting, key):
    extra = ["--set", "friction.forward=0.1", "--set", "friction.backward=0.1"] if "viscosity" in key else []
    assert main([*ARGV, "--set", setting, *extra, "--out", str(tmp_path / "bad")]) != 0
    err = capsys.readouterr().err
    assert key in err and "Traceback" not in err


@pytest.mark.slow  # a crawler run stopped and resumed
def test_sigterm_then_resume_reproduces_the_run(ratchet, tmp_path, monkeypatch, capsys):
    out = tmp_path / "run"
    with monkeypatch.context() as patch:
        sigterm_after(patch, 6)  # past the peak
        assert main([*ARGV, "--out", str(out)]) == 128 + signal.SIGTERM
    assert "interrupted by SIGTERM" in capsys.readouterr().err
    partial = summary(out)
    assert partial["status"] == "partial" and partial["last_converged_time_s"] > 0
    assert main(["run", "crawler", "--resume", str(out)]) == 0
    resumed, want = summary(out), ratchet[0]
    assert resumed["status"] == "complete"
    assert resumed["advance_per_cycle_mm"] == pytest.approx(want["advance_per_cycle_mm"], rel=1e-10)
    assert resumed["peaks"][0]["kappa_per_m"] == pytest.approx(want["peaks"][0]["kappa_per_m"], rel=1e-10)
    assert (resumed["steps"], resumed["newton_iterations"]) == (want["steps"], want["newton_iterations"])


@pytest.mark.slow  # a run of the layer model
def test_layer_model_agrees_on_the_stretch_and_advances_further(tmp_path, ratchet):
    """The coating meshed as a 0.2 mm gel layer (full 3-D): the axis stretch at the peak
    agrees with the membrane model's (as in bilayer-comparison, within 0.02 %), its
    advance agrees with its own plane-bending prediction as the membrane's does, and it
    is larger: its contact edges lie at the coating's outer face, 0.2 mm further from the
    axis than the membrane model's, and it bends a little more."""
    s, _ = run(tmp_path, "model.coating='layer'")
    peak, membrane = s["peaks"][0], ratchet[0]["peaks"][0]
    assert peak["Lambda_o"] == pytest.approx(membrane["Lambda_o"], rel=2e-4)
    assert s["advance_per_cycle_mm"] == pytest.approx(peak["predicted_chord_shortening_mm"], rel=0.1)
    assert s["advance_per_cycle_mm"] > ratchet[0]["advance_per_cycle_mm"]
    assert s["model"] == "coating as a layer"


@pytest.mark.slow  # a run of several cycles
def test_every_cycle_advances_the_crawler_alike(tmp_path):
    """The gait is periodic: the beam is straight again after each cycle, so a second cycle
    bends it to the same peak and advances it by the same amount (up to the quasi-static
    lag, ~1e-5 of L per cycle)."""
    s, series = run(tmp_path, "cycle.count=2")
    first, second = s["advances_mm"]
    assert second == pytest.approx(first, rel=1e-3)
    assert s["peaks"][1]["chord_shortening_mm"] == pytest.approx(s["peaks"][0]["chord_shortening_mm"], rel=1e-5)
    assert series["x_p_m"][-1] == pytest.approx(1e-3 * (first + second), rel=2e-3)
