"""The numbers every shipped scenario gives, to hold a refactoring of the numerical core
against: objectives, iterations and statuses of the solves, every closed-loop step, the
sweep tables without their timings.

    python -m studies.fingerprint OUT.json [--skip sweeps,robust]
    python -m studies.fingerprint --compare BEFORE.json AFTER.json

Run it on the code before a change and after it; ``--compare`` lists every number that
moved (objectives beyond 1e-8 relative, any iteration count that grew, any status or step
that differs) and exits 1 if one did.
"""
from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

SOLVES = ("emergency_rise", "emergency_rise_whole", "roll_instability", "robust_rise")
LOOPS = ("mpc/bottle_failure", "mpc/mismatch")
SWEEPS = ("sweeps/depth_speed", "sweeps/uncertainty")
#: columns of a sweep's cases.csv that are not results: timings, places, and the case's key (a
#: hash of the base scenario file's bytes, which an edit of a comment changes)
TIMING = ("wall_s", "worker", "setup_s", "build_s", "solve_s", "finished_s", "key")


def _solve_print(r) -> dict:
    return {"status": r.status, "objective": r.objective, "iterations": r.iterations,
            "passes": [(p["pass"], p["status"], p["iterations"]) for p in r.passes]}


def solves(skip: set) -> dict:
    from subopt import compare, load_scenario, solve
    from subopt.ocp.solve import dataclasses
    out = {}
    for name in SOLVES:
        if name == "robust_rise" and "robust" in skip:
            continue
        sc = load_scenario(name)
        if not sc.optimisation.valves:
            continue
        r = solve(sc, quiet=True)
        out[name] = _solve_print(r)
        if name == "emergency_rise":
            p = r.replan(roll=np.radians(0.3), depth=0.9)
            out["emergency_rise.replan"] = {"status": p.status, "iterations": p.iterations,
                                            "objective": p.objective}
            for key, value in (("solver", "fatrop"), ("transcription", "multiple_shooting"),
                               ("intervals", 100)):
                o = dataclasses.replace(sc.optimisation, **{key: value})
                out[f"emergency_rise.{key}={value}"] = _solve_print(solve(sc, o, quiet=True))
            c = compare(sc, quiet=True)
            out["emergency_rise.compare"] = {"blow": _solve_print(c.blow),
                                             "both": _solve_print(c.both)}
    return out


def loops() -> dict:
    from subopt import load_scenario, run_closed_loop
    out = {}
    for name in LOOPS:
        sc = load_scenario(name)
        for scheme in ("full", "rti"):
            c = run_closed_loop(sc, scheme)
            out[f"{name}.{scheme}"] = {
                "status": c.status,
                "steps": [(s.t_s, s.status, s.iterations, s.fallback, s.objective)
                          for s in c.steps],
                "rms_roll": c.metrics["closed_loop"].rms_roll_after_5s_window_deg}
    return out


def sweeps() -> dict:
    out = {}
    for name in SWEEPS:
        with tempfile.TemporaryDirectory() as d:
            folder = Path(d) / "out"
            subprocess.run([sys.executable, "-m", "subopt", "sweep", name, "-o", str(folder),
                            "--quiet"], check=False)
            with open(folder / "cases.csv", newline="") as f:
                rows = [{k: v for k, v in row.items() if k not in TIMING}
                        for row in csv.DictReader(f)]
        out[name] = sorted(rows, key=lambda r: (int(r["case"]), r["job"]))
    return out


def _close(a, b, rel: float = 1e-8) -> bool:
    if a == b:
        return True
    try:
        fa, fb = float(a), float(b)
    except (TypeError, ValueError):
        return a == b
    if np.isnan(fa) and np.isnan(fb):
        return True
    return abs(fa - fb) <= rel * max(1.0, abs(fa), abs(fb))


def differences(before, after, where: str = "") -> list[str]:
    """Every number that moved: values beyond 1e-8 relative; an iteration count that grew."""
    if isinstance(before, dict) and isinstance(after, dict):
        out = []
        for k in sorted(set(before) | set(after)):
            if k not in before or k not in after:
                out.append(f"{where}.{k}: only in {'after' if k in after else 'before'}")
            else:
                out += differences(before[k], after[k], f"{where}.{k}")
        return out
    if isinstance(before, list) and isinstance(after, list):
        if len(before) != len(after):
            return [f"{where}: {len(before)} entries, now {len(after)}"]
        return [d for i, (a, b) in enumerate(zip(before, after))
                for d in differences(a, b, f"{where}[{i}]")]
    if where.endswith("iterations") and isinstance(before, int) and isinstance(after, int):
        return [] if after <= before else [f"{where}: {before} -> {after} iterations"]
    return [] if _close(before, after) else [f"{where}: {before!r} -> {after!r}"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?")
    ap.add_argument("--skip", default="", help="comma-separated: solves, loops, sweeps, robust")
    ap.add_argument("--compare", nargs=2, metavar=("BEFORE", "AFTER"))
    a = ap.parse_args(argv)
    if a.compare:
        before, after = (json.loads(Path(p).read_text()) for p in a.compare)
        diffs = differences(before, after)
        print("\n".join(diffs) or "the same numbers")
        return 1 if diffs else 0
    skip = set(filter(None, a.skip.split(",")))
    result = {}
    for part, fn in (("solves", lambda: solves(skip)), ("loops", loops), ("sweeps", sweeps)):
        if part not in skip:
            result[part] = fn()
            Path(a.out).write_text(json.dumps(result, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
