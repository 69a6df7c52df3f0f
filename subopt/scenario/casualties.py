"""Casualties: a jammed pair of planes, a lost shaft, a flooded compartment.

A casualty changes what the boat does from a time on, whatever the schedules ask:

* ``plane_jam``: the stern (or bow) planes run away to ``angle_deg`` from ``at_s`` at the
  steering gear's largest rate (``actuator_limits.plane_rate_deg_s``) and stay there;
* ``propulsion_loss``: the shaft speed falls from ``at_s`` to ``rpm`` at the shaft's largest
  rate (``actuator_limits.propeller_rate_rpm_s``) and stays there.

Both are applied to the scenario's actuator schedules when it is read, so that every command
(``simulate``, ``solve``, ``mpc``, ``sweep``) flies them; the schedules keep their values before
``at_s``. A flooding breach (``physics.flooding.Flooding``) is of the tanks' kind: the model
holds its compartment's water as a state (``model.py``); its keys are declared beside the other
physics dataclasses' (``settings.DECLARED``). docs/casualties.md.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from .declare import setting
from .. import units
from ..physics.flooding import Flooding
from .settings import Actuators, Schedule

#: Which planes can jam, and the actuator each names.
PLANES = {"stern": "stern_planes", "bow": "bow_planes"}


@dataclass(frozen=True)
class PlaneJam:
    """A pair of planes that runs away to an angle and stays there."""

    planes: str = setting("stern", key="planes", kind="text", choices=tuple(PLANES),
                          doc="which planes jam")
    angle: float = setting(0.0, key="angle_deg", unit="deg", lo=-90.0, hi=90.0, required=True,
                           doc="the angle they jam at, in the sign of `actuators`' "
                           "`stern_planes_deg` (`bow_planes_deg`); within the planes' travel")
    at: float = setting(0.0, key="at_s", unit="s", nonnegative=True,
                        doc="when they start to run away")

    @property
    def actuator(self) -> str:
        return PLANES[self.planes]


@dataclass(frozen=True)
class PropulsionLoss:
    """The shaft slowing to a lower speed (a lost motor: 0 rpm) and staying there."""

    speed: float = setting(0.0, key="rpm", unit="rpm", nonnegative=True, hi=600.0, required=True,
                           doc="the shaft speed it falls to")
    at: float = setting(0.0, key="at_s", unit="s", nonnegative=True,
                        doc="when the shaft starts to slow")

    actuator = "shaft_speed"


#: Each kind of casualty by its key in ``casualty:``.
KINDS = {"plane_jam": PlaneJam, "propulsion_loss": PropulsionLoss, "flooding": Flooding}
#: The kinds that act through an actuator's schedule (``applied``).
ACTUATOR_KINDS = (PlaneJam, PropulsionLoss)


def target(c) -> float:
    """Where the casualty takes its actuator [SI]."""
    return c.angle if isinstance(c, PlaneJam) else c.speed


def ramped(s: Schedule, at: float, value: float, rate: float) -> Schedule:
    """``s`` until ``at``, then straight to ``value`` at ``rate`` (per second) and held: a
    linear table. A table of steps (``hold``) after ``at`` is cut there; before ``at`` a
    stepped table must be constant (a ramp is linear)."""
    start = s(at)
    reach = at + abs(value - start) / rate if rate > 0 else at
    before = [(t, v) for t, v in zip(s.times, s.values) if t < at] if len(s.times) > 1 else []
    if not before or before[0][0] > 0.0:
        before.insert(0, (0.0, s(0.0)))
    points = before + ([(at, start)] if at > before[-1][0] else [])
    if reach > points[-1][0]:
        points.append((reach, value))
    else:   # at the start already, or at once
        points[-1] = (points[-1][0], value)
    return Schedule(tuple(t for t, _ in points), tuple(v for _, v in points), "linear")


def applied(actuators: Actuators, casualties: tuple, limits) -> Actuators:
    """The actuator schedules with each casualty from its time (``limits``: the vessel's
    ``ActuatorLimits``, whose rates the run-away and the slowing take)."""
    changes = {}
    for c in (c for c in casualties if isinstance(c, ACTUATOR_KINDS)):
        _, _, rate = limits.of(c.actuator)
        s = changes.get(c.actuator, getattr(actuators, c.actuator))
        changes[c.actuator] = ramped(s, c.at, target(c), rate)
    return dataclasses.replace(actuators, **changes) if changes else actuators


def describe(c) -> str:
    """One casualty in a few words, in the keys' units."""
    if isinstance(c, Flooding):
        return (f"flooding of {c.name} through {c.breach_area:g} m2 from {c.at:g} s")
    if isinstance(c, PlaneJam):
        return f"{c.planes} planes jammed at {units.from_si(c.angle, 'deg'):g} deg from {c.at:g} s"
    return f"shaft slowing to {units.from_si(c.speed, 'rpm'):g} rpm from {c.at:g} s"
