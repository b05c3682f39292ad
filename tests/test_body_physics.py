"""Physics of the bulk-gel FE solver: conservation, dissipation, patch test, sqrt(t) uptake."""

import ngsolve as ng
import numpy as np
import pytest

from gelsurf.body import BodyMaterial
from gelsurf.boundary import Bath, Clamp, Flux, Symmetry
from gelsurf.equilibrium import bath_potential
from gelsurf.errors import MeshError
from gelsurf.geometry import structured_box
from gelsurf.history import Constant
from gelsurf.linear_poroelasticity import consolidation_coefficient, oedometric_potential_slope, slab_uptake_fraction
from gelsurf.problem import GelProblem
from gelsurf.stepping import StepControl, integrate

MAT = dict(G=1e4, chi=0.2, lambda_o=1.5, omega=6e-5, T=298.0)
BODY = BodyMaterial(G=1e4, lambda_o=1.5, D=1e-9, chi=0.2)
MU0 = bath_potential(1.5, G=1e4, chi=0.2, omega=6e-5, T=298.0)
CV = consolidation_coefficient(**MAT, D=1e-9)
ROLLERS = [Symmetry("xmin", "x"), Symmetry("ymin", "y"), Symmetry("ymax", "y"),
           Symmetry("zmin", "z"), Symmetry("zmax", "z")]


def test_prescribed_flux_is_conserved_exactly_and_energy_decays_after():
    """Backward Euler conserves solvent: content change = integral of q dt (to round-off);
    once the supply stops, the grand potential of the closed gel never increases."""
    L = 1e-3
    mesh = structured_box(L, L / 4, L / 4, 6, 1, 1)
    q = 1e-4  # mol / (m^2 s) into the xmax face during 200 s
    problem = GelProblem(mesh, BODY, ROLLERS + [Flux("xmax", _Pulse(q, 200.0))])
    n0 = problem.total_solvent()
    integrate(problem, 200.0, StepControl(dt_initial=20.0, dt_max=20.0))
    supplied = q * 200.0 * (L / 4) ** 2
    assert problem.total_solvent() - n0 == pytest.approx(supplied, rel=1e-9, abs=0)
    energies = []
    integrate(problem, 2e4, StepControl(dt_initial=100.0), on_step=lambda p: energies.append(p.grand_potential(0.0)))
    assert problem.total_solvent() - n0 == pytest.approx(supplied, rel=1e-9, abs=0)
    assert np.all(np.diff(energies) <= 1e-12 * abs(energies[0]))
    assert energies[-1] < energies[0]


class _Pulse:
    """q on [0, t_off], then 0 (kink listed for the stepper)."""

    def __init__(self, q, t_off):
        self.q, self.t_off = q, t_off

    def __call__(self, t):
        return self.q if t <= self.t_off * (1 + 1e-12) else 0.0

    def breakpoints(self):
        return (self.t_off,)


def test_homogeneous_stretch_is_reproduced_exactly():
    """Patch test: affine boundary displacement + uniform bath -> affine u, uniform J."""
    L = 1e-3
    mesh = structured_box(L, L, L, 2, 2, 2)
    F = np.diag([1.03, 0.99, 1.02])
    value = ng.CF(tuple((F[i, i] - 1) * c for i, c in enumerate((ng.x, ng.y, ng.z))))
    faces = "xmin|xmax|ymin|ymax|zmin|zmax"
    # (a solver tolerance near round-off, so that "exact" is tested beyond the default 1e-9)
    problem = GelProblem(mesh, BODY, [Clamp(faces, value), Bath(faces, Constant(MU0 + 0.5))], tolerance=1e-13)
    integrate(problem, 1e5, StepControl(dt_initial=1e3))
    u = problem.displacement()
    err = ng.sqrt(ng.Integrate(ng.InnerProduct(u - value, u - value), mesh)) / (0.03 * L * L**1.5)
    assert err < 1e-10
    J = problem.sampler.at_quadrature_points(problem.volume_ratio())
    assert np.ptp(J) < 1e-12 and J[0] == pytest.approx(np.linalg.det(F), rel=1e-12)


def test_early_uptake_of_a_confined_slab_follows_sqrt_t():
    """Small bath step (linear regime) on a laterally confined 1 mm slab: uptake follows the
    Terzaghi series, i.e. 2 sqrt(c_v t / pi L^2) early on (measured agreement 0.1-0.5 %)."""
    L = 1e-3
    mesh = structured_box(L, L / 20, L / 20, 20, 1, 1)
    dmu = 0.5
    problem = GelProblem(mesh, BODY, ROLLERS + [Bath("xmax", Constant(MU0 + dmu))])
    n_inf = dmu / oedometric_potential_slope(**MAT) / 6e-5 * L * (L / 20) ** 2
    tau = L**2 / CV
    n0 = problem.total_solvent()
    times, uptake = [], []

    def record(p):
        times.append(p.time)
        uptake.append((p.total_solvent() - n0) / n_inf)

    integrate(problem, 0.1 * tau, StepControl(dt_initial=0.004 * tau, dt_max=0.004 * tau, growth=1.0), on_step=record)
    times, uptake = np.array(times), np.array(uptake)
    window = times >= 0.03 * tau
    exact = slab_uptake_fraction(times[window], L, CV)
    assert np.max(np.abs(uptake[window] / exact - 1)) < 0.03
    slope = uptake[window] / np.sqrt(times[window] / tau)
    assert np.ptp(slope) / slope.mean() < 0.03


def test_unknown_boundary_is_named():
    mesh = structured_box(1e-3, 1e-3, 1e-3, 1, 1, 1)
    with pytest.raises(MeshError, match="outer"):
        GelProblem(mesh, BODY, [Bath("outer", Constant(MU0))])
