"""The closed loop's speed and quality, scheme against scheme, side by side in one run.

    python -m benchmarks.mpc [--quick] [--json FILE]

For each shipped closed-loop scenario (scenarios/mpc/) and each grid (N = 30 and 100: re-plans
every 1 s and every 0.3 s, one control interval), the open-loop plan is solved once and the
loop run with each scheme (``full``: IPOPT to tolerance; ``rti``: one Gauss-Newton SQP step) on
the same plant. It reports per run the latency of the re-plans (median, p95, max), the latency
as a fraction of the interval, the closed loop's RMS roll on [5 s, horizon] against the
open-loop plan's on the same plant, the fallbacks, the RTI's preparation (before the
measurement, not part of the latency: at N = 100 it must fit in the 0.3 s interval), and the
wall time of the whole loop (plant included) against the manoeuvre it simulates. At N = 100
the RTI runs with its stage-wise QP (the default there) and with the condensed one beside it.
Targets: at N = 30, full p95 <= 0.5 interval, rti p95 <= 0.05 interval and RMS roll within
10 % of full's (issue 19); at N = 100, rti p95 <= 0.1 interval, full median <= 0.5 and p95 <= 1
interval (issue 33). A loop with a fallback is reported and its latency not counted.
``--quick``: N = 30, the bottle failure only.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ("bottle_failure", "mismatch")
SCHEMES = ("full", "rti")
#: At N = 100 the RTI's condensed QP (``mpc.rti_qp: condensed``), the default below 400
#: controls, is run beside the stage-wise one the default picks there (the default delay only).
CONDENSED_AT = 100
#: The computation's delay (``mpc.delay``): the default, and none beside it, so that its cost
#: is read off one run.
DELAYS = ("interval", "none")


def run(name: str, N: int) -> list[dict]:
    from subopt import load_scenario, solve
    from subopt.closedloop import run_closed_loop
    sc = load_scenario(ROOT / "scenarios" / "mpc" / f"{name}.yaml")
    h = sc.optimisation.horizon / N
    sc = dataclasses.replace(sc, optimisation=dataclasses.replace(sc.optimisation, intervals=N),
                             mpc=dataclasses.replace(sc.mpc, interval=h if N != 30 else 1.0))
    from subopt.closedloop.rti import qp_form
    plan = solve(sc, quiet=True)
    auto = qp_form("auto", plan.Z.size)
    runs = [(s_, d, auto if s_ == "rti" else "") for s_ in SCHEMES for d in DELAYS]
    if N == CONDENSED_AT:
        runs.append(("rti", DELAYS[0], "condensed"))
    rows = []
    for scheme, delay, form in runs:
        run_sc = dataclasses.replace(sc, mpc=dataclasses.replace(
            sc.mpc, delay=delay, rti_qp=form or "auto"))
        c = run_closed_loop(run_sc, scheme, plan=plan)
        lat = c.latency()
        m = c.metrics
        prep = np.array([st.prepare_s for st in c.steps])
        rows.append({
            "scenario": name, "N": N, "scheme": scheme + (f" ({form})" if form else ""),
            "delay": delay, "late": c.late, "status": c.status,
            "prepare_median_s": float(np.median(prep)), "prepare_max_s": float(prep.max()),
            "interval_s": c.interval_s, "replans": len(c.steps), "fallbacks": c.fallbacks,
            "latency_median_s": lat["median"], "latency_p95_s": lat["p95"],
            "latency_max_s": lat["max"], "p95_of_interval": lat["p95"] / c.interval_s,
            "rms_roll_closed_deg": m["closed_loop"].rms_roll_after_5s_window_deg,
            "rms_roll_open_deg": m["open_loop"].rms_roll_after_5s_window_deg,
            "loop_wall_s": c.wall_s, "manoeuvre_s": float(c.closed.t[-1])})
    return rows


def table(rows: list[dict]) -> str:
    head = ("| scenario | N | scheme | delay (late) | status | latency median / p95 / max [ms] "
            "| p95 / interval | preparation median / max [ms] | RMS roll closed / open [deg] "
            "| loop wall / manoeuvre [s] |")
    out = [head, "|" + "---|" * 10]
    by = {(r["scenario"], r["N"], r["scheme"]): r for r in rows if r["delay"] == DELAYS[0]}
    for r in rows:
        ok = r["fallbacks"] == 0
        lat = (f"{1e3 * r['latency_median_s']:.0f} / {1e3 * r['latency_p95_s']:.0f} / "
               f"{1e3 * r['latency_max_s']:.0f}" if ok else f"not counted ({r['fallbacks']} fallbacks)")
        out.append(f"| {r['scenario']} | {r['N']} | {r['scheme']} | {r['delay']} ({r['late']}) | "
                   f"{r['status']} | {lat} | "
                   f"{r['p95_of_interval']:.3f} | " + (
                       f"{1e3 * r['prepare_median_s']:.0f} / {1e3 * r['prepare_max_s']:.0f}"
                       if r["prepare_max_s"] > 0 else "—") + f" | {r['rms_roll_closed_deg']:.3f} / "
                   f"{r['rms_roll_open_deg']:.3f} | {r['loop_wall_s']:.1f} / {r['manoeuvre_s']:.1f} |")
    ratios = []
    for (s, N, scheme), r in by.items():
        full = by.get((s, N, "full"))
        if scheme.startswith("rti") and full and r["fallbacks"] == 0 and full["fallbacks"] == 0:
            ratios.append(f"{s}, N = {N}: {scheme} p95 {full['latency_p95_s'] / r['latency_p95_s']:.1f}x "
                          f"below full; RMS roll rti / full "
                          f"{r['rms_roll_closed_deg'] / full['rms_roll_closed_deg']:.3f}")
    return "\n".join(out + [""] + ratios) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="N = 30, the bottle failure only")
    p.add_argument("--json", metavar="FILE", help="write the rows as JSON")
    a = p.parse_args(argv)
    rows = []
    for name in SCENARIOS[:1] if a.quick else SCENARIOS:
        for N in (30,) if a.quick else (30, 100):
            rows += run(name, N)
            print(f"  {name}, N = {N}: done", file=sys.stderr)
    print(table(rows))
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
