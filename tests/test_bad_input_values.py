"""Bad values of physical inputs: each is refused while the configuration is read, with one line
``gelsurf: error:`` naming the key and the range it must lie in (every physical input states its
range in ``--help-config``); the step control refuses a first step above the largest; a run whose
result is not finite ends failed with a reason naming the quantity and the time, never complete,
and draws no figure from it; messages say the TOML words (true, false, not given)."""

import dataclasses
import json
import math
import re
import shutil
from pathlib import Path

import pytest

from gelsurf.cli import main
from gelsurf.config import Field, Schema, load_config
from gelsurf.errors import ConfigError, ConvergenceError, GelsurfError
from gelsurf.output import ResultDir
from gelsurf.scenarios import SCENARIOS, drug_release, model, plots
from gelsurf.stepping import StepControl

CAPSULE = Path(__file__).resolve().parents[1] / "examples" / "drug-capsule"
KEYS_OF_GEOMETRY = ("geometry.", "beam.", "mesh.", "supply.radius", "probe.")  # their bounds: tests/test_geometry*


def error_line(capsys, argv):
    """The one ``gelsurf: error:`` line of ``gelsurf ARGV``, which must exit 2 with no traceback and
    report nothing complete (each test asserts what the line names)."""
    code = main(argv)
    captured = capsys.readouterr()
    errors = [line for line in captured.err.splitlines() if line.startswith("gelsurf: error:")]
    assert code == 2, captured.err
    assert len(errors) == 1 and "Traceback" not in captured.err, captured.err
    assert "complete" not in captured.out, captured.out
    return errors[0]


def capsule(tmp_path, edit=lambda text: text, name="capsule.toml"):
    """The drug-capsule example in ``tmp_path``, its TOML text passed through ``edit``."""
    shutil.copy(CAPSULE / "capsule.msh", tmp_path / "capsule.msh")
    path = tmp_path / name
    path.write_text(edit((CAPSULE / "capsule.toml").read_text()))
    return path


def replace(old, new):
    """A TOML edit: the one line that starts with ``old`` replaced by ``new``."""
    def edit(text):
        lines = text.splitlines()
        hits = [i for i, line in enumerate(lines) if line.startswith(old)]
        assert len(hits) == 1, (old, hits)
        lines[hits[0]] = new
        return "\n".join(lines) + "\n"
    return edit


def run_model(tmp_path, edit):
    return ["run", "model", "--config", str(capsule(tmp_path, edit)), "--out", str(tmp_path / "out")]


# --- 1. every physical input has a stated range, checked as the configuration is read ---------------


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_physical_input_states_its_range(name):
    """--help-config gives a range for every number key (and history, chi law, vector) but the
    geometry's."""
    schema = SCENARIOS[name].schema
    for key, field in schema.fields.items():
        if field.kind in (str, bool) or key.startswith(KEYS_OF_GEOMETRY) or field.kind in (
                "resistance", "force", "outputs", "chi_list", "point"):  # checked by their parse (>= 0 or inf, ...)
            continue
        assert field.range_text(), key


def test_help_config_shows_the_temperature_range(capsys):
    assert main(["run", "model", "--help-config"]) == 0
    text = capsys.readouterr().out
    row = next(line for line in text.splitlines() if line.startswith("temperature.T "))
    assert re.search(r"K +in \[1, 10000\] +temperature", row), row
    assert "checked across keys: time.dt_initial <= time.dt_max" in text


