"""The answer of an NLP read and checked: its objective terms and solver history, its
re-simulation over the whole run, the gap between the two in physical units, and the
``inconsistent`` verdict when that gap exceeds the scenario's tolerances
(``optimisation.consistency``)."""
from __future__ import annotations

import numpy as np

from .. import interrupt, units
from ..metrics import solve_metrics
from ..model import column_of
from ..progress import Reporter
from ..scenario.settings import Optimisation, Scenario
from ..simulate import model_like, simulate
from .diagnose import diagnose
from .core import Iterate
from .nlp import Nlp
from .problem import (DEPTH, INTEGRAL_TERMS, PITCH, ROLL, ControlSchedule, Problem,
                      planned_scenario)
from .result import ObjectiveTerms, OptimalResult, ResimGap
from .status import USABLE


def optimal_result(scenario: Scenario, opt: Optimisation, nlp: Nlp, sol: Iterate, passes: list,
                   solve_time: float, standard, fallback_Z: np.ndarray) -> OptimalResult:
    """The NLP's answer as a solve's result, before its re-simulation: its states and
    controls (``fallback_Z`` where the iterate is NaN), objective and terms, the solver's
    history, and a diagnosis unless it converged."""
    X, Z = nlp.states(sol), nlp.controls(sol)
    phase2 = {}
    if nlp.T2 is not None:
        d2 = float(sol.value(nlp.T2))
        phase2 = {"duration_s": d2, "final_time_s": opt.horizon + d2}
    res = OptimalResult(
        scenario=scenario, settings=opt, status=sol.status,
        solver_status=str(sol.stats.get("return_status")),
        iterations=sum(p["iterations"] for p in passes),
        build_time=nlp.build_s, solve_time=solve_time, objective=finite(sol.value(nlp.J)),
        terms=objective_terms(nlp.prob, opt, nlp, sol, X), t_grid=nlp.t_grid, X=X,
        Z=np.where(np.isfinite(Z), Z, fallback_Z), control_names=[c.name for c in nlp.prob.free],
        standard=standard, phase2=phase2, passes=passes, history=history(sol.stats))
    if nlp.prob.actuators:
        t, D = nlp.actuator_plan(sol)
        res.actuator_plan = (t, D, [a.name for a in nlp.prob.actuators])
    res.compile_info, res.nlp, res.iterate = nlp.compile_info, nlp, sol
    res.soft_violations = nlp.soft_violations(sol)
    if sol.status != "converged":
        res.diagnosis = diagnose(nlp, sol)
    return res


def resimulate(res: OptimalResult, report: Reporter) -> OptimalResult:
    """The answer's optimal controls re-simulated over the whole run (the simulation's tight
    tolerances and smoothing, every tank dynamic), and what is measured on that: the gap to the
    NLP's trajectory and the manoeuvre metrics. Only the answer is re-simulated: the passes
    before it start each other from their NLP trajectories."""
    if res.status == "interrupted":
        interrupt.reset()   # the re-simulation of what there is runs; a second signal stops it
    flown = flown_scenario(res)
    res.resim = simulate(flown, model_like(res.standard, flown),
                         controls=ControlSchedule(res.nlp.prob, res.t_grid, res.Z),
                         report=report, label="re-simulation of the answer")
    if res.status == "interrupted":
        interrupt.reset()
    res.gap = resim_gap(res.nlp.prob, res)
    st = res.settings
    res.metrics = solve_metrics(res.resim, res.standard, st)
    departs = departures(res)
    if res.status in USABLE and departs:
        res.status = "inconsistent"
        res.inconsistency = "; ".join(departs)
    return res


def flown_scenario(res: OptimalResult) -> Scenario:
    """The scenario as the answer flies it: its free actuators on their planned schedules
    (``problem.planned_scenario``), the scenario itself without."""
    if res.actuator_plan is None:
        return res.scenario
    t, D, _ = res.actuator_plan
    ok = np.isfinite(D).all(axis=1) & np.isfinite(t)
    return planned_scenario(res.scenario, res.nlp.prob, t[ok], D[ok])


