"""Typed settings of a scenario: what the YAML file says, in SI units, validated.

Each setting is declared once, on its field (``declare.setting``): key, unit, default (SI),
range, choices and one-line doc. The loader, the command line and the tables of
docs/scenario.md are made from these declarations. Physical parameters live in the physics
modules' own dataclasses (``physics.tanks``); the keys of those that a scenario sets directly
(``Environment``, ``Smoothing``) are declared here, in ``DECLARED``.
"""
from __future__ import annotations

import bisect
import dataclasses
from dataclasses import asdict, dataclass, field
from typing import Any

from .. import units
from ..errors import ScenarioError
from ..physics.actuators import ActuatorLimits
from ..physics.hydrodynamics import CrossflowParams, HydroParams
from ..physics.propulsion import HANDEDNESS, PropellerParams
from ..physics.flooding import Flooding
from ..physics.tanks import Environment, Smoothing, TankParams, VentDischarge
from ..physics.vessel import VesselParams
from .declare import Key, declarations, setting
from .limits import NAMES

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

    depth: float = setting(key="initial.depth_m", unit="m", nonnegative=True,
                           doc="initial depth of the body origin")
    speed: float = setting(0.0, key="initial.speed_mps", unit="m/s", lo=-5.0, hi=20.0,
                           doc="initial surge speed u (v = w = p = q = r = 0)")
    roll: float = setting(0.0, key="initial.roll_deg", unit="deg", lo=-45.0, hi=45.0,
                          doc="initial roll φ (+ starboard down)")
    pitch: float = setting(0.0, key="initial.pitch_deg", unit="deg", lo=-45.0, hi=45.0,
                           doc="initial pitch θ (+ bow up)")
    heading: float = setting(0.0, key="initial.heading_deg", unit="deg", lo=-360.0, hi=360.0,
                             doc="initial heading ψ")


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

    depth: float | None = setting(None, key="depth_m", unit="m", nonnegative=True,
                                  optional=True, doc="stop when the body origin rises to this "
                                  "depth; above the initial depth (free motion)")


@dataclass(frozen=True)
class SimulationSettings:
    """How the forward simulation runs and samples."""

    duration: float = setting(60.0, key="duration_s", unit="s", positive=True,
                              doc="simulated time (the run may stop earlier, at a stop event)")
    output_step: float = setting(0.1, key="output_step_s", unit="s", positive=True,
                                 doc="sampling of trajectory.csv (table breakpoints are added); "
                                 "at most duration_s")
    relative_tolerance: float = setting(1e-8, key="relative_tolerance", positive=True, hi=1e-2,
                                        doc="CVODES relative tolerance (on the scaled state)")
    absolute_tolerance: float = setting(1e-10, key="absolute_tolerance", positive=True, hi=1e-2,
                                        doc="CVODES absolute tolerance (states scaled to about 1)")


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

    roll: float = setting(1.0, key="objective.roll", unit="1/deg²", nonnegative=True,
                          doc="weight of the mean square roll over the horizon, in deg²: "
                          "(1/T) ∫ (φ / 1°)² dt")
    pitch_tracking: float = setting(0.0, key="objective.pitch_tracking", unit="1/deg²",
                                    nonnegative=True, doc="weight of the mean square pitch "
                                    "error around pitch_target_deg, from pitch_tracking_from_s")
    final_depth: float = setting(0.0, key="objective.final_depth", unit="1/m", nonnegative=True,
                                 doc="weight of the depth at the end of the horizon (rise "
                                 "progress)")
    effort: float = setting(0.0, key="objective.effort", nonnegative=True,
                            doc="weight of the mean square aperture of the free valves")
    rate: float = setting(0.0, key="objective.rate", unit="s²", nonnegative=True,
                          doc="weight of the mean square valve rate: (1/T) Σ ((u_k − u_k−1)/h)² h")
    air: float = setting(0.0, key="objective.air", unit="1/t", nonnegative=True,
                         doc="weight of the air taken from the bottles over the horizon")
    actuator_effort: float = setting(0.0, key="objective.actuator_effort", nonnegative=True,
                                     doc="weight of the mean square deflection of the free "
                                     "actuators, each over the vessel's travel (δ/δ_max)²")
    actuator_rate: float = setting(0.0, key="objective.actuator_rate", nonnegative=True,
                                   doc="weight of the mean square rate of the free actuators, "
                                   "each over the vessel's rate limit (δ'/δ'_max)²")
    time: float = setting(0.0, key="objective.time", unit="1/s", nonnegative=True,
                          doc="weight of the time to the stop depth (`after_horizon: "
                          "constrain`)")


