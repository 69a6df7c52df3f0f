"""Where the wall time of a `subopt solve` goes, phase by phase, against the solver's own time.

    python -m benchmarks.end_to_end [-N 30] [--repeat 3] [--json FILE]

Each repeat runs the phases of `subopt solve scenarios/emergency_rise.yaml` in this process,
the compiled library cached (a first, untimed solve builds it), as the command does them (its
drawing processes started first): importing subopt, loading the scenario, the scenario's own
run, building the NLPs and solvers, the solver calls, the re-simulation of the answer, and
writing the results folder (figures, report, files); then the whole command as a subprocess,
interpreter start included, with its figures and without (``--no-plots``), alternately. It
reports the median of each phase and the ratio of the command's wall time to the solver's own
time (the target of issue 18: at most 3). A solve that did not converge is reported and not
counted.
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "emergency_rise.yaml"


def phases(N: int, folder: Path) -> dict:
    t0 = time.perf_counter()
    import dataclasses

    from subopt import drawing, load_scenario, simulate, solve
    drawing.start()   # as the command does, once per process
    t1 = time.perf_counter()
    sc = load_scenario(SCENARIO)
    sc = dataclasses.replace(sc, optimisation=dataclasses.replace(sc.optimisation, intervals=N))
    t2 = time.perf_counter()
    standard = simulate(sc)
    t3 = time.perf_counter()
    r = solve(sc, quiet=True, standard=standard)
    t4 = time.perf_counter()
    r.save(folder)
    t5 = time.perf_counter()
    resim = r.resim.stats["wall_time_s"]
    return {"converged": r.ok, "import_s": t1 - t0, "load_s": t2 - t1, "standard_run_s": t3 - t2,
            "build_s": r.build_time, "solver_s": r.solve_time, "resimulation_s": resim,
            "solve_other_s": (t4 - t3) - r.build_time - r.solve_time - resim,
            "write_s": t5 - t4, "total_s": t5 - t0}


def command_wall(N: int, folder: Path, *options: str) -> float:
    t = time.perf_counter()
    run = subprocess.run([sys.executable, "-m", "subopt", "solve", str(SCENARIO), "-N", str(N),
                          "--quiet", "--replace", "-o", str(folder), *options],
                         capture_output=True, text=True)
    if run.returncode != 0:
        raise RuntimeError(run.stderr.strip().splitlines()[-1] if run.stderr.strip() else "failed")
    return time.perf_counter() - t


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-N", type=int, default=30, help="control intervals (the scenario's: 30)")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--json", help="write the measurements to this file")
    a = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        phases(a.N, Path(d) / "warm-up")            # builds the compiled library if needed
        runs = [phases(a.N, Path(d) / f"run{i}") for i in range(a.repeat)]
        walls, bare = [], []
        for _ in range(a.repeat):
            walls.append(command_wall(a.N, Path(d) / "cli"))
            bare.append(command_wall(a.N, Path(d) / "bare", "--no-plots"))
    ok = [r for r in runs if r["converged"]]
    if not ok:
        print("no converged solve: nothing to report")
        return 1
    med = {k: statistics.median(r[k] for r in ok) for k in ok[0] if k != "converged"}
    wall, wall_bare = statistics.median(walls), statistics.median(bare)
    print(f"N = {a.N}, {len(ok)} of {len(runs)} solves converged; medians:")
    for k, v in med.items():
        print(f"  {k:16s} {v:6.2f} s")
    print(f"  command wall     {wall:6.2f} s  (subprocess, interpreter start included)")
    print(f"  ... --no-plots   {wall_bare:6.2f} s")
    print(f"ratio command wall / solver: {wall / med['solver_s']:.1f} (target 3); "
          f"without figures {wall_bare / med['solver_s']:.1f}")
    if a.json:
        Path(a.json).write_text(json.dumps({"N": a.N, "phases_median_s": med,
                                            "command_wall_s": wall,
                                            "command_wall_no_plots_s": wall_bare, "runs": runs,
                                            "ratio": wall / med["solver_s"]}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
