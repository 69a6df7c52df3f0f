"""Shared helpers: scenarios built in code from the shipped blow test, changed field by field."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from subopt.errors import ScenarioError
from subopt.scenario import Schedule, ValveSchedule, load_scenario
from subopt.scenario.settings import CaptiveMotion, SimulationSettings

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


@pytest.fixture(scope="session")
def blow_test():
    return load_scenario(SCENARIOS / "blow_test.yaml")


def captive(base, *, depth=100.0, blow=0.5, vent=0.0, duration=30.0, step=0.5, smoothing=None,
            **tank_changes):
    """The blow test with its one tank changed: constant or Schedule valves, depth, duration."""
    tank = dataclasses.replace(base.tanks[0], **tank_changes)
    as_sched = lambda v: v if isinstance(v, Schedule) else Schedule.constant(v)  # noqa: E731
    return dataclasses.replace(
        base, tanks=(tank,),
        motion=CaptiveMotion(as_sched(depth)),
        valves={tank.name: ValveSchedule(as_sched(blow), as_sched(vent))},
        simulation=SimulationSettings(duration=duration, output_step=step),
        smoothing=smoothing if smoothing is not None else base.smoothing)


@pytest.fixture(scope="session")
def rise():
    return load_scenario(SCENARIOS / "emergency_rise.yaml")


def free(base, *, depth=100.0, speed=2.0, roll=0.0, pitch=0.0, stern=None, bow=None, rpm=None,
         blow=None, handedness=None, duration=None, step=0.1, stop_depth="keep", vessel=None,
         tanks=None):
    """The emergency rise with changes: angles in degrees, rpm, blow {tank: aperture}."""
    import math

    from subopt.scenario.settings import Actuators, FreeMotion, StopConditions
    sc = base
    v = vessel or sc.vessel
    if handedness is not None:
        v = dataclasses.replace(v, propeller=dataclasses.replace(v.propeller, handedness=handedness))
    tanks = tanks if tanks is not None else sc.tanks
    act = sc.actuators
    c = lambda x: Schedule.constant(x)  # noqa: E731
    act = Actuators(
        stern_planes=c(math.radians(stern)) if stern is not None else act.stern_planes,
        bow_planes=c(math.radians(bow)) if bow is not None else act.bow_planes,
        rudder=act.rudder,
        shaft_speed=c(rpm / 60.0) if rpm is not None else act.shaft_speed)
    valves = sc.valves if blow is None else {
        t.name: ValveSchedule(c(blow.get(t.name, 0.0))) for t in tanks}
    stop = sc.stop if stop_depth == "keep" else StopConditions(stop_depth)
    simulation = SimulationSettings(duration=duration or sc.simulation.duration, output_step=step)
    return dataclasses.replace(
        sc, vessel=v, tanks=tanks, actuators=act, valves=valves, stop=stop, simulation=simulation,
        motion=FreeMotion(depth=depth, speed=speed, roll=math.radians(roll), pitch=math.radians(pitch)))


def assert_refused_in_one_line(path, key: str, message: str, load=load_scenario) -> None:
    """Loading the file at ``path`` (a scenario, or what ``load`` reads) fails with one line,
    ``path:LINE: key: ...message...``."""
    with pytest.raises(ScenarioError) as e:
        load(path)
    line = str(e.value)
    assert f": {key}: " in line and message in line and "\n" not in line
    assert line.startswith(str(path) + ":")