@dataclass(frozen=True)
class Optimisation:
    """The optimal-control problem and how it is transcribed and solved."""

    horizon: float = setting(30.0, key="horizon_s", unit="s", positive=True,
                             plausible=(2.0, None), implausible="seconds, not minutes?",
                             doc="control window [0, horizon] (the paper's 30 s)")
    intervals: int = setting(60, key="intervals", kind="integer", lo=2, hi=2000,
                             cli=("-N", "--intervals"),
                             doc="control intervals N on the horizon (piecewise-constant controls)")
    transcription: str = setting("collocation", key="transcription", kind="text",
                                 choices=TRANSCRIPTIONS, cli=("--transcription",),
                                 doc="how the problem becomes an NLP (docs/solving.md)")
    scheme: str = setting("radau", key="collocation.scheme", kind="text",
                          choices=COLLOCATION_SCHEMES, doc="collocation points (multiple "
                          "shooting uses them for its implicit step)")
    degree: int = setting(2, key="collocation.degree", kind="integer", lo=1, hi=9,
                          doc="collocation points per interval: 2 is as accurate as 3 on the "
                          "default 1 s grid, 1 is not (docs/solving.md)")
    shooting_steps: int = setting(1, key="shooting_steps", kind="integer", lo=1, hi=50,
                                  doc="implicit collocation steps inside each shooting interval")
    controls: str = setting("blow+vent", key="controls", kind="text", choices=CONTROL_SETS,
                            cli=("--controls",), doc="`blow` holds the vents of the free tanks "
                            "shut; `blow+vent` frees both")
    valves: dict = field(default_factory=dict)
    """Free valves: tank name -> {"blow": (lo, hi) or None, "vent": (lo, hi) or None}. A valve
    that is not listed follows its schedule in ``valves`` (fixed)."""
    actuators: dict = field(default_factory=dict)
    """Free actuators: name (``vessel.ACTUATOR_NAMES``) -> (lower, upper, rate) [rad, rad/s;
    rev/s, rev/s²]. The NLP holds each as a state whose rate is a piecewise-constant control
    within ±rate, so the planned angle is continuous and never swings faster than its gear;
    one that is not listed follows its schedule in ``actuators``."""
    pitch_max: float | None = setting(units.to_si(25.0, "deg"), key="constraints.pitch_max_deg",
                                      unit="deg", lo=0.0, hi=89.0, plausible=(2.0, None),
                                      implausible="degrees, not radians?",
                                      doc="path constraint θ ≤ limit")
    roll_max: float | None = setting(None, key="constraints.roll_max_deg", unit="deg",
                                     positive=True, hi=89.0, optional=True,
                                     plausible=(2.0, None), implausible="degrees, not radians?",
                                     doc="path constraint |φ| ≤ limit")
    back_off: float = setting(0.0, key="constraints.back_off_deg", unit="deg", nonnegative=True,
                              hi=5.0, doc="the NLP holds pitch and roll this far inside their "
                              "limits, which the re-simulation is judged by: the NLP's smoothed "
                              "model departs from the re-simulation by about 0.1° of pitch")
    depth_min: float | None = setting(None, key="constraints.depth_min_m", unit="m",
                                      optional=True, plausible=(1.0, None),
                                      implausible="a depth in metres below the surface, not "
                                      "a height?", doc="path constraint depth ≥ limit")
    depth_max: float | None = setting(None, key="constraints.depth_max_m", unit="m",
                                      optional=True, positive=True,
                                      doc="path constraint depth ≤ limit (a collapse or test "
                                      "depth)")
    soft: tuple = setting((), key="constraints.soft", kind="names", choices=NAMES,
                          doc="path constraints held soft: an exact L1 penalty on a "
                          "non-negative slack at each point instead of a hard limit, so the "
                          "NLP always has an answer (the least violating); summary.json gives "
                          "each one's largest violation")
    soft_weight: float = setting(100.0, key="constraints.soft_weight", unit="1/deg or 1/m",
                                 positive=True, doc="the penalty of a soft constraint per unit "
                                 "of violation (deg or m) at each point: above the constraint's "
                                 "multiplier, the hard answer wherever one exists")
    free_from: float = setting(0.0, key="free_from_s", unit="s", nonnegative=True,
                               doc="the plan acts from the first control node at or after this "
                               "time: before it the free valves follow their schedules and the "
                               "free actuators hold their start (a crew that has not yet "
                               "detected a casualty); within the horizon")
    final_depth_max: float | None = setting(None, key="constraints.final_depth_max_m", unit="m",
                                            optional=True, doc="terminal constraint: depth at "
                                            "the end of the horizon ≤ limit")
    pitch_target: float = setting(units.to_si(20.0, "deg"), key="objective.pitch_target_deg",
                                  unit="deg", lo=-45.0, hi=45.0,
                                  doc="target of the pitch-tracking term")
    pitch_tracking_from: float = setting(0.0, key="objective.pitch_tracking_from_s", unit="s",
                                         nonnegative=True,
                                         doc="time from which pitch tracking counts")
    weights: ObjectiveWeights = field(default_factory=ObjectiveWeights)
    after_horizon: str = setting("simulate", key="after_horizon", kind="text",
                                 choices=AFTER_HORIZON, cli=("--after-horizon",),
                                 doc="`simulate`: after the horizon the valves return to their "
                                 "schedules (the paper's rule), simulated to the stop depth after "
                                 "the solve; `constrain`: that phase in the NLP too (controls "
                                 "held, free final time, the same path constraints)")
    after_intervals: int = setting(20, key="after_intervals", kind="integer", lo=1, hi=2000,
                                   doc="intervals of the phase after the horizon (`constrain`)")
    smoothing: Smoothing = field(default_factory=lambda: Smoothing(flood_port_dp=2000.0, tank_volume=2.0))
    """Smoothing widths in the NLP, wider than in simulation (docs/solving.md, *Smoothing*)."""
    solver: str = setting("ipopt", key="solver.name", kind="text", choices=SOLVERS,
                          cli=("--solver",), doc="`ipopt` (MUMPS) or `fatrop`; FATROP cannot "
                          "say `infeasible` and does not stop on Ctrl-C until its pass ends")
    derivatives: str = setting("compiled", key="derivatives", kind="text", choices=DERIVATIVES,
                               cli=("--derivatives",),
                               doc="how the NLP's functions are evaluated: `compiled` (C, cached; "
                               "multiple shooting uses `mx`, no compiler falls back to `sx`), "
                               "`sx` or `mx` (docs/solving.md)")
    max_iterations: int = setting(1000, key="solver.max_iterations", kind="integer", lo=0,
                                  hi=1e6, cli=("--max-iter",), doc="solver iteration limit")
    tolerance: float = setting(1e-6, key="solver.tolerance", positive=True, hi=1.0,
                               doc="tolerance on the scaled KKT conditions (the coarser grids of "
                               "the continuation use at least 1e-4)")
    max_wall_time: float = setting(600.0, key="solver.max_wall_time_s", unit="s", positive=True,
                                   doc="solver wall-time limit, per pass")
    scaling: bool = setting(True, key="scaling", kind="bool",
                            doc="scale states and constraints by their physical magnitudes")
    solver_options: dict = field(default_factory=dict)
    """Extra options passed to the solver as they are (e.g. IPOPT's ``mu_init``)."""
    staged: str = setting("fallback", key="staged", kind="text", choices=STAGING,
                          booleans=("always", "never"),
                          doc="how `blow+vent` without a warm start begins: `fallback` directly, "
                          "blow-only first only if that fails; `always` (or `true`) blow-only "
                          "first; `never` (or `false`) directly, nothing else")
    coarse_intervals: int = setting(10, key="coarse_intervals", kind="integer", lo=0, hi=2000,
                                    doc="grid continuation: with intervals at least twice this, "
                                    "a coarser grid first (this many times a power of 3: N = 100 "
                                    "runs on 10, 30, then 100); 0: off, else at least 2")
    quasi_static_shut_tanks: bool = setting(True, key="quasi_static_shut_tanks", kind="bool",
                                            doc="in the NLP, tanks whose valves stay shut are "
                                            "in equilibrium with the sea (no states)")
    feasibility_pass: bool = setting(True, key="feasibility_pass", kind="bool",
                                     doc="solve first with the controls frozen at the "
                                     "schedule, then free them from that point")
    resim_depth_gap: float = setting(1.0, key="consistency.depth_gap_m", unit="m", positive=True,
                                     doc="a converged answer whose re-simulation departs from "
                                     "the NLP's depth by more than this at a node is "
                                     "`inconsistent`")
    resim_roll_gap: float = setting(units.to_si(0.5, "deg"), key="consistency.roll_gap_deg",
                                    unit="deg", positive=True, plausible=(0.05, None),
                                    implausible="degrees, not radians?", doc="... or from its roll by more "
                                    "than this")
    resim_pitch_gap: float = setting(units.to_si(1.0, "deg"), key="consistency.pitch_gap_deg",
                                     unit="deg", positive=True, plausible=(0.05, None),
                                     implausible="degrees, not radians?", doc="... or from its pitch by "
                                     "more than this")
    robust: Robust | None = None
    """A robust plan's cases (``optimisation.robust``); None: the plan of the scenario's own
    boat."""


