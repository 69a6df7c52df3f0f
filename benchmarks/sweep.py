"""Sweep benchmark: cases per minute of ``subopt sweep`` solving N cases, side by side.

    python -m benchmarks.sweep [--quick] [--cases N] [--json FILE]

The sweep: the default emergency rise (N = 30 control intervals) with K'vw, the initial depth
and the initial speed random (``SWEEP``), ``job: solve``, every case solved. It runs on a local
Dask cluster of 1 and of 2 worker processes, each way:

* ``reuse``: as ``subopt sweep`` runs it: each worker solves the nominal once, and every case
  on that NLP (its numbers as parameters, from the nominal optimum);
* ``own NLP``: each case by ``subopt solve``'s own path (its standard run, grids and passes,
  an NLP built for it), the model taking K'vw as an input: one compiled library for all;
* ``own model`` (not with ``--quick``; on the first ``OWN_MODEL_CASES`` cases): as before the
  sweep existed: K'vw a number in the model, so each case compiles its own library (each run
  with an empty library cache of its own).

Each reports the wall time of the whole sweep (cluster start included), the cases per minute
on it and in the steady state (after every worker's first case), and per case the wall time
against the solver's own time (IPOPT's calls). A case counts only if it converged; the
ratios (2 workers against 1, reuse against the others) are measured in this run.
"""
from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")   # as subopt sets it, before anything loads casadi

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "emergency_rise.yaml"
SWEEP = f"""name: bench
scenario: {SCENARIO}
job: solve
samples: {{n}}
seed: 7
vary:
  vessel.scaled_coefficients.K_vw: {{{{normal: {{{{mean: 0.0, std: 0.05}}}}}}}}
  motion.initial.depth_m: {{{{uniform: [90.0, 110.0]}}}}
  motion.initial.speed_mps: {{{{uniform: [1.5, 2.5]}}}}
"""
OWN_MODEL_CASES = 6


def own_solve(sweep, case, plan, keep, numbers: bool = False):
    """A case by ``solve()`` of its own scenario, its row as the sweep's (``runner``)."""
    import socket

    from subopt.ocp.solve import solve
    from subopt.sweep.jobs import METRICS
    t0 = time.perf_counter()
    sc = sweep.scenario(case)
    if numbers:
        sc = dataclasses.replace(sc, model_parameters=())
    res = solve(sc, quiet=True)
    m = res.metrics.optimal if res.metrics is not None else None
    row = {"case": case.id, "key": case.key, "job": case.job, **case.values, "fault": "none",
           "status": res.status, "exit_code": res.exit_code, "iterations": res.iterations,
           "objective": res.objective, "solve_s": res.solve_time, "build_s": res.build_time,
           **({k: getattr(m, k) for k in METRICS} if m else {})}
    row["wall_s"] = time.perf_counter() - t0
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row, None


def own_model(sweep, case, plan, keep):
    return own_solve(sweep, case, plan, keep, numbers=True)


