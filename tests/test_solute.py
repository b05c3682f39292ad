"""A transported solute (a drug) released through the membrane (docs/theory.md#solutes, `eq:drugflux`).

The solute obeys c_t = D Lap c in the reference configuration, no flux except on S, where
-D grad c . m = k (J_s delta)^n (c - c_ext).  On a laterally confined slab [0, L] with S
the face x = L this is Crank's plane sheet with surface evaporation (Biot number
Bi = k (J_s delta)^n L / D), whose released fraction is

    M_t/M_inf = 1 - sum_n 2 Bi^2 exp(-beta_n^2 D t/L^2) / (beta_n^2 (beta_n^2 + Bi^2 + Bi)),
    beta_n tan beta_n = Bi.

The gel is held exactly at rest (a Bath at the reference potential MU0, same gel in the
membrane: J_s delta = 1) or at a uniform swollen membrane state (everything clamped, a Bath
at MU0 + 10 J/mol: J_s = 1, delta from `eq:constmusurf`).  Conservation is checked while
the membrane swells under a ramped bath.
"""

import functools
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from gelsurf import flory_rehner as fr
from gelsurf import solute as solute_module
from gelsurf.body import BodyMaterial
from gelsurf.boundary import Bath, Clamp, Symmetry
from gelsurf.equilibrium import bath_potential
from gelsurf.errors import ConfigError
from gelsurf.geometry import structured_box
from gelsurf.history import Constant, Exponential
from gelsurf.membrane import Membrane
from gelsurf.problem import GelProblem
from gelsurf.solute import Solute
from gelsurf.stepping import StepControl, integrate

G, CHI, LO, OMEGA, T, D = 1e4, 0.2, 1.5, 6e-5, 298.0, 1e-9
BODY = BodyMaterial(G=G, lambda_o=LO, D=D, chi=CHI)
MU0 = bath_potential(LO, G=G, chi=CHI, omega=OMEGA, T=T)
H_S = 1e-6
L, D_SOLUTE = 1e-3, 1e-9
TAU = L**2 / D_SOLUTE  # 1000 s
BI = 2.0
K = BI * D_SOLUTE / L
ROLLERS = [Symmetry("xmin", "x"), Symmetry("ymin", "y"), Symmetry("ymax", "y"),
           Symmetry("zmin", "z"), Symmetry("zmax", "z")]
SAMPLES = np.array([0.1, 0.25, 0.5, 1.0])  # sample times / TAU


def same_gel_membrane(region="xmax"):
    return Membrane(region, Gs=G, lambda_so=LO, h=H_S, Ds=D, chi_s=CHI)


def slab(bcs, solute, nx=4):
    """The laterally confined slab [0, L] x [0, L/20]^2 with S = xmax."""
    return GelProblem(structured_box(L, L / 20, L / 20, nx, 1, 1), BODY, bcs, membrane=same_gel_membrane(),
                      solutes=[solute])


def released_history(problem, steps, t_end=TAU):
    """Released fraction 1 - M(t)/M(0) after each of ``steps`` equal steps up to ``t_end``."""
    solute = problem.solutes[0]
    m0 = solute.amount()
    out = []
    for _ in range(steps):
        problem.advance(t_end / steps)
        out.append(1 - solute.amount() / m0)
    return np.array(out)


def at_samples(history, steps):
    """The entries of an equal-step history at the times SAMPLES * TAU."""
    index = np.rint(SAMPLES * steps).astype(int) - 1
    assert np.allclose((index + 1) / steps, SAMPLES)
    return history[index]


def crank_release(t, bi, terms=80):
    """Crank's released fraction of a plane sheet with surface evaporation (see module doc)."""
    beta = np.array([brentq(lambda b: b * math.tan(b) - bi, (n - 1) * math.pi + 1e-12, (n - 0.5) * math.pi - 1e-12,
                            xtol=1e-15) for n in range(1, terms + 1)])
    t = np.atleast_1d(np.asarray(t, dtype=float))[:, None]
    weights = 2 * bi**2 / (beta**2 * (beta**2 + bi**2 + bi))
    return 1 - np.sum(weights * np.exp(-(beta**2) * D_SOLUTE * t / L**2), axis=1)


@functools.lru_cache(maxsize=None)
def rest_run(nx, steps):
    """Released fractions of the slab at rest (Bath at MU0), Bi = 2, on [0, TAU]; also
    J_s delta on S after the run and the initial amount."""
    problem = slab(ROLLERS + [Bath("xmax", Constant(MU0))], Solute(D=D_SOLUTE, k=K, n=10.0, initial=2.0), nx=nx)
    m0 = problem.solutes[0].amount()
    history = released_history(problem, steps)
    js_delta = problem.sampler.at_surface_points(problem.area_stretch() * problem.thickness_stretch())
    return history, js_delta, m0