VALVE_KINDS = ("blow", "vent")
FAILURES = ("shut", "open", "stuck")


@dataclass(frozen=True)
class Fault:
    """A valve that fails during the run: from ``at`` on it is shut, fully open, or stuck at
    the aperture it had at that moment, whatever it is commanded."""

    tank: str = setting(key="tank", kind="text", doc="the tank whose valve fails")
    valve: str = setting(key="valve", kind="text", choices=VALVE_KINDS, doc="which valve")
    fails: str = setting(key="fails", kind="text", choices=FAILURES,
                         doc="`shut` (aperture 0), `open` (1) or `stuck` (holds its aperture)")
    at: float = setting(0.0, key="at_s", unit="s", nonnegative=True,
                        doc="when it fails")

    @property
    def control(self) -> str:
        """The failed valve's control name (``MBT3.blow``)."""
        return f"{self.tank}.{self.valve}"

    def aperture(self, commanded: float, held: float) -> float:
        """The aperture the failed valve has when ``commanded`` is asked of it; ``held``: its
        aperture when it failed (``stuck``)."""
        return {"shut": 0.0, "open": 1.0, "stuck": held}[self.fails]


@dataclass(frozen=True)
class Disturbance:
    """An external force and moments on the hull (body axes: z down; a positive roll moment
    heels to starboard, a positive pitch moment raises the bow), constant on [start, end)."""

    heave_force: float = setting(0.0, key="heave_force_N", unit="N",
                                 doc="force along body z (down)")
    roll_moment: float = setting(0.0, key="roll_moment_Nm", unit="N·m",
                                 doc="moment about body x (positive: starboard down)")
    pitch_moment: float = setting(0.0, key="pitch_moment_Nm", unit="N·m",
                                  doc="moment about body y (positive: bow up)")
    start: float = setting(0.0, key="from_s", unit="s", nonnegative=True, doc="from")
    end: float = setting(float("inf"), key="to_s", unit="s", positive=True,
                         default_text="the end of the run", doc="until, above from_s")


