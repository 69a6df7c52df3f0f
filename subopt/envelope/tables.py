"""What an envelope's folder holds besides its task log: every run tried (``envelope.csv``), each
point's boundary (``boundary.csv``), ``summary.json`` with the checks of the envelope's own
physics, the figure and ``report.html``."""
from __future__ import annotations

import csv
import io
import math

import numpy as np

from .. import report
from ..files import jsonable
from ..sweep.store import cell, versions
from .spec import Envelope

#: The columns of envelope.csv after the procedure, the axes and the size.
TRIAL_COLUMNS = ("recovered", "limit", "by", "unit", "time_s", "deepest_m", "max_abs_pitch_deg",
                 "status", "iterations", "wall_s", "message")
#: The columns of boundary.csv after the procedure and the axes.
BOUNDARY_COLUMNS = ("lost_from", "where", "runs")


def _csv(header: list[str], rows: list[list]) -> str:
    """A table's CSV, its cells as cases.csv's (``sweep.store.cell``)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows([cell(v) for v in r] for r in rows)
    return buf.getvalue()


def _head(env: Envelope) -> list[str]:
    return ["procedure", env.axes[0].name, env.axes[1].name]


def trials_csv(env: Envelope, tasks: list[dict]) -> str:
    """Every run tried, task by task, in the order run."""
    cols = _head(env) + [env.size_name, *TRIAL_COLUMNS]
    return _csv(cols, [[t.get(c) for c in cols] for task in tasks for t in task["trials"]])


def boundary_csv(env: Envelope, tasks: list[dict]) -> str:
    """Per point and procedure: the largest recoverable size and the smallest that was not."""
    cols = _head(env) + [env.size_name, *BOUNDARY_COLUMNS]
    return _csv(cols, [[b.get(c) for c in cols] for task in tasks for b in task["boundaries"]])


def grid(env: Envelope, tasks: list[dict], procedure: str) -> np.ndarray:
    """The largest recoverable size per point (rows: the first axis; NaN: not found, or below
    the range; the range's high end where it is above it)."""
    a, b = env.axes
    out = np.full((len(a.values), len(b.values)), np.nan)
    for task in tasks:
        if task["procedure"] != procedure:
            continue
        for bd in task["boundaries"]:
            i, j = a.values.index(bd[a.name]), b.values.index(bd[b.name])
            v = bd[env.size_name]
            out[i, j] = np.nan if v is None else v
    return out


def found(env: Envelope, tasks: list[dict], procedure: str) -> np.ndarray:
    """Which points have a boundary (a task finished them)."""
    a, b = env.axes
    out = np.zeros((len(a.values), len(b.values)), dtype=bool)
    for task in tasks:
        if task["procedure"] == procedure:
            for bd in task["boundaries"]:
                out[a.values.index(bd[a.name]), b.values.index(bd[b.name])] = True
    return out


def _size(v: float, below: float) -> float:
    """A boundary for comparisons: below the range counts as less than its low end."""
    return below if math.isnan(v) else v


def checks(env: Envelope, tasks: list[dict]) -> dict:
    """The envelope's own physics: the optimal boundary contains the standard one (within the
    tolerance), and the boundary does not grow with the first axis (deeper) at a fixed second
    (speed): each with the points where it does not hold."""
    lo = env.size_range[0] - env.tolerance
    out = {}
    if {"standard", "optimal"} <= set(env.procedures):
        s, o = grid(env, tasks, "standard"), grid(env, tasks, "optimal")
        both = found(env, tasks, "standard") & found(env, tasks, "optimal")
        where = [_point(env, i, j) for i, j in zip(*np.nonzero(both)) if
                 _size(o[i, j], lo) < _size(s[i, j], lo) - env.tolerance * (1 + 1e-9)]
        out["optimal_contains_standard"] = {"holds": not where, "points_where_not": where}
    for p in env.procedures:
        g, have = grid(env, tasks, p), found(env, tasks, p)
        where = [_point(env, i + 1, j) for j in range(g.shape[1]) for i in range(g.shape[0] - 1)
                 if have[i, j] and have[i + 1, j]
                 and _size(g[i + 1, j], lo) > _size(g[i, j], lo) + env.tolerance * (1 + 1e-9)]
        out[f"{p}_not_growing_along_{env.axes[0].name}"] = {"holds": not where,
                                                             "points_where_not": where}
    return out


def _point(env: Envelope, i: int, j: int) -> dict:
    a, b = env.axes
    return {a.name: a.values[i], b.name: b.values[j]}


def summary(run) -> dict:
    env, tasks = run.envelope, run.tasks
    trials = [t for task in tasks for t in task["trials"]]
    points = [bd for task in tasks for bd in task["boundaries"]]
    per = {}
    for p in env.procedures:
        mine = [t for t in trials if t["procedure"] == p]
        pts = [bd for bd in points if bd["procedure"] == p]
        per[p] = {"runs": len(mine), "points": len(pts),
                  "runs_per_point": (len(mine) / len(pts)) if pts else None,
                  "run_s_median": float(np.median([t["wall_s"] for t in mine])) if mine else None,
                  "recovered_runs": sum(t["recovered"] for t in mine),
                  "limits": {k: sum(t["limit"] == k for t in mine)
                             for k in sorted({t["limit"] for t in mine if t["limit"]})},
                  "boundary": [[None if math.isnan(v) else v for v in row]
                               for row in grid(env, tasks, p).tolist()]}
    status = ("interrupted" if run.interrupted else "completed"
              if not run.failed and len(tasks) == len(env.tasks()) else "some tasks failed")
    return jsonable({
        "command": "envelope", "scenario": env.name, "source": env.source, "status": status,
        "exit_code": run.exit_code, "size": env.resolved()["size"],
        "axes": env.resolved()["axes"], "procedures": per, "checks": checks(env, tasks),
        "tasks": {"total": len(env.tasks()), "finished": len(tasks), "skipped": run.skipped,
                  "failed": run.failed},
        "runs": len(trials), "wall_s": run.wall_s, "workers": run.workers,
        "runs_per_minute": len(trials) / run.wall_s * 60 if run.wall_s > 0 and trials else None,
        "versions": versions(), "resolved_envelope": env.resolved()})


def page(run, s: dict, pngs: dict) -> str:
    env = run.envelope
    a, b = env.axes
    sections = []
    for p in env.procedures:
        g = grid(env, run.tasks, p)
        have = found(env, run.tasks, p)
        rows = [[f"{a.name} {a.values[i]:g}"] + [
            ("–" if not have[i, j] else f"< {env.size_range[0]:g}" if math.isnan(g[i, j])
             else f"{g[i, j]:.4g}") for j in range(len(b.values))] for i in range(len(a.values))]
        sections.append((f"{p}: the largest recoverable {env.size_name}", report.table(
            [f"{a.name} \\ {b.name}", *[f"{v:g}" for v in b.values]], rows)))
    rows = [[name, "holds" if c["holds"] else "does not hold",
             "; ".join(", ".join(f"{k}={v:g}" for k, v in pt.items())
                       for pt in c["points_where_not"]) or "–"]
            for name, c in s["checks"].items()]
    sections.append(("Checks", report.table(["check", "verdict", "points where not"], rows)))
    rows = [[p, d["points"], d["runs"], d["runs_per_point"], d["run_s_median"],
             ", ".join(f"{k}: {n}" for k, n in d["limits"].items()) or "–"]
            for p, d in s["procedures"].items()]
    sections.append(("Runs", report.table(["procedure", "points", "runs", "runs per point",
                                           "median run [s]", "limits that ended a run"], rows)
                     + f"<p>{s['runs']} runs in {s['wall_s']:.0f} s on {s['workers']} "
                       "worker(s).</p>"))
    sections.append(("Figures", report._figures(pngs)))
    status = "completed" if s["status"] == "completed" else s["status"]
    return report.page(f"Envelope {env.name}", status, sections,
                       {"command": "envelope", "scenario": env.name, "source": env.source,
                        "versions": s["versions"], "resolved_scenario": env.resolved()})


def terminal_lines(run) -> list[str]:
    """What ``subopt envelope`` prints at the end: the tasks, each procedure's boundary at the
    base size, the checks, and the tasks that failed."""
    env, s = run.envelope, summary(run)
    a, b = env.axes
    out = [f"envelope {env.name}: {s['tasks']['finished']} of {s['tasks']['total']} tasks, "
           f"{s['runs']} runs in {run.wall_s:.0f} s on {run.workers} worker(s)"
           + (f"; {run.skipped} were already there" if run.skipped else "")]
    if run.interrupted:
        out.append("interrupted: every finished task is kept; --resume runs the others")
    base = env.base_size
    for p in env.procedures:
        g, have = grid(env, run.tasks, p), found(env, run.tasks, p)
        ok = int(np.sum(have & (np.nan_to_num(g, nan=-np.inf) >= base)))
        d = s["procedures"][p]
        out.append(f"  {p}: recovers from {env.size_name} {base:g} at {ok} of {int(have.sum())} "
                   f"points; {d['runs_per_point'] or 0:.1f} runs a point"
                   + (", the limits that ended runs: "
                      + ", ".join(f"{k} {n}" for k, n in d["limits"].items())
                      if d["limits"] else ""))
    for name, c in s["checks"].items():
        if not c["holds"]:
            out.append(f"  check {name}: does not hold at "
                       + "; ".join(", ".join(f"{k}={v:g}" for k, v in pt.items())
                                   for pt in c["points_where_not"][:5]))
    for t in run.tasks:
        if t["status"] != "done":
            out.append(f"  task {t['procedure']} {a.name}={a.values[t['row']]:g}: {t['status']}: "
                       f"{t.get('message', '')}")
    return out
