"""What a run leaves behind: one call per kind of run writes its results folder, and the lines
the terminal shows of it.

``save(result, folder)`` writes a simulation (trajectory.csv, summary.json, figures), a solve
(also controls.csv and the paper's figures) or a comparison (comparison.md, a folder per optimum
and the overlaid figure). The folder is built beside the target and swapped in whole
(``files.results_dir``). summary.json is the serialisation of the result's dataclasses, with
the provenance of the run (software versions, the resolved scenario and its SHA-256).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import platform
import re
from pathlib import Path

import numpy as np

from . import drawing, interrupt, plots, report, units, writers
from .version import __version__
from .closedloop import ClosedLoopResult
from .compare import Comparison
from .files import (actuators_csv, check_target, controls_csv, csv_text, jsonable, results_dir, write_atomic,
                    write_json)
from .metrics import CASE_METRICS, flooding_totals, manoeuvre, recovery_verdict, tank_totals
from .ocp.diagnose import summary_lines
from .ocp.result import OptimalResult
from .ocp.threads import solver_threads
from .scenario.limits import limit_of, path_table
from .simulate import SimulationResult

#: Per-tank columns of trajectory.csv (a published format: keep these names and this order).
TANK_COLUMNS = ("blow", "vent", "bottle_pressure_pa", "bottle_air_kg", "tank_pressure_pa",
                "tank_air_kg", "water_expelled_kg", "vented_air_kg", "blowthrough_air_kg")

#: Per-compartment columns of a flooded run's trajectory.csv, after the tanks'.
FLOODING_COLUMNS = ("flood_water_m3", "inflow_m3_s", "air_pressure_pa", "breach_depth_m")

FORMATS = ("png", "pdf")


# -- the files' contents -------------------------------------------------------------------
def trajectory_columns(result: SimulationResult) -> list[tuple[str, np.ndarray]]:
    """The columns of trajectory.csv: t_s, the vessel's columns, then per tank its columns."""
    cols = [("t_s", result.t)]
    cols += [(name, result[name]) for name in result.model.vessel_columns]
    for t in result.scenario.tanks:
        cols += [(f"{t.name}.{c}", result[f"{t.name}.{c}"]) for c in TANK_COLUMNS]
    for c in result.scenario.floodings:
        cols += [(f"{c.name}.{k}", result[f"{c.name}.{k}"]) for k in FLOODING_COLUMNS]
    return cols


def trajectory_csv(result: SimulationResult) -> str:
    cols = trajectory_columns(result)
    return csv_text([c for c, _ in cols], np.column_stack([v for _, v in cols]))


def bundled_solver_versions() -> dict[str, str]:
    """IPOPT's, FATROP's and MUMPS's versions, read off the versioned library files CasADi's
    wheel ships (libipopt.so.3.14.19, ...): CasADi has no API for them."""
    import casadi
    folder = Path(casadi.__file__).parent
    out = {}
    for name, lib in (("ipopt", "libipopt"), ("fatrop", "libfatrop"),
                      ("coinmumps_library", "libcoinmumps")):
        versions = sorted((m.group(1) for f in folder.glob(f"{lib}.so.*")
                           if (m := re.fullmatch(rf"{lib}\.so\.(\d+\.\d+\.\d+)", f.name))),
                          key=lambda v: tuple(map(int, v.split("."))))
        out[name] = versions[-1] if versions else "unknown (not a versioned file in casadi's folder)"
    return out


def _version(package: str) -> str:
    """An installed package's version, without importing it (matplotlib takes 0.4 s)."""
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version(package)
    except PackageNotFoundError:
        return "not installed"


def software_versions() -> dict[str, str]:
    import casadi
    import yaml
    out = {"subopt": __version__, "casadi": casadi.__version__, "numpy": np.__version__,
           "matplotlib": _version("matplotlib"), "pyyaml": yaml.__version__,
           "python": platform.python_version(), "omp_num_threads": solver_threads()}
    out.update(bundled_solver_versions())
    return out