@dataclass(frozen=True)
class Noise:
    """Gaussian measurement noise on what the controller reads of the plant (standard
    deviations), from a seeded generator: the same seed gives the same run."""

    roll: float = setting(0.0, key="roll_deg", unit="deg", nonnegative=True, hi=10.0,
                          doc="on the measured roll")
    pitch: float = setting(0.0, key="pitch_deg", unit="deg", nonnegative=True, hi=10.0,
                           doc="on the measured pitch")
    depth: float = setting(0.0, key="depth_m", unit="m", nonnegative=True, hi=10.0,
                           doc="on the measured depth")
    seed: int = setting(0, key="seed", kind="integer", lo=0, hi=1e9,
                        doc="seed of the generator")


@dataclass(frozen=True)
class Plant:
    """How the real boat differs from the controller's model (the scenario's own boat, from
    its own initial state, without faults or disturbances, unless given)."""

    vessel: VesselParams | None = None
    """The plant's hull (None: the scenario's)."""
    tanks: tuple[TankParams, ...] | None = None
    """The plant's tanks, the scenario's by name (None: the scenario's)."""
    motion: FreeMotion | None = None
    """The plant's initial state (None: the scenario's)."""
    faults: tuple[Fault, ...] = ()
    disturbances: tuple[Disturbance, ...] = ()
    noise: Noise = field(default_factory=Noise)

    @property
    def given(self) -> bool:
        """Whether the plant differs from the model at all (noise included)."""
        return self != Plant()


COMBINE = ("mean", "worst")


@dataclass(frozen=True)
class RobustCase:
    """One boat of a robust plan: the scenario's own, changed as a ``plant`` changes it (its
    vessel, its initial state, its faults)."""

    name: str
    """How tables and figures name it (``nominal``, ``MBT3.blow shut at 0 s``)."""
    boat: Plant = field(default_factory=Plant)
    """The changes (``Plant()``: the nominal boat)."""


#: How a robust plan is solved (``Robust.method``).
ROBUST_METHODS = ("auto", "decomposed", "monolithic")
#: From how many cases ``method: auto`` solves case by case (below, the monolithic NLP is as
#: fast: docs/performance.md, *Robust plans*).
DECOMPOSED_FROM = 3


