"""One case on a worker: its scenario, the job run on it, its row of results.

What a worker builds once (``_BUILT``, per worker process, kept across its cases):

* the nominal optimum: the base scenario solved as ``subopt solve`` solves it (the plan that
  ``evaluate`` and ``mpc`` apply, and the start of every re-plan);
* the template NLP: that optimum's NLP on a moving window, its stages and path limits as
  parameters (``ocp.window.WindowNlp``, as the closed loop's), whose model takes the varied
  coefficients and the shut tanks' air as inputs (``Scenario.model_parameters``). A case that
  poses the base's NLP up to its parameters (``ocp.problem.same_problem``) is solved on it:
  its initial state, stage inputs, bounds, path limits and fault set as numbers,
  warm-started from the nominal optimum. No model, NLP or C library is built for it.

Every case starts from the same point (the nominal optimum, never the previous case's answer),
so its result does not depend on which worker ran it or in which order: the same sweep gives
the same ``cases.csv`` on one worker or many.
"""
from __future__ import annotations

import dataclasses
import hashlib
import os
import socket
import time
import warnings

import numpy as np

from ..closedloop.loop import run_closed_loop
from ..compare import compare
from ..errors import EXIT_FAILED, SuboptError
from ..metrics import CASE_METRICS, Metrics, manoeuvre, pitch_limit_met
from ..ocp.answer import departures_of, finite, state_gap
from ..ocp.window import WindowNlp, stage_schedules
from ..model import build_model, renumbered, same_equations, tank_names
from ..ocp.problem import (ControlSchedule, Problem, free_controls, interval_at, problem_on,
                           same_problem)
from ..ocp.solve import solve
from ..ocp.status import EXIT_CODES, USABLE
from ..scenario.limits import path_table
from ..scenario.settings import Fault, Scenario
from ..simulate import scheduled_controls, simulate, with_faults
from .spec import Case, Sweep

#: The metrics of every row (``Metrics`` fields, the names of ``solve``'s summary.json).
METRICS = ("max_abs_roll_window_deg", "rms_roll_after_5s_window_deg", "max_pitch_window_deg",
           "max_abs_roll_deg", "max_pitch_deg", "time_to_stop_depth_s", "final_depth_m",
           "depth_at_horizon_m", "air_used_kg")

#: A row's status when its worker died twice while running it, or when the job raised.
DIED, ERROR = "died", "error"

_BUILT: dict = {}
"""What this worker process built: the nominal optimum and the template NLP, by sweep."""


@dataclasses.dataclass
class Plan:
    """A fixed plan to evaluate: the free controls on their grid (a results folder's
    controls.csv, read on the client)."""

    t_grid: np.ndarray
    Z: np.ndarray
    names: list[str]


def row_of(case: Case, status: str = ERROR, message: str = "") -> dict:
    """A row's head: the case (id, key, job, values, fault) and its status, failed until the
    job says otherwise."""
    return {"case": case.id, "key": case.key, "job": case.job, **case.values,
            "fault": case.fault_text, "status": status, "exit_code": EXIT_FAILED,
            "message": message}


def run_case(sweep: Sweep, case: Case, plan: Plan | None = None,
             keep_trajectory: bool = False) -> tuple[dict, dict | None]:
    """The case's row, and its run's trajectory if asked (time, roll, pitch, depth); never
    raises (an exception is the row's status ``error`` and its message). ``plan``: the plan
    of ``evaluate`` when it is not the nominal optimum."""
    t0 = time.perf_counter()
    row = row_of(case)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")   # the case's scenario warnings: the base's, once
            sc = sweep.scenario(case)
            row.update(JOBS[case.job](sweep, sc, case, plan))
    except SuboptError as exc:
        row.update(status=ERROR, exit_code=exc.exit_code, message=str(exc))
    except Exception as exc:   # noqa: BLE001 - a case's failure is its row, never the sweep's
        row.update(status=ERROR, exit_code=EXIT_FAILED, message=f"{type(exc).__name__}: {exc}")
    run = row.pop("_run", None)
    row["wall_s"] = time.perf_counter() - t0
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    trajectory = None
    if keep_trajectory and run is not None:
        trajectory = {"t_s": run.t, **{k: run[k] for k in ("roll_deg", "pitch_deg", "depth_m")}}
    return row, trajectory


# -- what a worker builds once ---------------------------------------------------------------