def scenario_hash(resolved: dict) -> str:
    text = json.dumps(jsonable(resolved), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _provenance(scenario) -> dict:
    resolved = scenario.to_dict()
    return {"versions": software_versions(), "scenario_sha256": scenario_hash(resolved),
            "resolved_scenario": resolved}


def _asdict(obj):
    return None if obj is None else dataclasses.asdict(obj)


def simulation_summary(result: SimulationResult) -> dict:
    """summary.json of a simulation."""
    sc = result.scenario
    return jsonable({
        "scenario": sc.name, "source": sc.source, "command": "simulate",
        "status": result.status, "message": result.message,
        "duration_s": float(result.t[-1]),
        "motion": _asdict(manoeuvre(result)) if sc.is_free else None,
        "tanks": {name: dataclasses.asdict(t) for name, t in tank_totals(result).items()},
        "flooding": flooding_summary(result),
        "recovery": _asdict(recovery_verdict(result)),
        "integrator": result.stats, **_provenance(sc)})


def flooding_summary(result: SimulationResult) -> dict | None:
    """Each flooded compartment's water and air at the end; None without a breach."""
    totals = flooding_totals(result)
    return {name: dataclasses.asdict(t) for name, t in totals.items()} or None


def recovery_line(result: SimulationResult, label: str = "") -> list[str]:
    """The recovery's verdict in one line (none without ``recovery:``)."""
    v = recovery_verdict(result)
    if v is None:
        return []
    rec, sc = result.scenario.recovery, result.scenario
    pitch = "" if rec.pitch_max is None else f" (limit {units.from_si(rec.pitch_max, 'deg'):g})"
    seen = (f"deepest {v.deepest_m:.1f} m (limit {rec.depth_max:g}), largest |pitch| "
            f"{v.max_abs_pitch_deg:.1f} deg{pitch}; acting from {v.detection_s:g} s")
    if v.recovered:
        return [f"  {label}RECOVERED: reached {sc.stop.depth:g} m at {result.t[-1]:.1f} s; {seen}"]
    what = {"depth": f"passed the collapse depth at {v.time_s:.1f} s, by {v.by:.1f} m",
            "pitch": f"passed the pitch limit at {v.time_s:.1f} s, by {v.by:.1f} deg",
            "stop_depth": f"did not reach {sc.stop.depth:g} m by {v.time_s:.1f} s "
                          f"({v.by:.1f} m short)"}[v.limit]
    return [f"  {label}NOT RECOVERED: {what}; {seen}"]


def flooding_lines(result: SimulationResult) -> list[str]:
    """One line per flooded compartment: what the breach let in."""
    return [f"  {name} flooded: {t.water_m3:.1f} m3 ({t.water_t:.1f} t, {100 * t.filled_fraction:.0f} "
            f"% of it), inflow up to {t.peak_inflow_m3_s:.3g} m3/s, its air at "
            f"{t.air_pressure_bar:.2f} bar" for name, t in flooding_totals(result).items()]


def solve_summary(r: OptimalResult, command: str = "solve") -> dict:
    """summary.json of a solve: status first, then what was solved and what came out."""
    st = r.settings
    return jsonable({
        "scenario": r.scenario.name, "source": r.scenario.source, "command": command,
        "status": r.status, "optimal": r.ok, "exit_code": r.exit_code,
        "diagnosis": _asdict(r.diagnosis),
        "inconsistency": r.inconsistency,
        "solver": {"name": st.solver, "status": r.solver_status, "iterations": r.iterations,
                   "derivatives": st.derivatives, "compiled_library": r.compile_info or None,
                   "passes": r.passes, "build_time_s": r.build_time, "solve_time_s": r.solve_time},
        "problem": {"transcription": st.transcription, "scheme": st.scheme, "degree": st.degree,
                    "intervals": st.intervals, "horizon_s": st.horizon, "controls": st.controls,
                    "free_controls": r.control_names, "after_horizon": st.after_horizon,
                    "free_actuators": free_actuators_summary(st),
                    **path_limits_summary(st)},
        "objective": r.objective,
        "soft_violations": soft_violations_summary(r),
        "objective_terms": _asdict(r.terms),
        "metrics": _asdict(r.metrics),
        "after_horizon_phase": r.phase2 or None,
        "resimulation": {"status": r.resim.status, "message": r.resim.message,
                         "gap": _asdict(r.gap), "integrator": r.resim.stats},
        "flooding": flooding_summary(r.resim),
        "recovery": None if r.scenario.recovery is None else {
            "optimal": _asdict(recovery_verdict(r.resim)),
            "standard": _asdict(recovery_verdict(r.standard))},
        "convergence_history": r.history,
        "robust": robust_summary(r.robust) if r.robust is not None else None,
        **_provenance(r.scenario)})


def path_limits_summary(st) -> dict:
    """The path constraints of the table (``scenario.limits``), each in its unit: the pitch
    limit and the back-off by their keys' names, and every row."""
    pitch = limit_of(st, "pitch")
    return {"pitch_max_deg": None if pitch is None else pitch.limit_shown,
            "back_off_deg": units.from_si(st.back_off, "deg"),
            "path_constraints": [
                {"name": pl.name, "state": pl.state, "unit": pl.unit,
                 "lower": _shown_or_none(pl, pl.lower), "upper": _shown_or_none(pl, pl.upper),
                 "soft": pl.soft} for pl in path_table(st)]}


def _shown_or_none(pl, v: float) -> float | None:
    return float(pl.shown(v)) if np.isfinite(v) else None


def soft_violations_summary(r: OptimalResult) -> dict | None:
    """Each soft path constraint's largest violation in the answer, in its unit and when
    (None: no soft constraints)."""
    if not r.soft_violations:
        return None
    units_of = {pl.name: pl.unit for pl in path_table(r.settings)}
    return {name: {"amount": v.amount, "unit": units_of.get(name.split(" ")[0], ""),
                   "time_s": v.time_s, "first_s": v.first_s}
            for name, v in r.soft_violations.items()}


def free_actuators_summary(st) -> dict | None:
    """summary.json's ``free_actuators``: each one's bounds and rate limit, in its unit."""
    if not st.actuators:
        return None
    out = {}
    for name, (lo, hi, rate) in st.actuators.items():
        col, unit = units.ACTUATOR_COLUMNS[name]
        out[col] = {"bounds": [units.from_si(lo, unit), units.from_si(hi, unit)],
                    f"rate_{unit}_s": units.from_si(rate, f"{unit}/s")}
    return out


def robust_summary(rb) -> dict:
    """summary.json's ``robust``: how the cases were combined, the nominal optimum, per case
    (in the scenario's order) its metrics under the robust plan and the nominal one, and how
    it was solved."""
    return {
        "combine": rb.combine,
        "nominal_optimum": {"status": rb.nominal.status, "objective": rb.nominal.objective,
                            "iterations": rb.nominal.iterations},
        "worst": {plan: {f: rb.worst(f, plan) for f in list(CASE_METRICS)[:4]}
                  for plan in ("robust", "nominal")},
        "cases": [{"case": c.name, "weight": c.weight, "objective": c.objective,
                   "faults": [dataclasses.asdict(f) for f in c.faults],
                   "robust_plan": _asdict(c.robust_metrics),
                   "nominal_plan": _asdict(c.nominal_metrics), "gap": _asdict(c.gap)}
                  for c in rb.cases],
        # solved case by case: its outer iterations and their primal and dual residuals
        "decomposition": rb.decomposition or {"method": "monolithic"}}


def robust_cases_csv(rb) -> str:
    """robust_cases.csv: one row per case and plan, the cases worst first (``rank``: by the
    RMS roll after 5 s under the robust plan)."""
    import csv
    import io
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["rank", "case", "plan", *CASE_METRICS])
    for rank, c in enumerate(rb.ranked(), start=1):
        for plan, m in (("robust", c.robust_metrics), ("nominal", c.nominal_metrics)):
            w.writerow([rank, c.name, plan, *["" if getattr(m, f) is None else
                                              f"{getattr(m, f):.10g}" for f in CASE_METRICS]])
    return buf.getvalue()


