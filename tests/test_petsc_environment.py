"""The environment of ``make test-petsc`` (docs/mpi.md, "The PETSc route on Debian 12"): of Debian's
Python packages it sees petsc4py and mpi4py only.  Debian's others would change what runs: with
Debian's FEniCSx, ngsPETSc imports its FEniCSx utilities, which need a newer FEniCSx, and fails.
Skipped where petsc4py is not Debian's."""

import importlib.util
import os
import pkgutil
import re
import sys

import pytest

# Debian's dist-packages directories, PETSc's among them (/usr/lib/petscdir/<version>/<arch>/lib/python3/...)
DEBIAN = re.compile(r"/usr/(local/)?lib/(python3[.\d]*/dist-packages|petscdir)(/|$)")


def from_debian(path):
    """Whether ``path``, its links followed, lies in one of Debian's dist-packages directories."""
    return DEBIAN.match(os.path.realpath(path)) is not None


PETSC4PY = importlib.util.find_spec("petsc4py")
pytestmark = pytest.mark.skipif(PETSC4PY is None or not from_debian(PETSC4PY.origin),
                                reason="no Debian petsc4py (make test-petsc)")


def test_only_petsc4py_and_mpi4py_are_importable_from_debian():
    """No directory of Debian's on sys.path, and among all importable top-level modules exactly
    petsc4py and mpi4py are Debian's files; FEniCSx's dolfinx is not importable."""
    assert not [entry for entry in sys.path if entry and from_debian(entry)]
    debian = set()
    for finder, name, _ in pkgutil.iter_modules():
        spec = finder.find_spec(name)
        if spec is not None and spec.origin is not None and from_debian(spec.origin):
            debian.add(name)
    assert debian == {"petsc4py", "mpi4py"}
    assert importlib.util.find_spec("dolfinx") is None


def test_petsc4py_and_mpi4py_load_debians_petsc_with_mumps_and_open_mpi():
    """The two load their system libraries: PETSc with MUMPS, on the Open MPI that mpi4py uses."""
    from mpi4py import MPI
    from petsc4py import PETSc

    assert PETSc.Sys.hasExternalPackage("mumps")
    assert MPI.Get_library_version().startswith("Open MPI")
    assert PETSc.COMM_WORLD.tompi4py().Get_size() == MPI.COMM_WORLD.Get_size() == 1
