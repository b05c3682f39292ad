"""The configuration schema: defaults, overrides, and one clear ConfigError for bad input."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gelsurf.chi import chi_law_from_config
from gelsurf.config import REQUIRED, Field, Schema, load_config, load_raw, parse_override
from gelsurf.errors import ConfigError
from gelsurf.history import history_from_config


def _pairs(value, key):
    """Toy parse-field: an array of [t, T] pairs -> tuple of float pairs."""
    if not isinstance(value, list) or not all(
        isinstance(p, list) and len(p) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in p)
        for p in value
    ):
        raise ValueError("expected an array of [t, T] pairs")
    return tuple((float(t), float(T)) for t, T in value)


SCHEMA = Schema(
    [
        Field("body.G", default=1e4, unit="Pa", low=0, low_open=True, doc="shear modulus"),
        Field("body.lambda_o", default=1.5, low=1, low_open=True, doc="reference stretch"),
        Field("body.chi", default=0.2, doc="mixing parameter"),
        Field("membrane.h", default=2e-4, unit="m", low=0, low_open=True, doc="thickness"),
        Field("bath.mu_e", default=None, unit="J/mol", doc="bath potential"),
        Field("time.steps", int, default=10, low=1, doc="number of steps"),
        Field("time.T", "history", default=[[0, 298], [10, 303]], parse=_pairs, doc="temperature"),
        Field("mesh.kind", str, default="axisymmetric", choices=("axisymmetric", "3d")),
        Field("output.vtk", bool, default=True, doc="write VTK fields"),
        Field("bath.T", "history", default=298.0, unit="K", parse=history_from_config, doc="bath temperature"),
        Field("membrane.chi", "chi_law", default=0.2, parse=chi_law_from_config, doc="coating chi(T)"),
    ],
    sections={"body": "the gel body", "time": "time stepping"},
)


def write(tmp_path, text, name="run.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_defaults_filled_and_parsed():
    config = load_config(SCHEMA)
    assert config["body"] == {"G": 1e4, "lambda_o": 1.5, "chi": 0.2}
    assert config["bath"]["mu_e"] is None
    assert config["time"]["T"] == ((0.0, 298.0), (10.0, 303.0))
    assert config["output"]["vtk"] is True


def test_file_values_int_to_float_and_raw_stays_plain(tmp_path):
    path = write(tmp_path, "[body]\nG = 20000\n[time]\nT = [[0, 300]]\n")
    raw = load_raw(SCHEMA, path)
    assert raw["body"]["G"] == 20000.0 and isinstance(raw["body"]["G"], float)
    assert raw["time"]["T"] == [[0, 300]]  # raw: what summary.json records
    assert SCHEMA.parse(raw)["time"]["T"] == ((0.0, 300.0),)


def test_override_wins_over_file(tmp_path):
    path = write(tmp_path, "body.G = 2e4\nmembrane = { h = 1e-4 }\n")
    config = load_config(SCHEMA, path, ["body.G=3e4", "mesh.kind=3d", "time.T=[[0, 310]]"])
    assert config["body"]["G"] == 3e4
    assert config["membrane"]["h"] == 1e-4
    assert config["mesh"]["kind"] == "3d"  # bare word taken as string
    assert config["time"]["T"] == ((0.0, 310.0),)


def test_unknown_key_suggests_closest():
    with pytest.raises(ConfigError, match=r"unknown key 'body\.GG'; did you mean 'body\.G'\?"):
        SCHEMA.check({"body": {"GG": 1.0}})
    with pytest.raises(ConfigError, match=r"unknown key 'membrane\.H'; did you mean 'membrane\.h'\?"):
        load_config(SCHEMA, overrides=["membrane.H=1e-4"])
    with pytest.raises(ConfigError, match=r"unknown key 'zzz'; known keys: bath, body"):
        SCHEMA.check({"zzz": 1})


@pytest.mark.parametrize(
    "data, pattern",
    [
        ({"body": {"G": -5}}, r"body\.G = -5\.0 is out of range: must be > 0 Pa"),
        ({"body": {"G": 0}}, r"body\.G = 0\.0 is out of range: must be > 0 Pa"),
        ({"body": {"lambda_o": 1}}, r"body\.lambda_o = 1\.0 is out of range: must be > 1"),
        ({"time": {"steps": 0}}, r"time\.steps = 0 is out of range: must be >= 1"),
        ({"mesh": {"kind": "2d"}}, r"mesh\.kind = '2d' is not allowed: must be one of 'axisymmetric', '3d'"),
    ],
)
def test_out_of_range_names_key_value_and_range(data, pattern):
    with pytest.raises(ConfigError, match=pattern):
        SCHEMA.check(data)


@pytest.mark.parametrize(
    "data, pattern",
    [
        ({"body": {"G": True}}, r"body\.G = true has the wrong type: expected a number \(Pa\), got a boolean"),
        ({"body": {"G": "10 kPa"}}, r"body\.G = '10 kPa' has the wrong type"),
        ({"body": {"G": math.nan}}, r"body\.G = nan is not a finite number"),
        ({"body": {"G": 10**400}}, r"body\.G = .* is not a finite number"),
        ({"time": {"steps": 2.5}}, r"time\.steps = 2\.5 has the wrong type: expected an integer"),
        ({"output": {"vtk": 1}}, r"output\.vtk = 1 has the wrong type: expected true or false"),
        ({"body": 3}, r"'body' is a table, not a value; its keys are body\.G, body\.lambda_o, body\.chi"),
        ({"time": {"T": [[0, "hot"]]}}, r"time\.T = .* is not valid: expected an array of \[t, T\] pairs"),
    ],
)
def test_wrong_types_rejected(data, pattern):
    with pytest.raises(ConfigError, match=pattern):
        SCHEMA.parse(SCHEMA.check(data))


def test_real_parsers_plug_in_and_name_the_key():
    config = load_config(SCHEMA, overrides=['membrane.chi={law="linear", chi_0=0.2, T_0=298, slope=0.1}'])
    assert config["membrane"]["chi"](299.0) == pytest.approx(0.3)
    assert config["bath"]["T"](5.0) == pytest.approx(298.0)
    with pytest.raises(ConfigError, match=r"^membrane\.chi\.law = 'cubic'"):  # parser's message kept as is
        load_config(SCHEMA, overrides=['membrane.chi={law="cubic"}'])


def test_integral_float_accepted_for_int():
    assert SCHEMA.check({"time": {"steps": 20.0}})["time"]["steps"] == 20


def test_toml_syntax_error_names_file_and_line(tmp_path):
    path = write(tmp_path, "[body]\nG = 1e4\nchi = = 0.3\n", name="broken.toml")
    with pytest.raises(ConfigError, match=r"config file '.*broken\.toml' is not valid TOML: .*line 3"):
        load_config(SCHEMA, path)


def test_missing_file_named(tmp_path):
    with pytest.raises(ConfigError, match=r"cannot read config file '.*nope\.toml'"):
        load_config(SCHEMA, tmp_path / "nope.toml")


def test_required_field():
    schema = Schema([Field("body.G", default=REQUIRED, doc="shear modulus")])
    with pytest.raises(ConfigError, match=r"missing required key 'body\.G' \(shear modulus\)"):
        load_config(schema)
    assert load_config(schema, overrides=["body.G=5"]) == {"body": {"G": 5.0}}


def test_override_syntax():
    assert parse_override("body.G = 2e4") == ("body.G", 2e4)
    assert parse_override("mesh.file=disk.vol") == ("mesh.file", "disk.vol")
    assert parse_override("a=1\nb = 2") == ("a", "1\nb = 2")  # never more than one key
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        parse_override("body.G")


def test_schema_definition_errors_are_programming_errors():
    with pytest.raises(ValueError, match="needs a parse callable"):
        Field("time.T", "history")
    with pytest.raises(ValueError, match="bad default"):
        Field("body.G", default=-1.0, low=0)
    with pytest.raises(ValueError, match="both as key and as table"):
        Schema([Field("body", default=1.0), Field("body.G", default=1.0)])


def test_describe_lists_every_key():
    text = SCHEMA.describe()
    lines = text.splitlines()
    assert lines[0].split() == ["key", "default", "unit", "range", "description"]
    assert "[body]  the gel body" in lines
    row = next(line for line in lines if line.startswith("body.G "))
    assert row.split() == ["body.G", "10000", "Pa", ">", "0", "shear", "modulus"]
    for name in SCHEMA.fields:
        assert any(line.startswith(name + " ") or line == name for line in lines), name


# --- property: arbitrary data either loads or raises ConfigError, nothing else -------------------

_keys = st.sampled_from([*SCHEMA.fields, "body", "time", "mesh", "x", "body.G.x"]) | st.text(max_size=8)
_leaf = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**500), max_value=10**500)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=10)
    | st.datetimes()
)
_values = st.recursive(_leaf, lambda inner: st.lists(inner, max_size=3)
                       | st.dictionaries(st.text(max_size=6), inner, max_size=3), max_leaves=8)


def _nested(flat):
    out = {}
    for key, value in flat.items():
        *tables, last = key.split(".")
        node = out
        for part in tables:
            child = node.setdefault(part, {})
            node = child if isinstance(child, dict) else {}
        node[last] = value
    return out


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(_keys, _values, max_size=5), st.booleans())
def test_random_data_loads_or_raises_config_error(flat, nest):
    data = _nested(flat) if nest else flat
    try:
        config = SCHEMA.parse(SCHEMA.check(data))
    except ConfigError as err:
        assert str(err) and "\n" not in str(err)
    else:
        assert set(config) == {"body", "membrane", "bath", "time", "mesh", "output"}


@settings(max_examples=300, deadline=None)
@given(st.lists(st.text(max_size=20) | st.builds("{}={}".format, _keys, st.text(max_size=12)), max_size=4))
def test_random_overrides_load_or_raise_config_error(overrides):
    try:
        config = load_config(SCHEMA, overrides=overrides)
    except ConfigError as err:
        assert str(err) and "\n" not in str(err)
    else:
        assert set(config) == {"body", "membrane", "bath", "time", "mesh", "output"}


# --- tables the user names, and arrays of tables -------------------------------------------------

MODEL = Schema(
    [
        Field("mesh.file", str, doc="mesh file"),
        Field("materials.*.G", default=1e4, unit="Pa", low=0, low_open=True, doc="shear modulus"),
        Field("materials.*.chi", "chi_law", default=0.2, parse=chi_law_from_config, doc="mixing parameter"),
        Field("bc.*.type", str, choices=("symmetry", "bath"), doc="kind of condition"),
        Field("bc.*.on", str, doc="boundary names"),
        Field("bc.*.mu_e", "history", default=None, parse=history_from_config, doc="bath potential"),
    ],
    arrays=("bc",),
)

MODEL_FILE = """
mesh.file = "gel.msh"
[materials.gel]
G = 2e4
[materials.shell]
chi = { law = "linear", chi_0 = 0.1, slope = 0.01, T_0 = 298 }
[[bc]]
type = "symmetry"
on = "bottom"
[[bc]]
type = "bath"
on = "top"
mu_e = -50
"""


def test_named_tables_and_arrays_of_tables_get_their_defaults(tmp_path):
    raw = load_raw(MODEL, write(tmp_path, MODEL_FILE))
    assert list(raw["materials"]) == ["gel", "shell"]  # in the file's order
    assert raw["materials"]["gel"] == {"G": 2e4, "chi": 0.2}
    assert raw["materials"]["shell"]["G"] == 1e4
    assert raw["bc"] == [{"type": "symmetry", "on": "bottom", "mu_e": None},
                         {"type": "bath", "on": "top", "mu_e": -50}]
    config = MODEL.parse(raw)
    assert config["materials"]["shell"]["chi"](308.0) == pytest.approx(0.2)
    assert config["bc"][1]["mu_e"](1e6) == -50.0 and config["bc"][0]["mu_e"] is None
    assert raw["bc"][1]["mu_e"] == -50  # raw stays plain data
    assert MODEL.field("materials.shell.G") is MODEL.fields["materials.*.G"]
    assert MODEL.field("bc.2.on") is MODEL.fields["bc.*.on"] and MODEL.field("bc.x.on") is None


def test_none_given_is_an_empty_table_or_array():
    raw = load_raw(MODEL, None, ["mesh.file=a.msh"])
    assert raw["materials"] == {} and raw["bc"] == []
    with pytest.raises(ConfigError, match=r"bc\.1: the configuration has no \[\[bc\]\] tables; a key cannot add one"):
        load_raw(MODEL, None, ["mesh.file=a.msh", "bc.1.on=top"])


def test_overrides_reach_named_and_numbered_tables(tmp_path):
    path = write(tmp_path, MODEL_FILE)
    raw = load_raw(MODEL, path, ["materials.gel.G=3e4", "bc.2.on=top|rim", "materials.core.G=5e3"])
    assert raw["materials"]["gel"]["G"] == 3e4 and raw["bc"][1]["on"] == "top|rim"
    assert raw["materials"]["core"] == {"G": 5e3, "chi": 0.2}  # a new named table, with defaults
    with pytest.raises(ConfigError, match=r"bc\.3: the configuration has 2 \[\[bc\]\] tables \(bc\.1 \.\.\. bc\.2\); "
                                          r"a key cannot add one"):
        load_raw(MODEL, path, ["bc.3.on=rim"])
    with pytest.raises(ConfigError, match=r"unknown key 'bc\.0\.on'"):
        load_raw(MODEL, path, ["bc.0.on=rim"])


def test_errors_inside_named_and_numbered_tables_name_the_instance(tmp_path):
    with pytest.raises(ConfigError, match=r"unknown key 'materials\.gel\.GG'; did you mean 'materials\.gel\.G'\?"):
        load_raw(MODEL, write(tmp_path, MODEL_FILE.replace("G = 2e4", "GG = 2e4")))
    with pytest.raises(ConfigError, match=r"materials\.shell\.G = -1\.0 is out of range: must be > 0"):
        load_raw(MODEL, write(tmp_path, MODEL_FILE), ["materials.shell.G=-1.0"])
    with pytest.raises(ConfigError, match=r"missing required key 'bc\.2\.type'"):
        load_raw(MODEL, write(tmp_path, MODEL_FILE.replace('type = "bath"\n', "")))
    with pytest.raises(ConfigError, match=r"bc\.1\.type = 'clamp' is not allowed: must be one of 'symmetry', 'bath'"):
        load_raw(MODEL, write(tmp_path, MODEL_FILE.replace('"symmetry"', '"clamp"')))
    with pytest.raises(ConfigError, match=r"'bc' is an array of tables, each written \[\[bc\]\]"):
        load_raw(MODEL, write(tmp_path, 'mesh.file = "a.msh"\n[bc]\ntype = "bath"\n'))
    with pytest.raises(ConfigError, match=r"bc\.2\.mu_e = 'warm' must be a finite number"):
        MODEL.parse(load_raw(MODEL, write(tmp_path, MODEL_FILE.replace("mu_e = -50", 'mu_e = "warm"'))))


def test_describe_lists_the_keys_of_named_tables():
    text = MODEL.describe()
    assert "materials.*.G" in text and "bc.*.type" in text
