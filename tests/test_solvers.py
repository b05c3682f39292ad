"""The linear solvers of Newton's tangent (gelsurf.solvers): MUMPS, PARDISO and UMFPACK solve a
tangent alike (the coated cube's and a friction beam's), MUMPS factorises on the TaskManager's threads
from a size on, the iterative path agrees with the direct one, "auto" chooses by size, a bad name is
refused."""

import ngsolve as ng
import numpy as np
import pytest

from gelsurf import direct, geometry, runner, solvers
from gelsurf.amg_blocks import BlockAMG
from gelsurf.body import BodyMaterial
from gelsurf.boundary import Bath, DirectionalFriction, EdgeSupport, Symmetry
from gelsurf.cli import build_parser, main
from gelsurf.equilibrium import bath_potential
from gelsurf.errors import ConfigError
from gelsurf.history import Exponential, PiecewiseLinear
from gelsurf.linear_poroelasticity import consolidation_coefficient
from gelsurf.problem import GelProblem
from gelsurf.stepping import StepControl, integrate

G, CHI, LO, OMEGA, T, D = 1e4, 0.2, 1.5, 6e-5, 298.0, 1e-9
MU0 = bath_potential(LO, G=G, chi=CHI, omega=OMEGA, T=T)
L = 2e-4
TAU = L**2 / consolidation_coefficient(G=G, chi=CHI, lambda_o=LO, omega=OMEGA, T=T, D=D)


@pytest.fixture
def swelling_cube(cube, coated_cube):
    """``swelling_cube(solver, membrane=False, k=0.0, n=2, **options)``: the suite's cube
    (conftest.py), bare or coated (interface resistance ``k``), in a bath whose mu drops to mu0/2;
    ``options`` go to GelProblem."""

    def build(solver, membrane=False, k=0.0, n=2, **options):
        bath = Exponential(MU0, MU0 / 2, 0.3 * TAU)
        if membrane:
            return coated_cube(bath, coat={"k": k}, n=n, solver=solver, **options)
        return cube(bath, n=n, solver=solver, **options)

    return build


def run(problem, steps=3):
    """A few backward-Euler steps (as integrate() takes them); the states after each."""
    states = []
    for i in range(steps):
        integrate(problem, problem.time + 1e-2 * TAU * (i + 1), StepControl(dt_initial=1e-2 * TAU * (i + 1)))
        states.append(problem.state.vec.FV().NumPy().copy())
    return states


@pytest.mark.parametrize("formulation, membrane, k, kind",
                         [("u-mu", False, 0.0, solvers.Iterative), ("u-mu", True, 0.0, solvers.Iterative),
                          ("u-mu", True, 1e-3, solvers.Iterative), ("u-p-mu", False, 0.0, BlockAMG)],
                         ids=["bare", "coated", "coated-resistive", "bare-u-p-mu"])
def test_iterative_path_gives_the_direct_solution(swelling_cube, membrane, k, formulation, kind):
    """Free swelling of a small cube (bare, coated, coated with an interface resistance; bare in
    u–p–mu), three steps: GMRES (relative tolerance 1e-10, no direct fallback on these
    sizes) reaches the direct path's states to the Newton and solver tolerances."""
    factorised = swelling_cube("direct", membrane, k, formulation=formulation)
    iterative = swelling_cube("iterative", membrane, k, formulation=formulation)
    assert isinstance(factorised.linear_solver, direct.Direct)
    assert isinstance(iterative.linear_solver, kind)
    for a, b in zip(run(factorised), run(iterative)):
        scale = np.abs(a).max()
        assert np.abs(a - b).max() <= 1e-6 * scale
    linear = iterative.linear_solver
    assert linear.iterations and linear.fallbacks == 0
    assert max(linear.iterations) < linear.maxiter


def tangent_of_the_next_step(problem):
    """The coated cube's tangent, residual and free DOFs at the first Newton iteration of the
    step after the ones taken."""
    r = problem.linearise_step(2e-2 * TAU)
    return problem.form.mat, r, problem.space.FreeDofs()


def relative_residual(K, x, r, free):
    """``|r - K x| / |r|`` over the free DOFs."""
    mask = np.array(free, dtype=bool)
    residual = r.CreateVector()
    residual.data = r - K * x
    return np.linalg.norm(residual.FV().NumPy()[mask]) / np.linalg.norm(r.FV().NumPy()[mask])


