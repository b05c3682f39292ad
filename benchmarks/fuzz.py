"""Fuzz ``gelsurf run`` with bad and odd inputs: mutated model files, mesh files and ``--set`` values.

    python benchmarks/fuzz.py --cases 1000 --seed 1 --jobs 2 --out docs/fuzz.json

Every case is made from the seed and its number alone (the same input on any machine, in any
order, with any ``--jobs``) and runs as its own ``python -m gelsurf run ...`` in a temporary
folder, with ``--mesh coarse`` and a short run where the scenario takes one (``time.t_end``,
one value of a sweep), so that an input that is accepted finishes in seconds.  Kinds:

- ``model``: the examples drug-capsule and coated-sphere with keys removed, extreme values
  (0, -1, +-1e308, 1e-308, nan, inf), values of the wrong type, unknown names, duplicated
  tables and entries, unknown boundaries, bad histories and probes, broken TOML text;
- ``mesh``: their meshes truncated, garbage, a node coordinate NaN/inf/huge, an inverted or flat
  element, empty or unnamed physical groups, wrong format versions and counts, empty files, the
  other format (Gmsh 2.2, Netgen .vol) broken the same way;
- ``set``: ``--set`` values on every scenario: extreme, negative, zero, huge, tiny, of the wrong
  type, out of range, and unknown keys.

Each run is classified:

- ``complete``: exit 0, summary.json says complete and every number in it (and in the CSV files)
  is finite; else ``garbage`` (also: a failed exit that leaves a summary.json saying complete);
- ``error``: exit 2 with exactly one line ``gelsurf: error: ...`` on stderr and no traceback;
  ``error-unnamed`` if that line names nothing of what was changed (the key, value, file or
  node), ``error-noisy`` if stderr holds other lines too (progress lines aside);
- ``traceback`` (a Python traceback on stderr, any exit), ``other-exit``, ``hang`` (``--timeout``
  passed: the run's process group is killed).

The JSON (``--out``) holds the command, the seed, the counts per kind and class, the machine,
every case that is not clean (complete or error) in full and a short list of the clean ones.
``--only 12,40 --keep DIR`` runs those cases again and keeps their folders; ``--list`` prints the
cases without running them, ``--table JSON`` the counts of a JSON as docs/reliability.md's table.
The exit status is 1 if a case is not clean.  docs/reliability.md ("Bad input") states what is
promised.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import copy
import csv
import json
import math
import os
import platform
import random
import re
import resource
import shlex
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
KINDS = ("model", "mesh", "set")
CLEAN = ("complete", "error")
CLASSES = ("complete", "error", "error-unnamed", "error-noisy", "garbage", "traceback", "other-exit", "hang")
PROGRESS = re.compile(r"^\s+t = \S+ s / \S+ s\s+steps")
ERROR = "gelsurf: error:"

# --- the inputs a case starts from ------------------------------------------------------------------

# (folder, TOML, mesh, the short run: keys of [time] replaced so that an accepted input finishes in seconds)
MODELS = {
    "drug-capsule": ("capsule.toml", "capsule.msh", {"t_end": 600.0, "outputs": 3}),
    "coated-sphere": ("sphere.toml", "sphere.msh", {"t_end": 20.0, "outputs": 2}),
}
# the overrides that make each scenario's run short (replaced where a case sets the same key)
SHORT = {
    "free-swelling": {"time.t_end": "10.0", "time.outputs": "2"},
    "drug-release": {},
    "bilayer-comparison": {"comparison.chi_s": "[0.3]", "model.full3d": "false"},
    "crawler": {"cycle.steps": "4"},
    "spreading": {"membrane.Ds_over_D": "1", "supply.duration": "0.01", "time.outputs": "2"},
}
SCENARIO_NAMES = tuple(SHORT)


def example(name):
    """The example model file ``name`` as data, with its short run."""
    toml_name, mesh_name, short = MODELS[name]
    data = tomllib.loads((EXAMPLES / name / toml_name).read_text())
    data["time"].update(short)
    return data


@dataclass
class Case:
    """One input: ``gelsurf run ARGS`` in a folder holding ``files``; an error must name one of ``names``."""

    index: int
    kind: str
    target: str  # the scenario, or the example a model or mesh file comes from
    description: str
    args: list
    files: dict = field(default_factory=dict)  # name -> bytes
    names: list = field(default_factory=list)


# --- TOML text ----------------------------------------------------------------------------------


def _key(k):
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def toml_value(v):
    """``v`` as a TOML literal (nan and inf as TOML's ``nan``, ``inf``, ``-inf``)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"no TOML for {v!r}")


def toml_dumps(data):
    """A TOML document of ``data``: tables, tables of tables (``[materials.gel]``), arrays of tables."""
    head, body = [], []
    for k, v in data.items():
        if isinstance(v, dict) and v and all(isinstance(x, dict) for x in v.values()):
            for kk, vv in v.items():
                body.append(f"\n[{_key(k)}.{_key(kk)}]")
                body += [f"{_key(a)} = {toml_value(b)}" for a, b in vv.items()]
        elif isinstance(v, dict):
            body.append(f"\n[{_key(k)}]")
            body += [f"{_key(a)} = {toml_value(b)}" for a, b in v.items()]
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for entry in v:
                body.append(f"\n[[{_key(k)}]]")
                body += [f"{_key(a)} = {toml_value(b)}" for a, b in entry.items()]
        else:
            head.append(f"{_key(k)} = {toml_value(v)}")
    return "\n".join(head + body).lstrip("\n") + "\n"


# --- paths into nested data -------------------------------------------------------------------------


def _walk(data, path=()):
    """(path, value) of every table, array entry and value below ``data``."""
    items = data.items() if isinstance(data, dict) else enumerate(data) if _entries(data) else ()
    for k, v in items:
        yield path + (k,), v
        if isinstance(v, dict) or _entries(v):
            yield from _walk(v, path + (k,))


def _entries(v):
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _leaves(data):
    return [p for p, v in _walk(data) if not isinstance(v, dict) and not _entries(v)]


def _tables(data):
    return [()] + [p for p, v in _walk(data) if isinstance(v, dict)]


def _get(data, path):
    for k in path:
        data = data[k]
    return data


def dotted(path):
    """The key as gelsurf names it: array entries numbered from 1 (``bc.2.on``)."""
    return ".".join(str(k + 1) if isinstance(k, int) else k for k in path)


def _names(path, value=None):
    names = [dotted(path[:k]) for k in range(len(path), 1, -1)] + [k for k in path[-1:] if isinstance(k, str)]
    return names + ([] if value is None else _value_names(value))


def _value_names(value):
    if isinstance(value, bool) or isinstance(value, (dict, list)):
        return []
    if isinstance(value, str):
        return [v for v in [value, *value.split("|")] if v.strip()]
    out = [toml_value(value), repr(value), str(value)]
    if isinstance(value, float) and math.isfinite(value):
        out += [f"{value:g}", f"{value:.4g}"]
    return out


# --- values -------------------------------------------------------------------------------------

EXTREME = [0, 0.0, -1, -1.0, 1e308, -1e308, 1e-308, -1e-308, math.nan, math.inf, -math.inf, 5e-324, 1e30, 1e-30,
           10**30, -0.0, 1e15]
WRONG = ["abc", "", "1e3", [1, 2], [], {"a": 1}, {}, True, False, [[1]], ["x"], {"kind": "linear"}]
CHOICE = ["nosuch", "", "X", " ", "side side", "a|b"]
BAD_HISTORIES = [
    {"kind": "cubic", "t": [0, 1], "value": [1, 2]},
    {"kind": "linear", "t": [0, 1], "value": [298]},
    {"kind": "linear", "t": [], "value": []},
    {"kind": "linear", "t": [1, 0], "value": [298, 300]},
    {"kind": "linear", "t": [0, 0], "value": [298, 300]},
    {"kind": "linear", "t": [0, math.nan], "value": [298, 300]},
    {"kind": "linear", "t": [0, 100], "value": [298, math.inf]},
    {"kind": "linear", "t": [-10, 100], "value": [298, 300]},
    {"kind": "linear", "t": [0, 1e308], "value": [298, 300]},
    {"kind": "linear", "t": [0, 100], "value": ["a", "b"]},
    {"kind": "linear", "t": 5, "value": 298},
    {"kind": "steps", "t": [0, 100], "value": [298, 1e308]},
    {"kind": "steps", "t": [0, 100, 50], "value": [298, 300, 299]},
    {"kind": "exponential", "start": 298, "end": 300, "tau": 0},
    {"kind": "exponential", "start": 298, "end": 300, "tau": -1},
    {"kind": "exponential", "start": 298, "end": 300},
    {"kind": "exponential", "start": 298, "end": math.nan, "tau": 10},
    {"kind": "exponential", "start": 298, "end": 300, "tau": 10, "extra": 1},
    {"t": [0, 1], "value": [1, 2]},
    {"kind": 1, "t": [0, 1], "value": [1, 2]},
    {},
]
BAD_CHI = [
    {"law": "cubic"}, {"law": "tanh"}, {"law": "tanh", "chi_L": 0.2, "chi_H": 0.6, "T_t": 301, "delta_T": 0},
    {"law": "tanh", "chi_L": 0.2, "chi_H": 0.6, "T_t": 301, "delta_T": -1},
    {"law": "tanh", "chi_L": math.nan, "chi_H": 0.6, "T_t": 301, "delta_T": 1},
    {"law": "tanh", "chi_L": 0.2, "chi_H": 1e308, "T_t": 301, "delta_T": 1},
    {"law": "linear", "chi_0": 0.2, "T_0": 298, "slope": math.inf},
    {"law": "linear", "chi_0": 0.2, "T_0": 0, "slope": 1e308},
    {"law": "linear", "chi_0": 0.2, "T_0": 298, "slope": 0.1, "T_t": 1}, {"chi": 0.2}, [0.2, 0.3],
]


def _extreme_text(rng):
    return rng.choice(["0", "-1", "1e308", "-1e308", "1e-308", "nan", "inf", "-inf", "1e400", "-0.0", "1e-30",
                       "1e30", "99999999999999999999999999999", "5e-324", "0.0", "-1e-308", "1e15"])


def _wrong_text(rng):
    return rng.choice(["'abc'", "[1, 2]", "{a = 1}", "true", "false", "[]", "{}", "''", "1979-05-27", "abc",
                       "[[1]]", "'1e3'", "[nan]", "{kind = 'linear'}", "=", "[1,", "'"])


# --- model files --------------------------------------------------------------------------------


def _model_case(rng, reading_only):
    """(target, description, files, names) of one mutated model file."""
    target = rng.choice(sorted(MODELS))
    toml_name, mesh_name, _ = MODELS[target]
    data = example(target)
    ops = list(_MODEL_READING) + ([] if reading_only else list(_MODEL_RUNNING))
    count = 1 if reading_only else rng.choice([1, 1, 1, 2])
    parts, names, text = [], [toml_name], None
    for _ in range(count):
        result = _apply(rng, ops, data, toml_name)
        if isinstance(result, tuple) and len(result) == 3:  # a text-level change: the document is final
            text, what, more = result
            parts.append(what)
            names += more
            break
        what, more = result
        parts.append(what)
        names += more
    files = {toml_name: (text if text is not None else toml_dumps(data).encode()),
             mesh_name: (EXAMPLES / target / mesh_name).read_bytes()}
    return target, "; ".join(parts), ["model", "--config", toml_name], files, names


def _apply(rng, ops, data, *more):
    """The first of randomly chosen ``ops`` that applies to ``data`` (an earlier change can leave
    nothing for an op to change: a condition without its type, say); ``data`` is changed in place."""
    for _ in range(50):
        trial = copy.deepcopy(data)
        try:
            result = rng.choice(ops)(rng, trial, *more)
        except (KeyError, IndexError, ValueError, TypeError, AttributeError, StopIteration):
            continue
        data.clear()
        data.update(trial)
        return result
    raise RuntimeError("no change applies")


def _pick_leaf(rng, data, numeric=None):
    leaves = _leaves(data)
    if numeric is not None:
        leaves = [p for p in leaves if isinstance(_get(data, p), (int, float)) and not isinstance(_get(data, p), bool)
                  ] or leaves
    return rng.choice(leaves)


def _set_at(data, path, value):
    _get(data, path[:-1])[path[-1]] = value


def _m_remove(rng, data, _):
    paths = [p for p, _ in _walk(data)]
    path = rng.choice(paths)
    parent = _get(data, path[:-1])
    del parent[path[-1]]
    if isinstance(parent, list) and not parent:  # an empty array of tables is no array of tables
        del _get(data, path[:-2])[path[-2]]
    return f"remove {dotted(path)}", _names(path)


def _m_extreme(rng, data, _):
    path = _pick_leaf(rng, data, numeric=rng.random() < 0.8)
    value = rng.choice(EXTREME)
    _set_at(data, path, value)
    return f"{dotted(path)} = {toml_value(value)}", _names(path, value)


def _m_wrong_type(rng, data, _):
    path = _pick_leaf(rng, data)
    value = copy.deepcopy(rng.choice(WRONG))
    if value == _get(data, path):
        value = "abc"
    _set_at(data, path, value)
    return f"{dotted(path)} = {toml_value(value)} (wrong type)", _names(path, value)


def _m_unknown_key(rng, data, _):
    table = rng.choice(_tables(data))
    parent = _get(data, table)
    known = [k for k in parent if isinstance(k, str)] or ["key"]
    key = rng.choice([rng.choice(known) + "x", rng.choice(known).upper(), "nosuch", rng.choice(known)[:-1] or "q"])
    if key in parent:
        key += "_"
    value = rng.choice([1.0, "x", True, {"a": 1}, [1]])
    parent[key] = value
    path = table + (key,)
    return f"unknown key {dotted(path)} = {toml_value(value)}", _names(path)


def _m_unknown_choice(rng, data, _):
    strings = [p for p in _leaves(data) if isinstance(_get(data, p), str)]
    path = rng.choice(strings)
    value = rng.choice(CHOICE + [_get(data, path).upper(), _get(data, path) + "s"])
    _set_at(data, path, value)
    return f"{dotted(path)} = {toml_value(value)}", _names(path, value)


def _m_rename_material(rng, data, _):
    old = rng.choice(sorted(data["materials"]))
    new = rng.choice([old + "x", old.upper(), "nosuch", "side", ""])
    data["materials"][new] = data["materials"].pop(old)
    return f"materials.{old} renamed {new!r}", [f"materials.{new}", new or "''", old]


def _m_duplicate_entry(rng, data, _):
    table = rng.choice([k for k in ("bc", "membrane") if k in data])
    entry = rng.choice(data[table])
    data[table].append(copy.deepcopy(entry))
    k = len(data[table])
    return f"{table}.{k} repeats {table}.{data[table].index(entry) + 1}", [f"{table}.{k}", table, entry.get("on", "")]


def _m_boundary(rng, data, _):
    owners = [(t, i) for t in ("bc", "membrane") if t in data for i in range(len(data[t]))]
    table, i = rng.choice(owners)
    old = data[table][i]["on"]
    value = rng.choice(["nosuch", "", "|", f"{old}|", f"{old}|{old}", f"{old}|nosuch", old.upper(), "gel", " ",
                        f"{old} ", "xsym|ysym|zsym|surface|axis|side|end"])
    data[table][i]["on"] = value
    path = (table, i, "on")
    return f"{dotted(path)} = {toml_value(value)}", _names(path, value) + [v for v in value.split("|") if v]


def _m_history(rng, data, _):
    value = copy.deepcopy(rng.choice(BAD_HISTORIES))
    where = rng.choice(["temperature.T", "bath"])
    if where == "bath":
        baths = [i for i, bc in enumerate(data["bc"]) if bc["type"] == "bath"]
        path = ("bc", baths[0], "mu_e")
    else:
        data.setdefault("temperature", {})
        path = ("temperature", "T")
    _set_at(data, path, value)
    return f"{dotted(path)} = {toml_value(value)}", _names(path)


def _m_chi(rng, data, _):
    paths = [p for p in _leaves(data) if p[-1] in ("chi", "chi_s")] + \
            [p for p, v in _walk(data) if p[-1:] in (("chi",), ("chi_s",)) and isinstance(v, dict)]
    path = rng.choice(paths)
    value = copy.deepcopy(rng.choice(BAD_CHI))
    _set_at(data, path, value)
    return f"{dotted(path)} = {toml_value(value)}", _names(path)


def _m_probe(rng, data, _):
    point = rng.choice([[1e9, 0, 0], [math.nan, 0, 0], [0, 0], [0, 0, 0, 0], "centre", [0.5, math.inf, 0],
                        [-0.5, 0.5, 0], [0.1, 0.1, 1e308], {"x": 0}])
    name = rng.choice(["p", "centre", "a b", "p.q", "volume_m3"])
    data.setdefault("probe", {})[name] = {"point": point}
    return f"probe {name!r} at {toml_value(point)}", [f"probe.{name}", name, "probe"]


def _m_condition(rng, data, _):
    boundaries = sorted({part for bc in data["bc"] for part in bc["on"].split("|")})
    on = rng.choice(boundaries)
    bc = rng.choice([
        {"type": "clamp", "on": on}, {"type": "bath", "on": on, "mu_e": -50.0}, {"type": "flux", "on": on, "q": 1e-6},
        {"type": "traction", "on": on, "traction": [1.0, 0.0]}, {"type": "traction", "on": on},
        {"type": "symmetry", "on": on}, {"type": "symmetry", "on": on, "axis": "w"},
        {"type": "friction", "on": on, "axis": "x", "forward": 0.0, "backward": math.inf},
        {"type": "edge_bath", "on": on}, {"type": "edge_support", "on": on, "axis": "x"},
        {"type": "flux", "on": on, "mu_e": 1.0}, {"type": "nosuch", "on": on}, {"on": on},
        {"type": "traction", "on": on, "traction": [math.nan, 0.0, 0.0]},
        {"type": "traction", "on": on, "traction": [1e308, 0.0, 0.0], "scale": 1e308},
    ])
    data["bc"].append(bc)
    k = len(data["bc"])
    return f"bc.{k} = {toml_value(bc)}", [f"bc.{k}", on, str(bc.get("type", "type"))]


# text-level changes: (bytes of the document, description, names)


def _t_truncate(rng, data, name):
    text = toml_dumps(data).encode()
    cut = rng.randrange(len(text))
    return text[:cut], f"{name} cut after {cut} of {len(text)} bytes", [name] + _keys_in(text[cut:])


def _keys_in(text):
    """The keys and tables named in a piece of TOML text (what a cut or an overwrite took away)."""
    words = re.findall(rb"^\s*\[*\s*([A-Za-z0-9_.-]+)\s*(?:=|\])", text, re.M)
    return sorted({part.decode() for word in words for part in [word, *word.split(b".")] if part})


def _t_garbage(rng, data, name):
    text = bytearray(toml_dumps(data).encode())
    choice = rng.randrange(6)
    if choice == 0:  # every key is missing: an error may name any
        return b"", f"{name} empty", [name] + _keys_in(bytes(text))
    if choice == 1:
        return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 400))), f"{name} random bytes", [name]
    if choice == 2:
        at = rng.randrange(len(text))
        text[at:at] = b"\x00"
        return bytes(text), f"{name} with a NUL byte at {at}", [name]
    if choice == 3:
        at = rng.randrange(len(text))
        text[at:at] = b"\xff\xfe"
        return bytes(text), f"{name} with undecodable bytes at {at}", [name]
    if choice == 4:
        lines = bytes(text).split(b"\n")
        at = rng.randrange(len(lines))
        lines.insert(at, rng.choice([b"garbage", b"[", b"[[bc]", b"= 1", b"x = ", b"key = 'unclosed", b"]]"]))
        return b"\n".join(lines), f"{name} with a broken line {at + 1}", [name]
    at = rng.randrange(len(text))
    span = rng.randrange(1, 40)
    start, end = text.rfind(b"\n", 0, at) + 1, text.find(b"\n", at + span)
    touched = _keys_in(bytes(text[start:end if end >= 0 else len(text)]))
    text[at:at + span] = bytes(rng.randrange(32, 127) for _ in range(span))
    return bytes(text), f"{name} with {span} bytes at {at} overwritten", [name] + touched


