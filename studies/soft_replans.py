"""The closed loop's soft path limits against hard ones, side by side on one plant that no
plan can keep within the pitch limit late in the window.

    python -m studies.soft_replans [--delay interval|none]

The plant: mpc/mismatch.yaml's base with another K'vw (0.12), an off-plan start (2 deg of heel,
2 deg of pitch, 6 m deeper), MBT3's bottle shut at 2 s, and a 30 MN m bow-up moment from 20 s
to 30 s, which no valve can answer in time. Each run prints its status, its fallbacks (which
step and why), each re-plan's planned violation, the RMS roll, the largest pitch and the
latency's p95. What it found is in docs/solving.md, *The closed loop*.
"""
from __future__ import annotations

import argparse
import dataclasses
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PLANT = """plant:
  vessel: {file: generic_70m, scaled_coefficients: {K_vw: 0.12}}
  initial: {roll_deg: 2.0, depth_m: 106.0, pitch_deg: 2.0}
  faults:
    - {tank: MBT3, valve: blow, fails: shut, at_s: 2.0}
  disturbance:
    - {pitch_moment_Nm: 3.0e7, from_s: 20.0, to_s: 30.0}

"""


def pushed(folder: Path) -> Path:
    text = (ROOT / "scenarios" / "mpc" / "mismatch.yaml").read_text()
    text = text.replace(text[text.index("plant:"):text.index("mpc:")], PLANT)
    p = folder / "pushed.yaml"
    p.write_text(text)
    return p


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--delay", default="interval", choices=("interval", "none"))
    a = ap.parse_args(argv)
    from subopt import load_scenario, solve
    from subopt.closedloop import controller, loop
    with tempfile.TemporaryDirectory() as d:
        sc = load_scenario(pushed(Path(d)))
    sc = dataclasses.replace(sc, mpc=dataclasses.replace(sc.mpc, delay=a.delay))
    plan = solve(sc, quiet=True)
    real = loop._controller
    for soft in (True, False):
        loop._controller = (lambda sc_, scheme, plan_, report, soft=soft:
                            controller.Controller(sc_, plan_, report, soft=soft))
        try:
            c = loop.run_closed_loop(sc, "full", plan=plan)
        finally:
            loop._controller = real
        m = c.metrics["closed_loop"]
        failed = [(s.t_s, s.status) for s in c.steps if s.fallback]
        planned = [(s.t_s, round(s.violations["pitch"], 3)) for s in c.steps
                   if s.violations.get("pitch", 0.0) > 1e-3]
        print(f"{'soft' if soft else 'hard'}: {c.status}, {c.fallbacks} fallbacks {failed}; "
              f"planned violation [deg] {planned}; RMS roll {m.rms_roll_after_5s_window_deg:.3f}"
              f" deg, max pitch {m.max_pitch_window_deg:.2f} deg, latency p95 "
              f"{c.latency()['p95']:.3f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
