"""A small deterministic sample of benchmarks/fuzz.py: mutated model files, mesh files and
``--set`` values on the scenarios, each run as ``python -m gelsurf run ...`` and classified as
the full campaign classifies it (docs/reliability.md, "Bad input").  None may end in a
traceback, a hang, a garbage result or another exit than 0, or 2 with one error line."""

import importlib.util
import math
import sys
from pathlib import Path

import pytest

PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "fuzz.py"
_found = importlib.util.spec_from_file_location("gelsurf_fuzz", PATH)
fuzz = sys.modules[_found.name] = importlib.util.module_from_spec(_found)
_found.loader.exec_module(fuzz)

SEED, COUNT = 35, 18  # inputs refused while they are read: about a second each


def test_the_cases_depend_on_seed_and_number_alone():
    first = fuzz.case(SEED, 7, reading_only=True)
    again = fuzz.cases(SEED, 8, reading_only=True)[7]
    assert (first.description, first.args, first.files) == (again.description, again.args, again.files)
    assert fuzz.case(SEED + 1, 7).description != first.description or fuzz.case(SEED + 1, 7).files != first.files
    assert {c.kind for c in fuzz.cases(SEED, 6)} == set(fuzz.KINDS)


def test_toml_text_round_trips():
    import tomllib

    data = fuzz.example("drug-capsule")
    data["materials"]["gel"]["G"] = math.inf
    again = tomllib.loads(fuzz.toml_dumps(data))
    assert again["materials"]["gel"]["G"] == math.inf
    assert again["bc"] == data["bc"] and again["temperature"] == data["temperature"]


def test_the_classes(tmp_path):
    case = fuzz.Case(0, "set", "free-swelling", "body.G=-1", [], names=["body.G"])
    assert fuzz.classify(case, 2, "gelsurf: error: body.G = -1.0 is out of range\n", tmp_path) == ("error", "")
    assert fuzz.classify(case, 2, "gelsurf: error: something\n", tmp_path)[0] == "error-unnamed"
    assert fuzz.classify(case, 2, "warning\ngelsurf: error: body.G\n", tmp_path)[0] == "error-noisy"
    assert fuzz.classify(case, 1, "Traceback (most recent call last):\n  x\nValueError: y\n", tmp_path) == \
        ("traceback", "ValueError: y")
    assert fuzz.classify(case, 2, "gelsurf: error: a\ngelsurf: error: body.G\n", tmp_path)[0] == "other-exit"
    assert fuzz.classify(case, 0, "", tmp_path) == ("garbage", "no summary.json")
    (tmp_path / "summary.json").write_text('{"status": "complete", "volume_m3": null, "parameters": {"x": null}}')
    assert fuzz.classify(case, 0, "", tmp_path) == ("garbage", "summary.json: null (non-finite) at volume_m3")
    (tmp_path / "summary.json").write_text('{"status": "complete", "volume_m3": 1.0}')
    (tmp_path / "timeseries.csv").write_text("t_s,volume_m3\n1.0,nan\n")
    assert fuzz.classify(case, 0, "", tmp_path) == ("garbage", "timeseries.csv: nan in row 2")
    (tmp_path / "timeseries.csv").write_text("t_s,volume_m3\n1.0,2.0\n")
    assert fuzz.classify(case, 0, "", tmp_path) == ("complete", "")
    assert fuzz.classify(case, 2, "gelsurf: error: body.G\n", tmp_path) == \
        ("garbage", "exit 2, but summary.json says complete")


@pytest.mark.parametrize("index", range(COUNT))
def test_fuzzed_input_is_refused_in_one_line_or_runs(index):
    case = fuzz.case(SEED, index, reading_only=True)
    result = fuzz.run_case(case, timeout=60)
    assert result["class"] not in ("traceback", "hang", "garbage", "other-exit"), \
        (case.description, result["class"], result["reason"], result["stderr"][-2000:])
    assert result["exit"] in (0, 2)
