"""How blow+vent begins (``optimisation.staged``): directly, and blow-only first only when the
direct solve fails. The solves are stand-ins here (the logic, in milliseconds); test_ocp.py
checks on real solves that both ways reach the same optimum."""
import dataclasses
from types import SimpleNamespace

import pytest

import subopt.ocp.solve as S


class _Calls(list):
    """The calls; ``first``: the status the first one ends with (``second``: the second)."""

    first = "converged"
    second = "converged"


@pytest.fixture
def calls(monkeypatch):
    """Each _solve_once call as (controls, warm-started?); the first one ends ``first``."""
    seen = _Calls()

    def fake(scenario, opt, warm_start, quiet, standard, log, scale_multiplier):
        seen.append((opt.controls, warm_start is not None))
        status = {1: seen.first, 2: seen.second}.get(len(seen), "converged")
        return SimpleNamespace(status=status, iterations=5, solve_time=1.0, build_time=0.5,
                               passes=[{"pass": "optimisation", "iterations": 5}])

    monkeypatch.setattr(S, "_solve_once", fake)
    return seen


def run(rise, staged, controls="blow+vent", warm_start=None):
    opt = dataclasses.replace(rise.optimisation, staged=staged, controls=controls)
    return S.solve(rise, opt, quiet=True, standard=SimpleNamespace(), warm_start=warm_start)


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
    assert run(rise, "fallback", warm_start={"any": "start"}).status == "converged"
    assert calls == [("blow", False), ("blow+vent", True)]
