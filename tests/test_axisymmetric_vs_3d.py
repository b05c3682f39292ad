"""The axisymmetric section and the 1/8 3-D model of the same disk give the same swelling."""

import csv

import numpy as np

from gelsurf.cli import main


def _volume_history(out, extra):
    args = ["run", "free-swelling", "--mesh", "coarse", "--out", str(out), "--set", "geometry.shape='disk'",
            "--set", "time.outputs=10", *extra]
    assert main(args) == 0
    with open(out / "timeseries.csv") as fh:
        rows = list(csv.DictReader(fh))
    return np.array([float(r["t"]) for r in rows]), np.array([float(r["volume_ratio"]) for r in rows])


def test_disk_histories_agree(tmp_path):
    t3, v3 = _volume_history(tmp_path / "3d", [])
    ta, va = _volume_history(tmp_path / "axi", ["--set", "model.axisymmetric=true"])
    np.testing.assert_allclose(t3, ta, rtol=1e-12)
    swelling3, swellinga = v3 - 1, va - 1
    # same physics, different meshes of the same disk: the swelling (V/V0 - 1) agrees to
    # within discretisation error at every recorded time, and both end at eq:chemeq2
    assert np.max(np.abs(swelling3 - swellinga)) < 0.02 * np.max(swellinga)
    assert abs(v3[-1] / va[-1] - 1) < 1e-5
