"""Determinism: the same run twice gives the same numbers.  The gel is bit for bit,
also when its steps run in NGSolve's TaskManager (2 threads); the drug agrees to round-off
only: NGSolve's sparse Cholesky solve, which it uses, varies in the last bits from one
factorisation of the same matrix to the next (measured: ~5e-16 relative per solve)."""

import numpy as np
import pytest

from gelsurf import runner
from gelsurf.config import load_config
from gelsurf.history import Constant
from gelsurf.output import ResultDir
from gelsurf.runner import RunOptions
from gelsurf.scenarios import SCENARIOS
from gelsurf.scenarios import drug_release as dr
from gelsurf.stepping import StepControl, integrate


def free_swelling(folder, threads=None):
    scenario = SCENARIOS["free-swelling"]
    with ResultDir(folder) as out:
        summary = scenario.run(load_config(scenario.schema, None, ["time.t_end=1500.0", "time.outputs=6"]), out,
                               RunOptions(mesh="coarse", threads=threads))
        out.complete(summary)
    return (folder / "timeseries.csv").read_bytes(), {k: summary[k] for k in ("steps", "newton_iterations",
                                                                              "stretch_fe", "solvent_balance_error")}


@pytest.mark.slow  # the scenario three times, once threaded
def test_free_swelling_twice_and_threaded_is_bit_for_bit(tmp_path):
    first, second = free_swelling(tmp_path / "a"), free_swelling(tmp_path / "b")
    threaded = free_swelling(tmp_path / "c", threads=2)  # every step inside ng.TaskManager(), as --threads 2
    assert first[1]["steps"] > 5
    assert first == second == threaded


def test_threads_flag_is_the_run_options_threads_and_refuses_zero(monkeypatch, capsys):
    import gelsurf.cli as cli

    seen = []
    monkeypatch.setattr(runner, "run", lambda scenario, raw, folder, options: seen.append(options.threads))
    assert cli.main(["run", "free-swelling", "--threads", "2"]) == 0
    assert cli.main(["run", "free-swelling"]) == 0
    assert seen == [2, None]
    assert cli.main(["run", "free-swelling", "--threads", "0"]) == 2
    err = capsys.readouterr().err
    assert "gelsurf: error:" in err and "--threads" in err and "'0'" in err


def test_drug_release_gel_is_bit_for_bit_the_drug_equal_to_round_off():
    runs = []
    for _ in range(2):
        cfg = load_config(dr.SCHEMA, None, ["geometry.radius=1e-3", "geometry.thickness=5e-4", "drug.D=1e-11"])
        mesh, symmetry = dr.mesh_and_symmetry(cfg, "coarse")
        problem = dr.build_problem(cfg, mesh, symmetry, Constant(298.0))
        integrate(problem, 1800.0, StepControl(dt_initial=1.0, dt_max=60.0))
        runs.append((problem.state.vec.FV().NumPy().copy(), problem.solutes[0].c.vec.FV().NumPy().copy()))
    (gel_a, drug_a), (gel_b, drug_b) = runs
    assert np.array_equal(gel_a, gel_b)
    assert np.abs(drug_a - 1).max() > 0.1  # the drug is leaving
    np.testing.assert_allclose(drug_b, drug_a, rtol=0, atol=1e-12 * np.abs(drug_a).max())