def _t_duplicate(rng, data, name):
    """A table header or a key given twice in the text (not TOML: two [materials.gel], two G =)."""
    lines = toml_dumps(data).split("\n")
    if rng.random() < 0.5:
        headers = [i for i, line in enumerate(lines) if line.startswith("[") and not line.startswith("[[")]
        i = rng.choice(headers)
        end = next((j for j in range(i + 1, len(lines)) if lines[j].startswith("[")), len(lines))
        lines += [""] + lines[i:end]
        what = f"table {lines[i]} given twice"
        names = [name, lines[i].strip("[]")]
    else:
        keys = [i for i, line in enumerate(lines) if " = " in line]
        i = rng.choice(keys)
        lines.insert(i + 1, lines[i])
        what = f"key {lines[i].split(' = ')[0]!r} given twice (line {i + 2})"
        names = [name, lines[i].split(" = ")[0]]
    return "\n".join(lines).encode(), f"{name}: {what}", names


_MODEL_READING = (_m_wrong_type, _m_unknown_key, _m_unknown_choice, _m_rename_material, _m_duplicate_entry,
                  _m_boundary, _m_history, _m_chi, _m_probe, _m_condition, _t_truncate, _t_garbage, _t_duplicate)
_MODEL_RUNNING = (_m_remove, _m_remove, _m_extreme, _m_extreme, _m_extreme)