def case_folder(i: int, name: str) -> str:
    """The sub-folder of a robust plan's case: its number and its name, folder-safe."""
    import re
    return f"case{i + 1}_" + (re.sub(r"[^A-Za-z0-9.+-]+", "_", name).strip("_")[:60] or "case")


def closed_loop_summary(c: ClosedLoopResult) -> dict:
    """summary.json of a closed loop: the three runs' metrics on the same plant, the latency
    of the re-plans and their fallbacks."""
    sc = c.scenario
    return jsonable({
        "scenario": sc.name, "source": sc.source, "command": "mpc",
        "status": c.status, "message": c.message, "exit_code": c.exit_code,
        "scheme": c.scheme, "interval_s": c.interval_s, "horizon": sc.mpc.horizon,
        "knows_faults": sc.mpc.knows_faults, "delay": sc.mpc.delay, "late": c.late,
        "runs": {name: _asdict(m) for name, m in c.metrics.items()},
        "latency_s": c.latency(), "fallbacks": c.fallbacks, "replans": len(c.steps),
        "wall_s": c.wall_s,
        "plant": {"status": c.closed.status if c.closed else None,
                  "message": c.closed.message if c.closed else None,
                  "faults": [dataclasses.asdict(f) for f in sc.plant.faults],
                  "stuck_apertures": c.held},
        "open_loop_plan": {"status": c.plan.status, "objective": c.plan.objective,
                           "iterations": c.plan.iterations},
        **_provenance(sc)})


