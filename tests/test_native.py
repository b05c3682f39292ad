"""Forms compiled to machine code (gelsurf.native) are the interpreted forms: a coated gel's
residual and tangent, and a compressible gel's (the open peer's equations), agree to round-off,
and so do three steps of swelling of the coated gel.  The compile
needs a C++ compiler; without one the option is refused with a clear message."""

import shutil

import numpy as np
import pytest

from gelsurf import compressible, native
from gelsurf.body import BodyMaterial
from gelsurf.equilibrium import bath_potential
from gelsurf.errors import ConfigError
from gelsurf.history import Exponential
from gelsurf.stepping import StepControl, integrate

G, CHI, LO, OMEGA, T, D = 1e4, 0.2, 1.5, 6e-5, 298.0, 1e-9
MU0 = bath_potential(LO, G=G, chi=CHI, omega=OMEGA, T=T)
HAS_COMPILER = any(shutil.which(name) for name in ("g++", "c++", "clang++"))


def coated_gel(coated_cube, native_code):
    """The body's and the membrane's energies and transport (every compiled integrand of the
    paper's model) on 2 x 2 x 2 boxes, swelling from a bath that drops to mu0/2 (the suite's
    coated cube, conftest.py)."""
    return coated_cube(Exponential(MU0, MU0 / 2, 5.0), native_code=native_code)


def compressible_gel(cube, native_code):
    """The open peer's equations (:mod:`gelsurf.compressible`, mobility in the current metric):
    every compiled integrand of a compressible body, on 2 x 2 x 2 boxes."""
    body = BodyMaterial(G=G, lambda_o=LO, D=D, chi=CHI, mobility="current", bulk_modulus=1e3 * G)
    mu0 = compressible.bath_potential(LO, chi=CHI, T=T)
    return cube(Exponential(mu0, 0.0, 5.0), body=body, native_code=native_code)


def assert_same_residual_and_tangent(interpreted, compiled, size):
    """Residual and tangent of the two problems agree to round-off at one state off equilibrium:
    the initial one plus the same random perturbation (``size`` times a standard normal) on every DOF."""
    assert compiled.native_code and not interpreted.native_code
    perturbation = size * np.random.default_rng(0).standard_normal(interpreted.space.ndof)
    residuals, tangents = [], []
    for p in (interpreted, compiled):
        p.params.dt.Set(1.0)
        p.state.vec.FV().NumPy()[:] += perturbation  # a state away from equilibrium: every term is nonzero
        r = p.state.vec.CreateVector()
        p.form.Apply(p.state.vec, r)
        p.form.AssembleLinearization(p.state.vec)
        residuals.append(r.FV().NumPy().copy())
        tangents.append(p.form.mat.AsVector().FV().NumPy().copy())
        p.state.vec.FV().NumPy()[:] -= perturbation
    for a, b in (residuals, tangents):
        assert np.all(np.isfinite(a)) and np.abs(a).max() > 0
        assert np.abs(a - b).max() <= 1e-12 * np.abs(a).max()


@pytest.mark.skipif(not HAS_COMPILER, reason="no C++ compiler on this machine")
@pytest.mark.slow  # compiles the coated gel's forms to C++
def test_native_forms_are_the_interpreted_forms(coated_cube):
    interpreted, compiled = coated_gel(coated_cube, False), coated_gel(coated_cube, True)
    assert_same_residual_and_tangent(interpreted, compiled, 1e-3)
    for p in (interpreted, compiled):  # from the initial state, three steps of swelling
        integrate(p, 15.0, StepControl(dt_initial=5.0, dt_max=5.0))
    a, b = (p.state.vec.FV().NumPy() for p in (interpreted, compiled))
    assert np.abs(a - b).max() <= 1e-9 * np.abs(a).max()


@pytest.mark.skipif(not HAS_COMPILER, reason="no C++ compiler on this machine")
@pytest.mark.slow  # compiles the compressible gel's forms to C++
def test_native_forms_of_a_compressible_body_are_the_interpreted_forms(cube):
    """Its potential excess and its transport are compiled to first derivatives only (maxderiv=1)."""
    assert_same_residual_and_tangent(compressible_gel(cube, False), compressible_gel(cube, True), 1e-6)


def test_without_a_compiler_native_code_is_a_clear_error(coated_cube, monkeypatch):
    monkeypatch.setattr(native.shutil, "which", lambda name: "/usr/bin/ngscxx" if name == "ngscxx" else None)
    with pytest.raises(ConfigError, match="C\\+\\+ compiler"):
        coated_gel(coated_cube, True)


def test_cli_flag_is_the_run_options_native_code(monkeypatch):
    import gelsurf.cli as cli
    from gelsurf import runner

    seen = []
    monkeypatch.setattr(runner, "run", lambda scenario, raw, folder, options: seen.append(options.native_code))
    assert cli.main(["run", "free-swelling", "--native-code"]) == 0
    assert cli.main(["run", "free-swelling"]) == 0
    assert seen == [True, False]
