"""report.html: one self-contained page per run, to look at rather than read.

The scenario, the status and what it means, the metrics on the horizon and over the whole
run, the figures (embedded as PNG: no network, no other file), the solver's passes, history and
timings, and the provenance. The page checks itself when it loads: it counts the figures that
rendered and the tables, and any script error, in ``data-`` attributes of its body, which the
browser test reads (``tests/test_report.py``).
"""
from __future__ import annotations

import base64
import dataclasses
import html
import json

from .compare import number
from .metrics import CASE_METRICS, Metrics
from .ocp.status import EXIT_CODES

#: What each status means, for the page's banner.
MEANINGS = {
    "converged": "the solver met its tolerance: an optimum of the problem as posed",
    "acceptable": "only the solver's looser 'acceptable' tolerances were met: not an optimum",
    "limit": "stopped at the iteration or time limit: the last iterate, not an optimum",
    "infeasible": "the constraints cannot be met: the least infeasible point, not a plan",
    "invalid_number": "a function gave NaN or Inf: the last finite iterate, not a plan",
    "error": "the solver failed: the last iterate, not a plan",
    "inconsistent": "the solver converged, but the re-simulation of its answer departs from "
                    "the NLP beyond the tolerance: not to be trusted as optimal",
    "interrupted": "stopped by Ctrl-C or SIGTERM: the last iterate, not a plan",
    "fallback": "the closed loop ran to its end, but some re-plans failed and the previous "
                "plan was applied in their place (steps.csv)",
    "completed": "the simulation ran to its duration",
    "stopped": "the simulation reached its stop event",
    "failed": "the integrator could not continue",
    "not all converged": "at least one of the optima did not converge",
}
GOOD = ("converged", "completed", "stopped")

_STYLE = """
body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
h1{margin-bottom:0}.sub{color:#666;margin-top:.2em}
.status{padding:.6em 1em;border-radius:6px;margin:1em 0;font-weight:600}
.good{background:#e6f4ea;border:1px solid #8bc79b}.bad{background:#fdecea;border:1px solid #e6958d}
table{border-collapse:collapse;margin:.5em 0 1.5em}td,th{border:1px solid #ccc;padding:.25em .6em;
text-align:right}th{background:#f3f3f3}td:first-child,th:first-child{text-align:left}
figure{margin:1em 0}img{max-width:100%;border:1px solid #ddd}figcaption{color:#555;font-size:.9em}
details{margin:1em 0}code{font-size:.9em}
"""

_CHECK = """
<script>
window.addEventListener("error", () => { document.body.dataset.errors =
  String(Number(document.body.dataset.errors || 0) + 1); });
window.addEventListener("load", () => {
  const imgs = [...document.images];
  document.body.dataset.figures = String(imgs.filter(i => i.complete && i.naturalWidth > 0).length);
  document.body.dataset.figuresExpected = String(imgs.length);
  document.body.dataset.tables = String(document.querySelectorAll("table").length);
});
</script>
"""


def _e(x) -> str:
    return html.escape(str(x))


