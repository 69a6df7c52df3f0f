"""What a solve returns: the answer, its objective terms, its re-simulation gap, a re-plan.

Every number a user reads is a field of a small dataclass whose name carries its unit;
summary.json holds their serialisation (``output.py``). States and columns go by the names of
trajectory.csv (``roll_deg``, ``MBT3.blow``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import writers
from ..metrics import SolveMetrics
from ..scenario.settings import ObjectiveWeights, Optimisation, Scenario
from ..simulate import SimulationResult
from .diagnose import Diagnosis
from .core import Iterate
from .nlp import Nlp
from .status import EXIT_CODES, USABLE


@dataclass(frozen=True)
class ObjectiveTerms:
    """Each term of the objective at the answer, unweighted: the objective is the sum of each
    weight (``weights``, by the term's weight name) times its term."""

    roll_deg2: float
    """Mean square roll over the horizon [deg^2]."""
    pitch_tracking_deg2: float
    """Mean square pitch error around the target, from ``pitch_tracking_from`` [deg^2]."""
    effort: float
    """Mean square aperture of the free valves [-]."""
    rate_per_s2: float
    """Mean square rate of the free valves [1/s^2]."""
    final_depth_m: float
    """Depth at the end of the horizon [m]."""
    air_t: float
    """Air taken from the bottles over the horizon [t]."""
    weights: ObjectiveWeights
    actuator_effort: float = 0.0
    """Mean square deflection of the free actuators over their travel [-]."""
    actuator_rate: float = 0.0
    """Mean square rate of the free actuators over their rate limits [-]."""
    time_s: float = 0.0
    """Time to the stop depth, with the phase after the horizon in the NLP [s]; else 0."""

    #: The weight (``ObjectiveWeights`` field) of each term.
    WEIGHT_OF = {"roll_deg2": "roll", "pitch_tracking_deg2": "pitch_tracking",
                 "effort": "effort", "rate_per_s2": "rate", "final_depth_m": "final_depth",
                 "air_t": "air", "actuator_effort": "actuator_effort",
                 "actuator_rate": "actuator_rate", "time_s": "time"}

    def weighted_sum(self) -> float:
        return sum(getattr(self.weights, w) * getattr(self, t) for t, w in self.WEIGHT_OF.items())


@dataclass(frozen=True)
class ResimGap:
    """How far the re-simulation of the optimal controls departs from the NLP's trajectory at
    the grid's nodes: the largest difference in scaled units, and in physical ones."""

    max_scaled: float
    """The largest difference over the NLP's states, each divided by its magnitude [-]."""
    state: str
    """Where it is largest: the state's column name (``MBT5.tank_air_kg``, ``roll_deg``)."""
    time_s: float
    """... and when [s]."""
    max_abs_depth_m: float
    max_abs_roll_deg: float
    max_abs_pitch_deg: float


@dataclass
class OptimalResult(writers.Saveable):
    """A solve: status, the NLP's answer, and its re-simulation over the whole run."""

    scenario: Scenario
    settings: Optimisation
    status: str
    """One of ``status.STATUSES``: only ``converged`` is optimal."""
    solver_status: str
    """The solver's own return status (IPOPT's ``Solve_Succeeded``, ...)."""
    iterations: int
    build_time: float
    """Building the NLPs and solvers of every pass [s]."""
    solve_time: float
    """The solver calls of every pass [s]."""
    objective: float | None
    terms: ObjectiveTerms | None
    t_grid: np.ndarray
    """The control grid [s]."""
    X: np.ndarray
    """NLP states at the grid nodes (rows), SI units, in ``nlp.prob.state_names`` order."""
    Z: np.ndarray
    """Free controls per interval (rows), in ``control_names`` order."""
    control_names: list[str]
    standard: SimulationResult
    resim: SimulationResult | None = None
    """The re-simulation of the optimal controls over the whole run (the answer's only)."""
    gap: ResimGap | None = None
    metrics: SolveMetrics | None = None
    phase2: dict = field(default_factory=dict)
    """With ``after_horizon: constrain``: ``duration_s`` and ``final_time_s`` of that phase."""
    actuator_plan: tuple | None = None
    """With free actuators: (times [s], positions (one row per node, one column per
    actuator) [rad, rev/s], names): the plan at every node of every phase, linear between."""
    history: dict = field(default_factory=dict)
    """The answer's pass, iteration by iteration: ``iteration``, ``obj``, ``inf_pr``, ``inf_du``
    and ``mu`` (IPOPT's columns; empty for FATROP)."""
    passes: list = field(default_factory=list)
    """Every pass of the solve in the order they ran (``Iterate.record``)."""
    diagnosis: Diagnosis | None = None
    """Why a solve failed (``diagnose.py``); None when it converged."""
    inconsistency: str | None = None
    """With status ``inconsistent``: how the re-simulation departs from the NLP."""
    compile_info: dict = field(default_factory=dict)
    soft_violations: dict = field(default_factory=dict)
    """Each soft path constraint's largest violation in the answer: name -> (amount in its
    unit, time [s]); empty without soft constraints."""
    robust: object | None = None
    """A robust plan's cases and the nominal optimum (``robust.RobustOutcome``); None for the
    plan of the scenario's own boat."""
    nlp: Nlp | None = field(default=None, repr=False)
    """The built NLP, for a re-plan from a new state (``replan``)."""
    iterate: Iterate | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        return self.status == "converged"

    @property
    def exit_code(self) -> int:
        return EXIT_CODES[self.status]



    def value(self, name: str) -> np.ndarray:
        """A free control by name (one value per interval), or a column of the re-simulation
        (trajectory.csv's names and units: ``roll_deg``, ``MBT3.water_expelled_kg``)."""
        if name in self.control_names:
            return self.Z[:, self.control_names.index(name)]
        return self.resim[name]

    def sample(self, name: str, t) -> np.ndarray:
        """A column of the re-simulation interpolated at times t [s]."""
        return np.interp(t, self.resim.t, self.resim[name])

    def replan(self, *, roll: float = 0.0, depth: float = 0.0) -> "Replan":
        """Re-plan from this answer's initial state rolled by ``roll`` [rad] and deepened by
        ``depth`` [m]: what an on-board re-plan does when the boat is not where the plan
        began. The built NLP is solved again, warm-started from this answer (``Nlp.resolve``);
        nothing is re-simulated, to keep it fast (docs/performance.md, *Re-plans*)."""
        if self.nlp is None or self.iterate is None:
            raise ValueError("this result holds no built NLP to re-plan on")
        it = self.nlp.resolve(self.nlp.prob.offset_x0(roll, depth), self.iterate)
        usable = it.status in USABLE
        return Replan(status=it.status, iterations=it.iterations, wall_s=it.wall_s,
                      retried=it.retried, t_grid=self.t_grid, control_names=self.control_names,
                      Z=self.nlp.controls(it) if usable else None,
                      objective=float(it.value(self.nlp.J)) if usable else None)


@dataclass
class Replan:
    """A re-plan from a new initial state (``OptimalResult.replan``)."""

    status: str
    """As a solve's (``status.py``): only ``converged`` is optimal."""
    iterations: int
    """Solver iterations, a cold retry's included."""
    wall_s: float
    """Wall time of the solver call(s) [s]."""
    retried: str | None
    """The warm attempt's status when it failed and the re-plan ran again cold, else None."""
    t_grid: np.ndarray
    """The control grid [s]."""
    control_names: list[str]
    Z: np.ndarray | None
    """The free controls per interval (rows), in ``control_names`` order; None when the
    re-plan gave no usable answer."""
    objective: float | None

    @property
    def ok(self) -> bool:
        return self.status == "converged"
