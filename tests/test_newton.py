"""Newton's choice between a reused and a fresh tangent (gelsurf.newton), on arctan(u) = b
over a square, whose Newton iteration is the scalar one for a constant u (every row of the
tangent is the residual's row times 1/(1 + u^2)): at b = 0 it converges from |u0| < 1.39."""

import math

import ngsolve as ng
import pytest
from netgen.geom2d import unit_square

from gelsurf import newton
from gelsurf.newton import Tangent, keeps_tangent


@pytest.fixture(scope="module")
def mesh():
    return ng.Mesh(unit_square.GenerateMesh(maxh=0.25))


def arctan_problem(mesh, b):
    space = ng.H1(mesh, order=1)
    u, v = space.TnT()
    target = ng.Parameter(b)
    form = ng.BilinearForm(space)
    form += (ng.atan(u) - target) * v * ng.dx
    state = ng.GridFunction(space)
    return form, state, target


def solve(form, state, tangent, **options):
    return newton.newton(form, state, state.space.FreeDofs(), admissible=lambda: (True, ""),
                         tolerance=1e-24, tangent=tangent, **options)


def test_a_converging_solve_reaches_the_root(mesh):
    form, state, _ = arctan_problem(mesh, 0.0)
    state.Set(1.3)  # inside the basin (|u0| < 1.39): |du.r| falls at every iteration
    solve(form, state, Tangent())
    assert max(abs(x) for x in state.vec.FV().NumPy()) < 1e-12


def test_slowly_changing_data_reuse_one_tangent_and_reach_each_root(mesh):
    form, state, target = arctan_problem(mesh, 0.5)
    tangent = Tangent()
    solve(form, state, tangent)
    first, iterations = tangent.assemblies, 0
    for b in (0.5001, 0.5002, 0.5003):
        target.Set(b)
        iterations += solve(form, state, tangent)
        assert max(abs(x - math.tan(b)) for x in state.vec.FV().NumPy()) < 1e-11
    assert tangent.assemblies - first < iterations  # chord iterations on a kept tangent


def test_a_chord_is_kept_by_its_rate_and_after_futile_refreshes_by_what_it_still_needs():
    tolerance, streak = 1.56e-10, newton.FUTILE_STREAK  # the peer's 10^3 cube (J)
    assert keeps_tangent(1.0, None, tolerance)  # a solve's first iteration takes the last tangent
    assert not keeps_tangent(math.nan, None, tolerance)
    assert keeps_tangent(1e-7, 1e-4, tolerance)  # 1000x
    # the cube at 4 000 s: the reused tangent shrank |du.r| 72x; two more iterations at that rate
    assert not keeps_tangent(1.28e-6, 9.25e-5, tolerance)
    assert not keeps_tangent(1.28e-6, 9.25e-5, tolerance, streak - 1)
    assert keeps_tangent(1.28e-6, 9.25e-5, tolerance, streak)  # a refresh there did not pay, thrice
    assert not keeps_tangent(0.215, 7.14e-6, tolerance, streak)  # a rise
    assert not keeps_tangent(2e-5, 1e-4, tolerance, streak)  # 5x: slower than CHORD_CONTRACTION
    assert keeps_tangent(1e-11, 1e-10, tolerance, streak)  # converged at 10x
    # 20x per iteration from 1 J to 1e-30 J takes 23 iterations, more than a refresh costs
    assert not keeps_tangent(1.0, 20.0, 1e-30, streak)
    assert keeps_tangent(1.0, 20.0, 20.0 ** -newton.REFRESH_COST, streak)
    # a correction already below the tolerance is taken while the chord contracts at all
    assert keeps_tangent(0.5 * tolerance, 0.6 * tolerance, tolerance)
    assert not keeps_tangent(0.5 * tolerance, 0.4 * tolerance, tolerance)  # a rise


def test_with_divergence_a_solve_gives_up_at_the_first_fresh_rise_and_restores_its_start(mesh):
    form, state, _ = arctan_problem(mesh, 0.0)
    state.Set(1.6)  # scalar Newton: 1.6, -2.00, 3.55, -20.6, ...; |du.r| 3.6, 6.2, 22.9, ...
    start, tangent = state.vec.FV().NumPy().copy(), Tangent()
    with pytest.raises(newton.NewtonFailure, match="diverging"):
        solve(form, state, tangent, divergence=2.0)
    assert tangent.assemblies == 3  # of 25 iterations allowed: it rose 1.7x, then 3.7x
    assert (state.vec.FV().NumPy() == start).all()
