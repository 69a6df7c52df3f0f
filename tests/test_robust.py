"""A robust plan: one valve schedule for several boats (``optimisation.robust``).

The physics asserted: with the nominal boat alone it is the nominal optimum; a fault that acts
after the horizon leaves its case the nominal one in the NLP; mirror-image faults on a boat
without propeller torque give a mirror-image plan and mirror-image rolls, in one NLP and case
by case (the decomposed solve's other checks: test_decomposed.py); and on the shipped
scenario the plan does what it is for (a lower worst case, a bounded cost on the nominal boat),
with every case's NLP trajectory confirmed by its re-simulation.
"""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from subopt.ocp.solve import solve
from subopt.output import save
from subopt.scenario import load_scenario
from subopt.scenario.settings import Fault, Plant, Robust, RobustCase

from .conftest import SCENARIOS, assert_refused_in_one_line


def robust(sc, cases, combine="mean", **changes):
    """The scenario's optimisation with a robust section of ``cases`` (equal weights; by
    default solved in one NLP)."""
    changes.setdefault("method", "monolithic")
    rb = Robust(tuple(cases), combine, tuple([1.0 / len(cases)] * len(cases)), **changes)
    return dataclasses.replace(sc.optimisation, robust=rb)


def fault_case(tank, valve, fails, at=0.0):
    return RobustCase(f"{tank}.{valve} {fails} at {at:g} s",
                      Plant(faults=(Fault(tank, valve, fails, at),)))


@pytest.fixture(scope="module")
def rise():
    return load_scenario(SCENARIOS / "emergency_rise.yaml")


def test_the_nominal_boat_alone_gives_the_nominal_optimum(rise):
    res = solve(rise, robust(rise, [RobustCase("nominal")]), quiet=True)
    nominal = res.robust.nominal
    assert res.status == nominal.status == "converged"
    assert res.objective == pytest.approx(nominal.objective, rel=1e-7)
    # to the solver's tolerance: the last intervals barely change the objective (1.5e-4 there)
    np.testing.assert_allclose(res.Z, nominal.Z, atol=1e-3)
    case = res.robust.cases[0]
    assert case.robust_metrics.rms_roll_after_5s_window_deg == pytest.approx(
        case.nominal_metrics.rms_roll_after_5s_window_deg, abs=1e-3)


def test_a_fault_after_the_horizon_leaves_its_case_nominal_in_the_nlp(rise):
    late = fault_case("MBT3", "blow", "shut", at=33.0)   # after the 30 s horizon, before 10 m
    res = solve(rise, robust(rise, [RobustCase("nominal"), late]), quiet=True)
    assert res.status == "converged"
    nlp, sol = res.nlp, res.iterate
    np.testing.assert_allclose(nlp.states(sol, 1), nlp.states(sol, 0), rtol=0, atol=1e-9)
    assert res.objective == pytest.approx(res.robust.nominal.objective, rel=1e-6)
    a, b = res.robust.cases
    # the re-simulation applies it at 33 s: the same rise until then, not after
    assert a.robust_metrics.max_abs_roll_window_deg == pytest.approx(
        b.robust_metrics.max_abs_roll_window_deg, abs=1e-9)
    roll_at = lambda run, t: float(np.interp(t, run.t, run["roll_deg"]))  # noqa: E731
    assert roll_at(a.robust_plan, 32.9) == pytest.approx(roll_at(b.robust_plan, 32.9), abs=1e-6)
    valve_at = lambda run, t: float(np.interp(t, run.t, run["MBT3.blow"]))  # noqa: E731
    assert valve_at(a.robust_plan, 35.0) == 0.5 and valve_at(b.robust_plan, 35.0) == 0.0


