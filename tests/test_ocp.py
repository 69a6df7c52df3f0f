"""The optimal-control problem: the paper's claims, transcriptions, scaling, statuses.

Solves take tens of seconds each: they are marked slow (run in CI). One blow-only optimum on
a 1 s grid is shared by several tests.
"""
import dataclasses

import numpy as np
import pytest

import subopt.ocp.nlp as nlp_module
import subopt.ocp.problem as problem_module
from benchmarks import paper_method
from subopt.ocp.solve import EXIT_CODES, STATUSES, WarmStart, map_status, solve


pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def blow_only(rise):
    return solve(rise, dataclasses.replace(rise.optimisation, controls="blow"), quiet=True)


@pytest.fixture(scope="module")
def blow_vent(rise, blow_only):
    return solve(rise, dataclasses.replace(rise.optimisation, controls="blow+vent"), quiet=True,
                 warm_start=WarmStart.from_result(blow_only), standard=blow_only.standard)


def test_status_vocabulary():
    assert map_status({"return_status": "Solve_Succeeded"}) == "converged"
    assert map_status({"return_status": "Solved_To_Acceptable_Level"}) == "acceptable"
    assert map_status({"return_status": "Maximum_Iterations_Exceeded"}) == "limit"
    assert map_status({"return_status": "Maximum_WallTime_Exceeded"}) == "limit"
    assert map_status({"return_status": "Infeasible_Problem_Detected"}) == "infeasible"
    assert map_status({"return_status": "Invalid_Number_Detected"}) == "invalid_number"
    assert map_status({"return_status": "Error_In_Step_Computation"}) == "error"
    assert set(EXIT_CODES) == set(STATUSES) and len(set(EXIT_CODES.values())) == len(STATUSES)


def test_the_default_converges_and_cuts_the_roll(blow_only):
    r = blow_only
    assert r.status == "converged", r.solver_status
    m, s = r.metrics.optimal, r.metrics.standard
    # the roll on [5 s, 30 s] falls far below the standard's; the peak is the physical initial one
    assert m.rms_roll_after_5s_window_deg < 0.25 * s.rms_roll_after_5s_window_deg
    assert m.max_abs_roll_window_deg < 0.6 * s.max_abs_roll_window_deg
    # the rise is only a little slower (the paper: 'a few seconds')
    assert m.time_to_stop_depth_s < s.time_to_stop_depth_s + 3.0


def test_pitch_limit_holds_on_the_resimulation(blow_only):
    r = blow_only
    limit = np.degrees(r.settings.pitch_max)
    on_horizon = r.resim.t <= r.settings.horizon
    assert np.max(r.resim["pitch_deg"][on_horizon]) <= limit + 0.05
    assert r.metrics.pitch_limit_met_in_window


def test_resimulation_matches_the_nlp(blow_only):
    """The tight-tolerance re-simulation (simulation smoothing, full tank model) stays close
    to the NLP's trajectory (wider smoothing, quasi-static shut tanks)."""
    g = blow_only.gap
    assert g.max_scaled < 0.05
    assert g.max_abs_roll_deg < 0.05 and g.max_abs_depth_m < 0.1


def test_the_objective_is_the_weighted_sum_of_its_reported_terms(blow_only, blow_vent):
    """summary.json's objective_terms, weighted, are the objective the solver minimised."""
    for r in (blow_only, blow_vent):
        assert r.terms.weighted_sum() == pytest.approx(r.objective, rel=1e-9)
        assert r.terms.roll_deg2 > 0 and r.terms.air_t > 0


def test_blow_and_vent_is_no_worse_than_blow_only(blow_only, blow_vent):
    assert blow_vent.status == "converged", blow_vent.solver_status
    assert blow_vent.objective <= blow_only.objective * (1 + 1e-6)
    # the paper: port tanks 2 and 4 vented early, before they are blown
    early = blow_vent.t_grid[:-1] < 5.0
    z = dict(zip(blow_vent.control_names, blow_vent.Z.T))
    assert np.max(z["MBT2.vent"][early]) > 0.1 and np.max(z["MBT4.vent"][early]) > 0.1


