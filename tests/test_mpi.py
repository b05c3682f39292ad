"""GelProblem distributed with MPI (docs/mpi.md): the same free-swelling and
coated cube steps on 3 ranks (rank 0 keeps no elements, so 2 workers share the mesh) as
serially, compared vertex by vertex, in volume, solvent and bath inflow (reduced over the
ranks) by benchmarks/mpi_smoke.py; GelProblem's own admissibility check agrees across ranks.
Then ``mpiexec gelsurf run`` end to end against the serial run (free swelling, drug release),
and stopped by SIGTERM and resumed.  Needs the ``mpi`` extra
(mpi4py and the MPICH wheel, installed by ``make test``); skipped without it."""

import importlib.util
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gelsurf import direct
from gelsurf.output import PROCESS_KEYS

ROOT = Path(__file__).resolve().parents[1]
MPIEXEC = shutil.which("mpiexec", path=str(Path(sys.executable).parent)) or shutil.which("mpiexec")

pytest.importorskip("mpi4py")
pytestmark = pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec (pip install gelsurf[mpi])")
# Under mpiexec "auto" factorises with MUMPS through PETSc where PETSc is installed (make test-petsc:
# Debian's PETSc and Open MPI), else with UMFPACK on the matrix gathered to rank 0 (gelsurf[mpi]: MPICH).
PETSC = all(importlib.util.find_spec(name) for name in ("petsc4py", "ngsPETSc"))
OPEN_MPI = MPIEXEC is not None and "Open" in subprocess.run([MPIEXEC, "--version"], capture_output=True,
                                                             text=True).stdout


def _own_lines(stderr):
    """The lines of ``stderr`` that the ranks wrote: Open MPI's mpiexec adds its own notes on a
    non-zero exit, after them, in boxes of dashes."""
    return stderr.split("-" * 20)[0].strip().splitlines()


def _mpiexec_env():
    return dict(os.environ, OMP_NUM_THREADS="1",
                PYTHONPATH=os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]))


