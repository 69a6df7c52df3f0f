"""Scenarios valid key by key but wrong as a whole: refused (exit 2) or warned in one line at
the key to change, by ``check`` and by every command, before the run; and a converged answer
whose re-simulation departs from the NLP is ``inconsistent``, not optimal."""
import json

import pytest

from subopt import cli

from .conftest import SCENARIOS

RISE = SCENARIOS / "emergency_rise.yaml"
BLOW = SCENARIOS / "blow_test.yaml"
VESSEL = SCENARIOS / "vessels" / "generic_70m.yaml"


def variant(tmp_path, base, *changes):
    text = base.read_text().replace("vessel: vessels/generic_70m.yaml", f"vessel: {VESSEL}")
    for old, new in changes:
        assert old in text, old
        text = text.replace(old, new, 1)
    p = tmp_path / "s.yaml"
    p.write_text(text)
    return p, text


def line_of(text: str, start: str) -> int:
    return next(i for i, ln in enumerate(text.splitlines(), 1) if ln.lstrip().startswith(start))


def run(capsys, *args):
    code = cli.main([str(a) for a in args])
    out = capsys.readouterr()
    assert "Traceback" not in out.err
    return code, out.out, out.err


#: (base, changes, key, the line's start, what the message says)
REFUSED = [
    (RISE, [("duration_s: 300.0", "duration_s: 5.0")], "optimisation.horizon_s", "horizon_s:",
     "the re-simulation of the answer would end before the horizon"),
    (RISE, [("horizon_s: 30.0", "horizon_s: 60.0")], "optimisation.horizon_s", "horizon_s:",
     "reaches the stop depth at 36.9 s, before the end of the horizon"),
    (RISE, [("stop:\n  depth_m: 10.0", "stop: {}"),
            ("after_horizon: simulate", "after_horizon: constrain")],
     "optimisation.after_horizon", "after_horizon:", "expected a stop depth"),
    (RISE, [("speed_mps: 2.0", "speed_mps: 2.0\n    pitch_deg: 30.0")],
     "optimisation.constraints.pitch_max_deg", "pitch_max_deg:", "starts at 30 deg of pitch"),
    (RISE, [("speed_mps: 2.0", "speed_mps: 2.0\n    roll_deg: -2.0"),
            ("pitch_max_deg: 25.0", "pitch_max_deg: 25.0\n    roll_max_deg: 1.0")],
     "optimisation.constraints.roll_max_deg", "roll_max_deg:", "starts at -2 deg of roll"),
    (RISE, [("pitch_max_deg: 25.0", "pitch_max_deg: 25.0\n    depth_min_m: 150.0")],
     "optimisation.constraints.depth_min_m", "depth_min_m:", "starts at 100 m"),
    (BLOW, [("volume_m3: 55.0", "volume_m3: 0.02"),
            ("initial_air_volume_m3: 0.55", "initial_air_volume_m3: 0.01"),
            ("minimum_air_volume_m3: 0.1", "minimum_air_volume_m3: 0.005")],
     "tanks[0].volume_m3", "volume_m3: 0.02", "less than 2 widths of the tank-dry gate"),
    (BLOW, [("pressure_bar: 250.0", "pressure_bar: 5.0")], "tanks[0].bottle.pressure_bar",
     "pressure_bar:", "it cannot blow"),
]


@pytest.mark.parametrize("base, changes, key, start, message", REFUSED,
                         ids=[r[2] + ":" + r[4][:24] for r in REFUSED])
def test_an_inconsistent_scenario_is_refused_at_its_key(tmp_path, capsys, base, changes, key,
                                                        start, message):
    path, text = variant(tmp_path, base, *changes)
    for command in ("check", "simulate", "solve"):
        if command == "solve" and base is BLOW:
            continue
        if command == "simulate" and key.startswith("optimisation") and "stop depth at" in message:
            continue   # the scenario's own run is what this check reads: simulate may run it
        code, _, err = run(capsys, command, path, "--quiet", "--no-plots", "-o",
                           tmp_path / "out") if command != "check" else run(capsys, command, path)
        assert code == 2, (command, err)
        assert err.count("\n") == 1 and err.startswith(
            f"error: {path}:{line_of(text, start)}: {key}: "), err
        assert message in err
    assert not (tmp_path / "out").exists()   # refused before any work


