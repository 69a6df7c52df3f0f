"""The recovery from a casualty (``recovery:``): the boat on its course until the detection, the
procedure from then, the verdict (recovered, or which limit ended it, when and by how much),
its exit code, and the optimal procedure's plan that acts only from the detection."""
import json
import subprocess
import sys

import numpy as np
import pytest

from subopt.errors import EXIT_NOT_RECOVERED
from subopt.metrics import recovery_verdict
from subopt.physics import hydrodynamics, propulsion
from subopt.physics.vessel import holding_shaft_speed
from subopt.scenario import load_scenario
from subopt.simulate import simulate

from .conftest import SCENARIOS, assert_refused_in_one_line

RISE = SCENARIOS / "emergency_rise.yaml"
WHOLE = SCENARIOS / "emergency_rise_whole.yaml"
ENGINE_ROOM = ("  - flooding:\n"
               "      compartment: {{name: engine_room, centroid_m: [-20.0, 0.0, 1.0], "
               "volume_m3: 300.0, height_m: 4.0}}\n"
               "      breach: {{position_m: [-20.0, 0.0, 3.0], area_m2: {area}}}\n"
               "      at_s: 0.0\n")


def recovering(tmp_path, base=RISE, area=0.05, recovery="detection_delay_s: 10.0, "
               "depth_max_m: 300.0", depth=None, name="recovery.yaml"):
    s = base.read_text()
    if depth is not None:
        s = s.replace("depth_m: 100.0          # paper section 4", f"depth_m: {depth}")
    p = tmp_path / name
    p.write_text(s + "\ncasualty:\n" + ENGINE_ROOM.format(area=area)
                 + f"recovery: {{{recovery}}}\n")
    return p


def test_the_holding_shaft_speed_balances_the_surge_force_and_grows_with_the_speed():
    """Straight and level at u the hull's resistance and the thrust balance: X_h(u) + (1 - t)
    T(u, n) = 0. Both are of degree 2 in (u, n) (Kt, Kq polynomials of J = u / n D; u |u|
    drag), so n is proportional to u: twice the speed, twice the shaft speed."""
    sc = load_scenario(RISE)
    v, rho = sc.vessel, sc.environment.sea_density
    n2, n4 = (holding_shaft_speed(v, sc.environment, u) for u in (2.0, 4.0))
    drag = float(hydrodynamics.forces(v.hydro, rho, hydrodynamics.Motion(
        2.0, 0, 0, 0, 0, 0, 0, 0, 0))[0])
    thrust = float(propulsion.hull_forces(v.propeller, rho, 2.0, n2)[0])
    assert abs(drag + thrust) < 1e-6 * abs(drag)
    assert n4 / n2 == pytest.approx(2.0, rel=1e-4)
    assert holding_shaft_speed(v, sc.environment, 0.0) == 0.0


@pytest.fixture(scope="module")
def held_then_blown(tmp_path_factory):
    """The standard rise from 100 m after a zero breach at 0 s detected 10 s later."""
    sc = load_scenario(recovering(tmp_path_factory.mktemp("rec"), area=0.0))
    return sc, simulate(sc)


def test_until_the_detection_the_boat_holds_its_course(held_then_blown):
    """Valves shut, planes at 0, the shaft at its holding speed: the boat keeps its 2 m/s and
    its 100 m (an intact boat, trimmed) to within 1 cm/s and 5 cm."""
    sc, r = held_then_blown
    before = r.t < 10.0 - 1e-9
    for tank in ("MBT2", "MBT3", "MBT4", "MBT5"):
        assert np.all(r[f"{tank}.blow"][before] == 0.0)
    assert np.all(r["stern_planes_deg"][before] == 0.0)
    rpm = holding_shaft_speed(sc.vessel, sc.environment, 2.0) * 60.0
    assert np.allclose(r["propeller_rpm"][before], rpm)
    assert np.max(np.abs(r["u_mps"][before] - 2.0)) < 0.01
    assert np.max(np.abs(r["depth_m"][before] - 100.0)) < 0.05


