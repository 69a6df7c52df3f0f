"""subopt: optimal blowing and venting of submarine ballast tanks.

The Python API follows a scenario from its file to results::

    from subopt import load_scenario, simulate
    sc = load_scenario("scenarios/blow_test.yaml")
    result = simulate(sc)
    result["MBT2.water_expelled_kg"]
"""
__version__ = "0.1.0"

from .scenario import load_scenario  # noqa: E402
from .simulate import simulate  # noqa: E402

__all__ = ["load_scenario", "simulate", "__version__"]
