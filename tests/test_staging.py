"""How a solve begins: blow+vent directly, and blow-only first only when the direct solve fails
(``optimisation.staged``); a coarse grid first (``optimisation.coarse_intervals``). The solves
are stand-ins here (the logic, in milliseconds); test_ocp.py checks on real solves that each
way reaches the same optimum."""
import dataclasses
from types import SimpleNamespace

import pytest

import subopt.ocp.solve as S


class _Calls(list):
    """The calls; ``first``: the status the first one ends with (``second``: the second)."""

    first = "converged"
    second = "converged"
    third = "converged"


@pytest.fixture
def calls(monkeypatch):
    """Each _solve_once call as (controls, warm-started?); the first one ends ``first``.
    ``grids``: each call's (intervals, warm-start options?); ``near``: each call's start is
    the same problem's answer (``IPOPT_NEAR``)? ``reused``: each call's NLP built already?"""
    seen = _Calls()
    seen.grids, seen.tolerances, seen.near, seen.reused = [], [], [], []

    def fake(scenario, opt, warm_start, report, standard, warm=False, built=None):
        seen.append((opt.controls, warm_start is not None))
        seen.reused.append(built is not None)
        seen.grids.append((opt.intervals, warm))
        seen.near.append(warm_start is not None and warm_start.near)
        seen.tolerances.append(opt.tolerance)
        status = {1: seen.first, 2: seen.second, 3: seen.third}.get(len(seen), "converged")
        return SimpleNamespace(status=status, iterations=5, solve_time=1.0, build_time=0.5,
                               passes=[{"pass": "optimisation", "iterations": 5}],
                               t_grid=[0.0], Z=[], control_names=[], iterate=None,
                               settings=opt, diagnosis=None, compile_info={},
                               nlp=SimpleNamespace(trajectory=lambda it: None))

    monkeypatch.setattr(S, "_solve_once", fake)
    monkeypatch.setattr(S, "resimulate", lambda r, report: r)
    return seen


#: A warm start from a results folder (another problem's answer).
A_START = S.WarmStart(t_grid=[0.0, 1.0], Z=[[0.5]], names=["MBT2.blow"], guess=None)


def run(rise, staged, controls="blow+vent", warm_start=None, coarse=0, intervals=30):
    opt = dataclasses.replace(rise.optimisation, staged=staged, controls=controls,
                              coarse_intervals=coarse, intervals=intervals)
    standard = SimpleNamespace(status="stopped", t=[0.0, 36.9])   # the rise reaches 10 m
    return S.solve(rise, opt, quiet=True, standard=standard, warm_start=warm_start)


def test_a_converged_direct_solve_is_the_answer(rise, calls):
    r = run(rise, "fallback")
    assert calls == [("blow+vent", False)] and r.status == "converged" and r.iterations == 5


@pytest.mark.parametrize("failure", ["limit", "infeasible", "error", "invalid_number"])
def test_a_failed_direct_solve_falls_back_to_staged_and_counts_both(rise, calls, failure):
    calls.first = failure
    r = run(rise, "fallback")
    assert calls == [("blow+vent", False), ("blow", False), ("blow+vent", True)]
    assert r.status == "converged"
    # the whole solve: the failed attempt, blow-only and blow+vent
    assert r.iterations == 15 and r.solve_time == 3.0 and r.build_time == 1.5
    assert [p.get("stage") for p in r.passes] == ["blow+vent directly", "blow-only", None]


def test_when_blow_only_fails_too_the_direct_answer_stands(rise, calls):
    """blow+vent without a warm start again would repeat the direct attempt: not run."""
    calls.first, calls.second = "limit", "error"
    r = run(rise, "fallback")
    assert calls == [("blow+vent", False), ("blow", False)]
    assert r.status == "limit" and r.iterations == 10 and r.solve_time == 2.0
    assert [p.get("stage") for p in r.passes] == ["blow+vent directly", "blow-only"]


@pytest.mark.parametrize("first", ["interrupted", "acceptable"])
def test_no_fallback_after_an_interruption_or_an_acceptable_answer(rise, calls, first):
    calls.first = first
    assert run(rise, "fallback").status == first and len(calls) == 1


def test_never_keeps_the_failure_and_always_stages(rise, calls):
    calls.first = "limit"
    assert run(rise, "never").status == "limit" and len(calls) == 1
    calls.clear()
    calls.first = "converged"
    run(rise, "always")
    assert calls == [("blow", False), ("blow+vent", True)]


def test_blow_only_and_warm_starts_are_never_staged(rise, calls):
    calls.first = "limit"
    assert run(rise, "always", controls="blow").status == "limit"
    assert run(rise, "fallback", warm_start=A_START).status == "converged"
    assert calls == [("blow", False), ("blow+vent", True)]


def test_a_fine_grid_starts_from_the_coarse_optimum_with_the_warm_options(rise, calls):
    r = run(rise, "fallback", coarse=10, intervals=30)
    assert calls.grids == [(10, False), (30, True)]
    assert calls.near == [False, True]   # the coarse optimum: the same problem's answer
    assert calls == [("blow+vent", False), ("blow+vent", True)]
    assert r.status == "converged" and r.iterations == 10 and r.solve_time == 2.0
    assert [p.get("stage") for p in r.passes] == ["coarse grid, N = 10", None]