@dataclass(frozen=True)
class Robust:
    """One valve schedule for several boats at once (``optimisation.robust``): each case has
    its own states and path constraints; the controls are shared."""

    cases: tuple[RobustCase, ...] = ()
    combine: str = setting("mean", key="combine", kind="text", choices=COMBINE,
                           doc="`mean`: the weighted mean of the cases' objectives; `worst`: "
                           "the largest of them (an epigraph variable)")
    weights: tuple[float, ...] = ()
    """The cases' weights for ``mean``, summing to 1 (equal unless given)."""
    tie_break: float = setting(0.1, key="tie_break", nonnegative=True, hi=1.0,
                               doc="with `worst`, the weight of the cases' mean objective "
                               "beside the largest: the cases that do not set the largest are "
                               "then made as good as they can be (0: the largest alone)")
    method: str = setting("auto", key="method", kind="text", choices=ROBUST_METHODS,
                          doc="`decomposed`: an SQP on the shared controls, each case's states "
                          "condensed on its own (on Dask workers from the command line); "
                          "`monolithic`: one NLP of every case, solved by IPOPT; `auto`: "
                          "decomposed from 3 cases, monolithic below (docs/solving.md)")
    regret_max: float | None = setting(None, key="nominal_regret_max", positive=True, hi=10.0,
                                       optional=True, doc="the `nominal` case's objective at "
                                       "most this fraction above the nominal optimum's (0.25: "
                                       "25 %), a constraint of the NLP")

    @property
    def decomposed(self) -> bool:
        """Whether the plan is solved case by case (``method``; ``auto``: from
        ``DECOMPOSED_FROM`` cases)."""
        if self.method == "auto":
            return len(self.cases) >= DECOMPOSED_FROM
        return self.method == "decomposed"


#: How a casualty is met after its detection (``Recovery.procedure``).
PROCEDURES = ("standard", "optimal")


@dataclass(frozen=True)
class Recovery:
    """How a casualty is met and when the boat counts as recovered (``recovery:``)."""

    detection_delay: float = setting(0.0, key="detection_delay_s", unit="s", nonnegative=True,
                                     plausible=(None, 120.0), implausible="seconds, not "
                                     "milliseconds?", doc="from the first casualty to the "
                                     "crew's first action; until then the valves stay shut and "
                                     "the boat holds its course (planes and rudder at 0, the "
                                     "shaft at the speed that holds the initial speed)")
    procedure: str = setting("standard", key="procedure", kind="text", choices=PROCEDURES,
                             doc="what `subopt simulate` flies from the detection on: "
                             "`standard`, the file's valve and actuator schedules, started "
                             "then; `optimal`, the plan `subopt solve` finds from then on "
                             "(the free valves and actuators, knowing the casualty, held soft "
                             "within the limits below)")
    depth_max: float = setting(0.0, key="depth_max_m", unit="m", positive=True, required=True,
                               doc="the collapse (or test) depth: a run that passes it is lost; "
                               "below the start")
    pitch_max: float | None = setting(units.to_si(30.0, "deg"), key="pitch_max_deg", unit="deg",
                                      positive=True, hi=89.0, optional=True,
                                      plausible=(2.0, None), implausible="degrees, not "
                                      "radians?", doc="the largest pitch either way, bow up or "
                                      "down, of a recovered run")
    stop_depth: float | None = setting(None, key="stop_depth_m", unit="m", nonnegative=True,
                                       optional=True, default_text="stop.depth_m",
                                       doc="the depth a recovered run reaches (it ends the run)")


MPC_SCHEMES = ("full", "rti")
MPC_HORIZONS = ("shrinking", "receding")
MPC_DELAYS = ("interval", "none")
RTI_QP_FORMS = ("auto", "condensed", "stagewise")


