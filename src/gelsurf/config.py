"""Declarative configuration: one schema mechanism for every scenario.

A scenario declares its parameters as a :class:`Schema` of :class:`Field` s
with dotted keys (``"body.G"`` is key ``G`` of TOML table ``[body]``).
Configuration is data, never code: TOML files and ``--set key=value``
overrides are parsed with :mod:`tomllib`, checked against the schema (unknown
keys, types, ranges, choices) and returned as plain nested dicts with the
defaults filled in.  Every rejection is one :class:`ConfigError` naming the
key, the value and what is accepted.

A key segment ``*`` stands for tables that the user names (``materials.*.G`` is key ``G`` of
``[materials.gel]``, ``[materials.shell]``, ...) or, for a table listed in the schema's
``arrays``, for the tables of a TOML array written ``[[bc]]``, numbered 1, 2, ... in their order
(``--set bc.2.mu_e=-20``).  Each such table gets the fields' defaults; its required fields it
must give.
"""

from __future__ import annotations

import copy
import datetime
import difflib
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from .errors import ConfigError, GelsurfError


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED = _Required()
"""Default of a field that has no default: the configuration must give it."""

_EXPECTED = {float: "a number", int: "an integer", str: "a string", bool: "true or false"}


def _toml_key(key) -> str:
    """A table's key as TOML writes it: bare if it is letters, digits, ``_`` and ``-``, else quoted."""
    text = str(key)
    return text if text.replace("_", "").replace("-", "").isalnum() else repr(text)