@pytest.mark.parametrize("method, combine", [("monolithic", "mean"), ("decomposed", "worst")])
def test_mirror_image_faults_give_a_mirror_image_plan(rise, method, combine):
    v = rise.vessel
    calm = dataclasses.replace(rise, vessel=dataclasses.replace(
        v, propeller=dataclasses.replace(v.propeller, handedness="none")))
    # MBT2 / MBT3: forward port / starboard; MBT4 / MBT5: aft port / starboard
    cases = [fault_case("MBT2", "blow", "shut"), fault_case("MBT3", "blow", "shut")]
    res = solve(calm, robust(calm, cases, combine, method=method), quiet=True)
    assert res.status == "converged"
    assert (res.robust.decomposition is not None) == (method == "decomposed")
    col = {n: res.Z[:, i] for i, n in enumerate(res.control_names)}
    for port, starboard in (("MBT2", "MBT3"), ("MBT4", "MBT5")):
        for valve in ("blow", "vent"):
            np.testing.assert_allclose(col[f"{port}.{valve}"], col[f"{starboard}.{valve}"],
                                       atol=2e-4)
    a, b = res.robust.cases
    assert np.max(np.abs(a.robust_plan["roll_deg"])) > 0.5   # each case rolls ...
    n = min(len(a.robust_plan.t), len(b.robust_plan.t))
    np.testing.assert_allclose(a.robust_plan["roll_deg"][:n], -b.robust_plan["roll_deg"][:n],
                               atol=5e-3)                     # ... to its own side


@pytest.mark.slow
def test_the_shipped_robust_rise_lowers_the_worst_case_at_a_bounded_nominal_cost(tmp_path):
    sc = load_scenario("robust_rise")
    res = solve(sc, quiet=True)
    assert res.status == "converged", res.inconsistency
    rb = res.robust
    rms = "rms_roll_after_5s_window_deg"
    assert rb.worst(rms) < rb.worst(rms, "nominal")
    nominal = next(c for c in rb.cases if c.name == "nominal")
    assert getattr(nominal.robust_metrics, rms) <= 1.25 * getattr(rb.nominal.metrics.optimal, rms)
    # the nominal case's objective sits on its bound, (1 + 0.25) times the nominal optimum's
    assert nominal.objective <= 1.25 * rb.nominal.objective * (1 + 1e-6)
    for c in rb.cases:   # every case within the pitch limit on the horizon, as the NLP has it
        assert c.robust_metrics.max_pitch_window_deg <= 25.0 + 0.05
        assert c.gap.max_abs_roll_deg < 0.5
    folder = tmp_path / "out"
    save(res, folder, plots=False)
    summary = json.loads((folder / "summary.json").read_text())
    cases = summary["robust"]["cases"]
    solved = summary["robust"]["decomposition"]   # 4 cases: case by case (method auto)
    assert solved["method"] == "decomposed" and solved["status"] == "converged"
    assert solved["outer_iterations"] == len(solved["history"]) >= 2
    assert solved["history"][-1]["primal"] < 1e-8 and solved["history"][-1]["dual"] < 1e-8
    assert [c["case"] for c in cases] == [c.name for c in sc.optimisation.robust.cases]
    assert set(cases[0]["robust_plan"]) >= {"max_abs_roll_window_deg", rms, "max_pitch_deg",
                                             "time_to_stop_depth_s"}
    assert (folder / "robust_cases.csv").read_text().count("\n") == 1 + 2 * len(cases)
    import csv
    rows = [r for r in csv.DictReader((folder / "robust_cases.csv").open()) if r["plan"] == "robust"]
    assert [int(r["rank"]) for r in rows] == list(range(1, len(cases) + 1))   # worst first
    worst_first = [float(r[rms]) for r in rows]
    assert worst_first == sorted(worst_first, reverse=True)
    assert len(list(folder.glob("case*/robust_plan.csv"))) == len(cases)


