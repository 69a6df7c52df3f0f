"""The moving window: the NLP whose stages are parameters, so that one built NLP serves every
re-plan of a closed loop and every case of a sweep.

Each interval's duration, fixed valves, actuators and tracking flag, and each path point's
relaxation are parameters (``set_stages``); at their defaults (``scheduled_stages``, no
relaxation) it is the scenario's own problem. The past is frozen by them: an interval of the
past gets a duration of 0 (it carries its start state unchanged and adds nothing to the
objective) and its controls are held by their bounds at what was applied; the measured start
and the past are not path-constrained (a relaxation far beyond any value the model reaches),
so that a plan exists whatever the plant's state. With ``limits_as_parameters`` the path
constraints' limits are parameters too (``set_path_limits``: a sweep's cases differ in them).
"""
from __future__ import annotations

import numpy as np

from ..scenario.settings import Fault
from .nlp import Nlp

#: The relaxation of a path point that is not constrained (the start, the past): far beyond
#: any pitch [rad] or depth [m] the model reaches.
UNCONSTRAINED = 1e3


class WindowNlp(Nlp):
    """An ``Nlp`` on a moving window (module docstring)."""

    def __init__(self, *args, limits_as_parameters: bool = False, **kwargs):
        self.limits_as_parameters = limits_as_parameters
        super().__init__(*args, **kwargs)

    def _refuse(self) -> None:
        super()._refuse()
        if self.opt.after_horizon == "constrain":
            raise ValueError("a moving window has no after-horizon phase")
        if self.prob.actuators:
            raise ValueError("free actuators are planned in one solve, not re-planned")

    def _stages(self):
        core, N, prob = self.core, self.opt.intervals, self.prob
        h, on = core.parameter("h", N), core.parameter("on", N)
        uf = core.parameter("u_fixed", prob.model.u.numel(), N)
        w = core.parameter("w", prob.model.w.numel(), N)
        return [h[k] for k in range(N)], lambda k: (uf[:, k], w[:, k], on[k])

    def _relaxation(self, points: int):
        return self.core.parameter("relax", points)

    def _path_limits(self) -> list[tuple]:
        if not self.limits_as_parameters:
            return super()._path_limits()
        p = self.core.parameter("limits", len(self.prob.path), 2)
        self.set_path_limits([(pc.lower, pc.upper) for pc in self.prob.path])
        return [(p[i, 0], p[i, 1]) for i in range(len(self.prob.path))]

    def _defaults(self) -> None:
        super()._defaults()
        self.path_times = np.array([float(tp) for p in self.phases for tp, _ in p.path_points])
        """The nominal time of each path point [s], in the order of the relaxations."""
        self.set_stages(np.full(self.opt.intervals, self.h),
                        *self.scheduled_stages(self.t_grid[:-1]), self.relaxation())

    # -- the window's numbers -----------------------------------------------------------
    def scheduled_stages(self, times: np.ndarray) -> tuple:
        """(u_fixed, w, tracking on) of stages starting at ``times``, from the scenario's
        schedules: the window's stage parameters (``set_stages``)."""
        return stage_schedules(self.prob, times, self.opt.pitch_tracking_from)

    def relaxation(self, free_from: float = -np.inf, free_after: float = np.inf) -> np.ndarray:
        """Each path point's relaxation: constrained (0) from ``free_from`` (exclusive, the
        measured start) to ``free_after`` (inclusive, the end of what a plan can change);
        unconstrained (``UNCONSTRAINED``) elsewhere."""
        t = self.path_times
        return np.where((t <= free_from + 1e-9) | (t > free_after + 1e-9), UNCONSTRAINED, 0.0)

    def set_stages(self, h, uf, w, on, relax) -> None:
        """The stage parameters: each interval's duration [s] (0: an interval of the past),
        fixed valves (columns), actuators (columns) and tracking flag, and each path point's
        relaxation (0: constrained; ``UNCONSTRAINED``: not)."""
        par = self.core.parameters
        par["h"], par["u_fixed"], par["w"], par["on"], par["relax"] = h, uf, w, on, relax

    def set_path_limits(self, limits: list[tuple[float, float]]) -> None:
        """The path constraints' (lower, upper) limits as held (``limits_as_parameters``), in
        the order of the problem's ``path`` (an infinite side is not a constraint: its
        parameter is unused)."""
        vals = np.array(limits, dtype=float).reshape(-1, 2)
        self.core.parameters["limits"] = np.where(np.isfinite(vals), vals, 0.0)

    def hold(self, fault: Fault, value: float, columns: np.ndarray, uf: np.ndarray,
             lo: np.ndarray, hi: np.ndarray) -> None:
        """A failed valve held at ``value`` on the intervals ``columns``: a scheduled one in
        the stage inputs ``uf``, a free one by its bounds ``lo``, ``hi`` (in place)."""
        prob = self.prob
        uf[prob.model.control_names.index(fault.control), columns] = value
        names = [c.name for c in prob.free]
        if fault.control in names:
            i = names.index(fault.control)
            lo[i, columns] = hi[i, columns] = value


def stage_schedules(prob, times: np.ndarray, tracking_from: float) -> tuple:
    """(u_fixed, w, tracking on) of stages starting at ``times`` from a problem's schedules."""
    uf = np.array([prob.fixed_controls(t) for t in times]).T
    w = np.array([prob.inputs(t) for t in times]).T
    on = np.array([1.0 if t >= tracking_from else 0.0 for t in times])
    return uf, w, on
