"""The re-plan study (``studies/replan.py``): its IPOPT warm starts and its side-by-side
table. Not in the default test run: ``python -m pytest studies``."""
import json

import numpy as np
import pytest

from studies import replan as replan_study

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def blow_only(rise):
    import dataclasses

    from subopt.ocp.solve import solve
    return solve(rise, dataclasses.replace(rise.optimisation, controls="blow"), quiet=True)


def test_a_primal_dual_warm_start_from_the_answer_itself_stops_at_once(blow_only):
    """Re-planned from its own initial state with the answer's multipliers too and a barrier
    parameter near the answer's (``benchmarks/replan.py``'s ``primal-dual``), IPOPT is at the
    optimum already: a few iterations, the same objective within the barrier's gap. The
    answer's slack x multiplier products are its last barrier parameter, below the tolerance,
    which checks that the study reads the multipliers with IPOPT's sign and scaling."""
    replan = replan_study
    r, nlp = blow_only, blow_only.nlp
    comp = replan.complementarity(nlp, r.iterate)
    assert 0 < comp["active"] < comp["inequalities"]
    assert 0 < comp["max_complementarity"] <= r.settings.tolerance
    replan.use_warm_options(nlp, replan.WARM_STARTS["primal-dual"])
    try:
        it = nlp.resolve(np.asarray(nlp.prob.x0, dtype=float), r.iterate)
        assert it.status == "converged" and it.retried is None
        assert it.iterations <= 3
        # not 1e-6: at a barrier parameter of 1e-8 instead of the answer's ~1e-7 the optimum
        # moves by the barrier's duality gap, up to (inequalities x parameter) (1.6e-5 here)
        assert float(it.value(nlp.J)) == pytest.approx(r.objective, rel=1e-4)
    finally:
        nlp.warm_solver(False)


def test_the_replan_study_puts_its_grids_side_by_side(tmp_path, capsys):
    """``benchmarks/replan.py`` with several grids: each grid's nominal solve, its re-plans
    with both warm starts, and the grids side by side; a re-plan from the nominal state itself
    is one that stops at once, on every grid."""
    replan = replan_study
    out = tmp_path / "replan.json"
    assert replan.main(["-N", "10,20", "--offsets", "0", "--json", str(out)]) == 0
    grids = json.loads(out.read_text())["grids"]
    assert [g["N"] for g in grids] == [10, 20]
    for g in grids:
        assert set(g["replans"]) == set(replan.WARM_STARTS)
        (c,) = g["replans"]["subopt"]
        assert c["offset"] == 0 and c["status"] == "converged" and c["iterations"] <= 2
    table = capsys.readouterr().out.split("default warm start (subopt)")[1]
    assert "| 10 | " in table and "| 20 | " in table
