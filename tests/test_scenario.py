"""Scenario files: typed loading, unit conversion, and one-line errors with file:line: key."""
import re
import subprocess
import sys

import pytest

from subopt.errors import ScenarioError
from subopt.scenario import load_scenario

from .conftest import SCENARIOS

BASE = (SCENARIOS / "blow_test.yaml").read_text()


def write(tmp_path, text, name="s.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def rise_yaml() -> str:
    """The default scenario's text, its vessel path made absolute (to write it elsewhere)."""
    return (SCENARIOS / "emergency_rise.yaml").read_text().replace(
        "vessel: vessels/generic_70m.yaml", f"vessel: {SCENARIOS / 'vessels' / 'generic_70m.yaml'}")


def error_of(path) -> ScenarioError:
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    return info.value


def test_blow_test_loads_in_si_units():
    sc = load_scenario(SCENARIOS / "blow_test.yaml")
    t = sc.tanks[0]
    assert sc.name == "blow_test" and t.name == "MBT2"
    assert t.bottle_pressure == 250e5 and t.blow_throat_area == 1.5e-3
    assert sc.environment.atmospheric_pressure == pytest.approx(101325.0)
    assert sc.motion.depth(0.0) == 100.0 and sc.valves["MBT2"].blow(5.0) == 0.5
    assert t.port_position == (22.0, -2.0, 2.5) and t.vent_outlet_position == (22.0, -2.0, -2.5)


def test_the_example_error_of_the_issue(tmp_path):
    text = BASE.replace("pressure_bar: 250.0", "pressure_bar: high")
    line = next(i for i, l in enumerate(text.splitlines(), 1) if "pressure_bar: high" in l)
    e = error_of(write(tmp_path, text, "blow_test.yaml"))
    assert str(e).endswith(f"blow_test.yaml:{line}: tanks[0].bottle.pressure_bar: "
                           "expected a positive number, got 'high'")


@pytest.mark.parametrize("old,new,key,message", [
    ("volume_m3: 55.0", "volum_m3: 55.0", "tanks[0].volum_m3", "did you mean 'volume_m3'"),
    ("height_m: 5.0", "height_m: -5.0", "tanks[0].height_m", "expected a positive number"),
    ("area_m2: 0.8 ", "area_m2: .nan ", "tanks[0].flood_port.area_m2", "expected a finite"),
    ("centroid_m: [22.0, -2.0, 0.0]", "centroid_m: [22.0, -2.0]", "tanks[0].centroid_m",
     "expected a list of 3 numbers"),
    ("initial_air_volume_m3: 0.55", "initial_air_volume_m3: 60.0", "tanks[0].initial_air_volume_m3",
     "less than the tank volume"),
    ("pressure_bar: 250.0", "pressure_bar: 5.0", "tanks[0].bottle.pressure_bar", "it cannot blow"),
    ("MBT2: {blow: 0.5", "MBT3: {blow: 0.5", "valves.MBT3", "no tank named 'MBT3'"),
    ("MBT2: {blow: 0.5", "MBT2: {blow: 1.5", "valves.MBT2.blow", "in [0.0, 1.0]"),
    ("discharges_to: sea", "discharges_to: see", "tanks[0].vent.discharges_to", "did you mean 'sea'"),
    ("type: captive", "type: floating", "motion.type", "expected one of 'captive'"),
    ("duration_s: 30.0", "duration_s: 0", "simulation.duration_s", "positive number"),
    ("depth_m: 100.0", "depth_m: {t_s: [0, 10], value: [100]}", "motion.depth_m.value",
     "expected 2 values"),
    ("depth_m: 100.0", "depth_m: {t_s: [10, 0], value: [100, 50]}", "motion.depth_m.t_s",
     "strictly increasing"),
    ("  - name: MBT2\n", "  - name: MBT2\n    name: again\n", "tanks[0].name", "duplicate key"),
])
def test_errors_name_the_line_and_the_key(tmp_path, old, new, key, message):
    assert old in BASE, old
    text = BASE.replace(old, new, 1)
    e = error_of(write(tmp_path, text))
    assert e.key == key and message in e.message, str(e)
    assert e.line is not None and e.file.endswith("s.yaml")
    assert "\n" not in str(e)


def test_missing_required_key(tmp_path):
    text = re.sub(r"\n    blow_valve:\n.*\n", "\n", BASE)
    e = error_of(write(tmp_path, text))
    assert e.key == "tanks[0]" and "missing required key 'blow_valve'" in e.message


def test_duplicate_tank_names(tmp_path):
    tank = BASE[BASE.index("  - name: MBT2"):BASE.index("\nmotion:")]
    text = BASE.replace(tank, tank + "\n" + tank)
    e = error_of(write(tmp_path, text))
    assert e.key == "tanks[1].name" and "duplicate tank name 'MBT2'" in e.message


@pytest.mark.parametrize("content,message", [
    ("", "is empty"),
    ("- a\n- b\n", "expected a mapping of keys at the top, got a list"),
    ("name: [unclosed\n", "not valid YAML"),
    (b"\x00\x01\x02binary", "binary file"),
    (b"\xff\xfe name", "not UTF-8"),
])
def test_files_that_are_not_scenarios(tmp_path, content, message):
    p = tmp_path / "bad.yaml"
    p.write_bytes(content if isinstance(content, bytes) else content.encode())
    assert message in str(error_of(p))


def test_missing_file_and_directory(tmp_path):
    assert "no such file" in str(error_of(tmp_path / "nope.yaml"))
    assert "is a directory" in str(error_of(tmp_path))


@pytest.mark.parametrize("vessel, line, key", [
    ("vessel: nowhere.yaml", 3, "vessel"),
    ("vessel:\n  file: nowhere.yaml", 4, "vessel.file"),
])
def test_a_missing_vessel_file_names_the_scenario_and_its_key(tmp_path, vessel, line, key):
    p = tmp_path / "rise.yaml"
    p.write_text(f"name: rise\n# the hull\n{vessel}\n")
    err = str(error_of(p))
    assert err.startswith(f"{p}:{line}: {key}: no such vessel file ")
    assert str(tmp_path / "nowhere.yaml") in err


def test_numbers_written_without_a_dot_are_numbers(tmp_path):
    sc = load_scenario(write(tmp_path, BASE.replace("throat_area_m2: 1.5e-3", "throat_area_m2: 15e-4")))
    assert sc.tanks[0].blow_throat_area == pytest.approx(1.5e-3)


def test_time_tables(tmp_path):
    text = BASE.replace("MBT2: {blow: 0.5, vent: 0.0}",
                        "MBT2:\n    blow: {t_s: [0, 10, 20], value: [0.0, 1.0, 0.5], interpolation: hold}\n"
                        "    vent: {t_s: [0, 10], value: [0.0, 1.0]}")
    sc = load_scenario(write(tmp_path, text))
    b, v = sc.valves["MBT2"].blow, sc.valves["MBT2"].vent
    assert (b(5.0), b(10.0), b(10.0, "left"), b(25.0)) == (0.0, 1.0, 0.0, 0.5)
    assert v(5.0) == pytest.approx(0.5) and v(50.0) == 1.0


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "subopt", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


def test_cli_check_ok_and_bad_file_exit_code(tmp_path):
    ok = run_cli("check", SCENARIOS / "blow_test.yaml")
    assert ok.returncode == 0 and "ok" in ok.stdout
    bad = write(tmp_path, BASE.replace("pressure_bar: 250.0", "pressure_bar: high"))
    r = run_cli("check", bad)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("error: ")
    assert "Traceback" not in r.stderr
    r = run_cli("simulate", tmp_path / "missing.yaml")
    assert r.returncode == 2 and "no such file" in r.stderr and "Traceback" not in r.stderr
    r = run_cli("simulate")
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_solver_options_must_be_a_mapping_and_numbers_are_read(tmp_path):
    from subopt.errors import ScenarioError
    from subopt.scenario import load_scenario
    base = rise_yaml()
    p = tmp_path / "s.yaml"
    p.write_text(base + "  solver:\n    options: [1, 2]\n")
    with pytest.raises(ScenarioError, match="options: expected a mapping"):
        load_scenario(p)
    p.write_text(base + "  solver:\n    options: {acceptable_dual_inf_tol: 1.0e10, sb: 'yes'}\n")
    assert load_scenario(p).optimisation.solver_options == {"acceptable_dual_inf_tol": 1e10, "sb": "yes"}


@pytest.mark.parametrize("value, expected", [("true", "always"), ("false", "never"),
                                             ("fallback", "fallback"), ("always", "always")])
def test_staged_reads_a_choice_or_a_boolean(tmp_path, value, expected):
    base = rise_yaml()
    p = write(tmp_path, base + f"  staged: {value}\n")
    assert load_scenario(p).optimisation.staged == expected


def test_staged_refuses_other_values(tmp_path):
    base = rise_yaml()
    e = error_of(write(tmp_path, base + "  staged: sometimes\n"))
    assert "optimisation.staged" in str(e) and "'fallback'" in str(e) and "\n" not in str(e)


@pytest.mark.parametrize("value, expected", [("0", 0), ("5", 5), ("10", 10)])
def test_coarse_intervals_reads_off_or_a_grid(tmp_path, value, expected):
    p = write(tmp_path, rise_yaml() + f"  coarse_intervals: {value}\n")
    assert load_scenario(p).optimisation.coarse_intervals == expected


@pytest.mark.parametrize("value", ["1", "2.5", "-3", "many"])
def test_coarse_intervals_refuses_what_is_not_a_grid(tmp_path, value):
    e = error_of(write(tmp_path, rise_yaml() + f"  coarse_intervals: {value}\n"))
    assert "optimisation.coarse_intervals" in str(e) and "\n" not in str(e)


def _rise_with_valves(*lines: str, controls: str = "blow+vent") -> str:
    """The default scenario with its free valves replaced by ``lines`` (under
    ``optimisation.valves``), and its control set by ``controls``."""
    text = rise_yaml()
    block = text[text.index("    MBT2: {blow: [0, 1]"):text.index("  constraints:")]
    text = text.replace(block, "".join(f"    {line}\n" for line in lines))
    assert "  controls: blow+vent" in text
    return text.replace("  controls: blow+vent", f"  controls: {controls}", 1)


def _line_of(text: str, start: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if line.startswith(start))


def test_an_optimisation_with_no_free_valve_is_refused_at_its_line(tmp_path):
    text = _rise_with_valves("MBT2: {blow: fixed, vent: fixed}", "MBT3: {blow: fixed}")
    line = _line_of(text, "  valves:")
    e = error_of(write(tmp_path, text))
    assert str(e).startswith(f"{tmp_path / 's.yaml'}:{line}: optimisation.valves: ")
    assert "every valve listed is 'fixed'" in str(e)


def test_blow_controls_need_a_free_blow_valve(tmp_path):
    """``controls: blow`` holds the vents shut: with only vents free nothing is left to
    optimise; with a free blow valve too it loads."""
    text = _rise_with_valves("MBT2: {blow: fixed, vent: [0, 1]}", controls="blow")
    line = _line_of(text, "  controls: blow")
    e = error_of(write(tmp_path, text))
    assert str(e).startswith(f"{tmp_path / 's.yaml'}:{line}: optimisation.controls: ")
    assert "no blow valve is free" in str(e)
    ok = _rise_with_valves("MBT2: {blow: fixed, vent: [0, 1]}", "MBT3: {blow: [0, 1]}",
                           controls="blow")
    assert list(load_scenario(write(tmp_path, ok)).optimisation.valves) == ["MBT2", "MBT3"]


def test_solve_and_compare_say_when_nothing_is_free_to_optimise(tmp_path):
    """What the file itself cannot show: a scenario without an optimisation section (the
    roll-instability one), and vents-only valves under ``--controls blow`` or ``compare``
    (its blow-only run): one line naming the file and the key, exit 2, before any solve."""
    r = run_cli("check", SCENARIOS / "roll_instability.yaml")
    assert r.returncode == 0 and r.stdout.rstrip().endswith("; simulation only (no optimisation section)")
    r = run_cli("check", SCENARIOS / "emergency_rise.yaml")
    assert r.returncode == 0 and "; optimisation of 8 free valve(s) (MBT2.blow, MBT2.vent," in r.stdout
    r = run_cli("solve", SCENARIOS / "roll_instability.yaml")
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    assert r.stderr.startswith(f"error: {SCENARIOS / 'roll_instability.yaml'}: no optimisation "
                               "section: expected one with at least one free valve")
    vents = write(tmp_path, _rise_with_valves("MBT2: {blow: fixed, vent: [0, 1]}"))
    for args, what in ((("solve", vents, "--controls", "blow"), "--controls blow"),
                       (("compare", vents), "compare's blow-only run")):
        r = run_cli(*args, "-o", tmp_path / "out")
        assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
        assert r.stderr.startswith(f"error: {vents}: optimisation.valves: {what} holds the "
                                   "vents shut, and no blow valve is free")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("option, value, message", [
    ("-N", "1", "-N must be at least 2, got 1"),
    ("--max-iter", "-1", "--max-iter must be at least 0, got -1"),
])
def test_command_line_numbers_out_of_range_are_one_line_errors(option, value, message):
    r = run_cli("solve", SCENARIOS / "emergency_rise.yaml", option, value)
    assert r.returncode == 2 and r.stderr == f"error: {message}\n"


def test_a_warm_start_from_a_folder_without_controls_names_what_would_do(tmp_path):
    """--warm-start needs a solve's results (controls.csv); a compare folder holds two of
    them, one level down, and the error says which."""
    cmp = tmp_path / "cmp"
    for sub in ("blow", "blow_vent"):
        (cmp / sub).mkdir(parents=True)
        (cmp / sub / "controls.csv").write_text("t_start_s,t_end_s\n")
    (cmp / "comparison.md").write_text("# a comparison\n")
    for folder, hint in ((tmp_path, ")"),
                         (cmp, f"; it is a compare folder: {cmp / 'blow'} or {cmp / 'blow_vent'})")):
        r = run_cli("solve", SCENARIOS / "emergency_rise.yaml", "--warm-start", folder)
        assert r.returncode == 2 and r.stderr == (
            f"error: {folder}: expected the results folder of an earlier solve (no controls.csv"
            f"{hint}\n")


@pytest.mark.parametrize("name, ok", [
    ("../../escape", False), ("a/b", False), ("a\\\\b", False), (".hidden", False), ("-x", False),
    ("rise (copy)", True), ("Übung 2, Boot-A.1", True)])
def test_a_scenario_name_is_one_folder_name(tmp_path, name, ok):
    """The name is the default results folder: a scenario file cannot send its results out
    of results/ or hide them."""
    p = write(tmp_path, BASE.replace("name: blow_test", f'name: "{name}"'))
    if ok:
        assert load_scenario(p).name == name.replace("\\\\", "\\")
    else:
        e = str(error_of(p))
        assert ": name: expected a name usable as a folder name" in e and "\n" not in e


def test_a_file_name_that_is_no_folder_name_needs_a_scenario_name(tmp_path):
    p = write(tmp_path, re.sub(r"(?m)^name: .*\n", "", BASE), name=".rise.yaml")
    assert str(error_of(p)).endswith("got '.rise': none is given, and the file's name is not "
                                     "one; give it a name")


@pytest.mark.parametrize("name", ["MBT.2", "../MBT2", "MBT 2"])
def test_a_tank_name_is_a_plain_word(tmp_path, name):
    """Tank names go into column names (NAME.blow) and figure titles."""
    text = BASE.replace("name: MBT2", f'name: "{name}"').replace("MBT2: {", f'"{name}": {{')
    e = str(error_of(write(tmp_path, text)))
    assert "tanks[0].name: expected a tank name of letters, digits, _ and -" in e


def test_solve_from_python_refuses_a_scenario_with_nothing_free():
    """The refusal is the problem's own (``require_free_controls``), not only the CLI's: the
    Python API says the same, not CasADi's empty-constraint failure."""
    from subopt import solve
    sc = load_scenario(SCENARIOS / "roll_instability.yaml")
    with pytest.raises(ScenarioError, match=r"roll_instability\.yaml: no optimisation section"):
        solve(sc, quiet=True)


def test_shipped_scenarios_and_vessels_are_reachable_by_name(tmp_path, monkeypatch):
    """Installed with the package: 'subopt solve emergency_rise' and 'vessel: generic_70m'
    from any folder; a path still wins, and a name that is no shipped file says which are."""
    monkeypatch.chdir(tmp_path)
    sc = load_scenario("emergency_rise")
    assert sc.name == "emergency_rise" and sc.source.endswith("emergency_rise.yaml")
    p = tmp_path / "by_name.yaml"
    p.write_text("name: by_name\nvessel: generic_70m\nmotion: {type: free, initial: "
                 "{depth_m: 100.0}}\n")
    assert load_scenario(p).vessel.name == sc.vessel.name
    e = error_of("no_such_rise")
    assert "no such file; or a shipped scenario: blow_test, emergency_rise" in str(e)


def test_a_partial_nlp_smoothing_keeps_the_nlps_other_widths(tmp_path):
    """optimisation.smoothing giving one width keeps the NLP's defaults (2000 Pa, 2 m^3) for
    the others, as documented, not the simulation's (50 Pa, 0.02 m^3)."""
    p = write(tmp_path, rise_yaml() + "  smoothing: {flood_port_dp_pa: 1000.0}\n")
    sm = load_scenario(p).optimisation.smoothing
    assert sm.flood_port_dp == 1000.0 and sm.tank_volume == 2.0
    assert load_scenario(p).smoothing.tank_volume == 0.02   # the simulation's own stay


@pytest.mark.parametrize("discharge, key, expected", [
    ("{model: isentropic, coefficients: [0.1, 0.2]}", "tanks[0].vent.discharge.coefficients",
     "a key of model 'polynomial'"),
    ("{model: polynomial}", "tanks[0].vent.discharge", "missing required key 'coefficients'"),
    ("{model: table, pressure_ratio: [0.2, 0.1], mu: [0.5, 0.6]}",
     "tanks[0].vent.discharge.pressure_ratio", "strictly increasing"),
    ("{model: isentropic, coefficient: 1.5}", "tanks[0].vent.discharge.coefficient",
     "expected a positive number in (0.0, 1.0], got 1.5"),
])
def test_a_vent_discharge_law_is_checked_by_its_declared_keys(tmp_path, discharge, key, expected):
    text = BASE.replace("discharge: {model: isentropic, coefficient: 0.6}",
                        f"discharge: {discharge}")
    err = error_of(write(tmp_path, text))
    assert err.key == key and expected in str(err)


def test_a_vent_discharge_law_by_its_declared_keys_reaches_the_tank(tmp_path):
    text = BASE.replace("discharge: {model: isentropic, coefficient: 0.6}",
                        "discharge: {model: polynomial, coefficients: [0.1, 0.2, 0.3]}")
    d = load_scenario(write(tmp_path, text)).tanks[0].vent_discharge
    assert d.model == "polynomial" and d.polynomial == (0.1, 0.2, 0.3)
    assert load_scenario(SCENARIOS / "blow_test.yaml").tanks[0].vent_discharge.coefficient == 0.6


def test_options_changed_from_python_are_checked_as_the_file_is():
    """``with_options``: a value out of its declared range, or settings that contradict the
    scenario (the time to the stop depth weighed with that phase out of the NLP), are
    refused at the key, as a file's are."""
    from subopt.scenario import with_options
    rise = load_scenario(SCENARIOS / "emergency_rise.yaml")
    with pytest.raises(ScenarioError, match="at least 2") as info:
        with_options(rise, {"intervals": 1})
    assert info.value.key == "optimisation.intervals"
    whole = load_scenario(SCENARIOS / "emergency_rise_whole.yaml")
    with pytest.raises(ScenarioError, match="only with after_horizon: constrain") as info:
        with_options(whole, {"after_horizon": "simulate"})
    assert info.value.key == "optimisation.objective.time" and info.value.line is not None
    assert with_options(rise, {"intervals": 50, "solver": None}).optimisation.intervals == 50
