"""Solve the problem: the staged passes, the warm start, the answer and its re-simulation.

``nlp.py`` assembles the NLP; this module drives it (a coarse grid first, the feasibility
pass, blow-only before blow+vent when blow+vent alone fails, a warm start from an earlier
result), reads the answer, re-simulates the optimal controls over the whole run and measures
the manoeuvre (docs/solving.md). Statuses and exit codes: ``status.py``; what is returned:
``result.py``.
"""
from __future__ import annotations

import dataclasses
import time
import warnings
from typing import Callable

from .. import interrupt
from ..errors import ScenarioWarning
from ..scenario.settings import Optimisation, Scenario
from ..simulate import SimulationResult, simulate
from ..scenario.limits import path_table
from .answer import optimal_result, resimulate
from .codegen import merged_info
from .diagnose import limit_conflicts
from .problem import ControlSchedule, check_against_standard
from .result import OptimalResult, Replan
from .decomposed import decomposes, solve_decomposed
from .robust import solve_robust
from .status import EXIT_CODES, STATUSES, USABLE, map_status
from .nlp import Nlp
from .warmstart import WarmStart
from ..model import renumbered
from ..progress import QUIET, Reporter

__all__ = ["EXIT_CODES", "STATUSES", "map_status", "solve", "solve_from", "OptimalResult", "Replan",
           "ControlSchedule", "WarmStart"]


def solve(scenario: Scenario, settings: Optimisation | None = None, *, quiet: bool = False,
          verbose: bool = False, warm_start: WarmStart | None = None,
          standard: SimulationResult | None = None, log=print,
          report: Reporter | None = None, engine=None) -> OptimalResult:
    """Build and solve the optimal-control problem of the scenario, and re-simulate the answer.

    ``settings`` replaces the scenario's optimisation section; ``warm_start`` starts from an
    earlier answer (``WarmStart.from_result``, ``WarmStart.from_folder``) instead of the
    feasibility pass; ``standard``: the scenario's own simulation, if it was already run.
    Progress (``progress.py``): none if ``quiet``, a live line per pass by default, every step
    and the solver's own log (through ``log``) if ``verbose``; or the given ``report``.
    ``engine``: where a decomposed robust plan's cases run (``decomposed.LocalEngine``, this
    process, by default; ``sweep.robust.DaskEngine``: Dask workers).
    """
    opt = settings or scenario.optimisation
    if warm_start is not None and not isinstance(warm_start, WarmStart):
        raise TypeError(f"warm_start: expected a WarmStart (WarmStart.from_result(result) or "
                        f"WarmStart.from_folder(folder, scenario)), got {type(warm_start).__name__}")
    with interrupt.handle_signals():   # a signal stops the run between passes (and IPOPT in one)
        report = report or Reporter.of(quiet, verbose, log)
        if opt.robust is None:
            res = resimulate(_solve(scenario, opt, report, warm_start, standard), report)
            return name_conflicts(res, report)
        if opt.solver == "fatrop" or opt.after_horizon == "constrain":
            raise scenario.error("optimisation.robust", "a robust plan is one phase solved by "
                                 "IPOPT: expected solver ipopt and after_horizon simulate")
        # a robust plan starts from the nominal optimum, and is measured against it
        nominal_opt = dataclasses.replace(opt, robust=None)
        nominal = resimulate(_solve(scenario, nominal_opt, report, warm_start, standard), report)
        if decomposes(opt):
            return solve_decomposed(scenario, opt, nominal, report, engine)
        return solve_robust(scenario, opt, nominal, report)


#: The statuses whose diagnosis looks for the user's limits that make the problem infeasible,
#: and the iterations that search may take (the soft problem always has an answer; the default
#: rise with an impossible pitch limit finds it in about 110).
CONFLICTS_SOUGHT = ("infeasible", "limit")
CONFLICT_SEARCH_ITERATIONS = 500


def name_conflicts(res: OptimalResult, report: Reporter) -> OptimalResult:
    """An infeasible (or unfinished) solve with hard path constraints, solved again with every
    path constraint soft (``constraints.soft``): the limits its least violating plan passes
    are named first in the diagnosis, with where and by how much, since they, not the
    dynamics' defects the last iterate shows, are what the user can change."""
    if res.status not in CONFLICTS_SOUGHT or res.diagnosis is None or interrupt.requested():
        return res
    opt = res.settings
    table = path_table(opt)
    if not table or all(pl.soft for pl in table):
        return res
    report.step(f"== the solve ended {res.status}: again with every path constraint soft, "
                "to find the limits no plan can hold")
    soft = dataclasses.replace(opt, soft=tuple(pl.name for pl in table), solver="ipopt",
                               max_iterations=CONFLICT_SEARCH_ITERATIONS)
    try:
        probe = _solve(res.scenario, soft, report, None, res.standard)
    except interrupt.Interrupted:
        return res
    res.passes = res.passes + [dict(p, stage="diagnosis: every path constraint soft")
                               for p in probe.passes]
    if probe.status in USABLE:
        conflicts = limit_conflicts(table, probe.soft_violations)
        res.diagnosis = dataclasses.replace(res.diagnosis, conflicts=conflicts)
    return res


