"""`subopt simulate` end to end: the files, their columns, atomic replacement of a folder."""
import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from subopt.files import results_dir
from subopt.output import TANK_COLUMNS

from .conftest import SCENARIOS


def test_simulate_blow_test_writes_the_published_files(tmp_path):
    out = tmp_path / "res"
    out.mkdir()   # an earlier run's results, with a file this run does not write
    (out / "summary.json").write_text("{}")
    (out / "stale.txt").write_text("from an earlier run")
    r = subprocess.run([sys.executable, "-m", "subopt", "simulate", str(SCENARIOS / "blow_test.yaml"),
                        "-o", str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["report.html", "summary.json", "tanks.png",
                                                     "trajectory.csv"]
    rows = list(csv.reader((out / "trajectory.csv").open()))
    assert rows[0] == ["t_s"] + [f"MBT2.{c}" for c in TANK_COLUMNS]
    data = np.array(rows[1:], dtype=float)
    assert data[0, 0] == 0.0 and data[-1, 0] == pytest.approx(30.0) and len(data) == 301
    s = json.loads((out / "summary.json").read_text())
    assert s["scenario"] == "blow_test" and s["status"] == "completed"
    assert abs(s["tanks"]["MBT2"]["air_mass_balance_error_kg"]) < 1e-3
    assert s["tanks"]["MBT2"]["water_expelled_kg"] == pytest.approx(data[-1, 7])
    assert {"subopt", "casadi", "numpy"} <= set(s["versions"]) and len(s["scenario_sha256"]) == 64
    assert s["resolved_scenario"]["tanks"][0]["bottle_pressure"] == 250e5
    assert not list(tmp_path.glob(".*"))  # no temporary folder left behind


def test_an_interrupted_write_leaves_the_old_folder_alone(tmp_path):
    out = tmp_path / "res"
    out.mkdir()
    (out / "summary.json").write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with results_dir(out) as tmp:
            (tmp / "new.txt").write_text("half")
            raise KeyboardInterrupt
    assert [p.name for p in out.iterdir()] == ["summary.json"]
    assert not list(tmp_path.glob(".*"))


@pytest.mark.parametrize("target", ["file", "folder", "cwd", "inside a file"])
def test_a_target_that_is_not_results_is_refused_and_left_alone(tmp_path, target):
    """-o on a file, on a folder of other files, on '.', or under a file: one line naming it,
    exit 2, before the run, and nothing there changes (replacing it would have deleted the
    user's files)."""
    work = tmp_path / "work"
    work.mkdir()
    (work / "notes.txt").write_text("the user's")
    out = {"file": work / "notes.txt", "folder": work, "cwd": ".",
           "inside a file": work / "notes.txt" / "res"}[target]
    r = subprocess.run([sys.executable, "-m", "subopt", "simulate", str(SCENARIOS / "blow_test.yaml"),
                        "--no-plots", "-o", str(out)], capture_output=True, text=True, cwd=work,
                       timeout=300)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert r.stderr.startswith(f"error: {out}: ") and "nothing was written" in r.stderr
    assert [p.name for p in tmp_path.rglob("*")] == ["work", "notes.txt"]
    assert (work / "notes.txt").read_text() == "the user's"


def test_results_have_the_modes_of_the_users_other_files(tmp_path):
    """Not tempfile's 0700 / 0600: a results folder on a shared disk stays readable as any
    other file the user writes (0777 / 0666 less the umask)."""
    import os
    out = tmp_path / "res"
    with results_dir(out) as tmp:
        from subopt.files import write_atomic
        write_atomic(tmp / "summary.json", "{}")
    mask = os.umask(0)
    os.umask(mask)
    assert out.stat().st_mode & 0o777 == 0o777 & ~mask
    assert (out / "summary.json").stat().st_mode & 0o777 == 0o666 & ~mask


def test_each_command_has_its_folder_and_does_not_replace_another_commands(tmp_path):
    """``simulate`` after ``solve`` silently replaced the solve's results (both defaulted to
    results/<name>/): each command now has its own default folder, and a folder of another
    command's results is refused (exit 2, one line, untouched) unless --replace."""
    from subopt.output import default_folder
    from subopt.scenario import load_scenario
    sc = load_scenario(SCENARIOS / "blow_test.yaml")
    assert len({default_folder(sc, c) for c in ("simulate", "solve", "compare")}) == 3
    solved = tmp_path / "res"
    solved.mkdir()
    (solved / "summary.json").write_text('{"command": "solve", "status": "converged"}')
    args = [sys.executable, "-m", "subopt", "simulate", str(SCENARIOS / "blow_test.yaml"),
            "--no-plots", "-o", str(solved)]
    r = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "holds the results of 'subopt solve', not of 'subopt simulate'" in r.stderr
    assert json.loads((solved / "summary.json").read_text())["command"] == "solve"
    r = subprocess.run(args + ["--replace"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert json.loads((solved / "summary.json").read_text())["command"] == "simulate"


def test_help_describes_every_argument_and_ends_with_an_example(capsys):
    """Bare 'subopt' prints the usage and the commands; each command's --help describes each
    argument, shows the defaults worth showing, and ends with an example."""
    from subopt import cli
    assert cli.main([]) == 2
    out = capsys.readouterr().out
    assert out.startswith("usage: subopt") and all(c in out for c in cli.COMMANDS)
    for name in cli.COMMANDS:
        with pytest.raises(SystemExit) as e:
            cli.main([name, "--help"])
        assert e.value.code == 0
        text = capsys.readouterr().out
        assert text.rstrip().splitlines()[-1] == f"example: {cli.COMMANDS[name][1]}"
        parser = next(a for a in cli._parser()._actions if a.dest == "command").choices[name]
        assert all(a.help for a in parser._actions), name
    text = next(a for a in cli._parser()._actions if a.dest == "command").choices[
        "solve"].format_help()
    assert "[default: png]" in text and "[default: the scenario's solver.name]" in text


def test_a_re_run_says_what_it_replaced(tmp_path):
    """The one rule for re-runs: a command's own earlier results are replaced whole, in one
    line that names them; a first run says nothing of the kind."""
    import subprocess
    import sys
    out = tmp_path / "sim"
    args = [sys.executable, "-m", "subopt", "simulate", "blow_test", "--no-plots", "-o", str(out)]
    first = subprocess.run(args, capture_output=True, text=True)
    again = subprocess.run(args, capture_output=True, text=True)
    assert first.returncode == again.returncode == 0
    assert "replaced" not in first.stdout
    lines = [line for line in again.stdout.splitlines() if line.startswith("replaced ")]
    assert lines == [lines[0]] and lines[0].startswith(
        "replaced the results of subopt simulate (completed) written ") and str(out) in lines[0]
