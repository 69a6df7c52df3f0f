"""A robust plan solved case by case (``robust.method: decomposed``, ``ocp/decomposed.py``).

Asserted: the master's SQP on cases whose answer is known by hand (the minimax of two
distances is their midpoint; a bound row and the regret bound are held where the unbounded
answer passes them; a start that breaks a row is brought back within it); on the boat, the
decomposed solve reaches the monolithic NLP's optimum (``mean`` and ``worst``), one nominal
case gives the nominal optimum, a fault after the horizon leaves its case the nominal one
(mirror-image faults: test_robust.py); and on Dask workers it gives the answer it gives
in one process, iterate for iterate, also when a worker is killed during the solve.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

from subopt.ocp import decomposed as dc
from subopt.ocp.robust import solve_robust
from subopt.ocp.solve import solve
from subopt.progress import QUIET
from subopt.scenario import load_scenario
from subopt.scenario.settings import RobustCase

from .conftest import ROOT, SCENARIOS
from .test_robust import fault_case, robust as robust_of


# -- the master on cases known by hand ---------------------------------------------------
class Distance:
    """A case whose objective is |z - a|^2, with rows lo <= D z <= hi (all kept near), no
    states: its linearisation is exact."""

    def __init__(self, a, D=None, lo=None, hi=None):
        self.a = np.asarray(a, float)
        n = len(self.a)
        self.D = np.zeros((0, n)) if D is None else np.atleast_2d(D).astype(float)
        self.lo = np.zeros(0) if lo is None else np.atleast_1d(lo).astype(float)
        self.hi = np.zeros(0) if hi is None else np.atleast_1d(hi).astype(float)

    def over(self, z):
        v = self.D @ z
        return float(np.sum(np.maximum(0, self.lo - v) + np.maximum(0, v - self.hi)))

    def linearise(self, z):
        n, v = len(self.a), self.D @ z
        return dc.Linearised(float((z - self.a) @ (z - self.a)), 2 * (z - self.a),
                             2 * np.eye(n), np.arange(len(v)), self.D, self.lo - v,
                             self.hi - v, np.zeros(len(v)), 0.0, self.over(z),
                             np.full(n, -100.0) - z, np.full(n, 100.0) - z)


class Cases:
    """``LocalCases``' calls for ``Distance`` cases: an iterate is z itself."""

    def __init__(self, cases):
        self.cases = cases

    def linearise(self, ys):
        return [c.linearise(y) for c, y in zip(self.cases, ys)]

    def broken(self, ys, dz, known):
        return [(np.zeros(0, int), np.zeros((0, len(dz))), np.zeros(0), np.zeros(0),
                 np.zeros(0)) for _ in self.cases]

    def trial(self, ys, dz):
        out = []
        for c, y in zip(self.cases, ys):
            z = y + dz
            out.append(dc.Trial(float((z - c.a) @ (z - c.a)), 0.0, c.over(z), z))
        return out


def master(cases, combine, z0, weights=None, regret=None, nominal=None, on=Cases):
    n = len(cases)
    comb = dc.Combination(combine, np.full(n, 1.0 / n) if weights is None else np.array(weights),
                          0.0, np.zeros((len(z0), len(z0))), regret, nominal)
    z0 = np.asarray(z0, float)
    return dc.sqp(on(cases), comb, [z0.copy() for _ in cases], z0, tol=1e-10, max_iter=100)


def test_the_worst_of_two_distances_is_least_at_their_midpoint():
    a, b = np.array([0.0, 0.0]), np.array([2.0, 1.0])
    ans = master([Distance(a), Distance(b)], "worst", [3.0, -2.0])
    assert ans.status == "converged"
    np.testing.assert_allclose(ans.z, (a + b) / 2, atol=1e-6)
    assert ans.objective == pytest.approx(((a - b) @ (a - b)) / 4, rel=1e-8)


