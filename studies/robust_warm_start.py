"""The robust solve's warm start from the nominal optimum: its iterations and time against
IPOPT's initial barrier parameter, side by side from one nominal optimum.

    python -m studies.robust_warm_start [--scenario robust_rise] [--mu 1e-6,1e-4,1e-3,1e-2] [--usual]

Why: after the tanks' head was tilted with the hull, the robust NLP started from the nominal
optimum with ``IPOPT_WARM`` (mu_init 1e-6) stalled (robust_rise: 160 iterations ending
infeasible, then 63 with the usual options). Each run solves the robust plan from the same
nominal optimum with ``IPOPT_ROBUST``'s other options and the given ``mu_init``; ``--usual``
adds a run with the usual (cold) options. What it found is in docs/performance.md, *Robust
plans* (*The robust warm start*).
"""
from __future__ import annotations

import argparse
import dataclasses
import time

import subopt.ocp.robust as robust
from subopt.ocp.solve import _solve, resimulate
from subopt.progress import QUIET
from subopt.scenario import load_scenario


def run(sc, nominal, mu: float | None) -> str:
    """One robust solve: with mu_init ``mu``, or with the usual options if None."""
    opts, Nlp = robust.IPOPT_ROBUST, robust.RobustNlp
    if mu is None:
        class Cold(Nlp):
            def __init__(self, *a, **k):
                super().__init__(*a, **{**k, "warm": False})
        robust.RobustNlp = Cold
    else:
        robust.IPOPT_ROBUST = {**opts, "mu_init": mu}
    try:
        t = time.perf_counter()
        r = robust.solve_robust(sc, sc.optimisation, nominal, QUIET)
        wall = time.perf_counter() - t
    finally:
        robust.IPOPT_ROBUST, robust.RobustNlp = opts, Nlp
    passes = ", ".join(f"{p['status']} after {p['iterations']}"
                       for p in r.passes[len(nominal.passes):])
    return (f"{'usual options' if mu is None else f'mu_init {mu:g}':>16}: {r.status}, "
            f"{passes}; {wall:.1f} s with the cases' re-simulations; objective {r.objective:.10g}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="robust_rise")
    ap.add_argument("--mu", default="1e-6,1e-4,1e-3,1e-2")
    ap.add_argument("--usual", action="store_true")
    a = ap.parse_args(argv)
    sc = load_scenario(a.scenario)
    nominal_opt = dataclasses.replace(sc.optimisation, robust=None)
    nominal = resimulate(_solve(sc, nominal_opt, QUIET, None, None), QUIET)
    print(f"{sc.name}: nominal optimum {nominal.status} after {nominal.iterations} iterations")
    for mu in [float(m) for m in a.mu.split(",")] + ([None] if a.usual else []):
        print(run(sc, nominal, mu), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
