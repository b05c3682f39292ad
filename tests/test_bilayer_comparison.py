"""Bodies of several gels (a bilayer), line supports, and the three-model comparison of the
crawler's axis (the paper's Figure `fig:compmemb3d`, docs/theory.md#crawler)."""

import numpy as np
import pytest

from gelsurf import geometry
from gelsurf.body import BodyMaterial
from gelsurf.boundary import Bath, EdgeSupport, Symmetry
from gelsurf.config import load_config
from gelsurf.equilibrium import bath_potential
from gelsurf.errors import ConfigError, MeshError
from gelsurf.history import Exponential
from gelsurf.output import ResultDir
from gelsurf.problem import GelProblem
from gelsurf.runner import RunOptions
from gelsurf.scenarios import SCENARIOS
from gelsurf.stepping import StepControl, integrate

G, CHI, LO, OMEGA, T = 1e4, 0.2, 1.5, 6e-5, 298.0
MU0 = bath_potential(LO, G=G, chi=CHI, omega=OMEGA, T=T)
BODY = BodyMaterial(G=G, lambda_o=LO, D=1e-9, chi=CHI)
SIDE = 1e-3


def swollen_bilayer(body):
    """The quarter beam_bilayer (1 x 0.5 x 0.5 mm, coating 0.1 mm) on a line support, 40 s
    into a bath rising by 20 J/mol (adaptive steps from 2 s)."""
    mesh = geometry.beam_bilayer(SIDE, SIDE / 2, SIDE / 2, SIDE / 10, maxh=SIDE / 4)
    bcs = [Symmetry("posterior", "x"), Symmetry("side_front", "y"), EdgeSupport("contact_anterior", "z"),
           Bath("top|bottom|anterior|side_back", Exponential(MU0, MU0 + 20.0, 20.0))]
    problem = GelProblem(mesh, body, bcs)
    integrate(problem, 40.0, StepControl(dt_initial=2.0))
    return problem


@pytest.mark.slow  # the bilayer beam swollen twice
def test_regions_of_one_gel_give_the_single_gel_solution():
    """The same gel given per region (BodyRegions: piecewise-constant coefficient functions)
    and as one material: the same state to round-off (measured 4e-16 of max |x|)."""
    one = swollen_bilayer(BODY)
    regions = swollen_bilayer({"body": BODY, "coating": BODY})
    a, b = one.state.vec.FV().NumPy(), regions.state.vec.FV().NumPy()
    assert np.max(np.abs(one.displacement().vec.FV().NumPy())) > 1e-6 * SIDE  # it did swell
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * np.max(np.abs(a)))


def test_body_regions_are_checked():
    mesh = geometry.beam_bilayer(SIDE, SIDE / 2, SIDE / 2, SIDE / 10, maxh=SIDE / 2)
    bcs = [Symmetry("posterior", "x")]
    with pytest.raises(ConfigError, match="no material for 'coating'"):
        GelProblem(mesh, {"body": BODY}, bcs)
    with pytest.raises(ConfigError, match="no region 'core'"):
        GelProblem(mesh, {"body": BODY, "coating": BODY, "core": BODY}, bcs)
    other = BodyMaterial(G=G, lambda_o=2.0, D=1e-9, chi=CHI)
    with pytest.raises(ConfigError, match="one bath"):
        GelProblem(mesh, {"body": BODY, "coating": other}, bcs)
    with pytest.raises(MeshError, match="edge 'contact_middle'"):
        GelProblem(mesh, BODY, bcs + [EdgeSupport("contact_middle", "z")])


@pytest.fixture(scope="module")
def comparison(tmp_path_factory):
    scenario = SCENARIOS["bilayer-comparison"]
    cfg = load_config(scenario.schema, None, ["comparison.chi_s=[0.2, 0.3, 0.4]"])
    with ResultDir(tmp_path_factory.mktemp("bilayer") / "out") as out:
        summary = scenario.run(cfg, out, RunOptions(mesh="coarse"))
        out.complete(summary)
    return summary


def test_reference_state_is_straight_and_unstretched(comparison):
    """At chi_s = 0.2 (the reference state) both FE beams stay straight at Lambda_o = 1."""
    row = comparison["rows"][0]
    for model in ("analytic", "membrane", "full3d"):
        assert row[model]["Lambda_o"] == pytest.approx(1.0, abs=1e-9)
        assert abs(row[model]["kappa_per_m"]) < 1e-6


def test_models_agree_on_the_axis_stretch_as_the_paper_reports(comparison):
    """The paper: for chi_s <= 0.4 the three models' Lambda_o agree within 1 %.  Measured
    (coarse meshes): membrane and full-3-D 0.06 % / 0.48 % above the analytic at 0.3 / 0.4,
    and within 0.02 % of each other; all bend the same way, the curvature growing with chi_s."""
    for row in comparison["rows"][1:]:
        analytic = row["analytic"]["Lambda_o"]
        for model in ("membrane", "full3d"):
            assert row[model]["Lambda_o"] == pytest.approx(analytic, rel=1e-2)
            assert row[model]["Lambda_o"] < 1.0
        assert row["membrane"]["Lambda_o"] == pytest.approx(row["full3d"]["Lambda_o"], rel=5e-4)
    kappas = np.array([[r[m]["kappa_per_m"] for m in ("analytic", "membrane", "full3d")]
                       for r in comparison["rows"]])
    assert np.all(np.diff(kappas, axis=0) > 0)


def test_membrane_and_full_3d_curvatures_agree(comparison):
    """The two FE models resolve the same 3-D mechanics; the membrane model's curvature is
    within 10 % of the full-3-D one (measured 5.5 % / 6.0 % at chi_s = 0.3 / 0.4 on the coarse
    meshes); the analytic plane-section model bends more (see docs)."""
    for row in comparison["rows"][1:]:
        assert row["membrane"]["kappa_per_m"] == pytest.approx(row["full3d"]["kappa_per_m"], rel=0.1)
        assert row["analytic"]["kappa_per_m"] > row["full3d"]["kappa_per_m"]
