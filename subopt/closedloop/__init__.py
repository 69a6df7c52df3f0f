"""The closed loop (``subopt mpc``): a controller that re-plans from the measured state every
interval, against a plant that is not its model.

As do-mpc separates them, each piece is its own module: ``plant.py`` (the real boat: the full
simulation model with its own vessel, faults, disturbances and measurement noise),
``controller.py`` (the re-plan: the scenario's NLP on a moving window, solved to tolerance, or
one real-time iteration in ``rti.py``), ``loop.py`` (the two in turn, and what is measured on
the same plant: the closed loop, the open-loop plan, the standard manoeuvre).
"""
from .loop import ClosedLoopResult, run_closed_loop

__all__ = ["ClosedLoopResult", "run_closed_loop"]