def departures(res: OptimalResult) -> list[str]:
    """How the re-simulation of the answer departs from the NLP beyond the scenario's
    tolerances (``optimisation.consistency``), in physical units; empty if it does not."""
    return departures_of(res.settings, res.gap, res.resim)


def departures_of(st: Optimisation, g: ResimGap, resim) -> list[str]:
    """``departures`` of one re-simulation ``resim`` and its gap ``g`` to the NLP."""
    out = []
    if resim.status not in ("completed", "stopped"):
        out.append(f"the re-simulation {resim.status}: {resim.message}")
    if resim.t[-1] < st.horizon - 1e-9:
        out.append(f"the re-simulation ends at {resim.t[-1]:g} s, before the horizon")
    deg = units.rad_to_deg
    for value, limit, what in ((g.max_abs_depth_m, st.resim_depth_gap, "m of depth"),
                               (g.max_abs_roll_deg, deg(st.resim_roll_gap), "deg of roll"),
                               (g.max_abs_pitch_deg, deg(st.resim_pitch_gap), "deg of pitch")):
        if not value <= limit:   # NaN departs too
            out.append(f"{value:.3g} {what} off the NLP (tolerance {limit:g})")
    return out


def history(stats: dict) -> dict:
    """The solver's iterations of the answer's pass: objective, primal and dual
    infeasibility and barrier parameter, one entry per iteration (IPOPT's log, as lists)."""
    its = stats.get("iterations", {})
    out = {k: list(map(float, its[k])) for k in ("obj", "inf_pr", "inf_du", "mu") if k in its}
    if out:
        out = {"iteration": list(range(len(next(iter(out.values()))))), **out}
    return out


def finite(v) -> float | None:
    v = float(v)
    return v if np.isfinite(v) else None


def objective_terms(prob: Problem, opt: Optimisation, nlp: Nlp, sol, X) -> ObjectiveTerms:
    """Each objective term, unweighted, at the solution."""
    whole = nlp.phase.integral + (0 if nlp.T2 is None else nlp.phases[1].integral)
    integral = dict(zip(INTEGRAL_TERMS, np.array(sol.value(whole)).ravel()))
    return ObjectiveTerms(
        actuator_effort=float(integral["actuator_effort"]),
        actuator_rate=float(integral["actuator_rate"]),
        time_s=0.0 if nlp.T2 is None else opt.horizon + float(sol.value(nlp.T2)),
        roll_deg2=float(integral["roll"]), pitch_tracking_deg2=float(integral["pitch_tracking"]),
        effort=float(integral["effort"]), rate_per_s2=float(sol.value(nlp.rate)),
        final_depth_m=float(prob.terms["final_depth"](X[-1])),
        air_t=float(prob.terms["air"](X[-1])), weights=opt.weights)


def resim_gap(prob: Problem, res: OptimalResult) -> ResimGap:
    """Largest difference between the NLP states at the nodes and the re-simulation."""
    return state_gap(prob, res.t_grid, res.X, res.resim)


def state_gap(prob: Problem, t_grid: np.ndarray, X: np.ndarray, resim) -> ResimGap:
    """``resim_gap`` of the NLP states ``X`` (rows: the nodes of ``t_grid``) of ``prob``."""
    xs = resim.states_at(prob.state_names, t_grid)
    d = np.abs(xs - X) / prob.x_scale
    i, k = np.unravel_index(np.argmax(d), d.shape)

    def largest(state: str) -> float:
        j = prob.index(state)
        return float(np.max(np.abs(xs[:, j] - X[:, j])) * column_of(state)[1])
    return ResimGap(max_scaled=float(d.max()), state=column_of(prob.state_names[k])[0],
                    time_s=float(t_grid[i]), max_abs_depth_m=largest(DEPTH),
                    max_abs_roll_deg=largest(ROLL), max_abs_pitch_deg=largest(PITCH))
