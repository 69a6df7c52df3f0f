"""The safe operating envelope (``subopt envelope``): the search brackets the boundary, the file
is checked before any work, the boundary's two sides re-simulate as found, a boat that cannot
use its speed stays within the hand limit of docs/model.md, and the engine keeps its tasks
through a resume and a killed worker."""
import json
import math
import subprocess

import numpy as np
import pytest

from subopt.envelope.search import largest_recoverable
from subopt.envelope.spec import load_envelope, parse_path
from subopt.envelope.tables import checks
from subopt.envelope.trials import Starts, _guess, _start_of, _trend
from subopt.metrics import recovery_verdict
from subopt.physics import gas
from subopt.simulate import simulate

from .conftest import SCENARIOS, assert_refused_in_one_line
from .test_sweep import BIN, run_killing_a_worker

FLOODING = SCENARIOS / "casualty" / "flooding.yaml"


def envelope_file(tmp_path, body: str, name="env.yaml"):
    p = tmp_path / name
    p.write_text(f"name: small\nscenario: {FLOODING}\n" + body)
    return p


SMALL = """size: {key: "casualty[0].flooding.breach.area_m2", range: [0.0, 0.4], tolerance: 0.02}
axes:
  motion.initial.depth_m: [100.0, 200.0]
  motion.initial.speed_mps: [2.0, 4.0]
procedures: [standard]
"""


@pytest.mark.parametrize("boundary", [0.0, 0.013, 0.2, 0.3999, 0.4, 0.41])
@pytest.mark.parametrize("guess", [None, 0.0, 0.19, 0.35])
def test_the_search_brackets_the_boundary_between_two_runs(boundary, guess):
    """A recovery that holds up to ``boundary``: the bracket holds it, at most the tolerance
    wide, its ends run and judged as they are; beyond the range's ends it says so."""
    runs = []

    def recovers(x):
        runs.append(x)
        return x <= boundary
    f = largest_recoverable(recovers, 0.0, 0.4, 0.01, guess)
    assert list(f.tried) == runs and len(set(runs)) == len(runs)   # no size run twice
    if boundary >= 0.4:
        assert f.where == "above" and f.largest == 0.4
    else:
        assert f.where == "within" and f.largest <= boundary < f.smallest_lost
        assert f.smallest_lost - f.largest <= 0.01 + 1e-12
        assert f.tried[f.largest] and not f.tried[f.smallest_lost]


def test_a_close_neighbour_costs_two_or_three_runs():
    f = largest_recoverable(lambda x: x <= 0.2034, 0.0, 0.4, 0.01, guess=0.2)
    assert len(f.tried) <= 3
    cold = largest_recoverable(lambda x: x <= 0.2034, 0.0, 0.4, 0.01)
    assert len(cold.tried) == 2 + math.ceil(math.log2(0.4 / 0.01))


@pytest.mark.parametrize("here, previous, expected", [
    (0.10, None, 0.10),               # the first point: the standard boundary
    (0.10, (0.30, 0.15), 0.20),       # raised by the previous point's ratio
    (0.10, (0.05, 0.15), 0.10),       # never below the standard boundary
    (None, (0.14, None), 0.14),       # the standard recovers nowhere: the previous boundary
    (0.05, (0.14, 0.0), 0.14),        # ... nor did it there: no ratio to scale by
    (None, (None, None), 0.0),        # nothing known: the range's low end
])
def test_the_optimal_search_starts_from_what_the_neighbours_say(here, previous, expected):
    assert _guess(here, previous, 0.0) == pytest.approx(expected)


@pytest.mark.parametrize("history, value, expected", [
    ([(1.0, 0.20), (2.0, 0.26)], 3.0, 0.32),     # the line through the two previous points
    ([(1.0, 0.20), (3.0, 0.26)], 4.0, 0.29),     # ... on an axis of any spacing
    ([(1.0, 0.30), (2.0, 0.26)], 3.0, 0.22),     # falling as well as rising
    ([(2.0, 0.26)], 3.0, None),                  # one point: no line
    ([(1.0, None), (2.0, 0.26)], 3.0, None),     # a boundary below the range says no number
    ([(1.0, 0.45), (2.0, 0.5)], 3.0, None),      # ... nor one at (above) the range's top
    ([(1.0, 0.0), (2.0, 0.11)], 3.0, None),      # ... nor one at its low end
])
def test_a_boundary_is_expected_on_the_line_through_its_neighbours(history, value, expected):
    t = _trend(history, value, 0.0, 0.5)
    assert t == (None if expected is None else pytest.approx(expected))


