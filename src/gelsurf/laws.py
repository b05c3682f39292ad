"""The constitutive laws of a problem as coefficient functions: the body's energy (the
paper's incompressible constituents or the peer's compressible ones) and each membrane's
(docs/theory.md#the-body, #the-membrane, #the-peers-compressible-gel).

Every law takes kinematic quantities (F, J, delta, J_s) and the chemical potential as
coefficient functions and returns one; the forms (:mod:`gelsurf.forms`) and the observables
(:mod:`gelsurf.observables`) read the same laws.  The temperature and the mixing parameters
are NGSolve Parameters, set by :meth:`Laws.set_temperature`.
"""

from __future__ import annotations

import math

import ngsolve as ng

from . import compressible as cm
from . import flory_rehner as fr
from .chi import ConstantChi
from .chi import numbers as chi_numbers
from .errors import ConfigError


def reference_bath(materials, T):
    """The bath potential that the reference states of ``materials`` ({region: BodyMaterial}) are
    in equilibrium with at temperature ``T`` (`eq:chemeq2` with lambda = 1); ConfigError unless
    they agree (to 1e-6 RT).  docs/theory.md#reference-state-and-bath"""
    from .equilibrium import bath_potential

    if not (math.isfinite(T) and T > 0):
        raise ConfigError(f"the temperature T = {T:g} K must be a finite number > 0")
    baths = {name: float(bath_potential(m.lambda_o, G=m.G, chi=float(m.chi(T)), omega=m.omega, T=T))
             for name, m in materials.items()}
    if max(baths.values()) - min(baths.values()) > 1e-6 * fr.R_GAS * T:
        listed = ", ".join(f"{name}: {mu:.6g}" for name, mu in baths.items())
        raise ConfigError(f"the body materials' reference states are not in equilibrium with one bath "
                          f"(eq:chemeq2 at lambda = 1 gives mu_e = {listed} J/mol at T = {T:g} K): give them "
                          f"lambda_o that agree ('gelsurf equilibrium --mu-e MU_E' gives each one's lambda_o)")
    return next(iter(baths.values()))


class IncompressibleBody:
    """The paper's body: Flory–Rehner `eq:flory3d` with c tied to J by `eq:swellingconstr`.

    Parameters
    ----------
    material : BodyMaterial or BodyRegions
    T, chi : ngsolve.CoefficientFunction
        The temperature and the mixing parameter (per region).
    """

    compressible = False

    def __init__(self, material, T, chi):
        self.material, self.T, self.chi = material, T, chi
        self.current_mobility = material.mobility == "current"

    def concentration(self, F, xi=None):
        """c per reference volume, `eq:swellingconstr` (``xi`` is unused: c follows from J)."""
        m = self.material
        return fr.concentration(ng.Det(F), m.lambda_o, m.omega)

    def grand_energy(self, F, mu, c):
        """``W = psi(F, c(J)) - mu c(J)`` (:func:`flory_rehner.body_grand_energy`): its F-derivative
        is the stress of `eq:constbody`, its mu-derivative ``-c``."""
        m = self.material
        return fr.body_grand_energy(ng.InnerProduct(F, F), ng.Det(F), mu, G=m.G, chi=self.chi,
                                    lambda_o=m.lambda_o, omega=m.omega, T=self.T)

    def potential_excess(self, F, c):
        """None: the potential is the energy's own."""
        return None

    def free_energy(self, F, c):
        """psi per reference volume (`eq:flory3d`)."""
        m = self.material
        return fr.body_energy(ng.InnerProduct(F, F), ng.Det(F), G=m.G, chi=self.chi, lambda_o=m.lambda_o,
                              omega=m.omega, T=self.T)

    def pressure(self, F, mu, c):
        """``p = (mu - dpsi/dc)/Omega``, `eq:constbody`_2."""
        m = self.material
        return fr.body_pressure(mu, ng.Det(F), chi=self.chi, lambda_o=m.lambda_o, omega=m.omega, T=self.T)

    def network_stress(self, F):
        """The network's part of the first Piola stress, ``dpsi/dF`` at fixed c."""
        return self.material.G / self.material.lambda_o * F

    def mobility(self, c):
        """``c D / RT`` of the flux `eq:flux3d`."""
        return c * self.material.D / (fr.R_GAS * self.T)

    def reference_moduli(self):
        """(shear, drained longitudinal modulus (Pa), d mu/dJ (J/mol)) of the reference state, as
        coefficient functions (the regions of a BodyRegions body differ)."""
        m = self.material
        jo = m.lambda_o**3
        xi = jo - 1
        curvature = (1 + xi - 2 * self.chi * xi) / (xi * (1 + xi) ** 3)
        slope = fr.R_GAS * self.T * jo * curvature + m.omega * m.G / m.lambda_o
        return m.G / m.lambda_o, slope / m.omega, slope


