"""A CasADi function evaluated straight into numpy arrays (CasADi's ``Function.buffer``).

Calling a ``ca.Function`` from Python turns every argument into a DM and every result back
into numpy; for a dense result of a few hundred thousand numbers (a case's sensitivities of
its states to the controls) that conversion costs more than the evaluation. A buffered
function is bound once to arrays it owns: a call copies the arguments in, evaluates in place
and hands out copies of the results, so nothing a caller keeps is overwritten by the next
call.
"""
from __future__ import annotations

import casadi as ca
import numpy as np


class Buffered:
    """``f``'s evaluation into numpy: ``Buffered(f)(*args)`` -> a list of arrays, each dense
    result in its matrix's shape (a column a vector's, 1 x 1 a scalar's), each sparse one as
    its nonzeros in CasADi's (column-major) order."""

    def __init__(self, f: ca.Function):
        self.f = f
        self._buf, self._eval = f.buffer()
        self._args = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
        self._res = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
        for i, a in enumerate(self._args):
            self._buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self._res):
            self._buf.set_res(i, memoryview(r))
        self._shapes = [self._shape(f.sparsity_out(i)) for i in range(f.n_out())]

    @staticmethod
    def _shape(sp: ca.Sparsity):
        """A dense result's shape in numpy (a scalar's (), a vector flat), None for a sparse
        one."""
        if not sp.is_dense():
            return None
        if sp.size2() == 1:
            return () if sp.size1() == 1 else (sp.size1(),)
        return (sp.size1(), sp.size2())

    def __call__(self, *args) -> list[np.ndarray]:
        for a, v in zip(self._args, args, strict=True):
            a[:] = np.ravel(v, order="F")
        self._eval()
        return [r.copy() if s is None else r.reshape(s, order="F").copy()
                for r, s in zip(self._res, self._shapes)]

    def stats(self) -> dict:
        """The last evaluation's statistics (a solver's status among them)."""
        return self._buf.stats()
