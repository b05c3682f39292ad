"""The peer benchmark's cube (benchmarks/gel2_cube.py) on small meshes: the nearly dry
reference state is in equilibrium with the bath's mu0, the solvent is conserved while the
cube swells from phi0 = 0.999, and the long-time limit is the free-swelling state of
`eq:chemeq2` in pure solvent."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import ngsolve as ng
import numpy as np
import pytest

from gelsurf import newton

_spec = importlib.util.spec_from_file_location(
    "gel2_cube", Path(__file__).resolve().parents[1] / "benchmarks" / "gel2_cube.py")
gel2 = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(gel2)


def test_reference_state_is_in_equilibrium_with_the_bath():
    """mu_initial = mu_e(0) = bath_potential(lambda_o), and the reference state is stress
    free: the peer's start (phi0 = 0.999, stress free) in gelsurf's variables."""
    p = gel2.problem(boxes=2)
    assert (p.mesh.ne, p.mesh.nv) == (6 * 2**3, 3**3)  # 6 tets per box, as the peer's
    bath = next(bc for bc in p.bcs if hasattr(bc, "mu_e"))
    assert p.mu_initial == pytest.approx(float(bath.mu_e(0.0)), rel=1e-14)
    sigma = p.cauchy_stress()
    # measured 3e-10 Pa = 3e-16 G: the round-off of p = (mu - dpsi/dc)/Omega, a difference
    # of numbers of order RT/Omega ln(1 - phi0) = 1.7e8 Pa
    assert p.integrate(ng.sqrt(ng.InnerProduct(sigma, sigma))) / p.volume() < 1e-9 * gel2.G


def test_solvent_is_conserved_while_swelling_from_nearly_dry():
    """The first 1000 s (five 200 s steps) of the benchmark on 2 x 2 x 2 boxes: the change of
    total solvent equals the summed bath inflow (measured relative mismatch 3e-13), and the
    volume follows the swelling constraint `eq:swellingconstr`."""
    p = gel2.problem(boxes=2)
    n0, v0 = p.total_solvent(), p.volume()
    inflow = []
    gel2.swell(p, t_end=1000.0, on_step=lambda q: inflow.append(q.last_inflow))
    uptake = p.total_solvent() - n0
    assert p.volume() / v0 > 1.2  # a real uptake (measured 1.294)
    assert min(inflow) > 0
    assert uptake == pytest.approx(sum(inflow), rel=1e-9, abs=0)
    assert p.volume() - v0 == pytest.approx(gel2.OMEGA * uptake, rel=1e-10, abs=0)


def test_long_time_limit_is_free_swelling_in_pure_solvent():
    """A cube 10 times smaller (diffusion time L^2/D = 12.5 s against the bath's 400 s)
    follows the bath quasi-statically: after 3 h (mu_e = mu0 exp(-27)) it is the homogeneous
    free-swelling state of `eq:chemeq2` with mu_e = 0, V/L^3 = 4.4669 (measured relative
    errors 2.5e-10 in V, 8e-11 in the corner stretch: Newton's tolerance)."""
    side = gel2.SIDE / 10
    p = gel2.problem(boxes=2, side=side)
    _, history = gel2.swell(p, side=side)
    stretch = gel2.equilibrium_volume_ratio() ** (1 / 3)
    assert history["volume_ratio"][-1] == pytest.approx(stretch**3, rel=1e-8)
    assert history["corner_stretch"][-1] == pytest.approx(stretch, rel=1e-8)


@pytest.mark.slow  # the peer's cube, twice
def test_after_futile_refreshes_the_peers_cube_factorises_less_for_the_same_histories(monkeypatch):
    """The peer's cube (benchmarks/gel2_cube.py, its equations) on 3^3 boxes over 3 h: in the
    smooth late phase a refresh gives the chord's |du.r| to 5 %, step after step.  Kept
    chords there take fewer factorisations (measured 80 against 88) for the same histories:
    both runs stop within Newton's tolerance (1e-4 in strain) of one discrete solution
    (measured: V/L^3 and the corner stretch agree to 7.6e-7)."""
    def run():
        p = gel2.problem(boxes=3, tolerance=1e-4, peer_model=True)
        _, history = gel2.swell(p)
        return p, gel2.at_report_times(history)

    p, history = run()
    streak = newton.FUTILE_STREAK
    monkeypatch.setattr(newton, "FUTILE_STREAK", 10**9)  # the strict rule alone
    strict, strict_history = run()
    assert strict.tangent.futile_refreshes >= streak  # its last refreshes were futile
    assert p.linear_solver.factorisations < strict.linear_solver.factorisations
    for key in ("volume_ratio", "corner_stretch"):
        assert np.allclose(history[key], strict_history[key], rtol=1e-5, atol=0)


def test_a_step_that_fails_from_a_reused_tangent_is_the_step_from_a_fresh_one(monkeypatch):
    """GelProblem.solve: the first attempt from a reused tangent fails here after one iteration
    (a stand-in for a divergence); the step solved again from its start with a fresh tangent
    is, bit for bit, the step of a problem that had no tangent to reuse."""
    from gelsurf import problem as problem_module

    def step(drop_tangent):
        p = gel2.problem(boxes=2, tolerance=1e-4, peer_model=True)
        p.advance(50.0)
        if drop_tangent:
            p.tangent.solver = None
        p.advance(50.0)
        return p.state.vec.FV().NumPy().copy()

    fresh = step(drop_tangent=True)
    real = problem_module.newton
    attempts = []

    def first_attempt_fails(*args, divergence=None, **kwargs):
        attempts.append(divergence)
        return real(*args, divergence=divergence, **kwargs, **({"max_iterations": 1} if divergence else {}))

    monkeypatch.setattr(problem_module, "newton", first_attempt_fails)
    retried = step(drop_tangent=False)
    assert attempts[-2:] == [newton.DIVERGENCE, None]
    assert np.array_equal(retried, fresh)
