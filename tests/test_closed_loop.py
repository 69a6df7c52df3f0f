"""The closed loop (``subopt mpc``): the plant, its faults and disturbances, the re-plans.

Each test names the physical or control property it checks. The loops here re-plan every 1 s
on the default rise (N = 30) or, where only the mechanics are checked, every 5 s.
"""
from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

from pathlib import Path

import numpy as np
import pytest

from subopt.closedloop import run_closed_loop
from subopt.closedloop.plant import Plant, run_plant
from subopt.simulate import Faulted
from subopt.errors import ScenarioError
from subopt.ocp.nlp import Nlp
from subopt.ocp.window import WindowNlp
from subopt.ocp.solve import solve
from subopt.scenario import load_scenario
from subopt.scenario.settings import Disturbance, Fault, Noise

from .conftest import ROOT, SCENARIOS, assert_refused_in_one_line

MPC = SCENARIOS / "mpc"


@pytest.fixture(scope="module")
def nominal():
    sc = load_scenario("emergency_rise")
    return sc, solve(sc, quiet=True)


@pytest.fixture(scope="module")
def failure():
    sc = load_scenario(MPC / "bottle_failure.yaml")
    return sc, solve(sc, quiet=True)


def every(sc, seconds: float, **mpc):
    return dataclasses.replace(sc, mpc=dataclasses.replace(sc.mpc, interval=seconds, **mpc))


def integral(res, column: str, a: float, b: float) -> float:
    w = (res.t >= a) & (res.t <= b)
    return float(np.trapezoid(res[column][w], res.t[w]))


# -- the plant ----------------------------------------------------------------------------
def test_a_failed_valve_is_shut_open_or_stuck_from_its_failure_on():
    names = ["A.blow", "A.vent"]
    commanded = lambda t, side="right": np.array([0.3 + 0.1 * t, 0.2])  # noqa: E731
    shut = Faulted(commanded, (Fault("A", "blow", "shut", 2.0),), names, {})
    assert shut(1.0)[0] == pytest.approx(0.4) and shut(2.0)[0] == 0.0
    assert shut(2.0, "left")[0] == pytest.approx(0.5)    # just before the failure
    opened = Faulted(commanded, (Fault("A", "vent", "open", 0.0),), names, {})
    assert opened(0.0)[1] == 1.0 and opened(0.0)[0] == pytest.approx(0.3)
    stuck = Faulted(commanded, (Fault("A", "blow", "stuck", 2.0),), names, {"A.blow": 0.5})
    assert stuck(7.0)[0] == 0.5 and 2.0 in stuck.breakpoints


def test_a_stuck_valve_holds_the_aperture_commanded_when_it_failed(rise):
    sc = dataclasses.replace(rise, plant=dataclasses.replace(
        rise.plant, faults=(Fault("MBT2", "blow", "stuck", 3.0),)),
        simulation=dataclasses.replace(rise.simulation, duration=6.0))
    p = Plant(sc)
    commanded = lambda t, side="right": np.array([0.0, 0.0, 0.2 * t, 0, 0.5, 0, 0.5, 0, 0.5, 0, 0, 0])  # noqa: E731
    p.advance(commanded, 6.0)
    r = p.result()
    assert p.held["MBT2.blow"] == pytest.approx(0.6)
    assert np.allclose(r["MBT2.blow"][r.t > 3.05], 0.6)
    assert r["MBT2.blow"][np.searchsorted(r.t, 2.0)] == pytest.approx(0.4)


def test_a_roll_moment_heels_the_boat_to_starboard_in_proportion(rise):
    def heel(moment: float) -> float:
        sc = dataclasses.replace(rise, plant=dataclasses.replace(
            rise.plant, disturbances=(Disturbance(roll_moment=moment, end=20.0),)),
            simulation=dataclasses.replace(rise.simulation, duration=8.0))
        r = run_plant(sc)
        return float(r["roll_deg"][-1])
    base, small, large = heel(0.0), heel(2e5), heel(4e5)
    assert small > base                                # + K: starboard down (body x forward)
    assert (large - base) == pytest.approx(2 * (small - base), rel=0.02)   # linear at small heel


def test_a_noise_seed_gives_the_same_measurements_and_another_seed_others(rise):
    def draws(seed):
        sc = dataclasses.replace(rise, plant=dataclasses.replace(
            rise.plant, noise=Noise(roll=0.01, depth=0.1, seed=seed)))
        p = Plant(sc)
        return [p.measure(["eta.z_n", "eta.phi", "eta.theta"]) for _ in range(3)]
    a, b, c = draws(1), draws(1), draws(2)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert all(m[2] == 0.0 for m in a)                 # pitch has no noise here