def test_the_optimal_search_starts_on_its_trend_never_below_the_standard_boundary():
    history = [(1.0, 0.20), (2.0, 0.26)]
    assert _start_of(0.10, True, (0.26, 0.10), history, 3.0, 0.0, 0.5, 0.26) == \
        pytest.approx(0.32)
    assert _start_of(0.40, True, (0.26, 0.10), history, 3.0, 0.0, 0.5, 0.26) == 0.40
    # no trend yet: the neighbours' ratio (``_guess``); the standard's own search: the last
    assert _start_of(0.10, True, (0.30, 0.15), history[:1], 2.0, 0.0, 0.5, 0.30) == \
        pytest.approx(0.20)
    assert _start_of(None, False, None, [], 1.0, 0.0, 0.5, None) is None
    assert _start_of(None, False, None, history[:1], 2.0, 0.0, 0.5, 0.20) == 0.20


def test_a_trial_starts_from_the_plan_that_recovered_the_largest_size():
    """At a point: the largest recovered size's plan, not a later failure's; at the next
    point, the previous point's before one recovers there; a solve with no plan changes
    nothing."""
    s = Starts()
    assert s.start() is None
    s.add(0.10, {"recovered": True}, "plan 0.10")
    s.add(0.20, {"recovered": False}, "plan 0.20 (lost)")
    assert s.start() == "plan 0.10"
    s.add(0.15, {"recovered": True}, "plan 0.15")
    s.add(0.12, {"recovered": True}, "plan 0.12")
    assert s.start() == "plan 0.15"
    s.next_point()
    s.add(0.30, {"recovered": False}, "plan 0.30 (lost)")
    s.add(0.25, {"recovered": False}, None)
    assert s.start() == "plan 0.15"
    s.add(0.22, {"recovered": True}, "plan 0.22")
    assert s.start() == "plan 0.22"
    s = Starts()
    s.add(0.30, {"recovered": False}, "plan 0.30 (lost)")
    assert s.start() == "plan 0.30 (lost)"   # no recovered plan anywhere yet: the last


def test_a_boundary_below_the_range_is_said():
    f = largest_recoverable(lambda x: False, 0.0, 0.4, 0.01, guess=0.1)
    assert f.where == "below" and f.largest is None and f.smallest_lost == 0.0


def test_a_size_path_goes_through_lists():
    assert parse_path("casualty[0].flooding.breach.area_m2") == (
        "casualty", 0, "flooding", "breach", "area_m2")


@pytest.mark.parametrize("body, key, message", [
    (SMALL.replace("breach.area_m2", "breach.aera_m2"), "size.key", "not a key of"),
    (SMALL.replace("tolerance: 0.02", "tolerance: 0.5"), "size.tolerance",
     "less than the range's width"),
    (SMALL.replace("range: [0.0, 0.4]", "range: [0.4, 0.0]"), "size.range", "low < high"),
    (SMALL.replace("  motion.initial.speed_mps: [2.0, 4.0]\n", ""), "axes", "two axes"),
    (SMALL.replace("[100.0, 200.0]", "[100.0, 400.0]"), "axes.motion.initial.depth_m",
     "recovery.depth_max_m: expected a depth below the start"),
    (SMALL.replace("[100.0, 200.0]", "[200.0, 100.0]"), "axes.motion.initial.depth_m",
     "increasing"),
    (SMALL.replace("[standard]", "[best]"), "procedures[0]", "'standard', 'optimal'"),
    (SMALL.replace("range: [0.0, 0.4]", "range: [0.0, 20.0]"), "size.key",
     "breach.area_m2: expected a non-negative number in [0.0, 10.0]"),
])
def test_a_bad_envelope_is_refused_in_one_line(tmp_path, body, key, message):
    assert_refused_in_one_line(envelope_file(tmp_path, body), key, message, load=load_envelope)


def test_a_scenario_without_a_recovery_is_refused(tmp_path):
    p = tmp_path / "env.yaml"
    p.write_text(f"scenario: {SCENARIOS / 'emergency_rise.yaml'}\n" + SMALL)
    assert_refused_in_one_line(p, "scenario", "has no recovery", load=load_envelope)


