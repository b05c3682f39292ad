"""Surface transport alone, and the conditions on the membrane's edge ∂S (docs/theory.md#what-the-tests-show).

The membrane is decoupled from a clamped body (interface resistance k -> infinity), so
its chemical potential obeys `eq:fluxsurf` with `eq:localmassbalsurf` alone: at J_s = 1
and small changes, linear diffusion of c_s with D_eff = (c_s Ds/RT) dmu_s/dc_s."""

import math

import ngsolve as ng
import numpy as np
import pytest
from netgen.occ import Box, Glue, OCCGeometry, Pnt, WorkPlane, X, Y, Z
from scipy.integrate import quad
from scipy.optimize import brentq

from gelsurf import flory_rehner as fr
from gelsurf.body import BodyMaterial
from gelsurf.boundary import Bath, Clamp, EdgeBath, EdgeFlux, Flux, Symmetry
from gelsurf.equilibrium import bath_potential
from gelsurf.errors import ConfigError, MeshError
from gelsurf.history import Constant, Exponential
from gelsurf.membrane import Membrane
from gelsurf.problem import GelProblem
from gelsurf.stepping import StepControl, integrate

G, CHI, LO, OMEGA, T, D, H_S = 1e4, 0.2, 1.5, 6e-5, 298.0, 1e-9, 1e-5
BODY = BodyMaterial(G=G, lambda_o=LO, D=D, chi=CHI)
MU0 = bath_potential(LO, G=G, chi=CHI, omega=OMEGA, T=T)
DECOUPLED = 1e40  # interface resistance k: no exchange with the body
PROPS = dict(Gs=G, chi_s=CHI, lambda_so=LO, h=H_S, omega=OMEGA, T=T)
OMEGA_S = OMEGA / H_S


def membrane_on(region, k=DECOUPLED):
    return Membrane(region, Gs=G, lambda_so=LO, h=H_S, Ds=D, chi_s=CHI, k=k)


def delta_at(mu):
    """Thickness stretch at J_s = 1 in equilibrium with mu (`eq:constmusurf`)."""
    return brentq(lambda d: fr.membrane_chemical_potential(d, 1.0, **PROPS) - mu, 0.5, 2.0, xtol=1e-15)


def surface_concentration_at(mu):
    return fr.concentration(delta_at(mu), LO, OMEGA_S)


C_S0 = fr.reference_concentration(LO, OMEGA_S)
_EPS = 1e-3
D_EFF = C_S0 * D / (fr.R_GAS * T) / ((surface_concentration_at(MU0 + _EPS) - surface_concentration_at(MU0 - _EPS))
                                     / (2 * _EPS))


def rim_section(length, n):
    """r–z section [0, length/4] x [0, length]: S is the rim r = length/4, meshed with n equal
    segments; its upper end is the point 'corner'."""
    face = WorkPlane().Rectangle(length / 4, length).Face()
    face.edges.Min(X).name, face.edges.Max(X).name = "axis", "rim"
    face.edges.Min(Y).name, face.edges.Max(Y).name = "zsym", "top"
    face.edges.Max(X).maxh = length / n
    face.vertices.Max(X + Y).name = "corner"
    return ng.Mesh(OCCGeometry(face, dim=2).GenerateMesh(maxh=length / 2))


def test_surface_diffusion_from_an_edge_flux_converges_at_second_order():
    """A surface inflow q across the upper end of the rim (axisymmetric): after the
    transients (t = 2 L^2/D_eff) c_s = c_s0 + q t/L + (q/(D_eff L))(z^2/2 - L^2/6).  The L2
    error of the profile on S, for 8 to 64 equal segments, falls at order 2 (P1); the
    solvent in S equals the inflow to solver tolerance."""
    length, radius = 1e-3, 0.25e-3
    q = 1e-14  # mol/(m s): c_s grows by 3e-6 relative, so D_eff stays constant (1e-12: a 4e-4 floor);
    # the profile is then 1e-6 of c_s, hence a solver tolerance beyond the default 1e-9
    t_end = 2 * length**2 / D_EFF
    profile = q / (D_EFF * length) * (ng.y**2 / 2 - length**2 / 6)
    errors = []
    for n in (8, 16, 32, 64):
        mesh = rim_section(length, n)
        problem = GelProblem(mesh, BODY, [Clamp("axis|rim|zsym|top"), Bath("zsym", Constant(MU0)),
                                          EdgeFlux("corner", Constant(q))],
                             axisymmetric=True, membrane=membrane_on("rim"), tolerance=1e-13)
        integrate(problem, t_end, StepControl(dt_initial=1e-3 * t_end, growth=1.3))
        area = 2 * math.pi * radius * length
        uptake = problem.integrate(problem.surface_concentration() - C_S0, boundary="rim")
        assert uptake == pytest.approx(q * 2 * math.pi * radius * t_end, rel=1e-9, abs=0)
        excess = problem.surface_concentration() - C_S0 - uptake / area
        error2 = problem.integrate((excess - profile) ** 2, boundary="rim")
        norm2 = problem.integrate(profile**2, boundary="rim")
        errors.append(math.sqrt(error2 / norm2))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert errors[-1] < 1e-3
    assert np.all(orders > 1.9), (errors, orders)


