"""The active-set Newton study (``benchmarks/active_set_replan.py``) on a problem solved by hand,
with the scaling, the bounds moved to x and the general inequality that the NLP has too: its
README numbers are only as good as its reading of CasADi's NLP."""
import casadi as ca
import importlib

import numpy as np
import pytest



@pytest.fixture(scope="module")
def toy():
    """min (x1 - p1)^2 + (x2 - p2)^2 + 0.1 x1 x2, 0 <= x1 <= 1, x1 + x2 <= 1.5, solved by IPOPT
    at p = (0.5, 0.5), where nothing is active. Variables scaled by 2 and 3, the
    inequality by 10, as subopt scales its states and path constraints."""
    opti = ca.Opti()
    x, p = opti.variable(2), opti.parameter(2)
    opti.set_linear_scale(x, ca.DM([2.0, 3.0]))
    opti.minimize(ca.sumsqr(x - p) + 0.1 * x[0] * x[1])
    opti.subject_to(opti.bounded(0.0, x[0], 1.0))
    opti.subject_to(x[0] + x[1] <= 1.5, 10.0)
    opti.set_value(p, [0.5, 0.5])
    opti.solver("ipopt", {"print_time": False, "detect_simple_bounds": True},
                {"print_level": 0, "sb": "yes", "tol": 1e-10})
    opti.solve()
    newton = importlib.import_module("studies.active_set_replan").ActiveSetNewton(
        opti, p)
    return newton, opti


def _unscaled(opti, x_scaled):
    return (np.ravel(np.asarray(opti.x_linear_scale, dtype=float)) * x_scaled
            + np.ravel(np.asarray(opti.x_linear_scale_offset, dtype=float)))


@pytest.mark.parametrize("p, expected, active", [
    # nothing active: grad = 0 -> 2 (x - p) + 0.1 (x2, x1) = 0
    ((0.5, 0.5), np.linalg.solve([[2.0, 0.1], [0.1, 2.0]], [1.0, 1.0]), 0),
    # x1 at its upper bound 1; then 2 (x2 - 0.2) + 0.1 = 0
    ((1.4, 0.2), (1.0, 0.2 - 0.05), 1),
    # on x1 + x2 = 1.5, x1 = t: 2 (t - 0.2) - 2 (1.5 - t - 1.6) + 0.1 (1.5 - 2t) = 0
    ((0.2, 1.6), ((0.4 - 0.2 - 0.15) / 3.8, 1.5 - (0.4 - 0.2 - 0.15) / 3.8), 0),
])
def test_active_set_newton_reaches_the_hand_solution(toy, p, expected, active):
    newton, opti = toy
    out = newton.solve(*newton.start(), newton.problem(np.asarray(p)), tol=1e-10)
    assert out["outcome"] == "converged"
    assert 1 <= out["iterations"] <= 4
    assert _unscaled(opti, out["x"]) == pytest.approx(expected, abs=1e-9)
    assert out["history"][-1]["active_bounds"] == active
    # the multiplier of the active bound has the sign of an upper bound (CasADi: positive)
    if active:
        assert out["lam_x"][0] > 0


def test_active_set_newton_reads_ipopts_answer(toy):
    """At IPOPT's own answer the KKT residuals are already at IPOPT's tolerance."""
    newton, _ = toy
    out = newton.solve(*newton.start(), newton.problem(np.array([0.5, 0.5])), max_iter=0)
    h = out["history"][0]
    assert h["stationarity"] < 1e-8 and h["violation"] < 1e-8