# --- mesh files ---------------------------------------------------------------------------------

# element type -> the node order of the same element turned inside out (corners 1 and 2 swapped)
INVERT = {2: [0, 2, 1], 9: [0, 2, 1, 5, 4, 3], 4: [0, 2, 1, 3], 11: [0, 2, 1, 3, 6, 5, 4, 7, 9, 8]}
ELEMENT_DIM = {15: 0, 1: 1, 8: 1, 2: 2, 9: 2, 4: 3, 11: 3}
_CONVERTED = {}


def _sections(lines):
    """{name: (index of $Name, index of $EndName)} of a Gmsh ASCII file's lines."""
    out, start = {}, {}
    for i, line in enumerate(lines):
        if line.startswith("$End"):
            name = line[4:].strip()
            if name in start:
                out[name] = (start.pop(name), i)
        elif line.startswith("$"):
            start[line[1:].strip()] = i
    return out


def _msh_blocks(lines, section, version):
    """Node coordinate lines [(line, first column, node tag)] or element lines [(line, type, first node column)]."""
    begin, end = _sections(lines)[section]
    rows = []
    if version.startswith("2"):
        for i in range(begin + 2, end):
            t = lines[i].split()
            if section == "Nodes":
                rows.append((i, 1, t[0]))
            else:
                rows.append((i, int(t[1]), 3 + int(t[2])))
        return rows
    i = begin + 2
    while i < end:
        head = lines[i].split()
        count = int(head[3])
        if section == "Nodes":
            tags = [lines[i + 1 + k].strip() for k in range(count)]
            rows += [(i + 1 + count + k, 0, tags[k]) for k in range(count)]
            i += 1 + 2 * count
        else:
            rows += [(i + 1 + k, int(head[2]), 1) for k in range(count)]
            i += 1 + count
    return rows