@pytest.mark.slow  # runs under mpiexec
def test_three_ranks_give_the_serial_sensitivities():
    """The coated cube's d volume / d G, chi, D and Gs after its steps on 3 ranks, against serial
    (on the gathered direct solver; with PETSc, on its distributed MUMPS)."""
    argv = [MPIEXEC, "-n", "3", sys.executable, str(ROOT / "benchmarks" / "mpi_smoke.py"), "--rtol", "1e-8",
            "--coated", "--sensitivities"]
    proc = subprocess.run(argv, env=_mpiexec_env(), capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    compared = re.findall(r"d volume / d (\S+)\s+relative difference (\S+)\s+ok", proc.stdout)
    assert [name for name, _ in compared] == ["body.G", "body.chi", "body.D", "membrane.Gs"], proc.stdout
    assert f"distributed {'PetscMumps' if PETSC else 'Direct'}" in proc.stdout and "PASS" in proc.stdout


@pytest.mark.parametrize("coated", [False, True], ids=["free-swelling", "coated"])
@pytest.mark.slow  # runs under mpiexec
def test_three_ranks_give_the_serial_steps(coated):
    env = _mpiexec_env()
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
    assert f"distributed {'PetscMumps' if PETSC else 'Direct'}" in out
    local = re.search(r"elements per rank (\[[^\]]*\])", out).group(1)
    assert local.startswith("[0,") and local.count(",") == 2  # rank 0 empty, two workers hold the mesh


def _gelsurf(*args, ranks=None, timeout=600):
    launcher = [MPIEXEC, "-n", str(ranks)] if ranks else []
    return subprocess.run([*launcher, sys.executable, "-m", "gelsurf", *args], env=_mpiexec_env(),
                          capture_output=True, text=True, timeout=timeout)


def _sets(settings):
    return [arg for s in settings for arg in ("--set", s)]


def _flat(data, prefix=""):
    """{dotted key: leaf} of nested dicts and lists (list items keyed by their index)."""
    items = data.items() if isinstance(data, dict) else enumerate(data)
    out = {}
    for key, value in items:
        nested = isinstance(value, (dict, list)) and not (isinstance(value, list)
                                                          and all(isinstance(v, str) for v in value))
        out.update(_flat(value, f"{prefix}{key}.") if nested and value else {prefix + str(key): value})
    return out


WALL_CLOCK = {"started", "finished", "wall_time_s", "solve_wall_time_s", *PROCESS_KEYS}
# The first 2 000 s of free swelling (20 steps): the transient, where every field moves.  The bare
# cube is not run end to end: test_three_ranks_give_the_serial_steps compares its steps.
SHORT = ["time.t_end=2e3", "time.outputs=10"]


def _assert_agree(a, b, folder_a, folder_b):
    """The flat summaries ``a``, ``b`` and the CSV files of two runs agree: counts (steps, Newton
    iterations, elements, DOFs), names and file lists exactly, every other number to 1e-10 and every
    CSV value to 1e-9 of its column's size.  A relative error |x/y - 1| (a key ending in ``_error``)
    agrees to 1e-10 absolute: that is x/y to 1e-10.  A balance error is round-off of the size of
    its difference, so relative agreement says nothing of it (distributed MUMPS moved the spreading
    drop's 1.5e-9 by up to 1.4e-12 from the serial run)."""
    assert a.keys() == b.keys()
    for key in sorted(k for k in a if k.rsplit(".", 1)[-1] not in WALL_CLOCK):
        if isinstance(a[key], float):  # abs 1e-12: other round-off quantities (a straight beam's curvature)
            absolute = 1e-10 if key.endswith("_error") else 1e-12
            assert b[key] == pytest.approx(a[key], rel=1e-10, abs=absolute), key
        else:
            assert b[key] == a[key], key
    csvs = [name for name in a["files"] if name.endswith(".csv")]
    assert csvs
    for name in csvs:
        ta, tb = (np.genfromtxt(f / name, delimiter=",", names=True) for f in (folder_a, folder_b))
        assert ta.dtype.names == tb.dtype.names and ta.shape == tb.shape, name
        for column in ta.dtype.names:
            x, y = ta[column], tb[column]
            assert np.array_equal(np.isnan(x), np.isnan(y)), (name, column)  # curvature is NaN near the ends
            assert np.all(np.abs(y - x)[~np.isnan(x)] <= 1e-9 * np.nanmax(np.abs(x))), (name, column)


@pytest.mark.parametrize("scenario, settings", [
    ("free-swelling", ["membrane.coated=true", *SHORT]), ("free-swelling", ["geometry.shape='disk'", *SHORT]),
    ("drug-release", []), ("crawler", []), ("bilayer-comparison", ["comparison.chi_s=[0.2, 0.4]"]),
    ("spreading", ["model.axisymmetric=true", "supply.uptake_fraction=0.002", "membrane.Ds_over_D=100"]),
    ("model", ["time.t_end=50000.0", "time.outputs=5"]),
    ("free-swelling", ["membrane.coated=true", "model.formulation='u-p-mu'", *SHORT])],
    ids=["coated-cube", "curved-disk", "drug-release", "crawler", "bilayer-comparison", "spreading", "model",
         "coated-cube-u-p-mu"])
@pytest.mark.slow  # each scenario under mpiexec and serially
def test_mpiexec_gelsurf_run_gives_the_serial_result(tmp_path, scenario, settings):
    """``mpiexec -n 3 gelsurf run`` (the mesh made on rank 0 and split over two workers) gives
    the serial run's summary and CSV files: the same steps, Newton iterations, mesh and DOF
    counts, every other number to 1e-10 and every CSV value to 1e-9 of its column's size.  The
    curved disk checks that the workers' parts are curved to the true rim as the serial mesh is;
    drug release adds the solute's reductions and the r-z section gathered for the figure; the
    crawler the friction edges' reactions (summed over the ranks: the same stick/slide
    decisions) and the beam axis evaluated where each rank holds it; bilayer-comparison both
    the membrane and the meshed-layer models; spreading its surface probes (NaN outside); the model
    file the drug capsule example past its switch-off: a Gmsh mesh read on rank 0, curved by its
    second-order nodes on each rank, and the rigid-body check over all ranks' DOFs; the coated cube
    in the u-p-mu formulation the condensed tangent's local solves on each rank."""
    sets = _sets(settings)
    if scenario == "model":
        sets += ["--config", str(Path(__file__).resolve().parents[1] / "examples" / "drug-capsule" / "capsule.toml")]
    serial, distributed = tmp_path / "serial", tmp_path / "mpi"
    for folder, ranks in ((serial, None), (distributed, 3)):
        mesh = [] if scenario == "model" else ["--mesh", "coarse"]  # a model file brings its own mesh
        proc = _gelsurf("run", scenario, *mesh, *sets, "--out", str(folder), ranks=ranks)
        assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.count(f"{scenario} complete") == 1  # rank 0 alone reports
    a, b = (_flat(json.loads((f / "summary.json").read_text())) for f in (serial, distributed))
    assert b.pop("mpi_ranks") == 3 and b["status"] == "complete"
    assert b.pop("linear_solver.factorisation") == ("petsc-mumps" if PETSC else "umfpack")
    assert a.pop("linear_solver.factorisation") == direct.default_inverse()
    assert b.pop("linear_solver.small_max_free_dofs") == 0 and a.pop("linear_solver.small_max_free_dofs") > 0
    assert b.pop("linear_solver.small_factorisation") is None
    assert a.pop("linear_solver.small_factorisation") == direct.small_factorisation()[0]
    _assert_agree(a, b, serial, distributed)
    if (distributed / "timings.json").exists():  # the time split of every rank: rank 0 assembles nothing
        by_rank = json.loads((distributed / "timings.json").read_text())["time_split_s"]["by_rank"]
        workers = min(r["assembly"] for r in by_rank[1:])
        assert len(by_rank) == 3 and by_rank[0]["assembly"] < 0.1 * workers
    for pvd in distributed.glob("*.pvd"):  # VTK: one piece per worker
        assert sorted(set(re.findall(r'part="(\d+)"', pvd.read_text()))) == ["1", "2"], pvd.name


@pytest.mark.skipif(not PETSC, reason="petsc-iterative needs PETSc (make test-petsc)")
@pytest.mark.slow  # mpiexec runs
def test_mpiexec_petsc_iterative_gives_the_serial_petsc_iterative_result(tmp_path):
    """The bare cube's first 50 s in u–p–mu by GMRES with PETSc's PCFIELDSPLIT and GAMG
    (gelsurf.petsc_blocks), on 3 ranks and on one: the same steps, every number of the summary
    to 1e-8 and every CSV value to 1e-8 of its column's size.  GAMG aggregates each rank's part
    apart, so GMRES's iterations and Newton's (whose corrections are solved to 1e-4) may differ
    between the two; the states agree to Newton's tolerance."""
    sets = _sets(["model.formulation='u-p-mu'", "time.t_end=50.0", "time.outputs=2"])
    folders = {}
    for ranks in (None, 3):
        folders[ranks] = tmp_path / f"ranks-{ranks or 1}"
        proc = _gelsurf("run", "free-swelling", "--mesh", "coarse", *sets, "--solver", "petsc-iterative",
                        "--out", str(folders[ranks]), ranks=ranks)
        assert proc.returncode == 0, proc.stdout + proc.stderr
    a, b = (json.loads((folders[r] / "summary.json").read_text()) for r in (None, 3))
    assert a["steps"] == b["steps"] and b["mpi_ranks"] == 3
    for key, value in a.items():
        if isinstance(value, float) and key not in WALL_CLOCK and not key.endswith("balance_error"):
            assert b[key] == pytest.approx(value, rel=1e-8, abs=1e-14), key
    ta, tb = (np.genfromtxt(folders[r] / "timeseries.csv", delimiter=",", names=True) for r in (None, 3))
    for column in ta.dtype.names:
        assert np.all(np.abs(tb[column] - ta[column]) <= 1e-8 * np.abs(ta[column]).max()), column


def test_mpiexec_user_errors_are_one_message_and_exit_2(tmp_path):
    proc = _gelsurf("run", "free-swelling", "--set", "body.G=-1", "--out", str(tmp_path / "bad"), ranks=3,
                    timeout=120)
    assert proc.returncode == 2
    assert _own_lines(proc.stderr) == ["gelsurf: error: body.G = -1.0 is out of range: must be in [1, 1e12] Pa"]


@pytest.mark.parametrize("solver", ["direct", "petsc-mumps"] if PETSC else ["direct"])
@pytest.mark.slow  # mpiexec runs, stopped and resumed
def test_mpiexec_run_stopped_by_sigterm_resumes_to_the_same_result(tmp_path, solver):
    """SIGTERM to mpiexec (which passes it to every rank): the ranks agree to stop after the
    same step, each writes its part of the checkpoint, and ``mpiexec -n 3 gelsurf run --resume``
    then reproduces the uninterrupted 3-rank run: bit for bit with UMFPACK on the gathered matrix
    ("direct"); to round-off with distributed MUMPS ("petsc-mumps"), whose sums of contribution
    blocks follow the order in which the ranks' messages arrive, so that two uninterrupted runs
    differ in their last bits too (the steps and Newton iterations are the same, every number
    agrees to 1e-10).  The checkpoint is refused with another number of ranks."""
    from gelsurf.checkpoint import LATEST, CheckpointError, read

    argv = ["run", "free-swelling", "--mesh", "coarse", *_sets(["membrane.coated=true", *SHORT]),
            "--checkpoint-every", "3", "--solver", solver]
    reference, stopped = tmp_path / "reference", tmp_path / "stopped"
    assert _gelsurf(*argv, "--out", str(reference), ranks=3).returncode == 0
    proc = subprocess.Popen([MPIEXEC, "-n", "3", sys.executable, "-m", "gelsurf", *argv, "--out", str(stopped)],
                            env=_mpiexec_env(), text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 300
    while proc.poll() is None and time.monotonic() < deadline:
        try:
            if read(stopped / LATEST)[1]["stepping"]["stats"]["steps"] >= 3:
                break
        except CheckpointError:
            pass
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == (1 if OPEN_MPI else 143), stderr  # Open MPI's mpiexec reports a signalled job as 1
    assert stderr.count("interrupted by SIGTERM") == 1
    assert f"mpiexec -n 3 gelsurf run free-swelling --resume {stopped}" in stderr
    assert json.loads((stopped / "summary.json").read_text())["status"] == "partial"
    assert {f"checkpoint.rank{k}.npz" for k in (1, 2)} <= {p.name for p in stopped.iterdir()}

    for ranks, hint in ((None, "resume it with mpiexec -n 3"), (2, "resume it with mpiexec -n 3")):
        proc = _gelsurf("run", "free-swelling", "--resume", str(stopped), ranks=ranks, timeout=300)
        assert proc.returncode == 2 and hint in proc.stderr, proc.stderr
    proc = _gelsurf("run", "free-swelling", "--resume", str(stopped), "--solver", solver, ranks=3)
    assert proc.returncode == 0, proc.stderr
    a, b = (json.loads((f / "summary.json").read_text()) for f in (reference, stopped))
    assert b.pop("resumed_from") and a["linear_solver"] == b["linear_solver"]
    assert a["linear_solver"]["requested"] == solver
    if solver == "direct":
        assert (stopped / "timeseries.csv").read_bytes() == (reference / "timeseries.csv").read_bytes()
        timing = {"started", "finished", "wall_time_s", "solve_wall_time_s", "files", *PROCESS_KEYS}
        assert {k: v for k, v in b.items() if k not in timing} == {k: v for k, v in a.items() if k not in timing}
    else:
        _assert_agree(_flat(a), _flat(b), reference, stopped)
    assert not any(p.name.startswith("checkpoint") for p in stopped.iterdir())  # removed once complete