def test_release_from_a_slab_at_rest_converges_to_crank():
    """Slab at rest (J_s delta = 1 to 3e-15), Bi = 2, initial c = 2 (M(0) = 2 V to 2e-14):
    released fraction at t/TAU = 0.1, 0.25, 0.5, 1 against Crank's series.  Time (P2 on 4
    cells, dt = TAU/20, /40, /80): backward-Euler errors 6.1e-3..9.9e-3, 3.2e-3..5.0e-3,
    1.6e-3..2.5e-3, observed orders 0.93-0.99; the Richardson value 2 M(dt/2) - M(dt) of
    the two finest runs agrees to 7.9e-5 (3.0e-4 for the coarser pair: second order).
    Space (dt = TAU/10; 1, 2, 4 cells against 8): deviations 1.4e-3, 1.6e-4, 1.0e-5, orders
    3.2 and 3.9, so the mesh error in the time study is ~1e-5."""
    exact = crank_release(SAMPLES * TAU, BI)
    errors = {}
    for steps in (20, 40, 80):
        history, js_delta, m0 = rest_run(4, steps)
        np.testing.assert_allclose(js_delta, 1.0, atol=1e-12)
        assert m0 == pytest.approx(2.0 * L**3 / 400, rel=1e-12, abs=0)
        errors[steps] = at_samples(history, steps) - exact
    orders = [np.log2(np.abs(errors[n] / errors[2 * n])) for n in (20, 40)]
    assert np.all((np.array(orders) > 0.85) & (np.array(orders) < 1.1)), orders
    assert np.max(np.abs(errors[80])) < 3e-3, errors[80]
    richardson = {n: 2 * errors[2 * n] - errors[n] for n in (20, 40)}
    assert np.max(np.abs(richardson[40])) < 2e-4, richardson
    assert np.max(np.abs(richardson[20])) > 2.5 * np.max(np.abs(richardson[40])), richardson

    finest = rest_run(8, 10)[0]
    deviation = [np.max(np.abs(rest_run(nx, 10)[0] - finest)) for nx in (1, 2, 4)]
    space_orders = np.log2(np.array(deviation[:-1]) / np.array(deviation[1:]))
    assert np.all(space_orders > 2.5), (deviation, space_orders)
    assert deviation[-1] < 3e-5, deviation


def _swelling_slab_run(with_solute):
    """The confined slab with its bath ramped from MU0 to MU0 + 10 J/mol (time scale 0.2
    TAU): delta on S (J_s ~ 1) and so the permeability change every step."""
    solute = Solute(D=D_SOLUTE, k=K, n=10.0, initial=1.0, c_ext=0.3)
    problem = GelProblem(structured_box(L, L / 20, L / 20, 4, 1, 1), BODY,
                         ROLLERS + [Bath("xmax", Exponential(MU0, MU0 + 10.0, 0.2 * TAU))],
                         membrane=same_gel_membrane(), solutes=[solute] if with_solute else [])
    record = {"dt": [], "rate": [], "permeability": []}
    last = [0.0]

    def on_step(p):
        record["dt"].append(p.time - last[0])
        last[0] = p.time
        if with_solute:
            record["rate"].append(p.solutes[0].release_rate())
            record["permeability"].append(p.sampler.at_surface_points(p.solutes[0].permeability))

    m0 = problem.solutes[0].amount() if with_solute else None
    integrate(problem, TAU, StepControl(dt_initial=0.01 * TAU, dt_max=0.05 * TAU, growth=1.5), on_step=on_step)
    return problem, m0, record


