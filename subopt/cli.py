"""The ``subopt`` command: each sub-command parses, calls one library function and prints.

Exit codes: 0 success; 1 a run that failed; 2 bad input (scenario file or command line);
130 interrupted; the solver statuses add their own (``ocp/status.py``, the README).
"""
from __future__ import annotations

import argparse
import contextlib
import sys
import warnings
from pathlib import Path

from . import interrupt, units
from .version import __version__
from .errors import (EXIT_FAILED, EXIT_INPUT, EXIT_INTERRUPTED, EXIT_NOT_RECOVERED, EXIT_OK,
                     ScenarioError,
                     ScenarioWarning, SuboptError)
from .scenario.declare import cli_option
from .scenario.settings import OPTIONS_ON_THE_COMMAND_LINE, MpcSettings, Optimisation, keys_of


class _ArgumentParser(argparse.ArgumentParser):
    def error(self, message: str):  # one line and exit code 2, as for a bad file
        self.exit(EXIT_INPUT, f"{self.prog}: error: {message}\n")


def _output_options(p: argparse.ArgumentParser, default: str) -> None:
    from .output import FORMATS
    p.add_argument("-o", "--output", metavar="DIR", help=f"results folder [default: {default}]")
    p.add_argument("--replace", action="store_true",
                   help="replace a folder that holds another command's results")
    p.add_argument("--format", choices=FORMATS, default=FORMATS[0], help="figure format")
    p.add_argument("--no-plots", action="store_true", help="write the data files only")
    loud = p.add_mutually_exclusive_group()
    loud.add_argument("--quiet", action="store_true",
                      help="no progress: only errors, warnings and the final summary")
    loud.add_argument("--verbose", action="store_true",
                      help="every step of the run, and the solver's own log")


