"""Envelope benchmark: the shipped flooding envelope's wall time, runs per minute and runs per
point, and the speed-up from one to two workers, measured side by side in one run.

    python -m benchmarks.envelope [--quick] [--json FILE]

* ``full``: ``scenarios/envelopes/flooding.yaml`` as shipped (6 depths x 5 speeds, standard and
  optimal procedures) on a local cluster of two workers: its wall time against the target of
  10 minutes, the runs per minute, the runs per point of each procedure, and how many optimal
  runs ended with a converged plan (the others are judged as their plan stands);
* ``speed-up``: the same envelope on two of its depths (100 and 150 m), on one worker and then
  on two, the ratio of their wall times (the cluster's start included, as a user waits for it).

``--quick`` runs only the speed-up, on the standard procedure (about a minute).
"""
from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")   # as subopt sets it, before anything loads casadi

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "scenarios" / "envelopes" / "flooding.yaml"
TARGET_S = 600.0


def _variant(text: str, quick: bool) -> str:
    """The shipped envelope on two depths (and, quick, the standard procedure alone)."""
    text = text.replace("motion.initial.depth_m: {range: [50.0, 300.0], count: 6}",
                        "motion.initial.depth_m: [100.0, 150.0]")
    text = text.replace("scenario: ../casualty/flooding.yaml",
                        f"scenario: {ROOT / 'scenarios' / 'casualty' / 'flooding.yaml'}")
    return text.replace("[standard, optimal]", "[standard]") if quick else text


def _run(path: Path, workers: int, folder: Path) -> dict:
    from subopt.envelope.engine import run_envelope
    from subopt.envelope.spec import load_envelope
    from subopt.envelope.tables import summary
    from subopt.ocp.status import USABLE
    env = load_envelope(path)
    t0 = time.perf_counter()
    run = run_envelope(env, folder, workers=workers)
    wall = time.perf_counter() - t0
    s = summary(run)
    trials = [t for task in run.tasks for t in task["trials"]]
    optimal = [t for t in trials if t["procedure"] == "optimal"]
    return {"workers": workers, "wall_s": wall, "runs": len(trials),
            "runs_per_minute": len(trials) / wall * 60, "exit_code": run.exit_code,
            "runs_per_point": {p: d["runs_per_point"] for p, d in s["procedures"].items()},
            "median_run_s": {p: d["run_s_median"] for p, d in s["procedures"].items()},
            "optimal_converged": sum(t["status"] in USABLE for t in optimal),
            "optimal_runs": len(optimal), "checks": {k: c["holds"] for k, c in s["checks"].items()}}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="the speed-up on the standard procedure only")
    ap.add_argument("--json", metavar="FILE", help="write the measurements to FILE")
    args = ap.parse_args(argv)
    out = {"machine": {"cpus": os.cpu_count(), "processor": platform.processor() or platform.machine(),
                       "python": platform.python_version()}}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        small = tmp / "two_depths.yaml"
        small.write_text(_variant(SHIPPED.read_text(), args.quick))
        # the compiled library is made once, before the timed runs (its cache is shared)
        if not args.quick:
            from subopt.envelope.spec import load_envelope
            from subopt.ocp.solve import solve
            env = load_envelope(SHIPPED)
            solve(env.scenario("optimal", (100.0, 2.0), 0.05), quiet=True)
        one = _run(small, 1, tmp / "one")
        two = _run(small, 2, tmp / "two")
        out["speed_up"] = {"one_worker": one, "two_workers": two,
                           "ratio": one["wall_s"] / two["wall_s"]}
        if not args.quick:
            out["full"] = _run(SHIPPED, 2, tmp / "full")
            out["full"]["target_s"] = TARGET_S
            out["full"]["within_target"] = out["full"]["wall_s"] <= TARGET_S
    lines = [f"speed-up on {small.name} ({'standard' if args.quick else 'both procedures'}): "
             f"1 worker {out['speed_up']['one_worker']['wall_s']:.0f} s, 2 workers "
             f"{out['speed_up']['two_workers']['wall_s']:.0f} s: {out['speed_up']['ratio']:.2f}x"]
    if "full" in out:
        f = out["full"]
        lines.append(f"shipped envelope on 2 workers: {f['wall_s']:.0f} s (target "
                     f"{TARGET_S:.0f} s: {'met' if f['within_target'] else 'NOT met'}), "
                     f"{f['runs']} runs, {f['runs_per_minute']:.1f} runs/min, runs per point "
                     + ", ".join(f"{p} {v:.1f}" for p, v in f["runs_per_point"].items() if v)
                     + f"; optimal plans converged {f['optimal_converged']} of "
                       f"{f['optimal_runs']}; checks "
                     + ", ".join(f"{k}: {'holds' if v else 'does not hold'}"
                                 for k, v in f["checks"].items()))
    print("\n".join(lines))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
