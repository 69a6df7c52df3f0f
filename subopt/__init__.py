"""subopt: optimal blowing and venting of submarine ballast tanks.

The Python API follows a scenario from its file to results::

    from subopt import load_scenario, simulate, solve
    sc = load_scenario("scenarios/blow_test.yaml")
    result = simulate(sc)
    result["MBT2.water_expelled_kg"]

    rise = load_scenario("scenarios/emergency_rise.yaml")
    r = solve(rise)                                  # README, "Python API"
    r.status, r.objective, r.value("MBT3.blow")
    again = r.replan(roll=0.001, depth=0.1)          # rad, m: an on-board re-plan
"""
__version__ = "0.1.0"

import os as _os

# One OpenMP thread for MUMPS unless the user says otherwise, set before CasADi loads its
# solvers. Measured (N = 10 blow-only, another job on the second core): IPOPT's linear algebra
# took 16.9 s of wall time for 4.1 s of CPU with the default threads, 4.7 s for 4.5 s with one.
# It also makes the iteration path independent of the machine's load (determinism).
_os.environ.setdefault("OMP_NUM_THREADS", "1")

from .compare import compare  # noqa: E402
from .ocp.solve import solve  # noqa: E402
from .scenario import load_scenario  # noqa: E402
from .simulate import simulate  # noqa: E402

__all__ = ["load_scenario", "simulate", "solve", "compare", "__version__"]
