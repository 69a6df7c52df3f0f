"""Sweeps (``subopt sweep``): the sweep file and its cases, the build a worker reuses, the
jobs' physics, and the engine on Dask: local workers, an external scheduler, a worker killed
in the middle, and ``--resume`` after an interruption."""
from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from subopt.model import QUASI_STATIC_AIR, build_model
from subopt.scenario import Schedule, load_scenario
from subopt.simulate import simulate
from subopt.sweep import jobs
from subopt.sweep.engine import run_sweep
from subopt.sweep.spec import load_sweep
from subopt.sweep.store import deterministic

from .conftest import SCENARIOS, assert_refused_in_one_line

RISE = SCENARIOS / "emergency_rise.yaml"
BIN = Path(sys.executable).parent


def sweep_file(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    p = tmp_path / name
    p.write_text(f"scenario: {RISE}\n" + text)
    return p


def refused(path: Path, key: str, message: str) -> None:
    assert_refused_in_one_line(path, key, message, load=load_sweep)


# -- the sweep file -----------------------------------------------------------------------------

SMALL = """name: small
job: [evaluate, solve]
samples: 3
seed: 4
vary:
  vessel.scaled_coefficients.K_vw: {normal: {mean: 0.0, std: 0.05}}
  motion.initial.speed_mps: [1.8, 2.2]
faults:
  - none
  - {tank: MBT3, valve: blow, fails: shut, at_s: 0.0}
"""


def test_cases_are_samples_crossed_with_grid_faults_and_jobs(tmp_path):
    sw = load_sweep(sweep_file(tmp_path, SMALL))
    cases = sw.cases()
    assert len(cases) == 3 * 2 * 2 * 2
    assert [c.id for c in cases] == list(range(24))
    assert [c.job for c in cases[:4]] == ["evaluate", "solve"] * 2
    assert [c.fault_text for c in cases[:4:2]] == ["none", "MBT3.blow shut at 0 s"]
    # the same seed gives the same cases and keys; the keys differ between cases
    again = load_sweep(sweep_file(tmp_path, SMALL, "t.yaml")).cases()
    assert [(c.values, c.key) for c in again] == [(c.values, c.key) for c in cases]
    assert len({c.key for c in cases}) == len(cases)
    # the random draws are the seeded normal's: mean and spread near 0 and 0.05 for many
    big = load_sweep(sweep_file(tmp_path, SMALL.replace("samples: 3", "samples: 2000"),
                                "u.yaml")).cases()
    k = np.array([c.values["vessel.scaled_coefficients.K_vw"] for c in big[::8]])
    assert abs(k.mean()) < 0.005 and abs(k.std() - 0.05) < 0.005


def test_a_case_scenario_holds_its_values_and_its_fault(tmp_path):
    sw = load_sweep(sweep_file(tmp_path, SMALL))
    c = sw.cases()[2]
    sc = sw.scenario(c)
    assert sc.vessel.hydro.coefficients["K_vw"] == c.values["vessel.scaled_coefficients.K_vw"]
    assert sc.motion.speed == c.values["motion.initial.speed_mps"]
    assert [f.control for f in sc.plant.faults] == ["MBT3.blow"]
    assert sc.model_parameters == ("K_vw", QUASI_STATIC_AIR)
    base = load_scenario(RISE)   # the rest is the base scenario's
    assert sc.tanks == base.tanks and sc.optimisation == base.optimisation


@pytest.mark.parametrize("text, key, message", [
    ("job: solve\nvary:\n  motion.initial.depht_m: [90.0]\n", "vary.motion.initial.depht_m",
     "did you mean 'depth_m'"),
    ("job: solve\nvary:\n  motion.initial.depth_m: [-5.0]\n", "vary.motion.initial.depth_m",
     "motion.initial.depth_m"),
    ("job: solve\nvary:\n  vessel.scaled_coefficients.K_vx: [0.1]\n",
     "vary.vessel.scaled_coefficients.K_vx", "K_vx"),
    ("job: solve\nvary:\n  motion.initial.depth_m: {gauss: [1, 2]}\n", "vary.motion.initial.depth_m",
     "expected one distribution"),
    ("job: solve\nsamples: 50\nvary:\n  motion.initial.depth_m: {normal: {mean: 20, std: 10}}\n",
     "vary.motion.initial.depth_m", "a draw of normal [20.0, 10.0]"),
    ("job: solve\nsamples: 4\nvary:\n  motion.initial.depth_m: {uniform: [110, 90]}\n",
     "vary.motion.initial.depth_m.uniform", "low < high"),
    ("job: solve\nvary:\n  motion.initial.depth_m: {uniform: [90, 110]}\n", "samples",
     "need a number of samples"),
    ("job: solve\nsamples: 3\nvary:\n  motion.initial.depth_m: [90]\n", "samples",
     "no value is random"),
    ("job: solve\nvary:\n  optimisation.valves.MBT3.blow: [[0.0, 1.0], 0.5]\n",
     "vary.optimisation.valves.MBT3.blow", "not both"),
    ("job: solve\nvary:\n  optimisation.valves.MBT3.blow: [[0.0, 1.5]]\n",
     "vary.optimisation.valves.MBT3.blow", "the scenario refuses"),
    ("job: solv\n", "job", "did you mean 'solve'"),
    ("job: [solve, solve]\n", "job[1]", "listed twice"),
    ("job: solve\nplan: nominal\n", "plan", "only evaluate and mpc apply a plan"),
    ("job: evaluate\nplan: nowhere\n", "plan", "a results folder of subopt solve"),
    ("job: simulate\nfaults:\n  - {tank: MBT9, valve: blow, fails: shut}\n", "faults[0].tank",
     "no tank named 'MBT9'"),
    ("job: simulate\nsampels: 3\n", "sampels", "did you mean 'samples'"),
])
def test_a_bad_sweep_is_refused_in_one_line(tmp_path, text, key, message):
    refused(sweep_file(tmp_path, text), key, message)


def test_a_base_the_re_plan_cannot_take_is_refused(tmp_path):
    robust = sweep_file(tmp_path, "job: solve\n", "r.yaml")
    robust.write_text(robust.read_text().replace(str(RISE), str(SCENARIOS / "robust_rise.yaml")))
    refused(robust, "job", "without optimisation.robust")
    whole = tmp_path / "whole.yaml"
    whole.write_text(RISE.read_text().replace("vessel: vessels/", f"vessel: {SCENARIOS}/vessels/")
                     .replace("after_horizon: simulate", "after_horizon: constrain"))
    p = tmp_path / "w.yaml"
    p.write_text(f"scenario: {whole}\njob: [evaluate, mpc]\n")
    refused(p, "job", "after_horizon: simulate")


def test_a_bad_sweep_exits_2_with_one_line(tmp_path):
    p = sweep_file(tmp_path, "job: solve\nvary:\n  motion.initial.depth_m: [-5.0]\n")
    r = subprocess.run([str(BIN / "subopt"), "sweep", str(p), "-o", str(tmp_path / "out")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and str(p) in r.stderr
    assert not (tmp_path / "out").exists()


def test_check_counts_the_cases_and_writes_nothing(tmp_path):
    p = sweep_file(tmp_path, SMALL)
    r = subprocess.run([str(BIN / "subopt"), "sweep", str(p), "--check", "-o",
                        str(tmp_path / "out")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert ("24 cases (3 samples x 2 grid points x 2 fault entries x 2 jobs)" in r.stdout
            and "model inputs: K_vw" in r.stdout)
    assert not (tmp_path / "out").exists()


def test_a_sweep_file_given_as_a_scenario_is_named_as_one():
    p = SCENARIOS / "sweeps" / "depth_speed.yaml"
    r = subprocess.run([str(BIN / "subopt"), "solve", str(p)], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip() == (f"error: {p}: a sweep file, not a scenario: expected subopt "
                                f"sweep {p}")


@pytest.mark.parametrize("name", ["sweeps/depth_speed", str(SCENARIOS / "sweeps" /
                                                             "uncertainty.yaml")])
def test_check_takes_a_sweep_file_by_path_or_by_name(name):
    """`subopt check` takes every kind of file subopt reads: a sweep, by its path or by a
    shipped sweep's name, as `subopt sweep` does."""
    r = subprocess.run([str(BIN / "subopt"), "check", name], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"{name}: ok: a sweep: sweep '") and " cases " in r.stdout


def test_the_shipped_sweeps_load():
    for name in ("uncertainty", "depth_speed"):
        sw = load_sweep(f"sweeps/{name}")
        assert sw.cases() and sw.name == name
    assert len(load_sweep("sweeps/uncertainty").cases()) == 128   # 64 cases x (evaluate, solve)
    assert len(load_sweep("sweeps/depth_speed").cases()) == 9


# -- one build, many cases -------------------------------------------------------------------

def test_a_coefficient_as_input_is_the_same_model():
    """K_vw and the shut tanks' air as inputs at their values: the same derivatives, and the
    same run, as the model with them as numbers."""
    sc = dataclasses.replace(load_scenario(SCENARIOS / "roll_instability.yaml"))
    sp = dataclasses.replace(sc, model_parameters=("K_vw", "M_w", QUASI_STATIC_AIR))
    m0, m1 = build_model(sc), build_model(sp)
    assert m1.w.numel() == m0.w.numel() + 2 + len(m1.quasi_static)
    f0 = ca.Function("f", [m0.x, m0.u, m0.w], [m0.ode])
    f1 = ca.Function("f", [m1.x, m1.u, m1.w], [m1.ode])
    rng = np.random.default_rng(0)
    for _ in range(3):
        x = m0.x0 * (1 + 0.01 * rng.standard_normal(m0.x0.size))
        u = rng.uniform(0, 1, m0.u.numel())
        d = np.array(f0(x, u, [s(3.0) for s in m0.inputs]) - f1(x, u, [s(3.0) for s in m1.inputs]))
        assert np.max(np.abs(d)) == 0.0
    r0, r1 = simulate(sc), simulate(sp)
    assert r0.t[-1] == pytest.approx(r1.t[-1], abs=1e-6)   # the stop event, located
    assert np.max(np.abs(r0["roll_deg"] - r1["roll_deg"])) < 1e-9


def test_what_a_case_may_change_and_keep_the_equations():
    """The start, the actuators, the coefficients taken as inputs and the pitch limit's value
    keep the NLP; a coefficient that is a number, a tank, the horizon, a limit that was not
    set or the stop depth do not. The horizon and the limits are not the model's."""
    from subopt.model import same_equations
    from subopt.ocp.problem import same_problem
    base = dataclasses.replace(load_scenario(RISE), model_parameters=("K_vw", QUASI_STATIC_AIR))
    hydro = base.vessel.hydro

    def with_coefficient(sc, name, value):
        h = dataclasses.replace(hydro, coefficients={**hydro.coefficients, name: value})
        return dataclasses.replace(sc, vessel=dataclasses.replace(sc.vessel, hydro=h))
    same = [dataclasses.replace(base, motion=dataclasses.replace(base.motion, depth=110.0,
                                                                 speed=1.5)),
            dataclasses.replace(base, actuators=dataclasses.replace(base.actuators,
                                                                    stern_planes=Schedule.constant(-0.2))),
            with_coefficient(base, "K_vw", 0.08),
            dataclasses.replace(base, optimisation=dataclasses.replace(base.optimisation,
                                                                       pitch_max=0.4))]
    other = [with_coefficient(base, "M_w", 0.01),
             dataclasses.replace(base, tanks=(dataclasses.replace(base.tanks[0], volume=60.0),
                                              *base.tanks[1:])),
             dataclasses.replace(base, optimisation=dataclasses.replace(base.optimisation,
                                                                        horizon=25.0)),
             dataclasses.replace(base, optimisation=dataclasses.replace(base.optimisation,
                                                                        roll_max=0.1)),
             dataclasses.replace(base, stop=dataclasses.replace(base.stop, depth=12.0)),
             dataclasses.replace(base, model_parameters=("K_vw",))]
    assert all(same_problem(sc, base) for sc in same)
    assert not any(same_problem(sc, base) for sc in other)
    assert all(same_equations(sc, base) for sc in same + other[2:4])   # the horizon, a limit
    # the start alone, without the shut tanks' air as inputs, changes the equations
    plain = dataclasses.replace(base, model_parameters=("K_vw",))
    deeper = dataclasses.replace(plain, motion=dataclasses.replace(plain.motion, depth=110.0))
    assert not same_equations(deeper, plain)


@pytest.mark.slow
def test_a_reused_build_gives_the_answer_of_a_solve_of_its_own(tmp_path):
    """Solved on the worker's template (its numbers as parameters, from the nominal optimum)
    or by ``subopt solve`` of its own scenario from scratch: one optimum. And the base case
    on the template is the nominal optimum itself."""
    from subopt.ocp.solve import solve
    sw = load_sweep(sweep_file(tmp_path, """job: solve
vary:
  vessel.scaled_coefficients.K_vw: [0.0, 0.06]
  motion.initial.depth_m: [100.0, 106.0]
"""))
    cases = sw.cases()
    nominal = jobs.nominal(sw)
    rows = [jobs.run_case(sw, c)[0] for c in (cases[0], cases[3])]
    assert all(r["reused_build"] and r["status"] == "converged" for r in rows)
    assert rows[0]["objective"] == pytest.approx(nominal.objective, rel=1e-5)
    own = solve(dataclasses.replace(sw.scenario(cases[3]), model_parameters=()), quiet=True)
    assert own.status == "converged"
    assert rows[1]["objective"] == pytest.approx(own.objective, rel=1e-4)
    assert rows[1]["rms_roll_after_5s_window_deg"] == pytest.approx(
        own.metrics.optimal.rms_roll_after_5s_window_deg, abs=0.01)
    assert rows[1]["iterations"] < own.iterations   # from the nominal optimum, one grid


@pytest.mark.slow
def test_a_valve_s_bounds_vary_on_the_same_build(tmp_path):
    """A grid of a valve's bounds (a list-valued key): each case on the worker's NLP, its
    bounds as parameters; the plan keeps within them and is the plan of the case's own solve."""
    from subopt.ocp.solve import solve
    sw = load_sweep(sweep_file(tmp_path, """job: solve
vary:
  optimisation.valves.MBT3.blow: [[0.0, 1.0], [0.0, 0.4]]
"""))
    cases = sw.cases()
    assert cases[1].values["optimisation.valves.MBT3.blow"] == (0.0, 0.4)
    rows = [jobs.run_case(sw, c)[0] for c in cases]
    assert all(r["reused_build"] and r["status"] == "converged" for r in rows)
    assert rows[1]["objective"] > rows[0]["objective"]   # a tighter bound costs
    sc = sw.scenario(cases[1])
    own = solve(dataclasses.replace(sc, model_parameters=()), quiet=True)
    assert own.status == "converged"
    assert rows[1]["objective"] == pytest.approx(own.objective, rel=1e-4)
    assert own.value("MBT3.blow").max() <= 0.4 + 1e-6
    tpl = jobs.template(sw)
    i = [c.name for c in tpl.prob.free].index("MBT3.blow")
    assert np.max(tpl.nlp.core.parameters.value("hi")[i]) == pytest.approx(0.4)   # the last case's


@pytest.mark.slow
def test_a_pitch_limit_varies_on_the_same_build(tmp_path):
    """The pitch limit as the NLP's parameter: a tighter one is held by the plan (at the
    collocation points; the re-simulation between them within 0.1 deg), costs roll, and gives
    the optimum of the case's own solve, its re-simulated pitch too."""
    from subopt.ocp.solve import solve
    sw = load_sweep(sweep_file(tmp_path, """job: solve
vary:
  optimisation.constraints.pitch_max_deg: [25.0, 21.0]
"""))
    rows = [jobs.run_case(sw, c)[0] for c in sw.cases()]
    assert all(r["reused_build"] and r["status"] == "converged" for r in rows), rows
    assert rows[0]["max_pitch_window_deg"] > 22.0              # the 25 deg optimum goes above 21
    assert rows[1]["max_pitch_window_deg"] <= 21.1
    assert rows[1]["objective"] > rows[0]["objective"]
    own = solve(dataclasses.replace(sw.scenario(sw.cases()[1]), model_parameters=()), quiet=True)
    assert own.status == "converged"
    assert rows[1]["objective"] == pytest.approx(own.objective, rel=1e-4)
    assert rows[1]["max_pitch_window_deg"] == pytest.approx(
        own.metrics.optimal.max_pitch_window_deg, abs=0.01)


@pytest.mark.slow
def test_a_shut_blow_valve_gives_no_air_in_every_job(tmp_path):
    """The failed bottle's air stays in it whatever the plan asks: under the nominal plan, in
    the case's own schedules, and in the re-planned case's re-simulation; the re-plan knows it
    and holds that valve at 0."""
    sw = load_sweep(sweep_file(tmp_path, """job: [simulate, evaluate, solve]
faults:
  - {tank: MBT3, valve: blow, fails: shut, at_s: 0.0}
"""))
    for case in sw.cases():
        sc = sw.scenario(case)
        row = jobs.JOBS[case.job](sw, sc, case, None)
        run = row["_run"]
        bottle = run["MBT3.bottle_air_kg"]
        assert np.max(np.abs(bottle - bottle[0])) < 1e-9 * bottle[0], case.job
        assert run["MBT2.bottle_air_kg"][-1] < run["MBT2.bottle_air_kg"][0] - 1.0
    tpl = jobs.template(sw)
    assert tpl.nlp.core.parameters.value("hi")[tpl.prob.free.index(
        next(c for c in tpl.prob.free if c.name == "MBT3.blow"))].max() == 0.0


@pytest.mark.slow
def test_the_nominal_plan_on_the_nominal_case_is_the_solve_s_re_simulation(tmp_path):
    sw = load_sweep(sweep_file(tmp_path, "job: evaluate\n"))
    row = jobs.run_case(sw, sw.cases()[0])[0]
    m = jobs.nominal(sw).metrics.optimal
    for k in jobs.METRICS:
        assert row[k] == pytest.approx(getattr(m, k), rel=1e-6, abs=1e-9), k


# -- the engine ---------------------------------------------------------------------------------

ENGINE = """name: engine
job: [simulate, evaluate]
vary:
  motion.initial.speed_mps: [1.8, 2.0, 2.2]
  vessel.scaled_coefficients.K_vw: [0.0, 0.05]
"""


@pytest.fixture(scope="module")
def two_workers(tmp_path_factory):
    """The engine sweep on a local cluster of two workers: its folder and its run."""
    d = tmp_path_factory.mktemp("sweep")
    p = sweep_file(d, ENGINE)
    run = run_sweep(load_sweep(p), d / "out", workers=2)
    return p, d / "out", run


@pytest.mark.slow
def test_two_local_workers_run_every_case_once(two_workers):
    p, out, run = two_workers
    assert run.workers == 2 and not run.interrupted and run.exit_code == 0
    rows = run.rows
    assert [r["case"] for r in rows] == list(range(12))
    assert len({r["worker"] for r in rows}) == 2       # both took cases
    assert {r["status"] for r in rows} == {"stopped"}   # each rise reaches 10 m
    lines = (out / "cases.jsonl").read_text().splitlines()
    assert len(lines) == 12
    for f in ("cases.csv", "cases.parquet", "summary.md", "sweep.json", "sweep_maps.png",
              "report.html"):
        assert (out / f).is_file(), f
    page = (out / "report.html").read_text()
    assert "Sweep engine" in page and "COMPLETED" in page and "sweep_maps.png" in page
    manifest = json.loads((out / "sweep.json").read_text())
    assert manifest["complete"] and manifest["by_status"] == {"stopped": 12}
    # faster means deeper sooner: at the horizon the faster boat is shallower, case by case
    sim = [r for r in rows if r["job"] == "simulate" and r["vessel.scaled_coefficients.K_vw"] == 0]
    depth = [r["depth_at_horizon_m"] for r in sorted(sim, key=lambda r: r["motion.initial.speed_mps"])]
    assert depth == sorted(depth, reverse=True)


def test_a_local_cluster_s_workers_keep_the_allocator_s_own_thresholds():
    """Dask's default worker environment sets MALLOC_TRIM_THRESHOLD_, which makes glibc map
    and unmap every large numpy temporary anew; a local cluster's workers start without it,
    with Dask's other defaults (one BLAS thread) kept."""
    import os

    from dask import distributed

    from subopt.sweep.engine import client_of
    client, cluster = client_of(distributed, 1, None)
    try:
        env = client.run(lambda: (os.environ.get("MALLOC_TRIM_THRESHOLD_"),
                                  os.environ.get("OPENBLAS_NUM_THREADS")))
    finally:
        client.close()
        cluster.close()
    assert list(env.values()) == [(None, "1")]


@pytest.mark.slow
def test_an_external_scheduler_gives_the_same_table(two_workers, tmp_path):
    """A scheduler and a worker started on 127.0.0.1, used through --scheduler: the same
    cases.csv as the local cluster's, timings and the worker aside."""
    p, out, _ = two_workers
    port = _free_port()
    procs = _cluster(port, workers=1, tmp=tmp_path)
    try:
        r = subprocess.run([str(BIN / "subopt"), "sweep", str(p), "-o", str(tmp_path / "ext"),
                            "--scheduler", f"tcp://127.0.0.1:{port}", "--quiet"],
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr
    finally:
        _stop(procs)
    assert deterministic(tmp_path / "ext" / "cases.csv") == deterministic(out / "cases.csv")


@pytest.mark.slow
def test_a_worker_killed_in_the_middle_loses_no_case(tmp_path):
    """Two workers of an external scheduler; one is killed while cases run: every case is
    still in the table, each once, run again by the other worker."""
    p = sweep_file(tmp_path, ENGINE.replace("[1.8, 2.0, 2.2]", "[1.6, 1.8, 2.0, 2.2, 2.4]"))
    rows, killed_after, victim, code, stderr = run_killing_a_worker(tmp_path, "sweep", p,
                                                                    "cases.jsonl")
    assert sorted(r["case"] for r in rows) == list(range(20)), stderr
    assert {r["status"] for r in rows} == {"stopped"}
    assert killed_after < 20   # the kill came while cases were left
    assert all(not r["worker"].endswith(victim) for r in rows[killed_after + 1:])
    assert code == 0, stderr


def run_killing_a_worker(tmp_path: Path, command: str, file: Path, log: str):
    """``subopt COMMAND FILE`` on two workers of an external scheduler, one of them killed
    once it has finished a row of ``log`` (it holds the next one then): (the log's rows, the
    rows when it was killed, its name's end, the exit code, stderr)."""
    port = _free_port()
    procs = _cluster(port, workers=2, tmp=tmp_path)
    out = tmp_path / "out"
    try:
        cmd = subprocess.Popen([str(BIN / "subopt"), command, str(file), "-o", str(out),
                                "--scheduler", f"tcp://127.0.0.1:{port}", "--quiet"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        victim = f":{procs[1].pid}"
        _wait_for_rows(out / log, 1, cmd, worker=victim)
        procs[1].kill()
        killed_after = len((out / log).read_text().splitlines())
        _, stderr = cmd.communicate(timeout=600)
    finally:
        _stop(procs)
    rows = [json.loads(line) for line in (out / log).read_text().splitlines()]
    return rows, killed_after, victim, cmd.returncode, stderr


@pytest.mark.slow
def test_resume_after_an_interruption_runs_only_the_rest(tmp_path):
    p = sweep_file(tmp_path, ENGINE.replace("job: [simulate, evaluate]", "job: simulate")
                   .replace("[1.8, 2.0, 2.2]", "[1.6, 1.7, 1.8, 1.9, 2.0, 2.1, 2.2, 2.3]"))
    out = tmp_path / "out"
    cmd = [str(BIN / "subopt"), "sweep", str(p), "-o", str(out), "--workers", "1", "--quiet"]
    first = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_rows(out / "cases.jsonl", 3, first)
    first.send_signal(signal.SIGINT)
    _, err = first.communicate(timeout=120)
    assert first.returncode == 130, err
    kept = [json.loads(x) for x in (out / "cases.jsonl").read_text().splitlines()]
    assert 3 <= len(kept) < 16
    assert not json.loads((out / "sweep.json").read_text())["complete"]
    # again without --resume: refused, nothing lost
    again = subprocess.run(cmd, capture_output=True, text=True)
    assert again.returncode == 2 and "--resume" in again.stderr
    r = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    rows = [json.loads(x) for x in (out / "cases.jsonl").read_text().splitlines()]
    assert sorted(x["case"] for x in rows) == list(range(16))   # the kept ones not run again
    assert rows[:len(kept)] == kept
    assert f"{len(kept)} were already there" in r.stdout
    assert json.loads((out / "sweep.json").read_text())["complete"]


def _free_port() -> int:
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _cluster(port: int, workers: int, tmp: Path) -> list[subprocess.Popen]:
    """``dask scheduler`` and ``dask worker`` processes on 127.0.0.1 (the workers without a
    nanny: a killed one stays dead)."""
    env = dict(os.environ, SUBOPT_CACHE_DIR=os.environ.get("SUBOPT_CACHE_DIR", ""))
    env = {k: v for k, v in env.items() if v != ""}
    log = open(tmp / "dask.log", "w")
    dask = str(BIN / "dask")
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], stdout=log, stderr=log, env=env)]
    _wait_port(port)
    for _ in range(workers):
        procs.append(subprocess.Popen([dask, "worker", f"tcp://127.0.0.1:{port}", "--nthreads",
                                       "1", "--no-nanny", "--host", "127.0.0.1",
                                       "--no-dashboard"], stdout=log, stderr=log, env=env,
                                      cwd=tmp))
    _wait_workers(port, workers)
    return procs


def _wait_port(port: int, timeout: float = 60.0) -> None:
    import socket
    t0 = time.time()
    while time.time() - t0 < timeout:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise TimeoutError(f"no scheduler on port {port}")


def _wait_workers(port: int, n: int) -> None:
    from dask.distributed import Client
    with Client(f"tcp://127.0.0.1:{port}", timeout="30s") as c:
        c.wait_for_workers(n, timeout=60)


def _wait_for_rows(path: Path, n: int, proc: subprocess.Popen, timeout: float = 300.0,
                   worker: str = "") -> None:
    """Until ``path`` holds ``n`` rows (by a worker whose name ends with ``worker``)."""
    t0 = time.time()
    while time.time() - t0 < timeout:
        if path.is_file():
            lines = [x for x in path.read_text().splitlines() if x.endswith("}")]
            mine = [x for x in lines if json.loads(x)["worker"].endswith(worker)]
            if len(mine) >= n:
                return
        if proc.poll() is not None:
            raise AssertionError(f"the sweep ended before {n} cases: {proc.stderr.read()}")
        time.sleep(0.1)
    raise TimeoutError(f"fewer than {n} rows in {path}")


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in reversed(procs):
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()


@pytest.mark.slow
def test_compare_and_mpc_rows_carry_each_run(tmp_path):
    """compare's row holds its three runs, blow+vent's as the row's own metrics; mpc's the
    closed loop's, the open-loop plan's beside it; on the nominal boat the closed loop is the
    plan (the model is the plant)."""
    sw = load_sweep(sweep_file(tmp_path, "job: [compare, mpc]\n"))
    rows = {c.job: jobs.run_case(sw, c)[0] for c in sw.cases()}
    cmp, mpc = rows["compare"], rows["mpc"]
    assert cmp["status"] == "converged" and mpc["status"] == "converged", (cmp, mpc)
    assert cmp["rms_roll_after_5s_window_deg"] == cmp["blow_vent.rms_roll_after_5s_window_deg"]
    assert cmp["standard.rms_roll_after_5s_window_deg"] > 5 * cmp["blow_vent.rms_roll_after_5s_window_deg"]
    assert cmp["blow_only.rms_roll_after_5s_window_deg"] >= cmp["blow_vent.rms_roll_after_5s_window_deg"] - 0.02
    assert mpc["rms_roll_after_5s_window_deg"] == pytest.approx(
        mpc["open_loop.rms_roll_after_5s_window_deg"], abs=0.02)


@pytest.mark.slow
def test_a_plan_from_a_folder_is_the_plan_evaluated(tmp_path):
    """evaluate with plan: FOLDER applies that folder's controls.csv: the nominal optimum's,
    written there, gives the nominal's own metrics; the scenario's schedules as a 'plan'
    give the standard run's."""
    from subopt.files import controls_csv, write_atomic
    sw0 = load_sweep(sweep_file(tmp_path, "job: evaluate\n"))
    res = jobs.nominal(sw0)
    folder = tmp_path / "plan"
    folder.mkdir()
    write_atomic(folder / "controls.csv", controls_csv(res.t_grid, res.Z, res.control_names))
    sw = load_sweep(sweep_file(tmp_path, f"job: evaluate\nplan: {folder}\n", "f.yaml"))
    from subopt.sweep.engine import _plan
    row = jobs.run_case(sw, sw.cases()[0], _plan(sw))[0]
    assert row["rms_roll_after_5s_window_deg"] == pytest.approx(
        res.metrics.optimal.rms_roll_after_5s_window_deg, rel=1e-6)
    half = np.full_like(res.Z, 0.5)   # tanks 2-5 blown at 0.5, vents shut: scenario 1
    half[:, [i for i, n in enumerate(res.control_names) if n.endswith(".vent")]] = 0.0
    write_atomic(folder / "controls.csv", controls_csv(res.t_grid, half, res.control_names))
    row = jobs.run_case(sw, sw.cases()[0], _plan(sw))[0]
    assert row["rms_roll_after_5s_window_deg"] == pytest.approx(
        res.metrics.standard.rms_roll_after_5s_window_deg, rel=1e-6)


def test_the_summary_counts_and_compares_case_by_case(tmp_path):
    """summary.md from rows alone: counts by status, percentiles over the measured cases
    only, the pitch limit count, and re-planning paired by case."""
    from subopt.sweep.summary import markdown, summarise
    sw = load_sweep(sweep_file(tmp_path, """job: [evaluate, solve]
vary:
  motion.initial.speed_mps: [1.8, 2.0, 2.2]
"""))
    cases = sw.cases()
    rows = []
    for c in cases:
        v = c.values["motion.initial.speed_mps"]
        rms = (1.0 if c.job == "evaluate" else 0.5) * v
        rows.append({"case": c.id, "job": c.job, **c.values, "fault": "none",
                     "status": "stopped" if c.job == "evaluate" else "converged",
                     "rms_roll_after_5s_window_deg": rms, "max_pitch_window_deg": 20.0 + v,
                     "max_abs_roll_window_deg": rms, "pitch_limit_met": True, "message": ""})
    rows[-1].update(status="infeasible", rms_roll_after_5s_window_deg=99.0)   # not counted
    s = summarise(sw, rows, len(cases))
    assert s["counts"] == {"evaluate": {"stopped": 3}, "solve": {"converged": 2, "infeasible": 1}}
    p = s["jobs"]["solve"]["percentiles"]["rms_roll_after_5s_window_deg"]
    assert p["n"] == 2 and p["max"] == pytest.approx(1.0)
    rp = s["replanning"]["rms_roll_after_5s_window_deg"]
    assert rp["n"] == 2 and rp["improved"] == 2 and rp["median_change"] == pytest.approx(-0.95)
    text = markdown(sw, rows, cases)
    assert "| solve | infeasible | 1 |" in text and "What re-planning buys" in text
    assert "case 5 (solve, speed_mps=2.2): infeasible" in text


def _grid_rows(sw):
    rows = []
    for c in sw.cases():
        v = c.values
        rows.append({"case": c.id, "job": c.job, **v, "fault": "none", "status": "stopped",
                     "rms_roll_after_5s_window_deg": v["motion.initial.speed_mps"],
                     "max_pitch_window_deg": 20.0 + v["motion.initial.depth_m"] / 100,
                     "max_pitch_deg": 25.0, "max_abs_roll_window_deg": 1.0, "message": ""})
    return rows


def test_a_grid_is_drawn_as_maps_and_a_monte_carlo_as_distributions(tmp_path):
    """A grid of two numbers (depth x speed) is drawn as a map of each metric over its axes,
    each cell labelled with its case's value; samples keep their histograms."""
    from subopt.sweep import figures
    grid = load_sweep(sweep_file(tmp_path, """job: simulate
vary:
  motion.initial.depth_m: [80.0, 100.0, 120.0]
  motion.initial.speed_mps: [1.5, 2.0]
"""))
    figs = figures.figures(grid, _grid_rows(grid), tmp_path)
    assert "sweep_maps" in figs and "sweep_metrics" not in figs
    ax = figs["sweep_maps"].axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["80", "100", "120"]
    assert {t.get_text() for t in ax.texts} == {"1.5", "2"}   # RMS roll = speed, per cell
    mc = load_sweep(sweep_file(tmp_path, """job: simulate
samples: 4
vary:
  motion.initial.speed_mps: {uniform: [1.5, 2.5]}
"""))
    rows = [dict(r, **{"motion.initial.speed_mps": 1.5 + 0.2 * r["case"]})
            for r in _grid_rows_of(mc)]
    figs = figures.figures(mc, rows, tmp_path)
    assert "sweep_metrics" in figs and "sweep_maps" not in figs


def _grid_rows_of(sw):
    return [{"case": c.id, "job": c.job, **c.values, "fault": "none", "status": "stopped",
             "rms_roll_after_5s_window_deg": 1.0, "max_pitch_window_deg": 20.0,
             "max_pitch_deg": 25.0, "max_abs_roll_window_deg": 1.0, "message": ""}
            for c in sw.cases()]


def test_the_time_left_comes_from_the_cases_own_times():
    """A worker's first case carries its setup (the nominal solve, the template): the time
    left counts only the cases' own time, spread over the workers."""
    from subopt.progress import QUIET
    from subopt.sweep.engine import Progress
    p = Progress(QUIET, total=10, skipped=0, workers=2)
    assert p.left() is None
    p.finished({"status": "converged", "wall_s": 30.0, "setup_s": 28.0})   # 2 s of its own
    p.finished({"status": "converged", "wall_s": 2.0, "setup_s": 0.0})
    assert p.left() == pytest.approx(8 * 2.0 / 2)


@pytest.mark.slow
def test_kept_trajectories_are_each_case_s_run(tmp_path):
    p = sweep_file(tmp_path, "job: simulate\nvary:\n  motion.initial.depth_m: [95.0, 105.0]\n")
    run = run_sweep(load_sweep(p), tmp_path / "out", workers=1, keep_trajectories=True)
    assert run.exit_code == 0
    for r in run.rows:
        t = np.loadtxt(tmp_path / "out" / "trajectories" / f"case_{r['case']}.csv",
                       delimiter=",", skiprows=1)
        assert t[0, 3] == pytest.approx(r["motion.initial.depth_m"])   # t, roll, pitch, depth
        assert t[-1, 3] == pytest.approx(10.0, abs=1e-3) and t[-1, 0] == pytest.approx(
            r["time_to_stop_depth_s"])
    assert (tmp_path / "out" / "sweep_trajectories.png").is_file()
