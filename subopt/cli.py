"""The ``subopt`` command: argument parsing, the API, exit codes. Nothing else lives here.

Exit codes: 0 success; 1 a run that failed; 2 bad input (scenario file or command line);
130 interrupted. (Solver statuses add their own; see the README.)
"""
from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from . import __version__
from .errors import EXIT_FAILED, EXIT_INPUT, EXIT_INTERRUPTED, EXIT_OK, SuboptError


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
    return p


class Interrupted(Exception):
    pass


def _on_signal(signum, frame):
    raise Interrupted(signal.Signals(signum).name)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    signal.signal(signal.SIGTERM, _on_signal)
    try:
        return _run(args)
    except SuboptError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    except (KeyboardInterrupt, Interrupted):
        print("interrupted: nothing was written", file=sys.stderr)
        return EXIT_INTERRUPTED


def _run(args) -> int:
    from .scenario import load_scenario
    sc = load_scenario(args.scenario)
    if args.command == "check":
        hull = f", vessel {sc.vessel.name}" if sc.vessel is not None else ""
        print(f"{args.scenario}: ok: scenario '{sc.name}', {len(sc.tanks)} tank(s) "
              f"({', '.join(t.name for t in sc.tanks)}), "
              f"{'free' if sc.is_free else 'captive'} motion{hull}")
        return EXIT_OK
    if args.command == "simulate":
        return _simulate(sc, args)
    raise AssertionError(args.command)


def _simulate(sc, args) -> int:
    from . import plots, results
    from .simulate import simulate
    out = Path(args.output) if args.output else Path("results") / sc.name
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
    return EXIT_OK if res.status in ("completed", "stopped") else EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