def test_a_bound_row_holds_where_the_unbounded_answer_passes_it():
    # the mean of |z - a|^2 and |z - b|^2 is least at (1, 0); the row z0 <= 0.4 holds it there
    a, b = np.array([0.0, 0.0]), np.array([2.0, 0.0])
    ans = master([Distance(a, [[1.0, 0.0]], -np.inf, 0.4), Distance(b)], "mean", [0.0, 1.0])
    assert ans.status == "converged"
    np.testing.assert_allclose(ans.z, [0.4, 0.0], atol=1e-7)


def test_a_start_past_a_row_is_brought_back_within_it():
    ans = master([Distance([0.0], [[1.0]], 1.0, np.inf)], "mean", [-3.0])
    assert ans.status == "converged"
    np.testing.assert_allclose(ans.z, [1.0], atol=1e-7)


def test_the_regret_bound_holds_the_nominal_case_on_its_sphere():
    # the mean's optimum, the midpoint, costs case 0 |a - b|^2 / 4 = 1; bounded by r^2 = 0.25
    # the answer is the point of the sphere |z - a| = r nearest the midpoint
    a, b = np.array([0.0, 0.0]), np.array([2.0, 0.0])
    ans = master([Distance(a), Distance(b)], "mean", [1.0, 0.5], regret=0.25, nominal=0)
    assert ans.status == "converged"
    np.testing.assert_allclose(ans.z, [0.5, 0.0], atol=1e-6)


class Curved:
    """|z - a|^2 with the curved row z0 + z1^2 <= 0: a step along z1 that its linearisation
    holds breaks it by the step's square."""

    def __init__(self, a):
        self.a = np.asarray(a, float)

    def row(self, z):
        return z[0] + z[1] ** 2

    def linearise(self, z):
        g = self.row(z)
        return dc.Linearised(float((z - self.a) @ (z - self.a)), 2 * (z - self.a),
                             2 * np.eye(2), np.arange(1), np.array([[1.0, 2 * z[1]]]),
                             np.array([-np.inf]), np.array([-g]), np.zeros(1), 0.0,
                             max(0.0, g), np.full(2, -100.0) - z, np.full(2, 100.0) - z)


class CurvedCases(Cases):
    def trial(self, ys, dz):
        out = []
        for c, y in zip(self.cases, ys):
            z, predicted = y + dz, c.row(y) + np.array([1.0, 2 * y[1]]) @ dz
            out.append(dc.Trial(float((z - c.a) @ (z - c.a)), 0.0, max(0.0, c.row(z)), z,
                                np.array([c.row(z) - predicted])))
        return out


def test_a_row_worth_more_than_its_penalty_is_not_traded_for_the_objective():
    # a = (100, 1): at the answer the row's multiplier is about 200, twenty times the
    # merit's first penalty; the answer on z0 = -z1^2 has z1 = 1 / (1 + lambda), lambda =
    # 200 + 2 z1^2 (its stationarity), so z1 = 0.0049752
    ans = master([Curved([100.0, 1.0])], "mean", [0.0, 0.0], on=CurvedCases)
    assert ans.status == "converged"
    z1 = 1.0 / 201.0
    for _ in range(5):
        z1 = 1.0 / (201.0 + 2.0 * z1 ** 2)
    np.testing.assert_allclose(ans.z, [-z1 ** 2, z1], atol=1e-4)
    assert ans.objective == pytest.approx((z1 ** 2 + 100.0) ** 2 + (z1 - 1.0) ** 2, rel=1e-9)
    # at no iterate is the row broken for the objective (with the penalty at its first
    # value the iterates went to z0 = 95 and stayed broken by the row's 95)
    assert max(o.primal for o in ans.history) < 1e-9


class Signalled(Cases):
    """Cases that send this process a SIGINT as the third outer iteration begins."""

    calls = 0

    def linearise(self, ys):
        Signalled.calls += 1
        if Signalled.calls == 3:
            os.kill(os.getpid(), signal.SIGINT)
        return super().linearise(ys)