def scenario_with(tmp_path, robust_text: str):
    text = (SCENARIOS / "robust_rise.yaml").read_text().split("  robust:")[0] + robust_text
    p = tmp_path / "s.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, key, message", [
    ("  robust:\n    cases: []\n", "optimisation.robust.cases", "expected a list of cases"),
    ("  robust:\n    cases: [nominal, 3]\n", "optimisation.robust.cases[1]",
     "expected 'nominal', 'single_faults' or a mapping"),
    ("  robust:\n    cases: [nominal, nominal]\n", "optimisation.robust.cases[1]",
     "a second case named 'nominal'"),
    ("  robust:\n    cases: [nominal, {faults: [{tank: MBT9, valve: blow, fails: shut}]}]\n",
     "optimisation.robust.cases[1].faults[0].tank", "no tank named 'MBT9'"),
    ("  robust:\n    cases: [nominal, {fault: []}]\n", "optimisation.robust.cases[1].fault",
     "faults"),
    ("  robust:\n    cases: [nominal, {vessel: {scaled_coefficients: {K_xx: 1}}}]\n",
     "optimisation.robust.cases[1].vessel.scaled_coefficients.K_xx", "unknown coefficient"),
    ("  robust:\n    cases: [nominal, nominal2]\n", "optimisation.robust.cases[1]",
     "expected 'nominal', 'single_faults' or a mapping"),
    ("  robust:\n    cases: [nominal]\n    weights: [1, 2]\n", "optimisation.robust.weights",
     "expected 1 weights"),
    ("  robust:\n    cases: [nominal]\n    combine: worst\n    weights: [1]\n",
     "optimisation.robust.weights", "expected no weights"),
    ("  robust:\n    cases: [{faults: [{tank: MBT3, valve: blow, fails: shut}]}]\n"
     "    nominal_regret_max: 0.25\n", "optimisation.robust.nominal_regret_max",
     "needs a 'nominal' case"),
    ("  robust:\n    cases: [nominal]\n    combine: best\n", "optimisation.robust.combine",
     "expected one of 'mean', 'worst'"),
])
def test_bad_robust_keys_are_refused_in_one_line(tmp_path, text, key, message):
    assert_refused_in_one_line(scenario_with(tmp_path, text), key, message)


def test_cases_are_named_by_what_they_change(tmp_path):
    sc = load_scenario(SCENARIOS / "robust_rise.yaml")
    assert [c.name for c in sc.optimisation.robust.cases] == [
        "nominal", "MBT3.blow shut at 0 s", "MBT4.vent stuck at 0 s",
        "vessel.scaled_coefficients.K_vw=0.1"]
    k_vw = sc.optimisation.robust.cases[3].boat.vessel.hydro.coefficients["K_vw"]
    assert k_vw == 0.1 and sc.vessel.hydro.coefficients["K_vw"] != 0.1


def _with_cases(tmp_path, cases: str, extra: str = ""):
    """robust_rise with these ``cases`` by their worst, ``extra`` optimisation keys first."""
    p = scenario_with(tmp_path, f"  robust:\n    cases: {cases}\n    combine: worst\n")
    p.write_text(p.read_text().replace("optimisation:\n", f"optimisation:\n{extra}"))
    return p


def test_single_faults_are_every_free_valve_failing_each_way(tmp_path):
    """`single_faults` expands to the set a safety case asks about: each free valve shut, open
    and stuck from 0 s (8 free valves: 24 cases, with the nominal 25), named by what each
    changes; at a list of times, that many sets; with the vents held shut (controls blow),
    only the blow valves fail."""
    sc = load_scenario(_with_cases(tmp_path, "[nominal, single_faults]"))
    cases = sc.optimisation.robust.cases
    assert len(cases) == 25 and cases[0].name == "nominal"
    free = [c for t, kinds in sc.optimisation.valves.items() for c in (f"{t}.blow", f"{t}.vent")]
    assert {(c.boat.faults[0].control, c.boat.faults[0].fails) for c in cases[1:]} == {
        (v, f) for v in free for f in ("shut", "open", "stuck")}
    assert all(len(c.boat.faults) == 1 and c.name == f"{c.boat.faults[0].control} "
               f"{c.boat.faults[0].fails} at 0 s" for c in cases[1:])
    two = load_scenario(_with_cases(tmp_path, "[nominal, {single_faults: {at_s: [0.0, 10.0]}}]"))
    assert len(two.optimisation.robust.cases) == 49
    assert two.optimisation.robust.cases[-1].name == "MBT5.vent stuck at 10 s"
    blow = load_scenario(_with_cases(tmp_path, "[single_faults]", "  controls: blow\n"))
    assert len(blow.optimisation.robust.cases) == 12