@pytest.mark.parametrize("edit, pattern", [
    (replace("T = {", "T = 0"), r"temperature\.T = 0 is out of range: must be in \[1, 10000\] K"),
    (replace("T = {", "T = -1"), r"temperature\.T = -1 is out of range: must be in \[1, 10000\] K"),
    (replace("T = {", 'T = { kind = "linear", t = [0, 3600], value = [298, -1] }'),
     r"temperature\.T\.value\[1\] = -1\.0 is out of range: must be in \[1, 10000\] K"),
    (replace("T = {", 'T = { kind = "exponential", start = 298, end = 0, tau = 100 }'),
     r"temperature\.T\.end = 0\.0 is out of range"),
    (replace("T = {", "T = 1e308"), r"temperature\.T = 1e\+308 is out of range: must be in \[1, 10000\] K"),
    (replace("G = 1e4", "G = 1e308"), r"materials\.gel\.G = 1e\+308 is out of range: must be in \[1, 1e12\] Pa"),
    (replace("G = 1e4", "G = 0"), r"materials\.gel\.G = 0\.0 is out of range: must be in \[1, 1e12\] Pa"),
    (replace("Gs = 1e4", "Gs = 1e308"), r"membrane\.1\.Gs = 1e\+308 is out of range: must be in \[1, 1e12\] Pa"),
    (replace("chi = 0.2", "chi = 1e308"), r"materials\.gel\.chi = 1e\+308 is out of range: must be in \[-10, 10\]"),
    (replace("chi_s = {", 'chi_s = { law = "tanh", chi_L = 1e308, chi_H = 0.6, T_t = 301.0, delta_T = 0.5 }'),
     r"membrane\.1\.chi_s\.chi_L = 1e\+308 is out of range: must be in \[-10, 10\]"),
    (replace("chi_s = {", 'chi_s = { law = "tanh", chi_L = 0.2, chi_H = 0.6, T_t = 0.0, delta_T = 0.5 }'),
     r"membrane\.1\.chi_s\.T_t = 0\.0 is out of range: must be in \[1, 10000\] K"),
    (replace("lambda_o = 1.5", "lambda_o = 1e308"), r"materials\.gel\.lambda_o = 1e\+308 is out of range: "
                                                    r"must be in \(1, 100\]"),
    (replace("lambda_so = 1.5", "lambda_so = 1.0"), r"membrane\.1\.lambda_so = 1\.0 is out of range"),
    (replace("omega = 6e-5", "omega = 1e308"), r"materials\.gel\.omega = 1e\+308 is out of range: "
                                                r"must be in \[1e-6, 0\.01\] m\^3/mol"),
    (replace("D = 1e-9", "D = 1e308"), r"materials\.gel\.D = 1e\+308 is out of range: must be in \(0, 0\.001\] m\^2/s"),
    (replace("h = 1e-6", "h = 1e308"), r"membrane\.1\.h = 1e\+308 is out of range: must be in \[1e-9, 1\] m"),
    (replace("Ds = 1e-9", "Ds = -1e-9"), r"membrane\.1\.Ds = -1e-09 is out of range"),
    (replace("D = 2e-12", "D = 1e308"), r"solute\.drug\.D = 1e\+308 is out of range"),
    (replace("k = 2e-6", "k = 1e308"), r"solute\.drug\.k = 1e\+308 is out of range: must be in \[0, 10000\] m/s"),
    (replace("n = 10", "n = 1e308"), r"solute\.drug\.n = 1e\+308 is out of range: must be in \[-100, 100\]"),
    (replace("n = 10", "n = 10\ninitial = 1e308"), r"solute\.drug\.initial = 1e\+308 is out of range"),
    (replace("n = 10", "n = 10\nc_ext = -1"), r"solute\.drug\.c_ext = -1\.0 is out of range: must be in \[0, 1e12\]"),
    (replace("t_end = ", "t_end = 1e308"), r"time\.t_end = 1e\+308 is out of range: must be in \(0, 1e15\] s"),
    (replace("t_end = ", "t_end = 0"), r"time\.t_end = 0\.0 is out of range"),
    (replace("dt_max = ", "dt_max = 1e308"), r"time\.dt_max = 1e\+308 is out of range"),
    (replace("dt_initial = ", "dt_initial = 0"), r"time\.dt_initial = 0\.0 is out of range"),
    (replace("solute_step = ", "solute_step = 1e308"), r"time\.solute_step = 1e\+308 is out of range"),
    (replace("dt_max = ", "dt_max = 1.0"), r"time\.dt_initial = 10\.0 is larger than time\.dt_max = 1\.0: "
                                           r"the first step cannot exceed the largest"),
    (replace('type = "bath"', 'type = "bath"\nmu_e = 1e308'), r"bc\.3\.mu_e = 1e\+308 is out of range: "
                                                                r"must be in \[-1e7, 1e7\] J/mol"),
    (replace("[time]", '[[bc]]\ntype = "flux"\non = "end"\nq = { kind = "steps", t = [0, 1], value = [0, 1e308] }\n'
                       "[time]"), r"bc\.4\.q\.value\[1\] = 1e\+308 is out of range"),
    (replace("[time]", "[time]\ntolerance = 2.0"), r"time\.tolerance = 2\.0 is out of range: must be in \(0, 1\]"),
])
def test_model_file_value_out_of_range(capsys, tmp_path, edit, pattern):
    line = error_line(capsys, run_model(tmp_path, edit))
    assert re.search(pattern, line), line
    assert not (tmp_path / "out").exists()  # refused while the configuration was read


