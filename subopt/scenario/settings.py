"""Typed settings of a scenario: what the YAML file says, in SI units, validated.

Physical parameters live in the physics modules' own dataclasses (``physics.tanks``); the
settings here describe the run: motion, valve schedules, simulation and smoothing options.
"""
from __future__ import annotations

import bisect
from dataclasses import asdict, dataclass, field
from typing import Any

from ..physics.tanks import Environment, Smoothing, TankParams
from ..physics.vessel import VesselParams

INTERPOLATIONS = ("linear", "hold")


@dataclass(frozen=True)
class Schedule:
    """A quantity against time: a constant, or a table interpolated in time.

    Before the first time and after the last the end values are held.
    """

    times: tuple[float, ...]
    """Times [s], strictly increasing (one entry for a constant)."""
    values: tuple[float, ...]
    """Values, one per time, in SI units."""
    interpolation: str = "linear"
    """``linear`` between points, or ``hold`` (each value until the next time)."""

    @staticmethod
    def constant(value: float) -> "Schedule":
        return Schedule((0.0,), (float(value),), "hold")

    @property
    def is_constant(self) -> bool:
        return len(set(self.values)) == 1

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return self.times if len(self.times) > 1 else ()

    def __call__(self, t: float, side: str = "right") -> float:
        """Value at time t. At a jump of a ``hold`` table, ``side='left'`` gives the value just
        before t and ``'right'`` the value from t on."""
        ts, vs = self.times, self.values
        if self.interpolation == "hold":
            i = (bisect.bisect_right if side == "right" else bisect.bisect_left)(ts, t) - 1
            return vs[min(max(i, 0), len(vs) - 1)]
        if t <= ts[0]:
            return vs[0]
        if t >= ts[-1]:
            return vs[-1]
        i = bisect.bisect_right(ts, t) - 1
        w = (t - ts[i]) / (ts[i + 1] - ts[i])
        return vs[i] + w * (vs[i + 1] - vs[i])


@dataclass(frozen=True)
class ValveSchedule:
    """Blow and vent apertures of one tank, each in [0, 1]."""

    blow: Schedule = field(default_factory=lambda: Schedule.constant(0.0))
    vent: Schedule = field(default_factory=lambda: Schedule.constant(0.0))


@dataclass(frozen=True)
class CaptiveMotion:
    """The hull held on a test rig: no motion, at a depth that may follow a table."""

    depth: Schedule
    """Depth [m] of the hull's reference point, positive down."""


@dataclass(frozen=True)
class FreeMotion:
    """The hull free in six degrees of freedom, from an initial state."""

    depth: float
    """Initial depth of the body origin [m]."""
    speed: float
    """Initial surge speed u [m/s] (v = w = p = q = r = 0)."""
    roll: float = 0.0
    """Initial roll phi [rad]."""
    pitch: float = 0.0
    """Initial pitch theta [rad]."""
    heading: float = 0.0
    """Initial heading psi [rad]."""


@dataclass(frozen=True)
class Actuators:
    """Schedules of the control surfaces [rad] and of the shaft speed [rev/s]."""

    stern_planes: Schedule = field(default_factory=lambda: Schedule.constant(0.0))
    bow_planes: Schedule = field(default_factory=lambda: Schedule.constant(0.0))
    rudder: Schedule = field(default_factory=lambda: Schedule.constant(0.0))
    shaft_speed: Schedule = field(default_factory=lambda: Schedule.constant(0.0))

    def as_list(self) -> list[Schedule]:
        return [self.stern_planes, self.bow_planes, self.rudder, self.shaft_speed]


@dataclass(frozen=True)
class StopConditions:
    """Events that end a simulation before its duration."""

    depth: float | None = None
    """Stop when the body origin rises to this depth [m] (for a rise)."""


@dataclass(frozen=True)
class SimulationSettings:
    """How the forward simulation runs and samples."""

    duration: float = 60.0
    """Simulated time [s] (the run may stop earlier at a stop event)."""
    output_step: float = 0.1
    """Sampling step of trajectory.csv [s]; table breakpoints are added to the grid."""
    relative_tolerance: float = 1e-8
    """Relative tolerance of the stiff integrator (CVODES, BDF) on the scaled state."""
    absolute_tolerance: float = 1e-10
    """Absolute tolerance on the scaled state (states are scaled to about 1)."""


@dataclass(frozen=True)
class Scenario:
    """Everything one run needs, in SI units."""

    name: str
    """Scenario name; the default results folder is ``results/<name>``."""
    description: str
    source: str
    """The file it was loaded from, as the user named it."""
    environment: Environment
    tanks: tuple[TankParams, ...]
    motion: CaptiveMotion | FreeMotion
    valves: dict[str, ValveSchedule]
    """Valve schedule of every tank, by tank name (tanks not named in the file stay shut)."""
    simulation: SimulationSettings
    smoothing: Smoothing
    vessel: VesselParams | None = None
    """The hull (required for free motion); its tanks are ``tanks``."""
    actuators: Actuators = field(default_factory=Actuators)
    stop: StopConditions = field(default_factory=StopConditions)

    @property
    def is_free(self) -> bool:
        return isinstance(self.motion, FreeMotion)

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario as plain data (SI units, defaults filled in, vessel inlined):
        written to summary.json so that a result says exactly what produced it."""
        return asdict(self)

    def tank(self, name: str) -> TankParams:
        return next(t for t in self.tanks if t.name == name)