def _stop_if_asked(where: str) -> None:
    if interrupt.requested():   # nothing to keep yet
        raise interrupt.Interrupted(f"{interrupt.requested()} {where}")


#: Grid continuation: the grids are coarse_intervals times a power of this, each at most half
#: the next (N = 100: 10, 30, 100; N = 50: 10, 50). docs/performance.md, *Grid continuation*.
COARSENING = 3

#: The coarser grids of the continuation are solved to this tolerance (or the user's, if
#: looser): only their trajectory is used, as the next grid's start.
COARSE_TOLERANCE = 1e-4


def _solve(scenario, opt, report, warm_start, standard) -> OptimalResult:
    """Grid continuation (``opt.coarse_intervals``): a coarser grid first (itself started the
    same way), then this grid from its optimum (``_from_result``); this grid cold if either
    fails."""
    standard = standard or simulate(scenario, report=report, label="the scenario's own run")
    _stop_if_asked("during the standard simulation")
    for w in check_against_standard(scenario, standard, opt):
        warnings.warn(w, ScenarioWarning, stacklevel=3)
    args = (report, standard)
    nc, N = opt.coarse_intervals, opt.intervals
    if warm_start is not None or not nc or N < 2 * nc:
        return _solve_grid(scenario, opt, warm_start, *args)
    n_start = nc   # the finest of nc, 3 nc, 9 nc ... that is at most half of N
    while 2 * COARSENING * n_start <= N:
        n_start *= COARSENING
    label = f"coarse grid, N = {n_start}"
    report.step(f"== {label}: the start of N = {N}")
    # the phase after the horizon (after_horizon: constrain) coarsened in proportion: with
    # its fine 20 intervals the whole rise took 498 iterations, with 7 389
    coarse_opt = dataclasses.replace(opt, intervals=n_start,
                                     tolerance=max(opt.tolerance, COARSE_TOLERANCE),
                                     after_intervals=max(2, round(opt.after_intervals
                                                                  * n_start / N)))
    coarse = _solve(scenario, coarse_opt, report, None, standard)
    runs = [(coarse, label)]
    if coarse.status == "interrupted":
        return _combined(coarse, runs)
    if coarse.status in USABLE:
        report.step(f"== N = {N}, from the coarse optimum")
        fine = _from_result(scenario, opt, WarmStart.from_result(coarse, near=True), *args)
        if fine.status in (*USABLE, "interrupted"):
            return _combined(fine, runs + [(fine, None)])
        runs.append((fine, "from the coarse grid"))
        why = f"N = {N} from the coarse optimum ended {fine.status}"
    else:
        why = f"the coarse grid ended {coarse.status}"
    report.step(f"== {why}: N = {N} cold")
    res = _solve_grid(scenario, opt, None, *args)
    return _combined(res, runs + [(res, None)])


def _solve_grid(scenario, opt, warm_start, report, standard) -> OptimalResult:
    """One grid: from a warm start (``_from_result``), or, for blow+vent, directly or staged
    from blow-only (``opt.staged``)."""
    args = (report, standard)
    if warm_start is not None:
        return _from_result(scenario, opt, warm_start, *args)
    begins = opt.controls == "blow+vent"
    if begins and opt.staged == "always":
        return _staged(scenario, opt, *args)
    res = _solve_once(scenario, opt, None, *args)
    if begins and opt.staged == "fallback" and res.status not in (*USABLE, "interrupted"):
        report.step(f"== blow+vent directly ended {res.status}: again, from the blow-only optimum")
        return _staged(scenario, opt, *args, direct=res)
    return res


def _staged(scenario, opt, report, standard,
            direct: OptimalResult | None = None) -> OptimalResult:
    """Blow-only first, then blow+vent from its optimum. ``direct``: the failed direct
    attempt, counted in the answer."""
    before = [(direct, "blow+vent directly")] if direct is not None else []
    args = (report, standard)
    report.step("== stage 1: blow-only (blow+vent starts from its optimum)")
    first = _solve_once(scenario, dataclasses.replace(opt, controls="blow"), None, *args)
    if first.status == "interrupted":
        return _combined(first, before + [(first, "blow-only")])
    ok = first.status in USABLE
    if direct is not None and not ok:
        # blow+vent without a warm start would repeat the direct attempt: its answer stands
        return _combined(direct, before + [(first, "blow-only")])
    report.step("== stage 2: blow+vent")
    if ok:
        res = _from_result(scenario, opt, WarmStart.from_result(first), *args)
    else:
        res = _solve_once(scenario, opt, None, *args)
    return _combined(res, before + [(first, "blow-only"), (res, None)])


