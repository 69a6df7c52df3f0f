"""Every status and exit code of `subopt solve` and `subopt simulate`, end to end through the
CLI: the labelled result, the diagnosis in summary.json and on the terminal, the plot titles,
and what an interruption leaves on disk."""
import json
import os
import signal
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

import importlib

from subopt import cli
from subopt.ocp import problem as problem_module

from .conftest import SCENARIOS

sim = importlib.import_module("subopt.simulate")
RISE = SCENARIOS / "emergency_rise.yaml"
VESSEL = SCENARIOS / "vessels" / "generic_70m.yaml"


def scenario(tmp_path, replace=(), append=""):
    text = RISE.read_text().replace("vessel: vessels/generic_70m.yaml", f"vessel: {VESSEL}")
    for a, b in replace:
        assert a in text, a
        text = text.replace(a, b)
    p = tmp_path / "s.yaml"
    p.write_text(text + append)
    return p


def cli_run(capsys, *args):
    code = cli.main([str(a) for a in args])
    out = capsys.readouterr()
    assert "Traceback" not in out.err
    return code, out.out, out.err


def solve_small(capsys, out, sc=RISE, *extra):
    """`subopt solve` on a 10-interval blow-only grid, quietly, without plots: exit code,
    terminal output and summary.json."""
    code, stdout, _ = cli_run(capsys, "solve", sc, "-N", 10, "--controls", "blow", "--quiet",
                              "--no-plots", *extra, "-o", out)
    return code, stdout, json.loads((out / "summary.json").read_text())


@pytest.mark.slow
def test_iteration_limit_is_labelled_with_a_diagnosis(tmp_path, capsys):
    out = tmp_path / "o"
    code, stdout, _ = cli_run(capsys, "solve", RISE, "-N", 10, "--controls", "blow", "--max-iter", 3,
                              "--quiet", "-o", out)
    assert code == 4
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "limit" and s["exit_code"] == 4 and s["optimal"] is False
    assert "NOT OPTIMAL (limit" in stdout
    v = s["diagnosis"]["violations"]
    assert v and all({"constraint", "time_s", "amount", "unit"} <= set(x) for x in v)
    assert "violated:" in stdout
    assert (out / "figure1_depth_pitch_roll.png").exists()


@pytest.mark.slow
def test_acceptable_is_its_own_status(tmp_path, capsys):
    sc = scenario(tmp_path, append=(
        "  solver:\n    name: ipopt\n    tolerance: 1.0e-14\n"
        "    options: {acceptable_tol: 1.0, acceptable_iter: 1, acceptable_constr_viol_tol: 1.0,"
        " acceptable_dual_inf_tol: 1.0e10, acceptable_compl_inf_tol: 1.0}\n"))
    code, stdout, s = solve_small(capsys, tmp_path / "o", sc)
    assert (code, s["status"]) == (3, "acceptable"), stdout


@pytest.mark.slow
def test_a_solver_error_exits_7(tmp_path, capsys):
    """HSL's MA27 is not in CasADi's wheel: IPOPT cannot start (Invalid_Option)."""
    sc = scenario(tmp_path, append="  solver:\n    name: ipopt\n    options: {linear_solver: ma27}\n")
    code, stdout, s = solve_small(capsys, tmp_path / "o", sc)
    assert (code, s["status"]) == (7, "error"), stdout


@pytest.mark.slow
def test_invalid_number_names_the_function_and_time(tmp_path, capsys, monkeypatch):
    """A model that gives NaN beyond 10 deg of pitch (the standard rise, the initial guess,
    passes 10 deg at 19.2 s): the diagnosis names the right-hand side and that time."""
    real = problem_module.build_problem

    def poisoned(sc, opt=None):
        p = real(sc, opt)
        x, z = ca.SX.sym("x", p.nx), ca.SX.sym("z", p.nz)
        uf, w = ca.SX.sym("uf", p.model.u.numel()), ca.SX.sym("w", p.model.w.numel())
        nan = ca.if_else(x[p.index(problem_module.PITCH)] > np.radians(10.0), np.nan, 0.0)
        p.f = ca.Function("f", [x, z, uf, w], [p.f(x, z, uf, w) + nan])
        return p

    monkeypatch.setattr(problem_module, "build_problem", poisoned)
    monkeypatch.setattr(problem_module, "_LAST", [])   # no problem of another test's
    code, stdout, s = solve_small(capsys, tmp_path / "o", RISE, "--solver", "ipopt",
                                  "--derivatives", "sx")
    assert (code, s["status"]) == (6, "invalid_number"), stdout
    fi = s["diagnosis"]["first_invalid"]
    assert fi["function"].startswith("model right-hand side")
    assert 19.2 <= fi["time_s"] <= 19.2 + 3.0   # the first NLP point past it, 3 s intervals
    assert "first invalid number" in stdout


