"""Several swelling material surfaces on one body (GelProblem(membrane=[...]), problem.membranes)."""

import ngsolve as ng
import numpy as np
import pytest

from gelsurf.body import BodyMaterial
from gelsurf.boundary import Bath, Symmetry
from gelsurf.equilibrium import bath_potential, reference_stretch, swelling_stretch
from gelsurf.errors import ConfigError
from gelsurf.geometry import structured_box
from gelsurf.history import Constant, Exponential
from gelsurf.linear_poroelasticity import consolidation_coefficient
from gelsurf.membrane import Membrane
from gelsurf.problem import GelProblem
from gelsurf.solute import Solute
from gelsurf.stepping import StepControl, integrate

G, CHI, LO, OMEGA, T, D = 1e4, 0.2, 1.5, 6e-5, 298.0, 1e-9
BODY = BodyMaterial(G=G, lambda_o=LO, D=D, chi=CHI)
MU0 = bath_potential(LO, G=G, chi=CHI, omega=OMEGA, T=T)
L = 2e-4
CORNER = [Symmetry("xmin", "x"), Symmetry("ymin", "y"), Symmetry("zmin", "z")]
OPPOSITE = ("xmin", "xmax")  # two faces that share no edge


def coating(region, k=0.0):
    """A membrane of another gel (Gs = 2G, chi_s = 0.3) in equilibrium with the reference bath."""
    lambda_so = float(reference_stretch(MU0, G=2 * G, chi=0.3, omega=OMEGA, T=T))
    return Membrane(region, Gs=2 * G, lambda_so=lambda_so, h=1e-5, Ds=10 * D, chi_s=0.3, k=k)


def opposite_faces(split, k=0.0, solutes=()):
    """The cube coated on xmin and xmax, in baths there whose mu rises by 2 J/mol: by one
    membrane on 'xmin|xmax', or (``split``) by one on each face."""
    membrane = [coating(face, k) for face in OPPOSITE] if split else coating("|".join(OPPOSITE), k)
    return GelProblem(structured_box(L, L, L, 2, 2, 2), BODY,
                      CORNER + [Bath(face, Exponential(MU0, MU0 + 2.0, 5.0)) for face in OPPOSITE],
                      membrane=membrane, solutes=solutes)


def history(problem, quantities, steps=3, dt=2.0):
    """``quantities`` ({name: problem -> array}) after each of ``steps`` steps."""
    rows = {name: [] for name in quantities}
    for _ in range(steps):
        problem.advance(dt)
        for name, value in quantities.items():
            rows[name].append(np.atleast_1d(value(problem)).copy())
    return {name: np.array(row) for name, row in rows.items()}


def assert_same_history(a, b, rtol=1e-10):
    """Each quantity of ``b`` within ``rtol`` of ``a``, relative to its largest value."""
    for name in a:
        assert np.max(np.abs(b[name] - a[name])) <= rtol * np.max(np.abs(a[name])), name


GEL = {"volume": lambda p: p.volume(), "solvent": lambda p: p.total_solvent(),
       "u": lambda p: p.displacement().vec.FV().NumPy(), "mu": lambda p: p.state.components[1].vec.FV().NumPy(),
       "delta": lambda p: p.sampler.at_surface_points(p.thickness_stretch()),
       "mu_s": lambda p: p.sampler.at_surface_points(p.surface_chemical_potential())}


@pytest.mark.parametrize("k", [0.0, 1e6], ids=["continuous", "resistive"])
def test_two_membranes_on_opposite_faces_are_one_membrane_on_their_union(k):
    one, two = opposite_faces(False, k), opposite_faces(True, k)
    assert len(one.membranes) == 1 and len(two.membranes) == 2
    assert len(two.space.components) == len(one.space.components) + (2 if k else 1)  # a delta (and mu_s) each
    assert two.energy_scale == pytest.approx(one.energy_scale, rel=1e-14)
    a, b = history(one, GEL), history(two, GEL)
    assert a["solvent"][-1, 0] / a["solvent"][0, 0] - 1 > 1e-6  # solvent does enter
    # the same equations in two forms: they differ by round-off of the direct solves, which
    # reaches 1.3e-10 of the largest u with the resistive interface on some CPUs (also with
    # Newton run to 1e-12), so 1e-9; a form that differed would differ by far more
    assert_same_history(a, b, rtol=1e-9)