def strip(length, width, n):
    """Clamped strip [0,length] x [0,width] x [0,width]; S is its top face, whose edges at
    x = 0 and x = length are 'inlet_edge' and 'outlet_edge'."""
    shape = Box(Pnt(0, 0, 0), Pnt(length, width, width))
    for face, name in ((shape.faces.Min(X), "xmin"), (shape.faces.Max(X), "xmax"), (shape.faces.Min(Y), "ymin"),
                       (shape.faces.Max(Y), "ymax"), (shape.faces.Min(Z), "bottom"), (shape.faces.Max(Z), "top")):
        face.name = name
    top = shape.faces.Max(Z)
    top.edges.Max(X).name, top.edges.Min(X).name = "inlet_edge", "outlet_edge"
    return ng.Mesh(OCCGeometry(shape).GenerateMesh(maxh=length / n))


def test_edge_flux_into_edge_bath_reaches_the_exact_steady_profile_and_conserves_solvent():
    """Surface inflow q per unit length across one edge of S, mu_s = mu_e + 10 J/mol held on
    the opposite edge: the steady state solves (c_s(mu) Ds/RT) mu' = q, i.e.
    int_{mu_e}^{mu(x)} c_s = q RT (x - 0)/Ds measured from the bath edge (Kirchhoff transform
    with the nonlinear c_s(mu) at J_s = 1), to 1e-3 of the potential drop; and during the
    transient the change of solvent in S equals what the two edges let in."""
    length, width = 1e-3, 2e-4
    mu_b = MU0 + 10.0
    q = 4e-10  # mol/(m s): a drop of ~8 J/mol
    mesh = strip(length, width, 8)
    problem = GelProblem(mesh, BODY, [Clamp("xmin|xmax|ymin|ymax|top|bottom"), Bath("bottom", Constant(MU0)),
                                      EdgeBath("outlet_edge", Constant(mu_b)), EdgeFlux("inlet_edge", Constant(q))],
                         membrane=membrane_on("top"))
    total = problem.total_solvent()
    inflow = 0.0

    def on_step(p):
        nonlocal inflow
        inflow += p.last_inflow

    integrate(problem, 0.5 * length**2 / D_EFF, StepControl(dt_initial=1e-4 * length**2 / D_EFF), on_step=on_step)
    change = problem.total_solvent() - total
    assert change == pytest.approx(inflow, rel=1e-8, abs=0)
    integrate(problem, 10 * length**2 / D_EFF, StepControl(dt_initial=0.5 * length**2 / D_EFF), on_step=on_step)

    def kirchhoff(mu):
        return quad(surface_concentration_at, mu_b, mu, epsabs=0, epsrel=1e-12)[0]

    mu_s = problem.surface_chemical_potential()
    drop = brentq(lambda m: kirchhoff(m) - q * fr.R_GAS * T * length / D, mu_b, mu_b + 30)
    for x in (0.25, 0.5, 0.75, 0.99):  # (a point on the edge itself may be located in a side face)
        exact = brentq(lambda m, x=x: kirchhoff(m) - q * fr.R_GAS * T * x * length / D, mu_b - 1, mu_b + 30)
        fe = mu_s(mesh(x * length, width / 2, width, ng.BND))
        assert fe - mu_b == pytest.approx(exact - mu_b, abs=1e-3 * (drop - mu_b))


def test_edge_bath_on_a_continuous_interface_feeds_membrane_and_body():
    """With continuity `eq:contcond` the edge bath prescribes the body's mu on the edge too:
    a coated block whose only source is mu rising to mu_e + 5 J/mol on one edge of S swells, and
    its solvent (body + membrane) grows by exactly what the edge let in."""
    mesh = strip(4e-4, 2e-4, 4)
    problem = GelProblem(mesh, BODY, [Symmetry("xmin", "x"), Symmetry("ymin", "y"), Symmetry("bottom", "z"),
                                      EdgeBath("outlet_edge", Exponential(MU0, MU0 + 5.0, 20.0))],
                         membrane=Membrane("top", Gs=G, lambda_so=LO, h=H_S, Ds=1e3 * D, chi_s=CHI))
    total = problem.total_solvent()
    inflow = 0.0

    def on_step(p):
        nonlocal inflow
        inflow += p.last_inflow

    integrate(problem, 200.0, StepControl(dt_initial=0.1), on_step=on_step)
    change = problem.total_solvent() - total
    assert change > 0
    assert change == pytest.approx(inflow, rel=1e-8, abs=0)


