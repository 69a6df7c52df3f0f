"""Re-plans against the size of the upset, for two warm starts of IPOPT, and how degenerate
the optimum they restart from is.

    python -m studies.replan [-N 100] [--offsets 0,0.03,0.3,1,-1,3,-3] [--json FILE]
    python -m studies.replan -N 30,50,100 --offsets 0,0.03,0.1,0.3,1,-0.1,-1

Solves the default emergency rise at N intervals (each N in turn), then re-plans it
(``Nlp.resolve``) from initial states offset by s x (1 deg more roll, 3 m deeper) for each s,
with the two warm starts below. With several N it ends with the grids side by side for the
default warm start: which grid re-plans within a time budget, and up to what upset.

* ``subopt``: the default warm start of a re-plan (``IPOPT_NEAR``: the previous primal
  point, a barrier parameter of 1e-6 / 11, the bound multipliers restarted at 1e-3);
* ``primal-dual``: IPOPT's own ``warm_start_init_point``, the previous multipliers too (bound
  multipliers included), at a barrier parameter of 1e-8, near the answer's: the start an
  interior point method would need for a re-plan in a few iterations.

Each cell is iterations / wall seconds (``!`` and the status when it did not converge, ``R``
when the warm attempt failed and the re-plan ran again cold, both counted). Measure with
nothing else running.

The optimum's complementarity tells why neither reaches a re-plan in 3 or 4 iterations of
~55 ms (the issue's 0.2 s) at the benchmark's upset (s = 1): with scaled slacks s_i and
multipliers lam_i, an inequality is clearly active when s_i << |lam_i| and clearly inactive
when s_i >> |lam_i|; the ones within a factor of 10 or 100 are weakly active, and an
active-set (SQP) Newton step from the answer is not defined for them.
"""
from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")   # as subopt sets it, before anything loads casadi

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from benchmarks.solve_time import PERTURB, SCENARIO, machine, perturbed  # noqa: E402

OFFSETS = (0.0, 0.03, 0.3, 1.0, -1.0, 3.0, -3.0)
PUSH = 1e-9   # how far inside its bounds the warm start is pushed (primal and dual)
WARM_STARTS = {
    "subopt": None,
    "primal-dual": {"warm_start_init_point": "yes", "mu_init": 1e-8,
                    "warm_start_bound_push": PUSH, "warm_start_bound_frac": PUSH,
                    "warm_start_slack_bound_push": PUSH, "warm_start_slack_bound_frac": PUSH,
                    "warm_start_mult_bound_push": PUSH},
}


def use_warm_options(nlp, ipopt_warm: dict | None) -> None:
    """Build the NLP's solver with these IPOPT warm-start options (None: subopt's own, as a
    re-plan uses them), so that ``Nlp.resolve`` re-plans with them."""
    from subopt.ocp.nlp import solver_options
    if ipopt_warm is None:
        nlp.warm_solver(True, near=True)
        return
    nlp.warm, nlp.near = True, True
    nlp.use_solver_options(solver_options(nlp.opt, nlp.report.verbose, nlp.expand, warm=True,
                                          ipopt_warm=ipopt_warm))


def complementarity(nlp, it) -> dict:
    """How many of the NLP's inequality rows are active, inactive or weakly active at the
    iterate, in the scaled problem IPOPT sees (rows divided by their linear scale)."""
    opti = nlp.core.opti
    g, lam = (np.ravel(np.asarray(it.value(e), dtype=float)) for e in (opti.g, opti.lam_g))
    lo, hi = (np.ravel(np.asarray(it.value(e), dtype=float)) for e in (opti.lbg, opti.ubg))
    gs = np.ravel(np.asarray(opti.g_linear_scale, dtype=float))
    ineq = lo < hi
    slack = np.where(lam < 0, g - lo, hi - g)[ineq] / gs[ineq]
    ratio = np.log10(np.maximum(slack, 1e-300) / np.maximum(np.abs(lam[ineq] * gs[ineq]), 1e-300))
    return {"inequalities": int(ineq.sum()), "active": int((ratio < 0).sum()),
            "within_10x": int((np.abs(ratio) < 1).sum()),
            "within_100x": int((np.abs(ratio) < 2).sum()),
            "max_complementarity": float(np.max(slack * np.abs(lam[ineq] * gs[ineq])))}


