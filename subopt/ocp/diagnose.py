"""Why a solve failed, read off its last iterate.

Two questions a user asks of a failed solve, answered in summary.json and on the terminal:

* **Which constraints are violated, where and by how much?** Every path constraint (pitch,
  roll, depth; at each node and collocation point) and every dynamics residual (the continuity
  of the states between intervals and, with collocation, the collocation equations, scaled by
  the states' magnitudes) is evaluated at the last iterate; the largest violations are listed
  with their name, time and amount in physical units.
* **For an invalid number: which function first produced it, and when?** The model's right-hand
  side is evaluated at the iterate's states in time order; the first non-finite output names
  the state derivative and the time.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..model import column_of

TOP = 5


@dataclass(frozen=True)
class Violation:
    """One violated constraint at the last iterate."""

    constraint: str
    """What is violated: ``pitch <= 25 deg``, ``continuity of MBT5.tank_air_kg``."""
    time_s: float
    amount: float
    """By how much, in ``unit``."""
    unit: str
    scaled: float
    """By how much as the solver sees it (divided by the constraint's scale) [-]."""


@dataclass(frozen=True)
class FirstInvalid:
    """Where the first NaN or Inf appears, in time order."""

    function: str
    """The NLP's own variables, or the model's right-hand side."""
    time_s: float
    outputs: tuple[str, ...]
    """Which of its outputs are not finite (at most five)."""


@dataclass(frozen=True)
class LimitConflict:
    """A user's path constraint that no plan can hold: the least violating plan (every path
    constraint soft) passes it."""

    constraint: str
    """``pitch <= 0.4 deg``."""
    from_s: float
    """Where the least violating plan first passes it [s]."""
    reaches: float
    """The value that plan reaches, in ``unit``, at ``time_s``."""
    time_s: float
    unit: str


@dataclass(frozen=True)
class Diagnosis:
    """Why a solve did not converge, read off its last iterate."""

    violations: tuple[Violation, ...]
    """The most violated constraints, largest (scaled) first."""
    first_invalid: FirstInvalid | None
    nonfinite_variables: int
    """How many of the NLP's variables are NaN or Inf."""
    conflicts: tuple[LimitConflict, ...] = ()
    """The user's path constraints that make the problem infeasible (found by solving it
    again with them soft), named first."""


def diagnose(nlp, it, top: int = TOP) -> Diagnosis:
    value = it.value
    x_all = np.array(value(nlp.core.x), dtype=float).ravel()
    nonfinite = int(np.sum(~np.isfinite(x_all)))
    first = _first_invalid(nlp, value) if nonfinite or it.status == "invalid_number" else None
    return Diagnosis(violations=tuple(_violations(nlp, value, top)), first_invalid=first,
                     nonfinite_variables=nonfinite)


def _evaluate(value, exprs: list) -> list[np.ndarray]:
    """Each expression's value at the iterate, from one evaluation of all of them (each
    value() call builds a CasADi function)."""
    if not exprs:
        return []
    flat = np.array(value(ca.vertcat(*[ca.vec(e) for e in exprs])), dtype=float).ravel()
    sizes = np.cumsum([e.numel() for e in exprs])[:-1]
    return np.split(flat, sizes)


def _violations(nlp, value, top: int) -> list[Violation]:
    rows = []
    path_values = _evaluate(value, [row.value for row in nlp.path_rows])
    for row, v in zip(nlp.path_rows, path_values):
        v, lo, hi = float(v[0]), row.lower, row.upper
        amount = max(lo - v, v - hi, 0.0) if np.isfinite(v) else np.inf
        if amount / row.scale > nlp.opt.tolerance:
            pl = row.limit
            rows.append(Violation(f"{row.name} {'<=' if v > hi else '>='} "
                                  f"{float(pl.shown(hi if v > hi else lo)):g} {pl.unit}",
                                  float(row.time_s), float(pl.shown(amount)), pl.unit,
                                  float(amount / row.scale)))
    names = nlp.prob.state_names
    defects = [d for ph in nlp.phases for d in ph.defects]
    for (t, _, kind), r in zip(defects, _evaluate(value, [d[1] for d in defects])):
        r = np.abs(r)
        if not r.size:
            continue
        r = np.where(np.isfinite(r), r, np.inf)
        i = int(np.argmax(r))
        if r[i] > nlp.opt.tolerance:
            # collocation residuals are stacked point by point: state = i mod nx
            j = i % len(names)
            column, factor = column_of(names[j])
            # scaled residual x the state's magnitude: the defect in the column's unit
            # (for collocation, per interval length)
            rows.append(Violation(f"{kind} of {column}", float(t),
                                  float(r[i] * nlp.prob.x_scale[j] * factor), _unit(column),
                                  float(r[i])))
    rows.sort(key=lambda r: -r.scaled)
    return rows[:top]


_UNITS = {"m": "m", "deg": "deg", "mps": "m/s", "degps": "deg/s", "kg": "kg", "pa": "Pa"}


def _unit(column: str) -> str:
    """The unit of a column, from its name's suffix (``roll_deg``, ``MBT3.tank_pressure_pa``)."""
    return _UNITS.get(column.rsplit("_", 1)[-1], "-")


def _first_invalid(nlp, value) -> FirstInvalid | None:
    prob = nlp.prob
    names = prob.state_names
    pts = sorted(((t, x) for ph in nlp.phases for t, x in ph.path_points), key=lambda p: p[0])
    Z = np.array([np.array(value(z), dtype=float).ravel() for z in nlp.phase.Z])
    tg = nlp.t_grid
    for t, xm in pts:
        x = np.array(value(xm), dtype=float).ravel()
        if not np.all(np.isfinite(x)):
            bad = [column_of(names[i])[0] for i in np.flatnonzero(~np.isfinite(x))]
            return FirstInvalid("NLP variables (states)", float(t), tuple(bad[:5]))
        k = int(np.clip(np.searchsorted(tg, t, side="right") - 1, 0, len(Z) - 1))
        z = Z[k] if len(Z) else np.zeros(0)
        if not np.all(np.isfinite(z)):
            return FirstInvalid("NLP variables (controls)", float(t),
                                tuple(c.name for c, v in zip(prob.free, z) if not np.isfinite(v)))
        xdot = np.array(prob.f(x, z, prob.fixed_controls(t), prob.inputs(t)), dtype=float).ravel()
        if not np.all(np.isfinite(xdot)):
            bad = [column_of(names[i])[0] for i in np.flatnonzero(~np.isfinite(xdot))]
            return FirstInvalid("model right-hand side (physics/vessel.py, physics/tanks.py)",
                                float(t), tuple(f"d({b})/dt" for b in bad[:5]))
    return None


def limit_conflicts(table, violations: dict) -> tuple[LimitConflict, ...]:
    """The path constraints of ``table`` (``scenario.limits``) that the least violating plan
    passes, from its soft violations (``Core.soft_violations``, by name)."""
    out = []
    for pl in table:
        v = violations.get(pl.name)
        if v is None or v.first_s is None:
            continue
        upper = np.isfinite(pl.upper)
        held = pl.held[1] if upper else pl.held[0]   # what the slack is measured from
        reached = float(pl.shown(held)) + (v.amount if upper else -v.amount)
        out.append(LimitConflict(pl.text(upper), float(v.first_s), reached, float(v.time_s),
                                 pl.unit))
    return tuple(sorted(out, key=lambda c: c.from_s))


def summary_lines(diagnosis: Diagnosis | None) -> list[str]:
    """The diagnosis as lines for the terminal: the user's limits that cannot be met first."""
    if diagnosis is None:
        return []
    out = [f"  cannot be met: {c.constraint} from t = {c.from_s:.2f} s (the least violating "
           f"plan reaches {c.reaches:.3g} {c.unit} at t = {c.time_s:.2f} s)"
           for c in diagnosis.conflicts]
    out += [f"  violated: {v.constraint} at t = {v.time_s:.2f} s by {v.amount:.3g} {v.unit}"
            for v in diagnosis.violations]
    fi = diagnosis.first_invalid
    if fi:
        out.append(f"  first invalid number: {fi.function} at t = {fi.time_s:.2f} s "
                   f"({', '.join(fi.outputs)})")
    return out