def test_edge_conditions_need_a_membrane_and_a_named_edge():
    mesh = strip(4e-4, 2e-4, 2)
    with pytest.raises(ConfigError, match="EdgeFlux on 'inlet_edge'.*no membrane"):
        GelProblem(mesh, BODY, [Bath("bottom", Constant(MU0)), EdgeFlux("inlet_edge", Constant(1e-9))])
    with pytest.raises(MeshError, match="EdgeBath names edge 'nowhere'"):
        GelProblem(mesh, BODY, [Bath("bottom", Constant(MU0)), EdgeBath("nowhere", Constant(MU0))],
                   membrane=membrane_on("top", k=0.0))


def two_face_strip(length, width, n):
    """Clamped strip of two glued halves; S = top_a (x < length/2) + top_b, with a
    'far_b' strip x > 3 length/4 of top_b as a face of its own."""
    cuts = (0.0, 0.5, 0.75, 1.0)
    names = ("top_a", "top_b", "far_b")
    blocks = []
    for (x0, x1), name in zip(zip(cuts[:-1], cuts[1:]), names):
        block = Box(Pnt(x0 * length, 0, 0), Pnt(x1 * length, width, width))
        for face in block.faces:
            face.name = "side"
        block.faces.Max(Z).name = name
        block.faces.Min(Z).name = "bottom"
        blocks.append(block)
    return ng.Mesh(OCCGeometry(Glue(blocks)).GenerateMesh(maxh=length / n))


@pytest.mark.parametrize("Ds", [0.0, D])
def test_without_surface_diffusion_the_supply_stays_where_it_falls(Ds):
    """Supply q_e on top_a of a decoupled membrane.  With Ds = D the solvent spreads along S
    and the far quarter of S holds what the Fourier series of `eq:localmassbalsurf` says
    (1D: c_t = D_eff c_xx + q 1[x < L/2]); with Ds = 0 nothing travels along S: the excess
    c_s grows in proportion to t at every point (its shape frozen: the P1 projection of the
    supply, whose tail leaves < 1e-3 of it in the far quarter)."""
    length, width, q = 1e-3, 1e-4, 1e-10
    t = 0.1 * length**2 / D_EFF
    region = "top_a|top_b|far_b"
    membrane = Membrane(region, Gs=G, lambda_so=LO, h=H_S, Ds=Ds, chi_s=CHI, k=DECOUPLED)
    problem = GelProblem(two_face_strip(length, width, 8), BODY,
                         [Clamp("side|bottom|" + region), Bath("bottom", Constant(MU0)),
                          Flux("top_a", Constant(q))], membrane=membrane)
    excess = problem.surface_concentration() - C_S0
    control = StepControl(dt_initial=t / 100, dt_max=t / 100)
    integrate(problem, t / 2, control)
    half_time = problem.sampler.at_surface_points(excess)
    integrate(problem, t, control)
    supplied = q * t * width * length / 2
    # to round-off in the membrane's whole content, of which the excess is 7e-7 (measured
    # 8e-16 of it: 1.2e-9 of the supply on one CPU, below 1e-9 on another)
    content = problem.integrate(problem.surface_concentration(), boundary=region)
    assert problem.integrate(excess, boundary=region) == pytest.approx(supplied, rel=0, abs=1e-14 * content)
    far = problem.integrate(excess, boundary="far_b") / supplied
    shape_change = np.max(np.abs(problem.sampler.at_surface_points(excess) - 2 * half_time)) / (q * t)
    if Ds == 0:
        assert shape_change < 1e-6  # (measured 5e-8: Newton tolerance and the nonlinear delta)
        assert abs(far) < 1e-3
    else:
        assert shape_change > 0.01
        d = D_EFF * Ds / D
        k = np.arange(1, 2000) * np.pi / length
        amplitude = 2 * q * np.sin(k * length / 2) / (k * length) * (1 - np.exp(-d * k**2 * t)) / (d * k**2)
        exact = (q * t / 2 * length / 4 + np.sum(amplitude * (np.sin(k * length) - np.sin(0.75 * k * length)) / k)) \
            * width / supplied
        assert far == pytest.approx(exact, rel=0.02)
        assert far > 0.01
