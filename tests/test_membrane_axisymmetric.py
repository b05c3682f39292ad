"""3-D (1/8) and axisymmetric models of the same fully coated disk agree."""

import numpy as np

from gelsurf.body import BodyMaterial
from gelsurf.equilibrium import bath_potential, reference_stretch, swelling_stretch
from gelsurf.history import Exponential
from gelsurf.linear_poroelasticity import consolidation_coefficient
from gelsurf.membrane import Membrane
from gelsurf.stepping import StepControl, integrate

G, CHI, LO, OMEGA, T, D = 1e4, 0.2, 1.5, 6e-5, 298.0, 1e-9
R, THICK = 5e-4, 2.5e-4
MU0 = bath_potential(LO, G=G, chi=CHI, omega=OMEGA, T=T)
TAU = R**2 / consolidation_coefficient(G=G, chi=CHI, lambda_o=LO, omega=OMEGA, T=T, D=D)
# a stiffer, less swelling coating, in equilibrium with the same reference bath
GS, CHI_S, H = 20 * G, 0.35, 1e-5
LSO = reference_stretch(MU0, G=GS, chi=CHI_S, omega=OMEGA, T=T)


def history(disk, axisymmetric):
    """The coated disk (the ``disk`` fixture) swelling from a bath on top and rim."""
    membrane = Membrane("top|rim", Gs=GS, lambda_so=LSO, h=H, Ds=D, chi_s=CHI_S)
    problem = disk(Exponential(MU0, MU0 / 2, 0.5 * TAU), radius=R, thickness=THICK,
                   maxh=R / 8 if axisymmetric else R / 4, axisymmetric=axisymmetric,
                   body=BodyMaterial(G=G, lambda_o=LO, D=D, chi=CHI), membrane=membrane)
    v0, a0 = problem.integrate(1.0), problem.integrate(1.0, boundary="top|rim")
    stops = [0.25 * TAU, 0.5 * TAU, TAU, 4 * TAU]
    rows = []

    def record(p):
        if np.any(np.isclose(p.time, stops, rtol=1e-9)):
            rows.append((p.volume() / v0, p.integrate(p.thickness_stretch(), boundary="top|rim") / a0,
                         p.total_solvent()))

    integrate(problem, stops[-1], StepControl(dt_initial=0.01 * TAU), stops=stops, on_step=record)
    return np.array(rows)


def test_coated_disk_3d_and_axisymmetric_agree(disk):
    full, axi = history(disk, False), history(disk, True)
    # volume swelling and the membrane's mean thickness stretch agree within the coarse
    # 3-D mesh's discretisation error (the axisymmetric mesh is 2x finer)
    swelling_full, swelling_axi = full[:, 0] - 1, axi[:, 0] - 1
    assert np.max(np.abs(swelling_full - swelling_axi)) < 0.05 * np.max(swelling_axi)
    np.testing.assert_allclose(full[:, 1], axi[:, 1], rtol=2e-3)
    # the stiff coating holds the disk back: less swelling than the bare gel's eq:chemeq2
    bare = swelling_stretch(MU0 / 2, G=G, chi=CHI, lambda_o=LO, omega=OMEGA, T=T) ** 3 - 1
    assert 0 < swelling_axi[-1] < (1 - 1e-3) * bare  # measured: 0.3445 vs 0.3450
