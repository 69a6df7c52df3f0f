"""A plan exported as a scenario's valves: block re-simulates to the solve's own trajectory."""
import csv
import re
import subprocess
import sys

import numpy as np
import pytest
import yaml

from .conftest import SCENARIOS

RISE = SCENARIOS / "emergency_rise.yaml"


def run(*args):
    return subprocess.run([sys.executable, "-m", "subopt", *map(str, args)], capture_output=True,
                          text=True, timeout=600)


def columns(path):
    rows = list(csv.reader(path.open()))
    return {name: np.array([float(r[i]) for r in rows[1:]]) for i, name in enumerate(rows[0])}


@pytest.mark.slow
def test_the_exported_valves_reproduce_the_solve(tmp_path):
    solved, simulated = tmp_path / "solve", tmp_path / "simulate"
    assert run("solve", RISE, "-N", 10, "--controls", "blow", "--quiet", "--no-plots",
               "-o", solved).returncode == 0
    r = run("export-valves", solved, "-o", tmp_path / "plan.yaml")
    assert r.returncode == 0 and r.stdout.strip() == f"valves in {tmp_path / 'plan.yaml'}", r.stderr
    block = (tmp_path / "plan.yaml").read_text()
    plan = yaml.safe_load(block)["valves"]
    assert plan["MBT3"]["blow"]["interpolation"] == "hold" and plan["MBT1"] == {"blow": 0.0,
                                                                                "vent": 0.0}
    assert plan["MBT3"]["blow"]["t_s"][-1] == 30.0 and plan["MBT3"]["blow"]["value"][-1] == 0.5
    text = RISE.read_text().replace("vessel: vessels/", f"vessel: {SCENARIOS}/vessels/")
    text = re.sub(r"(?ms)^valves:.*?(?=^stop:)", block.split("valves:\n", 1)[0] + "valves:\n"
                  + block.split("valves:\n", 1)[1] + "\n", text)
    (tmp_path / "replanned.yaml").write_text(text)
    assert run("simulate", tmp_path / "replanned.yaml", "--quiet", "--no-plots",
               "-o", simulated).returncode == 0
    a, b = columns(solved / "trajectory.csv"), columns(simulated / "trajectory.csv")
    assert a["t_s"][-1] == pytest.approx(b["t_s"][-1], abs=1e-6)   # the same time to 10 m
    t = np.linspace(0.0, a["t_s"][-1], 200)
    for col, tol in (("roll_deg", 1e-6), ("depth_m", 1e-6), ("MBT3.blow", 1e-9)):
        np.testing.assert_allclose(np.interp(t, b["t_s"], b[col]), np.interp(t, a["t_s"], a[col]),
                                   atol=tol, err_msg=col)


def test_export_refuses_a_folder_that_is_not_a_solve(tmp_path):
    (tmp_path / "summary.json").write_text('{"command": "simulate"}')
    (tmp_path / "controls.csv").write_text("t_start_s,t_end_s,MBT2.blow\n0,1,0.5\n")
    r = run("export-valves", tmp_path)
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    assert "expected the results folder of a solve" in r.stderr