def test_released_amount_is_the_sum_of_the_release_rates_and_the_gel_is_unaffected():
    """Backward Euler conserves the solute exactly: with the permeability changing every
    step (k (J_s delta)^10 from 1.02 k to 1.61 k; uniform on S to 1.7e-5, J_s = 1 to 1.5e-4),
    c_ext = 0.3, steps growing from TAU/100 to TAU/20 and then 15 equal steps (so a stale
    factorisation would show), M(0) - M(t) (53 % released) = sum dt release_rate() after
    each step: measured 7.6e-14 relative.  The gel's state is the same with and without
    the solute (one-way coupling; measured difference exactly 0)."""
    problem, m0, record = _swelling_slab_run(True)
    dt, rate = np.array(record["dt"]), np.array(record["rate"])
    permeability = np.array(record["permeability"])
    # the factorisation must be redone for a new dt, and for a new permeability at the same dt
    assert dt.max() > 2 * dt.min()
    same_dt = np.flatnonzero(dt[1:] == dt[:-1]) + 1
    assert len(same_dt) > 10
    assert np.min(permeability[same_dt].mean(axis=1) / permeability[same_dt - 1].mean(axis=1)) > 1.0001
    assert permeability[-1].mean() > 1.5 * permeability[0].mean()
    assert np.all(np.ptp(permeability, axis=1) < 1e-4 * permeability.mean(axis=1))  # nearly uniform on S
    released = m0 - problem.solutes[0].amount()
    assert released > 0.3 * m0
    assert np.sum(dt * rate) == pytest.approx(released, rel=1e-10, abs=0)

    bare, _, bare_record = _swelling_slab_run(False)
    np.testing.assert_array_equal(bare_record["dt"], record["dt"])
    np.testing.assert_array_equal(bare.state.vec.FV().NumPy(), problem.state.vec.FV().NumPy())


def test_cg_preconditioned_by_an_old_factorisation_equals_refactorising(monkeypatch):
    """The swelling slab (a new permeability every step, new dt's): solving each changed
    matrix by CG preconditioned with the last factorisation gives the concentrations of
    factorising every changed matrix (CG_MAX_ITERATIONS = 0) to 1e-12 of max |c|, with
    far fewer factorisations (measured: 6 instead of 23; difference 8.8e-15)."""
    counts, fields = [], []
    for max_iterations in (solute_module.CG_MAX_ITERATIONS, 0):
        monkeypatch.setattr(solute_module, "CG_MAX_ITERATIONS", max_iterations)
        problem = _swelling_slab_run(True)[0]
        counts.append(problem.solutes[0].factorisations)
        fields.append(problem.solutes[0].c.vec.FV().NumPy().copy())
    with_cg, refactorising = counts
    assert refactorising > 10 and with_cg <= refactorising / 3, counts
    np.testing.assert_allclose(fields[0], fields[1], rtol=0, atol=1e-12 * np.max(np.abs(fields[1])))


def test_release_rate_is_the_discrete_outflow_when_the_permeability_varies_on_s(coated_cube):
    """A coated corner cube (S = xmax|ymax|zmax) swelling non-uniformly (J_s delta 1.2318 to
    1.2326 along S at t = 300 s): conservation to 1e-10 as in the uniform case.  Measured
    with release_rate(): -2.9e-9 relative over the run (per step up to -4.1e-9 of that
    step's release); with the same integral at order 4 (the bilinear form's rule): 2e-15."""
    side = 2e-4
    d_solute = 1e-11
    problem = coated_cube(Exponential(MU0, MU0 / 2, 200.0), coat={"Gs": G}, side=side,
                          solutes=[Solute(D=d_solute, k=2 * d_solute / side, n=10.0, c_ext=0.2)])
    solute = problem.solutes[0]
    m0, outflow, last = solute.amount(), [], [0.0]

    def on_step(p):
        outflow.append((p.time - last[0]) * solute.release_rate())
        last[0] = p.time

    integrate(problem, 300.0, StepControl(dt_initial=6.0, growth=1.5), on_step=on_step)
    outflow = sum(outflow)
    js_delta = problem.sampler.at_surface_points(problem.area_stretch() * problem.thickness_stretch())
    assert np.ptp(js_delta) > 1e-5
    assert outflow == pytest.approx(m0 - solute.amount(), rel=1e-10, abs=0)


DMU = 10.0
PROPS = dict(Gs=G, chi_s=CHI, lambda_so=LO, h=H_S, omega=OMEGA, T=T)
DELTA = brentq(lambda d: fr.membrane_chemical_potential(d, 1.0, **PROPS) - (MU0 + DMU), 0.5, 3.0, xtol=1e-15)


def swollen_run(n, steps):
    """The slab clamped on every face with a Bath at MU0 + DMU on S: after the first gel
    step J_s = 1 and delta = DELTA (`eq:constmusurf`) on S, for good."""
    problem = slab([Clamp("xmin|xmax|ymin|ymax|zmin|zmax"), Bath("xmax", Constant(MU0 + DMU))],
                   Solute(D=D_SOLUTE, k=K, n=n, initial=2.0))
    history = released_history(problem, steps)
    js_delta = problem.sampler.at_surface_points(problem.area_stretch() * problem.thickness_stretch())
    permeability = problem.sampler.at_surface_points(problem.solutes[0].permeability)
    return history, js_delta, permeability