@pytest.mark.parametrize("scenario, setting, pattern", [
    ("drug-release", "drug.n=1e308", r"drug\.n = 1e\+308 is out of range: must be in \[-100, 100\]"),
    ("drug-release", "membrane.Gs=1e308", r"membrane\.Gs = 1e\+308 is out of range: must be in \[1, 1e12\] Pa"),
    ("drug-release", "body.G=1e308", r"body\.G = 1e\+308 is out of range: must be in \[1, 1e12\] Pa"),
    ("drug-release", "membrane.chi_s={law='tanh', chi_L=1e308, chi_H=0.6, T_t=301.0, delta_T=0.5}",
     r"membrane\.chi_s\.chi_L = 1e\+308 is out of range: must be in \[-10, 10\]"),
    ("drug-release", "onoff.T_on=0", r"onoff\.T_on = 0\.0 is out of range: must be in \[1, 10000\] K"),
    ("drug-release", "onoff.T_off=1e308", r"onoff\.T_off = 1e\+308 is out of range"),
    ("drug-release", "onoff.history={kind='steps', t=[0, 43200], value=[298, 0]}",
     r"onoff\.history\.value\[1\] = 0\.0 is out of range: must be in \[1, 10000\] K"),
    ("drug-release", "time.dt_max=1", r"time\.dt_initial = 10\.0 is larger than time\.dt_max = 1\.0: "
                                      r"the first step cannot exceed the largest"),
    ("drug-release", "time.dt_initial=7200", r"time\.dt_initial = 7200\.0 is larger than time\.dt_max = 3600\.0"),
    ("drug-release", "time.t_end=1e308", r"time\.t_end = 1e\+308 is out of range: must be in \(0, 1e15\] s"),
    ("drug-release", "drug.k=1e308", r"drug\.k = 1e\+308 is out of range"),
    ("drug-release", "drug.D=1e308", r"drug\.D = 1e\+308 is out of range"),
    ("free-swelling", "temperature.T=0", r"temperature\.T = 0\.0 is out of range: must be in \[1, 10000\] K"),
    ("free-swelling", "bath.mu_e=-1e308", r"bath\.mu_e = -1e\+308 is out of range: must be in \[-1e7, 1e7\] J/mol"),
    ("free-swelling", "body.omega=1e10", r"body\.omega = 10000000000\.0 is out of range"),
    ("free-swelling", "membrane.h=1e308", r"membrane\.h = 1e\+308 is out of range"),
    ("spreading", "temperature.T=-1", r"temperature\.T = -1\.0 is out of range: must be in \[1, 10000\] K"),
    ("spreading", "membrane.surface_tension=1e308", r"membrane\.surface_tension = 1e\+308 is out of range"),
    ("spreading", "supply.duration=1e308", r"supply\.duration = 1e\+308 is out of range"),
    ("crawler", "coating.T_0=0", r"coating\.T_0 = 0\.0 is out of range: must be in \[1, 10000\] K"),
    ("crawler", "cycle.T_max=1e308", r"cycle\.T_max = 1e\+308 is out of range: must be in \[1, 10000\] K"),
    ("crawler", "cycle.period=1e308", r"cycle\.period = 1e\+308 is out of range"),
    ("crawler", "cycle.count=1000000000", r"cycle\.count = 1000000000 is out of range: must be in \[1, 1000\]"),
    ("crawler", "coating.slope=1e308", r"coating\.slope = 1e\+308 is out of range"),
    ("bilayer-comparison", "coating.Gs=1e308", r"coating\.Gs = 1e\+308 is out of range"),
    ("bilayer-comparison", "body.chi=-1e308", r"body\.chi = -1e\+308 is out of range: must be in \[-10, 10\]"),
])
def test_scenario_value_out_of_range(capsys, tmp_path, scenario, setting, pattern):
    line = error_line(capsys, ["run", scenario, "--mesh", "coarse", "--set", setting, "--out", str(tmp_path / "out")])
    assert re.search(pattern, line), line
    assert not (tmp_path / "out").exists()


def test_bounds_of_a_parse_field_hold_for_every_number():
    field = Field("x.T", "history", default=298.0, unit="K", low=1, high=1000, parse=lambda v, key: v)
    schema = Schema([field])
    with pytest.raises(ConfigError, match=r"x\.T = 0 is out of range: must be in \[1, 1000\] K"):
        load_config(schema, None, ["x.T=0"])
    with pytest.raises(ConfigError, match=r"x\.T\[1\] = 1100 is out of range"):
        load_config(schema, None, ["x.T=[2, 1100]"])
    with pytest.raises(ValueError, match="bad default"):
        Field("x.T", "history", default=0.0, low=1, parse=lambda v, key: v)