def _signal_at(monkeypatch, t_signal: float):
    """Send this process SIGTERM once a simulation passes t_signal (between two segments)."""
    real = sim._step

    def stepping(integ, xs, ua, ub, wa, wb, length):
        stepping.t += length
        if stepping.t >= t_signal and not stepping.sent:
            stepping.sent = True
            os.kill(os.getpid(), signal.SIGTERM)
        return real(integ, xs, ua, ub, wa, wb, length)
    stepping.t, stepping.sent = 0.0, False
    monkeypatch.setattr(sim, "_step", stepping)


def test_an_interrupted_simulation_keeps_what_there_is(tmp_path, capsys, monkeypatch):
    """SIGTERM at t = 10 s: the trajectory up to there is saved, labelled, exit 130."""
    _signal_at(monkeypatch, 10.0)
    out = tmp_path / "sim"
    code, stdout, _ = cli_run(capsys, "simulate", RISE, "--no-plots", "-o", out)
    assert code == 130
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted"
    t = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)[:, 0]
    assert 9.0 < t[-1] < 11.0


@pytest.mark.slow
def test_sigterm_during_a_solve_saves_the_last_iterate(tmp_path):
    """A real process, a real signal: once the optimisation pass has begun, SIGTERM stops
    IPOPT; the last iterate is saved, labelled 'interrupted', exit 130, and the results folder
    holds that run only (it replaced the earlier one whole)."""
    out = tmp_path / "o"
    out.mkdir()   # an earlier run's results, with a file this run does not write
    (out / "summary.json").write_text('{"status": "converged"}')
    (out / "stale.txt").write_text("an earlier run")
    p = subprocess.Popen([sys.executable, "-u", "-m", "subopt", "solve", str(RISE), "-N", "30",
                          "--controls", "blow", "--solver", "ipopt", "--derivatives", "sx",
                          "--no-plots", "--verbose", "-o", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for line in p.stdout:   # --verbose: the steps and IPOPT's log, on stdout
        if line.startswith("-- N = ") and ", optimisation" in line:
            break
    # a few iterations in
    for _, line in zip(range(25), p.stdout):
        pass
    p.send_signal(signal.SIGTERM)
    rest, err = p.communicate(timeout=600)
    assert p.returncode == 130, rest[-2000:] + err[-2000:]
    assert "Traceback" not in err
    # one line of ours, none of CasADi's internals
    assert "KeyboardInterruptException" not in err and "WARNING" not in err
    assert "NOT OPTIMAL (interrupted: stopped by a signal" in rest
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["exit_code"] == 130
    assert not (out / "stale.txt").exists()
    assert (out / "controls.csv").exists() and (out / "trajectory.csv").exists()
    assert not [q for q in tmp_path.iterdir() if q.name.startswith(".")]   # no temporary left


def test_a_ctrl_c_while_the_figures_are_drawn_keeps_the_answer(tmp_path, capsys, monkeypatch):
    """Once the answer exists, an interrupt while the figures are drawn leaves the data files
    (trajectory, controls, summary.json saying so) and a report without figures; the summary
    was printed before the figures began; exit 130."""
    from subopt import drawing, interrupt

    def interrupted(*args, **kwargs):   # as the signal handler raises it, mid-drawing
        interrupt._raise(signal.SIGINT, None)
    monkeypatch.setattr(drawing, "write", interrupted)
    monkeypatch.setattr(interrupt, "_state", {"signal": None, "depth": 0})   # this test's own
    out = tmp_path / "o"
    code, stdout, err = cli_run(capsys, "solve", scenario(tmp_path), "-N", "10",
                                "--controls", "blow", "-o", out)
    assert code == 130
    assert stdout.index("emergency_rise [blow]: optimal") < stdout.index("results in")
    assert "interrupted while the figures were drawn" in stdout
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "converged" and s["interrupted"]["signal"] == "SIGINT"
    assert "absent" in s["interrupted"]["figures"]
    assert (out / "trajectory.csv").exists() and (out / "controls.csv").exists()
    assert not list(out.glob("*.png")) and not list(out.glob(".*"))
    assert "INTERRUPTED (SIGINT) while the figures were drawn" in (out / "report.html").read_text()
    assert not [q for q in tmp_path.iterdir() if q.name.startswith(".")]


def test_sigterm_before_any_result_leaves_the_old_results(tmp_path, capsys, monkeypatch):
    """Interrupted while the standard rise is simulated, before the solve: nothing to save,
    the earlier results are as they were, exit 130."""
    out = tmp_path / "o"
    out.mkdir()
    (out / "summary.json").write_text('{"status": "converged"}')
    _signal_at(monkeypatch, 5.0)
    code, _, err = cli_run(capsys, "solve", RISE, "--quiet", "-o", out)
    assert code == 130 and "interrupted" in err and "nothing was written" in err
    assert json.loads((out / "summary.json").read_text()) == {"status": "converged"}
    assert not [q for q in tmp_path.iterdir() if q.name.startswith(".")]
