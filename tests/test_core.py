"""The optimal-control core (``ocp.core.Core``) through its public interface alone: a problem of
two linked phases, a moving window and a two-case robust problem, each on a toy system whose
answer is known by hand (x' = a u, integrated exactly by Euler's rule since u is held per
interval)."""
import numpy as np
import pytest

from subopt.ocp.core import Core

IPOPT = ("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "tol": 1e-10})


def _phase(core: Core, x_start, durations, controls, a: float = 1.0):
    """x' = a u, stage by stage: the nodes (the first is ``x_start``) and the controls."""
    X = [x_start]
    for h, u in zip(durations, controls):
        x = core.variable()
        core.constrain(x == X[-1] + h * a * u)
        X.append(x)
    return X


def _solve(core: Core):
    core.use_solver(IPOPT, callback=True)
    it = core.solve()
    assert it.status == "converged", it.stats.get("return_status")
    return it


def test_two_linked_phases_give_the_hand_optimum():
    """Phase 1 on [0, 1] with u free; phase 2 linked at its last node, u held at 1, its own
    duration T2 free; x(0) = 0, x(end) = 3; J = T2 + int_phase1 u^2. With u = c on phase 1,
    J = (3 - c) + c^2: c = 1/2, T2 = 5/2, J = 11/4."""
    core, N = Core(), 10
    x0 = core.variable()
    core.constrain(x0 == core.parameter("x0"))
    U = [core.variable() for _ in range(N)]
    for u in U:
        core.bound(-1.0, u, 1.0)
    X1 = _phase(core, x0, [1.0 / N] * N, U)
    T2 = core.variable()
    core.bound(0.1, T2, 10.0)
    X2 = _phase(core, X1[-1], [T2 / N] * N, [1.0] * N)   # linked: its first node is X1[-1]
    core.constrain(X2[-1] == 3.0)
    core.minimize(T2 + sum(u ** 2 for u in U) / N)
    core.parameters["x0"] = 0.0
    it = _solve(core)
    assert float(it.value(T2)) == pytest.approx(2.5, rel=1e-8)
    assert float(it.value(X1[-1])) == pytest.approx(0.5, rel=1e-8)
    assert float(it.value(core.objective)) == pytest.approx(2.75, rel=1e-8)


def _window(N: int):
    """min sum (x_k+1 - 1)^2 h + u_k^2 h on stages whose durations are parameters."""
    core = Core()
    x0 = core.variable()
    core.constrain(x0 == core.parameter("x0"))
    h = core.parameter("h", N)
    U = [core.variable() for _ in range(N)]
    X = _phase(core, x0, [h[k] for k in range(N)], U)
    core.minimize(sum(((X[k + 1] - 1.0) ** 2 + U[k] ** 2) * h[k] for k in range(N)))
    return core, X, U


def test_a_window_whose_past_has_no_duration_is_the_problem_on_the_rest():
    """The moving window: its first k stages given zero duration carry the start unchanged
    and cost nothing, so the answer on the rest equals the problem built on the rest alone;
    re-started from the answer (primal and dual) it is converged at once."""
    N, k = 8, 3
    core, X, U = _window(N)
    core.parameters["h"] = np.r_[np.zeros(k), np.full(N - k, 0.5)]
    core.parameters["x0"] = 0.2
    it = _solve(core)
    rest, Xr, Ur = _window(N - k)
    rest.parameters["h"] = np.full(N - k, 0.5)
    rest.parameters["x0"] = 0.2
    ir = _solve(rest)
    assert float(it.value(X[k])) == pytest.approx(0.2, abs=1e-12)   # the past carried
    np.testing.assert_allclose([float(it.value(u)) for u in U[k:]],
                               [float(ir.value(u)) for u in Ur], rtol=0, atol=1e-8)
    assert float(it.value(core.objective)) == pytest.approx(float(ir.value(rest.objective)),
                                                            rel=1e-9)
    core.start(*core.answer(it))
    again = core.solve()
    assert again.status == "converged" and again.iterations <= 2


@pytest.mark.parametrize("combine", ["mean", "worst"])
def test_two_cases_on_shared_controls_give_the_hand_robust_plan(combine):
    """Two boats x' = a_i u (a = 1, 3) on one control u held over [0, T], T = 2, each to
    reach x = 1: J_i = (a_i u T - 1)^2. Their mean is least at u = (a1 + a2) / (T (a1^2 +
    a2^2)); their worst (an epigraph variable) where the two are equal, u = 2 / (T (a1 + a2))."""
    a, T, N = (1.0, 3.0), 2.0, 4
    core = Core()
    U = [core.variable() for _ in range(N)]
    costs = []
    for i, ai in enumerate(a):
        x0 = core.variable()
        core.constrain(x0 == core.parameter(f"x0.{i}"))
        core.parameters[f"x0.{i}"] = 0.0
        X = _phase(core, x0, [T / N] * N, U, ai)
        costs.append((X[-1] - 1.0) ** 2)
    if combine == "mean":
        core.minimize(0.5 * (costs[0] + costs[1]) + 1e-6 * sum(
            (U[k] - U[k - 1]) ** 2 for k in range(1, N)))
        expected = (a[0] + a[1]) / (T * (a[0] ** 2 + a[1] ** 2))
    else:
        t = core.variable()
        for c in costs:
            core.constrain(c <= t)
        core.minimize(t + 1e-6 * sum((U[k] - U[k - 1]) ** 2 for k in range(1, N)))
        expected = 2.0 / (T * (a[0] + a[1]))
    it = _solve(core)
    u = np.array([float(it.value(v)) for v in U])
    np.testing.assert_allclose(u.mean(), expected, rtol=1e-6)
    np.testing.assert_allclose(u, u.mean(), atol=1e-5)   # one held control


def test_a_soft_bound_is_exact_where_the_hard_one_holds_and_reports_its_violation():
    """An L1-penalised slack with a weight above the multiplier: where x <= 0.4 can be met
    the answer is the hard one (slack 0); where it cannot (x(0) = 0.6 fixed) the violation
    is reported in the bound's unit, at its time."""
    for start, violated in ((0.0, 0.0), (0.6, 0.2)):
        core = Core()
        x0 = core.variable()
        core.constrain(x0 == core.parameter("x0"))
        core.parameters["x0"] = start
        U = [core.variable() for _ in range(4)]
        X = _phase(core, x0, [0.25] * 4, U)
        for k, x in enumerate(X):
            core.soft_bound("x", 0.25 * k, x, x, -np.inf, 0.4, unit=0.1)
        core.minimize(sum((x - 1.0) ** 2 for x in X) + sum(u ** 2 for u in U) * 1e-3,
                      soft_weight=10.0)
        it = _solve(core)
        assert max(float(it.value(x)) for x in X[1:]) == pytest.approx(0.4, abs=1e-6)
        v = core.soft_violations(it)["x"]
        assert v.amount == pytest.approx(violated / 0.1, abs=1e-5)
        assert v.time_s == v.first_s == (0.0 if violated else None)
