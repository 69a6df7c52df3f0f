"""The decomposed robust solve's master QPs: the time and accuracy of CasADi's dense QP
plugins on the very QPs a solve poses, side by side in one run.

    python -m studies.robust_master_qp [--cases 8] [--solvers qpoases,daqp,piqp,proxqp]

Why: at 8 cases the master's QPs (about 240 shared variables, 1,000-1,500 rows) are a third
to two fifths of an outer iteration's time, and they are solved in series with the cases'
calls, so they bound what more workers can give. The study solves the first ``--cases``
cases of ``robust_single_faults`` once, recording every master QP as posed and the time the
solve's own qpOASES took for it; then it solves each recorded QP again with every solver:

* ``as solved``: qpOASES with one solver object per QP shape, as the solve keeps them (an
  object called again on a QP of its shape starts from its last working set);
* ``<plugin> cold``: a new solver object per QP;
* ``qpoases one shape``: every QP padded to the largest shape (free rows, variables fixed at
  zero), so that one object takes them all.

Reported per solver: total time, QPs it failed, the largest objective difference from the
solve's own answer (relative) and the largest row or bound violation. What it found is in
docs/performance.md, *Robust plans* (*The master's QP*).
"""
from __future__ import annotations

import argparse
import dataclasses
import time

import casadi as ca
import numpy as np

from subopt.ocp import decomposed as dc
from subopt.ocp.core import silenced_stdout
from subopt.ocp.solve import solve
from subopt.progress import QUIET
from subopt.scenario import load_scenario

SCENARIO = "scenarios/robust_single_faults.yaml"
OPTIONS = {"qpoases": {"printLevel": "none", "error_on_fail": False},
           "daqp": {"error_on_fail": False}, "piqp": {"error_on_fail": False},
           "proxqp": {"error_on_fail": False, "proxqp": {"eps_abs": 1e-9}}}


@dataclasses.dataclass
class Posed:
    """One master QP as the solve posed it, its qpOASES time and answer there."""

    args: dict
    wall_s: float
    x: np.ndarray


def record(n_cases: int) -> list[Posed]:
    """Every master QP of the decomposed solve of the first ``n_cases`` cases."""
    sc = load_scenario(SCENARIO)
    every = sc.optimisation.robust
    nominal = solve(sc, dataclasses.replace(sc.optimisation, robust=None), quiet=True)
    rb = dataclasses.replace(every, cases=every.cases[:n_cases],
                             weights=(1.0 / n_cases,) * n_cases)
    opt = dataclasses.replace(sc.optimisation, robust=rb)
    posed, solved = [], dc._dense_qp

    def recorded(cache, args):
        t = time.perf_counter()
        sol = solved(cache, args)
        if sol is not None:
            posed.append(Posed(dict(args), time.perf_counter() - t, sol["x"]))
        return sol

    dc._dense_qp = recorded
    try:
        res = dc.solve_decomposed(sc, opt, nominal, QUIET)
    finally:
        dc._dense_qp = solved
    print(f"{n_cases} cases: {res.status}, {len(posed)} QPs, "
          f"{sum(p.wall_s for p in posed):.2f} s of qpOASES in the solve")
    return posed


def _new(plugin: str, n: int, m: int):
    with silenced_stdout():   # qpOASES' banner
        return ca.conic("q", plugin, {"h": ca.Sparsity.dense(n, n),
                                      "a": ca.Sparsity.dense(m, n)}, OPTIONS[plugin])


def _padded(args: dict, N: int, M: int) -> dict:
    n, m = args["h"].shape[0], args["a"].shape[0]
    H, A = np.eye(N), np.zeros((M, N))
    H[:n, :n], A[:m, :n] = args["h"], args["a"]

    def pad(v, k, fill):
        return np.concatenate([np.ravel(v), np.full(k, fill)])
    return {"h": H, "a": A, "g": pad(args["g"], N - n, 0.0),
            "lba": pad(args["lba"], M - m, -np.inf), "uba": pad(args["uba"], M - m, np.inf),
            "lbx": pad(args["lbx"], N - n, 0.0), "ubx": pad(args["ubx"], N - n, 0.0)}


def _objective(args, x):
    return 0.5 * x @ args["h"] @ x + np.ravel(args["g"]) @ x


def _violation(args, x):
    ax = args["a"] @ x
    parts = [np.ravel(args["lba"]) - ax, ax - np.ravel(args["uba"]),
             np.ravel(args["lbx"]) - x, x - np.ravel(args["ubx"])]
    return max(float(np.max(p, initial=0.0)) for p in parts)


def replay(posed: list[Posed], name: str, plugin: str, objects: str) -> str:
    """Every posed QP solved again: ``objects`` 'shape' (one object per shape, as the
    solve), 'cold' (one per QP) or 'one' (every QP padded to the largest shape)."""
    N = max(p.args["h"].shape[0] for p in posed)
    M = max(p.args["a"].shape[0] for p in posed)
    cache, wall, failed, dobj, viol = {}, 0.0, 0, 0.0, 0.0
    for p in posed:
        n, m = p.args["h"].shape[0], p.args["a"].shape[0]
        if objects == "one":
            qp, args = cache.setdefault("one", _new(plugin, N, M)), _padded(p.args, N, M)
        elif objects == "shape":
            qp, args = cache.setdefault((n, m), _new(plugin, n, m)), p.args
        else:
            qp, args = _new(plugin, n, m), p.args
        t = time.perf_counter()
        with silenced_stdout():   # qpOASES' banner at its first solve
            out = qp(**args)
        wall += time.perf_counter() - t
        x = np.array(out["x"]).ravel()[:n]
        if not (qp.stats().get("success") and np.all(np.isfinite(x))):
            failed += 1
            continue
        ref = _objective(p.args, p.x)
        dobj = max(dobj, abs(_objective(p.args, x) - ref) / (1.0 + abs(ref)))
        viol = max(viol, _violation(p.args, x))
    return f"{name:22s} {wall:8.2f} {failed:6d} {dobj:14.2e} {viol:12.2e}"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=8)
    ap.add_argument("--solvers", default="qpoases,daqp,piqp,proxqp",
                    help="CasADi conic plugins to solve every QP cold with")
    a = ap.parse_args(argv)
    posed = record(a.cases)
    print(f"{'solver':22s} {'wall [s]':>8s} {'failed':>6s} {'objective diff':>14s} "
          f"{'violation':>12s}")
    print(replay(posed, "qpoases as solved", "qpoases", "shape"))
    print(replay(posed, "qpoases one shape", "qpoases", "one"))
    for plugin in a.solvers.split(","):
        print(replay(posed, f"{plugin} cold", plugin, "cold"))


if __name__ == "__main__":
    main()
