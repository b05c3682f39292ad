"""The time split (benchmarks): Newton's tangent and the solutes sum the wall seconds of their
assemblies, factorisations, solves and residuals; integrate() adds them to RunStats, also
for rejected attempts whose tangent the problem replaced; the scenarios write them to
timings.json.  No wall-clock limits: only properties that hold on any machine."""

import contextlib
import json
import time
from dataclasses import asdict
from types import SimpleNamespace

import numpy as np
import pytest

from gelsurf import newton as newton_module
from gelsurf.body import BodyMaterial
from gelsurf.boundary import Bath, Symmetry
from gelsurf.cli import main
from gelsurf.equilibrium import bath_potential
from gelsurf.geometry import structured_box
from gelsurf.history import Constant, Exponential
from gelsurf.membrane import Membrane
from gelsurf.newton import NewtonFailure, Tangent
from gelsurf.problem import GelProblem
from gelsurf.solute import Solute
from gelsurf.stepping import SPLIT, RunStats, StepControl, integrate, time_split

G, CHI, LO, OMEGA, T, D = 1e4, 0.2, 1.5, 6e-5, 298.0, 1e-9
BODY = BodyMaterial(G=G, lambda_o=LO, D=D, chi=CHI)
MU0 = bath_potential(LO, G=G, chi=CHI, omega=OMEGA, T=T)
L = 1e-3


@pytest.fixture
def swelling_cube(cube):
    """``swelling_cube()``: a 2x2x2-box cube (1/8 by symmetry; the ``cube`` fixture) swelling
    towards a bath of higher potential."""
    return lambda: cube(Exponential(MU0, MU0 + 20.0, 50.0), side=L)


def run(problem, t_end=400.0):
    started = time.perf_counter()
    stats = integrate(problem, t_end, StepControl(dt_initial=10.0))
    return stats, time.perf_counter() - started


def test_split_of_a_free_swelling_run_is_nonnegative_consistent_and_within_the_wall_time(swelling_cube):
    problem = swelling_cube()
    stats, wall = run(problem)
    split = time_split(wall, stats)
    assert set(split) == {*SPLIT, "other"}
    assert all(v >= 0 for v in split.values()), split
    assert stats.tangent_assemblies > 0 and stats.newton_iterations > stats.tangent_assemblies  # some reuse
    # every assembly is followed by a factorisation, every iteration has a residual and a solve
    assert split["assembly"] > 0 and split["factorisation"] > 0
    assert split["solve"] > 0 and split["residual"] > 0
    assert sum(split[k] for k in SPLIT) <= wall
    assert split["other"] == pytest.approx(wall - sum(split[k] for k in SPLIT))
    # nothing else is timed: the problem's tangent holds (at most) what the run summed
    assert stats.solute_s == 0
    for key in SPLIT:
        assert problem.tangent.seconds[key] <= getattr(stats, f"{key}_s") * (1 + 1e-12)


def test_no_assembly_no_factorisation_time(swelling_cube):
    """A Newton solve that reuses a factorised tangent times no assembly or factorisation."""
    problem = swelling_cube()
    integrate(problem, 20.0, StepControl(dt_initial=10.0))
    tangent = problem.tangent
    assert tangent.solver is not None
    before = dict(tangent.seconds)
    assemblies = tangent.assemblies
    problem.advance(1e-9)  # the state hardly changes: the factorised tangent serves
    assert tangent.assemblies == assemblies
    assert tangent.seconds["assembly"] == before["assembly"]
    assert tangent.seconds["factorisation"] == before["factorisation"]
    assert tangent.seconds["residual"] > before["residual"] and tangent.seconds["solve"] > before["solve"]


def test_instrumentation_leaves_the_iterates_bit_for_bit(swelling_cube, monkeypatch):
    def final(problem):
        stats, _ = run(problem, t_end=200.0)
        return problem.state.vec.FV().NumPy().copy(), (stats.steps, stats.newton_iterations, stats.tangent_assemblies)

    timed_state, timed_counts = final(swelling_cube())
    monkeypatch.setattr(newton_module, "timed", lambda seconds, key: contextlib.nullcontext())
    plain_state, plain_counts = final(swelling_cube())
    assert timed_counts == plain_counts and np.array_equal(timed_state, plain_state)


