"""gelsurf.parallel in a serial run (the MPI paths are tested in test_mpi.py): every helper is
the plain serial operation, so serial runs are unchanged by it."""

import ngsolve as ng
import numpy as np
import pytest

from gelsurf import geometry, parallel
from gelsurf.errors import GelsurfError, MeshError


@pytest.fixture(scope="module")
def box():
    return geometry.box(2.0, 1.0, 1.0, maxh=0.5)


def test_serial_without_a_launcher():
    assert parallel.world() is None and parallel.ranks() == 1 and parallel.is_root()
    assert parallel.gather(3) == [3] and parallel.total(2.5) == 2.5 and parallel.maximum(-1.0) == -1.0


def test_point_values_are_the_fields_at_the_points(box):
    u = ng.GridFunction(ng.VectorH1(box, order=2))
    u.Set(ng.CF((ng.x * ng.y, ng.z, 1 + ng.x**2)))  # exact in P2
    f = ng.x + 2 * ng.y
    points = [(0.3, 0.2, 0.9), (1.7, 0.5, 0.1), (2.0, 1.0, 1.0)]
    values = parallel.point_values(box, [u, f], points)
    assert values.shape == (3, 4)
    for row, (x, y, z) in zip(values, points):
        assert row == pytest.approx([x * y, z, 1 + x**2, x + 2 * y], abs=1e-12)


def test_point_values_outside_the_mesh(box):
    points = [(0.5, 0.5, 0.5), (3.0, 0.5, 0.5)]
    values = parallel.point_values(box, [ng.CF(1.0)], points, outside=np.nan)
    assert values[0, 0] == 1.0 and np.isnan(values[1, 0])
    with pytest.raises(GelsurfError, match=r"point \(3.0, 0.5, 0.5\) is not in the mesh"):
        parallel.point_values(box, [ng.CF(1.0)], points)


def test_largest_and_an_empty_array():
    assert parallel.largest(np.array([1.0, 4.0, -7.0])) == 4.0
    assert parallel.largest(np.array([])) == 0.0 and parallel.largest(np.array([]), empty=-1.0) == -1.0


def test_mesh_size_and_errors_of_the_mesh_maker(box):
    assert parallel.mesh_size(box) == {"elements": box.ne, "vertices": box.nv}

    def bad():
        raise MeshError("no mesh here")

    with pytest.raises(MeshError, match="no mesh here"):
        parallel.mesh(bad)
    assert parallel.on_root(lambda: 7) == 7 and parallel.everywhere(lambda: 8) == 8