def test_step_control_refuses_steps_that_are_no_steps():
    with pytest.raises(ConfigError, match=r"step control: dt_initial = 0 must be a finite number > 0"):
        StepControl(dt_initial=0)
    with pytest.raises(ConfigError, match=r"step control: dt_initial = nan must be a finite number > 0"):
        StepControl(dt_initial=math.nan)
    with pytest.raises(ConfigError, match=r"step control: dt_max = -1\.0 must be a number > 0"):
        StepControl(dt_initial=1.0, dt_max=-1.0)
    with pytest.raises(ConfigError, match=r"step control: growth = 0\.5 must be a finite number >= 1"):
        StepControl(dt_initial=1.0, growth=0.5)
    with pytest.raises(ConfigError, match=r"step control: cut = 1\.0 must be in \(0, 1\)"):
        StepControl(dt_initial=1.0, cut=1.0)
    StepControl(dt_initial=1.0, dt_max=math.inf, max_cuts=0, growth=1.0)  # all allowed


def test_a_temperature_that_is_not_positive_is_one_error_of_the_library(cube):
    """T = 0 once divided the potential by RT = 0; T = -1 asked for mu_initial."""
    from gelsurf.body import BodyMaterial
    from gelsurf.history import Constant
    from gelsurf.laws import reference_bath

    gel = BodyMaterial(G=1e4, lambda_o=1.5, D=1e-9)
    for T in (0.0, -1.0):
        with pytest.raises(ConfigError, match=r"the temperature T = -?[01] K must be a finite number > 0"):
            reference_bath({"gel": gel}, T)
        with pytest.raises(ConfigError, match=r"the temperature T = -?[01] K at t = 0 must be a finite number > 0"):
            cube(Constant(0.0), temperature=Constant(T))


# --- 3. a result that is not finite: failed, with the quantity and the time, never complete ----------


def unbounded(monkeypatch, schema, key):
    """The schema's ``key`` without its range (the run that the range now refuses)."""
    monkeypatch.setitem(schema.fields, key, dataclasses.replace(schema.fields[key], low=None, high=None))


def assert_failed(folder, pattern):
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["status"] == "failed" and re.search(pattern, summary["reason"]), summary.get("reason")
    return summary


def test_model_file_solute_that_overflows_fails_naming_it_and_the_time(capsys, tmp_path, monkeypatch):
    """n = 1e308 once ended complete with released_percent null and NaN rows."""
    unbounded(monkeypatch, model.SCHEMA, "solute.*.n")
    pattern = (r"solute\.drug: its permeability k \(J_s delta\)\^n at the membranes is not finite in the step "
               r"to t = 43210 s \(release law eq:drugflux with k = 2e-06 m/s, n = 1e\+308")
    line = error_line(capsys, run_model(tmp_path, replace("n = 10", "n = 1e308")))
    assert re.search(pattern, line), line
    assert_failed(tmp_path / "out", pattern)
    assert not (tmp_path / "out" / "timeseries.csv").exists() and not (tmp_path / "out" / "model.png").exists()


def test_drug_release_that_overflows_fails_without_a_figure(capsys, tmp_path, monkeypatch):
    """drug.n = 1e308 once raised matplotlib's 'z array must not contain non-finite values' (exit 1)."""
    unbounded(monkeypatch, drug_release.SCHEMA, "drug.n")
    out = tmp_path / "out"
    pattern = r"drug: its permeability k \(J_s delta\)\^n at the membranes is not finite in the step to t = \d+ s"
    line = error_line(capsys, ["run", "drug-release", "--mesh", "coarse", "--set", "drug.n=1e308", "--out", str(out)])
    assert re.search(pattern, line), line
    assert_failed(out, pattern)
    assert not (out / "drug_release.png").exists()


class NotFinite:
    """A scenario whose result is not finite."""

    name, resumable, schema = "not-finite", False, Schema([Field("x", default=1.0, low=0)])

    def run(self, cfg, out, options):
        out.progress(12.5)
        return {"released_percent": {"6": 1.0, "12": math.nan}, "steps": 3}