def solve_from(scenario: Scenario, start: WarmStart, nlp: Nlp | None = None,
               standard: SimulationResult | None = None,
               enough: Callable[[OptimalResult], bool] | None = None) -> OptimalResult:
    """The scenario solved from ``start`` as ``solve`` solves from a warm start (no progress),
    and re-simulated; on ``nlp`` where given: one built with its inputs as parameters
    (``Nlp(inputs_as_parameters=True)``) for a scenario of these equations that differs in
    them only, the scenario's own inputs set on it (the runs of an envelope's point). Its build
    time counts as ``nlp.build_s`` says. ``standard``: the scenario's own run, if already run.
    ``enough``: what the caller asks of a plan, tested on its re-simulation (``_from_result``)."""
    standard = standard or simulate(scenario)
    if nlp is not None:
        nlp.set_inputs(renumbered(nlp.prob.model, scenario))
    res = _from_result(scenario, scenario.optimisation, start, QUIET, standard, built=nlp,
                       enough=enough)
    return res if res.resim is not None else resimulate(res, QUIET)


def _from_result(scenario, opt, start: WarmStart, report, standard,
                 built: Nlp | None = None,
                 enough: Callable[[OptimalResult], bool] | None = None) -> OptimalResult:
    """A solve from an earlier answer (a coarse grid, blow-only, ``--warm-start``): with the
    warm-start options (``Nlp.warm_solver``), and if that fails, again from the same start
    with the usual options; both counted. ``built``: the NLP to solve it on (``_solve_once``).
    ``enough``: a test of a re-simulated plan (an envelope's: does it recover the boat); a warm
    pass stopped at its limit whose plan passes it is the answer, re-simulated, as it stands:
    the second pass would seek a better optimum of a plan that already does what is asked."""
    args = (report, standard)
    res = _solve_once(scenario, opt, start, *args, warm=True, built=built)
    if res.status in (*USABLE, "interrupted"):
        return res
    if enough is not None and res.status == "limit":
        res = resimulate(res, report)
        if enough(res):
            return res
    report.step(f"== the warm start ended {res.status}: again, with the usual options")
    # the same NLP, its solver rebuilt for the usual options: building it again would pose
    # the same problem
    again = _solve_once(scenario, opt, start, *args, built=res.nlp)
    return _combined(again, [(res, "warm start"), (again, None)])


def _combined(answer: OptimalResult, runs: list) -> OptimalResult:
    """The answer, with the passes of every run in the order they ran (labelled with their
    stage) and their iterations and time counted: the whole solve. ``runs``: (result, stage
    label or None), the answer among them."""
    passes = []
    for r, stage in runs:
        passes += [dict(p, stage=f"{stage}, {p['stage']}" if p.get("stage") else stage)
                   if stage else p for p in r.passes]
        if r is not answer:
            answer.iterations += r.iterations
            answer.solve_time += r.solve_time
            answer.build_time += r.build_time
    answer.passes = passes
    # the library is compiled by the first NLP that needs it: the answer's may find it cached
    answer.compile_info = merged_info([r.compile_info for r, _ in runs if r is not answer]
                                      + [answer.compile_info])
    return answer


def _solve_once(scenario, opt, warm_start: WarmStart | None, report, standard,
                warm: bool = False, built: Nlp | None = None) -> OptimalResult:
    """One NLP: built, started (feasibility pass or warm start) and solved; the answer of the
    whole solve is re-simulated afterwards (``answer.resimulate``). ``warm``: with the warm-start
    options (``Nlp.warm_solver``), for a start near the answer. ``built``: this problem's NLP,
    built already (its solver rebuilt for ``warm``'s options where it has others, and that
    time its build time)."""
    near = warm_start is not None and warm_start.near
    if built is None:
        nlp = Nlp(scenario, opt, standard, report=report, warm=warm, near=near)
    else:
        nlp = built
        if (nlp.warm, nlp.near) != (warm, near):
            nlp.build_s = nlp.warm_solver(warm, near=near)
    _stop_if_asked("while the NLP was being built")
    prob = nlp.prob

    # initial guess: the build set the cold one (the simulated standard manoeuvre, the
    # scheduled controls); a warm start replaces it
    if warm_start is not None:
        nlp.set_guess(warm_start.guess,
                      warm_start.controls_on(nlp.t_grid, prob.free, nlp.scheduled_guess()))

    passes, t_solve, sol = [], time.perf_counter(), None
    if opt.feasibility_pass and warm_start is None:
        nlp.free_controls(False)
        it = nlp.run("feasibility pass")
        passes.append(it.record("feasibility"))
        nlp.start_from(it)
        nlp.free_controls(True)
        if interrupt.requested():   # stopped in the feasibility pass: that is the answer
            sol = it
    if sol is None:
        acts = f" and {len(prob.actuators)} actuators" if prob.actuators else ""
        sol = nlp.run(f"optimisation of {prob.nv} valves{acts}"
                      + ("" if warm_start is None else ", warm start"))
        passes.append(sol.record("optimisation"))
    # a NaN iterate's controls: the schedule
    return optimal_result(scenario, opt, nlp, sol, passes, time.perf_counter() - t_solve,
                          standard, nlp.scheduled_guess())