def steps_csv(c: ClosedLoopResult) -> str:
    """steps.csv: one row per re-plan."""
    import csv
    import io
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    soft = [pl for pl in path_table(c.scenario.optimisation)
            if any(pl.name in st.violations for st in c.steps)]
    w.writerow(["t_s", "status", "iterations", "wall_s", "fallback", "prepare_s", "reanchored",
                "objective", "late", *[f"{pl.name}_violation_{pl.unit}" for pl in soft]])
    for st in c.steps:
        w.writerow([f"{st.t_s:.10g}", st.status, st.iterations, f"{st.wall_s:.6g}",
                    str(st.fallback).lower(), f"{st.prepare_s:.6g}", str(st.reanchored).lower(),
                    "" if st.objective is None else f"{st.objective:.10g}", str(st.late).lower(),
                    *["" if pl.name not in st.violations else f"{st.violations[pl.name]:.6g}"
                      for pl in soft]])
    return buf.getvalue()


# -- the folders ---------------------------------------------------------------------------
def _drawn(make, folder: Path, fmt: str, with_plots: bool, summary: dict | None = None):
    """The run's figures (``make()``: its drawings) written into ``folder``, and their PNGs;
    None if a signal stopped them (or had before): the drawing processes are ended, the
    figures written so far removed, and ``summary`` (written again into the folder) says so.
    The data files, written first, stay: once the answer exists, a Ctrl-C keeps it."""
    if not with_plots:
        return {}
    if not interrupt.requested():
        try:
            return drawing.write(make(), folder, fmt)
        except interrupt.Interrupted:
            drawing.stop()
    for f in folder.iterdir():
        if f.is_file() and (f.suffix == f".{fmt}" or f.name.endswith(".tmp")):
            f.unlink()
    if summary is not None:
        summary["interrupted"] = {"signal": interrupt.requested(),
                                  "while": "the figures were drawn",
                                  "figures": "absent: the data files are complete"}
        write_json(folder / "summary.json", summary)
    return None


def _write_simulation(res: SimulationResult, folder: Path, fmt: str, with_plots: bool) -> None:
    write_atomic(folder / "trajectory.csv", trajectory_csv(res))
    summary = simulation_summary(res)
    write_json(folder / "summary.json", summary)
    pngs = _drawn(lambda: plots.simulation_figures(res), folder, fmt, with_plots, summary)
    write_atomic(folder / "report.html", report.simulation_page(res, summary, pngs))


