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


TRANSCRIPTIONS = ("collocation", "multiple_shooting")
COLLOCATION_SCHEMES = ("radau", "legendre")
CONTROL_SETS = ("blow", "blow+vent")
SOLVERS = ("ipopt", "fatrop")
DERIVATIVES = ("sx", "mx", "compiled")
STAGING = ("fallback", "always", "never")
AFTER_HORIZON = ("simulate", "constrain")


@dataclass(frozen=True)
class ObjectiveWeights:
    """Weights of the named objective terms (the paper's eq. 15, a Bolza problem).

    Each term is normalised so that weight 1 means "one unit of this quantity":
    """

    roll: float = 1.0
    """Mean square roll over the horizon [deg^2]: (1/T) int (phi / 1 deg)^2 dt."""
    pitch_tracking: float = 0.0
    """Mean square pitch error [deg^2] around ``pitch_target``, counted from ``pitch_tracking_from``."""
    final_depth: float = 0.0
    """Depth at the end of the horizon [m] (rise progress)."""
    effort: float = 0.0
    """Mean square aperture of the free valves [-]."""
    rate: float = 0.0
    """Mean square rate of the free valves [1/s^2]: (1/T) sum ((u_k - u_k-1)/h)^2 h."""
    air: float = 0.0
    """Air taken from the bottles over the horizon [t]."""


