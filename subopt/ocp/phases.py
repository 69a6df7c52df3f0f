"""Phases of the NLP: spans of time, each transcribed stage by stage on one problem.

The horizon is one phase (its controls free, or shared with other cases of a robust plan);
the run after it to the stop depth (``after_horizon: constrain``) is another, *linked* to it
(its first node is the horizon's last), with its own duration variable and its own controls
rule: the valves on their schedules (the paper's rule), free actuators free within their
rates. A casualty is an event between two such phases. What holds for every phase is done
here, once: the physical state bounds, the scaling, the guess of its states.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

#: The bounds of the duration of the phase after the horizon [s]: a rise from the horizon to
#: the stop depth takes seconds, never ten minutes.
AFTER_DURATION = (1.0, 600.0)


@dataclass
class Phase:
    """One transcribed phase: its variables and what the solver layer needs of them."""

    t0: float
    durations: list               # h_k: floats, or MX when the phase's duration is free
    X: list                       # MX (nx) at the N+1 nodes
    Z: list                       # MX (nz) per interval (empty when the controls are fixed)
    XC: list = field(default_factory=list)   # collocation states per interval (collocation)
    tau: np.ndarray = field(default_factory=lambda: np.zeros(0))  # collocation points in [0, 1]
    integral: object = 0          # int of the stage cost
    stage_costs: list = field(default_factory=list)   # its part on each interval
    path_points: list = field(default_factory=list)   # (t_nominal, x MX) where path holds
    ZP: list = field(default_factory=list)   # previous interval's controls, carried (FATROP)
    defects: list = field(default_factory=list)
    """(t, MX, kind): the dynamics residuals per interval, scaled by the state magnitudes."""
    prob: object = None
    """The ``Problem`` it is transcribed on (a robust case's own boat)."""
    linked: bool = False
    """Its first node is the previous phase's last (bounded, scaled and guessed there)."""
    label: str = ""
    """What its path constraints' names carry (a robust case's `` (name)``)."""
    duration: object = None
    """Its duration variable (MX), when the duration is free."""

    def node_times(self) -> np.ndarray:
        """The times of its nodes [s]; with a free duration, those of its nominal steps (the
        guess)."""
        h = [float(x) if not isinstance(x, ca.MX) else None for x in self.durations]
        if any(v is None for v in h):
            n = len(h)
            return np.array([self.t0 + k * (self.path_points[-1][0] - self.t0) / n
                             for k in range(n + 1)])
        return self.t0 + np.concatenate([[0.0], np.cumsum(h)])

    def own_nodes(self) -> list:
        """Its nodes that are its own (a linked phase's first is the previous phase's)."""
        return self.X[1:] if self.linked else self.X


def bound_states(core, phases: list[Phase]) -> None:
    """Each phase's physical state bounds at its nodes after the first (the first is fixed
    or linked) and at its collocation points: simple bounds, which the solver keeps its
    iterates inside."""
    for p in phases:
        lo, hi = ca.DM(p.prob.x_lower), ca.DM(p.prob.x_upper)
        for xk in p.X[1:]:
            core.bound(lo, xk, hi)
        for xc in p.XC:
            for j in range(xc.shape[1]):
                core.bound(lo, xc[:, j], hi)


def scale_states(core, phases: list[Phase]) -> None:
    """Each phase's states scaled by their physical magnitudes (``Problem.x_scale``), and a
    free duration by 10 s."""
    for p in phases:
        sx = ca.DM(p.prob.x_scale)
        for xk in p.own_nodes():
            core.scale(xk, sx)
        for xc in p.XC:
            core.scale(xc, ca.repmat(sx, 1, xc.shape[1]))
        if p.duration is not None:
            core.scale(p.duration, 10.0)


def guess_states(core, p: Phase, source) -> None:
    """A phase's states from a simulation or a trajectory, by name, at its nodes and
    collocation points."""
    names = p.prob.state_names
    tlist = p.node_times()
    xs = source.states_at(names, tlist)
    for k, xk in enumerate(p.X):
        if not (p.linked and k == 0):
            core.guess(xk, xs[k])
    for k, xc in enumerate(p.XC):
        tc = tlist[k] + p.tau * (tlist[k + 1] - tlist[k])
        core.guess(xc, source.states_at(names, tc).T)


def after_horizon(core, tr, prob, previous: Phase, T: float, intervals: int, rise_s: float,
                  stop_depth: float, depth_state: int, inputs_at=None) -> Phase:
    """The phase after the horizon (which ends at T) to the stop depth, linked to
    ``previous``: its duration a variable within ``AFTER_DURATION`` (its nominal steps from
    ``rise_s``, the standard run's time after the horizon), the valves on their schedules, the
    free actuators' rates free within their limits, the depth at its end the stop depth.
    ``inputs_at``: its stages' start times -> their inputs, as ``Transcription.transcribe``
    takes them (None: the schedules)."""
    duration = core.variable()
    h_nominal = max(rise_s, 1.0) / intervals
    controls = "fixed"
    if prob.actuators:
        lo_r, hi_r = (ca.DM(b[prob.nv:]) for b in prob.control_bounds())
        controls = []
        for k in range(intervals):
            r = core.variable(len(prob.actuators))
            core.bound(lo_r, r, hi_r)
            controls.append(ca.vertcat(ca.DM(prob.scheduled_z(T + k * h_nominal)[:prob.nv]), r))
    p = tr.transcribe(core, prob, previous.X[-1], T, [duration / intervals] * intervals,
                      [h_nominal] * intervals, controls, 0.0,
                      stage_inputs=None if inputs_at is None
                      else inputs_at(T + np.arange(intervals) * h_nominal))
    core.bound(AFTER_DURATION[0], duration, AFTER_DURATION[1])
    core.constrain(p.X[-1][depth_state] == stop_depth)
    p.linked, p.duration = True, duration
    return p
