"""End-to-end: `gelsurf run free-swelling` reaches `eq:chemeq2` and writes complete results."""

import csv
import json

import numpy as np
import pytest

from gelsurf.cli import main


@pytest.fixture(scope="module")
def coarse_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("fs") / "out"
    code = main(["run", "free-swelling", "--mesh", "coarse", "--out", str(out), "--set", "time.outputs=12"])
    return code, out


def test_run_reaches_the_free_swelling_equilibrium(coarse_run):
    code, out = coarse_run
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "complete"
    # after 4 relaxation times the slowest mode has decayed to ~exp(-4 pi^2/4) ~ 1e-17;
    # what is left is the Newton tolerance (1e-9) and round-off
    assert summary["stretch_relative_error"] < 1e-5
    # backward Euler conserves solvent exactly: change of content = reaction inflow
    assert summary["solvent_balance_error"] < 1e-9
    assert summary["dofs"] > 0 and summary["newton_iterations"] >= summary["steps"] > 0


@pytest.mark.slow  # another run, at P3
def test_higher_order_reaches_the_same_equilibrium(coarse_run, tmp_path):
    """model.order = 3 (P3 displacement, P2 chemical potential) on the same mesh: more DOFs, the
    same `eq:chemeq2` state to the Newton tolerance, the solvent balance still exact."""
    out = tmp_path / "p3"
    assert main(["run", "free-swelling", "--mesh", "coarse", "--out", str(out), "--set", "time.outputs=12",
                 "--set", "model.order=3"]) == 0
    p2, p3 = (json.loads((o / "summary.json").read_text()) for o in (coarse_run[1], out))
    assert p3["dofs"] > 2 * p2["dofs"]
    assert p3["stretch_relative_error"] < 1e-5 and p3["solvent_balance_error"] < 1e-9


@pytest.mark.slow  # three more runs
def test_time_tolerance_steps_by_the_error_estimate_and_converges(coarse_run, tmp_path):
    """time.tolerance: sdirk2 with steps sized by its error estimate.  Tightening it takes more
    steps, brings the volume history at the recorded times closer to a run at 1e-4 (by more
    than 3x per decade: order 2, dt ~ tol^(1/2), global error ~ tol), still reaches `eq:chemeq2`
    and keeps the solvent balance to Newton's tolerance, a hundredth of the time tolerance in
    strain: the balance error stays below a hundredth of the time tolerance (measured 1.1e-5,
    1.2e-7 and 4.2e-8 at 1e-2, 1e-3 and 1e-4; with Newton at 1e-9 it is round-off, but takes
    twice the iterations)."""
    runs = {}
    for tol in ("1e-2", "1e-3", "1e-4"):
        out = tmp_path / tol
        assert main(["run", "free-swelling", "--mesh", "coarse", "--out", str(out), "--set", "time.outputs=12",
                     "--set", f"time.tolerance={tol}"]) == 0
        with open(out / "timeseries.csv") as fh:
            volume = np.array([float(r["volume_ratio"]) for r in csv.DictReader(fh)])
        runs[tol] = (json.loads((out / "summary.json").read_text()), volume)
    for tol, (summary, _) in runs.items():
        assert summary["stretch_relative_error"] < 1e-5 and summary["solvent_balance_error"] < 1e-2 * float(tol)
    steps = [runs[t][0]["steps"] for t in ("1e-2", "1e-3", "1e-4")]
    assert steps[0] < steps[1] < steps[2]
    reference = runs["1e-4"][1]
    loose, tight = (np.abs(runs[t][1] / reference - 1).max() for t in ("1e-2", "1e-3"))
    assert tight < loose / 3


def test_order_below_taylor_hood_is_one_clear_error(tmp_path, capsys):
    assert main(["run", "free-swelling", "--out", str(tmp_path / "o1"), "--set", "model.order=1"]) == 2
    err = capsys.readouterr().err
    assert "model.order" in err and err.count("\n") == 1


def test_run_writes_series_fields_and_plot(coarse_run):
    _, out = coarse_run
    with open(out / "timeseries.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 12
    stretch = np.array([float(r["stretch"]) for r in rows])
    # swelling towards a bath of higher potential is monotone
    assert np.all(np.diff(stretch) > 0)
    assert (out / "free_swelling.png").stat().st_size > 10_000
    assert list(out.glob("fields*.vtu"))


def test_bad_value_is_one_clear_error_and_no_complete_summary(tmp_path, capsys):
    out = tmp_path / "bad"
    code = main(["run", "free-swelling", "--out", str(out), "--set", "body.G=-1"])
    err = capsys.readouterr().err
    assert code == 2
    assert "body.G" in err and "Traceback" not in err
    assert not (out / "summary.json").exists() or json.loads((out / "summary.json").read_text())["status"] != "complete"


def test_axisymmetric_cube_is_refused(tmp_path, capsys):
    code = main(["run", "free-swelling", "--out", str(tmp_path / "o"), "--set", "model.axisymmetric=true"])
    assert code == 2
    assert "axisymmetric" in capsys.readouterr().err