@dataclass(frozen=True)
class MpcSettings:
    """The closed loop (``subopt mpc``): how often and how the controller re-plans."""

    scheme: str = setting("full", key="scheme", kind="text", choices=MPC_SCHEMES, cli=("--scheme",),
                          doc="`full`: re-solved to tolerance each step; `rti`: one SQP step "
                          "(a real-time iteration)")
    interval: float | None = setting(None, key="interval_s", unit="s", positive=True,
                                     optional=True, default_text="the control interval",
                                     doc="time between re-plans: a whole number of the "
                                     "optimisation's control intervals")
    horizon: str = setting("shrinking", key="horizon", kind="text", choices=MPC_HORIZONS,
                           doc="`shrinking`: each plan to the end of the horizon; `receding`: "
                           "each plan window_s long")
    window: float | None = setting(None, key="window_s", unit="s", positive=True, optional=True,
                                   default_text="horizon_s",
                                   doc="length of a receding plan: a whole number of control "
                                   "intervals")
    knows_faults: bool = setting(True, key="knows_faults", kind="bool",
                                 doc="the controller's model learns of a fault when it happens")
    delay: str = setting("interval", key="delay", kind="text", choices=MPC_DELAYS,
                         doc="`interval`: a re-plan computed from the state measured at the "
                         "start of an interval applies from its end, the plant running on "
                         "under the plan in force meanwhile (a re-plan slower than the "
                         "interval is flagged late); `none`: it applies at once, as if it took "
                         "no time")
    rti_qp: str = setting("auto", key="rti_qp", kind="text", choices=RTI_QP_FORMS,
                          doc="the real-time iteration's QP: `condensed` (dense, in the controls; "
                          "fastest at short horizons), `stagewise` (on the nodes, its feedback "
                          "the predicted answer; linear in the horizon), `auto`: stagewise from "
                          "400 free controls on")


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
    plant: Plant = field(default_factory=Plant)
    """How the real boat differs from the model, for the closed loop (``subopt mpc``)."""
    mpc: MpcSettings = field(default_factory=MpcSettings)
    recovery: Recovery | None = None
    """How the casualties are met and judged (``recovery:``); None: no verdict."""
    casualties: tuple = ()
    """The casualties (``casualties.PlaneJam``, ``PropulsionLoss``, applied to ``actuators``;
    ``physics.flooding.Flooding``, a breach the model holds as a compartment)."""
    model_parameters: tuple[str, ...] = ()
    """Hydrodynamic force coefficients (``K_vw``) the model takes as constant inputs at the
    vessel's values instead of as numbers: cases that differ only in them share one model,
    one compiled library and one built NLP (a sweep sets them; no scenario key)."""
    warnings: tuple[str, ...] = field(default=(), compare=False)
    """What the file allows but a user should know before the run, one line each
    (``file:line: key: ...``): ``consistency.py``."""
    key_lines: dict = field(default_factory=dict, compare=False, repr=False)
    """The line of each key path in the file (``optimisation.horizon_s`` -> 38), for errors
    found after loading."""

    @property
    def is_free(self) -> bool:
        return isinstance(self.motion, FreeMotion)

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario as plain data (SI units, defaults filled in, vessel inlined):
        written to summary.json so that a result says exactly what produced it."""
        out = asdict(self)
        out.pop("warnings"), out.pop("key_lines")
        return out

    def with_boat(self, boat: Plant) -> Scenario:
        """This scenario on another boat: the vessel, tanks and initial state of ``boat``
        where it gives them (a plant, a robust case; its faults act on the valves, not here)."""
        changes = {k: v for k, v in (("vessel", boat.vessel), ("tanks", boat.tanks),
                                     ("motion", boat.motion)) if v is not None}
        return dataclasses.replace(self, **changes) if changes else self

    def error(self, key: str, message: str) -> ScenarioError:
        """A ScenarioError at a key of this scenario's file, found after loading."""
        return ScenarioError(message, self.source, self.key_lines.get(key), key)

    def tank(self, name: str) -> TankParams:
        return next(t for t in self.tanks if t.name == name)

    @property
    def floodings(self) -> tuple[Flooding, ...]:
        """The flooded compartments, in the order of ``casualty:``."""
        return tuple(c for c in self.casualties if isinstance(c, Flooding))


#: The keys of the physics layer's parameter sets that a scenario sets directly.
VENT_TARGETS = ("sea", "atmosphere")
#: The vent's discharge laws mu(Pi) (``physics.tanks.VentDischarge``).
VENT_MODELS = ("isentropic", "polynomial", "table")
#: The keys of each discharge law but its model: a key of another law is refused.
VENT_MODEL_KEYS = {"isentropic": ("coefficient",), "polynomial": ("coefficients",),
                   "table": ("pressure_ratio", "mu")}
