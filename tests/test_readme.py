"""The README's Python example, run as printed: it needs at most two import lines (the package
exports its public API), and the cube it swells reaches the analytic free-swelling stretch of
`eq:chemeq2`, which it prints, as the README's comment says."""

import contextlib
import io
import re
from pathlib import Path

import pytest

from gelsurf.equilibrium import swelling_stretch

README = Path(__file__).resolve().parents[1] / "README.md"
# The homogeneous swelling u = (lambda - 1) x is in the P2 space, so the mesh adds no error; what
# is left after 1e5 s (the bath's change has tau = 1600 s, diffusion through 1 mm ~1e3 s) is
# Newton's tolerance and the last relaxation, about 2e-7 of the stretch when measured.
TOLERANCE = 1e-5


def _example():
    blocks = re.findall(r"^```python\n(.*?)^```", README.read_text(encoding="utf-8"), flags=re.S | re.M)
    assert len(blocks) == 1, f"the README should hold one Python example, holds {len(blocks)}"
    return blocks[0]


def test_the_example_needs_at_most_two_import_lines():
    imports = [line for line in _example().splitlines() if re.match(r"(import|from) ", line)]
    assert 1 <= len(imports) <= 2, imports


def test_the_example_swells_the_cube_to_the_analytic_stretch(tmp_path, monkeypatch):
    code = _example()
    monkeypatch.chdir(tmp_path)  # anything it writes stays out of the repository
    printed = io.StringIO()
    namespace = {"__name__": "readme_example"}
    with contextlib.redirect_stdout(printed):
        exec(compile(code, str(README), "exec"), namespace)

    exact = swelling_stretch(-50.0, G=1e4, chi=0.2, lambda_o=1.5, omega=6e-5, T=298.0)
    assert exact == pytest.approx(1.0916, abs=5e-5)  # the README's 1.0916^3 = 1.301
    assert namespace["exact"] == pytest.approx(exact, rel=1e-12)
    assert namespace["stretch"] == pytest.approx(exact, rel=TOLERANCE)
    # what it prints is what the README's comment says it prints
    claimed = re.search(r"print\(.*\)\s*#\s*(.+)$", code, flags=re.M).group(1).strip()
    assert printed.getvalue().strip() == claimed