class ConstrainedBody(IncompressibleBody):
    """The paper's body in the u–p–mu formulation (docs/theory.md#the-u-p-mu-formulation): c is a
    field of its own, ``xi = Omega c``, and the swelling constraint `eq:swellingconstr` is held
    by the pressure p as a Lagrange multiplier: ``W = psi(F, c) - mu c - p (J - 1 - Omega (c - c_o))``
    is stationary in c where `eq:constbody`_2 holds, in p where the constraint does, and its
    F-derivative is the stress of `eq:constbody`_1 (the network's alone less ``p J F^-T``)."""

    def concentration(self, F, xi=None):
        """c per reference volume, ``xi / Omega``."""
        return xi / self.material.omega

    def _free_energy(self, F, c):
        m = self.material
        return fr.body_energy(ng.InnerProduct(F, F), fr.volume_ratio(c, m.lambda_o, m.omega), G=m.G, chi=self.chi,
                              lambda_o=m.lambda_o, omega=m.omega, T=self.T)

    def grand_energy(self, F, mu, c):
        """``psi(F, c) - mu c``: with c its own field, the constraint is the form's (:meth:`constraint`)."""
        return self._free_energy(F, c) - mu * c

    def constraint(self, F, c):
        """``J - 1 - Omega (c - c_o)``, zero where `eq:swellingconstr` holds."""
        m = self.material
        return ng.Det(F) - fr.volume_ratio(c, m.lambda_o, m.omega)

    def free_energy(self, F, c):
        return self._free_energy(F, c)

    def pressure(self, F, mu, c):
        """``p = (mu - dpsi/dc)/Omega`` of `eq:constbody`_2 at the field's c (the multiplier's value
        at a solution)."""
        m = self.material
        return fr.body_pressure(mu, fr.volume_ratio(c, m.lambda_o, m.omega), chi=self.chi, lambda_o=m.lambda_o,
                                omega=m.omega, T=self.T)


class CompressibleBody(IncompressibleBody):
    """The peer's body of compressible constituents (:mod:`gelsurf.compressible`): c is a field
    of its own, ``xi = Omega c``, and ``W = psi(F, c) - mu c`` is stationary in it where
    `eq:constbody`_2 holds."""

    compressible = True

    def concentration(self, F, xi=None):
        """c per mesh volume, ``xi / Omega``."""
        return xi / self.material.omega

    def grand_energy(self, F, mu, c):
        """The network, mixing and volumetric energies less ``mu c``."""
        m, J = self.material, ng.Det(F)
        return (cm.network_energy(ng.InnerProduct(F, F), J, G=m.G)
                + cm.mixing_energy_density(c, chi=self.chi, omega=m.omega, T=self.T)
                + cm.volumetric_energy(J, c, K=m.bulk_modulus, omega=m.omega) - mu * c)

    def potential_excess(self, F, c):
        """By how much the energy's c-derivative exceeds the peer's potential (J/mol); the
        solvent balance takes it off (:func:`compressible.potential_excess`)."""
        return cm.potential_excess(ng.Det(F), c, K=self.material.bulk_modulus, omega=self.material.omega)

    def free_energy(self, F, c):
        m, J = self.material, ng.Det(F)
        return (cm.network_energy(ng.InnerProduct(F, F), J, G=m.G)
                + cm.volumetric_energy(J, c, K=m.bulk_modulus, omega=m.omega)
                + cm.mixing_energy_density(c, chi=self.chi, omega=m.omega, T=self.T))

    def pressure(self, F, mu, c):
        return cm.pressure(ng.Det(F), c, K=self.material.bulk_modulus, omega=self.material.omega)

    def network_stress(self, F):
        return self.material.G * (F - ng.Inv(F).trans)

    def reference_moduli(self):
        raise ConfigError("the block preconditioner's moduli are those of the paper's incompressible constituents")


