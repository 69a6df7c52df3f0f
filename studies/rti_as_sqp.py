"""Would repeated real-time iterations re-plan to tolerance? Full Gauss-Newton SQP steps on one
window from the benchmark's upset, with either QP form, against IPOPT's warm re-plan.

    python -m studies.rti_as_sqp [-N 30] [--steps 8] [--form stagewise|condensed]

On the default rise at N intervals, the plan is solved, then re-planned by IPOPT from a start
1 deg more heeled and 3 m deeper (``OptimalResult.replan``, benchmarks/solve_time.py's
``PERTURB``); then an RTI controller (``closedloop.rti``) takes ``--steps`` steps at t = 0
from that start, each a full step of the QP at its last iterate. Printed per step: its time
(preparation and feedback), the largest violation of the collocation equations (scaled) and
the objective. A step of the real-time iteration is one SQP iteration without globalisation;
this shows whether such steps converge from that far off.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np

from subopt import load_scenario, solve
from subopt.closedloop.rti import RtiController


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-N", type=int, default=30, help="control intervals (default 30)")
    ap.add_argument("--steps", type=int, default=8)
    ap.add_argument("--form", default="stagewise", choices=("stagewise", "condensed"))
    a = ap.parse_args(argv)
    sc = load_scenario("emergency_rise")
    sc = dataclasses.replace(sc, optimisation=dataclasses.replace(sc.optimisation, intervals=a.N),
                             mpc=dataclasses.replace(sc.mpc, delay="none"))
    plan = solve(sc, quiet=True)
    roll, depth = np.radians(1.0), 3.0
    rp = plan.replan(roll=roll, depth=depth)
    print(f"IPOPT's re-plan: {rp.status}, {rp.iterations} iterations, {rp.wall_s:.2f} s, "
          f"objective {rp.objective:.7f}")
    x = plan.nlp.prob.offset_x0(roll, depth)
    c = RtiController(sc, plan, form=a.form)
    for k in range(a.steps):
        t = time.perf_counter()
        st = c.step(0.0, x, [], {})
        wall = time.perf_counter() - t
        g, lbg, ubg = (np.array(v).ravel() for v in c._residual(c.w, c.nlp.core.parameter_vector()))
        eq = float(np.max(np.maximum(lbg - g, g - ubg)[c._rows].clip(0)))
        J = float(c.nlp.core.value_at(c.nlp.J, c.w))
        print(f"step {k}: {st.status}, {1e3 * wall:.0f} ms ({1e3 * st.prepare_s:.0f} preparing), "
              f"equations violated by {eq:.2f}, objective {J:.7f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