def _sweep_key(sweep: Sweep) -> str:
    return hashlib.sha256(repr((str(sweep.scenario_path), sweep.parameters,
                                sweep.doc.data)).encode()).hexdigest()[:16]


def nominal(sweep: Sweep):
    """The base scenario's optimum (with the sweep's model inputs), solved once per worker."""
    key = ("nominal", _sweep_key(sweep))
    if key not in _BUILT:
        t0 = time.perf_counter()
        res = solve(sweep.model_base, quiet=True)
        _BUILT[key] = (res, time.perf_counter() - t0)
    return _BUILT[key][0]


def _setup_s(sweep: Sweep) -> float:
    """What this worker has spent building the nominal optimum and the template [s]."""
    k = _sweep_key(sweep)
    return sum(_BUILT[(what, k)][1] for what in ("nominal", "template")
               if (what, k) in _BUILT)


class Template:
    """The nominal optimum's NLP with its stages as parameters, and the optimum's primal and
    dual values: each case with its structure is solved on it."""

    def __init__(self, sweep: Sweep, res):
        t0 = time.perf_counter()
        sc, opt = res.scenario, res.settings
        self.nlp = WindowNlp(sc, opt, res.standard, warm=True, near=True,
                             limits_as_parameters=True)
        self.prob = self.nlp.prob
        self.start = None
        """The nominal optimum's primal and dual values, every case's start; None when the
        nominal did not converge (each case then starts from its own scheduled run)."""
        if self.nlp.takes_answer_of(res.nlp) and res.status in USABLE:
            self.start = res.nlp.answer(res.iterate)
        self.Z = np.array(res.Z, dtype=float)
        self.build_s = time.perf_counter() - t0

    def problem_of(self, sc: Scenario) -> Problem | None:
        """The case's problem on this NLP: its numbers (start, schedules, inputs) in the
        template's equations, if it poses the base's NLP up to its parameters and its start is
        inside the template's bounds; else None."""
        return problem_on(self.prob, sc) if same_problem(sc, self.prob.scenario) else None


def template(sweep: Sweep) -> Template:
    key = ("template", _sweep_key(sweep))
    if key not in _BUILT:
        res = nominal(sweep)
        tpl = Template(sweep, res)
        _BUILT[key] = (tpl, tpl.build_s)
    return _BUILT[key][0]


# -- the jobs ---------------------------------------------------------------------------------

def _metrics(m: Metrics, sc: Scenario | None = None) -> dict:
    """The row's metrics; with the scenario, whether its pitch limit held on the horizon
    (``metrics.pitch_limit_met``, as ``subopt solve`` says it)."""
    out = {k: getattr(m, k) for k in METRICS}
    met = None if sc is None else pitch_limit_met(m, sc.optimisation)
    if met is not None:
        out["pitch_limit_met"] = met
    return out


def _simulation_row(res, sc: Scenario) -> dict:
    ended = res.status in ("completed", "stopped")   # a stop event is the run's normal end
    horizon = sc.optimisation.horizon if sc.optimisation.valves else None
    return {"status": res.status, "exit_code": res.exit_code,
            "message": "" if ended else res.message, "_run": res,
            **_metrics(manoeuvre(res, horizon), sc if horizon is not None else None)}


def _simulate(sweep: Sweep, sc: Scenario, case: Case, plan) -> dict:
    """The case's own schedules, with its fault."""
    return _simulation_row(simulate(sc, _sim_model(sweep, sc),
                                    controls=_faulted(sc, scheduled_controls(sc))), sc)


def _evaluate(sweep: Sweep, sc: Scenario, case: Case, plan: Plan | None) -> dict:
    """A fixed plan (the nominal optimum, or a results folder's) applied to the case, with its
    fault: what the plan does when the boat is not the one it was made for."""
    if plan is None:
        res = nominal(sweep)
        if res.status not in USABLE:
            raise SuboptError(f"the nominal optimum (the plan to evaluate) ended {res.status}: "
                              f"no plan to evaluate ({sweep.base.source})")
        plan = Plan(res.t_grid, res.Z, res.control_names)
    res = simulate(sc, _sim_model(sweep, sc),
                   controls=_faulted(sc, PlanControls(sc, plan, tank_names(sc)[2])))
    return _simulation_row(res, sc)


def _faulted(sc: Scenario, commanded):
    """The commanded apertures as the case's failed valves deliver them."""
    return with_faults(commanded, sc.plant.faults, tank_names(sc)[2])


