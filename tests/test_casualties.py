"""Casualties that act through the actuators (``casualty:``): the schedules from the casualty's
time, checked by hand from the vessel's rate limits; the refusals of what cannot be."""
import csv
import subprocess
import sys

import pytest

from subopt.scenario import load_scenario
from subopt.scenario.casualties import PlaneJam, PropulsionLoss

from .conftest import SCENARIOS, assert_refused_in_one_line

RISE = SCENARIOS / "emergency_rise.yaml"


def with_casualty(tmp_path, text: str, replace: tuple = ()):
    s = RISE.read_text()
    for a, b in replace:
        assert a in s
        s = s.replace(a, b)
    p = tmp_path / "casualty.yaml"
    p.write_text(s + "\ncasualty:\n" + text)
    return p


def test_a_plane_jam_and_a_lost_shaft_follow_the_gear_s_rates(tmp_path):
    """Stern planes at -20 deg jam at +20 deg from 5 s: they run away at 2.32 deg/s and reach
    it at 5 + 40 / 2.32 = 22.24 s; the shaft at 150 rpm is lost at 10 s and slows at 5 rpm/s
    to 0 at 40 s. Before the casualty the schedules are as they were."""
    p = with_casualty(tmp_path, "  - plane_jam: {planes: stern, angle_deg: 20.0, at_s: 5.0}\n"
                                "  - propulsion_loss: {rpm: 0.0, at_s: 10.0}\n")
    sc = load_scenario(p)
    assert [type(c) for c in sc.casualties] == [PlaneJam, PropulsionLoss]
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "subopt", "simulate", str(p), "--no-plots",
                        "--quiet", "-o", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader((out / "trajectory.csv").open()))

    def at(t, column):
        return float(min(rows, key=lambda r: abs(float(r["t_s"]) - t))[column])
    rate = 2.32   # deg/s, the generic boat's plane rate
    assert at(4.0, "stern_planes_deg") == pytest.approx(-20.0)
    assert at(10.0, "stern_planes_deg") == pytest.approx(-20.0 + rate * 5.0, abs=1e-6)
    assert at(5.0 + 40.0 / rate + 1.0, "stern_planes_deg") == pytest.approx(20.0)
    assert at(9.0, "propeller_rpm") == pytest.approx(150.0)
    assert at(20.0, "propeller_rpm") == pytest.approx(100.0, abs=1e-6)
    assert at(45.0, "propeller_rpm") == pytest.approx(0.0, abs=1e-9)
    assert at(22.0, "pitch_deg") < at(5.0, "pitch_deg") + 5.0   # the dive planes check the rise


@pytest.mark.parametrize("text, replace, key, message", [
    ("  - plane_jam: {planes: stern, angle_deg: 40.0, at_s: 5.0}\n", (),
     "casualty[0].plane_jam.angle_deg", "within the vessel's stern planes limits (-35 to 35 deg)"),
    ("  - plane_jam: {planes: keel, angle_deg: 10.0}\n", (),
     "casualty[0].plane_jam.planes", "expected one of 'stern', 'bow'"),
    ("  - plane_jam: {at_s: 3.0}\n", (), "casualty[0].plane_jam", "missing required key"),
    ("  - plane_jams: {angle_deg: 10.0}\n", (), "casualty[0].plane_jams", "did you mean"),
    ("  - propulsion_loss: {rpm: 200.0}\n", (), "casualty[0].propulsion_loss.rpm",
     "within the vessel's shaft speed limits (0 to 150 rpm)"),
])
def test_a_casualty_that_cannot_be_is_refused_in_one_line(tmp_path, text, replace, key, message):
    assert_refused_in_one_line(with_casualty(tmp_path, text, replace), key, message)


def test_a_jam_of_planes_the_optimisation_frees_is_refused(tmp_path):
    s = (SCENARIOS / "emergency_rise_whole.yaml").read_text()
    p = tmp_path / "whole.yaml"
    p.write_text(s + "\ncasualty:\n  - plane_jam: {planes: stern, angle_deg: 20.0, at_s: 5.0}\n")
    assert_refused_in_one_line(p, "casualty[0].plane_jam", "free in the optimisation")