def test_the_scaling_changes_the_path_not_the_optimum(rise, blow_only, monkeypatch):
    """The states are scaled by declared physical magnitudes; with three times those
    magnitudes the solver takes another path to the same optimum. (With no scaling at all
    IPOPT does not converge in 1000 iterations, N = 10 or 30: the reason scaling is on.)"""
    opt = dataclasses.replace(rise.optimisation, controls="blow")
    build = problem_module.build_problem

    def tripled(*args):
        prob = build(*args)
        prob.x_scale = 3.0 * prob.x_scale
        return prob
    monkeypatch.setattr(problem_module, "build_problem", tripled)
    monkeypatch.setattr(problem_module, "_LAST", [])   # no problem of another test's
    r = solve(rise, opt, quiet=True, standard=blow_only.standard)
    assert r.status == "converged", r.solver_status
    assert r.objective == pytest.approx(blow_only.objective, rel=1e-4)
    np.testing.assert_allclose(r.Z, blow_only.Z, atol=5e-3)


def test_an_impossible_manoeuvre_is_reported_infeasible(rise):
    """Pitch held within 1 deg while the planes at -20/+20 pitch the boat up: no valve
    schedule can do it. IPOPT needs 449 iterations to say so (the default limit is 1000)."""
    opt = dataclasses.replace(rise.optimisation, controls="blow", intervals=10,
                              pitch_max=np.radians(1.0))
    r = solve(rise, opt, quiet=True)
    assert r.status == "infeasible", r.solver_status
    assert r.exit_code == EXIT_CODES["infeasible"]


def test_collocation_and_multiple_shooting_agree(rise):
    """Same problem, same 3 s grid: the optima agree within 0.5 % (measured 0.08 %) and
    their schedules within 0.01 (measured 6e-4). Degree 3: on 3 s intervals degree-2
    collocation is 2.7 % off (the default degree is for the default 1 s grid). Multiple
    shooting starts from collocation's answer, the same problem's on the same grid: where an
    NLP's optimum lies does not depend on its start, and each of its iterations costs seconds
    (the exact Hessian through the inner Newton solves, docs/solving.md)."""
    base = dataclasses.replace(rise.optimisation, controls="blow", intervals=10, degree=3)
    col = solve(rise, base, quiet=True)
    ms = solve(rise, dataclasses.replace(base, transcription="multiple_shooting", shooting_steps=3),
               quiet=True, standard=col.standard, warm_start=WarmStart.from_result(col, near=True))
    assert col.status == ms.status == "converged"
    assert ms.objective == pytest.approx(col.objective, rel=5e-3)
    np.testing.assert_allclose(ms.Z, col.Z, atol=1e-2)


def test_fatrop_and_ipopt_agree(rise):
    """FATROP's structure detection works on the stage-wise NLP, the valve-rate term included
    (the previous interval's controls are carried as states). Measured at N = 30, blow-only:
    0.370589 vs 0.370596."""
    base = dataclasses.replace(rise.optimisation, controls="blow", intervals=10)
    ip = solve(rise, base, quiet=True)
    fa = solve(rise, dataclasses.replace(base, solver="fatrop"), quiet=True, standard=ip.standard)
    assert ip.status == fa.status == "converged", (ip.solver_status, fa.solver_status)
    assert fa.objective == pytest.approx(ip.objective, rel=1e-4)
    np.testing.assert_allclose(fa.Z, ip.Z, atol=5e-3)


