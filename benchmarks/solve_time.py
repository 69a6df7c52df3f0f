"""Solve-time benchmark of the default emergency rise, with two baselines side by side.

    python -m benchmarks.solve_time [--quick] [--json FILE] [--check REFERENCE]

Every configuration solves ``scenarios/emergency_rise.yaml`` (the default problem: the coarse
grid first, then blow+vent from its optimum; blow-only first only if blow+vent fails) and
reports:

* ``build_s``: building the NLPs (and compiling the stage library if it is not cached);
* ``solve_s``: the first solve, every pass of every stage and grid, from the simulated standard
  rise;
* ``resolve_s``: a warm re-solve from a perturbed initial state (roll +1 deg, 3 m deeper),
  starting from the first answer with the warm-start options: what an on-board re-plan does
  (``resolve_retried_cold``: the warm attempt failed and it ran again with the usual options);
* iterations, time per iteration, and the split into function/derivative evaluation (CasADi's
  ``t_wall_nlp_*``) and everything else (the linear algebra and the solver's own work).

A solve that did not converge does not count: it is listed, but no ratio uses it.

Baselines, same model, grid and objective, in the same run:

* ``paper_method``: single shooting, adaptive RK45, adjoint gradient, L-BFGS-B
  (``paper_method.py``), until it is within 0.1 % of the default's objective or a time cap;
* ``plain_script``: Opti, MX, collocation, IPOPT with MUMPS, no scaling, no code generation, no
  staging: the script a user would write first (``plain_script.py``).

``ratios`` = baseline time / default solve time. A capped or unconverged baseline gives a lower
bound (``ratios_are_lower_bounds``).

``--check REFERENCE`` fails (exit 1) only on deterministic regressions: the default
configuration not converged, or its iterations above twice the stored reference (plus 10).
Wall times are printed, never checked.
"""
from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")   # as subopt sets it, before anything loads casadi

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "emergency_rise.yaml"

# the default configuration is whatever the scenario and Optimisation say; the others vary it
FULL = {
    "intervals": (50, 100, 200),
    "matrix_at": 100,
    "matrix": [("collocation", "fatrop", "compiled"), ("collocation", "ipopt", "sx"),
               ("collocation", "fatrop", "sx")],
    # plain MX, and multiple shooting (it differentiates through a Newton solve in every
    # interval: 100 s at N = 10), are measured on a coarse grid only, without the re-solve;
    # multiple shooting with three 1 s Radau steps of degree 3 per interval (one 3 s step of
    # degree 2 fails its Newton solve from the start; of degree 3, IPOPT wanders for minutes)
    "small": [("collocation", "ipopt", "mx"), ("collocation", "fatrop", "mx"),
              ("multiple_shooting", "ipopt", "mx", {"degree": 3, "shooting_steps": 3})],
    "small_at": 10,
    "cap_s": 300.0,
}
QUICK = {"intervals": (10,), "matrix_at": 10,
         "matrix": [("collocation", "fatrop", "compiled")], "small": [], "small_at": 10,
         "cap_s": 30.0}
PERTURB = {"roll_deg": 1.0, "depth_m": 3.0}
"""The re-plan starts this far from the nominal initial state (and, for the untimed warm-up that
builds the warm-start solver, as far the other way)."""