def _write_solve(r: OptimalResult, folder: Path, fmt: str, with_plots: bool,
                 command: str = "solve") -> dict:
    write_atomic(folder / "trajectory.csv", trajectory_csv(r.resim))
    write_atomic(folder / "controls.csv", controls_csv(r.t_grid, r.Z, r.control_names))
    if r.actuator_plan is not None:
        write_atomic(folder / "actuators.csv", actuators_csv(*r.actuator_plan))
    if r.robust is not None:
        rb = r.robust
        write_atomic(folder / "nominal_controls.csv",
                     controls_csv(rb.nominal.t_grid, rb.nominal.Z, rb.nominal.control_names))
        write_atomic(folder / "robust_cases.csv", robust_cases_csv(rb))
        for i, c in enumerate(rb.cases):
            sub = folder / case_folder(i, c.name)
            sub.mkdir()
            write_atomic(sub / "robust_plan.csv", trajectory_csv(c.robust_plan))
            write_atomic(sub / "nominal_plan.csv", trajectory_csv(c.nominal_plan))
    summary = solve_summary(r, command)
    write_json(folder / "summary.json", summary)
    pngs = _drawn(lambda: plots.solve_figures(r), folder, fmt, with_plots, summary)
    write_atomic(folder / "report.html", report.solve_page(r, summary, pngs))
    return summary


#: The sub-folder of each optimum in a comparison's folder.
COMPARE_FOLDERS = {"blow-only": "blow", "blow+vent": "blow_vent", "whole rise": "whole_rise"}


def _write_comparison(c: Comparison, folder: Path, fmt: str, with_plots: bool) -> None:
    runs = " vs ".join(["standard"] + [n for n, _ in c.optima])
    write_atomic(folder / "comparison.md", f"# {c.scenario.name}: {runs}\n\n" + c.markdown())
    summaries = {}
    for name, r in c.optima:
        sub = folder / COMPARE_FOLDERS[name]
        sub.mkdir()
        summaries[name] = _write_solve(r, sub, fmt, with_plots, command="compare")
    pngs = _drawn(lambda: plots.comparison_figures(c), folder, fmt, with_plots)
    write_atomic(folder / "report.html", report.comparison_page(
        c, pngs, summaries, {name: COMPARE_FOLDERS[name] for name, _ in c.optima}))


def _write_closed_loop(c: ClosedLoopResult, folder: Path, fmt: str, with_plots: bool) -> None:
    summary = closed_loop_summary(c)
    if c.closed is not None:
        write_atomic(folder / "trajectory.csv", trajectory_csv(c.closed))
        write_atomic(folder / "open_loop_trajectory.csv", trajectory_csv(c.open_loop))
        write_atomic(folder / "controls.csv", controls_csv(c.t_grid, c.applied,
                                                           c.plan.control_names))
    write_atomic(folder / "steps.csv", steps_csv(c))
    write_json(folder / "summary.json", summary)
    pngs = _drawn(lambda: plots.closed_loop_figures(c), folder, fmt,
                    with_plots and c.closed is not None, summary)
    write_atomic(folder / "report.html", report.closed_loop_page(c, summary, pngs))


def save(result: SimulationResult | OptimalResult | Comparison | ClosedLoopResult,
         folder: str | Path, *,
         format: str = "png", plots: bool = True, replace: bool = False) -> Path:
    """Write the results folder of a simulation, a solve or a comparison, whole or not at all;
    returns the folder. A folder of files that are not subopt's results is refused
    (``files.check_target``), never replaced; so is one of another kind of run's results,
    unless ``replace``. ``format``: of the figures, png or pdf; ``plots=False`` writes the data
    files only."""
    if format not in FORMATS:
        raise ValueError(f"format: expected one of {', '.join(FORMATS)}, got {format!r}")
    writer = {SimulationResult: _write_simulation, OptimalResult: _write_solve,
              Comparison: _write_comparison, ClosedLoopResult: _write_closed_loop}.get(type(result))
    if writer is None:
        raise TypeError(f"cannot save a {type(result).__name__}: expected a simulation, a "
                        "solve or a comparison")
    folder, command = Path(folder), COMMANDS[type(result)]
    check_target(folder, command, replace)
    with results_dir(folder, command, replace) as tmp:
        writer(result, tmp, format, plots)
    return folder


#: The command whose results each kind of result is (summary.json's ``command``).
COMMANDS = {SimulationResult: "simulate", OptimalResult: "solve", Comparison: "compare",
            ClosedLoopResult: "mpc"}

# the results' own save() and plot() call these (``writers``: they cannot import this module)
for _kind, _figures in ((SimulationResult, plots.simulation_figures),
                        (OptimalResult, plots.solve_figures),
                        (Comparison, plots.comparison_figures),
                        (ClosedLoopResult, plots.closed_loop_figures)):
    writers.register(_kind, save, lambda result, _drawings=_figures:
                     plots.made(_drawings(result)))