def test_compiled_and_interpreted_derivatives_give_the_same_solve(rise):
    """The compiled point function (C, cached) and CasADi's SX graph are the same functions,
    up to rounding: the same optimum (at N = 100 the rounding changed IPOPT's path, 219 against
    184 iterations, so only the answer is compared)."""
    base = dataclasses.replace(rise.optimisation, controls="blow", intervals=10)
    sx = solve(rise, dataclasses.replace(base, derivatives="sx"), quiet=True)
    cc = solve(rise, dataclasses.replace(base, derivatives="compiled"), quiet=True,
               standard=sx.standard)
    assert sx.status == cc.status == "converged"
    assert "fallback" not in cc.compile_info
    assert cc.objective == pytest.approx(sx.objective, rel=1e-6)
    np.testing.assert_allclose(cc.Z, sx.Z, atol=1e-3)


def test_the_shared_radau_end_point_is_an_exact_substitution(rise, monkeypatch):
    """Radau's last point is the next node (``Collocation.shared_end``): nx variables and nx
    gap-closing constraints fewer per interval, the same optimum as with the separate end
    state and its constraint (FATROP's form)."""
    import subopt.ocp.nlp as nlp_mod
    from subopt.ocp.transcription import Collocation

    base = dataclasses.replace(rise.optimisation, controls="blow", intervals=10)
    shared = solve(rise, base, quiet=True)
    monkeypatch.setattr(nlp_mod, "make_transcription", lambda s, log=None: Collocation(
        s.scheme, s.degree, s.derivatives, log, shared_end=False))
    separate = solve(rise, base, quiet=True, standard=shared.standard)
    assert shared.nlp.transcription.shared_end and not separate.nlp.transcription.shared_end
    assert shared.status == separate.status == "converged"
    nx, N = shared.nlp.prob.nx, base.intervals
    (nx_sep, ng_sep), (nx_sh, ng_sh) = separate.nlp.core.shape, shared.nlp.core.shape
    assert nx_sep - nx_sh == nx * N
    assert ng_sep - ng_sh > nx * N   # and the doubled node bounds
    assert shared.objective == pytest.approx(separate.objective, rel=1e-6)
    np.testing.assert_allclose(shared.Z, separate.Z, atol=1e-4)
    # the states as the solver sees them (scaled), within its tolerance
    sc = shared.nlp.prob.x_scale
    np.testing.assert_allclose(shared.X / sc, separate.X / sc, atol=1e-4)


def test_the_solver_is_built_with_the_nlp_and_the_first_run_is_unchanged(rise, monkeypatch):
    """``Nlp.build_solver``: the NLP comes with its IPOPT solver built (IPOPT started and
    stopped at its first iterate), so the first run does not build it; that run is the one a
    lazily built solver makes: the same iterations and optimum."""
    from subopt.ocp.nlp import Nlp

    opt = dataclasses.replace(rise.optimisation, controls="blow", intervals=10)
    standard = solve(rise, dataclasses.replace(opt, max_iterations=1), quiet=True).standard
    built = Nlp(rise, opt, standard)
    assert built.core.solver_built
    first = built.run()
    monkeypatch.setattr(Nlp, "build_solver", lambda self: None)
    lazy = Nlp(rise, opt, standard)
    assert not lazy.core.solver_built
    again = lazy.run()
    assert first.status == again.status == "converged"
    assert first.iterations == again.iterations
    assert float(first.value(built.J)) == pytest.approx(float(again.value(lazy.J)), rel=1e-12)


def _perturbed(prob):
    return prob.offset_x0(roll=np.radians(1.0), depth=3.0)   # 1 deg more roll, 3 m deeper


def test_a_replan_from_a_perturbed_state(blow_only):
    """On board: the boat is 1 deg more heeled and 3 m deeper than planned. The built NLP
    re-plans from there, from the plan, with the warm-start options; the usual options from the
    same start reach the same new optimum in more iterations."""
    r, x0 = blow_only, _perturbed(blow_only.nlp.prob)
    nlp = r.nlp
    warm = nlp.resolve(x0, r.iterate)
    assert warm.status == "converged" and warm.retried is None, warm.stats.get("return_status")
    assert np.max(np.abs(nlp.controls(warm) - r.Z)) > 1e-3   # a new plan
    nlp.warm_solver(False)
    nlp.set_initial_state(x0)
    nlp.start_from(r.iterate)
    usual = nlp.run()
    assert usual.status == "converged"
    assert float(warm.value(nlp.J)) == pytest.approx(float(usual.value(nlp.J)), rel=1e-6)
    assert warm.iterations < usual.iterations


