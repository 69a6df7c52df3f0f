"""The ``subopt`` command: argument parsing, the API, exit codes. Nothing else lives here.

Exit codes: 0 success; 1 a run that failed; 2 bad input (scenario file or command line);
130 interrupted. (Solver statuses add their own; see the README.)
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

from . import __version__, interrupt
from .errors import EXIT_FAILED, EXIT_INPUT, EXIT_INTERRUPTED, EXIT_OK, ScenarioError, SuboptError


class _ArgumentParser(argparse.ArgumentParser):
    def error(self, message: str):  # one line and exit code 2, as for a bad file
        self.exit(EXIT_INPUT, f"{self.prog}: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    p = _ArgumentParser(prog="subopt", description="Plan the blowing and venting of submarine "
                        "ballast tanks.")
    p.add_argument("--version", action="version", version=f"subopt {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_ArgumentParser)
    c = sub.add_parser("check", help="validate a scenario file and say what it holds")
    c.add_argument("scenario")
    s = sub.add_parser("simulate", help="simulate a scenario with its own valve schedules")
    s.add_argument("scenario")
    s.add_argument("-o", "--output", help="results folder (default results/<scenario name>)")
    s.add_argument("--format", choices=("png", "pdf"), default="png", help="figure format")
    s.add_argument("--no-plots", action="store_true", help="write the data files only")
    for name, helptext in (("solve", "compute optimal valve schedules (the paper's scenario 2)"),
                           ("compare", "standard vs blow-only vs blow+vent optima")):
        o = sub.add_parser(name, help=helptext)
        o.add_argument("scenario")
        o.add_argument("-o", "--output", help="results folder (default results/<scenario name>"
                       + ("" if name == "solve" else "_compare") + ")")
        o.add_argument("--transcription", choices=("collocation", "multiple_shooting"))
        o.add_argument("-N", "--intervals", type=int, help="control intervals on the horizon")
        o.add_argument("--solver", choices=("ipopt", "fatrop"))
        o.add_argument("--derivatives", choices=("sx", "mx", "compiled"),
                       help="how the NLP's functions are evaluated (docs/scenario.md)")
        o.add_argument("--max-iter", type=int, help="solver iteration limit")
        o.add_argument("--after-horizon", choices=("simulate", "constrain"))
        o.add_argument("--quiet", action="store_true", help="no solver progress on the terminal")
        o.add_argument("--format", choices=("png", "pdf"), default="png", help="figure format")
        o.add_argument("--no-plots", action="store_true", help="write the data files only")
        if name == "solve":
            o.add_argument("--controls", choices=("blow", "blow+vent"))
            o.add_argument("--warm-start", metavar="DIR", help="start from an earlier solve's results")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        with interrupt.handle_signals(raising=True):
            return _run(args)
    except SuboptError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:   # interrupt.Interrupted included
        print("interrupted: nothing was written (any earlier results are as they were)",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001 - one line, never a traceback (SUBOPT_DEBUG=1 shows it)
        import os
        if os.environ.get("SUBOPT_DEBUG"):
            raise
        msg = str(exc).strip().splitlines()[-1] if str(exc).strip() else ""
        print(f"error: unexpected failure ({type(exc).__name__}): {msg[:300]}", file=sys.stderr)
        return EXIT_FAILED


def _run(args) -> int:
    from .scenario import load_scenario
    sc = load_scenario(args.scenario)
    if args.command == "check":
        hull = f", vessel {sc.vessel.name}" if sc.vessel is not None else ""
        print(f"{args.scenario}: ok: scenario '{sc.name}', {len(sc.tanks)} tank(s) "
              f"({', '.join(t.name for t in sc.tanks)}), "
              f"{'free' if sc.is_free else 'captive'} motion{hull}; {_what_solves(sc)}")
        return EXIT_OK
    if args.command == "simulate":
        return _simulate(sc, args)
    if not sc.is_free:
        raise ScenarioError("optimisation needs free motion (motion.type: free) and a vessel",
                            args.scenario, key="motion")
    sc = _with_options(sc, args)
    _check_free_valves(sc, args)
    if args.command == "solve":
        return _solve(sc, args)
    return _compare(sc, args)


def _with_options(sc, args):
    """Command-line options override the scenario's optimisation section."""
    changes = {k: v for k, v in (("transcription", args.transcription), ("intervals", args.intervals),
                                 ("solver", args.solver), ("max_iterations", args.max_iter),
                                 ("derivatives", args.derivatives),
                                 ("after_horizon", args.after_horizon),
                                 ("controls", getattr(args, "controls", None))) if v is not None}
    if args.intervals is not None and args.intervals < 2:
        raise ScenarioError(f"-N must be at least 2, got {args.intervals}")
    if args.max_iter is not None and args.max_iter < 0:
        raise ScenarioError(f"--max-iter must be at least 0, got {args.max_iter}")
    opt = dataclasses.replace(sc.optimisation, **changes)
    return dataclasses.replace(sc, optimisation=opt)