def test_a_summary_that_is_not_finite_is_a_failed_run(capsys, tmp_path, monkeypatch):
    monkeypatch.setitem(SCENARIOS, "not-finite", NotFinite())
    out = tmp_path / "out"
    pattern = (r"the run's result released_percent\.12 = nan is not a finite number \(the last converged state "
               r"was at t = 12\.5 s\): no valid result, the run failed")
    line = error_line(capsys, ["run", "not-finite", "--out", str(out)])
    assert re.search(pattern, line), line
    summary = assert_failed(out, pattern)
    assert "released_percent" not in summary


def test_an_infinity_that_the_configuration_gives_may_be_echoed(tmp_path):
    """(a blocked friction, backward = inf, is in the crawler's summary)"""
    with ResultDir(tmp_path / "a", info={"parameters": {"friction": {"backward": math.inf}}}) as out:
        out.complete({"friction": {"backward_N_per_m": math.inf}})
    assert json.loads((tmp_path / "a" / "summary.json").read_text())["status"] == "complete"
    with pytest.raises(GelsurfError, match=r"friction\.backward_N_per_m = -inf is not a finite number"):
        with ResultDir(tmp_path / "b", info={"parameters": {"friction": {"backward": math.inf}}}) as out:
            out.complete({"friction": {"backward_N_per_m": -math.inf}})
    assert_failed(tmp_path / "b", r"backward_N_per_m = -inf")


def test_no_figure_from_data_that_is_not_finite(tmp_path):
    series = {"t_s": [1.0, 2.0, 3.0], "volume_ratio": [1.0, 1.1, math.inf], "solvent_mol": [1.0, 1.0, 1.0]}
    with pytest.raises(GelsurfError, match=r"volume_ratio is not finite from t_s = 3 s on \(inf\)"):
        with ResultDir(tmp_path / "r") as out:
            plots.model(series, out, "model.png")
    assert not (tmp_path / "r" / "model.png").exists()


def test_a_solute_field_that_is_not_finite_names_the_solute(coated_cube):
    """The field is checked after every step (here made non-finite by hand)."""
    from gelsurf.history import Constant
    from gelsurf.solute import Solute

    field = coated_cube(Constant(0.0), solutes=[Solute(D=1e-9, k=1e-6, name="solute.dye")]).solutes[0]
    field.c.vec.FV().NumPy()[0] = math.nan
    with pytest.raises(ConvergenceError, match=r"solute\.dye: its concentration is not finite in the step to "
                                               r"t = 1 s \(release law eq:drugflux with k = 1e-06 m/s, n = 10"):
        field.advance(1.0)


# --- 4. messages: the parameter named, TOML's words -----------------------------------------------------


@pytest.mark.parametrize("setting, pattern", [
    ("membrane.Gs=1e12", r"membrane\.lambda_so = 1\.5 is not in equilibrium .*membrane\.Gs = 1e\+12 Pa.*"
                         r"dry to machine precision: the network is too stiff"),
    ("body.G=1e12", r"membrane\.lambda_so = 1\.5 .*mu_e = 3\.99999e\+07 J/mol.*swell without bound"),
])
def test_values_at_the_bounds_name_the_parameter(capsys, tmp_path, setting, pattern):
    """What once read 'mu_e = -92.62 J/mol is too negative ... the gel is dry' or 'the largest
    potential is nan' (values now out of range) names, at the range's end, the key and the cause."""
    line = error_line(capsys, ["run", "drug-release", "--mesh", "coarse", "--set", setting, "--out",
                              str(tmp_path / "out")])
    assert re.search(pattern, line), line
    assert "nan" not in line and "too negative" not in line


@pytest.mark.parametrize("edit, pattern", [
    (replace("T = {", "T = true"), r"temperature\.T = true must be a finite number"),
    (replace("chi_s = {", "chi_s = { chi_L = 0.2 }"), r"membrane\.1\.chi_s\.law = not given: expected one of linear, "
                                                      r"tanh"),
    (replace("T = {", 'T = { t = [0], value = [298] }'), r"temperature\.T\.kind = not given: expected one of"),
    (replace("T = {", 'T = { kind = "linear", t = true, value = [298] }'), r"temperature\.T\.t = true must be a list"),
])
def test_messages_say_toml_words(capsys, tmp_path, edit, pattern):
    line = error_line(capsys, run_model(tmp_path, edit))
    assert re.search(pattern, line), line
    assert not re.search(r"\b(True|False|None)\b", line), line


def test_a_supply_disc_larger_than_the_layer_is_refused_before_any_run(capsys, tmp_path):
    """Checked with the configuration, so the default sweep over Ds/D runs nothing and leaves no folder."""
    out = tmp_path / "out"
    argv = ["run", "spreading", "--mesh", "coarse", "--set", "supply.radius=1e-4", "--out", str(out)]
    line = error_line(capsys, argv)
    assert re.search(r"supply\.radius = 0\.0001 must be smaller than half the layer, L/2 = 5e-05", line), line
    assert not out.exists()


