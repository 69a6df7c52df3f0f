"""Robust-plan benchmark: the solve's time against its number of cases, decomposed by case
against the monolithic NLP, side by side in one run.

    python -m benchmarks.robust [--quick] [--cases 1 2 4 8 16 25] [--json FILE]

Every run plans the default emergency rise (``scenarios/emergency_rise.yaml``, N = 30) with
``worst`` for n cases taken in order from ``scenarios/robust_single_faults.yaml``'s set (the
nominal boat, then every free valve shut, open and stuck from 0 s: 25 cases). Each count is
solved from the same nominal optimum (computed once):

* ``decomposed`` in this process (one worker) and on a local Dask cluster of two workers
  (``--no-dask``: not); the steady part, the outer iterations, is timed apart from the start
  (building the cases on the workers);
* ``monolithic`` (IPOPT on one NLP of every case) up to ``MONOLITHIC_UP_TO`` cases: beyond it,
  it does not converge in reasonable time (docs/performance.md, *Robust plans*).

Reported per run: its status, outer (or IPOPT) iterations, the solve's wall time, the time per
case per outer iteration, and the objective; per count, the objectives' relative difference
between the methods where both converged and the two workers' speed-up on the outer
iterations. A run that did not converge is listed and not counted in any ratio.
"""
from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")   # as subopt sets it, before anything loads casadi

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "robust_single_faults.yaml"
COUNTS = (1, 2, 4, 8, 16, 25)
MONOLITHIC_UP_TO = 4


def run(counts, dask: bool = True) -> dict:
    from subopt.ocp.decomposed import solve_decomposed
    from subopt.ocp.robust import solve_robust
    from subopt.ocp.solve import solve
    from subopt.progress import QUIET
    from subopt.scenario import load_scenario

    sc = load_scenario(SCENARIO)
    every = sc.optimisation.robust
    nominal = solve(sc, dataclasses.replace(sc.optimisation, robust=None), quiet=True)
    engine = None
    if dask:
        from subopt.sweep.robust import DaskEngine
        engine = DaskEngine(workers=2)
    rows = []
    try:
        for n in counts:
            rb = dataclasses.replace(every, cases=every.cases[:n], weights=(1.0 / n,) * n,
                                     regret_max=every.regret_max if n > 1 else None)
            opt = dataclasses.replace(sc.optimisation, robust=rb)
            rows.append(_timed("decomposed", 1, n, lambda: solve_decomposed(
                sc, opt, nominal, QUIET)))
            if engine is not None:
                rows.append(_timed("decomposed", engine.workers, n, lambda: solve_decomposed(
                    sc, opt, nominal, QUIET, engine)))
            if n <= MONOLITHIC_UP_TO:
                rows.append(_timed("monolithic", 1, n, lambda: solve_robust(
                    sc, opt, nominal, QUIET)))
    finally:
        if engine is not None:
            engine.close()
    return {"scenario": str(SCENARIO.relative_to(ROOT)), "nominal_solve_s": nominal.solve_time,
            "machine": {"cpus": os.cpu_count(), "python": platform.python_version()},
            "rows": rows, "ratios": _ratios(rows)}


def _timed(method: str, workers: int, n: int, call) -> dict:
    t0 = time.perf_counter()
    res = call()
    wall = time.perf_counter() - t0
    d = res.robust.decomposition
    if d is not None:
        outer = d["history"]
        steady = sum(o["wall_s"] for o in outer)
        its = len(outer)
    else:
        passes = [p for p in res.passes if not str(p.get("stage", "")).startswith("nominal")]
        steady = sum(p["wall_s"] for p in passes)
        its = sum(p["iterations"] for p in passes)
    return {"method": method, "workers": workers, "cases": n, "status": res.status,
            "iterations": its, "wall_s": wall, "steady_s": steady,
            "per_case_iteration_s": steady / max(its, 1) / n, "objective": res.objective}


def _ratios(rows: list[dict]) -> list[dict]:
    """Per count: the methods' objectives against each other, two workers against one."""
    out = []
    for n in sorted({r["cases"] for r in rows}):
        ok = {(r["method"], r["workers"]): r for r in rows
              if r["cases"] == n and r["status"] == "converged"}
        one, two, mono = ok.get(("decomposed", 1)), ok.get(("decomposed", 2)), ok.get(
            ("monolithic", 1))
        out.append({
            "cases": n,
            "objective_vs_monolithic": (one["objective"] / mono["objective"] - 1.0
                                        if one and mono else None),
            "two_workers_speedup": one["steady_s"] / two["steady_s"] if one and two else None,
            "time_vs_monolithic": one["wall_s"] / mono["wall_s"] if one and mono else None})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1, 2 and 4 cases only")
    ap.add_argument("--cases", type=int, nargs="+", help=f"the case counts [{COUNTS}]")
    ap.add_argument("--no-dask", action="store_true", help="no run on Dask workers")
    ap.add_argument("--json", type=Path, help="write the results here")
    a = ap.parse_args(argv)
    counts = a.cases or ((1, 2, 4) if a.quick else COUNTS)
    out = run(counts, dask=not a.no_dask)
    print(f"robust plan of {out['scenario']} (worst), nominal solve {out['nominal_solve_s']:.2f} s")
    print(f"{'method':>10} {'workers':>7} {'cases':>5} {'status':>11} {'iter':>5} {'wall [s]':>9} "
          f"{'steady [s]':>10} {'per case-it [ms]':>16} {'objective':>12}")
    for r in out["rows"]:
        print(f"{r['method']:>10} {r['workers']:>7} {r['cases']:>5} {r['status']:>11} "
              f"{r['iterations']:>5} {r['wall_s']:>9.1f} {r['steady_s']:>10.1f} "
              f"{1e3 * r['per_case_iteration_s']:>16.1f} {r['objective'] or float('nan'):>12.6g}")
    show = lambda v, f: "–" if v is None else format(v, f)  # noqa: E731
    print(f"{'cases':>5} {'objective vs monolithic':>24} {'time vs monolithic':>19} "
          f"{'2 workers speed-up':>19}")
    for r in out["ratios"]:
        print(f"{r['cases']:>5} {show(r['objective_vs_monolithic'], '+.2e'):>24} "
              f"{show(r['time_vs_monolithic'], '.2f'):>19} "
              f"{show(r['two_workers_speedup'], '.2f'):>19}")
    if a.json:
        a.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
