"""The forms' integrands as machine code (NGSolve's ``Compile(realcompile=True)``).

Interpreted (the default), an integrand is evaluated by NGSolve's expression tree with
common subexpressions merged (``Compile()``).  Native, it is written out as C++, compiled
and loaded when the problem is built: on the peer's cube (P2, 384 tetrahedra) a tangent
assembly takes 0.16 s instead of 0.32 s and a residual 0.011 s instead of 0.025 s
(BENCHMARKS.md), for a compile of about 25 s per process.  NGSolve's compiler wrapper uses
``ccache`` where it is installed, which brings a repeated compile of the same forms down to
about 5 s.  It needs a C++ compiler on the machine.
"""

from __future__ import annotations

import os
import shutil
import sysconfig
import tempfile

from .errors import ConfigError


def _compiler_ready():
    """Put NGSolve's ``ngscxx`` (beside this Python's scripts, perhaps not on PATH in an
    unactivated environment) on PATH; ConfigError if it or a C++ compiler is missing."""
    if shutil.which("ngscxx") is None:
        os.environ["PATH"] = os.pathsep.join([sysconfig.get_path("scripts"), os.environ.get("PATH", "")])
    if shutil.which("ngscxx") is None:
        raise ConfigError("native code: NGSolve's compiler wrapper ngscxx is not found (is ngsolve installed "
                          "in this Python?)")
    if not any(shutil.which(name) for name in ("g++", "c++", "clang++")):
        raise ConfigError("native code needs a C++ compiler (g++, c++ or clang++ on PATH); run without it")


def compiled(integrand, native, maxderiv=2):
    """``integrand`` (a coefficient function) compiled: interpreted, or with ``native`` as
    machine code for its derivatives up to ``maxderiv`` (2 for an energy, whose residual and
    tangent are its first and second; 1 for a form linear in the test function), its sources
    written in a temporary folder of this process's own (NGSolve would leave them in the
    system's), removed once the code is loaded."""
    if not native:
        return integrand.Compile()
    _compiler_ready()
    previous = os.environ.get("TMPDIR")
    with tempfile.TemporaryDirectory(prefix="gelsurf-native-") as folder:
        os.environ["TMPDIR"] = folder
        try:
            return integrand.Compile(realcompile=True, maxderiv=maxderiv, wait=True)
        finally:
            if previous is None:
                del os.environ["TMPDIR"]
            else:
                os.environ["TMPDIR"] = previous