def toml_text(value: Any) -> str:
    """A configuration value as a message shows it, in TOML's words: ``true``, ``false``,
    ``[1, true]``, ``{kind = "linear"}``, ``nan``; a value not given (None) is "not given"."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "not given"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_text(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {toml_text(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (datetime.date, datetime.time)):  # datetime.datetime is a date
        return value.isoformat()
    return repr(value)


def _show(value: Any) -> str:
    """Short printable form of a configuration value for messages (:func:`toml_text`, cut at 60 characters)."""
    text = toml_text(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _number(x: float) -> str:
    """``x`` as short text: 1e12, 1e-6, 0.5, 298 (``:g`` without its exponent's + and zeros)."""
    text = f"{x:g}"
    mantissa, e, exponent = text.partition("e")
    return f"{mantissa}e{int(exponent)}" if e else text


def _real(value: Any) -> bool:
    """Whether ``value`` is a number (bools are not)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _what(value: Any) -> str:
    """The TOML kind of ``value``, for 'got ...' in messages."""
    for kind, name in ((bool, "a boolean"), ((int, float), "a number"), (str, "a string"),
                       (dict, "a table"), (list, "an array")):
        if isinstance(value, kind):
            return name
    return f"a {type(value).__name__}"


@dataclass(frozen=True)
class Field:
    """One configuration key.

    ``kind`` is ``float``, ``int``, ``str`` or ``bool`` (type-checked here;
    ints are accepted for floats, bools are never numbers), or any tag such as
    ``"history"`` or ``"chi_law"`` whose raw TOML value is handed to ``parse``.
    ``parse(value, key)`` (optional for the plain kinds) turns the checked raw
    value into the object the scenario uses; on bad input it raises
    ConfigError (best naming ``key``) or ValueError.  ``default=REQUIRED`` makes the key mandatory; ``default=None``
    makes it optional (absent -> None).  ``low``/``high`` bound numbers
    (inclusive unless ``low_open``/``high_open``); ``choices`` lists the
    allowed values.  A field with a ``parse`` may have bounds too: they hold for every number
    of the parsed value (:meth:`check_parsed`): a number, an array of numbers, or an object
    whose ``range_values()`` lists its numbers as (key suffix, number) pairs (a history
    table's values, a chi law's chi values).
    """

    name: str
    kind: Any = float
    default: Any = REQUIRED
    unit: str = ""
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple | None = None
    doc: str = ""
    parse: Callable[[Any], Any] | None = None
    path: bool = False  # a file's path: in a configuration file, relative to that file's folder

    def __post_init__(self):
        if self.kind not in _EXPECTED and self.parse is None:
            raise ValueError(f"field {self.name}: kind {self.kind!r} needs a parse callable")
        if (self.low is not None or self.high is not None) and self.kind not in (float, int) and self.parse is None:
            raise ValueError(f"field {self.name}: bounds need kind float or int, or a parse")
        if self.choices is not None:
            object.__setattr__(self, "choices", tuple(self.choices))
        if self.default is not REQUIRED and self.default is not None and (self.kind in _EXPECTED
                                                                          or _real(self.default)):
            try:
                self.check(self.default)
            except ConfigError as err:
                raise ValueError(f"field {self.name}: bad default: {err}") from None

    def range_text(self, with_unit: bool = True) -> str:
        """Accepted values in words: '> 0 Pa', 'in (0, 1]', 'one of ...', or ''."""
        unit = f" {self.unit}" if self.unit and with_unit else ""
        if self.choices is not None:
            return "one of " + ", ".join(_show(c) for c in self.choices)
        if self.low is not None and self.high is not None:
            return (f"in {'(' if self.low_open else '['}{_number(self.low)}, "
                    f"{_number(self.high)}{')' if self.high_open else ']'}{unit}")
        if self.low is not None:
            return f"{'>' if self.low_open else '>='} {_number(self.low)}{unit}"
        if self.high is not None:
            return f"{'<' if self.high_open else '<='} {_number(self.high)}{unit}"
        return ""

    def check(self, value: Any, label: str | None = None) -> Any:
        """Return ``value`` type-checked and normalised (ints -> float for floats), or raise
        ConfigError naming ``label`` (default: the field name)."""
        key = label or self.name
        if self.kind in _EXPECTED:
            value = self._coerce(value, key)
        if self.choices is not None and value not in self.choices:
            raise ConfigError(f"{key} = {_show(value)} is not allowed: must be {self.range_text()}")
        if self.kind in _EXPECTED or _real(value):  # a parse-field's other values: checked once parsed
            self._check_range(value, key)
        return value

    def check_parsed(self, value: Any, label: str | None = None) -> None:
        """ConfigError naming ``label`` (and the part, e.g. ``temperature.T.value[2]``) unless
        every number of the parsed ``value`` is within the bounds (see the class doc)."""
        if self.low is None and self.high is None or value is None:
            return
        key = label or self.name
        if _real(value):
            parts = [("", value)]
        elif hasattr(value, "range_values"):
            parts = list(value.range_values())
        elif isinstance(value, (list, tuple)) and all(_real(v) for v in value):
            parts = [(f"[{i}]", v) for i, v in enumerate(value)]
        else:
            raise TypeError(f"field {self.name}: cannot bound a {type(value).__name__}")
        for suffix, number in parts:
            self._check_range(number, key + suffix)

    def _check_range(self, value: Any, key: str) -> None:
        if self.low is None and self.high is None:
            return
        if isinstance(value, float) and math.isnan(value):  # every comparison with NaN is false
            raise ConfigError(f"{key} = nan is not a number: must be {self.range_text()}")
        too_low = self.low is not None and (value <= self.low if self.low_open else value < self.low)
        too_high = self.high is not None and (value >= self.high if self.high_open else value > self.high)
        if too_low or too_high:
            raise ConfigError(f"{key} = {_show(value)} is out of range: must be {self.range_text()}")

    def _coerce(self, value: Any, key: str) -> Any:
        kind = self.kind
        numeric = isinstance(value, (int, float)) and not isinstance(value, bool)
        if kind is float and numeric:
            try:
                number = float(value)
            except OverflowError:
                number = math.inf
            if not math.isfinite(number):
                raise ConfigError(f"{key} = {_show(value)} is not a finite number")
            return number
        if kind is int and numeric and (isinstance(value, int) or value.is_integer()):
            return int(value)
        if kind in (str, bool) and isinstance(value, kind):
            return value
        unit = f" ({self.unit})" if self.unit else ""
        raise ConfigError(f"{key} = {_show(value)} has the wrong type: "
                          f"expected {_EXPECTED[kind]}{unit}, got {_what(value)}")


WILD = "*"  # a key segment that stands for a table the user names, or for one of an array of tables
_INSTANCE = object()  # marks, in a flat dict, a named or numbered table that the input holds


def not_above(first: str, second: str, why: str) -> Callable[[dict], None]:
    """A rule of a :class:`Schema` (its ``rules``): the number key ``first`` may not exceed the
    number key ``second`` where both are given (``why`` says why, in the message)."""

    def rule(checked: dict) -> None:
        a, b = _get(checked, first), _get(checked, second)
        if a is not None and b is not None and a > b:
            raise ConfigError(f"{first} = {_show(a)} is larger than {second} = {_show(b)}: {why}")

    rule.__doc__ = f"{first} <= {second} ({why})"
    return rule


def not_below(first: str, second: str, fraction: float, why: str) -> Callable[[dict], None]:
    """A rule of a :class:`Schema`: the number key ``first`` is at least ``fraction`` times the number
    key ``second`` where both are given (``why`` says why, in the message)."""

    def rule(checked: dict) -> None:
        a, b = _get(checked, first), _get(checked, second)
        if a is not None and b is not None and a < fraction * b:
            raise ConfigError(f"{first} = {_show(a)} is below {fraction:g} x {second} = {_show(fraction * b)}: {why}")

    rule.__doc__ = f"{first} >= {fraction:g} {second} ({why})"
    return rule


class Schema:
    """The set of fields of one scenario.  ``sections`` optionally documents the
    tables (``{"body": "the gel body", ...}``) for :meth:`describe`; ``arrays`` names the
    tables ``T`` whose fields ``T.*.key`` come from a TOML array of tables ``[[T]]``;
    ``rules`` are checks across keys (e.g. :func:`not_above`), each ``rule(checked)`` raising
    ConfigError, run on every configuration once its keys are checked."""

    def __init__(self, fields, sections: dict[str, str] | None = None, arrays=(), rules=()):
        fields = list(fields)
        self.fields: dict[str, Field] = {f.name: f for f in fields}
        if len(self.fields) != len(fields):
            raise ValueError("duplicate field names in schema")
        if deep := [f.name for f in fields if f.name.split(".").count(WILD) > 1 or f.name.endswith(WILD)]:
            raise ValueError(f"one '*' per key, not at its end: {deep}")
        self.tables = {f.name.rsplit(".", i)[0] for f in fields for i in range(1, f.name.count(".") + 1)}
        if clash := self.tables & set(self.fields):
            raise ValueError(f"names used both as key and as table: {sorted(clash)}")
        self.arrays = frozenset(arrays)
        if stray := {a for a in self.arrays if f"{a}.{WILD}" not in self.tables}:
            raise ValueError(f"arrays without '<name>.*.<key>' fields: {sorted(stray)}")
        self.rules = tuple(rules)
        self.sections = dict(sections or {})
        if stray := set(self.sections) - self.tables:
            raise ValueError(f"documented sections without fields: {sorted(stray)}")

    def field(self, key: str) -> Field | None:
        """The field of a concrete key (``materials.gel.G`` -> ``materials.*.G``), or None."""
        pattern, count = self._pattern(key)
        return self.fields.get(pattern) if count == key.count(".") + 1 else None

    def check(self, data: dict) -> dict:
        """Validate a nested dict (as parsed from TOML) and fill defaults; values stay raw
        (parse-fields are not parsed yet) so the result is plain data."""
        return self.check_flat(self.flatten(data))

    def parse(self, checked: dict) -> dict:
        """Apply the fields' ``parse`` callables to a dict returned by :meth:`check`."""
        out = copy.deepcopy(checked)
        for name, field in self.fields.items():
            if field.parse is None:
                continue
            for key in self._keys_of(name, out):
                value = _get(out, key)
                if value is None:
                    continue
                try:
                    value = field.parse(value, key)
                except (GelsurfError, ValueError) as err:
                    message = str(err)
                    if not message.startswith(key):
                        message = f"{key} = {_show(value)} is not valid: {message}"
                    raise ConfigError(message) from None
                field.check_parsed(value, key)
                _set(out, key, value)
        return out

    def describe(self) -> str:
        """Text table of every key: default, unit, accepted range, description."""
        rows = [("key", "default", "unit", "range", "description")]
        for f in self.fields.values():
            default = ("(required)" if f.default is REQUIRED else "-" if f.default is None
                       else f"{f.default:g}" if isinstance(f.default, float) else _show(f.default))
            rows.append((f.name, default, f.unit, f.range_text(with_unit=False), f.doc))
        widths = [max(len(r[i]) for r in rows) for i in range(4)]
        lines, table = [], None
        for i, row in enumerate(rows):
            section = row[0].split(".")[0] if i and "." in row[0] else None
            if i and section != table and section in self.sections:
                lines.append(f"[{section}]  {self.sections[section]}")
            table = section
            lines.append("  ".join(c.ljust(w) for c, w in zip(row, widths)) + "  " + row[4])
        lines += [f"checked across keys: {rule.__doc__}" for rule in self.rules if rule.__doc__]
        return "\n".join(line.rstrip() for line in lines)

    # --- internals ---------------------------------------------------------------

    def _pattern(self, key: str) -> tuple[str, int]:
        """(the schema name that ``key`` is an instance of, how many of its segments matched):
        ``materials.gel.G`` -> (``materials.*.G``, 3); a segment under an array must be a
        number >= 1.  An unknown key matches fewer segments than it has."""
        matched: list[str] = []
        names = self.tables | set(self.fields)
        for part in key.split("."):
            here = ".".join(matched)
            exact, wild = (f"{here}.{part}", f"{here}.{WILD}") if here else (part, WILD)
            if exact in names:
                matched.append(part)
            elif wild in names and (here not in self.arrays or (part.isdigit() and int(part) >= 1)):
                matched.append(WILD)
            else:
                break
        return ".".join(matched), len(matched)

    def flatten(self, data: dict, prefix: str = "") -> dict[str, Any]:
        """A nested configuration (TOML tables) as {dotted key: value}, unknown keys refused."""
        flat: dict[str, Any] = {}
        for k, value in data.items():
            key = f"{prefix}{k}"
            pattern, count = self._pattern(key)
            if count != key.count(".") + 1:
                raise self.unknown(key)
            if pattern in self.fields:
                flat[key] = value
                continue
            if pattern in self.arrays:
                if not (isinstance(value, list) and all(isinstance(v, dict) for v in value)):
                    raise ConfigError(f"{key} = {_show(value)}: '{key}' is an array of tables, each written "
                                      f"[[{key}]]; their keys are {', '.join(self._children(pattern + '.' + WILD))}")
                value = {str(i): item for i, item in enumerate(value, 1)}
            elif not isinstance(value, dict):
                raise ConfigError(f"{key} = {_show(value)}: '{key}' is a table, not a value; "
                                  f"its keys are {', '.join(self._children(pattern))}")
            if pattern.endswith(WILD):
                flat[key] = _INSTANCE
            flat.update(self.flatten(value, key + "."))
        return flat

    def check_flat(self, flat: dict[str, Any]) -> dict:
        """{dotted key: value} checked and completed with defaults, as nested plain data."""
        instances: dict[str, dict] = {}  # "materials" -> {"materials.gel": None, ...} in input order
        for key in flat:
            pattern = self._pattern(key)[0].split(".")
            if WILD in pattern:
                at = pattern.index(WILD)
                instances.setdefault(".".join(pattern[:at]), {})[".".join(key.split(".")[:at + 1])] = None
        for table in self.arrays:  # numbered tables come from the input's [[table]]s: an override cannot add one
            have = sum(1 for p in instances.get(table, ()) if flat.get(p) is _INSTANCE)
            extra = [p for p in instances.get(table, ()) if flat.get(p) is not _INSTANCE]
            if extra:
                which = f"{have} [[{table}]] table{'' if have == 1 else 's'} ({table}.1 ... {table}.{have})" if have \
                    else f"no [[{table}]] tables"
                raise ConfigError(f"{extra[0]}: the configuration has {which}; a key cannot add one")
        out: dict = {}
        for table in {name.split(f".{WILD}.")[0] for name in self.fields if f".{WILD}." in name}:
            _set(out, table, {})
        for name, field in self.fields.items():
            table, wild, tail = name.partition(f".{WILD}.")
            for key in [f"{p}.{tail}" for p in instances.get(table, ())] if wild else [name]:
                if key in flat and flat[key] is not _INSTANCE:
                    value = field.check(flat[key], key)
                elif field.default is REQUIRED:
                    raise ConfigError(f"missing required key '{key}'" + (f" ({field.doc})" if field.doc else ""))
                else:
                    value = copy.deepcopy(field.default)
                _set(out, key, value)
        for table in self.arrays:
            numbered = _get(out, table)
            _set(out, table, [numbered[str(n)] for n in range(1, len(numbered) + 1)])
        for rule in self.rules:
            rule(out)
        return out

    def _keys_of(self, name: str, data: dict) -> list[str]:
        """The concrete keys of schema name ``name`` in checked ``data``."""
        table, wild, tail = name.partition(f".{WILD}.")
        if not wild:
            return [name]
        container = _get(data, table)
        labels = range(1, len(container) + 1) if isinstance(container, list) else container
        return [f"{table}.{label}.{tail}" for label in labels]

    def _children(self, table: str) -> list[str]:
        names = [n for n in [*self.fields, *sorted(self.tables)] if n.startswith(table + ".")]
        return [n for n in names if "." not in n[len(table) + 1:]]

    def unknown(self, key: str) -> ConfigError:
        """The error for an unknown ``key``, suggesting the closest known one."""
        pattern, count = self._pattern(key)
        parts = key.split(".")
        instance = dict(zip(pattern.split("."), parts)).get(WILD) if pattern else None
        wanted = ".".join(filter(None, [pattern, *parts[count:]]))
        if wanted in self.tables:  # a table given a value
            children = [k.replace(WILD, instance) if instance else k for k in self._children(wanted)]
            return ConfigError(f"{key!r} is a table, not a key: set one of its keys ({', '.join(children)})")
        close = difflib.get_close_matches(wanted, [*self.fields, *self.tables], n=1)
        if close:
            suggestion = close[0].replace(WILD, instance) if instance else close[0]
            hint = f"did you mean '{suggestion}'?"
        else:
            parent = wanted.rpartition(".")[0]
            known = self._children(parent) if parent in self.tables else sorted(
                n for n in [*self.fields, *self.tables] if "." not in n)
            hint = "known keys: " + ", ".join(k.replace(WILD, instance) if instance else k for k in known)
        return ConfigError(f"unknown key {key!r}; {hint}")


def _get(data: dict, dotted: str) -> Any:
    for part in dotted.split("."):
        data = data[int(part) - 1] if isinstance(data, list) else data[part]
    return data


def _set(data: dict, dotted: str, value: Any) -> None:
    *tables, last = dotted.split(".")
    for part in tables:
        data = data[int(part) - 1] if isinstance(data, list) else data.setdefault(part, {})
    if isinstance(data, list):
        data[int(last) - 1] = value
    else:
        data[last] = value


def read_toml(path) -> dict:
    """Parse a TOML file; ConfigError naming the file (and the TOML error's line) if it
    cannot be read or is ill-formed."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as err:
        raise ConfigError(f"cannot read config file '{path}': {err.strerror or err}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"config file '{path}' is not UTF-8 text") from None
    try:
        return tomllib.loads(text)
    except ValueError as err:  # tomllib.TOMLDecodeError
        raise ConfigError(f"config file '{path}' is not valid TOML: {err}") from None


def parse_override(text: str) -> tuple[str, Any]:
    """Split ``"body.G=2e4"`` into key and TOML-literal value.  A value that is not a TOML
    literal (``mesh.file=disk.vol``) is taken as a plain string."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"--set {text!r}: expected KEY=VALUE, e.g. --set body.G=2e4")
    try:
        parsed = tomllib.loads(f"x = {raw}")
    except ValueError:
        return key, raw.strip()
    return key, parsed["x"] if list(parsed) == ["x"] else raw.strip()


def load_raw(schema: Schema, path=None, overrides=()) -> dict:
    """File (optional) + ``--set`` overrides (which win, in order) checked against ``schema``,
    defaults filled, parse-fields still raw: plain data, fit to record in summary.json.
    An override is a ``"KEY=VALUE"`` text or an already parsed ``(key, value)`` pair."""
    flat = schema.flatten(read_toml(path)) if path is not None else {}
    for key, value in flat.items():
        field = schema.field(key)
        if field is not None and field.path and isinstance(value, str) and value:
            flat[key] = str(Path(path).parent / value)
    for item in overrides:
        key, value = parse_override(item) if isinstance(item, str) else item
        if schema.field(key) is None:
            raise schema.unknown(key)
        flat[key] = value
    return schema.check_flat(flat)


def load_config(schema: Schema, path=None, overrides=()) -> dict:
    """The configuration a scenario runs with: :func:`load_raw` with the parse-fields parsed."""
    return schema.parse(load_raw(schema, path, overrides))
