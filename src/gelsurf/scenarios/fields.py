"""VTK output of a problem's fields (ParaView), one file per written time."""

from __future__ import annotations

import ngsolve as ng


class FieldWriter:
    """Writes ``problem.fields()`` to ``<base>_<k>.vtu`` (+ a .pvd series written by NGSolve)."""

    def __init__(self, problem, base):
        fields = problem.fields()
        self._vtk = ng.VTKOutput(problem.mesh, coefs=list(fields.values()), names=list(fields),
                                 filename=str(base), subdivision=1)

    def write(self, t):
        self._vtk.Do(time=t)
