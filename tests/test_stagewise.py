"""The real-time iteration's stage-wise QP (``closedloop.stagewise``): the QP on the nodes, its
feedback by the predicted active set, and HPIPM.

Each test prepares one RTI step on the bottle failure (N = 30, the plan's own linearisation)
and compares the stage-wise QP's answer for a measured state with another method's answer of
the same QP: the condensed dense QP (DAQP) or HPIPM at the measured state. The QP's objective
is 1/2 dy'H dy + g'dy in the NLP's scaled step dy.
"""
from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from subopt.closedloop import run_closed_loop
from subopt.closedloop.rti import RtiController
from subopt.ocp.solve import solve
from subopt.scenario import load_scenario

from .conftest import SCENARIOS


@pytest.fixture(scope="module")
def prepared():
    """Both forms of the RTI on one plan, prepared at the same linearisation point."""
    sc = load_scenario(SCENARIOS / "mpc" / "bottle_failure.yaml")
    plan = solve(sc, quiet=True)
    stage = RtiController(sc, plan, form="stagewise")
    dense = RtiController(sc, plan, form="condensed")
    assert stage.stage is not None and dense.condensed
    dense.w = stage.w.copy()
    out = {}
    for c in (stage, dense):
        out[c] = c._preparation(0.0, [], {})
    p, Hs, gs, As, coef = out[stage]
    lo, _, lbx, ubx = stage._bounds(p, coef)
    qp = {"H": np.array(ca.DM(Hs)), "g": np.array(gs).ravel(), "A": np.array(ca.DM(As)),
          "b": lo[stage._rows], "lbx": lbx, "ubx": ubx}
    return stage, dense, out, qp


def measured(c, heel_deg: float = 0.0, pitch_deg: float = 0.0) -> np.ndarray:
    """The predicted start with more heel and pitch."""
    x = c.w[c._X0].copy()
    x[c.names.index("eta.phi")] += np.radians(heel_deg)
    x[c.names.index("eta.theta")] += np.radians(pitch_deg)
    return x


def objective(qp, dy) -> float:
    return float(0.5 * dy @ qp["H"] @ dy + qp["g"] @ dy)


def feasible(c, qp, dy, tol=1e-7) -> bool:
    """dy meets the linearised equations and every bound but x_0's (the measurement's)."""
    free = np.ones(len(dy), bool)
    free[c._X0] = False
    eq = np.max(np.abs(qp["A"] @ dy - qp["b"]))
    out = np.maximum(qp["lbx"] - dy, dy - qp["ubx"])[free]
    return eq < 1e-9 and np.max(out, initial=0.0) < tol


def hpipm_answer(c, x):
    """HPIPM's answer of the prepared QP at the measured state x."""
    st = c.stage
    was = st.prepared
    st.prepared = False
    try:
        return st.feedback((x - c.w[c._X0]) / c.sx[c._X0])
    finally:
        st.prepared = was


def test_the_stagewise_qp_has_the_condensed_qps_answer(prepared):
    stage, dense, out, qp = prepared
    x = measured(stage, heel_deg=0.2)
    dy_s, how = stage._feedback(out[stage], x)
    dy_d, _ = dense._feedback(out[dense], x)
    assert feasible(stage, qp, dy_s) and feasible(dense, qp, dy_d)
    # the same optimum (the QP's flat directions aside): its objective to 1e-7
    assert objective(qp, dy_s) == pytest.approx(objective(qp, dy_d), rel=1e-7)
    assert how["method"] in ("predicted", "active_set")