class ReplacingProblem:
    """Stands in for GelProblem: each attempt spends 1 s of 'assembly' on its tangent; a failed
    one replaces the tangent by a fresh one, as GelProblem.advance does."""

    def __init__(self, failures):
        self.time, self.failures, self.tangent, self.solutes = 0.0, failures, Tangent(), []
        self.last_assemblies, self.step_factor, self.space = 1, None, SimpleNamespace(ndof=1)

    def advance(self, dt):
        self.tangent.seconds["assembly"] += 1.0
        self.tangent.assemblies += 1
        if self.failures:
            self.failures -= 1
            self.tangent = Tangent()
            raise NewtonFailure("test")
        self.time += dt
        return 1


def test_rejected_attempts_count_although_their_tangent_was_replaced():
    stats = integrate(ReplacingProblem(failures=2), 1.0, StepControl(dt_initial=1.0))
    assert stats.rejected == 2 and stats.steps > 1  # two cuts, then steps growing up to t = 1
    assert stats.assembly_s == stats.steps + stats.rejected  # 1 s per attempt, the replaced tangents' too


def test_runstats_round_trip_and_old_checkpoints():
    stats = RunStats(steps=3, newton_iterations=7, tangent_assemblies=2, assembly_s=0.5, residual_s=0.25)
    assert RunStats(**json.loads(json.dumps(asdict(stats)))) == stats
    old = RunStats(**{"steps": 3, "rejected": 1, "newton_iterations": 7, "tangent_assemblies": 2})
    assert old.assembly_s == old.factorisation_s == old.solve_s == old.residual_s == old.solute_s == 0.0
    assert time_split(None, stats)["other"] is None  # a resumed run: no wall time of its own


def test_solute_times_are_added_and_counted_as_the_solutes():
    membrane = Membrane("xmax", Gs=G, lambda_so=LO, h=1e-6, Ds=D, chi_s=CHI)
    rollers = [Symmetry("xmin", "x"), Symmetry("ymin", "y"), Symmetry("ymax", "y"),
               Symmetry("zmin", "z"), Symmetry("zmax", "z")]
    problem = GelProblem(structured_box(L, L / 20, L / 20, 4, 1, 1), BODY, rollers + [Bath("xmax", Constant(MU0))],
                         membrane=membrane, solutes=[Solute(D=1e-9, k=2e-6)], solute_step=50.0)
    stats, wall = run(problem, t_end=300.0)
    seconds = problem.solutes[0].seconds
    assert set(seconds) == {"assembly", "factorisation", "solve"}
    assert seconds["assembly"] > 0 and seconds["factorisation"] > 0 and seconds["solve"] > 0
    assert stats.solute_s == pytest.approx(sum(seconds.values()), rel=1e-12)
    split = time_split(wall, stats)
    assert all(v >= 0 for v in split.values()), split
    assert stats.solute_s <= split["assembly"] + split["factorisation"] + split["solve"]


@pytest.mark.slow  # a free-swelling scenario run
def test_free_swelling_scenario_writes_its_split(tmp_path):
    out = tmp_path / "out"
    assert main(["run", "free-swelling", "--mesh", "coarse", "--out", str(out), "--set", "time.t_end=3000",
                 "--set", "time.outputs=4"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    timings = json.loads((out / "timings.json").read_text())
    split = timings["time_split_s"]
    assert "timings.json" in summary["files"] and "time_split_s" not in summary
    assert set(split) == {*SPLIT, "other"} and all(v >= 0 for v in split.values()), split
    assert timings["tangent_assemblies"] > 0 and split["assembly"] > 0 and split["factorisation"] > 0
    assert sum(split.values()) == pytest.approx(summary["solve_wall_time_s"], rel=0.05)
    assert sum(split.values()) <= summary["wall_time_s"]
