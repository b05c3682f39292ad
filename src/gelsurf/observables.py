"""What a state means: every quantity of the paper as a coefficient function of a state's
fields, and the integrals reported (volume, solvent, free energy, VTK fields).

Every method takes a GridFunction of the problem's space (default: the current state), so
the same expressions serve the forms (of the previous state) and the output.
"""

from __future__ import annotations

import ngsolve as ng
import numpy as np

from . import parallel
from .body import area_stretch
from .layout import DISPLACEMENT, FLUXES, POTENTIAL, region


class StateFields:
    """The fields of a state, through its :class:`~gelsurf.layout.FieldLayout` and
    :class:`~gelsurf.laws.Laws`.  The base of :class:`gelsurf.problem.GelProblem`, which sets
    ``mesh``, ``kin``, ``layout``, ``laws``, ``membranes``, ``mu_scale``, ``pressure_scale``, ``state`` and
    ``solutes``, and for the solvent accounting ``bcs``, ``form``, ``params``, ``last_dt`` and ``_inflow``
    (None: not yet evaluated for the last step)."""

    def _gf(self, gf):
        return self.state if gf is None else gf

    # --- the body -------------------------------------------------------------------

    def displacement(self, gf=None):
        return self._gf(gf).components[DISPLACEMENT]

    def chemical_potential(self, gf=None):
        return self.mu_scale * self._gf(gf).components[POTENTIAL]

    def deformation_gradient(self, gf=None):
        return self.kin.F(self.displacement(gf))

    def volume_ratio(self, gf=None):
        return ng.Det(self.deformation_gradient(gf))

    def concentration(self, gf=None):
        """c per reference volume: `eq:swellingconstr`, or the field of a compressible body."""
        index = self.layout.concentration
        xi = None if index is None else self._gf(gf).components[index]
        return self.laws.body.concentration(self.deformation_gradient(gf), xi)

    def pressure(self, gf=None):
        """p of `eq:constbody`: in u–p–mu the field (the constraint's multiplier), else from mu and c."""
        if self.layout.pressure is not None:
            return self.pressure_scale * self._gf(gf).components[self.layout.pressure]
        return self.laws.body.pressure(self.deformation_gradient(gf), self.chemical_potential(gf),
                                       self.concentration(gf))

    def free_energy_density(self, gf=None):
        """psi per reference volume (`eq:flory3d`, or the peer's energies)."""
        return self.laws.body.free_energy(self.deformation_gradient(gf), self.concentration(gf))

    def cauchy_stress(self, gf=None):
        F = self.deformation_gradient(gf)
        J = ng.Det(F)
        S = self.laws.body.network_stress(F) - self.pressure(gf) * J * ng.Inv(F).trans
        return S * F.trans / J

    # --- the membranes --------------------------------------------------------------

    @property
    def membrane_region(self):
        """The union of the membranes' regions S ("a|b"; "" without membranes)."""
        return "|".join(m.region for m in self.membranes)

    def on_membranes(self, value):
        """``value(i)`` on membrane i's region, for every membrane, as one coefficient function."""
        if len(self.membranes) == 1:
            return value(0)
        return self.mesh.BoundaryCF({m.region: value(i) for i, m in enumerate(self.membranes)})

    def area_stretch(self, gf=None):
        return area_stretch(self.kin.surface_F(self.displacement(gf)))

    def thickness_stretch(self, gf=None):
        """delta on every S (`eq:balathick`)."""
        return self.on_membranes(lambda i: self.thickness_stretch_on(i, gf))

    def thickness_stretch_on(self, i, gf=None):
        """delta of membrane ``i``."""
        return self._gf(gf).components[self.layout.surface[i][0]]

    def surface_chemical_potential(self, gf=None):
        """mu_s on every S: the trace of mu (`eq:contcond`), or its own field on a resistive interface."""
        return self.on_membranes(lambda i: self.surface_potential_on(i, gf))

    def surface_potential_on(self, i, gf=None):
        """mu_s of membrane ``i`` (J/mol)."""
        s = self.layout.surface[i][1]
        return self.mu_scale * self._gf(gf).components[s] if s is not None else self.chemical_potential(gf)

    def surface_concentration(self, gf=None):
        """c_s from `eq:areaconstraint` on every S (mol per reference area)."""
        return self.on_membranes(lambda i: self.surface_concentration_on(i, gf))

    def surface_concentration_on(self, i, gf=None):
        return self.laws.membranes[i].concentration(self.thickness_stretch_on(i, gf), self.area_stretch(gf))

    def surface_pressure(self, gf=None):
        return self.on_membranes(lambda i: self.surface_pressure_on(i, gf))

    def surface_pressure_on(self, i, gf=None):
        return self.laws.membranes[i].pressure(self.thickness_stretch_on(i, gf), self.area_stretch(gf))

    # --- integrals ------------------------------------------------------------------

    def integrate(self, cf, boundary=None, edge=None):
        """Integral over the body, a named boundary or a named edge, with the axisymmetric weight
        (of the compiled integrand: the same number, bit for bit, each shared subexpression
        evaluated once)."""
        if edge is not None:
            return self._integral(cf, self.mesh.BBoundaries(edge))
        if boundary is not None:
            return self._integral(cf, self.mesh.Boundaries(boundary))
        return float(ng.Integrate((ng.CF(cf) * self.kin.weight).Compile(), self.mesh))

    def _integral(self, cf, region):
        return float(ng.Integrate((ng.CF(cf) * self.kin.weight).Compile(), self.mesh, region.VB(), definedon=region))

    def total_solvent(self):
        """Solvent in the body plus in the membranes (mol)."""
        total = self.integrate(self.concentration())
        for i, m in enumerate(self.membranes):
            total += self.integrate(self.surface_concentration_on(i), boundary=m.region)
        return total

    def volume(self):
        return self.integrate(self.volume_ratio())

    def grand_potential(self, mu_e):
        """``int psi - mu_e c``: the free energy of gel + bath, non-increasing while the gel
        relaxes in a bath of fixed ``mu_e`` with no external work."""
        total = self.integrate(self.free_energy_density() - mu_e * self.concentration())
        for i, (m, law) in enumerate(zip(self.membranes, self.laws.membranes)):
            Fs = self.kin.surface_F(self.displacement())
            psi_s = law.free_energy(Fs, self.thickness_stretch_on(i), self.area_stretch())
            total += self.integrate(psi_s - mu_e * self.surface_concentration_on(i), boundary=m.region)
        return total

    # --- solvent accounting: what entered in the last step ------------------------------

    @property
    def last_inflow(self):
        """Solvent that entered during the last step (mol): through the baths (the reaction
        of the solvent balance at their DOFs) and the prescribed fluxes.  Evaluated on
        first use, valid until the next step."""
        if self._inflow is None:
            self._inflow = self.bath_inflow() + self.last_dt * self.flux_rate()
        return self._inflow

    def bath_inflow(self):
        """Solvent that entered through the bath boundaries during the last solve (mol), from the
        residual of the solvent balance at the prescribed-mu DOFs (summed over the ranks of a
        distributed mesh: each holds its share of the residual)."""
        bath = self.layout.bath_dofs
        if self.mesh.comm.size == 1 and not bath.any():
            return 0.0
        r = self.state.vec.CreateVector()
        self.form.Apply(self.state.vec, r)
        inflow = -float(np.dot(r.FV().NumPy()[bath], self.layout.bath_weights)) / self.mu_scale
        return parallel.total(inflow, self.mesh)

    def flux_rate(self):
        """The prescribed fluxes' total supply rate now (mol/s)."""
        rate = 0.0
        for bc in self.bcs:
            if isinstance(bc, FLUXES):
                rate += float(self.params.of(bc).Get()) * self._integral(1.0, region(self.mesh, bc))
        return rate

    # --- output ---------------------------------------------------------------------

    def surface_fields(self):
        """Membrane fields on every S for VTK output (SI units): `eq:areaconstraint`,
        `eq:constsurfpress`, `eq:constmusurf`, `eq:constsurfstress`, `eq:fluxsurf`."""
        delta, Js = self.thickness_stretch(), self.area_stretch()
        Fs = self.kin.surface_F(self.displacement())
        C = Fs.trans * Fs

        def stress(i):  # dJ_s/dF^ = F^ (I1 I - C_s)/J_s, the 3x3 form of F^ C_s^*/J_s (F^ m = 0)
            m = self.membranes[i]
            return (m.Gs * m.h / m.lambda_so * Fs
                    - self.surface_pressure_on(i) * self.thickness_stretch_on(i) * Fs * (ng.Trace(C) * ng.Id(3) - C)
                    / Js)

        def flux(i):
            s = self.layout.surface[i][1]
            mobility = self.laws.membranes[i].mobility(self.surface_concentration_on(i))
            return -mobility * self.mu_scale * self.kin.surface_grad(self.state.components[s or POTENTIAL])

        return {"delta": delta, "J_s": Js, "J_s_delta": Js * delta, "c_s": self.surface_concentration(),
                "mu_s": self.surface_chemical_potential(), "p_s": self.surface_pressure(),
                "S_s": self.on_membranes(stress), "h_s": self.on_membranes(flux),
                "on_membrane": self.mesh.BoundaryCF({self.membrane_region: 1.0}, default=0.0)}

    def fields(self):
        """Named fields for VTK output (SI units)."""
        fields = {"displacement": self.displacement(), "mu": self.chemical_potential(),
                  "J": self.volume_ratio(), "c": self.concentration(), "p": self.pressure(),
                  "cauchy_stress": self.cauchy_stress()}
        fields.update({f"solute_{i}": s.c for i, s in enumerate(self.solutes)})
        return fields