def nominal(N: int):
    """The default rise solved at N intervals: the answer re-plans start from; None (and said
    so) if it did not converge."""
    from subopt.ocp.solve import solve
    from subopt.scenario.load import load_scenario
    sc = load_scenario(SCENARIO)
    r = solve(sc, dataclasses.replace(sc.optimisation, intervals=N), quiet=True)
    if r.status != "converged":
        print(f"the nominal solve did not converge ({r.status}): nothing to re-plan from")
        return None
    return r


def replans(N: int, offsets: list[float]) -> dict | None:
    """The nominal solve at N intervals and its re-plans at each offset with each warm start
    (printed as a table); None if the nominal solve did not converge."""
    r = nominal(N)
    if r is None:
        return None
    comp = complementarity(r.nlp, r.iterate)
    print(f"N = {N}: nominal solve {r.solve_time:.2f} s, {r.iterations} iterations; "
          f"inequalities {comp['inequalities']}, active {comp['active']}, slack and multiplier "
          f"within 10x {comp['within_10x']}, within 100x {comp['within_100x']}")
    cells: dict[str, list[dict]] = {}
    for name, options in WARM_STARTS.items():
        cells[name] = []
        use_warm_options(r.nlp, options)
        for s in offsets:
            if not r.nlp.warm:   # a cold retry switched the solver back: this warm start again
                use_warm_options(r.nlp, options)
            it = r.nlp.resolve(perturbed(r.nlp.prob, s), r.iterate)
            if it.status == "interrupted":
                raise KeyboardInterrupt
            cells[name].append({"offset": s, "status": it.status, "iterations": it.iterations,
                                "wall_s": it.wall_s, "retried_cold": it.retried})
    print(f"\n| offset x ({PERTURB['roll_deg']} deg, {PERTURB['depth_m']} m) | "
          + " | ".join(f"{n} its / s" for n in cells) + " |")
    print("|---" * (len(cells) + 1) + "|")
    for i, s in enumerate(offsets):
        print(f"| {s:g} | " + " | ".join(cell(runs[i]) for runs in cells.values()) + " |")
    print()
    return {"N": N, "complementarity": comp, "replans": cells}


def cell(c: dict) -> str:
    """One re-plan as iterations / seconds, flagged if it did not converge or ran again cold."""
    flag = ("" if c["status"] == "converged" else f" !{c['status']}") + (
        " R" if c["retried_cold"] else "")
    return f"{c['iterations']} / {c['wall_s']:.2f}{flag}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-N", default="100",
                    help="control intervals, or several separated by commas (default 100)")
    ap.add_argument("--offsets", default=",".join(str(s) for s in OFFSETS),
                    help="multiples of the benchmark's upset (1 deg of roll, 3 m of depth)")
    ap.add_argument("--json", metavar="FILE", help="write the results as JSON")
    a = ap.parse_args(argv)
    offsets = [float(s) for s in a.offsets.split(",")]
    grids = [int(n) for n in a.N.split(",")]

    results = [replans(N, offsets) for N in grids]
    done = [res for res in results if res is not None]
    if len(grids) > 1 and done:
        # the grids side by side, for the default warm start: where a re-plan fits in a budget
        print("default warm start (subopt), iterations / s:\n")
        print("| N | " + " | ".join(f"{s:g}" for s in offsets) + " |")
        print("|---" * (len(offsets) + 1) + "|")
        for res in done:
            print(f"| {res['N']} | " + " | ".join(cell(c) for c in res["replans"]["subopt"])
                  + " |")
    if a.json:
        out = done[0] if len(grids) == 1 and done else {"grids": done}
        Path(a.json).write_text(json.dumps({"machine": machine(), **out}, indent=1))
    return 0 if len(done) == len(grids) else 1

if __name__ == "__main__":
    sys.exit(main())
