"""Factorisations of small and mid-size tangents: the dense LU, MUMPS and PARDISO side by side, and
what importing each costs a run.

    python benchmarks/small_factorisations.py [--out docs/small_factorisations.json]

- **Factorisations.** The peer cube's tangent at its reference state (gel2_cube's ``--peer-model``
  problem, sdirk2) on 1-5 boxes of P2-P5, the free block factorised by each of
  ``gelsurf.direct.Direct``'s paths on one BLAS thread (Newton's), the mean of repeats after one
  warm-up (which makes MUMPS's and PARDISO's analysis: Newton keeps it, as here).
- **Imports.** Each module imported alone in a fresh interpreter after NGSolve (whose import every
  run pays): scipy's linear algebra (the dense LU's), python-mumps, py-mkl-pardiso.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import gel2_cube  # noqa: E402

from gelsurf.direct import Direct  # noqa: E402
from gelsurf.newton import one_blas_thread  # noqa: E402

SIZES = ((1, 3), (2, 2), (1, 4), (1, 5), (3, 2), (2, 3), (2, 4), (5, 2))  # (boxes, order)
IMPORTS = ("scipy.linalg", "mumps", "pymklpardiso")


def milliseconds(f, repeats, *args):
    f(*args)
    start = time.perf_counter()
    for _ in range(repeats):
        f(*args)
    return (time.perf_counter() - start) / repeats * 1e3


def factorisations():
    rows = []
    for boxes, order in SIZES:
        p = gel2_cube.problem(boxes=boxes, peer_model=True, order=order, scheme="sdirk2", time_tolerance=0.5)
        p.form.AssembleLinearization(p.state.vec)
        free = p.freedofs()
        row = {"boxes": boxes, "order": order, "dofs": p.space.ndof, "free_dofs": int(sum(free))}
        repeats = 5 if row["free_dofs"] > 1500 else 20
        with one_blas_thread():
            for name in ("dense LU", "mumps", "pardiso"):
                solver = Direct(None if name == "dense LU" else name)
                if name == "dense LU":
                    solver.dense_max_dofs = row["free_dofs"]
                row[f"{name}_ms"] = milliseconds(solver.factor, repeats, p.form.mat, free)
        rows.append(row)
        print(row, flush=True)
    return rows


def imports(repeats=3):
    out = {}
    for module in IMPORTS:
        code = f"import ngsolve, time; t = time.perf_counter(); import {module}; print(time.perf_counter() - t)"
        out[module] = min(float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                               check=True).stdout) for _ in range(repeats))
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="docs/small_factorisations.json")
    args = parser.parse_args()
    result = {"command": "python benchmarks/small_factorisations.py",
              "machine": f"{platform.machine()} {platform.python_version()}",
              "factorisations": factorisations(), "import_s": imports()}
    print(result["import_s"])
    Path(args.out).write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