def _what_solves(sc) -> str:
    """What ``check`` says of the optimisation: its free valves, or why it cannot be solved."""
    from .ocp.problem import free_controls
    if not sc.is_free:
        return "simulation only (captive motion)"
    if not sc.optimisation.valves:
        return "simulation only (no optimisation section)"
    names = [c.name for c in free_controls(sc, sc.optimisation)]
    return f"optimisation of {len(names)} free valve(s) ({', '.join(names)})"


def _check_free_valves(sc, args) -> None:
    """Before any work: an optimisation needs a free valve, ``compare``'s blow-only run a free
    blow valve (``require_free_controls``, which the problem's build applies too). The scenario
    file's own optimisation section is checked when it is read, with its line."""
    from .ocp.problem import require_free_controls
    if args.command == "compare":
        require_free_controls(sc, dataclasses.replace(sc.optimisation, controls="blow"),
                              "compare's blow-only run")
    else:
        require_free_controls(sc, sc.optimisation, "--controls blow")


def _solve(sc, args) -> int:
    from . import results
    from .ocp.solve import solve
    out = Path(args.output) if args.output else Path("results") / sc.name
    results.check_target(out)
    warm = None
    if args.warm_start:
        warm = _read_warm_start(sc, Path(args.warm_start))
    r = solve(sc, quiet=args.quiet, warm_start=warm)
    with results.results_dir(out) as tmp:
        results.write_solve(r, tmp, args.format, plots=not args.no_plots)
    _report(r)
    print(f"results in {out}/" + (" (interrupted: the last iterate)" if r.status == "interrupted" else ""))
    return r.exit_code


def _report(r) -> None:
    m, s = r.metrics["optimal"], r.metrics["standard"]
    from .ocp.diagnose import summary_lines
    word = "optimal" if r.status == "converged" else f"NOT OPTIMAL ({r.status}: {r.solver_status})"
    obj = "not a number" if r.objective is None else f"{r.objective:.4g}"
    print(f"{r.scenario.name} [{r.settings.controls}]: {word} after {r.iterations} iterations, "
          f"{r.solve_time:.1f} s (build {r.build_time:.1f} s); objective {obj}")
    for line in summary_lines(r.diagnosis):
        print(line)
    print(f"  max |roll| on [0, {r.settings.horizon:g}] s: {m['max_abs_roll_window_deg']:.2f} deg "
          f"(standard {s['max_abs_roll_window_deg']:.2f}); RMS after 5 s: "
          f"{m['rms_roll_after_5s_window_deg']:.3f} (standard {s['rms_roll_after_5s_window_deg']:.3f})")
    t_opt, t_std = m["time_to_stop_depth_s"], s["time_to_stop_depth_s"]
    print(f"  max pitch: {m['max_pitch_window_deg']:.1f} deg on the horizon, {m['max_pitch_deg']:.1f} "
          f"over the whole run (standard {s['max_pitch_deg']:.1f}); time to stop depth: "
          f"{t_opt if t_opt is None else round(t_opt, 1)} s (standard {t_std if t_std is None else round(t_std, 1)})")
    print(f"  re-simulation gap: {r.gap['max_scaled']:.3g} (scaled, {r.gap['state']} at "
          f"t = {r.gap['time_s']:.1f} s)")