def _converted(target, how):
    """The example's mesh in another format: 'msh2' (Gmsh 2.2 ASCII), 'binary' (Gmsh 4.1 binary) or 'vol'."""
    if (target, how) in _CONVERTED:
        return _CONVERTED[target, how]
    toml_name, mesh_name, _ = MODELS[target]
    source = EXAMPLES / target / mesh_name
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / ("mesh.vol" if how == "vol" else "mesh.msh")
        if how == "vol":
            from gelsurf.mesh_files import load_mesh

            data = example(target)
            load_mesh(source, unit=data["mesh"].get("unit", "m"),
                      axisymmetric=data["mesh"].get("axisymmetric", False)).ngmesh.Save(str(out))
        else:
            import gmsh

            gmsh.initialize(readConfigFiles=False, interruptible=False)
            try:
                gmsh.option.setNumber("General.Terminal", 0)
                gmsh.open(str(source))
                gmsh.option.setNumber("Mesh.MshFileVersion", 2.2 if how == "msh2" else 4.1)
                gmsh.option.setNumber("Mesh.Binary", 1 if how == "binary" else 0)
                gmsh.option.setNumber("Mesh.SaveAll", 0)
                gmsh.write(str(out))
            finally:
                gmsh.finalize()
        _CONVERTED[target, how] = out.read_bytes()
    return _CONVERTED[target, how]


def _mesh_case(rng, reading_only):
    target = rng.choice(sorted(MODELS))
    toml_name, mesh_name, _ = MODELS[target]
    data = example(target)
    fmt = rng.choice(["msh4", "msh4", "msh4", "msh2", "msh2", "binary", "vol"])
    text = (EXAMPLES / target / mesh_name).read_bytes() if fmt == "msh4" else _converted(target, fmt)
    name = mesh_name if fmt != "vol" else mesh_name.replace(".msh", ".vol")
    if fmt == "vol":
        data["mesh"]["unit"] = "m"  # load_mesh wrote it in metres
    ops = [_x_garbage, _x_empty]
    if fmt in ("msh4", "msh2"):
        ops += [_x_nonfinite, _x_nonfinite, _x_invert, _x_flat, _x_node_ref]
    elif fmt == "vol":
        ops += [_v_coordinate, _v_coordinate]
    if not reading_only:  # changes that may leave a mesh that can be read
        ops += [_x_truncate, _x_as_is, _x_misfiled]
        if fmt in ("msh4", "msh2"):
            ops += [_x_coordinate, _x_version, _x_counts, _x_physical, _x_physical, _x_section]
        elif fmt == "vol":
            ops += [_v_counts]
    result = _apply(rng, ops, data, text, name, fmt)
    if len(result) == 3:
        new, what, names = result
    else:
        new, what, names, name = result
    data["mesh"]["file"] = name
    files = {toml_name: toml_dumps(data).encode(), name: new}
    # an error may name the file, or a part the file names (a region it has, or has lost its name)
    parts = re.findall(rb'^\d+ \d+ "([^"]*)"', text, re.M) + [b"default"]
    names += [name] + [p.decode() for p in parts] + [f"phys{k}" for k in range(1, 10)]
    return target, f"{name} ({_FORMAT_NAMES[fmt]}): {what}", ["model", "--config", toml_name], files, names