class _Help(argparse.HelpFormatter):
    """Shows an option's default where it has one worth saying (not a flag's False)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if action.default not in (None, False, argparse.SUPPRESS) and "default" not in text:
            text += " [default: %(default)s]"
        return text


#: Each command's one-line help and its example, shown by --help.
COMMANDS = {
    "check": ("validate a scenario file and say what it holds, and whether it can be optimised",
              "subopt check scenarios/emergency_rise.yaml"),
    "simulate": ("simulate a scenario with its own valve and actuator schedules",
                 "subopt simulate scenarios/blow_test.yaml -o results/blow_test"),
    "solve": ("compute optimal valve schedules (the paper's scenario 2)",
              "subopt solve scenarios/emergency_rise.yaml -N 100 --controls blow"),
    "compare": ("the standard manoeuvre, the blow-only and the blow+vent optima side by side",
                "subopt compare scenarios/emergency_rise.yaml"),
    "mpc": ("the closed loop: re-plan every interval from the measured state of a plant that "
            "differs from the model (faults, coefficients, disturbances, noise)",
            "subopt mpc scenarios/mpc/bottle_failure.yaml --scheme rti"),
    "sweep": ("one job (simulate, solve, evaluate a plan, compare, mpc) on every case of a "
              "family of scenarios, on a local Dask cluster or a scheduler's workers",
              "subopt sweep scenarios/sweeps/uncertainty.yaml --workers 2"),
    "envelope": ("the safe operating envelope of a casualty: at every point of two axes the "
                 "largest casualty each recovery procedure still recovers from, on a local "
                 "Dask cluster or a scheduler's workers",
                 "subopt envelope scenarios/envelopes/flooding.yaml --workers 2"),
    "export-valves": ("a solve's plan as a scenario's valves: block (time tables), to "
                      "re-simulate or edit it", "subopt export-valves results/emergency_rise/"
                      "solve -o plan.yaml"),
}
SCENARIO_HELP = "the scenario file (YAML; its keys: docs/scenario.md)"


def _parser() -> argparse.ArgumentParser:
    p = _ArgumentParser(prog="subopt", description="Plan the blowing and venting of submarine "
                        "ballast tanks.", epilog="example: " + COMMANDS["solve"][1])
    p.add_argument("--version", action="version", version=f"subopt {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_ArgumentParser,
                           metavar="{" + ",".join(COMMANDS) + "}")

    def command(name):
        helptext, example = COMMANDS[name]
        return sub.add_parser(name, help=helptext, description=helptext,
                              epilog=f"example: {example}",
                              formatter_class=_Help)
    c = command("check")
    c.add_argument("scenario", help=SCENARIO_HELP)
    s = command("simulate")
    s.add_argument("scenario", help=SCENARIO_HELP)
    _output_options(s, "results/<scenario name>/simulate")
    e = command("export-valves")
    e.add_argument("folder", help="the results folder of a solve (or compare's blow/ or "
                   "blow_vent/)")
    e.add_argument("-o", "--output", metavar="FILE",
                   help="write the block to FILE (default: print it)")
    m = command("mpc")
    m.add_argument("scenario", help=SCENARIO_HELP)
    _output_options(m, "results/<scenario name>/mpc")
    m.add_argument("--scheme", **cli_option(MpcSettings, "scheme"))
    w = command("sweep")
    w.add_argument("sweep", help="the sweep file (YAML: a base scenario, a job and what "
                   "varies; docs/sweeps.md), or a shipped one: sweeps/uncertainty")
    _engine_options(w, "sweep", "cases")
    w.add_argument("--keep-trajectories", action="store_true",
                   help="write each case's roll, pitch and depth (trajectories/) and their fan")
    v = command("envelope")
    v.add_argument("envelope", help="the envelope file (YAML: a scenario with a casualty and "
                   "its recovery, the size left free, two axes; docs/envelopes.md), or a "
                   "shipped one: envelopes/flooding")
    _engine_options(v, "envelope", "tasks")
    for name in ("solve", "compare"):
        o = command(name)
        o.add_argument("scenario", help=SCENARIO_HELP)
        _output_options(o, f"results/<scenario name>/{name}")
        # each option's choices, range and help come from its declaration (settings.py)
        for field_name, flags in OPTIONS_ON_THE_COMMAND_LINE.items():
            if field_name == "controls" and name != "solve":
                continue
            o.add_argument(*flags, dest=field_name, **cli_option(Optimisation, field_name))
        if name == "solve":
            o.add_argument("--warm-start", metavar="DIR", help="start from an earlier solve's results")
            o.add_argument("--workers", type=_positive_int, metavar="N",
                           help="a robust plan solved case by case: local Dask worker processes "
                           "for its cases [default: one per core]")
            o.add_argument("--scheduler", metavar="ADDRESS",
                           help="a robust plan solved case by case: a running Dask scheduler "
                           "(tcp://HOST:PORT) whose workers run its cases")
    return p


def _engine_options(w, name: str, what: str) -> None:
    """The options of the commands that run on Dask (sweep, envelope)."""
    w.add_argument("-o", "--output", metavar="DIR",
                   help=f"results folder [default: results/<{name} name>/{name}]")
    w.add_argument("--workers", type=_positive_int, metavar="N",
                   help="local worker processes [default: one per core]")
    w.add_argument("--scheduler", metavar="ADDRESS",
                   help=f"a running Dask scheduler (tcp://HOST:PORT): its workers run the {what} "
                   "instead of a local cluster")
    w.add_argument("--resume", action="store_true",
                   help=f"run only the {what} not yet in the results folder")
    w.add_argument("--replace", action="store_true",
                   help="start again in a folder that holds earlier results")
    w.add_argument("--quiet", action="store_true", help="no progress: only the final lines")
    w.add_argument("--check", action="store_true",
                   help=f"validate the {name} file and count its {what}; run nothing, write "
                   "nothing")


def _positive_int(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return n


def _warn(message, category, *args, **kwargs) -> None:
    """A scenario's warnings as one line each on stderr; others as Python prints them."""
    if issubclass(category, ScenarioWarning):
        print(f"warning: {message}", file=sys.stderr)
    else:
        _show(message, category, *args, **kwargs)