class MembraneLaw:
    """A membrane's energy psi_s (the paper's thickness integral of `eq:flory3d`) with c_s
    eliminated by `eq:areaconstraint`, its surface tension, pressure and mobility.

    Parameters
    ----------
    membrane : Membrane
    T, chi_s : ngsolve.Parameter
    """

    def __init__(self, membrane, T, chi_s):
        self.membrane, self.T, self.chi_s = membrane, T, chi_s

    def concentration(self, delta, Js):
        """c_s per reference area, `eq:areaconstraint`."""
        m = self.membrane
        return fr.concentration(delta * Js, m.lambda_so, m.omega_s)

    def grand_energy(self, Fs, delta, Js, mu):
        """``psi_s - mu c_s - c_n delta`` plus the surface tension's ``gamma (J_s - tr F^ + 1)``
        (zero with the stress at the reference state; docs/theory.md#surface-tension)."""
        m = self.membrane
        return fr.membrane_grand_energy(ng.InnerProduct(Fs, Fs), delta, Js, mu, Gs=m.Gs, chi_s=self.chi_s,
                                        lambda_so=m.lambda_so, h=m.h, omega=m.omega, T=self.T,
                                        c_n=m.c_n) + m.surface_tension * (Js - ng.Trace(Fs) + 1)

    def free_energy(self, Fs, delta, Js):
        """psi_s per reference area."""
        m = self.membrane
        return fr.membrane_energy(ng.InnerProduct(Fs, Fs), delta, Js, Gs=m.Gs, chi_s=self.chi_s,
                                  lambda_so=m.lambda_so, h=m.h, omega=m.omega, T=self.T)

    def pressure(self, delta, Js):
        """p_s, `eq:constsurfpress`."""
        m = self.membrane
        return fr.membrane_pressure(delta, Js, Gs=m.Gs, lambda_so=m.lambda_so, h=m.h, c_n=m.c_n)

    def mobility(self, cs):
        """``c_s D_s / RT`` of the surface flux `eq:fluxsurf`."""
        return cs * self.membrane.Ds / (fr.R_GAS * self.T)


# The material constants that the forms can carry as NGSolve Parameters, for their sensitivities
# (:mod:`gelsurf.sensitivity`): "MATERIAL.ATTRIBUTE", of the body or of the one membrane.
DIFFERENTIABLE = ("body.G", "body.lambda_o", "body.D", "body.omega", "body.chi",
                  "membrane.Gs", "membrane.lambda_so", "membrane.h", "membrane.Ds", "membrane.omega", "membrane.chi_s")


def law_number(name):
    """("body.chi" or "membrane.chi_s", the number's name) that ``name`` = "body.chi.NUMBER" or
    "membrane.chi_s.NUMBER" names (a number of a chi(T) law, e.g. "membrane.chi_s.T_t"); None else."""
    of, _, number = name.rpartition(".")
    return (of, number) if of in ("body.chi", "membrane.chi_s") else None


class Parametrised:
    """A material whose attributes ``names`` are NGSolve Parameters at its values, the others its
    own: the laws built on it read the Parameters, which the forms can be differentiated by."""

    def __init__(self, material, names):
        self.material = material
        self.parameters = {name: ng.Parameter(float(getattr(material, name))) for name in names}

    def __getattr__(self, name):
        parameters = self.__dict__["parameters"]
        return parameters[name] if name in parameters else getattr(self.__dict__["material"], name)

    @property
    def omega_s(self):
        """A membrane's ``Omega / h`` (`eq:areaconstraint`) of the Parameters."""
        return self.omega / self.h


