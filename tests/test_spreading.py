"""Spreading versus absorption on a coated gel layer (docs/theory.md#spreading): mass conservation, the
trend with the surface diffusivity, the opt-in Newton options.  Coarse axisymmetric runs
(equal-area section of the quarter layer) with an attainable supply, see docs/spreading.md."""

import json
from pathlib import Path

import numpy as np
import pytest

from gelsurf import geometry
from gelsurf.config import load_raw, parse_override
from gelsurf.output import ResultDir
from gelsurf.runner import RunOptions
from gelsurf.scenarios.spreading import ABSORBED_ON_MAP, SCENARIO, absorbed_on_map, front_radius

UPTAKE = 0.002  # the default, taken up in 1 s; the paper's 1/8 stalls Newton near t = 0.09 s (docs/spreading.md)
DOCS = Path(__file__).resolve().parents[1] / "docs"


def _run(tmp_path, name, *sets, level="coarse"):
    raw = load_raw(SCENARIO.schema, None, [parse_override(s) for s in ("model.axisymmetric=true",
                                                                       f"supply.uptake_fraction={UPTAKE}", *sets)])
    with ResultDir(tmp_path / name, force=True) as out:
        summary = SCENARIO.run(SCENARIO.schema.parse(raw), out, RunOptions(mesh=level))
        out.complete(summary)
    return summary


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("spreading")
    return tmp, {ds: _run(tmp, f"Ds={ds}", f"membrane.Ds_over_D={ds}") for ds in (1, 10, 100, 1000)}


@pytest.mark.slow  # the sweep of spreading runs (module fixture)
def test_uptake_equals_the_supply_to_solver_tolerance(sweep):
    _, runs = sweep
    for ds, s in runs.items():
        assert s["uptake_over_V"] == pytest.approx(UPTAKE, rel=1e-8), ds
        assert s["supplied_over_V"] == pytest.approx(UPTAKE, rel=1e-12), ds
        assert 0 < s["membrane_share"] < 1


@pytest.mark.slow  # the sweep
def test_larger_surface_diffusivity_spreads_further_and_more_uniformly(sweep):
    _, runs = sweep
    ds = sorted(runs)
    fronts = [runs[d]["front_radius_um"] for d in ds]
    peaks = [runs[d]["J_max"] for d in ds]
    uniform = [runs[d]["in_plane_uniformity"] for d in ds]
    shares = [runs[d]["membrane_share"] for d in ds]
    assert all(b > a for a, b in zip(fronts, fronts[1:])), fronts
    assert fronts[-1] > 1.8 * fronts[0]  # measured 10.4 -> 22.3 um
    assert all(b < a for a, b in zip(peaks, peaks[1:])), peaks
    assert all(b < a for a, b in zip(shares, shares[1:])), shares
    assert all(b > a for a, b in zip(uniform, uniform[1:])), uniform
    # the front starts at the disc's edge (10 um) and the liquid stays near the surface
    assert fronts[0] > 10.0
    for d in ds:
        assert runs[d]["J_bottom_axis"] < 1 + 0.01 * (runs[d]["J_top_axis"] - 1)


def _wiggle(folder, a=10e-6):
    """Total variation of J along the top surface over r < 0.9 a, less its net fall there."""
    top = np.genfromtxt(folder / "profile_top.csv", delimiter=",", names=True)
    J = top["J"][top["r_m"] < 0.9 * a]
    return np.sum(np.abs(np.diff(J))) - abs(J[-1] - J[0])


@pytest.mark.slow  # the sweep and one more run
def test_without_surface_tension_the_compressed_membrane_wrinkles(sweep, tmp_path):
    """The paper's membrane has no bending stiffness: compressed by its swelling (N < 0) on the
    gel, it is unstable at wavelengths below pi |N| / G, so J wrinkles at the element size.  A
    surface tension larger than |N| (the default, water's) keeps it flat."""
    tmp, runs = sweep
    smooth = runs[1]
    assert 0 < smooth["membrane_compression_N_m"] < smooth["surface_tension_N_m"]  # measured 0.016 < 0.072
    assert _wiggle(tmp / "Ds=1") < 0.2  # measured 0.04: the jumps of J between elements
    bare = _run(tmp_path, "gamma=0", "membrane.Ds_over_D=1", "membrane.surface_tension=0")
    assert bare["surface_tension_N_m"] == 0 < bare["membrane_compression_N_m"]
    assert _wiggle(tmp_path / "gamma=0") > 2.0  # measured 13: J swings between 0.9 and 1.9 every ~2 um