# -- the controller and the loop ----------------------------------------------------------
def test_the_moving_window_at_its_defaults_is_the_scenarios_own_problem(nominal):
    sc, plan = nominal
    nlp = WindowNlp(sc, sc.optimisation, plan.standard, warm=True, near=True)
    assert nlp.takes_answer_of(plan.nlp)
    nlp.start(*plan.nlp.answer(plan.iterate))
    it = nlp.run()
    assert it.status == "converged" and it.iterations <= 2
    assert float(it.value(nlp.J)) == pytest.approx(plan.objective, rel=1e-8)


@pytest.mark.slow
def test_without_a_plant_section_the_closed_loop_reproduces_the_open_loop_optimum(nominal):
    sc, plan = nominal
    c = run_closed_loop(sc, plan=plan)
    assert c.status == "converged" and c.fallbacks == 0 and len(c.steps) == 30
    cl, ol = c.metrics["closed_loop"], c.metrics["open_loop"]
    # the open loop on the nominal plant is the solve's own re-simulation
    assert ol.rms_roll_after_5s_window_deg == pytest.approx(
        plan.metrics.optimal.rms_roll_after_5s_window_deg, rel=1e-9)
    assert cl.rms_roll_after_5s_window_deg == pytest.approx(ol.rms_roll_after_5s_window_deg,
                                                            rel=0.02)
    assert cl.max_pitch_window_deg <= 25.05
    assert c.steps[0].objective == pytest.approx(plan.objective, rel=1e-8)


@pytest.mark.slow
def test_after_a_blow_valve_fails_the_closed_loop_redistributes_the_blowing(failure):
    sc, plan = failure
    c = run_closed_loop(sc, plan=plan)
    cl, ol = c.closed, c.open_loop
    assert np.all(cl["MBT3.blow"][cl.t > 5.05] == 0.0)           # the valve is shut on the plant
    assert np.all(c.applied[5:, c.plan.control_names.index("MBT3.blow")] == 0.0)   # and known
    # fwd starboard lost: aft starboard blows longer, the port tanks wait
    assert integral(cl, "MBT5.blow", 5, 30) > integral(ol, "MBT5.blow", 5, 30) + 0.5
    for port in ("MBT2.blow", "MBT4.blow"):
        assert integral(cl, port, 5, 14) < integral(ol, port, 5, 14)
    rms = {k: m.rms_roll_after_5s_window_deg for k, m in c.metrics.items()}
    assert rms["closed_loop"] < 0.85 * rms["open_loop"] < rms["standard"]


@pytest.mark.slow
def test_a_seeded_noisy_loop_is_the_same_run_twice(nominal):
    sc, plan = nominal
    sc = every(dataclasses.replace(sc, plant=dataclasses.replace(
        sc.plant, noise=Noise(roll=np.radians(0.05), depth=0.05, seed=3))), 5.0)
    a, b = run_closed_loop(sc, plan=plan), run_closed_loop(sc, plan=plan)
    assert np.array_equal(a.closed.x, b.closed.x) and np.array_equal(a.applied, b.applied)
    assert not np.array_equal(a.applied, plan.Z)


def test_a_replan_that_fails_falls_back_to_the_previous_plan(nominal, monkeypatch):
    sc, plan = nominal
    sc = every(sc, 5.0)
    run = Nlp.run

    def failing(self, label="solve"):
        it = run(self, label)
        if "t = 10 s" in label:
            it.status = "error"
        return it
    monkeypatch.setattr(Nlp, "run", failing)
    c = run_closed_loop(sc, plan=plan)
    flags = [s.fallback for s in c.steps]
    assert flags == [False, False, True, False, False, False]
    assert c.status == "fallback" and c.exit_code == 9 and c.fallbacks == 1
    assert c.closed.status == "stopped"                # the loop went on to the stop depth


@pytest.mark.slow
def test_rti_follows_the_full_scheme_on_the_nominal_plant(nominal):
    sc, plan = nominal
    c = run_closed_loop(sc, "rti", plan=plan)
    assert c.status == "converged" and not any(s.fallback for s in c.steps)
    assert c.metrics["closed_loop"].rms_roll_after_5s_window_deg == pytest.approx(
        c.metrics["open_loop"].rms_roll_after_5s_window_deg, rel=0.02)
    assert all(s.prepare_s > 0 for s in c.steps)


@pytest.mark.slow
def test_a_receding_window_keeps_the_roll_below_the_standard_manoeuvres(nominal):
    sc, plan = nominal
    sc = every(sc, 2.0, horizon="receding", window=10.0)
    c = run_closed_loop(sc, plan=plan)
    assert c.status == "converged" and len(c.steps) == 15
    rms = {k: m.rms_roll_after_5s_window_deg for k, m in c.metrics.items()}
    assert rms["closed_loop"] < 0.5 * rms["standard"]


