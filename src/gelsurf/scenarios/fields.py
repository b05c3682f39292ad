"""VTK output of a problem's fields (ParaView), one file per written time: the body's
fields on the volume mesh and, with membranes, their fields on the boundary mesh."""

from __future__ import annotations

import ngsolve as ng


class FieldWriter:
    """Writes ``problem.fields()`` to ``<base>_<k>.vtu`` and ``problem.surface_fields()`` to
    ``<base>_surface_<k>.vtu`` (with .pvd series written by NGSolve); ``extra`` adds
    named fields of the body."""

    def __init__(self, problem, base, extra=None):
        self._outputs = [(self._vtk(problem, {**problem.fields(), **(extra or {})}, base), ng.VOL)]
        if problem.membranes:
            self._outputs.append((self._vtk(problem, problem.surface_fields(), f"{base}_surface"), ng.BND))

    @staticmethod
    def _vtk(problem, fields, filename):
        return ng.VTKOutput(problem.mesh, coefs=list(fields.values()), names=list(fields),
                            filename=str(filename), subdivision=1)

    def write(self, t):
        for vtk, vb in self._outputs:
            vtk.Do(time=t, vb=vb)
