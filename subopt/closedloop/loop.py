"""The closed loop: measure the plant, re-plan, apply the first interval, again.

``run_closed_loop`` first solves the scenario as ``subopt solve`` does (the open-loop plan, for
the nominal boat from the nominal state), then runs the loop on the plant over the horizon;
after it the plant follows the scenario's schedules (the paper's rule, as the open loop does)
to the stop depth. On the same plant it also runs the open-loop plan as a time table and the
standard manoeuvre, so the three runs' metrics (``metrics.Metrics``) compare like with like.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .. import interrupt, writers
from ..errors import EXIT_FAILED, EXIT_INTERRUPTED
from ..metrics import Metrics, manoeuvre
from ..ocp.problem import ControlSchedule
from ..ocp.result import OptimalResult
from ..ocp.solve import solve
from ..ocp.status import EXIT_CODES, USABLE
from ..progress import QUIET, Reporter
from ..scenario.settings import Scenario
from ..simulate import SimulationResult
from .controller import Controller, Step
from .plant import Plant, run_plant

#: The three runs on the plant, in the order of summary.json's ``runs``.
RUNS = ("closed_loop", "open_loop", "standard")


@dataclass
class ClosedLoopResult(writers.Saveable):
    """A closed-loop run: every re-plan, and the plant under the closed loop, the open-loop
    plan and the standard manoeuvre."""

    scenario: Scenario
    scheme: str
    interval_s: float
    status: str
    """``converged`` (every re-plan converged), ``fallback`` (some failed: the previous plan
    was applied), ``interrupted``, ``error`` (the plant's simulation failed), or the open-loop
    plan's own status when it gave no plan to start from."""
    message: str
    plan: OptimalResult
    steps: list[Step] = field(default_factory=list)
    closed: SimulationResult | None = None
    open_loop: SimulationResult | None = None
    standard: SimulationResult | None = None
    t_grid: np.ndarray | None = None
    """The control grid of the applied controls [s]."""
    applied: np.ndarray | None = None
    """The free controls applied per control interval (rows), ``plan.control_names``."""
    metrics: dict[str, Metrics] = field(default_factory=dict)
    """Each run of ``RUNS`` on the plant."""
    wall_s: float = 0.0
    held: dict[str, float] = field(default_factory=dict)
    """The aperture each stuck valve held, from its failure on."""

    @property
    def ok(self) -> bool:
        return self.status == "converged"

    @property
    def exit_code(self) -> int:
        if self.status == "interrupted":
            return EXIT_INTERRUPTED
        return EXIT_CODES.get(self.status, EXIT_FAILED)

    @property
    def fallbacks(self) -> int:
        return sum(s.fallback for s in self.steps)

    @property
    def late(self) -> int:
        """Re-plans slower than the interval (``Step.late``)."""
        return sum(s.late for s in self.steps)

    def latency(self) -> dict[str, float]:
        """Median, 95th percentile and largest latency of the re-plans [s]."""
        w = np.array([s.wall_s for s in self.steps]) if self.steps else np.zeros(1)
        return {"median": float(np.median(w)), "p95": float(np.percentile(w, 95)),
                "max": float(np.max(w))}


def run_closed_loop(sc: Scenario, scheme: str | None = None, *, report: Reporter = QUIET,
                    plan: OptimalResult | None = None) -> ClosedLoopResult:
    """The closed loop of the scenario (``mpc`` and ``plant`` sections) with ``scheme``
    (``full`` or ``rti``; default: the scenario's). ``plan``: the open-loop optimum, if it was
    already solved."""
    t_all = time.perf_counter()
    scheme = scheme or sc.mpc.scheme
    opt = sc.optimisation
    interval = sc.mpc.interval or opt.horizon / opt.intervals
    if plan is None:
        report.notice("the open-loop plan: the scenario's optimisation, for the nominal boat")
        plan = solve(sc, report=report)
    out = ClosedLoopResult(sc, scheme, interval, plan.status, "", plan)
    if plan.status not in (*USABLE, "inconsistent"):
        out.message = f"the open-loop plan ended {plan.status}: no plan to start the loop from"
        return out
    with interrupt.handle_signals():
        _loop(sc, scheme, interval, plan, out, report)
    if out.status not in ("interrupted", "error"):
        out.status = "fallback" if out.fallbacks else "converged"
        out.message = (f"{out.fallbacks} of {len(out.steps)} re-plans failed: the previous plan "
                       "was applied" if out.fallbacks else f"{len(out.steps)} re-plans converged")
    out.open_loop = run_plant(sc, ControlSchedule(plan.nlp.prob, plan.t_grid, plan.Z))
    out.standard = run_plant(sc)
    out.metrics = {name: manoeuvre(r, opt.horizon) for name, r in
                   zip(RUNS, (out.closed, out.open_loop, out.standard))}
    out.wall_s = time.perf_counter() - t_all
    return out


def _controller(sc: Scenario, scheme: str, plan: OptimalResult, report: Reporter):
    if scheme == "rti":
        from .rti import RtiController
        return RtiController(sc, plan, report, form=sc.mpc.rti_qp)
    return Controller(sc, plan, report)


def _loop(sc, scheme, interval, plan, out: ClosedLoopResult, report: Reporter) -> None:
    """Re-plan every ``interval`` over the horizon, then the scenario's schedules to the end."""
    opt = sc.optimisation
    plant = Plant(sc)
    ctl = _controller(sc, scheme, plan, QUIET)
    h = opt.horizon / opt.intervals
    n_steps = int(round(opt.horizon / interval))
    applied = np.array(plan.Z, dtype=float)
    report.start(f"closed loop, {scheme}, every {interval:g} s")
    for k in range(n_steps):
        t = k * interval
        if not plant.running or interrupt.requested():
            break
        known = [f for f in sc.plant.faults if sc.mpc.knows_faults and f.at <= t + 1e-9]
        step = ctl.step(t, plant.measure(ctl.names), known, plant.held)
        step.late = bool(ctl.held_intervals) and step.wall_s > interval
        out.steps.append(step)
        j = int(round(t / h))
        applied[j:j + ctl.m] = ctl.applied(t)
        report.update(f"t = {t:g} s, {step.status} after {step.iterations} iterations, "
                      f"{step.wall_s * 1000:.0f} ms")
        plant.advance(ctl.command(), t + interval)
    if interrupt.requested():
        out.status, out.message = "interrupted", (f"interrupted ({interrupt.requested()}) at "
                                                  f"t = {plant.t:g} s")
        interrupt.reset()
        plant.sim.resume()
    # after the horizon (or an interruption: what was done, run to its end) the schedules
    plant.advance(ControlSchedule(plan.nlp.prob, plan.t_grid, applied), sc.simulation.duration)
    out.closed = plant.result()
    if out.closed.status == "failed":
        out.status, out.message = "error", f"the plant's simulation failed: {out.closed.message}"
    out.t_grid, out.applied, out.held = plan.t_grid, applied, dict(plant.held)
    report.end(f"{len(out.steps)} re-plans, {sum(s.fallback for s in out.steps)} fallbacks")
