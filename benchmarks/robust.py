"""Robust-plan benchmark: the robust solve's time against its number of cases, side by side.

    python -m benchmarks.robust [--quick] [--json FILE]

Every run plans the default emergency rise (``scenarios/emergency_rise.yaml``, N = 30) for 1, 2,
4 and 8 cases (``--quick``: 1, 2 and 4) combined by their mean: the nominal boat, then blow
valves stuck or shut during the rise (``FAULTS``). Fault cases share the
nominal boat's model, so no case compiles a library of its own. Each case count is solved from
the same nominal optimum (computed once), and reports:

* ``solve_s``: the robust solver call(s); ``iterations``; ``per_iteration_s``;
* ``function_s``: evaluating the NLP's functions and derivatives (CasADi's ``t_wall_nlp_*``),
  ``other_s``: the rest (IPOPT's linear algebra, MUMPS's factorisations);
* ``time_ratio`` and ``per_iteration_ratio``: against one case, measured in this run.

A solve that did not converge is listed and not counted in any ratio.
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
SCENARIO = ROOT / "scenarios" / "emergency_rise.yaml"

#: The cases after the nominal one: blow valves stuck or shut during the rise, none of them
#: the hardest (MBT5's blow shut from the start takes 110 iterations with the nominal case
#: alone), so that the count of cases, not one case, sets the time.
FAULTS = [("MBT3", "stuck", 5.0), ("MBT5", "stuck", 5.0), ("MBT2", "shut", 10.0),
          ("MBT4", "shut", 10.0), ("MBT3", "stuck", 15.0), ("MBT5", "stuck", 15.0),
          ("MBT3", "shut", 20.0)]


def cases(n: int):
    from subopt.scenario.settings import Fault, Plant, RobustCase
    out = [RobustCase("nominal")]
    for tank, fails, at in FAULTS[:n - 1]:
        out.append(RobustCase(f"{tank}.blow {fails} at {at:g} s",
                              Plant(faults=(Fault(tank, "blow", fails, at),))))
    return tuple(out)


def run(counts) -> dict:
    from subopt.ocp.robust import solve_robust
    from subopt.ocp.solve import solve
    from subopt.progress import QUIET
    from subopt.scenario import load_scenario
    from subopt.scenario.settings import Robust

    sc = load_scenario(SCENARIO)
    nominal = solve(sc, quiet=True)
    rows = []
    for n in counts:
        opt = dataclasses.replace(sc.optimisation,
                                  robust=Robust(cases(n), "mean", tuple([1.0 / n] * n)))
        t0 = time.perf_counter()
        res = solve_robust(sc, opt, nominal, QUIET)
        total = time.perf_counter() - t0
        robust_passes = [p for p in res.passes if not str(p.get("stage", "")).startswith("nominal")]
        solve_s = sum(p["wall_s"] for p in robust_passes)
        function_s = sum(p["derivative_s"] for p in robust_passes)
        its = sum(p["iterations"] for p in robust_passes)
        rows.append({"cases": n, "status": res.status, "iterations": its, "solve_s": solve_s,
                     "per_iteration_s": solve_s / max(its, 1), "function_s": function_s,
                     "other_s": solve_s - function_s, "build_s": res.nlp.build_s,
                     "with_resimulations_s": total,
                     "variables": res.nlp.core.shape[0], "constraints": res.nlp.core.shape[1]})
    base = next((r for r in rows if r["cases"] == 1 and r["status"] == "converged"), None)
    for r in rows:
        ok = base is not None and r["status"] == "converged"
        r["time_ratio"] = r["solve_s"] / base["solve_s"] if ok else None
        r["per_iteration_ratio"] = r["per_iteration_s"] / base["per_iteration_s"] if ok else None
    return {"scenario": str(SCENARIO.relative_to(ROOT)), "nominal_solve_s": nominal.solve_time,
            "machine": {"cpus": os.cpu_count(), "python": platform.python_version()},
            "rows": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1, 2 and 4 cases only")
    ap.add_argument("--json", type=Path, help="write the results here")
    a = ap.parse_args(argv)
    out = run((1, 2, 4) if a.quick else (1, 2, 4, 8))
    print(f"robust plan of {out['scenario']} (mean), nominal solve {out['nominal_solve_s']:.2f} s")
    print(f"{'cases':>5} {'status':>11} {'iter':>5} {'solve [s]':>10} {'per it [ms]':>12} "
          f"{'functions [s]':>14} {'other [s]':>10} {'x time':>7} {'x per it':>9}")
    for r in out["rows"]:
        ratio = lambda v: "–" if v is None else f"{v:.1f}"  # noqa: E731
        print(f"{r['cases']:>5} {r['status']:>11} {r['iterations']:>5} {r['solve_s']:>10.2f} "
              f"{1e3 * r['per_iteration_s']:>12.1f} {r['function_s']:>14.2f} {r['other_s']:>10.2f} "
              f"{ratio(r['time_ratio']):>7} {ratio(r['per_iteration_ratio']):>9}")
    if a.json:
        a.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
