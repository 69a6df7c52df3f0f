"""A robust plan: one valve schedule for several boats at once (``optimisation.robust``).

The NLP (``RobustNlp``, composed on the core as every ``Nlp`` is) has one phase of states,
path constraints and objective per case, coupled only by the shared controls; its objective
is the weighted mean of the cases' objectives, or (``worst``) the largest of them through an
epigraph variable, and the nominal case's regret may be bounded. It starts from the
nominal optimum, each case's states from that plan re-simulated on that case. The answer is
re-simulated on every case (its own boat, its faults from their times), beside the nominal
optimum on the same case: that table is what the robust plan buys (docs/solving.md, *Robust
plans*).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .. import interrupt
from ..metrics import Metrics, manoeuvre, solve_metrics
from ..model import tank_names
from ..progress import Reporter
from ..scenario.settings import Fault, Optimisation, Plant, Scenario
from ..simulate import SimulationResult, model_like, simulate, with_faults
from .answer import departures_of, finite, optimal_result, state_gap
from .cases import Case, build_cases
from .codegen import merged_info
from .core import Iterate
from .nlp import IPOPT_ROBUST, Nlp
from .phases import Phase
from .problem import ControlSchedule, Problem
from .result import OptimalResult, ResimGap
from .status import USABLE


#: What a robust plan's cases are ranked by, worst first: the RMS roll the objective weighs.
RANK_BY = "rms_roll_after_5s_window_deg"


@dataclass
class CaseOutcome:
    """One case of a robust plan: both plans re-simulated on its boat, and their metrics."""

    name: str
    weight: float
    """Its weight in the mean (``combine: mean``; equal under ``worst``)."""
    faults: tuple[Fault, ...]
    objective: float | None
    """Its objective at the robust answer, in the NLP (eq. 15 on its boat)."""
    robust_plan: SimulationResult
    nominal_plan: SimulationResult
    robust_metrics: Metrics
    nominal_metrics: Metrics
    gap: ResimGap
    """How the robust plan's re-simulation on this case departs from the NLP's case."""


@dataclass
class RobustOutcome:
    """What a robust solve adds to its result: each case, and the nominal optimum."""

    combine: str
    cases: list[CaseOutcome]
    nominal: OptimalResult
    """The nominal optimum (the scenario's own boat), the robust plan's start and its match."""
    decomposition: dict | None = None
    """How the decomposed solve went (``decomposed.py``: its outer iterations, their primal
    and dual residuals); None for the monolithic NLP."""

    def worst(self, metric: str, plan: str = "robust") -> float:
        """The largest value of a ``Metrics`` field over the cases, under the robust plan or
        the nominal one."""
        return max(float(getattr(getattr(c, f"{plan}_metrics"), metric)) for c in self.cases)

    def ranked(self, metric: str = RANK_BY) -> list[CaseOutcome]:
        """The cases worst first: by ``metric`` under the robust plan, largest first (a case
        without it last), then by name."""
        def key(c: CaseOutcome):
            v = getattr(c.robust_metrics, metric)
            return (v is None, -(v or 0.0), c.name)
        return sorted(self.cases, key=key)


class RobustNlp(Nlp):
    """The NLP of several boats (``cases.Case``) on shared controls: each case its own phase
    (its own initial state, states, path constraints and objective); the first case is the
    one ``phase``, ``states`` and ``set_initial_state`` speak of."""

    def __init__(self, scenario: Scenario, opt: Optimisation, standard, cases: list[Case],
                 **kwargs):
        self.cases = cases
        super().__init__(scenario, opt, standard, **kwargs)

    def _problem(self) -> Problem:
        return self.cases[0].prob

    def _refuse(self) -> None:
        super()._refuse()
        if self.opt.after_horizon == "constrain" or self.opt.solver == "fatrop":
            raise ValueError("a robust plan is one phase, solved by IPOPT")
        if self.prob.actuators:
            raise ValueError("free actuators are planned in one solve, not robust")

    def _controls(self):
        return [self.core.variable(self.prob.nz) for _ in range(self.opt.intervals)]

    def _stages(self):
        return ([self.h] * self.opt.intervals,
                self.cases[0].fixed_inputs(self.t_grid, self.opt.pitch_tracking_from))

    def _control_map(self, controls):
        return self.cases[0].control_map(self.t_grid, controls)

    def _other_cases(self, durations: list, controls) -> list[Phase]:
        out = []
        for i, c in enumerate(self.cases[1:], start=1):
            x0 = self._initial_state(f"x0.{i}", c.prob)
            out.append(self.transcription.transcribe(
                self.core, c.prob, x0, 0.0, durations, [self.h] * self.opt.intervals,
                controls, self.opt.pitch_tracking_from,
                stage_inputs=c.fixed_inputs(self.t_grid, self.opt.pitch_tracking_from),
                control_map=c.control_map(self.t_grid, controls)))
        return out

    def _declare_phases(self) -> None:
        super()._declare_phases()
        for p, c in zip(self.case_phases, self.cases):
            p.label = f" ({c.name})"

    def _combine(self):
        """The cases' objectives by their weighted mean, or (``worst``) the largest of them
        through an epigraph variable; with ``regret_max``, the nominal case's bounded by a
        parameter (unbounded until the nominal optimum is known, ``bound_regret``)."""
        rb, core = self.opt.robust, self.core
        self.epigraph, self._lifted = None, []
        if rb.combine == "worst":
            J = self._worst()
        else:
            J = sum(c.weight * Jc for c, Jc in zip(self.cases, self.case_J))
        self.has_regret = rb.regret_max is not None
        if self.has_regret:   # J_nominal <= (1 + r) J*_nominal
            p = core.parameter("regret")
            i = next(i for i, c in enumerate(self.cases) if c.nominal)
            core.constrain(self.case_J[i] <= p)
            core.parameters["regret"] = 1e20
        return J

    def _worst(self):
        core = self.core
        self.epigraph = core.variable()   # the largest case objective but the shared rate
        tie = 0
        for p in self.case_phases:
            # each interval's cost a variable: the epigraph rows then hold N + nx entries,
            # not every state of the case (which made their Jacobian 9x dearer)
            case_cost = p.prob.terminal_cost(p.X[-1])
            for q in p.stage_costs:
                v, cost = core.variable(), ca.dot(self.Wv, q)
                core.constrain(v == cost)
                self._lifted.append((v, cost))
                case_cost += v
            core.constrain(case_cost <= self.epigraph)
            tie += case_cost
        return (self.epigraph + self.opt.robust.tie_break * tie / len(self.cases)
                + self.opt.weights.rate * self.rate)

    def bound_regret(self, bound: float) -> None:
        """The nominal case's objective at most ``bound`` (``regret_max``)."""
        self.core.parameters["regret"] = bound

    def set_case_initial_states(self) -> None:
        for i, c in enumerate(self.cases):
            self.core.parameters["x0" if i == 0 else f"x0.{i}"] = c.prob.x0

    def set_guess(self, src, z_guess, case_sources: list | None = None) -> None:
        """``Nlp.set_guess``; under ``worst`` the lifted costs and the epigraph at the guess's
        costs and largest case objective."""
        super().set_guess(src, z_guess, case_sources)
        if self.epigraph is None:
            return
        core = self.core
        for v, expr in self._lifted:
            core.guess(v, float(core.at_guess(expr)))
        core.guess(self.epigraph, max(float(core.at_guess(Jc)) for Jc in self.case_J)
                   - float(core.at_guess(self.rate)) * self.opt.weights.rate)


def case_run(sc: Scenario, boat: Plant, commanded, like: SimulationResult | None = None
             ) -> SimulationResult:
    """A time table of commands (a plan) simulated on a case's boat, through its faults; on
    the model of the run ``like`` where the boat's has its equations (``model_like``: a
    case is simulated twice, and a robust plan has tens of cases)."""
    case_sc = sc.with_boat(boat)
    model = model_like(like, case_sc) if like is not None else None
    return simulate(case_sc, model,
                    controls=with_faults(commanded, boat.faults, tank_names(case_sc)[2]))


def solve_robust(scenario: Scenario, opt: Optimisation, nominal: OptimalResult,
                 report: Reporter) -> OptimalResult:
    """The robust plan of ``opt.robust``, from the nominal optimum ``nominal``; re-simulated
    on every case, with the nominal optimum beside it."""
    cases = build_cases(scenario, opt, nominal.nlp.prob)
    boats = [c.boat for c in opt.robust.cases]
    plan = ControlSchedule(nominal.nlp.prob, nominal.t_grid, nominal.Z)
    report.step(f"== the nominal optimum on each of {len(cases)} cases")
    nominal_runs = [nominal.resim if b == Plant() else case_run(scenario, b, plan,
                                                                 nominal.standard)
                    for b in boats]
    if interrupt.requested():
        raise interrupt.Interrupted(f"{interrupt.requested()} before the robust solve")

    report.step(f"== robust plan: {len(cases)} cases, combined by their {opt.robust.combine}")
    nlp = RobustNlp(scenario, opt, nominal.standard, cases, report=report, warm=True,
                    near=False, far_options=IPOPT_ROBUST)
    if nlp.has_regret and nominal.objective is not None:
        bound = (1.0 + opt.robust.regret_max) * nominal.objective
        nlp.bound_regret(bound)
        report.step(f"-- the nominal case's objective at most {bound:.6g} "
                    f"({opt.robust.regret_max:.0%} above the nominal optimum's)")
    nlp.set_guess(nominal.standard, nominal.Z, case_sources=nominal_runs)
    label = f"robust plan of {nlp.prob.nz} valves, {len(cases)} cases"
    t0, passes = time.perf_counter(), []
    sol = nlp.run(label)
    passes.append(sol.record("robust"))
    if sol.status not in (*USABLE, "interrupted"):   # the usual options, from the same start
        report.step(f"== the robust solve from the nominal optimum ended {sol.status}: again, "
                    "with the usual options")
        build_s = nlp.warm_solver(False)
        nlp.set_guess(nominal.standard, nominal.Z, case_sources=nominal_runs)
        sol = nlp.run(label)
        sol.wall_s += build_s
        passes.append(sol.record("robust, usual options"))
    res = answer_of_robust(scenario, opt, nlp, sol, passes, time.perf_counter() - t0, nominal)
    return _resimulate_cases(res, nlp, sol, cases, boats, nominal_runs, nominal, report)


def answer_of_robust(scenario, opt, nlp: Nlp, sol, passes, solve_s, nominal) -> OptimalResult:
    """The robust answer as a solve's result (its first case's states; a NaN iterate: the
    nominal plan); the nominal solve's passes, iterations and times come first."""
    res = optimal_result(scenario, opt, nlp, sol, passes, solve_s, nominal.standard, nominal.Z)
    res.iterations += nominal.iterations
    res.build_time += nominal.build_time
    res.solve_time += nominal.solve_time
    res.compile_info = merged_info([nominal.compile_info, res.compile_info])
    res.passes = [dict(p, stage=f"nominal, {p['stage']}" if p.get("stage") else "nominal")
                  for p in nominal.passes] + passes
    return res


def _resimulate_cases(res: OptimalResult, nlp: Nlp, sol: Iterate, cases: list[Case],
                      boats: list[Plant], nominal_runs: list, nominal: OptimalResult,
                      report: Reporter) -> OptimalResult:
    """The robust plan re-simulated on every case (``case_outcomes``)."""
    if res.status == "interrupted":
        interrupt.reset()   # the re-simulations of what there is run; a second signal stops them
    plan = ControlSchedule(nlp.prob, res.t_grid, res.Z)
    report.step(f"== the robust plan on each of {len(cases)} cases")
    finished = [Finished(nlp.states(sol, i), finite(sol.value(nlp.case_J[i])),
                         case_run(res.scenario, boat, plan, before), before)
                for i, (boat, before) in enumerate(zip(boats, nominal_runs))]
    if res.status == "interrupted":
        interrupt.reset()
    return case_outcomes(res, cases, finished, nominal)


@dataclass
class Finished:
    """A case at the robust answer: its NLP states at the nodes, its objective (``case_J``,
    with the shared rate term), and both plans re-simulated on its boat."""

    X: np.ndarray
    objective: float | None
    robust_plan: SimulationResult
    nominal_plan: SimulationResult
    broken: list = field(default_factory=list)
    """The hard bounds its NLP states break most (a plan that is not feasible), as text."""


def case_outcomes(res: OptimalResult, cases: list[Case], finished: list[Finished],
                  nominal: OptimalResult) -> OptimalResult:
    """Each case's outcome in the result; the first case's run is the result's own
    re-simulation, and a case that departs from the NLP makes the result ``inconsistent``."""
    st = res.settings
    outcomes, departs = [], []
    for case, f in zip(cases, finished):
        gap = state_gap(case.prob, res.t_grid, f.X, f.robust_plan)
        departs += [f"{case.name}: {d}" for d in departures_of(st, gap, f.robust_plan)]
        outcomes.append(CaseOutcome(
            name=case.name, weight=case.weight, faults=case.faults, objective=f.objective,
            robust_plan=f.robust_plan, nominal_plan=f.nominal_plan,
            robust_metrics=manoeuvre(f.robust_plan, st.horizon),
            nominal_metrics=manoeuvre(f.nominal_plan, st.horizon), gap=gap))
    first = outcomes[0]
    res.resim, res.gap = first.robust_plan, first.gap
    res.metrics = solve_metrics(first.robust_plan, res.standard, st)
    res.robust = RobustOutcome(st.robust.combine, outcomes, nominal)
    if res.status in USABLE and departs:
        res.status = "inconsistent"
        res.inconsistency = "; ".join(departs)
    return res
