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

import casadi as ca
import numpy as np

from .. import units

TOP = 5


def diagnose(nlp, it, top: int = TOP) -> dict:
    """{"violations": [...], "first_invalid": {...} or None, "nonfinite_variables": n}."""
    value = it.value
    x_all = np.array(value(nlp.opti.x), dtype=float).ravel()
    out = {"nonfinite_variables": int(np.sum(~np.isfinite(x_all))),
           "violations": _violations(nlp, value, top), "first_invalid": None}
    if out["nonfinite_variables"] or it.status == "invalid_number":
        out["first_invalid"] = _first_invalid(nlp, value)
    return out


def _evaluate(value, exprs: list) -> list[np.ndarray]:
    """Each expression's value at the iterate, from one evaluation of all of them (each
    value() call builds a CasADi function)."""
    if not exprs:
        return []
    flat = np.array(value(ca.vertcat(*[ca.vec(e) for e in exprs])), dtype=float).ravel()
    sizes = np.cumsum([e.numel() for e in exprs])[:-1]
    return np.split(flat, sizes)


def _violations(nlp, value, top: int) -> list[dict]:
    rows = []
    path_values = _evaluate(value, [row[2] for row in nlp.path_rows])
    for (name, t, _, lo, hi, scale), v in zip(nlp.path_rows, path_values):
        v = float(v[0])
        amount = max(lo - v, v - hi, 0.0) if np.isfinite(v) else np.inf
        if amount / scale > nlp.opt.tolerance:
            unit, f = ("deg", units.rad_to_deg(1.0)) if scale != 1.0 else ("m", 1.0)
            rows.append({"constraint": f"{name} {'<=' if v > hi else '>='} "
                                       f"{(hi if v > hi else lo) * f:g} {unit}",
                         "time_s": float(t), "amount": float(amount * f), "unit": unit,
                         "scaled": float(amount / scale)})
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
            st, unit = names[j], _unit(names[j])
            # scaled residual x the state's magnitude: the defect in the state's unit
            # (for collocation, per interval length)
            rows.append({"constraint": f"{kind} of {st}", "time_s": float(t),
                         "amount": float(r[i] * nlp.prob.x_scale[j]), "unit": unit,
                         "scaled": float(r[i])})
    rows.sort(key=lambda r: -r["scaled"])
    return rows[:top]


_HULL_UNITS = {"eta.x_n": "m", "eta.y_n": "m", "eta.z_n": "m", "eta.phi": "rad",
               "eta.theta": "rad", "eta.psi": "rad", "nu.u": "m/s", "nu.v": "m/s", "nu.w": "m/s",
               "nu.p": "rad/s", "nu.q": "rad/s", "nu.r": "rad/s"}


def _unit(state: str) -> str:
    """The unit of a state, from the hull table or the tank state's name suffix."""
    if state in _HULL_UNITS:
        return _HULL_UNITS[state]
    return {"kg": "kg", "pa": "Pa"}.get(state.rsplit("_", 1)[-1], "-")


def _first_invalid(nlp, value) -> dict | None:
    prob = nlp.prob
    names = prob.state_names
    pts = sorted(((t, x) for ph in nlp.phases for t, x in ph.path_points), key=lambda p: p[0])
    Z = np.array([np.array(value(z), dtype=float).ravel() for z in nlp.phase.Z])
    tg = nlp.t_grid
    for t, xm in pts:
        x = np.array(value(xm), dtype=float).ravel()
        if not np.all(np.isfinite(x)):
            bad = [names[i] for i in np.flatnonzero(~np.isfinite(x))]
            return {"function": "NLP variables (states)", "time_s": float(t), "outputs": bad[:5]}
        k = int(np.clip(np.searchsorted(tg, t, side="right") - 1, 0, len(Z) - 1))
        z = Z[k] if len(Z) else np.zeros(0)
        if not np.all(np.isfinite(z)):
            return {"function": "NLP variables (controls)", "time_s": float(t),
                    "outputs": [c.name for c, v in zip(prob.free, z) if not np.isfinite(v)]}
        xdot = np.array(prob.f(x, z, prob.fixed_controls(t), prob.inputs(t)), dtype=float).ravel()
        if not np.all(np.isfinite(xdot)):
            bad = [names[i] for i in np.flatnonzero(~np.isfinite(xdot))]
            return {"function": "model right-hand side (physics/vessel.py, physics/tanks.py)",
                    "time_s": float(t), "outputs": [f"d({b})/dt" for b in bad[:5]]}
    return None


def summary_lines(diagnosis: dict) -> list[str]:
    """The diagnosis as lines for the terminal."""
    out = []
    for v in diagnosis.get("violations", []):
        out.append(f"  violated: {v['constraint']} at t = {v['time_s']:.2f} s "
                   f"by {v['amount']:.3g} {v['unit']}")
    fi = diagnosis.get("first_invalid")
    if fi:
        out.append(f"  first invalid number: {fi['function']} at t = {fi['time_s']:.2f} s "
                   f"({', '.join(fi['outputs'])})")
    return out