def _sim_model(sweep: Sweep, sc: Scenario):
    """The base scenario's simulation model renumbered for the case when it has its
    equations (built once per worker), else None (``simulate`` builds the case's)."""
    key = ("sim_model", _sweep_key(sweep))
    if key not in _BUILT:
        _BUILT[key] = build_model(sweep.model_base)
    return renumbered(_BUILT[key], sc) if same_equations(sc, sweep.model_base) else None


class PlanControls:
    """A plan's free controls on its grid, the case's schedules elsewhere: (t, side) -> u."""

    def __init__(self, sc: Scenario, plan: Plan, names: list[str]):
        self.schedules, self.plan = scheduled_controls(sc), plan
        self.index = [names.index(n) for n in plan.names]
        self.breakpoints = tuple(plan.t_grid) + self.schedules.breakpoints

    def __call__(self, t: float, side: str = "right") -> np.ndarray:
        u = self.schedules(t, side)
        k = interval_at(self.plan.t_grid, t, side)
        if k is not None:
            u[self.index] = self.plan.Z[k]
        return u


def _solve(sweep: Sweep, sc: Scenario, case: Case, plan) -> dict:
    """The case re-planned for its own boat, its fault known from its time on: on the
    template when it fits, else on an NLP of its own; re-simulated with its fault."""
    t0 = time.perf_counter()
    opt = sc.optimisation
    setup = _setup_s(sweep)
    tpl = template(sweep)
    setup = _setup_s(sweep) - setup
    t0 += setup
    prob = tpl.problem_of(sc)
    reused = prob is not None
    if reused:
        nlp, start = tpl.nlp, tpl.start
    else:   # other equations: an NLP of its own, from its own run (deterministic, not kept)
        nlp = WindowNlp(sc, opt, simulate(sc), limits_as_parameters=True)
        prob, start = nlp.prob, None
    build_s = time.perf_counter() - t0
    it, tries = _plan_case(nlp, prob, sc, tpl, start)
    X, Z = nlp.states(it), nlp.controls(it)
    Z = np.where(np.isfinite(Z), Z, tpl.Z)
    resim = simulate(sc, _sim_model(sweep, sc),
                     controls=_faulted(sc, ControlSchedule(prob, nlp.t_grid, Z)))
    status = it.status
    gap = state_gap(prob, nlp.t_grid, X, resim)
    departs = departures_of(opt, gap, resim) if status in USABLE else []
    if departs:
        status = "inconsistent"
    return {"status": status, "exit_code": EXIT_CODES.get(status, EXIT_FAILED),
            "message": "; ".join(departs) or ("" if status in USABLE else
                                              f"IPOPT: {it.stats.get('return_status')}"),
            "objective": finite(it.value(nlp.J)) if status != "invalid_number" else None,
            "iterations": it.iterations, "tries": tries, "reused_build": reused,
            "setup_s": setup, "build_s": build_s, "solve_s": it.wall_s,
            "gap_roll_deg": gap.max_abs_roll_deg, "gap_depth_m": gap.max_abs_depth_m,
            "_run": resim,
            **_metrics(manoeuvre(resim, opt.horizon), sc)}


def _plan_case(nlp: WindowNlp, prob: Problem, sc: Scenario, tpl: Template, start):
    """Solve the case on ``nlp``: its stages and fault as parameters; from ``start`` (the
    nominal optimum's primal and dual values) with the warm-start options, and if that fails
    (or without a start) from the case's scheduled controls with the usual ones."""
    faults = sc.plant.faults
    _set_case(nlp, prob, sc, faults, held=_held(faults, tpl))
    tries = 0
    if start is not None:
        tries += 1
        if not (nlp.warm and nlp.near):
            nlp.warm_solver(True, near=True)
        nlp.start(*start)
        it = nlp.run("sweep case, from the nominal optimum")
        if it.status in USABLE:
            return it, tries
        first = it
    else:
        first = None
    tries += 1
    nlp.warm_solver(False)
    nlp.set_guess(simulate(sc, controls=_faulted(sc, scheduled_controls(sc))),
                  nlp.scheduled_guess())
    it = nlp.run("sweep case, cold")
    if first is not None:
        it.wall_s += first.wall_s
        it.iterations += first.iterations
    nlp.warm_solver(True, near=True)   # the template's options for the next case
    return it, tries


