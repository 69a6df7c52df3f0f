"""One task on a worker: one procedure along one row of the envelope (the first axis at one
value, the second axis in order), each point's boundary found by ``search``, started from the
previous point's.

A run (a *trial*) is the scenario at the point with the casualty at one size: the standard
procedure simulated, or the optimal one solved and its plan re-simulated. Its verdict is the
re-simulation's (``metrics.recovery_verdict``): a plan that recovers the boat recovers it,
whatever the solver said of its optimality (its status is in the row); a solver that gives no
plan at all is not a recovery. Its solver stops at ``OPTIMAL_ITERATIONS`` per pass, its plan
then judged as it stands (a doomed boat's soft limits make the hardest NLPs, and their answer
is a verdict already); a warm start stopped there is solved again with the usual options
only where its plan does not recover the boat already (``_on_point``).

An optimal trial starts from the plan that recovered the largest size so far at its point, or
at the previous point before one has (``Starts``): a plan that recovers a slightly smaller
breach is close to one that recovers this one, while a doomed boat's plan (the previous trial
when it failed) is far from it. Only without such a plan does it start from the previous
trial's, and only without any from cold. The order of trials is the row's on any worker, so the
same rows give the same starts. The runs of one point from a start share one NLP
(``_on_point``): they differ only in the casualty's size, an input of the model.

The optimal procedure's search at a point starts from the standard procedure's boundary there
(``run_task(guesses=...)``): the optimal plan can fly the standard schedules, so its boundary
lies at or above that one, and the search then climbs from a size it recovers instead of
starting at the range's largest breach, the hardest problem of all. Where the standard
procedure recovers nowhere in the range, its boundary says nothing, and the search starts from
the optimal boundary of the previous point, as the standard procedure's own does.
"""
from __future__ import annotations

import dataclasses
import os
import socket
import time
import warnings

from ..errors import EXIT_FAILED, SuboptError
from ..metrics import recovery_verdict
from ..model import same_equations
from ..ocp.nlp import Nlp
from ..ocp.solve import solve, solve_from
from ..ocp.warmstart import WarmStart
from ..simulate import simulate
from .search import largest_recoverable
from .spec import Envelope

#: The optimal procedure's solver stops at this many iterations, or this wall time [s], per
#: pass (``subopt solve``'s budget is 1000 and 600 s): where it stops, its plan is judged as it
#: stands.
OPTIMAL_ITERATIONS = 200
OPTIMAL_WALL_S = 20.0

#: A trial without a start is solved in one grid and one stage (a feasibility pass, then the
#: optimisation), not by ``subopt solve``'s continuation (a coarse grid first, blow-only
#: before blow+vent where blow+vent fails): those find a plan's optimum where a direct start
#: stalls, but a trial asks only whether a plan recovers the boat, and on a doomed boat they
#: run every stage to its limit (eleven passes).
COLD = {"staged": "never", "coarse_intervals": 0}


