"""What a sweep's table says: counts by status, percentiles of the metrics, the worst cases,
and, when a sweep both evaluates the nominal plan and solves each case, what re-planning buys.
Numbers only; ``figures.py`` draws them and ``summary.md`` prints them."""
from __future__ import annotations

import numpy as np

from ..scenario.limits import MARGIN
from ..ocp.status import USABLE
from .spec import Case, Sweep, describe

#: The metrics summarised: row key -> what it is, with its unit.
SUMMARISED = {
    "max_abs_roll_window_deg": "max |roll| on the horizon [deg]",
    "max_abs_roll_deg": "max |roll|, whole run [deg]",
    "rms_roll_after_5s_window_deg": "RMS roll after 5 s, on the horizon [deg]",
    "max_pitch_window_deg": "max pitch on the horizon [deg]",
    "max_pitch_deg": "max pitch, whole run [deg]",
    "time_to_stop_depth_s": "time to the stop depth [s]",
}
PERCENTILES = (5, 50, 95)
#: A row's metrics count in the percentiles if its job ended with one of these (a simulation
#: that ran, a solve that converged): an unconverged solve's numbers are not an answer.
MEASURED = ("completed", "stopped", *USABLE)
#: How many of the worst cases are named.
WORST = 5


def measured(rows: list[dict], job: str) -> list[dict]:
    return [r for r in rows if r["job"] == job and r["status"] in MEASURED]


def by_status(rows) -> dict[str, int]:
    """status -> number of cases."""
    out: dict[str, int] = {}
    for r in rows:
        out[r["status"]] = out.get(r["status"], 0) + 1
    return out


def counts(rows: list[dict]) -> dict[str, dict[str, int]]:
    """job -> status -> number of cases."""
    out: dict[str, dict[str, int]] = {}
    for r in rows:
        by = out.setdefault(r["job"], {})
        by[r["status"]] = by.get(r["status"], 0) + 1
    return out


def percentiles(rows: list[dict], key: str) -> dict | None:
    vals = np.array([r[key] for r in rows if r.get(key) is not None], dtype=float)
    if not vals.size:
        return None
    out = {f"p{p}": float(np.percentile(vals, p)) for p in PERCENTILES}
    out.update(max=float(vals.max()), n=int(vals.size))
    return out


def worst(rows: list[dict], key: str, n: int = WORST) -> list[dict]:
    have = [r for r in rows if r.get(key) is not None]
    return sorted(have, key=lambda r: (-r[key], r["case"]))[:n]


def replanning(rows: list[dict], names: list[str]) -> dict | None:
    """When each case was both evaluated under the nominal plan and solved: per metric, the
    median of (solve - evaluate) over the cases both measured, and how many improved.
    ``names``: the varied values' columns."""
    ev = {_case_of(r, names): r for r in measured(rows, "evaluate")}
    so = {_case_of(r, names): r for r in measured(rows, "solve")}
    both = sorted(set(ev) & set(so))
    if not both:
        return None
    out = {}
    for key in ("rms_roll_after_5s_window_deg", "max_abs_roll_window_deg",
                "max_pitch_window_deg"):
        d = np.array([so[c][key] - ev[c][key] for c in both
                      if so[c].get(key) is not None and ev[c].get(key) is not None])
        if d.size:
            out[key] = {"median_change": float(np.median(d)), "improved": int(np.sum(d < 0)),
                        "n": int(d.size)}
    return out


def _case_of(r: dict, names: list[str]) -> tuple:
    """What makes a row the same case under another job: its values and its fault."""
    value = (lambda v: tuple(v) if isinstance(v, list) else v)   # noqa: E731 - as read back
    return tuple(value(r.get(n)) for n in names) + (r.get("fault"),)


def summarise(sweep: Sweep, rows: list[dict], total: int) -> dict:
    jobs = {}
    for job in sweep.jobs:
        ok = measured(rows, job)
        limited = [r for r in ok if r.get("pitch_limit_met") is not None]
        jobs[job] = {"percentiles": {k: percentiles(ok, k) for k in SUMMARISED},
                     "over_pitch_limit": sum(not r["pitch_limit_met"] for r in limited),
                     "pitch_limited": len(limited),
                     "worst": {k: [r["case"] for r in worst(ok, k)]
                               for k in ("rms_roll_after_5s_window_deg", "max_pitch_deg")}}
    return {"cases": total, "finished": len(rows), "counts": counts(rows), "jobs": jobs,
            "replanning": replanning(rows, [v.name for v in sweep.variables])}


def markdown(sweep: Sweep, rows: list[dict], cases: list[Case]) -> str:
    """summary.md."""
    s = summarise(sweep, rows, len(cases))
    by_case = {r["case"]: r for r in rows}
    text = {c.id: describe(c) for c in cases}
    lines = [f"# Sweep {sweep.name}", "",
             f"{s['finished']} of {s['cases']} cases finished; base scenario "
             f"`{sweep.scenario_path.name}`; jobs: {', '.join(sweep.jobs)}; varied: "
             + (", ".join(f"`{v.name}` ({v.kind} {list(v.values)})" for v in sweep.variables)
                or "nothing") + f"; faults: {len(sweep.faults)}.", "",
             "## Cases by status", "", "| job | status | cases |", "|---|---|---|"]
    for job, by in s["counts"].items():
        for status, n in sorted(by.items()):
            lines.append(f"| {job} | {status} | {n} |")
    for job, js in s["jobs"].items():
        lines += ["", f"## {job}: percentiles over the cases it measured", "",
                  "| metric | p5 | p50 | p95 | max | cases |", "|---|---|---|---|---|---|"]
        for key, label in SUMMARISED.items():
            p = js["percentiles"][key]
            label = label.replace("|", "\\|")   # a table's cell
            if p is None:
                lines.append(f"| {label} | - | - | - | - | 0 |")
            else:
                lines.append(f"| {label} | {p['p5']:.3g} | {p['p50']:.3g} | {p['p95']:.3g} "
                             f"| {p['max']:.3g} | {p['n']} |")
        if js["pitch_limited"]:
            lines += ["", f"Over the pitch limit on the horizon (by more than "
                      f"{MARGIN['deg']:g} deg): {js['over_pitch_limit']} of "
                      f"{js['pitch_limited']} cases."]
        for key, ids in js["worst"].items():
            if ids:
                lines += ["", f"Worst by {SUMMARISED[key]}: " + "; ".join(
                    f"case {i} ({text[i]}: {by_case[i][key]:.3g})"
                    for i in ids)]
    if s["replanning"]:
        lines += ["", "## What re-planning buys (solve against evaluate, case by case)", "",
                  "| metric | median change | cases improved |", "|---|---|---|"]
        for key, d in s["replanning"].items():
            lines.append(f"| {SUMMARISED[key].replace('|', chr(92) + '|')} | "
                         f"{d['median_change']:+.3g} | "
                         f"{d['improved']} of {d['n']} |")
    failed = [r for r in rows if r["status"] not in MEASURED]
    if failed:
        lines += ["", "## Cases that did not end normally", ""]
        lines += [f"- case {r['case']} ({r['job']}, {text[r['case']]}): {r['status']}"
                  + (f": {r['message']}" if r.get("message") else "") for r in failed[:20]]
        if len(failed) > 20:
            lines.append(f"- ... and {len(failed) - 20} more (cases.csv)")
    return "\n".join(lines) + "\n"