DECLARED = {
    VentDischarge: {
        "model": Key("vent.discharge.model", "the vent's μ(Π) (paper eq. 8): `isentropic` "
                     "(μ = C_d ψ(Π)), `polynomial` (μ = Σ c_k Π^k, held at μ(Π_crit) "
                     "below the critical ratio) or `table` (linear in Π)", kind="text",
                     choices=VENT_MODELS),
        "coefficient": Key("vent.discharge.coefficient", "C_d of `isentropic` (docs/model.md)",
                           positive=True, hi=1.0),
        "polynomial": Key("vent.discharge.coefficients", "c_0, c_1, … of `polynomial`, "
                          "ascending powers", kind="numbers", size=20),
        "table_ratio": Key("vent.discharge.pressure_ratio", "Π of `table`: in [0, 1], "
                           "strictly increasing, at least 2", kind="numbers", size=200),
        "table_mu": Key("vent.discharge.mu", "μ of `table`, one per pressure_ratio, each ≥ 0",
                        kind="numbers", size=200),
    },
    VesselParams: {
        "mass": Key("hull.mass_kg", "m_0: the boat with its tanks at their initial state "
                    "(flooded)", unit="kg", positive=True),
        "centre_of_gravity": Key("hull.centre_of_gravity_m", "r_G at m_0, body axes",
                                 kind="vector", unit="m"),
        "centre_of_buoyancy": Key("hull.centre_of_buoyancy_m", "r_B (constant while submerged)",
                                  kind="vector", unit="m", default=(0.0, 0.0, 0.0)),
        "radii_of_gyration": Key("hull.radii_of_gyration_m", "(k_x, k_y, k_z) about r_G at m_0, "
                                 "each above 0", kind="vector", unit="m"),
        "displacement": Key("hull.displacement_m3", "∇: buoyancy ρ g ∇; the default is neutral "
                            "with the tanks flooded", unit="m³", positive=True, optional=True,
                            default=None, default_text="mass / ρ"),
        "diameter": Key("hull.diameter_m", "the hull's largest diameter: the tanks, their "
                        "bottles and the centres of gravity and buoyancy must lie in a "
                        "cylinder of it and the hull's length, which must hold ∇",
                        unit="m", positive=True, optional=True, default=None,
                        default_text="crossflow section's larger side"),
    },
    HydroParams: {
        "length": Key("hull.length_m", "reference length L of the prime system", unit="m",
                      positive=True),
        "resistance": Key("hydrodynamics.resistance_coefficient", "C_d0: X = −(ρ/2) L² C_d0 "
                          "u|u|; multiplied by coefficient_scale", nonnegative=True,
                          required=True),
    },
    CrossflowParams: {
        "drag_coefficient_y": Key("hydrodynamics.crossflow.drag_coefficient_y", "C_Dy of the "
                                  "strips (NPS)", nonnegative=True),
        "drag_coefficient_z": Key("hydrodynamics.crossflow.drag_coefficient_z", "C_Dz of the "
                                  "strips (NPS)", nonnegative=True),
        "height": Key("hydrodynamics.crossflow.height_m", "section height of every strip",
                      unit="m", positive=True),
        "breadth": Key("hydrodynamics.crossflow.breadth_m", "section breadth of every strip",
                       unit="m", positive=True),
        "x_aft": Key("hydrodynamics.crossflow.x_aft_m", "body x of the strips' aft end",
                     unit="m", optional=True, default=None, default_text="−L/2"),
        "x_fwd": Key("hydrodynamics.crossflow.x_fwd_m", "body x of the strips' forward end, "
                     "above x_aft_m", unit="m", optional=True, default=None, default_text="L/2"),
        "strips": Key("hydrodynamics.crossflow.strips", "strips along the hull", kind="integer",
                      lo=1, hi=200),
    },
    ActuatorLimits: {
        "plane_travel": Key("actuator_limits.plane_travel_deg", "largest |δs|, |δb| (SOLAS "
                            "II-1 Reg. 29.3.2, GL submersibles: 35°)", unit="deg", positive=True,
                            hi=90.0),
        "plane_rate": Key("actuator_limits.plane_rate_deg_s", "largest plane rate (the same "
                          "rule: 65° in 28 s)", unit="deg/s", positive=True),
        "rudder_travel": Key("actuator_limits.rudder_travel_deg", "largest |δr| (SOLAS: 35°)",
                             unit="deg", positive=True, hi=90.0),
        "rudder_rate": Key("actuator_limits.rudder_rate_deg_s", "largest rudder rate (SOLAS: "
                           "65° in 28 s)", unit="deg/s", positive=True),
        "shaft_speed": Key("actuator_limits.propeller_rpm", "largest shaft speed (placeholder: "
                           "150 rpm)", unit="rpm", positive=True, hi=600.0),
        "shaft_rate": Key("actuator_limits.propeller_rate_rpm_s", "largest rate of the shaft "
                          "speed (placeholder: 5 rpm/s)", unit="rpm/s", positive=True),
    },
    PropellerParams: {
        "diameter": Key("propeller.diameter_m", "D", unit="m", positive=True),
        "kt": Key("propeller.kt", "K_T(J) = a_0 + a_1 J + a_2 J²", kind="numbers"),
        "kq": Key("propeller.kq", "K_Q(J) = a_0 + a_1 J + a_2 J²", kind="numbers"),
        "thrust_deduction": Key("propeller.thrust_deduction", "t: the hull gets (1 − t) T",
                                lo=0.0, hi=0.5),
        "wake_fraction": Key("propeller.wake_fraction", "w_t: J = u (1 − w_t) / (n D)", lo=0.0,
                             hi=0.5),
        "handedness": Key("propeller.handedness", "`left` (roll moment +Q: starboard down), "
                          "`right` (−Q) or `none`", kind="text", choices=HANDEDNESS),
    },
    TankParams: {
        "centroid": Key("centroid_m", "centroid of the tank volume, body axes (x forward, "
                        "y starboard, z down)", kind="vector", unit="m"),
        "volume": Key("volume_m3", "tank volume", unit="m³", positive=True),
        "height": Key("height_m", "tank height (a prismatic tank)", unit="m", positive=True),
        "initial_air_volume": Key("initial_air_volume_m3", "air pocket at t = 0, in equilibrium "
                                  "with the sea; less than the volume", unit="m³", positive=True),
        "minimum_air_volume": Key("minimum_air_volume_m3", "the vent cannot take the pocket "
                                  "below this; less than the initial pocket", unit="m³",
                                  positive=True, optional=True, default=None,
                                  default_text="min(0.1, half the initial pocket)"),
        "flood_port_area": Key("flood_port.area_m2", "flood port area A_h", unit="m²",
                               positive=True),
        "flood_port_effective_area": Key("flood_port.effective_area_coefficient", "C_h: a "
                                         "grating passes less than its area", positive=True,
                                         hi=1.0, default=1.0),
        "flood_port_loss": Key("flood_port.loss_coefficient", "lumped loss ζ_h",
                               nonnegative=True, default=0.0),
        "flood_port_position": Key("flood_port.position_m", "position of the port", kind="vector",
                                   unit="m", optional=True, default_text="bottom centre"),
        "vent_area": Key("vent.area_m2", "vent pipe section A_v", unit="m²", positive=True),
        "vent_to": Key("vent.discharges_to", "`sea` (at the vent's depth) or `atmosphere`",
                       kind="text", choices=VENT_TARGETS, default="sea"),
        "vent_position": Key("vent.position_m", "position of the vent outlet", kind="vector",
                             unit="m", optional=True, default_text="top centre"),
        "bottle_volume": Key("bottle.volume_m3", "HP air bottle volume", unit="m³", positive=True),
        "bottle_pressure": Key("bottle.pressure_bar", "initial bottle pressure; above the tank "
                               "pressure at the start", unit="bar", positive=True),
        "bottle_temperature": Key("bottle.temperature_K", "initial bottle temperature", unit="K",
                                  positive=True, lo=200.0, hi=400.0),
        "blow_throat_area": Key("blow_valve.throat_area_m2", "throat area at full aperture",
                                unit="m²", positive=True),
        "blow_discharge_coefficient": Key("blow_valve.discharge_coefficient", "discharge "
                                          "coefficient of the blow valve", positive=True, hi=1.0),
    },
    Flooding: {
        "centroid": Key("compartment.centroid_m", "centroid of the flooded compartment, body "
                        "axes; inside the hull", kind="vector", unit="m"),
        "volume": Key("compartment.volume_m3", "its floodable volume", unit="m³",
                      positive=True),
        "height": Key("compartment.height_m", "its height (a prismatic compartment: the water "
                      "stands height × water / volume deep)", unit="m", positive=True),
        "air_pressure": Key("compartment.air_pressure_bar", "its air at the start, trapped "
                            "and compressed as the water rises", unit="bar", positive=True,
                            hi=10.0, optional=True, default=None,
                            default_text="atmospheric_pressure_bar"),
        "breach_position": Key("breach.position_m", "where the breach opens, body axes: on "
                               "the hull, within the compartment's height", kind="vector",
                               unit="m"),
        "breach_area": Key("breach.area_m2", "the hole's area (0: no breach)", unit="m²",
                           nonnegative=True, hi=10.0),
        "discharge_coefficient": Key("breach.discharge_coefficient", "C_d of the hole as an "
                                     "orifice (sharp-edged: about 0.6)", positive=True, hi=1.0,
                                     default=0.6),
        "at": Key("at_s", "when the breach opens", unit="s", nonnegative=True, default=0.0),
    },
    Environment: {
        "sea_density": Key("sea_density_kg_m3", "sea water density ρ", unit="kg/m³",
                           lo=900.0, hi=1100.0),
        "gravity": Key("gravity_m_s2", "acceleration of gravity g", unit="m/s²", lo=9.7, hi=9.9),
        "atmospheric_pressure": Key("atmospheric_pressure_bar", "pressure at the sea surface",
                                    unit="bar", lo=0.5, hi=1.5),
        "water_temperature": Key("water_temperature_K", "sea temperature; the tank air is "
                                 "isothermal at it", unit="K", lo=268.0, hi=313.0),
    },
    Smoothing: {
        "flood_port_dp": Key("flood_port_dp_pa", "width of the flood port's signed square root "
                             "and of the blow-through gate (50 Pa: 5 mm of water head)",
                             unit="Pa", positive=True),
        "nozzle_ratio": Key("nozzle_ratio", "width, in pressure ratio, of the choked/subsonic "
                            "switch and of the zero-flow limit of the nozzles", positive=True,
                            hi=0.1),
        "tank_volume": Key("tank_volume_m3", "width of the tank-dry and tank-full gates",
                           unit="m³", positive=True),
        "bottle_mass": Key("bottle_mass_kg", "width of the bottle-empty limit", unit="kg",
                           positive=True),
    },
}


def keys_of(cls) -> dict[str, Key]:
    """Field name -> Key of a settings dataclass, or of a physics one in ``DECLARED``."""
    return declarations(cls, DECLARED.get(cls))


#: The Optimisation fields that ``solve`` and ``compare`` take from the command line, by flag.
OPTIONS_ON_THE_COMMAND_LINE = {name: k.cli for name, k in keys_of(Optimisation).items() if k.cli}

