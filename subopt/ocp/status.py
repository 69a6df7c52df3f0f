"""One status vocabulary for every solver (summary.json, exit codes, plot titles).

=================  ===================================================  =========
status             meaning                                              exit code
=================  ===================================================  =========
``converged``      the solver met its tolerance                         0
``acceptable``     met IPOPT's looser "acceptable" tolerances only      3
``limit``          stopped at the iteration or time limit               4
``infeasible``     the constraints cannot be met (or restoration fail)  5
``invalid_number`` a function gave NaN or Inf                           6
``error``          any other solver failure                             7
``inconsistent``   converged, but its re-simulation departs from the    8
                   NLP beyond the stated tolerance (``consistency``)
``fallback``       a closed loop (``subopt mpc``) ran to its end, but   9
                   some re-plan failed and the previous plan was applied
``interrupted``    stopped by Ctrl-C or SIGTERM (the last iterate)      130
=================  ===================================================  =========
"""
from __future__ import annotations

STATUSES = ("converged", "acceptable", "limit", "infeasible", "invalid_number", "error",
            "inconsistent", "fallback", "interrupted")
USABLE = ("converged", "acceptable")
"""Statuses whose answer a next step may start from (a staged solve, a re-plan, compare)."""
EXIT_CODES = {"converged": 0, "acceptable": 3, "limit": 4, "infeasible": 5,
              "invalid_number": 6, "error": 7, "inconsistent": 8, "fallback": 9,
              "interrupted": 130}

_IPOPT = {
    "Solve_Succeeded": "converged",
    "Solved_To_Acceptable_Level": "acceptable",
    "Maximum_Iterations_Exceeded": "limit",
    "Maximum_CpuTime_Exceeded": "limit",
    "Maximum_WallTime_Exceeded": "limit",
    "Infeasible_Problem_Detected": "infeasible",
    "Restoration_Failed": "infeasible",
    "Invalid_Number_Detected": "invalid_number",
    "User_Requested_Stop": "interrupted",
}
_UNIFIED = {"SOLVER_RET_SUCCESS": "converged", "SOLVER_RET_LIMITED": "limit",
            "SOLVER_RET_NAN": "invalid_number", "SOLVER_RET_INFEASIBLE": "infeasible"}


def map_status(stats: dict, max_iterations: int | None = None) -> str:
    """One vocabulary from IPOPT's or FATROP's own return status. FATROP reports only a
    number; a failure at the iteration limit is ``limit``."""
    rs = str(stats.get("return_status", ""))
    if rs in _IPOPT:
        return _IPOPT[rs]
    if stats.get("success"):
        return "converged"
    low = rs.lower()
    if "iter" in low or "time" in low:
        return "limit"
    if "infeas" in low:
        return "infeasible"
    if "nan" in low or "invalid_number" in low:
        return "invalid_number"
    if (rs.lstrip("-").isdigit() and max_iterations is not None
            and int(stats.get("iter_count", 0)) >= max_iterations):   # FATROP: a bare number
        return "limit"
    return _UNIFIED.get(str(stats.get("unified_return_status", "")), "error")