@pytest.mark.parametrize("setting, pattern", [
    ("time.solute_step=1e-6", r"time\.solute_step = 1e-06 is below 0\.0001 x time\.t_end = 12\.96: more than 10 000"),
    ("time.dt_initial=1e-300", r"time\.dt_initial = 1e-300 is below 1e-09 x time\.t_end"),
])
def test_steps_that_could_not_reach_the_end_are_refused(capsys, tmp_path, setting, pattern):
    argv = ["run", "drug-release", "--mesh", "coarse", "--set", setting, "--out", str(tmp_path / "x")]
    line = error_line(capsys, argv)
    assert re.search(pattern, line), line


def test_a_table_given_a_value_names_its_keys(capsys, tmp_path):
    line = error_line(capsys, ["run", "free-swelling", "--set", "membrane=1", "--out", str(tmp_path / "x")])
    assert re.search(r"'membrane' is a table, not a key: set one of its keys \(membrane\.coated, ", line), line


def test_nan_in_a_vector_is_refused_naming_its_component(capsys, tmp_path):
    line = error_line(capsys, ["run", "model", "--config", str(capsule(tmp_path, lambda text: text + (
        '\n[[bc]]\ntype = "traction"\non = "side"\ntraction = [nan, 0.0, 0.0]\n'))), "--out", str(tmp_path / "x")])
    assert re.search(r"bc\.4\.traction\[0\] = nan is not a number", line), line


@pytest.mark.parametrize("old, new, pattern", [
    ('on = "zsym"', 'on = "zsym|"', r"bc\.2\.on = 'zsym\|' holds an empty name"),
    ('on = "axis"', 'on = "|"', r"bc\.1\.on = '\|' holds an empty name"),
    ('on = "zsym"', 'on = "zsym|zsym"', r"bc\.2\.on = 'zsym\|zsym' names 'zsym' twice"),
])
def test_an_empty_or_repeated_boundary_name_is_refused_naming_the_key(capsys, tmp_path, old, new, pattern):
    line = error_line(capsys, run_model(tmp_path, replace(old, new)))
    assert re.search(pattern, line), line


def test_a_chi_law_that_is_a_table_is_refused_naming_it(capsys, tmp_path):
    line = error_line(capsys, run_model(tmp_path, replace("chi_s = {", 'chi_s = { law = { a = 1 } }')))
    assert re.search(r"membrane\.1\.chi_s\.law = \{a = 1\}: expected one of linear, tanh", line), line


def test_a_model_that_can_move_names_its_conditions(capsys, tmp_path):
    def edit(text):  # the capsule without its two symmetries: it can slide along its axis
        for table in ('[[bc]]\ntype = "symmetry"\non = "axis"\naxis = "r"\n\n',
                      '[[bc]]\ntype = "symmetry"\non = "zsym"\naxis = "y"\n\n'):
            assert table in text
            text = text.replace(table, "")
        return text
    line = error_line(capsys, run_model(tmp_path, edit))
    pattern = (r"can move as a rigid body \(translation along the axis \(z\)\): "
               r"its conditions \(bc\.1 bath on 'side\|end'\) do not hold it; add \[\[bc\]\] symmetry or clamp")
    assert re.search(pattern, line), line


def test_a_bath_beyond_free_swelling_is_named_when_the_first_step_fails(capsys, tmp_path):
    """The capsule's bath set to 298 J/mol, above the largest potential at which its gel swells freely
    to an equilibrium (`eq:chemeq2`, 0.084 J/mol): the gel would swell without bound, the first step
    finds no admissible state, and the message names the bath and that bound."""
    def wetter(text):
        bath = 'type = "bath"                # the bath it was prepared in (mu_e omitted: the reference bath)\n'
        assert bath in text
        return text.replace(bath, bath + "mu_e = 298.0\n")
    line = error_line(capsys, run_model(tmp_path, wetter))
    pattern = (r"time step from t = 0 s could not be made to converge .*; bc\.3\.mu_e\(0\) = 298 J/mol, "
               r"materials\.gel: free swelling: no equilibrium for mu_e = 298\.0 J/mol \(.*\): the largest "
               r"free-swelling potential is 0\.08\d+ J/mol, so the gel would swell without bound$")
    assert re.search(pattern, line), line
