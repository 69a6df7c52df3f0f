"""The boats of a robust plan, as the NLP sees them (``optimisation.robust``).

Each case is the scenario on its own boat (``Scenario.with_boat``: its vessel, initial state)
with its own faults; the controls are shared. A fault acts in the NLP from the grid node
nearest its time (the re-simulation: from its time exactly): from there a shut valve delivers
0, an open one 1 and a stuck one what was commanded in the interval it failed in, whatever the
commands (``Fault.aperture``). A fault after the horizon does not act in the NLP. Cases whose
boats are alike share one ``Problem``, so one stage function and one compiled library.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..model import QUASI_STATIC_AIR, FORCE_COEFFICIENTS
from ..scenario.settings import Fault, Optimisation, Plant, RobustCase, Scenario
from .problem import Problem, build_problem, problem_on


@dataclass
class Case:
    """One boat of the NLP: its problem, its weight in ``mean``, and its faults."""

    name: str
    prob: Problem
    weight: float
    faults: tuple[Fault, ...] = ()
    nominal: bool = False
    """The scenario's own boat, without faults."""

    def fault_nodes(self, t_grid: np.ndarray) -> list[tuple[Fault, int]]:
        """Each fault that acts within the horizon, with the interval it acts from (the grid
        node nearest its time)."""
        out = []
        for f in self.faults:
            k = int(np.argmin(np.abs(t_grid - f.at)))
            if k < len(t_grid) - 1:
                out.append((f, k))
        return out

    def control_map(self, t_grid: np.ndarray, Z: list):
        """(k, z) -> the apertures the free valves deliver in interval k when z is
        commanded (None: the commands themselves, no free valve fails)."""
        free = [c.name for c in self.prob.free]
        acting = [(f, k, free.index(f.control)) for f, k in self.fault_nodes(t_grid)
                  if f.control in free]
        if not acting:
            return None

        def delivered(k: int, z):
            parts = [z[i] for i in range(z.shape[0])]
            for f, kf, i in acting:
                if k >= kf:   # held: what was commanded in the interval it failed in
                    parts[i] = f.aperture(parts[i], Z[kf][i])
            return ca.vertcat(*parts)
        return delivered

    def fixed_inputs(self, t_grid: np.ndarray, tracking_from: float):
        """k -> (u_fixed, w, tracking on) of interval k, the scheduled (not free) valves
        faulted (None: the schedules, no scheduled valve fails within the horizon)."""
        prob = self.prob
        free = {c.name for c in prob.free}
        names = prob.model.control_names
        acting = []   # (fault, its interval, its valve, the schedule's aperture then)
        for f, kf in self.fault_nodes(t_grid):
            if f.control not in free:
                i = names.index(f.control)
                acting.append((f, kf, i, prob.fixed_controls(t_grid[kf])[i]))
        if not acting:
            return None

        def inputs(k: int):
            t = t_grid[k]
            u = prob.fixed_controls(t)
            for f, kf, i, held in acting:
                if k >= kf:
                    u[i] = f.aperture(u[i], held)
            return u, prob.inputs(t), 1.0 if t >= tracking_from else 0.0
        return inputs


def build_cases(sc: Scenario, opt: Optimisation, nominal: Problem) -> list[Case]:
    """The NLP's cases of ``opt.robust``, in its order; ``nominal``: the problem of the
    scenario's own boat, which every case on that boat shares. Cases whose boats differ from
    the scenario's only in force coefficients or in their start share one problem too, those
    numbers its inputs (``shared_inputs``; ``problem.problem_on``): one model and one compiled
    library for all of them, not one each."""
    robust = opt.robust
    inputs = shared_inputs(sc, robust)
    base = dataclasses.replace(sc, model_parameters=inputs) if inputs else sc
    shared = build_problem(base, opt) if inputs else nominal
    built: list[tuple[RobustCase, Problem]] = []

    def problem(case: RobustCase) -> Problem:
        b = case.boat
        if b.vessel is None and b.tanks is None and b.motion is None:
            return shared
        on = problem_on(shared, base.with_boat(b))
        if on is not None:
            return on
        for other, prob in built:
            o = other.boat
            if (o.vessel, o.tanks, o.motion) == (b.vessel, b.tanks, b.motion):
                return prob
        prob = build_problem(sc.with_boat(b), opt)
        built.append((case, prob))
        return prob

    return [Case(c.name, problem(c), w, c.boat.faults, c.boat == Plant())
            for c, w in zip(robust.cases, robust.weights)]


def shared_inputs(sc: Scenario, robust) -> tuple[str, ...]:
    """What the cases' shared model takes as inputs (``Scenario.model_parameters``): the force
    coefficients in which a case's vessel differs from the scenario's, and the shut tanks'
    air when a case starts elsewhere (the start sets it); () when no case needs them."""
    own = sc.vessel.hydro.coefficients if sc.vessel is not None else {}
    names, moved = set(), False
    for c in robust.cases:
        v = c.boat.vessel
        if v is not None:
            theirs = v.hydro.coefficients
            names |= {k for k in set(own) | set(theirs)
                      if k in FORCE_COEFFICIENTS and own.get(k, 0.0) != theirs.get(k, 0.0)}
        moved = moved or c.boat.motion is not None
    if not names and not moved:
        return ()
    return tuple(sorted(names)) + ((QUASI_STATIC_AIR,) if moved else ())
