"""`subopt solve` and `subopt compare` end to end: files, statuses, exit codes, warm start."""
import csv
import json
import re
import subprocess
import sys

import pytest

from subopt.model import VESSEL_COLUMNS
from subopt.plots import status_title

from .conftest import SCENARIOS

pytestmark = pytest.mark.slow
RISE = SCENARIOS / "emergency_rise.yaml"


def run(*args):
    return subprocess.run([sys.executable, "-m", "subopt", *map(str, args)], capture_output=True,
                          text=True, timeout=1200)


def test_solve_writes_results_and_warm_starts_onto_another_grid(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    # 1.5 s intervals: at 3 s (N = 10) degree-2 collocation is 0.18 off the re-simulation
    r = run("solve", RISE, "-N", 20, "--controls", "blow", "--quiet", "-o", a)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "optimal" in r.stdout and "Traceback" not in r.stderr
    files = {p.name for p in a.iterdir()}
    assert {"summary.json", "trajectory.csv", "controls.csv", "figure1_depth_pitch_roll.png",
            "figure2_blow.png", "figure3_vent.png"} <= files
    s = json.loads((a / "summary.json").read_text())
    assert s["status"] == "converged" and s["optimal"] is True
    assert s["solver"]["iterations"] > 0 and s["solver"]["solve_time_s"] > 0
    assert s["metrics"]["optimal"]["time_to_stop_depth_s"] is not None
    assert s["resimulation"]["gap"]["max_scaled"] < 0.1
    header = next(csv.reader((a / "trajectory.csv").open()))
    assert header[1:1 + len(VESSEL_COLUMNS)] == list(VESSEL_COLUMNS)   # the columns of simulate
    ctl = list(csv.reader((a / "controls.csv").open()))
    assert ctl[0] == ["t_start_s", "t_end_s", "MBT2.blow", "MBT3.blow", "MBT4.blow", "MBT5.blow"]
    assert len(ctl) == 21
    r = run("solve", RISE, "-N", 15, "--controls", "blow", "--quiet", "--no-plots",
            "--warm-start", a, "-o", b)
    assert r.returncode == 0, r.stdout + r.stderr
    sb = json.loads((b / "summary.json").read_text())
    assert sb["status"] == "converged" and sb["problem"]["intervals"] == 15
    assert [p["pass"] for p in sb["solver"]["passes"]] == ["optimisation"]  # no feasibility pass


def test_an_infeasible_solve_is_labelled_and_exits_5(tmp_path):
    text = RISE.read_text().replace("pitch_max_deg: 25.0", "pitch_max_deg: 1.0").replace(
        "vessel: vessels/generic_70m.yaml", f"vessel: {SCENARIOS / 'vessels' / 'generic_70m.yaml'}")
    sc = tmp_path / "impossible.yaml"
    sc.write_text(text)
    out = tmp_path / "out"
    r = run("solve", sc, "-N", 10, "--controls", "blow", "--quiet", "-o", out)
    assert r.returncode == 5, r.stdout + r.stderr
    assert "NOT OPTIMAL (infeasible" in r.stdout
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "infeasible" and s["optimal"] is False
    assert (out / "figure1_depth_pitch_roll.png").exists()
    assert status_title("x", "infeasible") == "x  [INFEASIBLE]"


def test_compare_writes_the_table(tmp_path):
    out = tmp_path / "cmp"
    r = run("compare", RISE, "-N", 10, "--quiet", "--no-plots", "-o", out)
    assert r.returncode == 0, r.stdout + r.stderr
    table = (out / "comparison.md").read_text()
    lines = [ln for ln in table.splitlines() if ln.startswith("|")]
    # the runs side by side, one quantity a row: it fits a terminal
    assert re.split(r"\s*\|\s*", lines[0])[1:5] == ["quantity", "standard", "blow-only",
                                                   "blow+vent"]
    assert max(map(len, lines)) <= 100
    # the pitch on the horizon beside the whole run's, units in every header
    assert any(ln.startswith("| max pitch 0-30 s [deg] ") for ln in lines)
    assert any(ln.startswith("| max pitch, run [deg] ") for ln in lines)
    # a markdown table: every line has as many cells as the header (|roll| is escaped)
    cells = [len(re.split(r"(?<!\\)\|", ln)) for ln in lines]
    assert len(cells) == 12 and len(set(cells)) == 1, table
    blow = json.loads((out / "blow" / "summary.json").read_text())
    both = json.loads((out / "blow_vent" / "summary.json").read_text())
    assert both["objective"] <= blow["objective"] * (1 + 1e-6)
    # the report has the terminal's solve rows, and links to each optimum's own page
    page = (out / "report.html").read_text()
    assert "<th>objective</th><th>iterations</th><th>solve time [s]</th>" in page
    assert '<a href="blow/report.html">' in page and '<a href="blow_vent/report.html">' in page


def test_a_robust_plan_asked_of_an_absent_scheduler_is_refused_in_one_line(tmp_path):
    from .test_sweep import _free_port
    out = tmp_path / "o"
    r = run("solve", SCENARIOS / "robust_rise.yaml", "--scheduler",
            f"tcp://127.0.0.1:{_free_port()}", "-o", out)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "no Dask scheduler answered" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not out.exists()
    both = run("solve", SCENARIOS / "robust_rise.yaml", "--workers", 2, "--scheduler",
               "tcp://127.0.0.1:1", "-o", out)
    assert both.returncode == 2 and "either --workers or --scheduler" in both.stderr