_FORMAT_NAMES = {"msh4": "Gmsh 4.1", "msh2": "Gmsh 2.2", "binary": "Gmsh 4.1 binary", "vol": "Netgen"}


def _x_truncate(rng, data, text, name, fmt):
    cut = rng.choice([rng.randrange(len(text)), rng.randrange(64), len(text) - rng.randrange(1, 64)])
    return text[:cut], f"cut after {cut} of {len(text)} bytes", []


def _x_garbage(rng, data, text, name, fmt):
    text = bytearray(text)
    if rng.random() < 0.4:
        return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 2000))), "random bytes", []
    at, span = rng.randrange(len(text)), rng.randrange(1, 200)
    text[at:at + span] = bytes(rng.randrange(256) for _ in range(span))
    return bytes(text), f"{span} bytes at {at} overwritten with random bytes", []


def _x_empty(rng, data, text, name, fmt):
    choice = rng.randrange(4)
    if choice == 0:
        return b"", "empty file", []
    if choice == 1:
        return b"\n\n", "blank lines only", []
    if choice == 2:
        return b"$MeshFormat\n4.1 0 8\n$EndMeshFormat\n", "a format header and nothing else", []
    return b"$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n0 0 0 0\n$EndNodes\n$Elements\n0 0 0 0\n$EndElements\n", \
        "no nodes, no elements", []


def _lines(text):
    return text.decode().split("\n")


def _x_coordinate(rng, data, text, name, fmt, values=None):
    lines = _lines(text)
    version = "2.2" if fmt == "msh2" else "4.1"
    i, first, tag = rng.choice(_msh_blocks(lines, "Nodes", version))
    parts = lines[i].split()
    axis = rng.randrange(3)
    axisymmetric = data["mesh"].get("axisymmetric", False)
    value = rng.choice(values or ["nan", "inf", "-inf", "1e308", "-1e308", "1e400", "NaN", "abc", "1e-308", "1e30"]
                       + (["-1", "-0.5"] if axisymmetric and axis == 0 else []) + (["0.5"] if axisymmetric else []))
    if axisymmetric and value == "0.5":
        axis = 2  # off the plane z = 0
    parts[first + axis] = value
    lines[i] = " ".join(parts)
    return "\n".join(lines).encode(), f"node {tag}: {'xyz'[axis]} = {value}", [tag, f"node {tag}", value]


def _x_nonfinite(rng, data, text, name, fmt):
    return _x_coordinate(rng, data, text, name, fmt, ["nan", "inf", "-inf", "1e400", "NaN", "-1e400"])


def _x_invert(rng, data, text, name, fmt):
    lines = _lines(text)
    version = "2.2" if fmt == "msh2" else "4.1"
    dim = 2 if data["mesh"].get("axisymmetric", False) else 3
    rows = [r for r in _msh_blocks(lines, "Elements", version) if ELEMENT_DIM.get(r[1]) == dim]
    every = rng.random() < 0.25
    for i, kind, first in (rows if every else [rng.choice(rows)]):
        parts = lines[i].split()
        nodes = parts[first:]
        parts[first:] = [nodes[k] for k in INVERT[kind]]
        lines[i] = " ".join(parts)
    what = "every element inverted" if every else f"element {lines[i].split()[0]} inverted"
    return "\n".join(lines).encode(), what, []


def _x_flat(rng, data, text, name, fmt):
    lines = _lines(text)
    version = "2.2" if fmt == "msh2" else "4.1"
    dim = 2 if data["mesh"].get("axisymmetric", False) else 3
    i, kind, first = rng.choice([r for r in _msh_blocks(lines, "Elements", version) if ELEMENT_DIM.get(r[1]) == dim])
    parts = lines[i].split()
    parts[first + 2] = parts[first + 1]  # two corners the same node
    lines[i] = " ".join(parts)
    return "\n".join(lines).encode(), f"element {parts[0]} with a repeated corner", []


def _x_node_ref(rng, data, text, name, fmt):
    lines = _lines(text)
    version = "2.2" if fmt == "msh2" else "4.1"
    i, kind, first = rng.choice(_msh_blocks(lines, "Elements", version))
    parts = lines[i].split()
    k = first + rng.randrange(len(parts) - first)
    parts[k] = rng.choice(["999999", "0", "-3", "x"])
    lines[i] = " ".join(parts)
    return "\n".join(lines).encode(), f"element {parts[0]} refers to node {parts[k]}", []


def _x_version(rng, data, text, name, fmt):
    lines = _lines(text)
    begin, _ = _sections(lines)["MeshFormat"]
    old = lines[begin + 1]
    new = rng.choice(["5.0 0 8", "1.0 0 8", "3.0 0 8", "2.2 0 8" if fmt == "msh4" else "4.1 0 8", "4.1 1 8",
                      "4.1 0 4", "abc", "", "-1 0 8", "nan 0 8", "4.1", "2.2 0 8 extra"])
    lines[begin + 1] = new
    return "\n".join(lines).encode(), f"format line {old!r} -> {new!r}", []


def _x_counts(rng, data, text, name, fmt):
    lines = _lines(text)
    sections = _sections(lines)
    section = rng.choice([s for s in ("Nodes", "Elements", "PhysicalNames", "Entities") if s in sections])
    begin, _ = sections[section]
    parts = lines[begin + 1].split()
    k = rng.randrange(len(parts))
    new = rng.choice([str(int(parts[k]) + 1), str(max(int(parts[k]) - 1, 0)), "999999999", "-1", "0"])
    parts[k] = new
    lines[begin + 1] = " ".join(parts)
    return "\n".join(lines).encode(), f"${section} count {k + 1} -> {new}", []


def _x_section(rng, data, text, name, fmt):
    lines = _lines(text)
    sections = _sections(lines)
    section = rng.choice(sorted(sections))
    begin, end = sections[section]
    if rng.random() < 0.5:
        del lines[begin:end + 1]
        return "\n".join(lines).encode(), f"${section} left out", []
    del lines[end]
    return "\n".join(lines).encode(), f"$End{section} left out", []