@pytest.mark.slow  # the sweep
def test_outputs_written(sweep):
    tmp, runs = sweep
    folder = tmp / "Ds=1"
    for name in ("summary.json", "timeseries.csv", "profile_top.csv", "profile_thickness.csv", "spreading.png",
                 "J_tau.json"):
        assert (folder / name).is_file(), name
    series = np.genfromtxt(folder / "timeseries.csv", delimiter=",", names=True)
    # membrane + body = taken up = supplied, at every recorded time
    np.testing.assert_allclose(series["membrane_over_V"] + series["body_over_V"], series["supplied_over_V"],
                               rtol=1e-8)
    np.testing.assert_allclose(series["supplied_over_V"], UPTAKE * series["t"], rtol=1e-12)
    assert json.loads((folder / "summary.json").read_text())["status"] == "complete"


@pytest.mark.slow  # the sweep
def test_sweep_figure(sweep, tmp_path):
    tmp, runs = sweep

    class Out:
        path = tmp
        writes = True

        @staticmethod
        def save_figure(fig, name, **kw):
            fig.savefig(tmp_path / name, **kw)

    rows = [{"directory": f"Ds={d}", **s} for d, s in runs.items()]
    combined = SCENARIO.combine(rows, Out())
    for name in ("spreading.png", "spreading_sweep.png"):
        assert (tmp_path / name).stat().st_size > 10_000, name
    views = json.loads((tmp / "Ds=1" / "J_tau.json").read_text())
    for key in ("top_field", "section_field"):  # the paper's fig:spread: the top surface, the r-z section
        assert len(views[key]["values"]) == len(views[key]["x"]) > 100 and views[key]["triangles"], key
    assert combined["front_radius_um_by_Ds"]["1000.0"] > combined["front_radius_um_by_Ds"]["1.0"]


def test_front_radius_interpolates_the_crossing():
    r = np.array([0.0, 1.0, 2.0, 3.0])
    assert front_radius(r, [1.0, 0.5, 0.1, 0.0], 0.3) == pytest.approx(1.5)
    assert front_radius(r, [1.0, 1.0, 1.0, 1.0], 0.3) == 3.0
    assert front_radius(r, [0.0, 0.0, 0.0, 0.0], 0.3) == 0.0


def test_newton_options_default_is_unchanged(tmp_path):
    """Without newton_options a run is bit-identical to one passing them empty."""
    from gelsurf.body import BodyMaterial
    from gelsurf.boundary import Clamp, Flux, Symmetry
    from gelsurf.history import Constant
    from gelsurf.problem import GelProblem

    def state(options):
        r = geometry.graded_nodes(30e-6, [(5e-6, 1e-6)], growth=1.3, maxh=5e-6)
        z = geometry.graded_nodes(10e-6, [(10e-6, 1e-6)], growth=1.3, maxh=5e-6)
        mesh = geometry.graded_layer_section(30e-6, 10e-6, 5e-6, r_nodes=r, z_nodes=z)
        body = BodyMaterial(G=4e4, lambda_o=3.17, D=1e-10, omega=6e-5, chi=0.2)
        kw = {} if options is None else {"newton_options": options}
        p = GelProblem(mesh, body, [Symmetry("axis", "r"), Clamp("bottom"), Flux("supply", Constant(1e-3))],
                       axisymmetric=True, **kw)
        for _ in range(3):
            p.advance(0.01)
        return p.state.vec.FV().NumPy().copy()

    assert np.array_equal(state(None), state({}))
    relaxed = state({"update_tolerance": 1e-10, "stall_factor": 1e4, "line_search": True})
    np.testing.assert_allclose(relaxed, state(None), rtol=1e-6, atol=1e-12)


@pytest.mark.slow  # the sweep, and a run stopped and resumed
def test_sigterm_then_resume_reproduces_the_run(sweep, tmp_path, monkeypatch, capsys):
    """A run stopped by SIGTERM mid-way resumes from its checkpoint to the uninterrupted
    run's result (the excesses are measured from the initial state, not from the resumed one)."""
    from test_checkpoint import sigterm_after, summary

    from gelsurf.cli import main

    argv = ["run", "spreading", "--mesh", "coarse", "--set", "model.axisymmetric=true",
            "--set", f"supply.uptake_fraction={UPTAKE}", "--set", "membrane.Ds_over_D=100",
            "--checkpoint-every", "5", "--out", str(tmp_path / "run")]
    with monkeypatch.context() as patch:
        sigterm_after(patch, 10)
        assert main(argv) == 143
    assert summary(tmp_path / "run")["status"] == "partial"
    assert "interrupted by SIGTERM" in capsys.readouterr().err
    assert main(["run", "spreading", "--resume", str(tmp_path / "run")]) == 0
    got, (_, runs) = summary(tmp_path / "run"), sweep
    for key in ("uptake_over_V", "membrane_share", "J_max", "front_radius_um"):
        assert got[key] == pytest.approx(runs[100][key], rel=1e-8), key


