"""The repository names no path of one machine: files refer to each other and to
the peers' descriptions relative to the repository (``../shared/peers/gel2-cube.md``)."""

import ast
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
        files = [p for p in ROOT.rglob("*")
                 if p.is_file() and not any(part == ".git" or part.startswith(".venv") for part in p.parts)]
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
    assert MACHINE_PATH.search(f"see {root}work/shared/peers/gel2-cube.md")
    assert MACHINE_PATH.search(f"({root}home/me/x)")
    assert MACHINE_PATH.search(f"written to {root}tmp/wp/race")
    assert not MACHINE_PATH.search("../shared/peers/gel2-cube.md") and not MACHINE_PATH.search("a/work/b")


# --- imports inside the package: one way only ------------------------------------------------

PACKAGE = ROOT / "src" / "gelsurf"


def _module_name(path):
    parts = ("gelsurf", *path.relative_to(PACKAGE).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def package_imports():
    """{module: the package's modules it imports}, read with ``ast`` from every module of
    src/gelsurf: ``import gelsurf.x``, ``from gelsurf.x import y``, ``from . import x`` and
    ``from .x import y``, at module level or inside functions."""

    paths = {_module_name(path): path for path in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in paths.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        edges = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            if isinstance(node, ast.Import):
                edges |= {alias.name for alias in node.names if alias.name in paths}
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                    target = f"{base}.{node.module}" if node.module else base
                else:
                    target = node.module or ""
                if target not in paths:
                    continue
                submodules = {f"{target}.{alias.name}" for alias in node.names} & set(paths)
                # "from . import x" of a module x imports x; of a name, the package's __init__
                edges |= submodules if node.module is None and submodules else {target} | submodules
        graph[name] = edges - {name}
    return graph


def import_cycles(graph):
    """The cycles of ``graph``: one cycle "a -> b -> ... -> a" per strongly connected component
    of more than one module (Tarjan's algorithm)."""
    index, low, stack, on_stack, components = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                components.append(component)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    cycles = []
    for component in components:  # a shortest way back to the component's first module
        start = min(component)
        paths, seen = [[start]], {start}
        while paths:
            path = paths.pop(0)
            nexts = sorted(graph[path[-1]] & component)
            if start in nexts:
                cycles.append(" -> ".join([*path, start]))
                break
            for w in nexts:
                if w not in seen:
                    seen.add(w)
                    paths.append([*path, w])
    return sorted(cycles)


def test_the_package_has_no_import_cycle():
    graph = package_imports()
    assert "gelsurf.runner" in graph["gelsurf.cli"] and "gelsurf.runner" in graph["gelsurf.design"]
    cycles = import_cycles(graph)
    assert not cycles, "import cycles among the modules of src/gelsurf:\n" + "\n".join(cycles)


def test_the_cycle_finder_names_a_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set(), "e": {"e"}}
    assert import_cycles(graph) == ["a -> b -> c -> a"]


def _foreign_private_attributes(tree):
    """``x._name`` in a module's syntax tree where ``x`` is not ``self`` or ``cls`` (and not the
    os module, whose ``_exit`` is public), and ``from gelsurf... import _name``: reading or writing
    another object's private state."""
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")
                and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls", "os"))):
            yield node.lineno, ast.unparse(node)
        ours = isinstance(node, ast.ImportFrom) and (node.level > 0 or (node.module or "").startswith("gelsurf"))
        if ours and any(alias.name.startswith("_") and not alias.name.startswith("__") for alias in node.names):
            yield node.lineno, ast.unparse(node)


def test_no_module_or_test_reaches_into_another_objects_private_attributes():
    paths = sorted((ROOT / "src" / "gelsurf").rglob("*.py")) + sorted((ROOT / "tests").glob("*.py"))
    found = [f"{path.relative_to(ROOT)}:{line}: {text}" for path in paths
             for line, text in _foreign_private_attributes(ast.parse(path.read_text()))]
    assert not found, "private attributes of other objects:\n" + "\n".join(found)


def test_the_private_attribute_check_catches_one():
    assert list(_foreign_private_attributes(ast.parse("problem._tangent.solver = None")))
    assert list(_foreign_private_attributes(ast.parse("from .output import _atomic_write")))
    assert not list(_foreign_private_attributes(ast.parse("self._tangent = None; os._exit(1)")))
