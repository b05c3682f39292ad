"""What every test module shares.

- The suite's first line says what it runs with: Python, the CPU, and every installed
  package's version; a second line names those that differ from constraints/pythonX.Y.txt of
  this Python's version (the pins that ``make test`` installs, README "Development").
- The fixtures ``cube``, ``coated_cube`` and ``disk`` build the suite's common problems: the
  1/8 cube (bare or coated on its bath faces) and the disk (axisymmetric section or 3-D eighth),
  each swelling from a bath, of the gel most tests use (G = 1e4 Pa, chi = 0.2, lambda_o = 1.5,
  D = 1e-9 m^2/s, Omega = 6e-5 m^3/mol, T = 298 K).  Each fixture is a function that takes the
  bath's history and what the test varies, and returns a new :class:`GelProblem`.
"""

import platform
import re
import sys
import types
from importlib import metadata
from pathlib import Path

import pytest

from gelsurf.body import BodyMaterial
from gelsurf.boundary import Bath, Symmetry
from gelsurf.geometry import disk_eighth, disk_section, structured_box
from gelsurf.membrane import Membrane
from gelsurf.problem import GelProblem

PINS = Path(__file__).resolve().parents[1] / "constraints" / "python{}.{}.txt".format(*sys.version_info[:2])

# the gel of most tests, and the coating of the coated cube: another gel (twice as stiff), h = 10 um
GEL = BodyMaterial(G=1e4, lambda_o=1.5, D=1e-9, chi=0.2)
COAT = dict(Gs=2e4, lambda_so=1.5, h=1e-5, Ds=1e-9, chi_s=0.2)
CUBE_SIDE = 2e-4
BATH_FACES = "xmax|ymax|zmax"  # the cube's outer faces; symmetry on xmin, ymin, zmin
CORNER = [Symmetry("xmin", "x"), Symmetry("ymin", "y"), Symmetry("zmin", "z")]

# Tests marked slow here rather than by a decorator in their module: (file, test) -> what they run.
SLOW = {
    ("test_design.py", "test_a_release_curve_gives_back_the_switching_times_that_made_it"):
        "a design over drug-release runs",
    ("test_design.py", "test_a_model_design_recovers_the_flux_that_made_a_volume_and_resumes_after_sigterm"):
        "a design over model runs, stopped and resumed",
}


def _canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _installed() -> dict[str, tuple[str, str]]:
    """{canonical name: (name, version)} of the distributions this Python sees."""
    found = {}
    for dist in metadata.distributions():
        name = dist.metadata["Name"]
        if name:
            found.setdefault(_canonical(name), (name, dist.version))
    return found


def _pinned() -> dict[str, str]:
    if not PINS.exists():
        return {}
    pairs = (line.split("==", 1) for line in PINS.read_text().splitlines() if "==" in line and not line.startswith("#"))
    return {_canonical(name): version.strip() for name, version in pairs}


def _cpu() -> str:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor() or "unknown CPU"
    found = re.search(r"^model name\s*:\s*(.+)$", text, re.M)
    return found.group(1).strip() if found else "unknown CPU"


def pytest_collection_modifyitems(config, items):
    for item in items:
        if (item.path.name, getattr(item, "originalname", item.name)) in SLOW:
            item.add_marker(pytest.mark.slow)


def pytest_sessionstart(session):
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is None:  # an xdist worker: the controller prints it
        return
    installed = _installed()
    listed = ", ".join(f"{name} {version}" for _, (name, version) in sorted(installed.items()))
    reporter.write_line(f"gelsurf tests with Python {platform.python_version()} on {platform.machine()} "
                        f"({_cpu()}): {listed}")
    differ = [f"{installed[key][0]} {installed[key][1]} (pinned {version})" if key in installed
              else f"{key} missing (pinned {version})"
              for key, version in sorted(_pinned().items()) if installed.get(key, (None, None))[1] != version]
    if differ:
        reporter.write_line(f"not the versions of {PINS.name}: {', '.join(differ)}")


@pytest.fixture(scope="session")
def cube():
    """``cube(bath, *, side=2e-4, n=2, body=GEL, **options)``: the 1/8 cube ``side``^3 on
    ``n`` x ``n`` x ``n`` structured boxes, symmetry on the faces through the centre and a
    :class:`Bath` following the history ``bath`` on the outer faces; ``options`` go to
    :class:`GelProblem` (``membrane``, ``solver``, ``native_code``, ...)."""

    def build(bath, *, side=CUBE_SIDE, n=2, body=GEL, **options):
        return GelProblem(structured_box(side, side, side, n, n, n), body, CORNER + [Bath(BATH_FACES, bath)],
                          **options)

    return build


@pytest.fixture(scope="session")
def coated_cube(cube):
    """``coated_cube(bath, *, coat=None, **options)``: the :func:`cube` with a membrane on its
    bath faces, :class:`Membrane` of ``COAT`` updated by ``coat`` (e.g. ``{"Gs": 1e4, "k": 1e-3}``);
    the other keywords as for ``cube``."""

    def build(bath, *, coat=None, **options):
        return cube(bath, membrane=Membrane(BATH_FACES, **{**COAT, **(coat or {})}), **options)

    return build


@pytest.fixture(scope="session")
def disk():
    """``disk(bath, *, radius, thickness, maxh, axisymmetric=True, body=GEL, on="top|rim", **options)``:
    a disk of full ``thickness`` swelling from a :class:`Bath` following ``bath`` on the
    boundaries ``on``, by symmetry its axisymmetric half-section (:func:`disk_section`, symmetry on
    the axis and the midplane) or, with ``axisymmetric=False``, its 3-D eighth (:func:`disk_eighth`,
    symmetry on its three planes); ``options`` go to :class:`GelProblem`."""

    def build(bath, *, radius, thickness, maxh, axisymmetric=True, body=GEL, on="top|rim", **options):
        if axisymmetric:
            mesh = disk_section(radius, thickness, maxh=maxh)
            symmetry = [Symmetry("axis", "r"), Symmetry("zsym", "y")]
        else:
            mesh = disk_eighth(radius, thickness, maxh=maxh)
            symmetry = [Symmetry("xsym", "x"), Symmetry("ysym", "y"), Symmetry("zsym", "z")]
        return GelProblem(mesh, body, symmetry + [Bath(on, bath)], axisymmetric=axisymmetric, **options)

    return build


@pytest.fixture
def use_scenarios(monkeypatch):
    """``use_scenarios(name=scenario, ...)``: for this test the scenario registry
    ``gelsurf.scenarios.SCENARIOS`` holds these (stand-ins for the command line's tests)."""

    def install(**scenarios):
        module = types.ModuleType("gelsurf.scenarios")
        module.SCENARIOS = scenarios
        monkeypatch.setitem(sys.modules, "gelsurf.scenarios", module)

    return install