_show = warnings.showwarning


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    if not (sys.argv[1:] if argv is None else argv):   # bare 'subopt': the usage and commands
        parser.print_help()
        return EXIT_INPUT
    args = parser.parse_args(argv)
    try:
        with interrupt.handle_signals(raising=True), warnings.catch_warnings():
            warnings.showwarning = _warn
            warnings.simplefilter("always", ScenarioWarning)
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
    from .scenario import load_scenario, with_options
    if args.command == "export-valves":
        return _export(args)
    if args.command == "sweep":
        return _sweep(args)
    if args.command == "envelope":
        return _envelope(args)
    if args.command == "check" and _file_kind(args.scenario) == "sweep":
        from .sweep.spec import describe_sweep, load_sweep
        print(f"{args.scenario}: ok: a sweep: {describe_sweep(load_sweep(args.scenario))}")
        return EXIT_OK
    if args.command == "check" and _file_kind(args.scenario) == "envelope":
        from .envelope.spec import describe_envelope, load_envelope
        print(f"{args.scenario}: ok: {describe_envelope(load_envelope(args.scenario))}")
        return EXIT_OK
    try:
        sc = load_scenario(args.scenario)
    except ScenarioError:
        _refuse_a_sweep_file(args.scenario, args.command)
        raise
    if args.command == "check":
        return _check(sc, args)
    if args.command == "simulate":
        return _simulate(sc, args)
    if not sc.is_free:
        raise ScenarioError("optimisation needs free motion (motion.type: free) and a vessel",
                            args.scenario, key="motion")
    if args.command == "mpc":
        return _mpc(sc, args)
    given = {k: getattr(args, k, None) for k in OPTIONS_ON_THE_COMMAND_LINE}
    for name, value in given.items():   # the ranges of the declarations, as for the file
        why = None if value is None or isinstance(value, str) else \
            keys_of(Optimisation)[name].check(value)
        if why:
            raise ScenarioError(f"{OPTIONS_ON_THE_COMMAND_LINE[name][0]} must be {why}")
    sc = with_options(sc, given)   # checked as the file is
    return _solve(sc, args) if args.command == "solve" else _compare(sc, args)


def _file_kind(path: str) -> str | None:
    """``sweep`` or ``envelope`` where ``path`` (a file, or a shipped one's name:
    ``sweeps/depth_speed``, ``envelopes/flooding``) is one: a mapping with a ``scenario`` and a
    ``job`` (a sweep) or ``axes`` (an envelope). ``check`` takes every kind of file subopt
    reads."""
    from .envelope.spec import find_envelope
    from .scenario.yamlio import load_document
    from .sweep.spec import find_sweep
    for kind, found, key in (("sweep", find_sweep(path), "job"),
                             ("envelope", find_envelope(path), "axes")):
        if not Path(found).is_file():
            continue
        try:
            data = load_document(found).data
        except ScenarioError:
            continue
        if isinstance(data, dict) and key in data and "scenario" in data:
            return kind
    return None


def _refuse_a_sweep_file(path: str, command: str) -> None:
    """A sweep or envelope file given where a scenario is expected: say so, not its first
    missing key."""
    kind = _file_kind(path)
    if kind is not None:
        raise ScenarioError(f"{'an' if kind == 'envelope' else 'a'} {kind} file, not a "
                            f"scenario: expected subopt {kind} {path}", path)


def _export(args) -> int:
    from .export import valves_yaml
    from .files import write_atomic
    text = valves_yaml(args.folder)
    if args.output:
        write_atomic(Path(args.output), text)
        print(f"valves in {args.output}")
    else:
        print(text, end="")
    return EXIT_OK


def _check(sc, args) -> int:
    """Everything a run would refuse, before it: the file, and for an optimisation the
    scenario's own run against the horizon and the stop depth (about a second)."""
    from .ocp.problem import check_against_standard, what_solves
    from .simulate import simulate
    if sc.is_free and sc.optimisation.valves:
        for w in check_against_standard(sc, simulate(sc)):
            warnings.warn(w, ScenarioWarning)
    hull = f", vessel {sc.vessel.name}" if sc.vessel is not None else ""
    loop = ""
    if sc.is_free and sc.optimisation.valves:
        from .closedloop.plant import describe
        loop = f"; {describe(sc)}"
    from .scenario.casualties import describe as casualty
    cas = "".join(f"; casualty: {casualty(c)}" for c in sc.casualties)
    rec = sc.recovery
    if rec is not None:
        pitch = "" if rec.pitch_max is None else \
            f" and {units.from_si(rec.pitch_max, 'deg'):g} deg"
        cas += (f"; recovery: {rec.procedure} from {sc.optimisation.free_from:g} s, to "
                f"{sc.stop.depth:g} m within {rec.depth_max:g} m{pitch}")
    print(f"{args.scenario}: ok: scenario '{sc.name}', {len(sc.tanks)} tank(s) "
          f"({', '.join(t.name for t in sc.tanks)}), "
          f"{'free' if sc.is_free else 'captive'} motion{hull}; {what_solves(sc)}{loop}{cas}")
    return EXIT_OK


