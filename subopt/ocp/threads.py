"""The OpenMP thread setting of the linear solver (MUMPS), applied where a solver is built.

One thread unless the user set ``OMP_NUM_THREADS``: with more, MUMPS's iteration path changed
with the machine's load, so the same scenario gave other iterates (and its wall time grew
when another job shared the cores: docs/performance.md, *Threads*). OpenMP reads the variable
when MUMPS's library is first loaded, which is when the first IPOPT solver is built, so it is
set then and not when subopt is imported. Every summary records it (``omp_num_threads``).
"""
from __future__ import annotations

import os

VARIABLE = "OMP_NUM_THREADS"
DEFAULT = "1"


def set_solver_threads() -> str:
    """Set the thread count for the solvers' OpenMP runtime unless the user has; return it."""
    return os.environ.setdefault(VARIABLE, DEFAULT)


def solver_threads() -> str | None:
    """The thread setting in force (None before any solver was built, if the user set none)."""
    return os.environ.get(VARIABLE)
