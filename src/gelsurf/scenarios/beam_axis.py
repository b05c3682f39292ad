"""The deformed axis of a beam along x: its stretch, curvature and chord (the quantities
of the paper's plane-bending bilayer model, after `fig:crawler`)."""

from __future__ import annotations

import numpy as np

from .. import parallel


def axis_points(problem, z_axis, X):
    """Deformed (x, z) of the fibre y = 0, z = ``z_axis`` at the reference abscissae ``X``."""
    points = [(x, 0.0, z_axis) for x in X]
    d = parallel.point_values(problem.mesh, [problem.displacement()], points)
    return np.asarray(X) + d[:, 0], z_axis + d[:, 2]


def stretch_and_curvature(X, x, z, mirrored=False):
    """(Lambda_o, kappa) of the fibre through the deformed points (x, z) of reference
    abscissae ``X``: its length per reference length, and the curvature of the circle
    fitted to it (algebraically; stable for a straight fibre), positive when the fibre
    arches with its ends down (as in :mod:`gelsurf.bilayer`).  ``mirrored``: the points
    are one half of a fibre symmetric about the plane x = X[0] (fitted with their mirror)."""
    stretch = float(np.sum(np.hypot(np.diff(x), np.diff(z))) / (X[-1] - X[0]))
    if mirrored:
        x = np.concatenate([2 * x[0] - x[:0:-1], x])
        z = np.concatenate([z[:0:-1], z])
    scale = (x.max() - x.min()) / 2
    xs, zs = (x - x.mean()) / scale, (z - z.mean()) / scale
    a, b, c, d = np.linalg.svd(np.c_[xs**2 + zs**2, xs, zs, np.ones_like(xs)])[2][-1]
    curvature = 2 * abs(a) / np.sqrt(b**2 + c**2 - 4 * a * d) / scale
    middle = len(z) // 2
    ends_down = z[middle] > (z[0] + z[-1]) / 2
    return stretch, float(curvature if ends_down else -curvature)


def local_curvature(x, z, window):
    """Curvature along the deformed fibre (1/m) at its points: the turning of its chord
    angle over ``window`` points on either side per arc length between them (wider than
    an element: the curvature of a P2 displacement jumps from element to element).
    NaN within ``window`` of the ends."""
    angle = np.unwrap(np.arctan2(np.diff(z), np.diff(x)))
    s = np.r_[0.0, np.cumsum(np.hypot(np.diff(x), np.diff(z)))]
    middle = 0.5 * (s[1:] + s[:-1])  # where each chord angle applies
    kappa = np.full(len(x), np.nan)
    w = window
    kappa[w:-w] = -(angle[w:] - angle[:-w])[: len(x) - 2 * w] / (middle[w:] - middle[:-w])[: len(x) - 2 * w]
    return kappa


def predicted_chord(Lambda_o, kappa, length, depth):
    """Chord between the ends of the fibre ``depth`` below the axis (on the coated side)
    of a beam of reference ``length`` bent uniformly with axis stretch ``Lambda_o`` and
    curvature ``kappa``, its sections plane and stretched by ``Lambda_o`` across too (the
    paper's ``lambda(z) = Lambda_o (1 + z Lambda_o kappa)``)."""
    arc = Lambda_o * length
    if abs(kappa) * arc < 1e-8:
        return arc * (1 - depth * Lambda_o * kappa)
    radius = 1 / kappa - depth * Lambda_o
    return 2 * radius * np.sin(arc * kappa / 2)