def test_a_small_upsets_feedback_is_the_prediction_and_the_qps_answer(prepared):
    """The prediction is exact at its active set: the dense QP's active-set answer to 1e-8;
    HPIPM's interior point stops within its tolerance of it, above."""
    stage, dense, out, qp = prepared
    x = measured(stage, heel_deg=0.01)
    dy, how = stage._feedback(out[stage], x)
    assert how == {"method": "predicted", "iter_count": 0, "success": True}
    dy_d, _ = dense._feedback(out[dense], x)
    assert objective(qp, dy) == pytest.approx(objective(qp, dy_d), rel=1e-8)
    dy_h, how_h = hpipm_answer(stage, x)
    assert how_h["method"] == "hpipm" and how_h["success"]
    assert objective(qp, dy) <= objective(qp, dy_h) <= objective(qp, dy) * (1 + 1e-4)


def test_a_large_upset_changes_the_active_set_and_still_gets_the_qps_answer(prepared):
    stage, dense, out, qp = prepared
    x = measured(stage, heel_deg=1.0)
    dy, how = stage._feedback(out[stage], x)
    assert how["method"] == "active_set" and 1 <= how["iter_count"] <= 8
    dy_d, _ = dense._feedback(out[dense], x)
    assert feasible(stage, qp, dy)
    assert objective(qp, dy) == pytest.approx(objective(qp, dy_d), rel=1e-7)


def test_past_the_pitch_limit_the_stagewise_qp_gives_the_least_violating_step(prepared):
    """A start 40 deg bow-up (the limit is 25 deg): no plan holds the limit a second later,
    and the QP's answer passes it there (its slack priced) but meets every equation."""
    stage, _, out, qp = prepared
    x = measured(stage, pitch_deg=40.0)
    dy, how = stage._feedback(out[stage], x)
    assert dy is not None and how["success"]
    assert np.max(np.abs(qp["A"] @ dy - qp["b"])) < 1e-9
    theta = stage.nlp.core.positions([stage.nlp.phase.X[1]])[stage.names.index("eta.theta")]
    assert np.degrees(stage.w[theta] + stage.sx[theta] * dy[theta]) > 25.5


@pytest.mark.slow
def test_the_stagewise_rti_controls_the_bottle_failure_as_the_condensed_one():
    """The closed loop with the stage-wise QP (``mpc.rti_qp: stagewise`` at N = 30, where the
    condensed one is the default): no fallback, the RMS roll within 2 % of the condensed RTI's,
    and nearly every feedback the prediction itself."""
    sc = load_scenario(SCENARIOS / "mpc" / "bottle_failure.yaml")
    plan = solve(sc, quiet=True)
    dense = run_closed_loop(sc, "rti", plan=plan)
    stage = run_closed_loop(dataclasses.replace(sc, mpc=dataclasses.replace(
        sc.mpc, rti_qp="stagewise")), "rti", plan=plan)
    assert stage.status == "converged" and stage.fallbacks == 0
    roll = {k: c.metrics["closed_loop"].rms_roll_after_5s_window_deg
            for k, c in (("dense", dense), ("stage", stage))}
    assert roll["stage"] == pytest.approx(roll["dense"], rel=0.02)
    predicted = sum(s.iterations == 0 for s in stage.steps)
    assert predicted >= 0.8 * len(stage.steps)


def test_the_stagewise_and_the_condensed_rti_take_the_same_steps():
    """Three real-time iterations on one window from a start 1 deg more heeled and 3 m deeper
    than the plan's (the benchmark's upset): the two QP forms give the same iterates, step
    after step (the same objective to 1e-6)."""
    sc = load_scenario("emergency_rise")
    sc = dataclasses.replace(sc, mpc=dataclasses.replace(sc.mpc, delay="none"))
    plan = solve(sc, quiet=True)
    x = plan.nlp.prob.offset_x0(np.radians(1.0), 3.0)
    runs = {}
    for form in ("stagewise", "condensed"):
        c = RtiController(sc, plan, form=form)
        J = []
        for _ in range(3):
            assert not c.step(0.0, x, [], {}).fallback
            J.append(float(c.nlp.core.value_at(c.nlp.J, c.w)))
        runs[form] = J
    assert runs["stagewise"] == pytest.approx(runs["condensed"], rel=1e-6)
