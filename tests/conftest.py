"""The suite's first line says what it runs with: Python, the CPU, and every installed
package's version; a second line names those that differ from constraints.txt (the pins
that ``make test`` installs, README "Development")."""

import platform
import re
from importlib import metadata
from pathlib import Path

PINS = Path(__file__).resolve().parents[1] / "constraints.txt"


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
