"""MUMPS through PETSc (gelsurf.solvers.PetscMumps) on one process: it solves the
coated cube's tangent as gelsurf's own MUMPS does, an operator replaced by a later factorisation
refuses to solve, and a run with it gives the run with the default solver.  The distributed runs
are tests/test_mpi.py (on the PETSc route, "auto" is petsc-mumps under mpiexec).  Run by
``make test-petsc``; skipped without petsc4py and ngsPETSc."""

import json

import numpy as np
import pytest

from gelsurf import direct, solvers
from gelsurf.cli import main
from gelsurf.history import Exponential

pytestmark = pytest.mark.skipif(solvers.petsc_bridge() is None, reason="no PETSc (make test-petsc builds it)")


def _coated_cube(coated_cube):
    """test_solvers' coated cube in its bath, on PETSc's MUMPS."""
    from test_solvers import MU0, TAU

    return coated_cube(Exponential(MU0, MU0 / 2, 0.3 * TAU), solver="petsc-mumps")


def test_petsc_mumps_solves_the_tangent_as_direct_and_a_replaced_factorisation_refuses(coated_cube):
    from test_solvers import relative_residual, run, tangent_of_the_next_step

    problem = _coated_cube(coated_cube)
    assert isinstance(problem.linear_solver, solvers.PetscMumps)
    run(problem, steps=1)
    K, r, free = tangent_of_the_next_step(problem)
    mask = np.array(free, dtype=bool)
    petsc = solvers.PetscMumps()
    first = petsc.factor(K, free)
    x, y = r.CreateVector(), r.CreateVector()
    x.data = first * r
    y.data = direct.Direct().factor(K, free) * r
    assert relative_residual(K, x, r, free) <= 1e-12
    a, b = x.FV().NumPy(), y.FV().NumPy()
    assert np.all(a[~mask] == 0) and np.abs(a - b).max() <= 1e-10 * np.abs(b).max()
    assert petsc.factor_MB > 0  # MUMPS's own count of the memory of its factorisation
    second = petsc.factor(K, free)
    x.data = second * r
    assert relative_residual(K, x, r, free) <= 1e-12
    with pytest.raises(RuntimeError, match="replaced by a later one"):
        x.data = first * r


def test_a_run_with_petsc_mumps_gives_the_run_with_the_default_solver(tmp_path):
    """The coarse coated cube's first 2 000 s: the same steps and Newton iterations, every
    top-level number of the summary to 1e-10."""
    argv = ["run", "free-swelling", "--mesh", "coarse", "--set", "membrane.coated=true", "--set", "time.t_end=2e3",
            "--set", "time.outputs=5"]
    for name, extra in (("default", []), ("petsc", ["--solver", "petsc-mumps"])):
        assert main([*argv, *extra, "--out", str(tmp_path / name)]) == 0
    a, b = (json.loads((tmp_path / name / "summary.json").read_text()) for name in ("default", "petsc"))
    assert (a["steps"], a["newton_iterations"]) == (b["steps"], b["newton_iterations"])
    for key, value in a.items():
        if isinstance(value, float) and key not in ("wall_time_s", "solve_wall_time_s"):
            assert b[key] == pytest.approx(value, rel=1e-10, abs=1e-12), key


def test_petsc_options_reach_the_factorisation(coated_cube):
    """PETSc's options database (as PETSC_OPTIONS fills it) chooses the factor package:
    SuperLU_dist then solves the tangent as MUMPS does, MUMPS's memory count stays unset, and
    once released the factorisation refuses to solve."""
    from petsc4py import PETSc
    from test_solvers import relative_residual, run, tangent_of_the_next_step

    problem = _coated_cube(coated_cube)
    run(problem, steps=1)
    K, r, free = tangent_of_the_next_step(problem)
    options = PETSc.Options()
    options["pc_factor_mat_solver_type"] = "superlu_dist"
    try:
        solver = solvers.PetscMumps()
        inverse = solver.factor(K, free)
        assert solver.current_factorisation[0].getPC().getFactorSolverType() == "superlu_dist"
    finally:
        options.delValue("pc_factor_mat_solver_type")
    x, y = r.CreateVector(), r.CreateVector()
    x.data = inverse * r
    y.data = direct.Direct().factor(K, free) * r
    assert relative_residual(K, x, r, free) <= 1e-12 and solver.factor_MB == 0
    a, b = x.FV().NumPy(), y.FV().NumPy()
    assert np.abs(a - b).max() <= 1e-10 * np.abs(b).max()
    solver.release()
    with pytest.raises(RuntimeError, match="released"):
        x.data = inverse * r


def test_petsc_iterative_gives_the_serial_iterative_and_the_direct_solution(cube):
    """The bare cube in u–p–mu, three steps of fixed size: GMRES with PETSc's PCFIELDSPLIT and
    GAMG on the blocks (gelsurf.petsc_blocks) reaches the direct path's states, as the serial
    block preconditioner on pyamg does (tests/test_solvers.py), without a fallback to MUMPS."""
    from test_solvers import MU0, TAU, run

    from gelsurf.petsc_blocks import PetscBlockAMG

    bath = Exponential(MU0, MU0 / 2, 0.3 * TAU)
    factorised, petsc = (cube(bath, solver=name, formulation="u-p-mu") for name in ("direct", "petsc-iterative"))
    assert isinstance(petsc.linear_solver, PetscBlockAMG)
    for a, b in zip(run(factorised), run(petsc)):
        assert np.abs(a - b).max() <= 1e-6 * np.abs(a).max()
    linear = petsc.linear_solver
    assert linear.iterations and linear.fallbacks == 0 and max(linear.iterations) < linear.maxiter


def test_petsc_iterative_is_refused_where_it_does_not_apply(cube, coated_cube):
    from test_solvers import MU0, TAU

    from gelsurf.errors import ConfigError

    bath = Exponential(MU0, MU0 / 2, 0.3 * TAU)
    with pytest.raises(ConfigError, match="'petsc-iterative' is built for formulation 'u-p-mu'"):
        cube(bath, solver="petsc-iterative")
    with pytest.raises(ConfigError, match="'petsc-iterative' in formulation 'u-p-mu' is built for a body without"):
        coated_cube(bath, solver="petsc-iterative", formulation="u-p-mu")
