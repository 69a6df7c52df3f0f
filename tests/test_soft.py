"""Soft path constraints (``constraints.soft``): an exact L1 penalty on a non-negative slack at
each point. Where the hard limit can be held the soft problem has the hard one's optimum;
where it cannot, the NLP still has an answer, the least violating, and says by how much."""
import dataclasses
import json

import pytest

from subopt import solve, units
from subopt.output import solve_lines, solve_summary


@pytest.fixture(scope="module")
def small(rise):
    """The default rise, blow-only on 10 intervals: cheap and representative."""
    return dataclasses.replace(rise.optimisation, controls="blow", intervals=10)


@pytest.fixture(scope="module")
def hard(rise, small):
    return solve(rise, small, quiet=True)


def test_a_soft_limit_that_can_be_held_gives_the_hard_optimum(rise, small, hard):
    soft = solve(rise, dataclasses.replace(small, soft=("pitch",)), quiet=True,
                 standard=hard.standard)
    assert hard.status == soft.status == "converged"
    assert soft.objective == pytest.approx(hard.objective, rel=1e-7)
    v = soft.soft_violations["pitch"]
    assert v.amount < 1e-6 and v.time_s is None and v.first_s is None


def test_a_soft_limit_that_cannot_be_held_is_violated_least_and_said(rise, small, hard):
    """Pitch at most 5 deg: the rise's pitch cannot stay under it, so a hard limit has no
    answer; soft, the plan exceeds it by what the boat cannot avoid, reported in degrees at
    its time (the re-simulated pitch agrees), in summary.json and on the terminal."""
    opt = dataclasses.replace(small, soft=("pitch",), pitch_max=units.to_si(5.0, "deg"))
    r = solve(rise, opt, quiet=True, standard=hard.standard)
    assert r.status == "converged"
    v = r.soft_violations["pitch"]
    amount = v.amount
    assert 1.0 < amount < 5.0 and 0.0 < v.first_s <= v.time_s <= opt.horizon
    assert r.metrics.optimal.max_pitch_window_deg == pytest.approx(5.0 + amount, abs=0.2)
    js = json.loads(json.dumps(solve_summary(r), default=str))
    assert js["soft_violations"]["pitch"]["unit"] == "deg"
    assert js["soft_violations"]["pitch"]["amount"] == pytest.approx(amount)
    assert js["problem"]["path_constraints"][0] == {
        "name": "pitch", "state": "eta.theta", "unit": "deg", "lower": None,
        "upper": pytest.approx(5.0), "soft": True}
    assert any(line.startswith("  soft pitch: largest planned violation") and "deg at t =" in line
               for line in solve_lines(r))


def test_an_infeasible_limit_is_named_first_in_the_diagnosis(rise, small, hard):
    """A pitch limit of 0.4 deg (meant as radians) cannot be held by any plan: the solve ends
    without an optimum, and its diagnosis names that limit first, with where the least
    violating plan passes it and what it reaches, not the dynamics' defects of the last
    iterate."""
    opt = dataclasses.replace(small, pitch_max=units.to_si(0.4, "deg"), max_iterations=60)
    r = solve(rise, opt, quiet=True, standard=hard.standard)
    assert r.status in ("infeasible", "limit")
    c = r.diagnosis.conflicts[0]
    assert c.constraint == "pitch <= 0.4 deg" and c.unit == "deg"
    assert 0.0 <= c.from_s <= c.time_s <= opt.horizon and c.reaches > 2.0
    first = [line for line in solve_lines(r) if line.startswith("  ")][0]
    assert first.startswith("  cannot be met: pitch <= 0.4 deg from t = ")
    assert any(p.get("stage") == "diagnosis: every path constraint soft" for p in r.passes)
