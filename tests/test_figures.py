"""Where the figures are drawn (``drawing``): the drawing processes, a process forked at the
time and this one draw the same files, byte for byte; a failed drawing is raised with its
traceback; a lost process's figures are drawn here; importing subopt does not import
matplotlib."""
import os
import subprocess
import sys
from functools import partial

import pytest

from subopt import drawing, plots, simulate

from .conftest import captive


@pytest.fixture(scope="module")
def sim(blow_test):
    return simulate(captive(blow_test, duration=5.0))


@pytest.fixture
def drawers():
    """The two drawing processes a command starts, stopped afterwards."""
    drawing.start()
    assert len(drawing._DRAWERS) == 2
    yield drawing._DRAWERS
    for proc, conn in drawing._DRAWERS:
        conn.close()
        proc.join(5)
    drawing._DRAWERS.clear()


def panels(sim, n=4):
    """n copies of the tanks' figure, under n names: each process draws two of four."""
    make = plots.tank_figures(sim)["tanks"]
    return {f"panel_{i}": make for i in range(n)}


def broken():
    raise ValueError("no such column")


def written(folder, pngs):
    for name, data in pngs.items():
        assert (folder / f"{name}.png").read_bytes() == data
    return pngs


def test_drawing_processes_draw_what_this_process_draws(sim, tmp_path, drawers):
    for d in ("drawers", "here"):
        (tmp_path / d).mkdir()
    theirs = written(tmp_path / "drawers", drawing.write(panels(sim), tmp_path / "drawers"))
    ours = written(tmp_path / "here", plots.draw(list(panels(sim).items()), tmp_path / "here",
                                                 "png"))
    assert list(theirs) == [f"panel_{i}" for i in range(4)]   # the order given
    assert theirs == ours
    assert all(p.is_alive() for p, _ in drawers)   # they stay, for the next batch


def test_a_process_forked_at_the_time_draws_the_same(sim, tmp_path):
    assert not drawing._DRAWERS
    forked = written(tmp_path, drawing.write(panels(sim), tmp_path))
    assert forked == plots.draw(list(panels(sim).items()), tmp_path, "png")


def test_a_failed_drawing_is_raised_with_its_traceback(sim, tmp_path, drawers):
    figures = {"fine": panels(sim)["panel_0"], "broken": broken}   # the second process's
    with pytest.raises(RuntimeError, match="(?s)a drawing process.*ValueError: no such column"):
        drawing.write(figures, tmp_path)
    # and where the figures are drawn in a process forked at the time
    drawers[0][0].kill()
    drawers[1][0].kill()
    for proc, _ in drawers:
        proc.join()
    with pytest.raises(RuntimeError, match="(?s)their process.*ValueError: no such column"):
        drawing.write(figures, tmp_path)


def test_a_lost_drawing_process_leaves_its_figures_to_this_one(sim, tmp_path, drawers):
    lost = drawers[1]
    lost[0].kill()
    lost[0].join()
    pngs = written(tmp_path, drawing.write(panels(sim), tmp_path))
    assert len(pngs) == 4 and pngs["panel_1"] == pngs["panel_0"]
    assert lost not in drawing._DRAWERS


def test_a_lost_forked_process_leaves_its_figures_to_this_one(sim, tmp_path):
    parent = os.getpid()
    make = panels(sim)["panel_0"]

    def dies_in_the_child():
        if os.getpid() != parent:
            os._exit(9)     # as a process killed from outside would end
        return make()
    pngs = written(tmp_path, drawing.write({"here": make, "lost": dies_in_the_child}, tmp_path))
    assert pngs["lost"] == pngs["here"]


def test_a_drawing_that_is_not_data_is_drawn_all_the_same(sim, tmp_path, drawers):
    make = panels(sim)["panel_0"]
    figures = {"a": make, "b": lambda: make()}   # a lambda does not pickle
    pngs = written(tmp_path, drawing.write(figures, tmp_path))
    assert pngs["a"] == pngs["b"]


def test_a_solves_drawings_are_data(rise):
    """What a solve draws pickles without its solver (the model without its expressions)."""
    import dataclasses
    sc = dataclasses.replace(rise, simulation=dataclasses.replace(rise.simulation, duration=3.0))
    res = simulate(sc)
    figures = {**plots.simulation_figures(res),
               "robust": partial(plots.robust_figure, [("case", res, res)], "t", "converged",
                                 30.0, 25.0)}
    assert drawing._pickled(list(figures.items()), "out", "png") is not None


def test_importing_subopt_does_not_import_matplotlib():
    code = "import sys, subopt, subopt.cli; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_the_tanks_are_one_figure_of_small_multiples_on_shared_scales(tmp_path):
    """One column per tank, one row per quantity on one scale; the flows' scale is not set by
    the blow-through's brief spike when a tank runs dry, which is said on its panel, and the
    end of the horizon is marked on every panel."""
    from subopt import load_scenario, simulate
    from .conftest import SCENARIOS
    res = simulate(load_scenario(SCENARIOS / "emergency_rise.yaml"))
    fig = plots.tanks_figure(res, horizon=30.0)
    tanks = res.scenario.tanks
    assert len(fig.axes) == 4 * len(tanks)
    flows = fig.axes[3 * len(tanks):]
    assert len({a.get_ylim() for a in flows}) == 1   # one scale for the row
    top = flows[0].get_ylim()[1]
    spikes = [max(res[f"{t.name}.blowthrough_flow_kg_s"]) for t in tanks]
    assert max(spikes) > top, "the default rise's blow-through spike is off the scale"
    said = [" ".join(x.get_text() for x in a.texts) for a in flows]
    assert all(("peaks at" in text) == (spike > top) for text, spike in zip(said, spikes))
    assert all(any(abs(line.get_xdata()[0] - 30.0) < 1e-9 for line in a.lines
                   if len(line.get_xdata()) == 2) for a in fig.axes)


def test_a_robust_plan_s_cases_are_ranked_worst_first_and_read_at_25():
    """The ranking of every single valve failure of the boat (24 cases and the nominal): a
    row per case, the worst (largest RMS roll under the robust plan) at the top, both plans
    and the pitch limit drawn."""
    from types import SimpleNamespace
    from subopt.ocp.robust import RobustOutcome
    cases = [SimpleNamespace(name=f"case {i}", robust_metrics=SimpleNamespace(
        rms_roll_after_5s_window_deg=(i * 7) % 25 / 10.0)) for i in range(25)]
    ranked = RobustOutcome("worst", cases, None).ranked()
    rms = [c.robust_metrics.rms_roll_after_5s_window_deg for c in ranked]
    assert rms == sorted(rms, reverse=True)
    rows = [(c.name, c.robust_metrics.rms_roll_after_5s_window_deg, 2.0, 24.0, 26.0)
            for c in ranked]
    fig = plots.robust_ranking_figure(rows, "rise", "converged", 25.0)
    left = fig.axes[0]
    ticks = sorted(zip(left.get_yticks(), (t.get_text() for t in left.get_yticklabels())),
                   reverse=True)
    assert [name for _, name in ticks] == [c.name for c in ranked]   # worst at the top
    assert len(left.patches) == 50 and fig.get_size_inches()[1] >= 0.28 * 25