def machine() -> dict:
    import casadi
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "casadi": casadi.__version__,
            "threads": {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")}}


def perturbed(prob, sign: float = 1.0) -> np.ndarray:
    """The problem's initial state (NLP states), rolled and deepened by sign x PERTURB."""
    return prob.offset_x0(sign * np.radians(PERTURB["roll_deg"]), sign * PERTURB["depth_m"])


def run_config(sc, standard, transcription, solver, derivatives, N, log,
               resolve: bool = True, changes: dict | None = None) -> dict:
    """One configuration; ``changes``: other Optimisation fields, named in the config."""
    from subopt.ocp.solve import solve
    changes = changes or {}
    opt = dataclasses.replace(sc.optimisation, transcription=transcription, solver=solver,
                              derivatives=derivatives, intervals=N, **changes)
    name = "/".join([transcription, solver, derivatives, f"N={N}",
                     *(f"{k}={v}" for k, v in changes.items())])
    log(f"- {name}")
    row = {"config": name, "transcription": transcription, "solver": solver,
           "derivatives": derivatives, "N": N}
    t0 = time.perf_counter()
    try:
        r = solve(sc, opt, quiet=True, standard=standard)
    except Exception as exc:   # a configuration that cannot run is a row, not a crash
        row.update(converged=False, error=f"{type(exc).__name__}: {str(exc)[:200]}")
        return row
    if r.status == "interrupted":   # Ctrl-C or SIGTERM ends the benchmark, not one row
        raise KeyboardInterrupt
    der = sum(p.get("derivative_s", 0.0) for p in r.passes)
    row.update(converged=r.status == "converged", status=r.status, build_s=r.build_time,
               solve_s=r.solve_time, iterations=r.iterations, objective=r.objective,
               per_iteration_s=r.solve_time / max(r.iterations, 1), derivative_s=der,
               other_s=r.solve_time - der, compile=r.compile_info,
               wall_s=time.perf_counter() - t0)
    if not resolve:
        return row
    # warm re-solve from a perturbed state, on the built NLP, from the nominal answer; a first
    # (untimed) re-solve the other way builds the warm-start solver
    nlp = r.nlp
    warmup = nlp.resolve(perturbed(nlp.prob, -1.0), r.iterate)
    it = nlp.resolve(perturbed(nlp.prob), r.iterate)
    if "interrupted" in (warmup.status, it.status):
        raise KeyboardInterrupt
    row.update(resolve_s=it.wall_s, resolve_iterations=it.iterations,
               resolve_converged=it.status == "converged", warmup_resolve_s=warmup.wall_s,
               resolve_retried_cold=it.retried)
    return row


def table(rows: list[dict]) -> str:
    head = ("| config | converged | build s | solve s | iterations | s/iteration | derivatives s "
            "| other s | re-solve s (its) |\n|---|---|---|---|---|---|---|---|---|")
    out = [head]
    for r in rows:
        if "error" in r:
            out.append(f"| {r['config']} | error: {r['error'][:60]} | | | | | | | |")
            continue
        rs = "-" if "resolve_s" not in r else (
            f"{r['resolve_s']:.2f} ({r['resolve_iterations']}"
            f"{'' if r['resolve_converged'] else ', not converged'})")
        out.append(f"| {r['config']} | {'yes' if r['converged'] else 'NO: ' + r['status']} "
                   f"| {r['build_s']:.2f} | {r['solve_s']:.2f} | {r['iterations']} "
                   f"| {r['per_iteration_s']:.3f} | {r['derivative_s']:.2f} | {r['other_s']:.2f} "
                   f"| {rs} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small N, seconds not minutes")
    ap.add_argument("--json", metavar="FILE", help="write the results as JSON")
    ap.add_argument("--check", metavar="REFERENCE",
                    help="fail on deterministic regressions against this reference JSON")
    ap.add_argument("--no-baselines", action="store_true")
    args = ap.parse_args(argv)
    plan = QUICK if args.quick else FULL

    from .paper_method import PaperMethod
    from .plain_script import plain_script
    from subopt.ocp.problem import build_problem
    from subopt.scenario import load_scenario
    from subopt.simulate import simulate

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    sc = load_scenario(SCENARIO)
    default = sc.optimisation
    standard = simulate(sc)
    rows, seen = [], set()
    dflt = (default.transcription, default.solver, default.derivatives)

    def add(row):   # each row is kept as it comes: a long run that is stopped keeps its rows
        rows.append(row)
        log("  " + json.dumps({k: row.get(k) for k in ("converged", "build_s", "solve_s",
                                                      "iterations", "resolve_s")}, default=float))
        if args.json:
            Path(args.json).write_text(json.dumps({"partial": True, "runs": rows}, indent=2,
                                                  default=float))

    for N in plan["intervals"]:
        add(run_config(sc, standard, *dflt, N, log))
        seen.add((*dflt, N))
    for cfg in plan["matrix"]:
        if (*cfg, plan["matrix_at"]) not in seen:
            add(run_config(sc, standard, *cfg, plan["matrix_at"], log))
    for transcription, solver, derivatives, *changes in plan["small"]:
        add(run_config(sc, standard, transcription, solver, derivatives, plan["small_at"], log,
                       resolve=False, changes=changes[0] if changes else None))
    ref = next(r for r in rows if r["config"].startswith("/".join(dflt) + "/")
               and r["N"] == plan["matrix_at"])
    out = {"machine": machine(), "quick": args.quick, "default": "/".join(dflt),
           "perturbation": PERTURB, "runs": rows, "ratios": {}, "baselines": {}}

    if not args.no_baselines:
        N = plan["matrix_at"]
        opt = dataclasses.replace(default, intervals=N)
        log(f"- plain script, N={N}")
        ps = plain_script(sc, opt, standard, cap_s=plan["cap_s"])
        log(f"- paper method, N={N}")
        prob = build_problem(sc, opt)
        pm = PaperMethod(prob)
        z0 = np.array([prob.scheduled_z(t) for t in pm.t_grid[:-1]]).ravel()
        target = ref.get("objective") or np.nan
        pmr = pm.solve(z0, target, plan["cap_s"])
        pmr["result"] = "reached the default's objective within 0.1 %" if pmr["reached"] else (
            f"time cap {plan['cap_s']:.0f} s reached; best objective {pmr['J']:.6g} "
            f"vs the default's {target:.6g}")
        out["baselines"] = {"plain_script": ps, "paper_method": pmr}
        if ref.get("converged"):
            base = ref["solve_s"]
            out["ratios"] = {"paper_method": pmr["time_s"] / base,
                             "plain_script": ps["solve_s"] / base}
            out["ratios_are_lower_bounds"] = {"paper_method": not pmr["reached"],
                                              "plain_script": not ps["converged"]}

    print(f"## Solve time, default emergency rise ({out['machine']['cpu']}, "
          f"{out['machine']['cores']} cores, casadi {out['machine']['casadi']})\n")
    print(table(rows))
    if out["baselines"]:
        ps, pmr = out["baselines"]["plain_script"], out["baselines"]["paper_method"]
        lb = out.get("ratios_are_lower_bounds", {})
        print(f"\nBaselines at N = {plan['matrix_at']} (default: {ref['config']}, "
              f"{ref.get('solve_s', float('nan')):.2f} s):\n")
        print(f"- plain script: {ps['status']} after {ps['iterations']} iterations, "
              f"{ps['solve_s']:.1f} s (build {ps['build_s']:.1f} s)")
        print(f"- paper method: {pmr['result']}; {pmr['iterations']} L-BFGS-B iterations, "
              f"{pmr['evaluations']} objective+gradient evaluations, {pmr['time_s']:.1f} s")
        for k, v in out["ratios"].items():
            print(f"- ratio {k} / default: {'>= ' if lb.get(k) else ''}{v:.1f}x")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2, default=float))
    if args.check:
        return check(out, json.loads(Path(args.check).read_text()))
    return 0


def check(out: dict, reference: dict) -> int:
    """Deterministic regressions only: convergence and iteration counts of the default."""
    failures = []
    by_name = {r["config"]: r for r in out["runs"]}
    for name, ref in reference["iterations"].items():
        r = by_name.get(name)
        if r is None or not r.get("converged"):
            failures.append(f"{name}: did not converge ({(r or {}).get('status', 'missing')})")
        elif r["iterations"] > 2 * ref + 10:
            failures.append(f"{name}: {r['iterations']} iterations, reference {ref}")
        elif not r.get("resolve_converged"):
            failures.append(f"{name}: the warm re-solve did not converge")
    for f in failures:
        print(f"benchmark regression: {f}", file=sys.stderr)
    if not failures:
        print("\nbenchmark check: the default configuration converged within its reference "
              "iteration counts")
    return 1 if failures else 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        print("benchmark interrupted", file=sys.stderr)
        sys.exit(130)