def _read_warm_start(sc, folder: Path) -> dict:
    from . import results
    from .errors import ScenarioError as SE
    from .simulate import simulate
    ctl = folder / "controls.csv"
    if not ctl.is_file():
        inside = sorted(str(c.parent) for c in folder.glob("*/controls.csv"))
        hint = (f"; it is a compare folder: {' or '.join(inside)}"
                if inside and (folder / "comparison.md").is_file() else "")
        raise SE(f"expected the results folder of an earlier solve (no controls.csv{hint})",
                 str(folder))
    try:
        data = results.read_controls_csv(ctl)
    except (ValueError, IndexError, OSError) as exc:
        raise SE(f"cannot read controls.csv: {exc}", str(folder)) from None
    from .ocp.problem import build_problem
    from .ocp.solve import ControlSchedule
    prob = build_problem(sc)
    Z = np.zeros((len(data["Z"]), prob.nz))
    for i, c in enumerate(prob.free):
        Z[:, i] = data["Z"][:, data["names"].index(c.name)] if c.name in data["names"] \
            else [prob.scheduled_z(t)[i] for t in data["t"][:-1]]
    resim = simulate(sc, controls=ControlSchedule(prob, data["t"], Z))
    return {"t": data["t"], "Z": Z, "names": [c.name for c in prob.free], "resim": resim}


def _compare(sc, args) -> int:
    from . import plots, results
    from .compare import compare, markdown_table, table_rows
    out = Path(args.output) if args.output else Path("results") / f"{sc.name}_compare"
    results.check_target(out)
    standard, blow, both = compare(sc, quiet=args.quiet)
    table = markdown_table(table_rows(standard, blow, both))
    with results.results_dir(out) as tmp:
        results.write_atomic(tmp / "comparison.md", f"# {sc.name}: standard vs blow-only vs blow+vent\n\n" + table)
        for name, r in (("blow", blow), ("blow+vent", both)):
            if r is None:
                continue
            sub = tmp / name.replace("+", "_")
            sub.mkdir()
            results.write_solve(r, sub, args.format, plots=not args.no_plots, command="compare")
        if not args.no_plots:
            status = "converged" if blow.ok and both is not None and both.ok else "not all converged"
            runs = [("standard", standard, "--"), (_label("blow-only", blow), blow.resim, "-.")]
            if both is not None:
                runs.append((_label("blow+vent", both), both.resim, "-"))
            plots.save(plots.motion_figure(runs, f"{sc.name}: comparison", status),
                       tmp / "figure1_comparison", args.format)
    print(table)
    print(f"results in {out}/")
    return max(r.exit_code for r in (blow, both) if r is not None)


def _label(name: str, r) -> str:
    return name if r.ok else f"{name} [{r.status}]"


def _simulate(sc, args) -> int:
    from . import plots, results
    from .simulate import simulate
    out = Path(args.output) if args.output else Path("results") / sc.name
    results.check_target(out)
    res = simulate(sc)
    with results.results_dir(out) as tmp:
        results.write_atomic(tmp / "trajectory.csv", results.trajectory_csv(res))
        results.write_json(tmp / "summary.json", results.summary(res))
        if not args.no_plots:
            plots.write_tank_figures(res, tmp, args.format)
            if sc.is_free:
                plots.save(plots.motion_figure([(sc.name, res, "-")], sc.name, res.status),
                           tmp / "motion", args.format)
    line = f"{sc.name}: {res.status} at t = {res.t[-1]:.2f} s"
    if sc.is_free:
        m = results.motion_summary(res)
        line += (f"; depth {m['final_depth_m']:.1f} m, max |roll| {m['max_abs_roll_deg']:.2f} deg, "
                 f"max pitch {m['max_pitch_deg']:.1f} deg, air used {m['air_used_kg']:.0f} kg")
    else:
        for name, s in results.tank_summary(res).items():
            line += f"; {name}: {s['water_expelled_kg'] / 1000:.2f} t water expelled, " \
                    f"{s['air_used_kg']:.1f} kg air used"
    print(line)
    if res.message:
        print(res.message)
    print(f"results in {out}/")
    if res.status == "interrupted":
        return EXIT_INTERRUPTED
    return EXIT_OK if res.status in ("completed", "stopped") else EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
