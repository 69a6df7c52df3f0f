"""The optimal-control problem (the paper's eq. 15): definition, transcriptions, solvers.

From the bottom: ``problem`` (the problem, defined once), ``core`` (the small NLP: variables,
named parameters, scaled and soft constraints, objective, solver, a primal-dual start; the one
module that speaks to CasADi's Opti), ``phases`` (what every phase gets: bounds, scaling,
guess; the phase after the horizon), ``transcription`` (collocation, multiple shooting),
``nlp`` (a scenario's NLP composed on the core), ``window`` and ``robust`` (its compositions:
a moving window, several cases on shared controls), ``solve`` (the passes, the warm starts,
the answer re-simulated; its ``solve`` is the package's, ``subopt.solve``). docs/solving.md,
*The core*.
"""
from .core import Core, Iterate, Parameters, SoftRow, SoftViolation, Symbols
from .nlp import Nlp, PathRow
from .phases import Phase
from .problem import ControlSchedule, Problem, build_problem
from .result import OptimalResult, Replan
from .robust import RobustNlp
from .status import EXIT_CODES, STATUSES, USABLE
from .warmstart import WarmStart
from .window import WindowNlp

__all__ = ["Core", "Iterate", "Parameters", "SoftRow", "SoftViolation", "Symbols", "Nlp", "PathRow", "Phase",
           "Problem", "build_problem", "ControlSchedule", "OptimalResult", "Replan",
           "RobustNlp", "WindowNlp", "WarmStart", "EXIT_CODES", "STATUSES", "USABLE"]