class Laws:
    """The laws of a body and its membranes, and the Parameters they share.

    Parameters
    ----------
    mesh : ngsolve.Mesh
    body : BodyMaterial or BodyRegions
    materials : dict
        {region or None: BodyMaterial}, one chi(T) law each.
    membranes : tuple of Membrane
    T0 : float
        The initial temperature (K).
    parameters : sequence of str
        Names of :data:`DIFFERENTIABLE` that the laws take as Parameters (``self.parameters``,
        name -> Parameter), for one body material and at most one membrane.
    formulation : str
        "u-mu" or "u-p-mu" (:data:`gelsurf.layout.FORMULATIONS`): the body's law then is a
        :class:`ConstrainedBody`.
    """

    def __init__(self, mesh, body, materials, membranes, T0, parameters=(), formulation="u-mu"):
        self.T = ng.Parameter(T0)
        self._chi_laws = [(ng.Parameter(float(m.chi(T0))), m.chi) for m in materials.values()]
        chi = (self._chi_laws[0][0] if len(self._chi_laws) == 1 else
               mesh.MaterialCF({name: param for name, (param, _) in zip(materials, self._chi_laws)}))
        names = {"body": [], "membrane": []}  # the attributes made Parameters, chi and chi_s apart
        for given in parameters:  # a chi law's number is read through the law's chi Parameter
            name, number = law_number(given) or (given, None)
            if name not in DIFFERENTIABLE:
                raise ConfigError(f"sensitivity to {given!r}: not one of {', '.join(DIFFERENTIABLE)}, or a number of "
                                  f"a chi law (body.chi.NUMBER, membrane.chi_s.NUMBER)")
            of, attribute = name.split(".")
            if of == "body" and len(materials) > 1:
                raise ConfigError(f"sensitivity to {given}: the body has {len(materials)} materials, not one")
            if of == "membrane" and len(membranes) != 1:
                raise ConfigError(f"sensitivity to {given}: the problem has {len(membranes)} membranes, not one")
            law = getattr(body if of == "body" else membranes[0], attribute)
            if number is not None and number not in chi_numbers(law):
                raise ConfigError(f"sensitivity to {given}: its law {type(law).__name__} has no number {number!r} "
                                  f"(it has {', '.join(chi_numbers(law))})")
            if number is None and attribute.startswith("chi") and not isinstance(law, ConstantChi):
                listed = ", ".join(f"{name}.{n}" for n in chi_numbers(law))
                raise ConfigError(f"sensitivity to {given}: its law is {type(law).__name__}, not a constant"
                                  + (f" (name one of its numbers: {listed})" if listed else ""))
            if not attribute.startswith("chi"):
                names[of].append(attribute)
        material = Parametrised(body, names["body"]) if names["body"] else body
        kind = (CompressibleBody if math.isfinite(body.bulk_modulus) else
                ConstrainedBody if formulation == "u-p-mu" else IncompressibleBody)
        self.body = kind(material, self.T, chi)
        self.membranes = tuple(MembraneLaw(Parametrised(m, names["membrane"]) if names["membrane"] else m, self.T,
                                           ng.Parameter(float(m.chi_s(T0)))) for m in membranes)
        chis = {"body.chi": self._chi_laws[0][0], "membrane.chi_s": self.membranes[0].chi_s if membranes else None}
        self.parameters = {}
        for given in parameters:
            name = (law_number(given) or (given,))[0]
            self.parameters[given] = chis[name] if name in chis else \
                (material if name.startswith("body.") else self.membranes[0].membrane).parameters[name.split(".")[1]]

    def set_temperature(self, T):
        """T and every chi(T), chi_s(T) law at it."""
        self.T.Set(T)
        for param, law in self._chi_laws:
            param.Set(float(law(T)))
        for m in self.membranes:
            m.chi_s.Set(float(m.membrane.chi_s(T)))