def trial(env: Envelope, procedure: str, point: tuple[float, float], size: float,
          warm: WarmStart | None = None, built: dict | None = None) -> tuple[dict, object]:
    """One run's row, and the start it gives the next (None for the standard procedure, or
    when it gave no plan). ``built``: the NLP of this point's runs, once one is built
    (``Point``)."""
    t0 = time.perf_counter()
    a, b = env.axes
    row = {"procedure": procedure, a.name: point[0], b.name: point[1], env.size_name: size,
           "recovered": False, "limit": None, "by": None, "unit": None, "time_s": None,
           "deepest_m": None, "max_abs_pitch_deg": None, "status": "error",
           "iterations": None, "message": ""}
    res = None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")   # the scenario's warnings: the base's, once
            sc = env.scenario(procedure, point, size)
            if procedure == "optimal":
                opt = sc.optimisation
                sc = dataclasses.replace(sc, optimisation=dataclasses.replace(
                    opt, max_iterations=min(opt.max_iterations, OPTIMAL_ITERATIONS),
                    max_wall_time=min(opt.max_wall_time, OPTIMAL_WALL_S), **COLD))
            if procedure == "standard":
                run = simulate(sc)
                row["status"] = run.status
            else:
                res = _solved(sc, warm, built if built is not None else {})
                run = res.resim
                row.update(status=res.status, iterations=res.iterations)
                # its plan as numbers (the NLP it came from solves the next run)
                res = None if res.status in NO_PLAN else WarmStart.from_result(res)
        v = _verdict(run)
        if v is not None:
            row.update(recovered=v.recovered, limit=v.limit, by=v.by, unit=v.unit,
                       time_s=v.time_s, deepest_m=v.deepest_m,
                       max_abs_pitch_deg=v.max_abs_pitch_deg)
        else:
            row.update(limit="run", message=run.message)
    except SuboptError as exc:
        row.update(status="error", limit="run", message=str(exc))
    except Exception as exc:   # noqa: BLE001 - a run's failure is its row, never the task's
        row.update(status="error", limit="run", message=f"{type(exc).__name__}: {exc}")
    row["wall_s"] = time.perf_counter() - t0
    return row, res


#: Statuses whose last iterate is no plan to judge (a NaN or a solver failure).
NO_PLAN = ("invalid_number", "error")


def _verdict(run):
    """The run's recovery verdict, None where the run did not reach an end to judge."""
    return recovery_verdict(run) if run.status in ("completed", "stopped") else None


def _recovers(res) -> bool:
    """Whether an optimal plan, re-simulated, recovers the boat: all a trial asks of it."""
    v = _verdict(res.resim)
    return v is not None and v.recovered


def _solved(sc, warm: WarmStart | None, built: dict):
    """The optimal procedure's plan: from the given start if there is one (on the point's NLP,
    ``_on_point``), else cold (in one grid and one stage: ``COLD``); a warm start that gives no
    plan at all, again cold."""
    if warm is not None:
        res = _on_point(sc, warm, built)
        if res.status not in NO_PLAN:
            return res
    return solve(sc, quiet=True)


def _on_point(sc, start: WarmStart, built: dict):
    """A run from ``start`` on the NLP of its point (``ocp.solve.solve_from``), built by its
    first run with the model's inputs as parameters: the runs of one point differ only in the
    casualty's size, an input of the model, so each sets its own inputs on that NLP instead
    of building the same one again. A pass that stops at its limit with a plan that recovers
    the boat ends the run (``enough``): the trial's verdict is that plan's."""
    nlp = built.get("nlp")
    standard = simulate(sc)
    if nlp is None or not same_equations(sc, nlp.scenario):
        nlp = built["nlp"] = Nlp(sc, sc.optimisation, standard, warm=True,
                                 inputs_as_parameters=True)
    else:
        nlp.build_s = 0.0   # built by an earlier run
    return solve_from(sc, start, nlp, standard, enough=_recovers)


def _guess(here: float | None, previous: tuple | None, lo: float) -> float:
    """Where a point's search starts when another procedure's boundary is given (``here``;
    None: it did not recover even at the range's low end) and this procedure's trend says
    nothing (``_trend``). ``previous``: this procedure's boundary at the previous point and the
    given one there. From the given boundary, or higher where this procedure's previous
    boundary, scaled as the given one changed from there, says so (the optimal boundary lies
    above the standard one); where the given one says nothing (None here or there), from the
    previous boundary."""
    own, given = previous if previous is not None else (None, None)
    if here is None or not given:
        return max(lo if here is None else here, lo if own is None else own)
    return here if own is None else max(here, own * here / given)