def _num(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return _e(number(v))


def table(header: list[str], rows: list[list], raw: tuple[int, ...] = ()) -> str:
    """An HTML table; the columns ``raw`` hold HTML of ours (a link), the others text."""
    head = "".join(f"<th>{_e(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{c if i in raw else _num(c)}</td>"
                                    for i, c in enumerate(r)) + "</tr>" for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


#: Field-name suffixes and the units they stand for.
_UNITS = {"_deg": "deg", "_s": "s", "_m": "m", "_kg": "kg", "_mps": "m/s", "_deg2": "deg²",
          "_t": "t", "_per_s2": "1/s²", "_bar": "bar"}


def label(name: str) -> str:
    """A field name for people: ``max_pitch_window_deg`` -> ``max pitch window [deg]``."""
    for suffix, unit in sorted(_UNITS.items(), key=lambda kv: -len(kv[0])):
        if name.endswith(suffix):
            return f"{name[:-len(suffix)].replace('_', ' ')} [{unit}]"
    return name.replace("_", " ")


def _metrics_rows(runs: list[tuple[str, object]]) -> tuple[list[str], list[list]]:
    """Metrics side by side: one row per quantity, one column per run."""
    fields = [f.name for f in dataclasses.fields(runs[0][1])]
    rows = [[label(f), *[getattr(m, f) for _, m in runs]] for f in fields
            if any(getattr(m, f) is not None for _, m in runs)]
    return ["quantity", *[name for name, _ in runs]], rows


def _figures(pngs: dict[str, bytes] | None) -> str:
    if pngs is None:
        return ("<p>Figures absent: the command was interrupted while they were drawn; the "
                "data files are complete.</p>")
    if not pngs:
        return "<p>Figures were not drawn (<code>--no-plots</code>).</p>"
    out = []
    for name, data in pngs.items():
        src = "data:image/png;base64," + base64.b64encode(data).decode()
        out.append(f'<figure><img alt="{_e(name)}" src="{src}">'
                   f"<figcaption>{_e(name)}.png</figcaption></figure>")
    return "".join(out)


def page(title: str, status: str, sections: list[tuple[str, str]], summary: dict) -> str:
    """The page: a title, the status banner, the sections (heading, HTML), the provenance."""
    cls = "good" if status in GOOD else "bad"
    meaning = MEANINGS.get(status, "")
    code = EXIT_CODES.get(status)
    banner = (f'<div class="status {cls}">{_e(status.upper())}: {_e(meaning)}'
              + (f" (exit code {code})" if code is not None else "") + "</div>")
    stopped = summary.get("interrupted")
    if stopped:
        banner += (f'<div class="status bad">INTERRUPTED ({_e(stopped["signal"])}) while '
                   f'{_e(stopped["while"])}: figures {_e(stopped["figures"])} (exit code '
                   f'{EXIT_CODES["interrupted"]})</div>')
    body = "".join(f"<h2>{_e(h)}</h2>{content}" for h, content in sections)
    versions = summary.get("versions", {})
    prov = table(["software", "version"], [[k, v] for k, v in versions.items()])
    prov += (f"<p>Scenario SHA-256: <code>{_e(summary.get('scenario_sha256'))}</code>; "
             f"source <code>{_e(summary.get('source'))}</code>.</p>")
    resolved = json.dumps(summary.get("resolved_scenario"), indent=1)
    prov += f"<details><summary>The resolved scenario (SI)</summary><pre>{_e(resolved)}</pre></details>"
    return (f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{_e(title)}</title>"
            f"<style>{_STYLE}</style></head><body>{_CHECK}<h1>{_e(title)}</h1>"
            f"<p class='sub'>{_e(summary.get('command'))} of {_e(summary.get('scenario'))}</p>"
            f"{banner}{body}<h2>Provenance</h2>{prov}</body></html>\n")


def simulation_page(res, summary: dict, pngs: dict[str, bytes]) -> str:
    sc = res.scenario
    sections = [("Scenario", f"<p>{_e(sc.description or sc.name)}</p>"
                 + (f"<p>{_e(res.message)}</p>" if res.message else ""))]
    if summary.get("motion"):   # the summary's metrics, not computed again
        head, rows = _metrics_rows([("run", Metrics(**summary["motion"]))])
        sections.append(("The manoeuvre", table(head, rows)))
    tanks = summary["tanks"]
    cols = list(next(iter(tanks.values())))
    sections.append(("Tanks at the end", table(["tank", *[label(c) for c in cols]],
                                               [[n, *t.values()] for n, t in tanks.items()])))
    sections.append(("Figures", _figures(pngs)))
    return page(f"{sc.name}: simulation", res.status, sections, summary)


def _solve_sections(r, summary: dict) -> list[tuple[str, str]]:
    m = r.metrics
    head, rows = _metrics_rows([("standard", m.standard), ("optimum", m.optimal)])
    out = [("Metrics (re-simulated; the horizon's window and the whole run)", table(head, rows))]
    if r.robust is not None:
        rows = [[rank, c.name, plan, *[getattr(m, f) for f in CASE_METRICS]]
                for rank, c in enumerate(r.robust.ranked(), start=1)
                for plan, m in (("robust", c.robust_metrics), ("nominal", c.nominal_metrics))]
        out.append((f"Cases ({r.robust.combine}): the robust plan and the nominal optimum, "
                    "re-simulated on each, worst first",
                    table(["rank", "case", "plan", *CASE_METRICS.values()], rows)))
    if r.inconsistency:
        out.append(("Why it is inconsistent", f"<p>{_e(r.inconsistency)}</p>"))
    if r.diagnosis is not None:
        v = [[x.constraint, x.time_s, x.amount, x.unit] for x in r.diagnosis.violations]
        out.append(("Diagnosis", table(["violated", "t [s]", "by", "unit"], v) if v else
                    "<p>No constraint violated beyond the tolerance.</p>"))
    terms = dataclasses.asdict(r.terms) if r.terms else {}
    weights = terms.pop("weights", {})
    w_of = type(r.terms).WEIGHT_OF if r.terms else {}
    out.append(("Objective", f"<p>{_num(r.objective)}: the weighted sum of its terms</p>" + table(
        ["term", "value", "weight"],
        [[label(k), v, weights.get(w_of.get(k))] for k, v in terms.items()])))
    g = summary["resimulation"]["gap"]
    out.append(("Re-simulation gap, at the grid's nodes",
                table(["quantity", "value"], [[label(k), v] for k, v in g.items()])))
    passes = summary["solver"]["passes"]
    out.append(("Solver passes", table(
        ["pass", "stage", "status", "iterations", "wall [s]", "derivatives [s]"],
        [[p["pass"], p.get("stage") or "–", p["status"], p["iterations"], p["wall_s"],
          p["derivative_s"]] for p in passes])
        + f"<p>Build {_num(r.build_time)} s, solve {_num(r.solve_time)} s, "
          f"{r.iterations} iterations in all.</p>"))
    h = r.history
    if h:
        out.append(("Convergence of the final pass", "<details><summary>"
                    f"{len(h['obj'])} iterations</summary>" + table(
                        ["iteration", "objective", "primal infeasibility", "dual infeasibility",
                         "barrier"],
                        [list(row) for row in zip(h["iteration"], h["obj"], h["inf_pr"],
                                                  h["inf_du"], h.get("mu", [None] * len(h["obj"])))])
                    + "</details>"))
    return out


def solve_page(r, summary: dict, pngs: dict[str, bytes]) -> str:
    sections = _solve_sections(r, summary)
    sections.insert(1, ("Figures", _figures(pngs)))
    run = {"blow": "blow-only"}.get(r.settings.controls, r.settings.controls)
    return page(f"{r.scenario.name}: {run} optimum", r.status, sections, summary)


def comparison_page(c, pngs: dict[str, bytes], summaries: dict,
                    folders: dict[str, str] | None = None) -> str:
    """A comparison: each optimum's solve (status, objective, iterations, solve time, a link
    to its own page in ``folders``), the metrics of every run, the figures."""
    runs = [("standard", c.blow.metrics.standard)] + [(n, r.metrics.optimal) for n, r in c.optima]
    head, rows = _metrics_rows(runs)
    folders = folders or {}
    solves = [[name, r.status, r.objective, r.iterations, r.solve_time,
               f'<a href="{_e(folders[name])}/report.html">{_e(folders[name])}/</a>'
               if name in folders else "–"] for name, r in c.optima]
    sections = [("Solves", table(["optimum", "status", "objective", "iterations",
                                  "solve time [s]", "its page"], solves, raw=(5,))),
                ("Metrics (re-simulated)", table(head, rows)), ("Figures", _figures(pngs))]
    first = next(iter(summaries.values()))
    status = "converged" if c.ok else "not all converged"
    names = ", ".join(n for n, _ in c.optima)
    return page(f"{c.scenario.name}: standard, {names}", status, sections, first)


def closed_loop_page(c, summary: dict, pngs: dict[str, bytes]) -> str:
    """A closed loop: the three runs on the same plant, the latency, the figures."""
    runs = [(name.replace("_", " "), c.metrics[name]) for name in c.metrics]
    head, rows = _metrics_rows(runs)
    lat = summary["latency_s"]
    sections = [
        ("Scenario", f"<p>{_e(c.scenario.description or c.scenario.name)}</p><p>{_e(c.message)}</p>"),
        ("Metrics on the plant (the horizon's window and the whole run)", table(head, rows)),
        ("Re-plans", f"<p>Scheme <code>{_e(c.scheme)}</code>, every {_num(c.interval_s)} s: "
         f"{len(c.steps)} re-plans, {c.fallbacks} fallbacks.</p>" + table(
             ["latency", "median [s]", "p95 [s]", "max [s]"],
             [["re-plan", lat["median"], lat["p95"], lat["max"]]])),
        ("Figures", _figures(pngs))]
    return page(f"{c.scenario.name}: closed loop ({c.scheme})", c.status, sections, summary)


def sweep_page(name: str, status: str, s: dict, labels: dict, describe: dict, pngs: dict,
               provenance: dict) -> str:
    """A sweep: its cases by status, each job's percentiles over the cases it measured, what
    re-planning buys, the cases that did not end normally, the figures. ``s``: the sweep's
    summary (``sweep.summary.summarise``); ``labels``: metric -> its heading; ``describe``:
    case id -> what it is; ``provenance``: the page's provenance (command, versions,
    resolved sweep)."""
    rows = [[job, st, n] for job, by in s["counts"].items() for st, n in sorted(by.items())]
    sections = [("Cases", f"<p>{s['finished']} of {s['cases']} cases finished.</p>"
                 + table(["job", "status", "cases"], rows))]
    for job, js in s["jobs"].items():
        body = table(["metric", "p5", "p50", "p95", "max", "cases"], [
            [labels[k]] + ([p["p5"], p["p50"], p["p95"], p["max"], p["n"]] if p else
                           ["–"] * 4 + [0]) for k, p in js["percentiles"].items()])
        if js["pitch_limited"]:
            body += (f"<p>Over the pitch limit on the horizon: {js['over_pitch_limit']} of "
                     f"{js['pitch_limited']} cases.</p>")
        for key, ids in js["worst"].items():
            if ids:
                body += (f"<p>Worst by {_e(labels[key])}: "
                         + "; ".join(f"case {i} ({_e(describe.get(i, ''))})" for i in ids)
                         + ".</p>")
        sections.append((f"{job}: percentiles over the cases it measured", body))
    if s.get("replanning"):
        sections.append(("What re-planning buys (solve against evaluate, case by case)", table(
            ["metric", "median change", "cases improved"],
            [[labels[k], d["median_change"], f"{d['improved']} of {d['n']}"]
             for k, d in s["replanning"].items()])))
    sections.append(("Figures", _figures(pngs)))
    return page(f"Sweep {name}", status, sections, provenance)