@pytest.mark.slow  # a spreading run to its failure
def test_a_supply_the_gel_cannot_take_up_ends_with_one_clear_error_and_keeps_its_results(tmp_path, capsys):
    """The paper's V/8 in 1 s: accepted, then the run stops with one error line saying the supply
    outruns absorption, when and at which J_max; the results up to the stop stay, mass-balanced,
    and the summary is failed with those numbers."""
    from gelsurf.cli import main

    out = tmp_path / "eighth"
    assert main(["run", "spreading", "--mesh", "coarse", "--set", "model.axisymmetric=true", "--set",
                 "supply.uptake_fraction=0.125", "--set", "membrane.Ds_over_D=1", "--out", str(out)]) == 2
    stderr = capsys.readouterr().err
    assert "Traceback" not in stderr and stderr.count("gelsurf: error:") == 1
    err = stderr.splitlines()[-1]  # after the run's progress lines
    assert err.startswith("gelsurf: error: spreading: the supply outruns absorption: supply.uptake_fraction = "
                          "0.125 of V in supply.duration = 1 s")
    assert err.endswith(f"fractions up to {ABSORBED_ON_MAP[1.0]:g} are taken up in 1 s")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["reason"] in err
    assert summary["absorbed_on_map"] == {"supply_duration_s": 1.0, "uptake_fraction": ABSORBED_ON_MAP[1.0]}
    assert 0 < summary["stopped_at_s"] < 1 and summary["J_max"] > 1.5
    assert f"t = {summary['stopped_at_s']:.3g} s with J_max = {summary['J_max']:.3g}" in err
    t, supplied, uptake = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1, usecols=(0, 1, 2), unpack=True,
                                     ndmin=2)
    assert t[-1] == pytest.approx(summary["stopped_at_s"], rel=1e-12)
    assert supplied[-1] == pytest.approx(0.125 * t[-1], rel=1e-9)  # the supply ran until the stop
    assert uptake == pytest.approx(supplied, rel=1e-6)  # and all of it was taken up until then
    assert any(p.name.startswith("fields") for p in out.iterdir())


def test_the_admissible_fractions_are_the_committed_maps():
    """The error's admissible fraction for a supply time is the largest fraction that ran to
    that time on the map in docs/spreading_map.json, and a longer supply time takes the longest
    mapped time below it."""
    data = json.loads((DOCS / "spreading_map.json").read_text())
    largest = {}
    for sweep in data["sweeps"]:
        ran = [p["uptake_fraction"] for p in sweep["points"] if p["outcome"] == "runs"]
        largest[sweep["points"][0]["tau_s"]] = max(ran)
    assert largest == ABSORBED_ON_MAP
    taus = sorted(largest)
    assert absorbed_on_map(taus[1] * 3) == (taus[1], largest[taus[1]])
    assert absorbed_on_map(taus[0] / 10) == (taus[0], largest[taus[0]])


@pytest.mark.slow  # the scenario on a 3-D quarter
def test_the_axisymmetric_section_agrees_with_the_3d_quarter_on_a_coarse_case(tmp_path):
    """The same coarse graded grid (skin 0.5 um, edge 1 um) as the section and as the quarter
    (4 sectors; its square of side L/2 against the section's disc of equal area): the uptake is
    the supply in both, and J_max and the membrane share agree within 1 %, the front radius
    (interpolated between the 1 um elements at the rim) within 2 %.  Measured: 0.4 %, 0.3 %
    and 1.7 %; on the default meshes 1.1 %, 0.02 % and 0.6 % (docs/spreading.md)."""
    coarse = ("membrane.Ds_over_D=1", "mesh.skin=5e-7", "mesh.edge=1e-6", "time.outputs=10")
    section = _run(tmp_path, "section", *coarse)
    quarter = _run(tmp_path, "quarter", *coarse, "model.axisymmetric=false", "mesh.sectors=4")
    assert quarter["model"] == "3-D quarter" and section["model"] == "axisymmetric"
    for s in (section, quarter):
        assert s["uptake_over_V"] == pytest.approx(UPTAKE, rel=1e-8)
    assert quarter["J_max"] == pytest.approx(section["J_max"], rel=0.01)
    assert quarter["membrane_share"] == pytest.approx(section["membrane_share"], rel=0.01)
    assert quarter["front_radius_um"] == pytest.approx(section["front_radius_um"], rel=0.02)


def test_bad_mesh_keys_are_refused_before_any_run(tmp_path, capsys):
    from gelsurf.cli import main

    for setting, message in (("mesh.sectors=3", "mesh.sectors = 3 must be even"),
                             ("mesh.edge=2e-5", "mesh.edge = 2e-05 must be smaller than supply.radius"),
                             ("mesh.skin=2e-5", "mesh.skin = 2e-05 must be smaller than geometry.thickness")):
        out = tmp_path / setting
        assert main(["run", "spreading", "--set", "model.axisymmetric=false", "--set", "membrane.Ds_over_D=1",
                     "--set", setting, "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("gelsurf: error:") == 1 and message in err and "Traceback" not in err, err
    assert not (tmp_path / "mesh.sectors=3").exists()  # refused while the configuration was read