def test_a_replan_from_the_answer_itself_stops_at_once(blow_only):
    """A re-plan's warm start (``IPOPT_NEAR``) begins at the barrier parameter a solve to the
    tolerance ends at, so with nothing changed the answer is the optimum already (measured at
    N = 100: 1 iteration; 14 when warm starts began at 1e-6)."""
    r, nlp = blow_only, blow_only.nlp
    it = nlp.resolve(np.asarray(nlp.prob.x0, dtype=float), r.iterate)
    assert it.status == "converged" and it.retried is None
    assert nlp.ipopt_warm is nlp_module.IPOPT_NEAR
    assert it.iterations <= 2
    assert float(it.value(nlp.J)) == pytest.approx(float(r.iterate.value(nlp.J)), rel=1e-6)


def test_the_public_replan_answers_in_physics(blow_only):
    """``OptimalResult.replan``, the on-board re-plan of the API: with nothing changed it is
    the plan itself at once; from a start heeled the way the propeller heels the boat
    (starboard down, +) the least mean square roll is larger, heeled the other way smaller;
    the new controls keep their bounds."""
    r = blow_only
    same = r.replan()
    assert same.ok and same.iterations <= 2 and same.retried is None
    assert np.max(np.abs(same.Z - r.Z)) < 1e-5
    assert same.objective == pytest.approx(r.objective, rel=1e-6)
    up, down = (r.replan(roll=s * np.radians(0.5)) for s in (1.0, -1.0))
    assert up.ok and down.ok
    assert up.objective > r.objective > down.objective
    for p in (up, down):
        assert p.Z.shape == r.Z.shape and p.control_names == r.control_names
        assert np.max(np.abs(p.Z - r.Z)) > 1e-3   # a new plan
        assert -1e-6 <= p.Z.min() and p.Z.max() <= 1 + 1e-6
    with pytest.raises(ValueError, match="no built NLP"):
        dataclasses.replace(r, nlp=None).replan()


def test_warm_starts_from_the_same_problem_and_from_another(blow_only, blow_vent):
    """The next grid of the ladder starts from the same problem's answer (``IPOPT_NEAR``);
    blow+vent from the blow-only optimum from another problem's (``IPOPT_WARM``: a barrier
    parameter of 1e-6, measured 16 iterations against 27 at 1e-6 / 11)."""
    assert [p.get("stage") for p in blow_only.passes][-1] is None   # the fine grid
    assert blow_only.passes[0]["stage"].startswith("coarse grid")
    assert blow_only.nlp.ipopt_warm is nlp_module.IPOPT_NEAR
    assert blow_vent.nlp.ipopt_warm is nlp_module.IPOPT_WARM
    assert nlp_module.IPOPT_NEAR["mu_init"] < nlp_module.IPOPT_WARM["mu_init"]


def test_a_failed_warm_replan_runs_again_with_the_usual_options(blow_only, monkeypatch):
    monkeypatch.setattr(nlp_module, "WARM_MAX_ITER", 2)   # the warm attempt cannot converge
    r = blow_only
    r.nlp.warm_solver(False)
    it = r.nlp.resolve(_perturbed(r.nlp.prob), r.iterate)
    assert it.retried == "limit" and it.status == "converged"
    assert it.iterations > 2 and not r.nlp.warm
    r.nlp.warm_solver(False)