def test_two_body_material_membranes_meeting_at_an_edge_swell_freely_to_chemeq2():
    """Body and both coatings of the same material (Gs = G, chi, lambda_so = lambda_o), with
    different h and Ds on xmax and on ymax|zmax (which share edges with it): each delta is
    its own field, and all end at the free stretch lambda of `eq:chemeq2` (delta = lambda,
    J_s = lambda^2)."""
    membranes = [Membrane("xmax", Gs=G, lambda_so=LO, h=1e-5, Ds=D, chi_s=CHI),
                 Membrane("ymax|zmax", Gs=G, lambda_so=LO, h=4e-5, Ds=30 * D, chi_s=CHI)]
    mu1 = MU0 / 2
    tau = L**2 / consolidation_coefficient(G=G, chi=CHI, lambda_o=LO, omega=OMEGA, T=T, D=D)
    problem = GelProblem(structured_box(L, L, L, 2, 2, 2), BODY,
                         CORNER + [Bath("xmax|ymax|zmax", Exponential(MU0, mu1, 0.3 * tau))], membrane=membranes)
    integrate(problem, 40 * tau, StepControl(dt_initial=1e-3 * tau))
    lam = swelling_stretch(mu1, G=G, chi=CHI, lambda_o=LO, omega=OMEGA, T=T)
    assert abs(lam - 1) > 0.05
    assert (problem.volume() / L**3) ** (1 / 3) == pytest.approx(lam, rel=1e-6)
    for m in membranes:
        area = problem.integrate(1.0, boundary=m.region)
        assert problem.integrate(problem.thickness_stretch(), boundary=m.region) / area == pytest.approx(lam, rel=1e-6)
    np.testing.assert_allclose(problem.sampler.at_surface_points(problem.thickness_stretch()), lam, rtol=1e-6)
    np.testing.assert_allclose(problem.sampler.at_surface_points(problem.area_stretch()), lam**2, rtol=1e-6)


def test_solute_released_through_two_membranes_equals_release_through_their_union():
    drug = Solute(D=D, k=D / 1e-5, n=2.0)
    one, two = (opposite_faces(split, solutes=[drug]) for split in (False, True))
    solute = {"amount": lambda p: p.solutes[0].amount(), "rate": lambda p: p.solutes[0].release_rate(),
              "c": lambda p: p.solutes[0].c.vec.FV().NumPy(),
              "J_s delta": lambda p: p.sampler.at_surface_points(p.area_stretch() * p.thickness_stretch())}
    a, b = history(one, solute), history(two, solute)
    assert a["amount"][-1, 0] < a["amount"][0, 0] * (1 - 1e-6) and a["rate"][-1, 0] > 0  # the solute does leave
    assert np.ptp(a["J_s delta"]) > 1e-6  # and the coating's swelling varies
    assert_same_history(a, b)


def test_checkpoint_round_trip_with_two_membranes_continues_bit_for_bit():
    """A continuous and a resistive membrane (fields u, mu, delta_1, delta_2, mu_s2)."""
    def problem():
        return GelProblem(structured_box(L, L, L, 2, 2, 2), BODY,
                          CORNER + [Bath(face, Exponential(MU0, MU0 + 2.0, 5.0)) for face in ("xmax", "ymax")],
                          membrane=[coating("xmax"), coating("ymax", k=1e6)])

    run = problem()
    run.advance(2.0)
    run.advance(2.0)
    saved = run.checkpoint_state()
    run.restore_state(saved)  # as a run that checkpoints does
    resumed = problem()
    resumed.restore_state(saved)
    for _ in range(2):
        run.advance(3.0)
        resumed.advance(3.0)
        assert np.array_equal(resumed.state.vec.FV().NumPy(), run.state.vec.FV().NumPy())
        assert resumed.total_solvent() == run.total_solvent()


def test_iterative_path_with_a_continuous_and_a_resistive_membrane_gives_the_direct_solution():
    """The block preconditioner over u, mu and both membranes' fields (delta_1; delta_2, mu_s2)."""
    def run(solver):
        problem = GelProblem(structured_box(L, L, L, 2, 2, 2), BODY,
                             CORNER + [Bath(face, Exponential(MU0, MU0 + 2.0, 5.0)) for face in ("xmax", "ymax")],
                             membrane=[coating("xmax"), coating("ymax", k=1e6)], solver=solver)
        return problem, history(problem, {"state": lambda p: p.state.vec.FV().NumPy()})

    (_, direct), (iterative, gmres) = run("direct"), run("iterative")
    assert_same_history(direct, gmres, rtol=1e-6)
    linear = iterative.linear_solver
    assert linear.iterations and linear.fallbacks == 0 and max(linear.iterations) < linear.maxiter


def test_two_membranes_on_one_face_are_refused_naming_it():
    with pytest.raises(ConfigError, match=r"'ymax\|xmax' and 'xmax\|zmax' share the boundary 'xmax'"):
        GelProblem(structured_box(L, L, L, 1, 1, 1), BODY, CORNER + [Bath("xmax", Constant(MU0))],
                   membrane=[coating("ymax|xmax"), coating("xmax|zmax")])


def test_inadmissible_state_names_the_failing_membrane():
    problem = GelProblem(structured_box(L, L, L, 1, 1, 1), BODY, CORNER, membrane=[coating("xmax"), coating("ymax")])
    assert problem.admissible() == (True, "")
    problem.state.components[3].Set(-0.5, ng.BND, definedon=problem.mesh.Boundaries("ymax"))
    ok, why = problem.admissible()
    assert not ok and "delta = -0.5 <= 0" in why and why.endswith("boundary 'ymax', of the membrane on 'ymax'"), why