def test_permeability_follows_the_membrane_swelling():
    """Swollen membrane, J_s delta = 1.0489 on S (the exact delta of `eq:constmusurf` at
    J_s = 1 to 2e-15; permeability = k (J_s delta)^10 to 2e-14): with n = 10 the release
    follows Crank's curve for Bi_eff = Bi (J_s delta)^10 = 3.224 (Richardson value of
    dt = TAU/40, /80: measured error 1.3e-4 at t = 0.1 TAU, <= 4.6e-5 later; the same
    discretisation at Bi = 2 erred by 7.9e-5), not that for Bi = 2 (0.044-0.089 above it);
    with n = 0 the release is that of the gel at rest (measured 6e-15)."""
    history40, js_delta, permeability = swollen_run(10.0, 40)
    assert abs(DELTA - 1) > 0.04
    np.testing.assert_allclose(js_delta, DELTA, rtol=1e-9)
    measured = float(np.mean(js_delta))
    np.testing.assert_allclose(permeability, K * measured**10, rtol=1e-12)
    history80 = swollen_run(10.0, 80)[0]
    richardson = 2 * at_samples(history80, 80) - at_samples(history40, 40)
    bi_eff = BI * measured**10
    error = richardson - crank_release(SAMPLES * TAU, bi_eff)
    assert np.max(np.abs(error)) < 3e-4, error
    assert np.min(richardson - crank_release(SAMPLES * TAU, BI)) > 0.03

    unswollen, _, permeability0 = swollen_run(0.0, 20)
    np.testing.assert_allclose(permeability0, K, rtol=1e-14)
    np.testing.assert_allclose(unswollen, rest_run(4, 20)[0], rtol=0, atol=1e-12)


def test_bad_solute_input_is_named():
    """D <= 0 (or not finite), k < 0 and a non-finite c_ext raise ConfigError naming the key;
    k = 0 is accepted; solutes on a problem without a membrane raise ConfigError."""
    for bad in (0.0, -1e-9, float("nan")):
        with pytest.raises(ConfigError, match=r"solute\.D"):
            Solute(D=bad, k=K)
    with pytest.raises(ConfigError, match=r"solute\.k"):
        Solute(D=D_SOLUTE, k=-1e-6)
    with pytest.raises(ConfigError, match=r"solute\.c_ext"):
        Solute(D=D_SOLUTE, k=K, c_ext=float("inf"))
    Solute(D=D_SOLUTE, k=0.0)  # a closed membrane is allowed
    with pytest.raises(ConfigError, match="membrane"):
        GelProblem(structured_box(L, L / 20, L / 20, 1, 1, 1), BODY, ROLLERS, solutes=[Solute(D=D_SOLUTE, k=K)])


def test_bdf2_release_converges_at_second_order_to_crank():
    """The same slab at rest with the "bdf2" scheme (BE first step): errors against Crank's
    series at t/TAU = 0.25, 0.5, 1 fall at order 2 (measured orders 2.07, 2.00, 2.02 from
    dt = TAU/20 to TAU/40, errors 3.5e-4 and below; mesh error ~1e-5, see above), and BDF2
    with dt = TAU/20 beats backward Euler with TAU/80."""
    samples = np.array([0.25, 0.5, 1.0])
    exact = crank_release(samples * TAU, BI)
    errors = {}
    for steps in (10, 20, 40):
        problem = GelProblem(structured_box(L, L / 20, L / 20, 4, 1, 1), BODY, ROLLERS + [Bath("xmax", Constant(MU0))],
                             membrane=same_gel_membrane(), solutes=[Solute(D=D_SOLUTE, k=K, n=10.0)],
                             solute_scheme="bdf2")
        history = released_history(problem, steps)
        errors[steps] = history[np.rint(samples * steps).astype(int) - 1] - exact
    orders = [np.log2(np.abs(errors[n] / errors[2 * n])) for n in (10, 20)]
    assert np.all(np.array(orders[-1]) > 1.7), (errors, orders)
    euler_80 = at_samples(rest_run(4, 80)[0], 80)[1:] - exact
    assert np.max(np.abs(errors[20])) < np.max(np.abs(euler_80)), (errors[20], euler_80)


def test_unknown_solute_scheme_is_refused():
    with pytest.raises(ConfigError, match="scheme 'rk4'"):
        GelProblem(structured_box(L, L / 20, L / 20, 1, 1, 1), BODY, ROLLERS + [Bath("xmax", Constant(MU0))],
                   membrane=same_gel_membrane(), solutes=[Solute(D=D_SOLUTE, k=K)], solute_scheme="rk4")
