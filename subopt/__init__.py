"""subopt: optimal blowing and venting of submarine ballast tanks.

The Python API follows a scenario from its file to results::

    from subopt import load_scenario, save, simulate, solve
    sc = load_scenario("scenarios/blow_test.yaml")
    result = simulate(sc)
    result["MBT2.water_expelled_kg"]            # any column of trajectory.csv, by its name

    rise = load_scenario("scenarios/emergency_rise.yaml")
    r = solve(rise)                              # README, "Python API"
    r.status, r.objective, r.value("MBT3.blow")
    again = r.replan(roll=0.001, depth=0.1)      # rad, m: an on-board re-plan
    save(r, "results/my_rise")                   # the folder `subopt solve` writes
    c = run_closed_loop(load_scenario("scenarios/mpc/bottle_failure.yaml"))   # subopt mpc
"""
from .version import __version__  # noqa: E402

from .closedloop import ClosedLoopResult, run_closed_loop  # noqa: E402
from .compare import Comparison, compare  # noqa: E402
from .ocp.result import OptimalResult, Replan  # noqa: E402
from .ocp.solve import solve  # noqa: E402
from .ocp.warmstart import WarmStart  # noqa: E402
from .output import save  # noqa: E402
from .scenario import load_scenario  # noqa: E402
from .simulate import SimulationResult, simulate  # noqa: E402

__all__ = ["load_scenario", "simulate", "solve", "compare", "run_closed_loop", "save",
           "WarmStart", "SimulationResult", "OptimalResult", "Replan", "Comparison",
           "ClosedLoopResult", "__version__"]