def one(mode: str, runner, n: int, workers: int, tmp: Path, cold_cache: bool = False) -> dict:
    """One sweep; ``cold_cache``: with an empty library cache of its own (the workers inherit
    the environment), so that no run uses another's compiled libraries."""
    from subopt.sweep.engine import run_sweep
    from subopt.sweep.spec import load_sweep
    p = tmp / f"{mode}_{workers}.yaml"
    p.write_text(SWEEP.format(n=n))
    before = os.environ.get("SUBOPT_CACHE_DIR")
    if cold_cache:
        os.environ["SUBOPT_CACHE_DIR"] = str(tmp / f"cache_{mode}_{workers}")
    try:
        t0 = time.perf_counter()
        run = run_sweep(load_sweep(p), tmp / f"{mode}_{workers}", workers=workers,
                        runner=runner)
        wall = time.perf_counter() - t0
    finally:
        if before is None:
            os.environ.pop("SUBOPT_CACHE_DIR", None)
        else:
            os.environ["SUBOPT_CACHE_DIR"] = before
    ok = [r for r in run.rows if r["status"] == "converged"]
    # per case: the cases that did not pay their worker's setup (the nominal, the template)
    later = [r for r in ok if not r.get("setup_s")]
    per_case_wall = sum(r["wall_s"] for r in later) / max(len(later), 1)
    per_case_solve = sum(r["solve_s"] for r in later) / max(len(later), 1)
    # the steady state: the cases that finished after every worker's first one
    first = {}
    for r in sorted(run.rows, key=lambda r: r["finished_s"]):
        first.setdefault(r["worker"], r["finished_s"])
    t_start, t_end = max(first.values()), max(r["finished_s"] for r in run.rows)
    after = sum(r["finished_s"] > t_start for r in run.rows)
    steady = after / (t_end - t_start) * 60 if after and t_end > t_start else None
    return {"mode": mode, "workers": workers, "cases": n, "converged": len(ok),
            "wall_s": wall, "cases_per_min": len(ok) / wall * 60, "steady_cases_per_min": steady,
            "per_case_wall_s": per_case_wall, "per_case_solve_s": per_case_solve,
            "wall_over_solve": per_case_wall / per_case_solve if per_case_solve else None,
            "iterations_mean": sum(r.get("iterations") or 0 for r in ok) / max(len(ok), 1),
            "reused": sum(bool(r.get("reused_build")) for r in ok)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="reuse and own NLP only, 12 cases")
    ap.add_argument("--cases", type=int, default=30, help="cases per sweep [30]")
    ap.add_argument("--json", type=Path, help="write the results here")
    a = ap.parse_args(argv)
    from subopt.ocp.solve import solve
    from subopt.sweep.spec import load_sweep
    n = 12 if a.quick else a.cases
    # the compiled libraries of the parametric model in the disk cache first, so that neither
    # worker count pays their compile
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        (tmp / "warm.yaml").write_text(SWEEP.format(n=1))
        sw = load_sweep(tmp / "warm.yaml")
        solve(dataclasses.replace(sw.base, model_parameters=sw.parameters), quiet=True)
        solve(dataclasses.replace(sw.scenario(sw.cases()[0])), quiet=True)
        rows = []
        for mode, runner, count in (("reuse", None, n), ("own NLP", own_solve, n),
                                    *([] if a.quick else [("own model", own_model,
                                                           min(n, OWN_MODEL_CASES))])):
            for workers in (1, 2):
                from subopt.sweep.jobs import run_case
                rows.append(one(mode, runner or run_case, count, workers, tmp,
                                cold_cache=mode == "own model"))
                print(_line(rows[-1]), flush=True)
    base = {(r["mode"]): r for r in rows if r["workers"] == 1}
    for r in rows:
        b = base[r["mode"]]
        r["throughput_vs_1_worker"] = r["cases_per_min"] / b["cases_per_min"]
        if r["steady_cases_per_min"] and b["steady_cases_per_min"]:
            r["steady_vs_1_worker"] = r["steady_cases_per_min"] / b["steady_cases_per_min"]
    out = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version()},
           "rows": rows}
    print()
    print(f"{'mode':>10} {'workers':>7} {'cases':>5} {'ok':>3} {'wall [s]':>8} {'cases/min':>9} "
          f"{'steady':>7} {'x 1 worker':>10} {'case [s]':>8} {'solve [s]':>9} {'ratio':>6}")
    for r in rows:
        print(_line(r))
    if a.json:
        a.json.write_text(json.dumps(out, indent=2))
    return 0


def _line(r) -> str:
    f = lambda v, w, p=2: ("–" if v is None else f"{v:.{p}f}").rjust(w)  # noqa: E731
    return (f"{r['mode']:>10} {r['workers']:>7} {r['cases']:>5} {r['converged']:>3} "
            f"{f(r['wall_s'], 8, 1)} {f(r['cases_per_min'], 9, 1)} "
            f"{f(r['steady_cases_per_min'], 7, 1)} {f(r.get('throughput_vs_1_worker'), 10)} "
            f"{f(r['per_case_wall_s'], 8)} {f(r['per_case_solve_s'], 9)} "
            f"{f(r['wall_over_solve'], 6)}")


if __name__ == "__main__":
    raise SystemExit(main())