# -- what the terminal shows ---------------------------------------------------------------
def simulation_lines(res: SimulationResult) -> list[str]:
    sc = res.scenario
    line = f"{sc.name}: {res.status} at t = {res.t[-1]:.2f} s"
    if sc.is_free:
        m = manoeuvre(res)
        line += (f"; depth {m.final_depth_m:.1f} m, max |roll| {m.max_abs_roll_deg:.2f} deg, "
                 f"max pitch {m.max_pitch_deg:.1f} deg, air used {m.air_used_kg:.0f} kg")
    else:
        for name, t in tank_totals(res).items():
            line += (f"; {name}: {t.water_expelled_kg / 1000:.2f} t water expelled, "
                     f"{t.air_used_kg:.1f} kg air used")
    return ([line] + flooding_lines(res) + recovery_line(res)
            + ([res.message] if res.message else []))


def _rounded(v: float | None) -> float | None:
    return v if v is None else round(v, 1)


def solve_lines(r: OptimalResult) -> list[str]:
    m, s = r.metrics.optimal, r.metrics.standard
    why = {"inconsistent": r.inconsistency,
           "interrupted": "stopped by a signal, at its last iterate"}.get(r.status, r.solver_status)
    word = "optimal" if r.ok else f"NOT OPTIMAL ({r.status}: {why})"
    obj = "not a number" if r.objective is None else f"{r.objective:.4g}"
    g = r.gap
    return [
        f"{r.scenario.name} [{r.settings.controls}]: {word} after {r.iterations} iterations, "
        f"{r.solve_time:.1f} s (build {r.build_time:.1f} s); objective {obj}",
        *summary_lines(r.diagnosis),
        f"  max |roll| on [0, {r.settings.horizon:g}] s: {m.max_abs_roll_window_deg:.2f} deg "
        f"(standard {s.max_abs_roll_window_deg:.2f}); RMS after 5 s: "
        f"{m.rms_roll_after_5s_window_deg:.3f} (standard {s.rms_roll_after_5s_window_deg:.3f})",
        f"  max pitch: {m.max_pitch_window_deg:.1f} deg on the horizon, {m.max_pitch_deg:.1f} "
        f"over the whole run (standard {s.max_pitch_deg:.1f}); time to stop depth: "
        f"{_rounded(m.time_to_stop_depth_s)} s (standard {_rounded(s.time_to_stop_depth_s)})",
        f"  re-simulation gap: {g.max_scaled:.3g} (scaled, {g.state} at t = {g.time_s:.1f} s; "
        f"{g.max_abs_depth_m:.3g} m of depth, {g.max_abs_roll_deg:.3g} deg of roll)",
        *soft_lines(r),
        *flooding_lines(r.resim),
        *recovery_line(r.resim, "optimal procedure: "),
        *recovery_line(r.standard, "standard procedure: "),
        *actuator_lines(r),
        *(robust_lines(r.robust) if r.robust is not None else []),
    ]


def soft_lines(r: OptimalResult) -> list[str]:
    """Each soft path constraint's largest violation in the plan (``constraints.soft``)."""
    out = soft_violations_summary(r) or {}
    return [f"  soft {name}: largest planned violation {v['amount']:.3g} {v['unit']}"
            + ("" if v["time_s"] is None else f" at t = {v['time_s']:.2f} s")
            for name, v in out.items()]


def actuator_lines(r: OptimalResult) -> list[str]:
    """The free actuators' plan from start to end, and the NLP's time to the stop depth."""
    out = []
    if r.actuator_plan is not None:
        t, D, names = r.actuator_plan
        moves = []
        for i, n in enumerate(names):
            col, unit = units.ACTUATOR_COLUMNS[n]
            a, b, lo, hi = (units.from_si(v, unit) for v in (D[0, i], D[-1, i], D[:, i].min(),
                                                             D[:, i].max()))
            moves.append(f"{n.replace('_', ' ')} {a:.1f} -> {b:.1f} {unit} "
                         f"(within [{lo:.1f}, {hi:.1f}])")
        out.append("  planned: " + "; ".join(moves) + " (actuators.csv)")
    if r.phase2:
        out.append(f"  to the stop depth in the NLP: {r.phase2['final_time_s']:.2f} s "
                   f"(re-simulated {r.resim.t[-1]:.2f} s)")
    return out