needs_mumps = pytest.mark.skipif(direct.mumps_module() is None, reason="python-mumps is not installed")
INSTALLED = {"mumps": direct.mumps_installed(), "pardiso": direct.pardiso_installed()}
SPARSE = [pytest.param(name, marks=pytest.mark.skipif(not INSTALLED[name], reason=f"{name} is not installed"))
          for name in INSTALLED]


def assert_solves_alike(name, K, r, free):
    """``name``'s and UMFPACK's factorisations of ``K`` each leave a relative residual below 1e-12
    and agree to 1e-10; the fixed DOFs stay zero."""
    mask = np.array(free, dtype=bool)
    solutions = {}
    for solver in (name, "umfpack"):
        x = r.CreateVector()
        x.data = direct.Direct(solver).factor(K, free) * r
        assert relative_residual(K, x, r, free) <= 1e-12, solver
        solutions[solver] = x.FV().NumPy().copy()
    a, b = solutions[name], solutions["umfpack"]
    assert np.all(a[~mask] == 0) and np.abs(a - b).max() <= 1e-10 * np.abs(b).max()


@pytest.mark.parametrize("name", SPARSE)
def test_sparse_direct_solvers_and_umfpack_solve_the_tangent_alike(swelling_cube, name):
    """The coated cube's tangent (nonsymmetric, its rows scaled 1e6 apart)."""
    problem = swelling_cube("direct", membrane=True)
    run(problem, steps=1)
    K, r, free = tangent_of_the_next_step(problem)
    assert_solves_alike(name, K, r, free)


@pytest.mark.parametrize("name", SPARSE)
def test_sparse_direct_solvers_and_umfpack_solve_a_friction_tangent_alike(name):
    """A beam on two edges with directional friction (their stick reactions in the tangent), in a
    bath that swells it, after its first step."""
    edges = ("contact_posterior", "contact_anterior")
    body = BodyMaterial(G=G, lambda_o=LO, D=1e-6, omega=OMEGA, chi=CHI)
    bath = PiecewiseLinear((0.0, 1e3), (MU0, 0.5 * MU0))
    bcs = [Symmetry("side_front", "y")] + [EdgeSupport(e, "z") for e in edges] + [
        DirectionalFriction(e, 0.0, 1e3) for e in edges] + [Bath("anterior|posterior|side_back|top|bottom", bath)]
    problem = GelProblem(geometry.beam(4e-3, 0.5e-3, 1e-3, maxh=5e-4), body, bcs)
    integrate(problem, 100.0, StepControl(dt_initial=100.0, dt_max=100.0))
    r = problem.linearise_step(100.0)
    assert problem.contacts is not None
    assert_solves_alike(name, problem.form.mat, r, problem.freedofs())


@pytest.mark.parametrize("name", SPARSE)
def test_sparse_direct_solvers_keep_their_analysis_while_the_pattern_and_free_dofs_stay(swelling_cube, name):
    """A new tangent of the same pattern is factorised on the kept analysis (and solves to
    1e-12); the factorisation it replaced refuses to solve; other free DOFs get a new analysis."""
    problem = swelling_cube("direct")
    run(problem, steps=1)
    K, r, free = tangent_of_the_next_step(problem)
    mask = np.array(free, dtype=bool)
    solver = direct.Direct(name)
    first = solver.factor(K, free)
    analysis = solver.analysis[0]
    K.AsVector().FV().NumPy()[:] *= np.linspace(1.0, 2.0, len(K.AsVector()))  # new values, same pattern
    second = solver.factor(K, free)
    assert solver.analysis[0] is analysis
    x = r.CreateVector()
    x.data = second * r
    assert relative_residual(K, x, r, free) <= 1e-12
    with pytest.raises(RuntimeError, match="replaced by a later one"):
        x.data = first * r
    fewer = ng.BitArray(free)
    fewer.Clear(int(np.flatnonzero(mask)[0]))
    solver.factor(K, fewer)
    assert solver.analysis[0] is not analysis