def _target(sc, args) -> Path:
    """The results folder, refused before any work if it cannot be one (``check_target``);
    then, if the run will draw figures, the processes that will draw them are started, to
    ready matplotlib while it works (``drawing``)."""
    from .files import check_target
    from .output import default_folder
    out = Path(args.output) if args.output else default_folder(sc, args.command)
    check_target(out, args.command, args.replace)
    if not args.no_plots:
        from .drawing import start
        start()
    return out


def _saved(result, out: Path, args, code: int, note: str = "") -> int:
    """Write the results folder of a run whose summary is printed already; a signal while its
    figures are drawn leaves the data files (``output.save``) and ends the command as
    interrupted."""
    from .files import earlier_results
    from .output import save
    before = earlier_results(out)
    save(result, out, format=args.format, plots=not args.no_plots, replace=args.replace)
    if before is not None:
        print(f"replaced {before} in {out}/")
    if interrupt.requested():
        print(f"results in {out}/ (interrupted while the figures were drawn: the data files "
              "are complete, the figures absent)")
        return EXIT_INTERRUPTED
    print(f"results in {out}/{note}")
    return code


def _simulate(sc, args) -> int:
    from .output import simulation_lines
    from .progress import Reporter
    from .simulate import simulate
    out = _target(sc, args)
    if sc.recovery is not None and sc.recovery.procedure == "optimal":
        return _simulate_optimal(sc, args, out)
    res = simulate(sc, report=Reporter.of(args.quiet, args.verbose))
    if sc.stop.depth is not None and res.status == "completed" and sc.recovery is None:
        warnings.warn(str(sc.error("stop.depth_m", f"the run does not reach {sc.stop.depth:g} m in "
                                   f"{res.t[-1]:g} s (simulation.duration_s)")), ScenarioWarning)
    print("\n".join(simulation_lines(res)))
    return _saved(res, out, args, recovered_code(res, res.exit_code))


def _simulate_optimal(sc, args, out) -> int:
    """``recovery.procedure: optimal``: the plan from the detection on, solved, then flown
    (its re-simulation is the run); a plan that is not optimal says so and exits as a solve."""
    from .ocp.solve import solve
    from .output import simulation_lines
    r = solve(sc, quiet=args.quiet, verbose=args.verbose)
    word = "optimal" if r.ok else f"NOT OPTIMAL ({r.status})"
    print(f"{sc.name}: the optimal procedure's plan: {word} after {r.iterations} iterations, "
          f"{r.solve_time:.1f} s")
    print("\n".join(simulation_lines(r.resim)))
    code = r.exit_code if r.exit_code != EXIT_OK else r.resim.exit_code
    return _saved(r.resim, out, args, recovered_code(r.resim, code))


def recovered_code(res, code: int) -> int:
    """``code``, or EXIT_NOT_RECOVERED for a run that went well and did not recover the boat."""
    from .metrics import recovery_verdict
    v = recovery_verdict(res) if code == EXIT_OK else None
    return EXIT_NOT_RECOVERED if v is not None and not v.recovered else code


def _solve(sc, args) -> int:
    from .ocp.problem import require_free_controls
    from .ocp.solve import solve
    from .ocp.warmstart import WarmStart
    from .output import solve_lines
    # before any work: an optimisation needs a free valve (the file's own section was checked,
    # with its line, when it was read; this is for --controls blow)
    require_free_controls(sc, sc.optimisation, "--controls blow")
    out = _target(sc, args)
    warm = WarmStart.from_folder(args.warm_start, sc) if args.warm_start else None
    with _robust_engine(sc, args) as engine:
        r = solve(sc, quiet=args.quiet, verbose=args.verbose, warm_start=warm, engine=engine)
    print("\n".join(solve_lines(r)))
    return _saved(r, out, args, recovered_code(r.resim, r.exit_code),
                  " (interrupted: the last iterate)" if r.status == "interrupted" else "")