@pytest.mark.parametrize("intervals, grids", [(100, [10, 30, 100]), (50, [10, 50]),
                                             (60, [10, 30, 60]), (200, [10, 30, 90, 200])])
def test_a_fine_grid_starts_from_a_ladder_of_coarser_grids(rise, calls, intervals, grids):
    """coarse_intervals 10: the coarsest grid cold, then each grid (10 times a power of 3, at
    most half the next) from the one before with the warm options; every pass counted and
    labelled."""
    r = run(rise, "fallback", coarse=10, intervals=intervals)
    assert calls.grids == [(n, i > 0) for i, n in enumerate(grids)]
    assert calls.near == [i > 0 for i in range(len(grids))]
    # the coarser grids only start the next one: a looser tolerance; the answer the user's
    coarser = [S.COARSE_TOLERANCE] * (len(grids) - 1)
    assert calls.tolerances == coarser + [rise.optimisation.tolerance]
    assert r.status == "converged" and r.iterations == 5 * len(grids)
    # grid i's pass is labelled by each start it is inside, outermost first:
    # [10, 30, 100] -> "coarse grid, N = 30, coarse grid, N = 10", "coarse grid, N = 30", None
    labels = [", ".join(f"coarse grid, N = {n}" for n in reversed(grids[i:-1])) or None
              for i in range(len(grids))]
    assert [p.get("stage") for p in r.passes] == labels


@pytest.mark.parametrize("coarse, intervals", [(0, 30), (10, 19), (10, 10)])
def test_no_coarse_grid_when_off_or_not_twice_as_coarse(rise, calls, coarse, intervals):
    run(rise, "fallback", coarse=coarse, intervals=intervals)
    assert calls.grids == [(intervals, False)]


def test_no_coarse_grid_for_a_warm_start(rise, calls):
    run(rise, "fallback", warm_start=A_START, coarse=10)
    assert calls.grids == [(30, True)]


def test_a_failed_coarse_grid_leaves_the_fine_grid_cold(rise, calls):
    calls.first = "limit"
    r = run(rise, "never", coarse=10)
    assert calls.grids == [(10, False), (30, False)] and calls[1] == ("blow+vent", False)
    assert r.status == "converged" and r.iterations == 10
    assert [p.get("stage") for p in r.passes] == ["coarse grid, N = 10", None]


def test_a_failed_warm_start_runs_again_with_the_usual_options(rise, calls):
    calls.second = "limit"
    r = run(rise, "never", coarse=10)
    assert calls.grids == [(10, False), (30, True), (30, False)]
    assert calls[2] == ("blow+vent", True)   # from the coarse optimum again
    assert calls.reused == [False, False, True]   # on the NLP the warm start built
    assert r.status == "converged" and r.iterations == 15 and r.build_time == 1.5
    assert [p.get("stage") for p in r.passes] == ["coarse grid, N = 10", "warm start", None]


@pytest.mark.parametrize("first, passes_test, runs", [
    ("limit", True, 1), ("limit", False, 2), ("infeasible", True, 2), ("converged", False, 1)])
def test_a_warm_start_stopped_at_its_limit_stands_where_its_plan_does_what_is_asked(
        rise, calls, first, passes_test, runs):
    """``enough`` (an envelope's trial: does the plan recover the boat) is asked of a warm
    pass stopped at its limit, re-simulated, and only of that: where it holds, that plan is
    the answer; where it does not, or the pass failed otherwise, the usual options run."""
    calls.first = first
    asked = []
    r = S._from_result(rise, rise.optimisation, A_START, S.QUIET, None,
                       enough=lambda res: asked.append(res.status) or passes_test)
    assert len(calls) == runs and r.iterations == 5 * runs
    assert asked == (["limit"] if first == "limit" else [])
    assert r.status == (first if runs == 1 else "converged")


def test_when_both_starts_from_the_coarse_grid_fail_the_grid_is_solved_cold(rise, calls):
    calls.second = calls.third = "limit"
    r = run(rise, "never", coarse=10)
    assert calls.grids == [(10, False), (30, True), (30, False), (30, False)]
    assert calls[3] == ("blow+vent", False)
    assert r.status == "converged" and r.iterations == 20
    assert [p.get("stage") for p in r.passes] == [
        "coarse grid, N = 10", "from the coarse grid, warm start", "from the coarse grid", None]


def test_every_start_from_a_result_uses_the_warm_options(rise, calls):
    """blow+vent from blow-only, and from --warm-start, like the fine grid; but from another
    problem's answer (``IPOPT_WARM``), not the same problem's."""
    run(rise, "always")
    run(rise, "fallback", warm_start=A_START)
    assert calls.grids == [(30, False), (30, True), (30, True)]
    assert calls.near == [False, False, False]


def test_staging_inside_the_coarse_grid_keeps_its_labels(rise, calls):
    calls.first = "limit"   # the coarse direct blow+vent: blow-only first, on the coarse grid
    r = run(rise, "fallback", coarse=10)
    assert calls.grids == [(10, False), (10, False), (10, True), (30, True)]
    assert calls.near == [False, False, False, True]
    assert [p.get("stage") for p in r.passes] == [
        "coarse grid, N = 10, blow+vent directly", "coarse grid, N = 10, blow-only",
        "coarse grid, N = 10", None]


def test_an_interrupted_coarse_grid_is_the_answer(rise, calls):
    calls.first = "interrupted"
    assert run(rise, "fallback", coarse=10).status == "interrupted" and len(calls) == 1