def test_fatrop_replans_warm_in_fewer_iterations(rise):
    """FATROP's warm start (a small barrier parameter) re-plans in fewer iterations than its
    cold solve (measured at N = 30: 68 against 216)."""
    opt = dataclasses.replace(rise.optimisation, controls="blow", intervals=10, solver="fatrop")
    r = solve(rise, opt, quiet=True)
    assert r.status == "converged"
    it = r.nlp.resolve(_perturbed(r.nlp.prob), r.iterate)   # with the warm-start options
    assert it.status == "converged"
    cold = [p for p in r.passes if p["pass"] == "optimisation"][0]["iterations"]
    assert it.iterations < cold


def test_the_paper_method_baseline_has_the_adjoint_gradient(rise):
    """The benchmark's single-shooting baseline (RK45 + adjoint): its gradient equals central
    differences of its objective (measured: 3e-9 relative)."""
    from subopt.ocp.problem import build_problem
    check_gradient = paper_method.check_gradient
    prob = build_problem(rise, dataclasses.replace(rise.optimisation, controls="blow", intervals=5))
    z = np.tile([0.6, 0.3, 0.8, 0.2], 5)
    assert max(check_gradient(prob, z, idx=(0, 3, 9))) < 1e-5


def test_blow_vent_directly_and_staged_reach_the_same_optimum(rise):
    """The default begins blow+vent directly (``staged: fallback``); blow-only first was what
    a prototype needed. Both must give the same answer."""
    opt = dataclasses.replace(rise.optimisation, intervals=10)
    direct = solve(rise, dataclasses.replace(opt, staged="never"), quiet=True)
    staged = solve(rise, dataclasses.replace(opt, staged="always"), quiet=True,
                   standard=direct.standard)
    assert direct.status == staged.status == "converged"
    assert direct.objective == pytest.approx(staged.objective, rel=1e-6)
    assert np.max(np.abs(direct.Z - staged.Z)) < 1e-3
    assert [p.get("stage") for p in staged.passes] == ["blow-only", "blow-only", None]
    assert [p["pass"] for p in direct.passes] == ["feasibility", "optimisation"]
    assert staged.iterations == sum(p["iterations"] for p in staged.passes)


def test_the_coarse_grid_start_reaches_the_cold_optimum(rise):
    """Grid continuation (``coarse_intervals``): N = 20 from the N = 10 optimum, with the
    warm-start options, is the N = 20 optimum solved cold, in fewer iterations on N = 20."""
    opt = dataclasses.replace(rise.optimisation, intervals=20)
    cold = solve(rise, dataclasses.replace(opt, coarse_intervals=0), quiet=True)
    cont = solve(rise, dataclasses.replace(opt, coarse_intervals=10), quiet=True,
                 standard=cold.standard)
    assert cold.status == cont.status == "converged"
    assert cont.objective == pytest.approx(cold.objective, rel=1e-6)
    assert np.max(np.abs(cont.Z - cold.Z)) < 1e-3
    assert [p.get("stage") for p in cont.passes] == ["coarse grid, N = 10"] * 2 + [None]
    assert cont.passes[-1]["iterations"] < sum(p["iterations"] for p in cold.passes)
    assert cont.iterations == sum(p["iterations"] for p in cont.passes)
    assert cont.nlp.opt.intervals == 20 and len(cont.Z) == 20


def test_the_nlp_trajectory_holds_the_states_at_the_nodes(blow_only):
    """What one pass hands the next (``Nlp.trajectory``): the NLP's states by name (the next
    NLP reads the ones it has by name), at the grid's nodes its node states; times
    increasing."""
    r = blow_only
    tr = r.nlp.trajectory(r.iterate)
    prob = r.nlp.prob
    assert np.all(np.diff(tr.t) > 0) and tr.t[0] == 0.0 and tr.t[-1] == pytest.approx(30.0)
    assert tr.names == prob.state_names
    at_nodes = tr.states_at(prob.state_names, r.t_grid)
    np.testing.assert_allclose(at_nodes, r.X, rtol=1e-9, atol=1e-9)