def test_a_signal_stops_the_solve_at_its_last_iterate():
    from subopt import interrupt
    a, b = np.array([0.0, 0.0]), np.array([2.0, 1.0])
    try:
        with interrupt.handle_signals():
            # far from the answer: the trust region (radius 1 at first) takes several steps
            ans = master([Distance(a), Distance(b)], "worst", [30.0, -20.0], on=Signalled)
    finally:
        interrupt.reset()
    # the iteration the signal came in ends; the next does not begin
    assert ans.status == "interrupted" and len(ans.history) == 3
    far = ((np.array([30.0, -20.0]) - a) ** 2).sum()
    assert ans.objective == pytest.approx(max(((ans.z - a) ** 2).sum(), ((ans.z - b) ** 2).sum()))
    assert ans.objective < far


class Follows:
    """A case block whose trial follows a step or not, counting its trials."""

    def __init__(self, follows: bool):
        self.follows, self.tried = follows, 0

    def trial(self, y, dz):
        self.tried += 1
        return dc.Trial(0.0, 0.0, 0.0, y + dz) if self.follows else None


def test_a_step_one_case_cannot_follow_is_not_tried_on_the_cases_after_it():
    blocks = [Follows(True), Follows(False), Follows(True)]
    out = dc.trials(((b, np.zeros(2)) for b in blocks), np.ones(2))
    assert out[0] is not None and out[1] is None and out[2] is None
    assert [b.tried for b in blocks] == [1, 1, 0]


def test_a_qp_with_no_answer_leaves_no_solver_behind_for_the_next_of_its_shape():
    H, A = np.eye(2), np.array([[1.0, 0.0], [1.0, 0.0]])
    cache = {}
    x0_at_least_1_and_at_most_0 = {"h": H, "g": np.zeros(2), "a": A, "lba": [1.0, -np.inf],
                                   "uba": [np.inf, 0.0], "lbx": [-10.0] * 2, "ubx": [10.0] * 2}
    assert dc._dense_qp(cache, x0_at_least_1_and_at_most_0) is None and not cache
    # min |x|^2 / 2 + x0 + x1 with -1 <= x0 <= 1: the unconstrained minimum (-1, -1)
    sol = dc._dense_qp(cache, {**x0_at_least_1_and_at_most_0, "g": np.ones(2),
                               "lba": [-1.0, -1.0], "uba": [1.0, 1.0]})
    assert np.allclose(sol["x"], [-1.0, -1.0], atol=1e-12) and len(cache) == 1