@needs_mumps
def test_the_dense_lu_of_a_small_tangent_solves_it_as_mumps_does(swelling_cube):
    """The default direct solver's dense LU (here of the whole free block) leaves a relative
    residual below 1e-12 and agrees with MUMPS to 1e-10, zero on the fixed DOFs; it refuses to
    solve once replaced, and a singular tangent is a LinearSolverFailure."""
    problem = swelling_cube("direct", membrane=True)
    run(problem, steps=1)
    K, r, free = tangent_of_the_next_step(problem)
    mask = np.array(free, dtype=bool)
    dense = direct.Direct()
    dense.dense_max_dofs = int(mask.sum())
    x, y = r.CreateVector(), r.CreateVector()
    first = dense.factor(K, free)
    x.data = first * r
    y.data = direct.Direct("mumps").factor(K, free) * r
    a, b = x.FV().NumPy(), y.FV().NumPy()
    assert relative_residual(K, x, r, free) <= 1e-12
    assert np.all(a[~mask] == 0) and np.abs(a - b).max() <= 1e-10 * np.abs(b).max()
    dense.factor(K, free)
    with pytest.raises(RuntimeError, match="replaced by a later one"):
        x.data = first * r
    n = 4
    singular = ng.la.SparseMatrixd.CreateFromCOO([0, 1, 2], [0, 1, 2], [1.0, 2.0, 3.0], n, n)  # row 3 empty
    everything = ng.BitArray(n)
    everything.Set()
    with pytest.raises(direct.LinearSolverFailure, match="singular tangent"):
        direct.Direct().factor(singular, everything)


@pytest.mark.skipif(not INSTALLED["pardiso"], reason="pardiso is not installed")
def test_the_default_direct_solver_takes_pardiso_for_small_tangents_and_the_dense_lu_without_it(swelling_cube,
                                                                                               monkeypatch):
    """Up to PARDISO_MAX_DOFS free DOFs the default takes PARDISO (here the coated cube's tangent,
    solved as UMFPACK solves it), above them its sparse default; without PARDISO the dense LU takes
    those up to DENSE_MAX_DOFS."""
    problem = swelling_cube("direct", membrane=True)
    run(problem, steps=1)
    K, r, free = tangent_of_the_next_step(problem)
    assert np.array(free, dtype=bool).sum() <= direct.PARDISO_MAX_DOFS
    solver = direct.Direct()
    solver.factor(K, free)
    assert type(solver.analysis[0]).__name__ == "PardisoSolver"
    assert_solves_alike(None, K, r, free)
    assert direct.small_factorisation() == ("pardiso", direct.PARDISO_MAX_DOFS, 0)
    assert direct.small_factorisation("mumps") == (None, 0, 0)
    monkeypatch.setattr(direct, "pardiso_installed", lambda: False)
    assert direct.small_factorisation() == ("dense LU", 0, direct.DENSE_MAX_DOFS)
    assert (direct.Direct().pardiso_max_dofs, direct.Direct().dense_max_dofs) == (0, direct.DENSE_MAX_DOFS)


def test_newtons_one_blas_thread_holds_for_every_blas_loaded_by_then(monkeypatch):
    """Without PARDISO the default direct solver loads scipy's linear algebra (its dense LU) when it
    is made, so the limit of Newton's solves (``direct.blas_threads(1)``) holds for scipy's BLAS as
    for NGSolve's: a controller made before a library was loaded would not limit it."""
    from threadpoolctl import threadpool_info

    monkeypatch.setattr(direct, "pardiso_installed", lambda: False)
    direct.Direct()
    with direct.blas_threads(1):
        blas = [lib for lib in threadpool_info() if lib["user_api"] == "blas"]
        assert any("scipy" in lib["filepath"] for lib in blas)
        assert all(lib["num_threads"] == 1 for lib in blas), blas


def test_the_default_direct_solver_is_mumps_else_pardiso_else_umfpack_and_a_missing_one_a_clear_error(
        monkeypatch):
    for mumps, pardiso, expected in ((True, True, "mumps"), (False, True, "pardiso"), (False, False, "umfpack")):
        monkeypatch.setattr(direct, "mumps_installed", lambda mumps=mumps: mumps)
        monkeypatch.setattr(direct, "pardiso_installed", lambda pardiso=pardiso: pardiso)
        assert direct.Direct().inverse == expected
    with pytest.raises(ConfigError, match=r"python-mumps: pip install 'gelsurf\[mumps\]'"):
        direct.Direct("mumps")
    with pytest.raises(ConfigError, match=r"py-mkl-pardiso: pip install 'gelsurf\[pardiso\]'"):
        direct.Direct("pardiso")


