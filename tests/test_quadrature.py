"""The forms' quadrature order (GelProblem's ``integration_order``).  At the reference state the
tangent's integrands are polynomials of degree 2 (order - 1) on straight elements, so that
order integrates it exactly: the tangent equals the default (order 2 ``order``) to round-off.
Away from it the integrands are not polynomials and the two differ, so the option reaches the
forms.  A value that is not an order is refused, naming it."""

import numpy as np
import pytest

from gelsurf import compressible
from gelsurf.body import BodyMaterial
from gelsurf.errors import ConfigError
from gelsurf.history import Exponential

G, CHI, LO = 1e4, 0.2, 1.5
PEER_BODY = BodyMaterial(G=G, lambda_o=LO, D=1e-9, chi=CHI, mobility="current", bulk_modulus=1e3 * G)


def tangent(p, perturbation=0.0):
    """The tangent of a unit step at the initial state plus ``perturbation`` (an array or 0), dense."""
    p.params.dt.Set(1.0)
    p.state.vec.FV().NumPy()[:] += perturbation
    p.form.AssembleLinearization(p.state.vec)
    p.state.vec.FV().NumPy()[:] -= perturbation
    return p.form.mat.AsVector().FV().NumPy().copy()


@pytest.mark.parametrize("order", [2, 3])
@pytest.mark.parametrize("peer", [False, True], ids=["paper", "peer"])
def test_reduced_order_integrates_the_reference_tangent_exactly(cube, order, peer):
    options = {"body": PEER_BODY} if peer else {}
    bath = Exponential(compressible.bath_potential(LO, chi=CHI, T=298.0), 0.0, 5.0) if peer else None
    build = (lambda **q: cube(bath, order=order, **options, **q)) if peer else (
        lambda **q: cube(Exponential(0.0, 0.0, 1.0), order=order, **q))
    default, reduced = build(), build(integration_order=2 * (order - 1))
    a, b = tangent(default), tangent(reduced)
    assert np.abs(a).max() > 0
    assert np.abs(a - b).max() <= 1e-11 * np.abs(a).max()
    kick = 1e-6 * np.random.default_rng(1).standard_normal(default.space.ndof)
    a, b = tangent(default, kick), tangent(reduced, kick)
    assert np.abs(a - b).max() > 1e-8 * np.abs(a).max()


@pytest.mark.parametrize("value", [0, -2, 2.5, "6"])
def test_an_integration_order_that_is_not_one_is_refused(cube, value):
    with pytest.raises(ConfigError, match=f"integration_order = {value!r}"):
        cube(Exponential(0.0, 0.0, 1.0), integration_order=value)