def _one_engine(args) -> None:
    """--workers (a local cluster) and --scheduler (a running one) exclude each other."""
    if args.workers and args.scheduler:
        raise ScenarioError("--workers is for the local cluster: expected either --workers or "
                            "--scheduler")


@contextlib.contextmanager
def _robust_engine(sc, args):
    """Where a robust plan solved case by case runs its cases: a local Dask cluster (or
    ``--scheduler``'s workers); this process where Dask is not installed and no scheduler
    was asked for; None (nothing started) for any other solve."""
    from .ocp.decomposed import decomposes
    _one_engine(args)
    opt = sc.optimisation
    if opt.robust is None or not decomposes(opt):
        yield None
        return
    from .sweep.engine import EngineError
    from .sweep.robust import DaskEngine
    try:
        engine = DaskEngine(args.workers, args.scheduler)
    except EngineError:
        if args.scheduler or args.workers:
            raise
        if not args.quiet:
            print("Dask is not installed (pip install 'subopt[sweep]'): the robust plan's "
                  "cases run one after the other in this process", file=sys.stderr)
        yield None
        return
    with engine:
        yield engine


def _compare(sc, args) -> int:
    import dataclasses

    from .compare import compare
    from .ocp.problem import require_free_controls
    require_free_controls(sc, dataclasses.replace(sc.optimisation, controls="blow"),
                          "compare's blow-only run")
    out = _target(sc, args)
    c = compare(sc, quiet=args.quiet, verbose=args.verbose)
    print(c.markdown())
    return _saved(c, out, args, c.exit_code)


def _envelope(args) -> int:
    from .envelope.engine import run_envelope
    from .envelope.spec import describe_envelope, load_envelope
    from .envelope.tables import terminal_lines
    return _on_dask(args, args.envelope, load_envelope, describe_envelope, run_envelope,
                    terminal_lines)


def _sweep(args) -> int:
    from .sweep.engine import run_sweep, terminal_lines
    from .sweep.spec import describe_sweep, load_sweep
    return _on_dask(args, args.sweep, load_sweep, describe_sweep, run_sweep, terminal_lines,
                    keep_trajectories=args.keep_trajectories)


def _on_dask(args, path: str, load, describe, run_on, lines, **extra) -> int:
    """A command whose work runs on Dask (sweep, envelope): its file checked (``--check``:
    nothing more), then run into its folder, ``results/<name>/<command>`` by default."""
    from .progress import Reporter
    _one_engine(args)
    spec = load(path)
    if args.check:
        print(f"{path}: ok: {describe(spec)}")
        return EXIT_OK
    out = Path(args.output) if args.output else Path("results") / spec.name / args.command
    run = run_on(spec, out, workers=args.workers, scheduler=args.scheduler, resume=args.resume,
                 replace=args.replace, report=Reporter.of(args.quiet, False), **extra)
    print("\n".join(lines(run)))
    print(f"results in {run.folder}/")
    return run.exit_code


def _mpc(sc, args) -> int:
    from .closedloop import run_closed_loop
    from .ocp.problem import require_free_controls
    from .output import closed_loop_lines
    from .progress import Reporter
    require_free_controls(sc, sc.optimisation)
    if sc.optimisation.after_horizon == "constrain":
        raise ScenarioError("the closed loop re-plans the horizon only: expected "
                            "after_horizon: simulate", sc.source,
                            sc.key_lines.get("optimisation.after_horizon"),
                            "optimisation.after_horizon")
    if sc.optimisation.actuators:
        raise ScenarioError("the closed loop re-plans the valves only: expected no free "
                            "actuators", sc.source, sc.key_lines.get("optimisation.actuators"),
                            "optimisation.actuators")
    out = _target(sc, args)
    c = run_closed_loop(sc, args.scheme, report=Reporter.of(args.quiet, args.verbose))
    print("\n".join(closed_loop_lines(c)))
    return _saved(c, out, args, c.exit_code)


if __name__ == "__main__":
    sys.exit(main())