# -- the scenario keys and the command ----------------------------------------------------
def scenario_with(tmp_path, extra: str):
    text = (MPC / "bottle_failure.yaml").read_text().split("\nplant:")[0] + "\n" + extra
    p = tmp_path / "s.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("extra, key, message", [
    ("plant:\n  faults:\n    - {tank: MBT9, valve: blow, fails: shut}\n",
     "plant.faults[0].tank", "no tank named 'MBT9'"),
    ("plant:\n  faults:\n    - {tank: MBT3, valve: blow, fails: broken}\n",
     "plant.faults[0].fails", "expected one of 'shut', 'open', 'stuck'"),
    ("plant:\n  faults:\n    - {tank: MBT3, valve: blow, fails: shut}\n"
     "    - {tank: MBT3, valve: blow, fails: open}\n", "plant.faults[1]", "a second fault"),
    ("plant:\n  disturbance:\n    - {roll_moment_Nm: 1.0, from_s: 5, to_s: 2}\n",
     "plant.disturbance[0].to_s", "expected a time after from_s"),
    ("plant:\n  initial: {roll_dge: 1.0}\n", "plant.initial.roll_dge", "roll_deg"),
    ("mpc:\n  interval_s: 1.5\n", "mpc.interval_s", "whole number of control intervals"),
    ("mpc:\n  window_s: 10\n", "mpc.window_s", "horizon: receding"),
    ("mpc:\n  scheme: fast\n", "mpc.scheme", "expected one of 'full', 'rti'"),
    ("mpc:\n  rti_qp: sparse\n", "mpc.rti_qp", "expected one of 'auto', 'condensed'"),
])
def test_bad_plant_and_mpc_keys_are_refused_in_one_line(tmp_path, extra, key, message):
    assert_refused_in_one_line(scenario_with(tmp_path, extra), key, message)


def test_the_shipped_closed_loop_scenarios_are_reachable_by_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    sc = load_scenario("mpc/bottle_failure")
    from subopt.output import default_folder
    assert sc.name == "bottle_failure"   # its folder is named after it, as every command's
    assert default_folder(sc, "mpc") == Path("results") / "bottle_failure" / "mpc"
    with pytest.raises(ScenarioError, match="mpc/mismatch"):
        load_scenario("mpc/nothing")


def test_the_shipped_closed_loop_scenarios_load():
    f = load_scenario(MPC / "bottle_failure.yaml")
    assert f.plant.faults == (Fault("MBT3", "blow", "shut", 5.0),)
    m = load_scenario(MPC / "mismatch.yaml")
    assert m.plant.vessel.hydro.coefficients["K_vw"] == 0.1
    assert m.plant.motion.roll == pytest.approx(np.radians(1.0)) and m.plant.motion.depth == 103.0
    assert m.plant.motion.speed == m.motion.speed          # the rest of motion.initial stays
    assert m.plant.disturbances[0].roll_moment == 2.0e6 and m.plant.noise.seed == 1


def test_subopt_mpc_writes_its_folder_and_says_how_it_went(tmp_path):
    scenario = scenario_with(tmp_path, "plant:\n  faults:\n    - {tank: MBT3, valve: blow, "
                                       "fails: shut, at_s: 5.0}\nmpc: {interval_s: 5.0}\n")
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "subopt", "mpc", str(scenario), "-o", str(out),
                        "--quiet", "--no-plots"], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    assert "closed loop: RMS roll" in p.stdout and "latency: median" in p.stdout
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "converged" and s["scheme"] == "full" and s["interval_s"] == 5.0
    assert set(s["runs"]) == {"closed_loop", "open_loop", "standard"}
    assert {"rms_roll_after_5s_window_deg", "max_pitch_window_deg", "max_pitch_deg",
            "time_to_stop_depth_s", "air_used_kg"} <= set(s["runs"]["closed_loop"])
    assert set(s["latency_s"]) == {"median", "p95", "max"} and s["fallbacks"] == 0
    steps = (out / "steps.csv").read_text().splitlines()
    assert steps[0].split(",")[:5] == ["t_s", "status", "iterations", "wall_s", "fallback"]
    assert len(steps) == 1 + 6
    header = (out / "trajectory.csv").read_text().splitlines()[0]
    assert header.startswith("t_s,x_m,y_m,depth_m,roll_deg")
    assert (out / "report.html").is_file() and (out / "controls.csv").is_file()