def _held(faults: tuple[Fault, ...], tpl: Template) -> dict[str, float]:
    """What a stuck valve holds in a plan made knowing it sticks: the nominal plan's aperture
    (or the schedule's) where it fails; the plan is then free only where the valve is."""
    out = {}
    names = [c.name for c in tpl.prob.free]
    for f in faults:
        if f.fails != "stuck":
            continue
        k = min(int(round(f.at / (tpl.nlp.t_grid[1] - tpl.nlp.t_grid[0]))), len(tpl.Z) - 1)
        if f.control in names:
            out[f.control] = float(tpl.Z[k, names.index(f.control)])
        else:
            j = tpl.prob.model.control_names.index(f.control)
            out[f.control] = float(tpl.prob.fixed_controls(f.at)[j])
    return out


def _set_case(nlp: WindowNlp, prob: Problem, sc: Scenario, faults,
              held: dict[str, float]) -> None:
    """The case's numbers in a moving NLP: initial state, stage inputs from its own schedules
    (coefficients and shut tanks' air among them), and its faults from the grid node nearest
    their time (a free valve by its bounds, a scheduled one in its stage inputs)."""
    times = nlp.t_grid[:-1]
    N = len(times)
    h = np.diff(nlp.t_grid)
    uf, w, on = stage_schedules(prob, times, sc.optimisation.pitch_tracking_from)
    # the case's own bounds of the free valves (the template's controls, by name)
    own = {c.name: (c.lower, c.upper) for c in free_controls(sc, sc.optimisation)}
    names = [c.name for c in prob.free]
    lo = np.array([[own[n][0]] * N for n in names], dtype=float).reshape(len(names), N)
    hi = np.array([[own[n][1]] * N for n in names], dtype=float).reshape(len(names), N)
    for f in faults:
        k = min(int(round(f.at / h[0])), N)
        nlp.hold(f, f.aperture(0.0, held.get(f.control, 0.0)), np.arange(k, N), uf, lo, hi)
    nlp.set_stages(h, uf, w, on, nlp.relaxation())
    nlp.set_bounds(lo, hi)
    nlp.set_path_limits([p.held for p in path_table(sc.optimisation)])
    nlp.set_initial_state(prob.x0)


def _compare(sweep: Sweep, sc: Scenario, case: Case, plan) -> dict:
    """standard, blow-only and blow+vent on the case (its fault is not modelled by compare:
    refused at load). The row's metrics are blow+vent's; each run's own are prefixed."""
    cmp = compare(sc, quiet=True)
    both = cmp.both if cmp.both is not None else cmp.blow
    row = {"status": both.status, "exit_code": cmp.exit_code,
           "message": "" if both.ok else f"blow+vent ended {both.status}",
           "objective": both.objective, "iterations": both.iterations,
           "solve_s": both.solve_time, "_run": both.resim, **_metrics(both.metrics.optimal, sc)}
    runs = (("standard", cmp.blow.metrics.standard), ("blow_only", cmp.blow.metrics.optimal),
            ("blow_vent", both.metrics.optimal))
    for name, m in runs:
        row.update({f"{name}.{k}": getattr(m, k) for k in CASE_METRICS})
    return row


def _mpc(sweep: Sweep, sc: Scenario, case: Case, plan) -> dict:
    """The closed loop of the base scenario on the case's boat as its plant (its vessel,
    initial state and fault), from the nominal optimum. The row's metrics are the closed
    loop's; the open-loop plan's on the same plant are prefixed ``open_loop.``."""
    base = sweep.model_base
    plant = dataclasses.replace(base.plant, vessel=sc.vessel, tanks=sc.tanks, motion=sc.motion,
                                faults=sc.plant.faults)
    out = run_closed_loop(dataclasses.replace(base, plant=plant), plan=nominal(sweep))
    row = {"status": out.status, "exit_code": out.exit_code, "message": out.message,
           "iterations": sum(s.iterations for s in out.steps),
           "solve_s": sum(s.wall_s for s in out.steps), "_run": out.closed}
    if "closed_loop" in out.metrics:
        row.update(_metrics(out.metrics["closed_loop"], sc))
        row.update({f"open_loop.{k}": getattr(out.metrics["open_loop"], k)
                    for k in CASE_METRICS})
    return row


JOBS = {"simulate": _simulate, "evaluate": _evaluate, "solve": _solve, "compare": _compare,
        "mpc": _mpc}