@dataclass(frozen=True)
class Optimisation:
    """The optimal-control problem and how it is transcribed and solved."""

    horizon: float = 30.0
    """Control window [s] (the paper's [0, 30] s)."""
    intervals: int = 60
    """Control intervals N on the horizon."""
    transcription: str = "collocation"
    """``collocation`` or ``multiple_shooting``."""
    scheme: str = "radau"
    """Collocation points: ``radau`` or ``legendre`` (also the implicit step of multiple shooting)."""
    degree: int = 2
    """Collocation degree (points per interval, or per shooting step). Radau degree 2 (order 3)
    is as accurate here as degree 3, at two thirds of the variables: on the default rise the
    objective differs by at most 0.03 % at N = 30, 50, 100 and 200, the re-simulated RMS roll by
    less than 1e-5 deg and the re-simulation gap not at all (it comes from the smoothing), and
    N = 100 solves in 7.5 s against 12.0 s. On coarse grids it is not: at N = 10 (3 s
    intervals, blow-only) its objective is 2.7 % below degree 3's and its re-simulation gap
    0.18 against 0.05; take 3 there. Degree 1 (implicit Euler) is off everywhere: at N = 100
    its objective is 0.155 against 0.360 and its depth 1 m off the re-simulation."""
    shooting_steps: int = 1
    """Implicit collocation steps inside each multiple-shooting interval."""
    controls: str = "blow+vent"
    """Control set: ``blow`` (vents held shut) or ``blow+vent``."""
    valves: dict = field(default_factory=dict)
    """Free valves: tank name -> {"blow": (lo, hi) or None, "vent": (lo, hi) or None}. A valve
    that is not listed follows its schedule in ``valves`` (fixed)."""
    pitch_max: float | None = 25.0 * 3.141592653589793 / 180.0
    """Path constraint theta <= pitch_max [rad] (None: no limit)."""
    roll_max: float | None = None
    """Path constraint |phi| <= roll_max [rad]."""
    depth_min: float | None = None
    """Path constraint depth >= depth_min [m]."""
    final_depth_max: float | None = None
    """Terminal constraint: depth at the end of the horizon <= this [m]."""
    pitch_target: float = 20.0 * 3.141592653589793 / 180.0
    """Target of the pitch-tracking term [rad]."""
    pitch_tracking_from: float = 0.0
    """Time [s] from which pitch tracking counts."""
    weights: ObjectiveWeights = field(default_factory=ObjectiveWeights)
    after_horizon: str = "simulate"
    """``simulate``: the paper's rule, controls back to the schedule after the horizon, simulated
    to the stop depth after the solve. ``constrain``: that phase inside the NLP too (controls
    held, free final time until the stop depth, the same path constraints)."""
    after_intervals: int = 20
    """Intervals of the phase after the horizon (``constrain``)."""
    smoothing: Smoothing = field(default_factory=lambda: Smoothing(flood_port_dp=2000.0, tank_volume=2.0))
    """Smoothing widths in the NLP, wider than in simulation. Measured on the default rise
    (blow-only, N = 30): with the simulation's 0.02 m^3 tank-dry gate IPOPT never converged
    (tanks 2-5 go dry inside the horizon); with 2 m^3 it converged in 268 iterations at a
    500 Pa flood-port width and 154 at 2000 Pa, to the same optimum (re-simulation gap 0.016)."""
    solver: str = "ipopt"
    """``ipopt`` (MUMPS, METIS ordering) or ``fatrop``. On the default problem at N = 100,
    IPOPT 14.1 s and FATROP 19.3 s (README, Performance): with collocation FATROP's stages
    hold every collocation state. FATROP also does not detect infeasibility (the impossible
    manoeuvre ran over 30 min without an answer; IPOPT says ``infeasible``) and does not poll
    for Ctrl-C."""
    derivatives: str = "compiled"
    """How the NLP's functions are evaluated: ``compiled`` (the model's point function and its
    derivatives compiled to C once and cached, ``ocp/codegen.py``; with multiple shooting,
    whose implicit integrator is not compiled, ``mx``; without a C compiler ``sx``, and it says
    so), ``sx`` (expanded to CasADi's scalar graph) or ``mx`` (SX stage functions called from a
    matrix graph, no expansion). Measured on the default problem at N = 100: IPOPT 14.1 s
    compiled against 52.3 s with sx; FATROP 19.3 s against 59.0 s (README, Performance)."""
    max_iterations: int = 1000
    tolerance: float = 1e-6
    """Solver tolerance on the scaled KKT conditions. The coarser grids of the continuation
    (``coarse_intervals``) use at least 1e-4 (``solve.COARSE_TOLERANCE``): they only start the
    next grid."""
    max_wall_time: float = 600.0
    """Solver wall-time limit [s]."""
    scaling: bool = True
    """Scale states, controls and constraints by declared physical magnitudes."""
    solver_options: dict = field(default_factory=dict)
    """Extra options passed to the solver as they are (e.g. IPOPT's ``mu_init``)."""
    staged: str = "fallback"
    """How ``blow+vent`` without a warm start begins. ``fallback``: blow+vent directly from the
    feasibility point; only if that does not converge, blow-only first and blow+vent from its
    optimum. ``always``: blow-only first. ``never``: directly, nothing else. Measured (IPOPT,
    compiled): the direct solve reached the staged optimum at N = 10, 30, 50 and 100 in about
    half the iterations (N = 100: 14.5 s and 77 iterations against 26.9 s and 139). A
    prototype's direct blow+vent did not converge (ocp-lessons.md): that is what the fallback
    is for."""
    coarse_intervals: int = 10
    """Grid continuation: a solve on ``intervals`` of at least twice this many begins with the
    same problem on a coarser grid (this many times a power of 3, at most half as fine; that
    grid begins the same way), and starts from its optimum (the NLP's trajectory) with the
    warm-start options, then with the usual ones if that fails (0: off). N = 100 runs on 10,
    30, then 100 intervals; N = 30 and 50 on 10, then N. The coarser grids are solved to a
    looser tolerance (``tolerance``), since only their trajectory is used. If the coarser
    solve fails, or both starts from it do, the grid is solved cold, as without it; every pass
    is counted. Measured (default rise, IPOPT, compiled,
    one coarse grid of 10, the fine grid from the coarse re-simulation): N = 30 in 1.3 s against
    2.3 s, N = 50 in 2.0 s against 3.9 s, N = 100 in 3.4 s against 7.5 s (81 coarse + 26 fine
    iterations against 69), N = 200 in 7.1 s against 19.9 s; the same optimum to 1e-7. Coarse
    N = 5, 15 or 20 gave 2.9, 3.4 and 3.5 s at N = 100. Since then (solver built with the NLP):
    10, 30, 100 in 1.11-1.23 s against 1.29-1.37 s for 10, 100 (``solve.COARSENING``)."""
    quasi_static_shut_tanks: bool = True
    """Model the tanks whose valves stay shut as in equilibrium with the sea (no state) in the
    NLP; the re-simulation keeps the full model, and its gap measures the difference."""
    feasibility_pass: bool = True
    """Solve once with the controls frozen at the schedule, then free them from that point
    (ocp-lessons.md: what it took a prototype to converge)."""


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
    optimisation: Optimisation = field(default_factory=Optimisation)

    @property
    def is_free(self) -> bool:
        return isinstance(self.motion, FreeMotion)

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario as plain data (SI units, defaults filled in, vessel inlined):
        written to summary.json so that a result says exactly what produced it."""
        return asdict(self)

    def tank(self, name: str) -> TankParams:
        return next(t for t in self.tanks if t.name == name)