def test_the_master_qp_solver_prints_nothing_to_the_terminal():
    """qpOASES prints its banner wherever a solver's memory is made: a robust solve's
    terminal would show it once a QP shape. Run in a process of its own, whose standard
    output is the terminal's as in a user's run (pytest's capture replaces sys.stdout)."""
    code = ("import numpy as np\nfrom subopt.ocp import decomposed as dc\n"
            "sol = dc._dense_qp({}, {'h': np.eye(2), 'g': np.ones(2), 'a': np.ones((1, 2)), "
            "'lba': [-1.0], 'uba': [1.0], 'lbx': [-10.0] * 2, 'ubx': [10.0] * 2})\n"
            "print(*sol['x'])\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert [float(v) for v in out.split()] == pytest.approx([-0.5, -0.5], abs=1e-12)


def test_a_row_keeps_its_place_in_the_master_qp_until_the_rows_outgrow_the_places():
    places = dc.Places()
    assert list(places.of(["a", "b", "c"])) == [0, 1, 2] and places.size == dc.PLACES_QUANTUM
    assert list(places.of(["c", "d"])) == [2, 3]   # c where it was, d after every other
    assert list(places.of(["b"])) == [1]
    more = [("row", i) for i in range(40)]
    assert list(places.of(more)) == list(range(40))   # laid out anew from these rows
    assert places.size >= dc.PLACES_GROWTH * 40 and places.size % dc.PLACES_QUANTUM == 0


def _one_case(rows: dict) -> dc.Linearised:
    """|dz - (3, 3)|^2 / 2 with the named rows on dz, lo <= D dz <= hi at price p (0: hard)."""
    table = {"hard": ([1.0, 0.0], -np.inf, 1.0, 0.0), "soft": ([0.0, 1.0], -np.inf, 0.5, 0.2),
             "broken": ([0.0, 1.0], 0.5, np.inf, 0.0)}
    ids = {"hard": 0, "soft": 1, "broken": 2}
    D, lo, hi, price = (np.array([table[r][k] for r in rows], dtype=float).reshape(len(rows), -1)
                        for k in range(4))
    return dc.Linearised(0.0, np.array([-3.0, -3.0]), np.eye(2), np.array([ids[r] for r in rows]),
                         D, lo.ravel(), hi.ravel(), price.ravel(), 0.0, 0.0,
                         np.full(2, -100.0), np.full(2, 100.0))


@pytest.mark.parametrize("rows, dz", [
    (["hard"], [1.0, 3.0]),
    # the elastic row passed while the objective's slope exceeds its price: dz1 - 3 = -0.2
    (["hard", "soft"], [1.0, 2.8]),
    # the hard row gone, its place a free row; a row broken at dz = 0 elastic at nu = 10
    (["soft", "broken"], [3.0, 2.8]),
    (["broken"], [3.0, 3.0]),
])
def test_the_master_qp_s_answer_is_the_hand_solved_one_wherever_its_rows_were_placed(rows, dz):
    comb = dc.Combination("mean", np.array([1.0]), 0.0, np.zeros((2, 2)))
    lam = {"epi": np.ones(1), "regret": 0.0}
    L = _one_case(rows)
    fresh = dc._master_qp(comb, [L], np.zeros(2), lam, [dc.Rows(L.D, L.lo, L.hi, L.price, L.rows)],
                          10.0, 10.0, dc.MasterLayout())
    assert np.allclose(fresh["dz"], dz, atol=1e-6)
    # the same QP after every other row set of the table, on the places they left behind
    layout = dc.MasterLayout()
    for before in (["hard", "soft"], ["soft", "broken"], ["broken"], ["hard"]):
        B = _one_case(before)
        dc._master_qp(comb, [B], np.zeros(2), lam, [dc.Rows(B.D, B.lo, B.hi, B.price, B.rows)],
                      10.0, 10.0, layout)
    again = dc._master_qp(comb, [L], np.zeros(2), lam, [dc.Rows(L.D, L.lo, L.hi, L.price, L.rows)],
                          10.0, 10.0, layout)
    assert np.allclose(again["dz"], dz, atol=1e-6)
    assert again["predicted"] == pytest.approx(fresh["predicted"], rel=1e-9)
    assert len(layout.solvers) == 1   # one shape throughout: each QP started from the last


def test_a_worker_without_a_case_s_block_says_so_rather_than_building_nothing():
    pytest.importorskip("distributed")
    from subopt.sweep import robust as on_dask
    answer = on_dask.call_each([(("another problem", 0), None, (np.zeros(3),))], "linearise")
    assert isinstance(answer, on_dask.Missing) and answer.at == (0,)


# -- the boat -----------------------------------------------------------------------------
def robust(sc, cases, combine="mean", method="decomposed", **changes):
    return robust_of(sc, cases, combine, method=method, **changes)


@pytest.fixture(scope="module")
def rise():
    return load_scenario(SCENARIOS / "emergency_rise.yaml")


@pytest.fixture(scope="module")
def nominal(rise):
    return solve(rise, quiet=True)


TWO = [RobustCase("nominal"), fault_case("MBT3", "blow", "shut")]


@pytest.mark.parametrize("combine", ["mean", "worst"])
def test_the_decomposed_solve_reaches_the_monolithic_nlp_s_optimum(rise, nominal, combine):
    opt = robust(rise, TWO, combine)
    d = dc.solve_decomposed(rise, opt, nominal, QUIET)
    m = solve_robust(rise, opt, nominal, QUIET)
    assert d.status == m.status == "converged"
    assert d.objective == pytest.approx(m.objective, rel=1e-4)
    for a, b in zip(d.robust.cases, m.robust.cases):   # and so does every case's own
        assert a.objective == pytest.approx(b.objective, rel=1e-3)
    history = d.robust.decomposition["history"]
    assert history[-1]["primal"] < dc.PRIMAL_TOL and history[-1]["dual"] < dc.DUAL_TOL


def test_one_nominal_case_solved_case_by_case_is_the_nominal_optimum(rise, nominal):
    res = dc.solve_decomposed(rise, robust(rise, [RobustCase("nominal")]), nominal, QUIET)
    assert res.status == "converged"
    # to IPOPT's tolerance on the nominal solve (the SQP's answer is 3e-5 lower: IPOPT stops
    # where the last intervals barely change the objective)
    assert res.objective == pytest.approx(nominal.objective, rel=1e-4)
    assert res.objective <= nominal.objective
    np.testing.assert_allclose(res.Z, nominal.Z, atol=2e-2)   # 0.01 at the last interval


def test_a_fault_after_the_horizon_leaves_its_case_nominal_case_by_case(rise, nominal):
    late = fault_case("MBT3", "blow", "shut", at=33.0)   # after the 30 s horizon
    res = dc.solve_decomposed(rise, robust(rise, [RobustCase("nominal"), late]), nominal, QUIET)
    assert res.status == "converged"
    assert res.objective == pytest.approx(nominal.objective, rel=1e-4)
    a, b = res.robust.cases
    assert a.objective == pytest.approx(b.objective, rel=1e-9)


def test_a_case_s_condensing_equals_the_sparse_lu_s_and_its_trial_meets_its_equations(
        rise, nominal):
    opt = robust(rise, TWO)
    shared = dc.Shared(rise, opt, nominal.nlp.prob, nominal.standard)
    block = dc.build_block(dc.CaseSpec(rise, opt, 1, nominal.t_grid, nominal.Z), shared)
    y, ok = block.start()
    assert ok
    lin = block.linearise(y)
    h, g, _, a, A_U = block._lin(y, block.p)
    M = np.array(ca.solve(ca.DM(block._lin.f.sparsity_out(3), a), ca.DM(A_U), "csparse"))
    np.testing.assert_allclose(block._D, -M[block._bounded], atol=1e-12)
    T = block._T
    H = np.array(ca.DM(block._lin.f.sparsity_out(0), h))
    np.testing.assert_allclose(lin.hessian, T.T @ H @ T, atol=1e-12)
    np.testing.assert_allclose(lin.gradient, T.T @ g, atol=1e-12)
    trial = block.trial(y, np.full(len(block.U), 1e-3))
    assert np.max(np.abs(block._residual(trial.y, block.p)[0])) < dc.NEWTON_TOL


THREE = TWO + [fault_case("MBT4", "vent", "stuck")]

#: Cases that share a template two by two: a shut free valve and a scheduled valve's failure
#: (MBT1's blow, off its schedule), and two valves stuck in one interval.
ON_TEMPLATES = [RobustCase("nominal"), fault_case("MBT3", "blow", "shut"),
                fault_case("MBT1", "blow", "open", at=6.0),
                fault_case("MBT2", "blow", "stuck", at=4.0),
                fault_case("MBT5", "vent", "stuck", at=4.0)]


def test_a_case_on_its_boat_s_shared_nlp_is_the_case_on_an_nlp_of_its_own(rise, nominal):
    """Every block but the first built on a FaultedNlp (its faults as parameters) gives the
    numbers of one built on the case's own NLP, to rounding: the same start, linearisation
    and trial, and the same answer also after another case set its parameters on the shared
    NLP."""
    opt = robust(rise, ON_TEMPLATES)
    shared, own = (dc.Shared(rise, opt, nominal.nlp.prob, nominal.standard) for _ in range(2))
    own.template_key = lambda index, t_grid: None
    specs = [dc.CaseSpec(rise, opt, i, nominal.t_grid, nominal.Z)
             for i in range(len(ON_TEMPLATES))]
    keys = [shared.template_key(i, nominal.t_grid) for i in range(len(specs))]
    assert keys[0] is None and keys[1] == keys[2] != keys[3] == keys[4]
    pairs = [(dc.build_block(s, shared), dc.build_block(s, own)) for s in specs]
    assert len(shared.templates) == 2
    same = dict(rtol=1e-12, atol=1e-12)
    dz = np.full(len(pairs[0][0].U), 1e-3)
    for a, b in pairs:
        (ya, ok_a), (yb, ok_b) = a.start(), b.start()
        assert ok_a and ok_b
        np.testing.assert_allclose(ya, yb, **same)
        La, Lb = a.linearise(ya), b.linearise(yb)
        for name in ("hessian", "gradient", "D", "lo", "hi", "rows"):
            np.testing.assert_allclose(getattr(La, name), getattr(Lb, name), **same)
        np.testing.assert_allclose(a.trial(ya, dz).y, b.trial(yb, dz).y, **same)
    # case 1's template last set to case 2's parameters: its answer is still its own
    (a, b), boat = pairs[1], opt.robust.cases[1].boat
    fa, fb = (blk.finish(blk.start()[0], nominal.t_grid, nominal.Z, rise, boat) for blk in (a, b))
    assert fa.objective == pytest.approx(fb.objective, rel=1e-12)
    np.testing.assert_allclose(fa.X, fb.X, **same)


class KillingReport:
    """A reporter that kills one of the cluster's workers at the second outer iteration."""

    quiet, verbose = True, False

    def __init__(self, client):
        self.client, self.killed = client, None

    def step(self, text):
        if text.startswith("-- outer 1:") and self.killed is None:
            self.killed = min(self.client.scheduler_info()["workers"])
            pid = self.client.run(os.getpid, workers=[self.killed])[self.killed]
            os.kill(pid, signal.SIGKILL)

    def start(self, label):
        pass

    def update(self, text, force=False):
        pass

    def end(self, text):
        pass

    def notice(self, text):
        pass


def killed_run() -> dict:
    """The three-case plan in this process and on two local Dask workers, one of them killed
    at the second outer iteration: what each gave (run in a process of its own: a Dask
    client leaves threads behind, and a process with threads does not fork the drawing
    processes that later tests start)."""
    from subopt.sweep.robust import DaskEngine
    sc = load_scenario(SCENARIOS / "emergency_rise.yaml")
    nominal = solve(sc, quiet=True)
    opt = robust(sc, THREE, "worst")
    here = dc.solve_decomposed(sc, opt, nominal, QUIET)
    with DaskEngine(workers=2) as engine:
        report = KillingReport(engine.client)
        there = dc.solve_decomposed(sc, opt, nominal, report, engine)
    return {"killed": report.killed, "status": [here.status, there.status],
            "outer": [r.robust.decomposition["outer_iterations"] for r in (here, there)],
            "objective": [here.objective, there.objective],
            "dZ": float(np.abs(there.Z - here.Z).max())}


@pytest.mark.slow
def test_a_worker_killed_during_the_solve_costs_time_not_the_answer():
    pytest.importorskip("distributed")
    code = ("import json; from tests.test_decomposed import killed_run; "
            "print(json.dumps(killed_run()))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=900, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["killed"] is not None
    assert out["status"] == ["converged", "converged"]
    # the same iterates: every case's work is the same function of its iterate wherever it runs
    assert out["outer"][0] == out["outer"][1]
    assert out["objective"][1] == pytest.approx(out["objective"][0], rel=1e-9)
    assert out["dZ"] < 1e-7