def _trend(history: list, value: float, lo: float, hi: float) -> float | None:
    """This procedure's boundary at ``value`` extrapolated along the row: the straight line
    through its boundaries at the two previous points (``history``: (axis value, boundary) in
    the row's order), where both were found within the range; None where they were not (a
    boundary above or below the range says only on which side it lies, and one at its low
    end only that the boat recovers from no casualty: where the row leaves it, the boundary
    may rise steeply, as a slow boat's at 300 m does once it is fast enough). A boundary
    changes smoothly along a row of the envelope, so the line lands within a few tolerances
    of it, and the search brackets a boundary ``e`` away in about 2 log2(e / tolerance)
    runs."""
    if len(history) < 2:
        return None
    (v0, b0), (v1, b1) = history[-2:]
    if b0 is None or b1 is None or v1 == v0 or not (lo < b0 < hi and lo < b1 < hi):
        return None
    return b1 + (b1 - b0) * (value - v1) / (v1 - v0)


def _start_of(here, has_given: bool, previous, history, value, lo, hi, last):
    """Where a point's search starts: this procedure's trend (``_trend``), never below the
    given procedure's boundary here (``here``: the optimal plan can fly the standard
    schedules); without a trend, ``_guess`` where a boundary is given, else the previous
    point's boundary (``last``; None at a row's first point: the range's ends first)."""
    t = _trend(history, value, lo, hi)
    if t is not None:
        return max(t, lo if here is None else here) if has_given else t
    return _guess(here, previous, lo) if has_given else last


class Starts:
    """The start each optimal trial starts from (the module's docstring says which, and why):
    an earlier trial's plan as a ``WarmStart``."""

    def __init__(self):
        self.last = None   # the previous trial's plan
        self.best = None   # (size, plan): the largest size recovered at this point
        self.before = None   # the plan of the previous point's largest recovered size

    def next_point(self) -> None:
        if self.best is not None:
            self.before = self.best[1]
        self.best = None

    def start(self):
        return self.best[1] if self.best is not None else self.before or self.last

    def add(self, size: float, row: dict, plan) -> None:
        if plan is None:
            return
        self.last = plan
        if row["recovered"] and (self.best is None or size >= self.best[0]):
            self.best = (size, plan)


def run_task(env: Envelope, procedure: str, row: int, guesses: dict | None = None) -> dict:
    """Every point of one row for one procedure: its trials and its boundaries (plain data,
    for the client). ``guesses``: another task of the same row (the standard procedure's),
    whose boundary starts each point's search; else each starts from the previous point's.
    Never raises: a point whose runs fail is a boundary below the range."""
    t0 = time.perf_counter()
    a, b = env.axes
    lo, hi = env.size_range
    trials, boundaries = [], []
    guess, starts, history = None, Starts(), []
    given = {bd[b.name]: bd[env.size_name] for bd in (guesses or {}).get("boundaries", [])}
    previous = None   # (this procedure's boundary at the previous point, the given one there)
    for value in b.values:
        point = (a.values[row], value)
        guess = _start_of(given.get(value), value in given, previous, history, value, lo, hi,
                          guess)
        starts.next_point()
        built: dict = {}   # the point's NLP, once its first run from a start has built it

        def recovers(size: float) -> bool:
            r, plan = trial(env, procedure, point, size, starts.start(), built)
            trials.append(r)
            starts.add(size, r, plan)
            return r["recovered"]
        found = largest_recoverable(recovers, lo, hi, env.tolerance, guess)
        boundaries.append({"procedure": procedure, a.name: point[0], b.name: point[1],
                           env.size_name: found.largest, "lost_from": found.smallest_lost,
                           "where": found.where, "runs": len(found.tried)})
        guess = found.largest if found.largest is not None else lo
        history.append((value, found.largest))
        if value in given:
            previous = (found.largest, given[value])
    return {"procedure": procedure, "row": row, "key": env.task_key(procedure, row),
            "trials": trials, "boundaries": boundaries, "wall_s": time.perf_counter() - t0,
            "worker": f"{socket.gethostname()}:{os.getpid()}", "status": "done",
            "exit_code": 0 if all(t["status"] != "error" for t in trials) else EXIT_FAILED}