#: The cases a robust plan's terminal table shows, worst first (the rest: robust_cases.csv).
TERMINAL_CASES = 10


def robust_lines(rb) -> list[str]:
    """The terminal's table of a robust plan: its cases worst first (``TERMINAL_CASES`` of
    them), the robust plan beside the nominal optimum (max |roll| and RMS roll on the horizon,
    max pitch on it)."""
    out = [f"  robust plan ({rb.combine} of {len(rb.cases)} cases) against the nominal optimum, "
           "re-simulated on each case: max |roll| / RMS roll after 5 s / max pitch on the "
           "horizon [deg]"]
    ranked = rb.ranked()
    shown = ranked[:TERMINAL_CASES]
    width = max(len(c.name) for c in shown)
    for c in shown:
        r_, n_ = c.robust_metrics, c.nominal_metrics
        out.append(f"    {c.name:<{width}}  robust {r_.max_abs_roll_window_deg:5.2f} / "
                   f"{r_.rms_roll_after_5s_window_deg:5.3f} / {r_.max_pitch_window_deg:4.1f}"
                   f"   nominal {n_.max_abs_roll_window_deg:5.2f} / "
                   f"{n_.rms_roll_after_5s_window_deg:5.3f} / {n_.max_pitch_window_deg:4.1f}")
    if len(ranked) > len(shown):
        out.append(f"    ... {len(ranked) - len(shown)} more cases, worst first: "
                   "robust_cases.csv")
    f = "rms_roll_after_5s_window_deg"
    out.append(f"  worst case RMS roll: robust {rb.worst(f):.3f} deg, nominal plan "
               f"{rb.worst(f, 'nominal'):.3f} deg")
    d = rb.decomposition
    if d is not None and d["history"]:
        last = d["history"][-1]
        out.append(f"  solved case by case on {d['workers']} worker(s): {d['message']} "
                   f"(primal {last['primal']:.1e}, dual {last['dual']:.1e})")
    return out


def default_folder(scenario, command: str) -> Path:
    """results/<scenario name>/<command>: each command its own folder, so that one run never
    takes the place of another kind's."""
    return Path("results") / scenario.name / command


def closed_loop_lines(c: ClosedLoopResult) -> list[str]:
    """The terminal's summary of a closed loop: status, RMS roll and pitch of each run on the
    plant, latency."""
    word = "completed" if c.ok else f"{c.status.upper()}"
    out = [f"{c.scenario.name} [mpc, {c.scheme}, every {c.interval_s:g} s]: {word}: {c.message}"]
    if not c.metrics:
        return out
    T = c.scenario.optimisation.horizon
    for name, m in c.metrics.items():
        out.append(f"  {name.replace('_', ' '):>12}: RMS roll on [5, {T:g}] s "
                   f"{m.rms_roll_after_5s_window_deg:.3f} deg, max |roll| "
                   f"{m.max_abs_roll_window_deg:.2f} deg, max pitch {m.max_pitch_window_deg:.1f} "
                   f"deg on the horizon ({m.max_pitch_deg:.1f} whole run), time to stop depth "
                   f"{_rounded(m.time_to_stop_depth_s)} s")
    lat = c.latency()
    out.append(f"  latency: median {lat['median'] * 1e3:.0f} ms, p95 {lat['p95'] * 1e3:.0f} ms, "
               f"max {lat['max'] * 1e3:.0f} ms for an interval of {c.interval_s:g} s; "
               f"{c.fallbacks} fallbacks; {c.wall_s:.1f} s in all")
    if c.scenario.mpc.delay == "interval":
        out.append("  delay: each re-plan applied from the end of the interval it was computed "
                   f"in; {c.late} of {len(c.steps)} took longer than the interval (late)")
    else:
        out.append("  delay: none (each re-plan applied at once, as if it took no time)")
    return out
