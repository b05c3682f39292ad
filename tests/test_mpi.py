"""GelProblem distributed with MPI (issue 8, item 5; docs/mpi.md): the same free-swelling and
coated cube steps on 3 ranks (rank 0 keeps no elements, so 2 workers share the mesh) as
serially, compared vertex by vertex, in volume, solvent and bath inflow (reduced over the
ranks) by benchmarks/mpi_smoke.py; GelProblem's own admissibility check agrees across ranks.  Needs the ``mpi`` extra
(mpi4py and the MPICH wheel, installed by ``make test``); skipped without it."""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MPIEXEC = shutil.which("mpiexec", path=str(Path(sys.executable).parent)) or shutil.which("mpiexec")

pytest.importorskip("mpi4py")
pytestmark = pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec (pip install gelsurf[mpi])")


@pytest.mark.parametrize("coated", [False, True], ids=["free-swelling", "coated"])
def test_three_ranks_give_the_serial_steps(coated):
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=os.pathsep.join([str(ROOT / "src"),
                                                                            os.environ.get("PYTHONPATH", "")]))
    argv = [MPIEXEC, "-n", "3", sys.executable, str(ROOT / "benchmarks" / "mpi_smoke.py"), "--rtol", "1e-8"]
    proc = subprocess.run(argv + (["--coated"] if coated else []), env=env, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    assert "PASS" in out
    serial, distributed = re.search(r"serial (\[.*?\]), distributed (\[.*?\])", out).groups()
    assert serial == distributed  # the same Newton iterations, step by step
    differences = dict(re.findall(r"^  (\S.*?\S)\s+relative difference (\S+)", out, re.M))
    assert {"volume", "total solvent", "inflow from the bath", "u at vertices", "mu at vertices"} <= set(differences)
    assert max(float(v) for v in differences.values()) <= 1e-8
    local = re.search(r"elements per rank (\[[^\]]*\])", out).group(1)
    assert local.startswith("[0,") and local.count(",") == 2  # rank 0 empty, two workers hold the mesh