def _x_physical(rng, data, text, name, fmt):
    """Empty, unused, unnamed or renamed physical groups."""
    lines = _lines(text)
    sections = _sections(lines)
    begin, end = sections["PhysicalNames"]
    entries = lines[begin + 2:end]
    choice = rng.randrange(5)
    if choice == 0:  # a name whose group has no elements, used by a condition
        entries.append('1 99 "ghost"' if data["mesh"].get("axisymmetric") else '2 99 "ghost"')
        data["bc"].append({"type": "flux", "on": "ghost", "q": 1e-6})
        what, names = "a physical group 'ghost' with no elements, given a flux", ["ghost"]
    elif choice == 1:  # the same, used by nothing
        entries.append('1 99 "ghost"' if data["mesh"].get("axisymmetric") else '2 99 "ghost"')
        what, names = "an unused physical group 'ghost' with no elements", ["ghost"]
    elif choice == 2:  # every name dropped
        entries = []
        what, names = "no physical names", []
    elif choice == 3:  # one name changed: what the model file names is gone
        k = rng.randrange(len(entries))
        dim, tag, old = entries[k].split(" ", 2)
        new = rng.choice(['"renamed"', '"has space"', '"a|b"', '""', old.upper()])
        entries[k] = f"{dim} {tag} {new}"
        what, names = f"physical group {old} renamed {new}", [old.strip('"'), new.strip('"')]
    else:  # the same name twice
        k = rng.randrange(len(entries))
        dim, tag, old = entries[k].split(" ", 2)
        other = [e for e in entries if e.split(" ", 2)[0] == dim and e != entries[k]]
        if not other:
            entries.append(entries[k])
            what = f"physical group {old} listed twice"
        else:
            j = entries.index(rng.choice(other))
            entries[j] = f"{dim} {entries[j].split(' ', 2)[1]} {old}"
            what = f"two physical groups named {old}"
        names = [old.strip('"')]
    lines[begin + 1:end] = [str(len(entries))] + entries
    return "\n".join(lines).encode(), what, names


def _x_as_is(rng, data, text, name, fmt):
    if fmt == "msh4":
        raise ValueError("the example itself")
    return text, "unchanged (the format itself)", []


def _x_misfiled(rng, data, text, name, fmt):
    """The right content under a wrong name, or a right name for a wrong thing."""
    choice = rng.randrange(5)
    stem = name.rsplit(".", 1)[0]
    if choice == 0:
        return text, "given the suffix .stl", [], stem + ".stl"
    if choice == 1:
        return text, "given the suffix .vol.gz (not gzipped)", [], stem + ".vol.gz"
    if choice == 2:
        data["mesh"]["axisymmetric"] = not data["mesh"].get("axisymmetric", False)
        return text, f"mesh.axisymmetric = {str(data['mesh']['axisymmetric']).lower()}", ["axisymmetric"]
    if choice == 3:
        data["mesh"]["unit"] = rng.choice(["km", "cm", "", "M"])
        return text, f"mesh.unit = {data['mesh']['unit']!r}", ["unit", data["mesh"]["unit"] or "''"]
    data["mesh"]["unit"] = rng.choice(["m", "um"])  # a body 1e3 times larger or smaller
    return text, f"mesh.unit = {data['mesh']['unit']!r}", ["unit"]


def _vol_points(lines):
    start = next(i for i, line in enumerate(lines) if line.strip() == "points")
    count = int(lines[start + 1])
    return start, count


def _v_coordinate(rng, data, text, name, fmt):
    lines = _lines(text)
    start, count = _vol_points(lines)
    k = rng.randrange(count)
    parts = lines[start + 2 + k].split()
    axis = rng.randrange(len(parts))
    value = rng.choice(["nan", "inf", "-inf", "1e400", "abc", "1e308"])
    parts[axis] = value
    lines[start + 2 + k] = "  ".join(parts)
    return "\n".join(lines).encode(), f"point {k + 1}: {'xyz'[axis]} = {value}", [str(k + 1), value]


def _v_counts(rng, data, text, name, fmt):
    lines = _lines(text)
    start, count = _vol_points(lines)
    new = rng.choice([str(count + 5), str(count - 5), "999999999", "-1", "x"])
    lines[start + 1] = new
    return "\n".join(lines).encode(), f"points count {count} -> {new}", []


# --- --set values -------------------------------------------------------------------------------


def _schema(scenario):
    from gelsurf.scenarios import SCENARIOS

    return SCENARIOS[scenario].schema


def _out_of_range(f, rng):
    """A number outside the field's range, or None if it has none."""
    options = []
    if f.low is not None:
        options += [repr(float(f.low)) if f.low_open else repr(f.low - max(abs(f.low), 1) * 1e-3), repr(f.low - 1)]
    if f.high is not None:
        options += [repr(float(f.high)) if f.high_open else repr(f.high + max(abs(f.high), 1) * 1e-3),
                    repr(f.high * 10 + 1)]
    return rng.choice(options) if options else None


def _set_value(rng, f, reading_only):
    """A TOML literal for the field ``f``."""
    kind = f.kind
    pool = ["wrong"] * 3 + ["nonfinite"] * 2 + (["range"] * 3 if f.low is not None or f.high is not None else [])
    if not reading_only:
        pool += ["extreme"] * 4
    if kind in ("chi_law", "history"):
        pool += ["table"] * 4
    if kind is str or f.choices:
        pool += ["choice"] * 3
    what = rng.choice(pool)
    if what == "wrong":
        value = _wrong_text(rng)
        if kind is bool:
            value = rng.choice(["1", "0", "'true'", "yes", "[true]"])
        if kind is str:
            value = rng.choice(["1", "true", "[1]", "{a = 1}", "1.5"])
        return value
    if what == "nonfinite":
        return rng.choice(["nan", "inf", "-inf", "1e400", "-1e400", "+nan"])
    if what == "range":
        return _out_of_range(f, rng)
    if what == "table":
        return toml_value(rng.choice(BAD_HISTORIES if kind == "history" else BAD_CHI))
    if what == "choice":
        return rng.choice(["'nosuch'", "''", "' '", f"'{str(f.default).upper()}'", f"'{f.default}x'"])
    if kind is int:
        return rng.choice(["0", "-1", "1", "2", "3", "1.5", "2.0", "99999999999999999999", "10001", "-99999999999",
                           "1e3", "100000"])
    if kind is bool:
        return rng.choice(["true", "false"])
    return _extreme_text(rng)


def _set_case(rng, scenario, reading_only):
    schema = _schema(scenario)
    fields = sorted(schema.fields)
    overrides = dict(SHORT[scenario])
    parts, names = [], []
    for _ in range(1 if reading_only else rng.choice([1, 1, 2])):
        if rng.random() < 0.12:
            base = rng.choice(fields)
            key = rng.choice([base + "x", base.upper(), base.replace(".", "_"), base.split(".")[0],
                              base + ".x", "nosuch." + base.split(".")[-1], base.split(".")[-1], "." + base,
                              base + ".", "a..b"])
            value = rng.choice(["1", "'x'", "{a = 1}"])
        else:
            key = rng.choice(fields)
            value = _set_value(rng, schema.fields[key], reading_only)
        overrides.pop(key, None)
        overrides[key] = value
        parts.append(f"{key}={value}")
        names += [key, key.split(".")[-1]] + _set_value_names(value)
    args = [scenario, "--mesh", "coarse"]
    for key, value in overrides.items():
        args += ["--set", f"{key}={value}"]
    return scenario, "--set " + " --set ".join(parts), args, {}, names


