"""The controller of a closed loop: the scenario's optimisation re-solved from the measured state
every interval, on a moving window of the NLP built once.

The NLP is the scenario's own on a moving window (``ocp.window.WindowNlp``), whose stages are
parameters, so each re-plan sets numbers and re-uses the built solver:

* ``shrinking`` (the default): the window is the rest of the horizon. The grid stays the
  optimisation's; the intervals already past get a duration of 0 (they carry the measured
  state unchanged and add nothing to the objective) and their controls are held at what was
  applied, so the rate penalty sees the step from the last applied aperture. The previous
  answer is already on this grid: it is the warm start, multipliers included.
* ``receding``: the window is ``window_s`` long from now; the stages' schedules are taken at
  their times from now, and the previous answer, shifted by one interval, is the warm start.
  The window is cut at the end of the horizon (its intervals past it get no duration and no
  path constraint): past it the valves follow their schedules, which no plan can change.

The measured start and the past are not path-constrained (the plant may already be past the
pitch limit: a plan must still exist). A fault the controller knows of (``knows_faults``) fixes
its valve from the fault's time: a free one by its bounds, a scheduled one in its stage
parameters. A re-plan that fails is not applied: the previous plan, one interval on, is.
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from ..ocp.core import PointIterate
from ..ocp.nlp import IPOPT_NEAR
from ..ocp.window import WindowNlp
from ..ocp.problem import ControlSchedule, shut_tanks, free_controls
from ..ocp.result import OptimalResult
from ..ocp.status import USABLE
from ..ocp.warmstart import WarmStart
from ..progress import QUIET, Reporter
from ..scenario.limits import path_table
from ..scenario.settings import Fault, Scenario
from ..simulate import Trajectory

#: IPOPT's options for a re-plan: those of a start near the answer (``IPOPT_NEAR``), with the
#: constraints' multipliers starting at zero instead of IPOPT's least-squares estimate, which
#: the measured state's jump makes poor: on the mismatch scenario 252 iterations in all against
#: 299, p95 latency 0.42 s against 0.61 (docs/performance.md, *Closed loop*).
REPLAN_IPOPT = {**IPOPT_NEAR, "constr_mult_init_max": 0.0}

@dataclass
class Step:
    """One re-plan of the closed loop (a row of steps.csv)."""

    t_s: float
    status: str
    """The re-plan's status (``ocp.status``)."""
    iterations: int
    wall_s: float
    """Latency: from the measurement to the controls to apply [s]."""
    fallback: bool
    """The re-plan failed, and the previous plan (one interval on) was applied."""
    objective: float | None = None
    prepare_s: float = 0.0
    """RTI: the preparation before the measurement (linearisation at the shifted guess) [s];
    not part of the latency."""
    reanchored: bool = False
    """RTI: after a failed step, the preparation re-solved the window to tolerance first."""
    late: bool = False
    """With the delay (``mpc.delay: interval``): the re-plan took longer than the interval, so
    on board it would not have been ready when it was applied."""
    violations: dict = field(default_factory=dict)
    """The plan's largest violation of each soft path constraint, in its unit (name ->
    amount): what the re-plan could not hold."""


def controller_settings(sc: Scenario, soft: bool = True):
    """The optimisation the controller re-solves: the scenario's, on a receding window if
    asked, with every tank a fault touches dynamic (a valve that fails open in a shut tank),
    and (``soft``) every path constraint soft: the measured state may leave no plan within
    the limits (near the end of a shrinking window, after a fault), and a re-plan must still
    give the least violating one rather than fail (docs/solving.md, *The closed loop*)."""
    opt, mpc = sc.optimisation, sc.mpc
    if soft and opt.solver == "ipopt":
        opt = dataclasses.replace(opt, soft=tuple(pl.name for pl in path_table(opt)))
    h = opt.horizon / opt.intervals
    if mpc.horizon == "receding":
        window = mpc.window or opt.horizon
        opt = dataclasses.replace(opt, horizon=window, intervals=int(round(window / h)))
    touched = {f.tank for f in sc.plant.faults}
    if touched & set(shut_tanks(sc, opt, free_controls(sc, opt))):
        opt = dataclasses.replace(opt, quasi_static_shut_tanks=False)
    return opt