def test_from_the_detection_the_file_s_schedules_run_their_planes_at_the_gear_s_rate(
        held_then_blown):
    """At 10 s the valves open to 0.5 at once; the stern planes leave 0 at 10 s and reach their
    -20 deg at 10 + 20 / 2.32 = 18.62 s; the shaft reaches 150 rpm at its 5 rpm/s."""
    sc, r = held_then_blown

    def at(t, col):
        return float(np.interp(t, r.t, r[col]))
    assert at(10.05, "MBT3.blow") == 0.5 and at(9.95, "MBT3.blow") == 0.0
    assert at(10.0 + 10.0 / 2.32, "stern_planes_deg") == pytest.approx(-10.0, abs=1e-6)
    assert at(10.0 + 20.0 / 2.32 + 0.1, "stern_planes_deg") == pytest.approx(-20.0)
    rpm0 = holding_shaft_speed(sc.vessel, sc.environment, 2.0) * 60.0
    assert at(10.0 + (150.0 - rpm0) / 5.0 + 0.1, "propeller_rpm") == pytest.approx(150.0)


def test_an_intact_boat_recovers_and_says_so(held_then_blown):
    sc, r = held_then_blown
    v = recovery_verdict(r)
    assert v.recovered and v.limit is None and v.detection_s == 10.0
    assert v.deepest_m == pytest.approx(float(np.max(r["depth_m"])))


def test_a_boat_that_passes_its_collapse_depth_is_lost_with_when_and_by_how_much(tmp_path):
    """A 0.3 m^2 hole at 100 m, detected after 20 s, against a collapse depth of 110 m: the
    run passes 110 m; the verdict names the depth, the first time past it and the deepest
    point less 110 m, from trajectory.csv; the command exits 10."""
    p = recovering(tmp_path, area=0.3, recovery="detection_delay_s: 20.0, depth_max_m: 110.0, "
                   "pitch_max_deg: 89.0")
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "subopt", "simulate", str(p), "--no-plots",
                        "--quiet", "-o", str(out)], capture_output=True, text=True)
    assert r.returncode == EXIT_NOT_RECOVERED, r.stdout + r.stderr
    assert "NOT RECOVERED: passed the collapse depth" in r.stdout
    verdict = json.loads((out / "summary.json").read_text())["recovery"]
    data = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    first = data["t_s"][np.argmax(data["depth_m"] > 110.05)]
    assert verdict["recovered"] is False and verdict["limit"] == "depth"
    assert verdict["time_s"] == pytest.approx(first, abs=1e-9)
    assert verdict["by"] == pytest.approx(data["depth_m"].max() - 110.0, abs=1e-6)


@pytest.mark.parametrize("recovery, key, message", [
    ("depth_max_m: 50.0", "recovery.depth_max_m", "below the start"),
    ("depth_max_m: 300.0, stop_depth_m: 150.0", "recovery.stop_depth_m", "above the start"),
    ("depth_max_m: 300.0, detection_delay_s: 40.0, procedure: optimal",
     "recovery.detection_delay_s", "before optimisation.horizon_s"),
    ("depth_max_m: 300.0, procedure: best", "recovery.procedure", "'standard', 'optimal'"),
])
def test_a_recovery_that_cannot_be_is_refused_in_one_line(tmp_path, recovery, key, message):
    assert_refused_in_one_line(recovering(tmp_path, recovery=recovery), key, message)


def test_a_recovery_without_a_casualty_is_refused(tmp_path):
    p = tmp_path / "nothing.yaml"
    p.write_text(RISE.read_text() + "\nrecovery: {depth_max_m: 300.0}\n")
    assert_refused_in_one_line(p, "recovery", "a casualty to recover from")


@pytest.mark.slow
def test_the_optimal_procedure_acts_from_the_detection_and_recovers_where_the_standard_does_not(
        tmp_path):
    """A 0.1 m^2 hole aft at 150 m, detected after 10 s, pitch at most 30 deg: the standard
    blow stands the boat up past 30 deg; the plan with the planes free, acting only from 10 s,
    brings it to 10 m within 30 deg and 300 m (re-simulated), its valves shut until then."""
    p = recovering(tmp_path, WHOLE, area=0.1, depth=150.0,
                   recovery="detection_delay_s: 10.0, depth_max_m: 300.0, pitch_max_deg: 30.0")
    from subopt.ocp.solve import solve
    r = solve(load_scenario(p), quiet=True)
    assert r.ok
    assert not recovery_verdict(r.standard).recovered
    assert recovery_verdict(r.standard).limit == "pitch"
    v = recovery_verdict(r.resim)
    assert v.recovered, v
    before = r.resim.t < 10.0 - 1e-9
    for tank in ("MBT2", "MBT3", "MBT4", "MBT5"):
        assert np.all(r.resim[f"{tank}.blow"][before] == 0.0)
        assert np.all(r.resim[f"{tank}.vent"][before] == 0.0)
    assert np.max(np.abs(r.resim["stern_planes_deg"][before])) < 1e-6   # held, to IPOPT's bound relaxation