def test_check_says_how_many_cases_single_faults_makes(tmp_path):
    import subprocess
    import sys
    r = subprocess.run([sys.executable, "-m", "subopt", "check",
                        str(_with_cases(tmp_path, "[nominal, single_faults]"))],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "one plan for 25 cases by their worst (nominal; MBT2.blow shut at 0 s;" in r.stdout
    assert "... 20 more; MBT5.vent stuck at 0 s)" in r.stdout


@pytest.mark.parametrize("cases, key, message", [
    ("[{single_faults: {at_s: -1.0}}]", "optimisation.robust.cases[0].single_faults.at_s",
     "expected"),
    ("[{single_faults: {at: 1.0}}]", "optimisation.robust.cases[0].single_faults.at",
     "did you mean 'at_s'"),
])
def test_a_bad_single_faults_entry_is_refused_in_one_line(tmp_path, cases, key, message):
    assert_refused_in_one_line(_with_cases(tmp_path, cases), key, message)


def test_coefficient_and_start_cases_share_the_nominal_equations(rise):
    """Cases that differ from the scenario's boat only in force coefficients or their start
    share one model and so one stage function and compiled library: each case's coefficient
    and start are its inputs' numbers, not equations of its own."""
    from subopt.model import COEFFICIENT_INPUT
    from subopt.ocp.cases import build_cases
    from subopt.ocp.problem import build_problem
    sc = load_scenario(SCENARIOS / "robust_rise.yaml")
    base_vessel = sc.vessel
    hydro = dataclasses.replace(base_vessel.hydro, coefficients={
        **base_vessel.hydro.coefficients, "K_vw": 0.05})
    other = dataclasses.replace(base_vessel, hydro=hydro)
    start = dataclasses.replace(sc.motion, depth=104.0)
    cases = [RobustCase("nominal"), *sc.optimisation.robust.cases[1:],
             RobustCase("K_vw 0.05", Plant(vessel=other)), RobustCase("deeper", Plant(motion=start))]
    opt = robust(sc, cases)
    built = build_cases(sc, opt, build_problem(sc, opt))
    assert len({id(c.prob.f) for c in built}) == 1
    i = built[0].prob.model.input_names.index(COEFFICIENT_INPUT + "K_vw")
    k_vw = {c.name: float(c.prob.inputs(0.0)[i]) for c in built}
    assert k_vw["nominal"] == 0.0 and k_vw["K_vw 0.05"] == 0.05
    assert k_vw[sc.optimisation.robust.cases[3].name] == pytest.approx(0.1)
    depth = built[0].prob.index("eta.z_n")
    deeper = next(c for c in built if c.name == "deeper")
    assert deeper.prob.x0[depth] == 104.0 and built[0].prob.x0[depth] == 100.0


def test_a_case_flown_on_the_standard_run_s_model_flies_as_on_a_model_of_its_own():
    """A case's re-simulation on the standard run's equations renumbered (``case_run`` with
    ``like``) is its re-simulation on a model built for it: the same states, for a failed
    valve, another coefficient and another start (the last two where the scenario takes
    them as inputs, as ``build_cases`` makes it)."""
    from subopt.ocp.cases import shared_inputs
    from subopt.ocp.robust import case_run
    from subopt.simulate import scheduled_controls, simulate
    sc = load_scenario(SCENARIOS / "robust_rise.yaml")
    hydro = dataclasses.replace(sc.vessel.hydro, coefficients={
        **sc.vessel.hydro.coefficients, "K_vw": 0.05})
    boats = [Plant(faults=(Fault("MBT3", "blow", "stuck", 4.0),)),
             Plant(vessel=dataclasses.replace(sc.vessel, hydro=hydro)),
             Plant(motion=dataclasses.replace(sc.motion, depth=104.0))]
    cases = [RobustCase("nominal")] + [RobustCase(str(i), b) for i, b in enumerate(boats)]
    sc = dataclasses.replace(sc, model_parameters=shared_inputs(sc, robust(sc, cases).robust))
    standard = simulate(sc)
    commanded = scheduled_controls(sc)
    for boat in boats:
        shared, own = case_run(sc, boat, commanded, standard), case_run(sc, boat, commanded)
        assert shared.model.ode is standard.model.ode and own.model.ode is not standard.model.ode
        assert shared.status == own.status and len(shared.t) == len(own.t)
        # to the integrator's tolerance (relative 1e-8) on each state's own scale: two builds
        # of one set of equations differ in rounding, and so in the steps CVODES takes
        scale = np.abs(own.x).max(axis=0) + 1e-12
        assert np.max(np.abs(shared.x - own.x) / scale) < 1e-6
