"""What a run shows while it works: one line per pass by default (live on a terminal), only
the summary with --quiet, the solver's own log with --verbose; never a message that reads as a
failure when nothing failed; and the solver's real history in summary.json."""
import io
import json
import subprocess
import sys

import pytest

from subopt.progress import Reporter

from .conftest import SCENARIOS

RISE = SCENARIOS / "emergency_rise.yaml"


def test_a_live_line_is_rewritten_on_a_terminal_and_written_once_elsewhere():
    class Tty(io.StringIO):
        def isatty(self):
            return True

    for stream, live in ((Tty(), True), (io.StringIO(), False)):
        r = Reporter("normal", stream=stream)
        r.start("N = 10 blow, optimisation")
        r.update("iteration 3, objective 0.5", force=True)
        r.end("converged after 9 iterations")
        text = stream.getvalue()
        assert ("\r  N = 10 blow, optimisation: iteration 3" in text) is live
        assert text.rstrip().endswith("converged after 9 iterations, 0.0 s")
        assert text.count("\n") == 1
    quiet = io.StringIO()
    r = Reporter("quiet", stream=quiet)
    r.notice("compiling")
    r.start("x"), r.update("y", force=True), r.end("z")
    assert quiet.getvalue() == ""


def solve(tmp_path, *flags):
    out = tmp_path / "o"
    r = subprocess.run([sys.executable, "-m", "subopt", "solve", str(RISE), "-N", "10",
                        "--controls", "blow", "--no-plots", "-o", str(out), *flags],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return r, json.loads((out / "summary.json").read_text())


@pytest.mark.slow
def test_progress_modes(tmp_path):
    normal, s = solve(tmp_path)
    passes = [ln for ln in normal.stderr.splitlines() if ln.startswith("  N = 10 blow, ")]
    assert [p.split(":")[0] for p in passes] == [
        "  N = 10 blow, feasibility pass", "  N = 10 blow, optimisation of 4 valves"]
    assert all(" after " in p and p.endswith(" s") for p in passes)
    assert "re-simulation of the answer: stopped at t = " in normal.stderr
    assert "optimal after" in normal.stdout and "EXIT:" not in normal.stdout
    # the history of the answer's pass, iteration by iteration
    h = s["convergence_history"]
    n = s["solver"]["passes"][-1]["iterations"]
    assert h["iteration"] == list(range(n + 1)) and len(h["obj"]) == len(h["mu"]) == n + 1
    assert h["obj"][-1] == pytest.approx(s["objective"], rel=1e-9)

    quiet, _ = solve(tmp_path, "--quiet")
    assert quiet.stderr == "" and "optimal after" in quiet.stdout

    verbose, _ = solve(tmp_path, "--verbose")
    assert "EXIT: Optimal Solution Found." in verbose.stdout
    for run in (normal, quiet, verbose):
        text = run.stdout + run.stderr
        assert "requested by user" not in text and "Traceback" not in text


@pytest.mark.slow
def test_the_end_to_end_benchmark_reports_every_phase(tmp_path, capsys):
    from benchmarks import end_to_end
    out = tmp_path / "e2e.json"
    assert end_to_end.main(["-N", "10", "--repeat", "1", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    phases = data["phases_median_s"]
    assert {"standard_run_s", "build_s", "solver_s", "resimulation_s", "write_s"} <= set(phases)
    assert all(v >= 0 for v in phases.values()) and data["command_wall_s"] > phases["solver_s"]
    assert "ratio command wall / solver:" in capsys.readouterr().out
