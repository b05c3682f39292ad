"""Property-based: random and malformed configurations, as ``--set`` overrides and as
TOML files, through ``gelsurf run`` for both scenarios.  Each is either accepted or ends with
exit status 2 and one line ``gelsurf: error: ...`` naming the key (or the file), never a
traceback.  Nothing is solved: the scenarios run up to their GelProblem (so their own
pre-solve checks run too, on a stub mesh), which is where the stub stops them."""

import contextlib
import io
import json
import math
import os
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gelsurf.cli import main
from gelsurf.scenarios import SCENARIOS, drug_release, free_swelling

NAMES = ("free-swelling", "drug-release")
# derandomize: the same examples every run (no flaky failures); explore with more examples by hand
SETTINGS = settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])


class Reached(BaseException):
    """The scenario got to building its GelProblem: the configuration passed every check."""


class Stub:
    """What the scenarios mesh and solve with, replaced: meshes are None, GelProblem stops."""

    box = disk_section = disk_eighth = staticmethod(lambda *args, **kwargs: None)

    def __init__(self, *args, **kwargs):
        raise Reached


class Validating:
    """A registered scenario that runs only its configuration checks."""

    def __init__(self, scenario):
        self.scenario, self.name, self.schema = scenario, scenario.name, scenario.schema

    def run(self, config, out, options):
        try:
            self.scenario.run(config, out, options)
        except Reached:
            return {"validated": True}
        raise AssertionError("the scenario ran past its GelProblem")


@pytest.fixture(scope="module", autouse=True)
def validate_only():
    with pytest.MonkeyPatch.context() as mp:
        for module in (free_swelling, drug_release):
            mp.setattr(module, "geometry", Stub)
            mp.setattr(module, "GelProblem", Stub)
        for name in NAMES:
            mp.setitem(SCENARIOS, name, Validating(SCENARIOS[name]))
        yield


def run(argv):
    """(exit status, stderr lines) of ``gelsurf ARGV`` in a fresh result folder."""
    err = io.StringIO()
    with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stderr(err), \
            contextlib.redirect_stdout(io.StringIO()):
        code = main([*argv, "--out", os.path.join(tmp, "out"), "--mesh", "coarse"])
    return code, err.getvalue().splitlines()


def assert_accepted_or_one_clear_error(code, lines, names):
    """Accepted (0), or exit 2 with one ``gelsurf: error:`` line naming one of ``names``."""
    assert code in (0, 2), (code, lines)
    if code == 0:
        assert lines == []
        return
    assert len(lines) == 1 and lines[0].startswith("gelsurf: error: "), lines
    assert "Traceback" not in lines[0]
    assert any(name in lines[0] for name in names), (names, lines[0])


# --- TOML text of random values ----------------------------------------------------------------


def toml_float(x):
    return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf") if math.isinf(x) else repr(x)


NUMBER = st.one_of(st.integers(-10**30, 10**30).map(str), st.floats().map(toml_float),
                   st.sampled_from(["0", "-1", "1e-300", "1e300", "nan", "inf", "-inf", "1.5", "298.0", "0.5",
                                    "43200.0", "1e400", "9" * 400]))
SCALAR = st.one_of(NUMBER, st.booleans().map(lambda b: str(b).lower()), st.text(max_size=8).map(json.dumps),
                   st.sampled_from(['"tanh"', '"linear"', '"steps"', '"cube"', '"disk"', '"bdf2"', "1979-05-27"]))
TABLE_KEYS = st.sampled_from(["kind", "t", "value", "law", "chi", "chi_L", "chi_H", "T_t", "delta_T", "T0", "slope"])


def inline_table(pairs):
    return "{" + ", ".join(f"{k} = {v}" for k, v in pairs.items()) + "}"


VALUE = st.recursive(SCALAR, lambda inner: st.one_of(
    st.lists(inner, max_size=4).map(lambda xs: "[" + ", ".join(xs) + "]"),
    st.dictionaries(TABLE_KEYS | st.from_regex(r"[a-z_]{1,6}", fullmatch=True), inner, max_size=4).map(inline_table)),
    max_leaves=8)
HISTORY = st.builds(lambda kind, t, v: inline_table({"kind": kind, "t": f"[{', '.join(t)}]",
                                                     "value": f"[{', '.join(v)}]"}),
                    st.sampled_from(['"linear"', '"steps"', '"cubic"', "1"]), st.lists(NUMBER, max_size=4),
                    st.lists(NUMBER, max_size=4))
