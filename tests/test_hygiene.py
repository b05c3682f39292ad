"""The repository names no path of one machine (issue 19): files refer to each other and to
the peers' descriptions relative to the repository (``../shared/peers/gel2-cube.md``)."""

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MACHINE_PATH = re.compile(r"(?<![\w.~-])/(?:work|root|home|Users|mnt|scratch|tmp)/[\w.-]+")


def tracked_text_files():
    try:
        names = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
        files = [ROOT / name for name in names.splitlines()]
    except (OSError, subprocess.CalledProcessError):  # not a git checkout: every file but the environments
        files = [p for p in ROOT.rglob("*") if p.is_file() and not {".git", ".venv", ".venv-latest"} & set(p.parts)]
    for path in files:
        try:
            yield path, path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):  # pictures and other binary files
            continue


def test_no_file_names_an_absolute_path_of_one_machine():
    found = [f"{path.relative_to(ROOT)}:{text.count(chr(10), 0, m.start()) + 1}: {m.group()}"
             for path, text in tracked_text_files() for m in MACHINE_PATH.finditer(text)]
    assert not found, "absolute paths of one machine:\n" + "\n".join(found)


def test_the_pattern_catches_such_a_path():
    root = "/"  # split, so that this file does not name such a path itself
    assert MACHINE_PATH.search(f"see {root}work/shared/peers/gel2-cube.md") and MACHINE_PATH.search(f"({root}home/me/x)")
    assert MACHINE_PATH.search(f"written to {root}tmp/wp/race")
    assert not MACHINE_PATH.search("../shared/peers/gel2-cube.md") and not MACHINE_PATH.search("a/work/b")