def _set_value_names(value):
    out = [value.strip("'")] if value.strip("'").strip() else []
    try:
        number = float(value)
    except ValueError:
        return out
    return out + _value_names(number)


# --- the cases ----------------------------------------------------------------------------------


def case(seed, index, kinds=KINDS, reading_only=False):
    """Case number ``index`` of ``seed``: made from these two alone."""
    rng = random.Random(f"gelsurf-fuzz:{seed}:{index}")
    kind = kinds[index % len(kinds)]
    if kind == "model":
        target, description, args, files, names = _model_case(rng, reading_only)
    elif kind == "mesh":
        target, description, args, files, names = _mesh_case(rng, reading_only)
    else:
        scenario = SCENARIO_NAMES[(index // len(kinds)) % len(SCENARIO_NAMES)]
        target, description, args, files, names = _set_case(rng, scenario, reading_only)
    return Case(index, kind, target, description, args, files, [n for n in dict.fromkeys(names) if n])


def cases(seed, count, kinds=KINDS, reading_only=False):
    return [case(seed, i, kinds, reading_only) for i in range(count)]


# --- running and classifying --------------------------------------------------------------------


def _finite_everywhere(summary, path=""):
    """Where summary.json holds a null (a non-finite number) outside the echoed parameters."""
    if isinstance(summary, dict):
        for k, v in summary.items():
            if k in ("parameters", "sweep", "resume", "resumed_from") or "forward" in k or "backward" in k:
                continue  # inputs echoed (friction may be inf, written null)
            yield from _finite_everywhere(v, f"{path}.{k}" if path else k)
    elif isinstance(summary, list):
        for i, v in enumerate(summary):
            yield from _finite_everywhere(v, f"{path}[{i}]")
    elif summary is None or (isinstance(summary, float) and not math.isfinite(summary)):
        yield path


# CSV columns that hold nan by design where the quantity is undefined: the crawler's local curvature
# is nan within its window's half-width of the axis' ends
UNDEFINED = {("axis_at_peak.csv", "curvature_per_m")}


def _check_results(out):
    """Why the result folder ``out`` of an exit 0 is not a complete, finite result ('' if it is)."""
    summary_path = out / "summary.json"
    if not summary_path.is_file():
        return "no summary.json"
    try:
        summary = json.loads(summary_path.read_text())
    except ValueError as err:
        return f"summary.json is not JSON: {err}"
    if summary.get("status") != "complete":
        return f"summary.json says {summary.get('status')!r}"
    for path in sorted(out.rglob("summary.json")):
        sub = json.loads(path.read_text())
        if path != summary_path and sub.get("status") != "complete":
            return f"{path.relative_to(out)} says {sub.get('status')!r}"
        bad = list(_finite_everywhere(sub))
        if bad:
            return f"{path.relative_to(out)}: null (non-finite) at {', '.join(bad[:5])}"
    for path in sorted(out.rglob("*.csv")):
        with path.open(newline="") as stream:
            rows = csv.reader(stream)
            header = next(rows, [])
            for row_number, row in enumerate(rows, start=1):
                if len(row) != len(header):
                    return f"{path.relative_to(out)}: row {row_number + 1} has {len(row)} of {len(header)} cells"
                for column, cell in zip(header, row):
                    if (path.name, column) in UNDEFINED:
                        continue
                    try:
                        number = float(cell)
                    except ValueError:
                        if cell.strip() == "":
                            return f"{path.relative_to(out)}: an empty cell in row {row_number + 1}"
                        continue
                    if not math.isfinite(number):
                        return f"{path.relative_to(out)}: {cell} in row {row_number + 1}"
    return ""


def _named(line, names):
    message = line[len(ERROR):]
    for name in names:
        if re.search(r"(?<![A-Za-z0-9_])" + re.escape(name) + r"(?![A-Za-z0-9_])", message):
            return True
    return False


def classify(case, code, stderr, out):
    """(class, reason) of a finished run (exit ``code``, ``stderr`` text, result folder ``out``)."""
    lines = [line for line in stderr.splitlines() if line.strip()]
    if "Traceback (most recent call last)" in stderr:
        return "traceback", next((line for line in reversed(lines) if not line.startswith(" ")), "")
    left = out / "summary.json"
    if code != 0 and left.is_file():
        try:
            if json.loads(left.read_text()).get("status") == "complete":
                return "garbage", f"exit {code}, but summary.json says complete"
        except ValueError:
            pass
    if code == 0:
        reason = _check_results(out)
        return ("garbage", reason) if reason else ("complete", "")
    errors = [line for line in lines if line.startswith(ERROR)]
    if code == 2 and len(errors) == 1:
        others = [line for line in lines if not line.startswith(ERROR) and not PROGRESS.match(line)]
        if not _named(errors[0], case.names):
            return "error-unnamed", f"names none of {case.names[:8]}"
        if others:
            return "error-noisy", f"{len(others)} other lines on stderr"
        return "error", ""
    return "other-exit", f"exit {code}, {len(errors)} '{ERROR}' lines"


def run_case(case, timeout, memory_gb=4.0, keep=None):
    """Run ``case`` in a temporary folder (or in ``keep``/NNNN); its result as a dict."""
    with tempfile.TemporaryDirectory(prefix="gelsurf-fuzz-") as tmp:
        folder = Path(keep) / f"{case.index:04d}" if keep else Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        for name, data in case.files.items():
            (folder / name).write_bytes(data)
        argv = [sys.executable, "-m", "gelsurf", "run", *case.args, "--out", "out"]
        env = dict(os.environ, MPLBACKEND="Agg", PYTHONUNBUFFERED="1")
        started = time.monotonic()
        proc = subprocess.Popen(argv, cwd=folder, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                process_group=0)
        if memory_gb and hasattr(resource, "prlimit"):
            limit = int(memory_gb * 2**30)
            try:
                resource.prlimit(proc.pid, resource.RLIMIT_AS, (limit, limit))
            except (ProcessLookupError, PermissionError, OSError):
                pass
        try:
            _, err = proc.communicate(timeout=timeout)
            seconds = time.monotonic() - started
            stderr = err.decode(errors="replace")
            cls, reason = classify(case, proc.returncode, stderr, folder / "out")
            code = proc.returncode
        except subprocess.TimeoutExpired:
            with _suppress():
                os.killpg(proc.pid, signal.SIGKILL)
            _, err = proc.communicate()
            seconds, code = time.monotonic() - started, None
            stderr = err.decode(errors="replace")
            cls, reason = "hang", f"no exit after {timeout:g} s (killed)"
    return {"index": case.index, "kind": case.kind, "target": case.target, "description": case.description,
            "class": cls, "reason": reason, "exit": code, "seconds": round(seconds, 2),
            "argv": ["gelsurf", "run", *case.args, "--out", "out"], "stderr": stderr}


class _suppress:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return exc[0] is not None and issubclass(exc[0], OSError)


def _tail(text, lines=12, chars=2500):
    kept = [line for line in text.splitlines() if line.strip() and not PROGRESS.match(line)]
    out = "\n".join(kept[-lines:])
    return out[-chars:]


def _machine():
    cpu = ""
    with _suppress():
        cpu = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                    if line.startswith("model name")), "")
    commit, dirty = "", None
    with _suppress():
        commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True,
                                check=False).stdout.strip()
        dirty = bool(subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                                    capture_output=True, text=True, check=False).stdout.strip())
    try:
        from importlib.metadata import version

        gelsurf_version = version("gelsurf")
    except Exception:  # not installed: run from the tree
        gelsurf_version = ""
    return {"platform": platform.platform(), "cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "gelsurf": gelsurf_version, "commit": commit, "uncommitted_changes": dirty}


def report(results, args, command, wall, machine):
    counts = {kind: dict.fromkeys(CLASSES, 0) for kind in args.kinds}
    for r in results:
        counts[r["kind"]][r["class"]] += 1
    total = {cls: sum(c[cls] for c in counts.values()) for cls in CLASSES}
    failures = [{k: v for k, v in r.items() if k != "stderr"} | {"stderr_tail": _tail(r["stderr"])}
                for r in results if r["class"] not in CLEAN]
    clean = [[r["index"], r["kind"], r["target"], r["description"][:160], r["class"]]
             for r in results if r["class"] in CLEAN]
    return {"command": command, "seed": args.seed, "cases": len(results), "kinds": list(args.kinds),
            "timeout_s": args.timeout, "jobs": args.jobs, "machine": machine,
            "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "wall_time_s": round(wall, 1),
            "run_seconds": round(sum(r["seconds"] for r in results), 1),
            "counts": {"total": total, **counts}, "not_clean": failures,
            "clean_columns": ["index", "kind", "target", "description", "class"], "clean": clean}


def table(data):
    """The counts of a fuzz JSON as the Markdown table of docs/reliability.md ("Bad input")."""
    label = {"model": "model file", "mesh": "mesh file", "set": "`--set`", "total": "all"}
    lines = [f"({data['cases']} cases, {data['wall_time_s']:.0f} s, --jobs {data['jobs']})", "",
             "| kind | cases | " + " | ".join(CLASSES) + " |", "|---|---|" + "---|" * len(CLASSES)]
    kinds = [k for k in data["counts"] if k != "total"] + ["total"]
    for kind in kinds:
        counts = data["counts"][kind]
        cells = [label[kind], str(sum(counts.values()))] + [str(counts[c]) for c in CLASSES]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", type=int, default=300, help="how many cases (default 300)")
    parser.add_argument("--seed", type=int, default=1, help="the seed every case is made from (default 1)")
    parser.add_argument("--jobs", type=int, default=2, help="runs at a time (default 2)")
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds per run before it is a hang (120)")
    parser.add_argument("--memory", type=float, default=4.0, help="address-space limit per run in GB (4; 0: none)")
    parser.add_argument("--kinds", default=",".join(KINDS), help="comma-separated: model,mesh,set (default all)")
    parser.add_argument("--out", default=None, help="the JSON to write (e.g. docs/fuzz.json; default: none)")
    parser.add_argument("--only", default=None, help="comma-separated case numbers to run (of --cases)")
    parser.add_argument("--keep", default=None, help="keep each case's folder in DIR/NNNN")
    parser.add_argument("--list", action="store_true", help="print the cases, run nothing")
    parser.add_argument("--verbose", action="store_true", help="print each run's last line of stderr")
    parser.add_argument("--reading-only", action="store_true",
                        help="only inputs refused while reading (as tests/test_fuzz.py runs)")
    parser.add_argument("--table", metavar="JSON", default=None,
                        help="print the counts of a written JSON as docs/reliability.md's table, run nothing")
    args = parser.parse_args(argv)
    if args.table:
        print(table(json.loads(Path(args.table).read_text())))
        return 0
    args.kinds = tuple(k for k in args.kinds.split(",") if k)
    if not args.kinds or set(args.kinds) - set(KINDS):
        parser.error(f"--kinds: give some of {','.join(KINDS)}")
    indices = [int(i) for i in args.only.split(",")] if args.only else range(args.cases)
    todo = [case(args.seed, i, args.kinds, args.reading_only) for i in indices]
    if args.list:
        for c in todo:
            print(f"{c.index:5d} {c.kind:5s} {c.target:18s} {c.description}")
        return 0
    command = "python benchmarks/fuzz.py " + shlex.join(
        [f"--cases={args.cases}", f"--seed={args.seed}", f"--jobs={args.jobs}", f"--timeout={args.timeout:g}",
         f"--kinds={','.join(args.kinds)}"] + ([f"--only={args.only}"] if args.only else [])
        + (["--reading-only"] if args.reading_only else []) + ([f"--out={args.out}"] if args.out else []))
    started, machine = time.monotonic(), _machine()  # the code as the run starts
    results = []
    with concurrent.futures.ThreadPoolExecutor(max_workers=max(args.jobs, 1)) as pool:
        futures = [pool.submit(run_case, c, args.timeout, args.memory, args.keep) for c in todo]
        for future in concurrent.futures.as_completed(futures):
            r = future.result()
            results.append(r)
            mark = "" if r["class"] in CLEAN else "  <--"
            print(f"[{len(results)}/{len(todo)}] {r['index']:5d} {r['kind']:5s} {r['target']:18s} "
                  f"{r['class']:13s} {r['seconds']:6.1f} s  {r['description'][:90]}{mark}", flush=True)
            if args.verbose:
                print("        " + (_tail(r["stderr"], lines=1, chars=300) or "(no stderr)"), flush=True)
    results.sort(key=lambda r: r["index"])
    wall = time.monotonic() - started
    data = report(results, args, command, wall, machine)
    if args.out:
        Path(args.out).write_text(json.dumps(data, indent=1) + "\n")
    print(json.dumps(data["counts"]["total"]), f"wall {wall:.0f} s")
    return 0 if all(r["class"] in CLEAN for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