def test_iterative_solve_of_one_tangent_matches_the_factorisation(swelling_cube):
    """One tangent of the coated cube: GMRES with the block preconditioner solves K x = r to
    its relative tolerance (its residual; compared with the direct solve, each field within 1e-5 of its largest
    value)."""
    problem = swelling_cube("direct", membrane=True)
    run(problem, steps=1)
    iterative = solvers.Iterative(problem)
    K, r, free = tangent_of_the_next_step(problem)
    exact, approx = r.CreateVector(), r.CreateVector()
    exact.data = direct.Direct().factor(K, free) * r
    approx.data = iterative.factor(K, free) * r
    x, y = exact.FV().NumPy(), approx.FV().NumPy()
    offsets = np.cumsum([0] + [c.ndof for c in problem.space.components])
    errors = [np.abs(x[a:b] - y[a:b]).max() / np.abs(x[a:b]).max() for a, b in zip(offsets[:-1], offsets[1:])]
    residual = r.CreateVector()
    residual.data = r - problem.form.mat * approx
    relative = np.abs(residual.FV().NumPy()[np.array(free)]).max() / np.abs(r.FV().NumPy()[np.array(free)]).max()
    assert relative < 1e-8
    assert max(errors) < 1e-5  # each field to its own scale: the tolerance is on the preconditioned residual
    assert iterative.fallbacks == 0 and 0 < iterative.iterations[0] < iterative.maxiter


def test_auxiliary_elasticity_on_p1_is_its_p2_form_on_the_vertex_functions(swelling_cube):
    """NGSolve's hierarchical P2 basis holds the P1 hat functions as its vertex functions, so the
    iterative path's auxiliary elasticity assembled on P1 equals P^T A P, A on the displacement's P2
    space and P the P1 -> P2 interpolation, to round-off: a P1 coarse problem of it (as in
    benchmarks/u_block_amg.py) is the Galerkin one."""
    problem = swelling_cube("direct")
    iterative = solvers.Iterative(problem)
    V1 = ng.VectorH1(problem.mesh, order=1)
    fine, coarse = iterative.auxiliary_elasticity(symmetric=False), iterative.auxiliary_elasticity(space=V1)
    fine.Assemble()
    coarse.Assemble()
    P = ng.ConvertOperator(V1, problem.space.components[0])
    x, galerkin, assembled = coarse.mat.CreateColVector(), coarse.mat.CreateColVector(), coarse.mat.CreateColVector()
    x.FV().NumPy()[:] = np.random.default_rng(0).standard_normal(V1.ndof)
    galerkin.data = P.T @ fine.mat @ P * x
    assembled.data = coarse.mat * x
    a, b = galerkin.FV().NumPy(), assembled.FV().NumPy()
    assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max() and np.abs(b).max() > 0


def test_auto_chooses_by_size_and_dimension(swelling_cube):
    n = solvers.AUTO_MIN_DOFS
    assert solvers.choose("auto", n - 1) == "direct"
    assert solvers.choose("auto", n) == "iterative"
    assert solvers.choose("auto", 10 * n, dim=2) == "direct"  # axisymmetric sections: always direct
    assert solvers.choose("direct", 10 * n) == "direct"
    assert solvers.choose("iterative", 10) == "iterative"
    m = solvers.AUTO_MIN_DOFS_U_P_MU  # u-p-mu's iterative path pays from a larger size on
    assert m > n and solvers.choose("auto", m - 1, formulation="u-p-mu") == "direct"
    assert solvers.choose("auto", m, formulation="u-p-mu") == "iterative"
    # the default is "auto", and every test problem is far below the threshold: direct
    assert solvers.check(None) == "auto"
    assert isinstance(swelling_cube(None).linear_solver, direct.Direct)


def test_a_problem_without_a_solver_takes_auto(swelling_cube, monkeypatch):
    monkeypatch.setattr(solvers, "AUTO_MIN_DOFS", 1)  # "auto" is then iterative for every 3-D problem
    monkeypatch.setattr(solvers, "AUTO_MIN_DOFS_U_P_MU", 1)
    assert isinstance(swelling_cube(None).linear_solver, solvers.Iterative)
    assert isinstance(swelling_cube(None, formulation="u-p-mu").linear_solver, BlockAMG)
    # u-p-mu's block preconditioner does not take membranes: "auto" factorises, "iterative" is refused
    assert isinstance(swelling_cube(None, membrane=True, formulation="u-p-mu").linear_solver, direct.Direct)
    with pytest.raises(ConfigError, match="'u-p-mu' is built for a body without membranes"):
        swelling_cube("iterative", membrane=True, formulation="u-p-mu")
    assert isinstance(swelling_cube("direct").linear_solver, direct.Direct)