WARNED = [
    (RISE, [("duration_s: 300.0", "duration_s: 35.0")], "stop.depth_m",
     "does not reach 10 m in 35 s"),
    (RISE, [("rate: 0.1 ", "rate: 0.1\n    pitch_tracking: 1.0\n    pitch_tracking_from_s: 40.0 ")],
     "optimisation.objective.pitch_tracking_from_s", "its term is zero"),
]


@pytest.mark.parametrize("base, changes, key, message", WARNED, ids=[w[2] for w in WARNED])
def test_what_would_mislead_is_a_warning_before_the_run(tmp_path, capsys, base, changes, key,
                                                        message):
    path, _ = variant(tmp_path, base, *changes)
    code, out, err = run(capsys, "check", path)
    assert code == 0 and ": ok: " in out
    warnings = [ln for ln in err.splitlines() if ln.startswith("warning: ")]
    assert len(warnings) == 1 and f": {key}: " in warnings[0] and message in warnings[0], err


def test_the_shipped_scenarios_are_consistent(capsys):
    for name in ("emergency_rise", "roll_instability", "blow_test"):
        code, _, err = run(capsys, "check", SCENARIOS / f"{name}.yaml")
        assert code == 0 and err == "", err


@pytest.mark.slow
def test_a_resimulation_that_departs_is_inconsistent_not_optimal(tmp_path, capsys):
    """N = 10 blow-only converges with a re-simulated roll 0.04 deg off the NLP's; held to
    0.001 deg it is ``inconsistent`` (exit 8), said in physical units, never 'optimal'."""
    path, _ = variant(tmp_path, RISE, ("  objective:", "  consistency: {roll_gap_deg: 0.001}\n"
                                                       "  objective:"))
    code, out, _ = run(capsys, "solve", path, "-N", 10, "--controls", "blow", "--quiet",
                       "--no-plots", "-o", tmp_path / "o")
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert code == 8 and s["status"] == "inconsistent" and s["optimal"] is False
    assert s["solver"]["status"] == "Solve_Succeeded"
    assert "deg of roll off the NLP (tolerance 0.001)" in s["inconsistency"]
    assert "NOT OPTIMAL (inconsistent: " in out and "optimal after" not in out


@pytest.mark.parametrize("changes, key, words", [
    ({"pitch_max_deg: 25.0": "pitch_max_deg: 0.4"}, "optimisation.constraints.pitch_max_deg",
     "pitch_max_deg 0.4: degrees, not radians?"),
    ({"horizon_s: 30.0": "horizon_s: 0.5"}, "optimisation.horizon_s",
     "horizon_s 0.5: seconds, not minutes?"),
    ({"duration_s: 300.0": "duration_s: 5.0", "horizon_s: 30.0": "horizon_s: 5.0"},
     "simulation.duration_s", "seconds, not minutes?"),
])
def test_a_unit_slip_is_named_before_the_run(tmp_path, changes, key, words):
    """Values valid but implausible for their unit are warned of by `subopt check` (one line,
    file:line: key), and the scenario still loads."""
    import subprocess
    import sys
    text = (SCENARIOS / "emergency_rise.yaml").read_text()
    for old, new in changes.items():
        assert old in text
        text = text.replace(old, new)
    p = tmp_path / "slip.yaml"
    p.write_text(text.replace("vessel: vessels/generic_70m.yaml", "vessel: generic_70m"))
    r = subprocess.run([sys.executable, "-m", "subopt", "check", str(p)], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    lines = [line for line in r.stderr.splitlines() if line.startswith("warning:")]
    assert any(f"{p}:" in line and key in line and words in line for line in lines), r.stderr