@pytest.mark.slow
def test_a_re_plan_that_cannot_hold_the_limit_gives_the_least_violating_plan(tmp_path):
    """A plant pushed bow-up late in the window (a pitch moment no valve can answer in time,
    besides another K'vw, an off-plan start and a bottle failing shut): with hard limits the
    re-plans of the last seconds have no answer (measured: 6 of 30 ended limit or
    infeasible); with the closed loop's soft ones every re-plan converges, each says how far
    its plan passes the limit (steps.csv's pitch_violation_deg), and the violation grows as the
    moment lasts. The real-time iteration's QP has an answer at every step too, and its loop
    holds the boat as the re-plans to tolerance do. (Its plan is one linearised step: where
    that step can meet the pitch rows, it says no violation, though the boat's nonlinear
    answer to the step passes the limit all the same, so its violations are not compared
    step by step with ``full``'s.)"""
    from subopt.output import steps_csv
    text = (SCENARIOS / "mpc" / "mismatch.yaml").read_text()
    old = text[text.index("plant:"):text.index("mpc:")]
    text = text.replace(old, """plant:
  vessel: {file: generic_70m, scaled_coefficients: {K_vw: 0.12}}
  initial: {roll_deg: 2.0, depth_m: 106.0, pitch_deg: 2.0}
  faults:
    - {tank: MBT3, valve: blow, fails: shut, at_s: 2.0}
  disturbance:
    - {pitch_moment_Nm: 3.0e7, from_s: 20.0, to_s: 30.0}

""")
    p = tmp_path / "pushed.yaml"
    p.write_text(text)
    sc = load_scenario(p)
    plan = solve(sc, quiet=True)
    c = run_closed_loop(sc, "full", plan=plan)
    assert c.status == "converged" and c.fallbacks == 0
    # (with the delay the last re-plan, at 29 s, has no interval of its own left to plan)
    late = [s.violations["pitch"] for s in c.steps if 25.0 <= s.t_s <= 28.0]
    assert all(v > 0.5 for v in late) and late == sorted(late)
    assert all(s.violations["pitch"] < 1e-3 for s in c.steps if s.t_s < 20.0)
    rows = steps_csv(c).splitlines()
    assert rows[0].endswith(",pitch_violation_deg") and float(rows[-2].split(",")[-1]) > 0.5
    # the real-time iteration: every step has an answer, says when its plan passes the limit,
    # and flies the boat as the re-plans to tolerance do
    r = run_closed_loop(sc, "rti", plan=plan)
    assert r.status == "converged" and r.fallbacks == 0
    assert all(s.violations["pitch"] < 1e-3 for s in r.steps if s.t_s < 20.0)
    assert max(s.violations["pitch"] for s in r.steps if s.t_s >= 20.0) > 0.1
    closed, full = r.metrics["closed_loop"], c.metrics["closed_loop"]
    assert closed.max_pitch_window_deg == pytest.approx(full.max_pitch_window_deg, abs=0.5)
    assert closed.rms_roll_after_5s_window_deg == pytest.approx(
        full.rms_roll_after_5s_window_deg, rel=0.1)


@pytest.mark.slow
def test_with_the_delay_a_re_plan_governs_from_the_end_of_its_interval(monkeypatch):
    """With the delay (the default), the interval a re-plan is computed in runs the plan in
    force: a re-plan never changes its own interval's commands (but for a valve failing then,
    whose command is what it delivers), the first interval runs the open-loop plan, and without
    delay the re-plans do change them. Either way the closed loop beats the open-loop plan."""
    from subopt.closedloop import controller as ctl
    sc = load_scenario(SCENARIOS / "mpc" / "bottle_failure.yaml")
    plan = solve(sc, quiet=True)
    i = plan.control_names.index("MBT3.blow")
    changed = {}
    real = ctl.Controller.step

    def step(self, t, x, faults, held):
        k = int(round(t / self.h))
        before = self.Z[k].copy()
        out = real(self, t, x, faults, held)
        keep = np.arange(len(before)) != i
        changed.setdefault(self.held_intervals, []).append(
            float(np.max(np.abs(self.Z[k] - before)[keep])))
        return out
    monkeypatch.setattr(ctl.Controller, "step", step)
    runs = {d: run_closed_loop(dataclasses.replace(sc, mpc=dataclasses.replace(sc.mpc, delay=d)),
                               "full", plan=plan) for d in ("none", "interval")}
    assert all(c.status == "converged" and c.late == 0 for c in runs.values())
    assert max(changed[1]) == 0.0 and max(changed[0]) > 1e-3
    np.testing.assert_array_equal(runs["interval"].applied[0], plan.Z[0])
    for c in runs.values():
        m = c.metrics
        assert m["closed_loop"].rms_roll_after_5s_window_deg < \
            m["open_loop"].rms_roll_after_5s_window_deg