def test_bad_solver_name_is_a_clear_error(swelling_cube, monkeypatch, capsys):
    with pytest.raises(ConfigError, match="solver = 'fast' is not one of 'auto', 'direct', 'iterative'"):
        swelling_cube("fast")
    assert main(["run", "free-swelling", "--solver", "fast", "--help-config"]) == 2
    err = capsys.readouterr().err
    assert "gelsurf: error:" in err and "--solver" in err and "'fast'" in err


def test_cli_flag_is_the_run_options_solver(monkeypatch):
    seen = []
    monkeypatch.setattr(runner, "run", lambda scenario, raw, folder, options:
                        seen.append(solvers.check(options.solver)))
    assert build_parser().parse_args(["run", "free-swelling", "--solver", "iterative"]).solver == "iterative"
    assert main(["run", "free-swelling", "--solver", "iterative"]) == 0
    assert main(["run", "free-swelling"]) == 0
    assert seen == ["iterative", "auto"]


def test_petsc_mumps_without_petsc_is_one_clear_error_before_any_run(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(solvers, "petsc_bridge", lambda: None)
    with pytest.raises(ConfigError, match="solver 'petsc-mumps' needs PETSc's petsc4py and ngspetsc"):
        solvers.choose("petsc-mumps", 10)
    out = tmp_path / "run"
    assert main(["run", "free-swelling", "--solver", "petsc-mumps", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("gelsurf: error:") == 1 and "docs/mpi.md" in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.skipif(direct.mumps_module() is None, reason="python-mumps is not installed")
def test_mumps_factorises_on_the_task_managers_threads_from_the_threshold_on(monkeypatch):
    """The BLAS threads MUMPS factorises on: the TaskManager's from BLAS_THREADS_MIN_DOFS free DOFs on,
    one below it and outside a TaskManager (Newton's rule)."""
    def blas():
        return max(lib["num_threads"] for lib in direct.blas_controller().info() if lib["user_api"] == "blas")

    with direct.blas_threads(2):
        if blas() < 2:
            pytest.skip("BLAS runs on one thread only here (one core, or OPENBLAS_NUM_THREADS=1)")
    seen = []

    class Context:  # records the BLAS threads at the factorisation
        def analyze(self, A, ordering):
            pass

        def factor(self, A, reuse_analysis):
            seen.append(blas())

    monkeypatch.setattr(direct, "mumps_module", lambda: type("mumps", (), {"Context": Context}))

    def factor(n):
        diagonal = ng.la.SparseMatrixd.CreateFromCOO(list(range(n)), list(range(n)), [1.0] * n, n, n)
        free = ng.BitArray(n)
        free.Set()
        direct.Direct("mumps").factor(diagonal, free)

    threads = ng.GetNumThreads()
    ng.SetNumThreads(2)
    try:
        with direct.blas_threads(1):  # as inside Newton
            with ng.TaskManager():
                factor(direct.BLAS_THREADS_MIN_DOFS)
                factor(direct.BLAS_THREADS_MIN_DOFS - 1)
            factor(direct.BLAS_THREADS_MIN_DOFS)
    finally:
        ng.SetNumThreads(threads)
    assert seen == [2, 1, 1]


def test_u_p_mu_iterative_path_gives_the_direct_solution_on_an_axisymmetric_section(disk):
    """A disk's axisymmetric half-section in u–p–mu, three steps: the block preconditioner, given
    the plane's translations and rotation as near-null vectors (of which only the axial
    translation is a mode of the axisymmetric strain), converges without a fallback and reaches
    the direct path's states."""
    bath = Exponential(MU0, MU0 / 2, 0.3 * TAU)
    problems = [disk(bath, radius=4e-4, thickness=2e-4, maxh=6e-5, solver=solver, formulation="u-p-mu")
                for solver in ("direct", "iterative")]
    assert isinstance(problems[1].linear_solver, BlockAMG)
    for a, b in zip(*map(run, problems)):
        assert np.abs(a - b).max() <= 1e-6 * np.abs(a).max()
    linear = problems[1].linear_solver
    assert linear.iterations and linear.fallbacks == 0 and max(linear.iterations) < linear.maxiter
