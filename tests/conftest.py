"""Shared helpers: scenarios built in code from the shipped blow test, changed field by field."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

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