class Controller:
    """Re-plans from a measured state (``step``), warm-started from its previous answer."""

    def __init__(self, sc: Scenario, plan: OptimalResult, report: Reporter = QUIET,
                 soft: bool = True):
        """``soft``: the path constraints soft in every re-plan (``controller_settings``)."""
        self.scenario, self.plan = sc, plan
        opt0 = sc.optimisation
        self.h = opt0.horizon / opt0.intervals
        self.m = int(round((sc.mpc.interval or self.h) / self.h))
        """Control intervals per re-plan."""
        self.receding = sc.mpc.horizon == "receding"
        self.held_intervals = self.m if sc.mpc.delay == "interval" else 0
        """Control intervals held at the plan in force while a re-plan is computed (the
        delay, ``mpc.delay``)."""
        self.opt = controller_settings(sc, soft)
        self.nlp = nlp = WindowNlp(sc, self.opt, plan.standard, report=report, warm=True,
                                   near=True, near_options=REPLAN_IPOPT)
        self.prob = nlp.prob
        self.names = list(self.prob.state_names)
        if not self.receding and nlp.takes_answer_of(plan.nlp):
            # the plan is this NLP's answer: its primal and dual values
            self.w, self.lam = plan.nlp.answer(plan.iterate)
            self.Z = np.array(plan.Z, dtype=float)
        else:
            start = WarmStart.from_result(plan)
            self.Z = start.controls_on(nlp.t_grid, self.prob.free, nlp.scheduled_guess())
            nlp.set_guess(plan.resim, self.Z)
            self.w, self.lam = nlp.core.guess_vector(), None
        self.t_start = 0.0
        """The start of the window the answer ``w``, ``Z`` is on (receding) [s]."""

    # -- the window ---------------------------------------------------------------------
    def window_times(self, t: float) -> np.ndarray:
        """The start of each interval of the window at time t [s]."""
        grid = self.nlp.t_grid[:-1]
        return grid + t if self.receding else grid

    def past(self, t: float) -> int:
        """Intervals of the (shrinking) grid already past at time t."""
        return 0 if self.receding else int(round(t / self.h))

    def parameters(self, t: float, faults: list[Fault], held: dict[str, float]) -> None:
        """The window's stage parameters and bounds at time t, with the known faults."""
        nlp = self.nlp
        times = self.window_times(t)
        N = len(times)
        k = self.past(t)
        h = np.full(N, self.h)
        h[:k] = 0.0
        beyond = times >= self.scenario.optimisation.horizon - 1e-9   # receding: cut at the end
        h[beyond] = 0.0
        uf, w, on = nlp.scheduled_stages(times)
        lo, hi = nlp.lo_free.copy(), nlp.hi_free.copy()
        # the past, as applied; with the delay, the interval computed over too: the plan in
        # force runs it while this one is computed, so this plan governs from its end
        fixed = min(k + self.held_intervals, N)
        lo[:, :fixed] = hi[:, :fixed] = self.Z[:fixed].T
        for f in faults:   # a failed valve delivers its fault, whatever was commanded
            after = np.flatnonzero((times >= f.at - 1e-9) & (np.arange(N) >= k))
            if after.size:
                nlp.hold(f, f.aperture(0.0, held.get(f.control, 0.0)), after, uf, lo, hi)
        now = 0.0 if self.receding else t   # the window's own clock
        end = self.scenario.optimisation.horizon - (t if self.receding else 0.0)
        free_from = now + self.held_intervals * self.h   # before it, no plan can change a thing
        nlp.set_stages(h, uf, w, on, nlp.relaxation(free_from, end))
        nlp.set_bounds(lo, hi)

    def shift(self, t: float) -> None:
        """Receding: the previous answer moved to the window that starts at t (the guess)."""
        if not self.receding or t == self.t_start:
            return
        nlp, s = self.nlp, int(round((t - self.t_start) / self.h))
        tr = nlp.trajectory(PointIterate(nlp.core, self.w))
        moved = Trajectory(t=tr.t - (t - self.t_start), x=tr.x, names=tr.names)
        Z = np.vstack([self.Z[s:], np.repeat(self.Z[-1:], min(s, len(self.Z)), axis=0)])
        nlp.set_guess(moved, Z)
        self.w = nlp.core.guess_vector()
        self.lam = None
        self.Z, self.t_start = Z, t

    # -- a re-plan ----------------------------------------------------------------------
    def step(self, t: float, x_measured: np.ndarray, faults: list[Fault],
             held: dict[str, float]) -> Step:
        """Re-plan at time t from the measured NLP states (``names``), with the faults known
        by then; the plan to apply is ``command()``."""
        t0 = time.perf_counter()
        self.shift(t)
        self.parameters(t, faults, held)
        nlp = self.nlp
        nlp.set_initial_state(x_measured)
        nlp.start(self.w, self.lam)
        it = nlp.run(f"re-plan at t = {t:g} s")
        usable = it.status in USABLE
        if usable:
            self.w, self.lam = nlp.answer(it)
            self.Z = nlp.controls(it)
        wall_s = time.perf_counter() - t0   # the latency: the controls are ready; what follows
        # is what the step reports of itself
        violations = ({name: v.amount for name, v in nlp.soft_violations(it).items()}
                      if usable else {})
        return Step(t_s=t, status=it.status, iterations=it.iterations, wall_s=wall_s,
                    fallback=not usable, objective=float(it.value(nlp.J)) if usable else None,
                    violations=violations)

    def command(self) -> ControlSchedule:
        """The current plan as a time table on the plant's clock."""
        grid = self.nlp.t_grid + (self.t_start if self.receding else 0.0)
        return ControlSchedule(self.prob, grid, self.Z)

    def applied(self, t: float) -> np.ndarray:
        """The free controls the current plan applies over [t, t + interval): one row per
        control interval."""
        k = int(round((t - (self.t_start if self.receding else 0.0)) / self.h))
        return self.Z[k:k + self.m]