NOT_TOML = st.text(max_size=12)  # not a TOML literal: taken as a plain string


def keys(name):
    schema = SCENARIOS[name].schema
    known = sorted(schema.fields) + sorted(schema.tables)
    near = st.sampled_from(known).flatmap(lambda k: st.sampled_from([k.upper(), k + "x", k[:-1], k.replace(".", "_")]))
    return st.one_of(st.sampled_from(known), near, st.from_regex(r"[a-z_]{1,8}(\.[a-zA-Z_]{1,8}){0,2}", fullmatch=True))


PLAUSIBLE = st.one_of(st.floats(-1e4, 1e6), st.floats(1e-12, 1e-2), st.floats(250.0, 350.0), st.floats(1.0, 3.0),
                      st.integers(-3, 50).map(float))
CHI_LAW = st.one_of(st.floats(-2.0, 3.0).map(repr), st.builds(
    lambda law, a, b, c, d: inline_table({"law": law, "chi_L": a, "chi_H": b, "T_t": c, "delta_T": d}),
    st.sampled_from(['"tanh"', '"linear"', '"constant"']), *[PLAUSIBLE.map(repr)] * 4))


def typed_value(field):
    """A value of the field's own type, in or near its range: these reach the scenario's checks."""
    if field.kind is bool:
        return st.booleans().map(lambda b: str(b).lower())
    if field.kind is str:
        return st.sampled_from([*(json.dumps(c) for c in field.choices or ()), '"x"'])
    if field.kind is int:
        return st.integers(-2, 12000).map(str)
    if field.kind == "chi_law":
        return CHI_LAW
    if field.kind == "history":
        return HISTORY
    return PLAUSIBLE.map(repr)


def overrides(name):
    fields = SCENARIOS[name].schema.fields
    typed = st.sampled_from(sorted(fields)).flatmap(lambda k: st.tuples(st.just(k), typed_value(fields[k])))
    garbage = st.tuples(keys(name), st.one_of(VALUE, HISTORY, NOT_TOML))
    return st.lists(typed | garbage, min_size=1, max_size=3)


# --- the properties ----------------------------------------------------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_defaults_are_accepted(name):
    assert run(["run", name]) == (0, [])


@pytest.mark.parametrize("name", NAMES)
@SETTINGS
@given(data=st.data())
def test_random_overrides_are_accepted_or_one_clear_error(name, data):
    items = data.draw(overrides(name))
    argv = ["run", name]
    for key, value in items:
        argv += ["--set", f"{key}={value}"]
    code, lines = run(argv)
    schema = SCENARIOS[name].schema
    # the message names a key given, or (a check across keys) another key of the scenario
    assert_accepted_or_one_clear_error(code, lines, [k.strip() for k, _ in items] + list(schema.fields))


@pytest.mark.parametrize("name", NAMES)
@SETTINGS
@given(data=st.data())
def test_random_toml_files_are_accepted_or_one_clear_error(name, data):
    schema = SCENARIOS[name].schema
    sections = st.sampled_from(sorted(schema.sections)) | st.from_regex(r"[a-z]{1,6}", fullmatch=True)
    keys = (st.sampled_from(sorted(f.split(".", 1)[1] for f in schema.fields))
            | st.from_regex(r"[a-z_]{1,6}", fullmatch=True))
    tables = data.draw(st.dictionaries(sections, st.dictionaries(keys, st.one_of(VALUE, HISTORY), max_size=4),
                                       max_size=3))
    text = "".join(f"[{table}]\n" + "".join(f"{k} = {v}\n" for k, v in pairs.items())
                   for table, pairs in tables.items())
    text += data.draw(st.sampled_from(["", "", "garbage line\n", "x = \n", "[body\n", "\x00\n"]))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "config.toml"
        path.write_text(text, encoding="utf-8")
        code, lines = run(["run", name, "--config", str(path)])
    named = [f"{table}.{k}" for table, pairs in tables.items() for k in pairs] + list(tables) + [str(path)]
    assert_accepted_or_one_clear_error(code, lines, named + list(schema.fields))


@SETTINGS
@given(raw=st.binary(max_size=40))
def test_undecodable_or_broken_toml_names_the_file(raw):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "c.toml"
        path.write_bytes(raw + b"\n[[")  # never valid TOML
        code, lines = run(["run", "free-swelling", "--config", str(path)])
    assert code == 2 and len(lines) == 1 and f"config file '{path}'" in lines[0], lines
