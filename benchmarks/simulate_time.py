"""Simulation speed: the stiff CVODES integration of the shipped scenarios.

    python -m benchmarks.simulate_time [--repeat N] [--json FILE]

Reports the median wall time of each simulation over N repeats (after one warm-up), the
integrator's segment count, and ratios measured side by side in this run: the exact model
against the smooth one on the blow test (what the smoothing costs or saves the integrator),
and a 10 ms output grid against the 100 ms one. A run counts only if the simulation completed
or stopped at its stop event.

The exact model is not timed on the emergency rise: its shut tanks sit at Delta p = 0, where
the exact flood-port law has an infinite slope (linearised only below 1e-9 Pa), and CVODES
crawls (docs/vessel.md warns of this; it is what the smoothing is for).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import time
from pathlib import Path

from subopt import load_scenario, simulate
from subopt.physics.tanks import Smoothing

ROOT = Path(__file__).resolve().parents[1]


def timed(sc, repeat: int) -> dict:
    simulate(sc)  # warm-up (builds the integrator once)
    times, res = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = simulate(sc)
        times.append(time.perf_counter() - t0)
    ok = res.status in ("completed", "stopped")
    return {"ok": ok, "status": res.status, "median_s": statistics.median(times),
            "segments": res.stats["segments"], "simulated_s": float(res.t[-1])}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json")
    args = ap.parse_args()
    runs = {}
    for name in ("blow_test", "emergency_rise"):
        sc = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
        runs[f"{name} (smooth)"] = timed(sc, args.repeat)
        if name == "blow_test":
            runs[f"{name} (exact)"] = timed(dataclasses.replace(sc, smoothing=Smoothing.exact()),
                                            args.repeat)
        fine = dataclasses.replace(sc.simulation, output_step=0.01)
        runs[f"{name} (10 ms grid)"] = timed(dataclasses.replace(sc, simulation=fine), args.repeat)
    ratios = {}
    for name in ("blow_test", "emergency_rise"):
        s, e, f = (runs.get(f"{name} ({k})") for k in ("smooth", "exact", "10 ms grid"))
        if e is not None and s["ok"] and e["ok"]:
            ratios[f"{name}: exact / smooth"] = e["median_s"] / s["median_s"]
        if s["ok"] and f["ok"]:
            ratios[f"{name}: 10 ms / 100 ms grid"] = f["median_s"] / s["median_s"]
    print("| run | status | simulated [s] | wall [s] | segments |\n|---|---|---|---|---|")
    for k, r in runs.items():
        print(f"| {k} | {r['status']} | {r['simulated_s']:.1f} | {r['median_s']:.3f} | {r['segments']} |")
    print()
    for k, v in ratios.items():
        print(f"{k}: {v:.2f}")
    if args.json:
        Path(args.json).write_text(json.dumps({"runs": runs, "ratios": ratios}, indent=2))
    return 0 if all(r["ok"] for r in runs.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
