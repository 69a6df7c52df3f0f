"""The recovery from a casualty (``recovery:``): what the boat does before the crew acts, and
when its procedure starts.

Until the detection (the first casualty's time plus ``detection_delay_s``) the boat holds its
course: every valve shut, planes and rudder at 0, the shaft at the speed that holds the initial
speed (``vessel.holding_shaft_speed``). From the detection the file's schedules run as written
from their own t = 0: the valves' from that instant, the actuators' reached from the course at
their gear's rate (a plane cannot jump to -20 degrees). A casualty of the actuators (a jam, a
lost shaft) then acts on these schedules at its own time (``casualties.applied``).

The optimal procedure is the same scenario solved with the plan acting only from the detection
on (``Optimisation.free_from``), within the recovery's limits held soft, so that a boat that
cannot be recovered still gets its least-violating plan (docs/casualties.md, *Recovery*).
"""
from __future__ import annotations

import dataclasses

from ..physics.vessel import holding_shaft_speed
from .settings import Actuators, Recovery, Schedule, ValveSchedule

#: How long a valve takes to reach a linear table's first aperture [s] (its stroke; a table
#: of steps opens at once).
VALVE_STROKE = 0.1


def detection_time(recovery: Recovery, casualties: tuple) -> float:
    """When the crew acts [s]: the first casualty's time plus the detection delay."""
    return min(c.at for c in casualties) + recovery.detection_delay


def delayed(s: Schedule, at: float, before: float, rate: float) -> Schedule:
    """``before`` until ``at``, then ``s`` from its own start, shifted by ``at``. A table of
    steps (``hold``) steps there; a constant or a linear table is reached from ``before`` at
    ``rate`` (per second), its points that fall within the ramp left out."""
    if at <= 0.0:
        return s
    times = [at + t for t in s.times]
    if s.interpolation == "hold" and len(s.times) > 1:
        return Schedule((0.0, *times), (before, *s.values), "hold")
    reach = times[0] + abs(s.values[0] - before) / rate
    points = [(0.0, before), (times[0], before)]
    if reach > times[0]:
        points.append((reach, s.values[0]))
    else:
        points[-1] = (times[0], s.values[0])
    points += [(t, v) for t, v in zip(times[1:], s.values[1:]) if t > points[-1][0]]
    return Schedule(tuple(t for t, _ in points), tuple(v for _, v in points), "linear")


def before_detection(valves: dict, actuators: Actuators, at: float, vessel, environment,
                     speed: float) -> tuple[dict, Actuators]:
    """(valves, actuators) of the standard procedure started at ``at``: shut and on course
    until then."""
    out_valves = {name: ValveSchedule(*(delayed(getattr(v, k), at, 0.0, 1.0 / VALVE_STROKE)
                                        for k in ("blow", "vent")))
                  for name, v in valves.items()}
    course = {"stern_planes": 0.0, "bow_planes": 0.0, "rudder": 0.0,
              "shaft_speed": holding_shaft_speed(vessel, environment, speed)}
    changes = {name: delayed(getattr(actuators, name), at, value, vessel.limits.of(name)[2])
               for name, value in course.items()}
    return out_valves, dataclasses.replace(actuators, **changes)
