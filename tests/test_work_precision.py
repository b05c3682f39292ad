"""The work-precision benchmark's bookkeeping (benchmarks/work_precision.py,
docs/theory.md#work-precision): a peer runner's log read into a history at the report
times, and the speed-up at each peer's published run picked from the race's runs."""

import importlib.util
from pathlib import Path

_found = importlib.util.spec_from_file_location(
    "work_precision", Path(__file__).resolve().parents[1] / "benchmarks" / "work_precision.py")
wp = importlib.util.module_from_spec(_found)
_found.loader.exec_module(wp)

# a run.log of the FEniCSx runner on 900 s steps (as fenicsx_gel02.py prints it), and one DIAG
# line of the legacy runner's longer format: the history keeps the report times 0.5, 1, ..., 3 h
LOG = "NDOFS_TOTAL 456 N 2 CELL hexahedron dolfinx 0.5.2\n" + "".join(
    f"DIAG t={900.0 * k:.1f} step={k} iters=4 stretch_corner={1 + k / 100:.6f} vol_ratio={1 + k / 10:.6f} "
    f"wall={k / 10:.1f}\n" for k in range(1, 12)) + (
    "DIAG t=10800.0 step=12 iters=3 conv=True u_corner=(1e-3,1e-3,1e-3) stretch_corner=1.120000 "
    "vol_ratio=2.200000 J13=1.300000 mean_c=1e-1 c_center=1e-1 mu_bc=-1e-3 wall=1.3\n"
    "SUMMARY N=2 cell=hexahedron steps=12 newton_total=47 loop_wall_s=1.25 final_t=10800.0\n")


def test_peer_log_keeps_the_report_times():
    """Of twelve DIAG lines, those at 0.5, 1, ..., 3 h, and the SUMMARY's fields as printed."""
    history, summary, steps = wp.peer_log(LOG)
    assert history == {"times_h": [0.5, 1.0, 1.5, 2.0, 2.5, 3.0],
                       "volume_ratio": [1.2, 1.4, 1.6, 1.8, 2.0, 2.2],
                       "corner_stretch": [1.02, 1.04, 1.06, 1.08, 1.10, 1.12]}
    assert summary == {"N": "2", "cell": "hexahedron", "steps": "12", "newton_total": "47", "loop_wall_s": "1.25",
                       "final_t": "10800.0"}
    assert steps == 12


def run(code, error, wall, loop, **settings):
    """A run record of the fields speedups() reads."""
    return {"code": code, "settings": settings, "max_rel_error": error, "wall_s": wall, "loop_s": loop}


def test_speedup_is_the_fastest_gelsurf_run_as_accurate_as_each_published_peer_run():
    """Legacy 10^3 and FEniCSx 5^3 hexahedra at 200 s only (not the more accurate other peer runs);
    the rival is the fastest whole process among the gelsurf runs at most as wrong."""
    legacy = run("peer", 0.006, 700.0, 690.0, boxes=10, dt_s=200.0)
    fenicsx = run("fenicsx-peer", 0.011, 60.0, 20.0, boxes=5, dt_s=200.0, cell="hexahedron")
    coarse, fast, fine = (run("gelsurf", 0.02, 2.0, 1.0, boxes=1), run("gelsurf", 0.004, 4.0, 2.0, boxes=2),
                          run("gelsurf", 0.001, 40.0, 30.0, boxes=3))
    runs = [legacy, fenicsx, run("fenicsx-peer", 0.0005, 90.0, 50.0, boxes=5, dt_s=200.0, cell="tetrahedron"),
            run("peer", 0.0005, 30.0, 25.0, boxes=5, dt_s=200.0), fine, coarse, fast]
    brief = {k: fast[k] for k in ("code", "settings", "max_rel_error", "wall_s", "loop_s")}
    assert wp.speedups(runs) == [
        {"peer": legacy, "gelsurf": brief, "wall_ratio": 175.0, "loop_ratio": 345.0},
        {"peer": fenicsx, "gelsurf": brief, "wall_ratio": 15.0, "loop_ratio": 10.0}]
    fenicsx_alone = [fenicsx, coarse]  # no gelsurf run as accurate
    assert wp.speedups(fenicsx_alone) == [{"peer": fenicsx, "gelsurf": None, "wall_ratio": None, "loop_ratio": None}]