def test_check_takes_the_shipped_envelope_by_name_and_simulate_names_it():
    r = subprocess.run([str(BIN / "subopt"), "check", "envelopes/flooding"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "the largest recoverable area_m2 in [0, 0.5] to 0.01, at 6 x 5 points" in r.stdout
    r = subprocess.run([str(BIN / "subopt"), "simulate", str(SCENARIOS / "envelopes" /
                                                              "flooding.yaml")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "an envelope file, not a scenario" in r.stderr


def test_the_checks_name_the_points_where_they_fail():
    """Synthetic tasks: the optimal boundary below the standard one at one point, and a
    boundary growing with depth at another: each check names its point."""
    env = load_envelope(SCENARIOS / "envelopes" / "flooding.yaml")
    a, b = env.axes

    def task(p, grid):
        return {"procedure": p, "boundaries": [
            {"procedure": p, a.name: a.values[i], b.name: b.values[j], env.size_name: v}
            for i, row in enumerate(grid) for j, v in enumerate(row)]}
    n, m = len(a.values), len(b.values)
    std = [[0.3 - 0.05 * i] * m for i in range(n)]
    opt = [[0.35 - 0.05 * i] * m for i in range(n)]
    assert all(c["holds"] for c in checks(env, [task("standard", std),
                                                task("optimal", opt)]).values())
    opt[2][1] = 0.1     # worse than the standard there
    std[4][3] = 0.3     # more at 250 m than at 200 m, for the standard procedure alone
    c = checks(env, [task("standard", std), task("optimal", opt)])
    assert c["optimal_contains_standard"]["points_where_not"] == [
        {"depth_m": a.values[2], "speed_mps": b.values[1]},
        {"depth_m": a.values[4], "speed_mps": b.values[3]}]
    assert c["standard_not_growing_along_depth_m"]["points_where_not"] == [
        {"depth_m": a.values[4], "speed_mps": b.values[3]}]
    assert c["optimal_not_growing_along_depth_m"]["points_where_not"] == [   # after the dip
        {"depth_m": a.values[3], "speed_mps": b.values[1]}]


def run_command(p, out, *extra) -> list[dict]:
    """``subopt envelope`` on a local cluster of one worker, in a process of its own (a
    cluster in this one would leave its threads to the tests that fork after it); its tasks."""
    r = subprocess.run([str(BIN / "subopt"), "envelope", str(p), "-o", str(out), "--workers",
                        "1", "--quiet", *extra], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    return [json.loads(line) for line in (out / "tasks.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """The standard procedure on 2 x 2 points, one local worker: the envelope, its folder."""
    d = tmp_path_factory.mktemp("env")
    p = envelope_file(d, SMALL)
    run_command(p, d / "out")
    return load_envelope(p), d / "out", p


@pytest.mark.slow
def test_each_boundary_recovers_just_inside_and_not_just_outside(small_run):
    """At every boundary within the range, the size a tolerance inside recovers and the size
    a tolerance outside does not, re-simulated; both files hold every run and every point."""
    env, folder, _ = small_run
    rows = list(np.genfromtxt(folder / "boundary.csv", delimiter=",", names=True,
                              dtype=None, encoding="utf-8"))
    assert len(rows) == 4
    tried = (folder / "envelope.csv").read_text().splitlines()
    assert len(tried) - 1 == sum(int(r["runs"]) for r in rows)
    within = [r for r in rows if r["where"] == "within"]
    assert within   # the shallower points have a boundary inside the range
    for r in within:
        point = (float(r["depth_m"]), float(r["speed_mps"]))
        inside = recovery_verdict(simulate(env.scenario("standard", point,
                                                        r["area_m2"] - env.tolerance)))
        outside = recovery_verdict(simulate(env.scenario("standard", point,
                                                         r["area_m2"] + env.tolerance)))
        assert inside.recovered and not outside.recovered, point
    for f in ("summary.json", "envelope.png", "report.html", "tasks.jsonl", "envelope.json"):
        assert (folder / f).is_file(), f
    s = json.loads((folder / "summary.json").read_text())
    assert s["status"] == "completed" and s["tasks"]["finished"] == 2
    page = (folder / "report.html").read_text()
    assert "Envelope small" in page and "COMPLETED" in page and "envelope.png" in page


@pytest.mark.slow
def test_resume_runs_nothing_that_is_already_there(small_run):
    env, folder, p = small_run
    before = (folder / "tasks.jsonl").read_text()
    tasks = run_command(p, folder, "--resume")
    assert len(tasks) == 2 and (folder / "tasks.jsonl").read_text() == before


def zero_speed_bound(sc, depth: float) -> float:
    """docs/model.md, *Flooding: a hand limit*: the largest breach a boat without way can
    survive at most. Until it is lighter than the water around it, it cannot rise; the blow
    expels at most E (each blown tank's bottle's air at the sea pressure of its tank, and no
    more than the tank holds) at most at the rate R of its blow valves choked from full; the
    breach lets in at least q_E A while the flood water is below E (the trapped air then
    pushes back hardest). The flood water, from the casualty on, outruns the blow's when
    q_E A t >= min(E, R (t - t_d)) for every t: for A >= E / (q_E (t_d + E / R))."""
    env, c = sc.environment, sc.floodings[0]
    rho, g = env.sea_density, env.gravity
    E = R = 0.0
    for t in (t for t in sc.tanks if max(sc.valves[t.name].blow.values) > 0):   # the blown
        p_tank = env.sea_pressure(depth + t.port_position[2])
        rho_air = p_tank / (gas.R_AIR * env.water_temperature)
        E += min(t.bottle_initial_mass / rho_air, t.max_water_expelled_volume)
        m_dot = t.blow_throat_area * t.bottle_pressure * math.sqrt(
            gas.GAMMA / (gas.R_AIR * t.bottle_temperature)) * (2 / (gas.GAMMA + 1)) ** (
            (gas.GAMMA + 1) / (2 * (gas.GAMMA - 1)))
        R += m_dot / rho_air
    p_in = (env.atmospheric_pressure * c.volume / (c.volume - E)
            + rho * g * E * c.height / c.volume)
    dp = env.sea_pressure(depth + c.breach_position[2]) - p_in
    if dp <= 0:   # the flood stops short of E: the blow could always outdo it, no bound
        return math.inf
    q_E = c.discharge_coefficient * math.sqrt(2 * dp / rho)
    t_d = sc.recovery.detection_delay
    return E / (q_E * (t_d + E / R))


@pytest.mark.slow
def test_a_boat_without_way_stays_within_the_hand_limit(tmp_path):
    """At zero speed with the shaft stopped, the standard blow's largest recoverable breach is
    below the hand limit (the flood outruns the best blow) and within a factor of eight of it:
    the limit ignores that the bottles' flow falls as they empty and that the flood goes on
    while the boat rises (measured: 4.2 to 4.8 times the boundary at 100 m)."""
    base = FLOODING.read_text().replace("propeller_rpm: 150.0", "propeller_rpm: 0.0")
    scen = tmp_path / "still.yaml"
    scen.write_text(base)
    p = tmp_path / "env.yaml"
    p.write_text(f"name: still\nscenario: {scen}\n" + SMALL.replace(
        "[2.0, 4.0]", "[0.0, 0.5]").replace("[100.0, 200.0]", "[100.0, 150.0]")
        .replace("range: [0.0, 0.4]", "range: [0.0, 1.0]"))
    env = load_envelope(p)
    tasks = run_command(p, tmp_path / "out")
    for bd in [b for t in tasks for b in t["boundaries"] if b["speed_mps"] == 0.0]:
        bound = zero_speed_bound(env.scenario("standard", (bd["depth_m"], 0.0), 0.1),
                                 bd["depth_m"])
        assert bd["where"] == "within"
        assert bd["area_m2"] < bound < 8 * bd["lost_from"], (bd, bound)


@pytest.mark.slow
def test_a_worker_killed_in_the_middle_loses_no_task(tmp_path):
    """Two workers of an external scheduler; one is killed once it has finished a task: every
    task is still in the folder, each once, the killed worker's unfinished one run again by
    the other."""
    p = envelope_file(tmp_path, SMALL.replace("[100.0, 200.0]", "[60.0, 90.0, 120.0, 150.0, "
                                                                "180.0]"))
    tasks, killed_after, victim, code, stderr = run_killing_a_worker(tmp_path, "envelope", p,
                                                                     "tasks.jsonl")
    assert sorted(t["row"] for t in tasks) == list(range(5)), stderr
    assert {t["status"] for t in tasks} == {"done"}
    assert killed_after < 5
    assert all(not t["worker"].endswith(victim) for t in tasks[killed_after + 1:])
    assert code == 0, stderr


def test_one_nlp_with_another_breach_set_as_its_input_is_that_breach_s_nlp():
    """The runs of an envelope's point share one NLP (``envelope/trials.py``): with the
    model's inputs as parameters, set to a 0.12 m^2 breach's, the NLP built for a 0.05 m^2
    breach has the objective and constraints of the one built for 0.12 m^2 (the same standard
    run for both, which places the nominal times after the horizon), at the same point."""
    import casadi as ca

    from subopt.model import renumbered
    from subopt.ocp.nlp import Nlp

    env = load_envelope(SCENARIOS / "envelopes" / "flooding.yaml")
    a, b = (env.scenario("optimal", (150.0, 3.0), size) for size in (0.05, 0.12))
    standard = simulate(a)
    shared = Nlp(a, a.optimisation, standard, inputs_as_parameters=True)
    own = Nlp(b, b.optimisation, standard)
    shared.set_inputs(renumbered(shared.prob.model, b))

    def fg(nlp):
        sym = nlp.core.symbols()
        f = ca.Function("fg", [sym.x, sym.p], [sym.f, sym.g])
        return [np.array(v).ravel() for v in f(own.core.guess_vector(),
                                                nlp.core.parameter_vector())]
    (f1, g1), (f2, g2) = fg(shared), fg(own)
    assert shared.core.shape == own.core.shape
    assert f1 == pytest.approx(f2, rel=1e-12)
    np.testing.assert_allclose(g1, g2, rtol=1e-10, atol=1e-12)
    # and the breach is an input that matters here: the 0.05 m^2 NLP's own inputs differ
    shared.set_inputs(shared.prob.model)
    assert np.max(np.abs(fg(shared)[1] - g2)) > 1e-6
