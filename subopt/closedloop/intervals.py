"""Where each interval's variables and equations are in the NLP: the map from the collocation
NLP's decision vector to the stages of an optimal-control QP (``stagewise.py``).

Interval k's local vector is (x_k, u_k-1, u_k, v_k, x_k+1): its start node, the previous
interval's controls (the rate penalty couples them: each stage's state carries them, as
FATROP's transcription carries the controls), its own controls, its inner collocation states,
and its end node, which with Radau points sharing the end (``transcription.Collocation``) is
the next interval's start. Interval k's equations (its collocation residuals) are as many as
its unknowns (v_k, x_k+1). Every nonzero of the objective's Hessian couples two variables of
one interval; every gradient entry goes to a variable's first interval.
"""
from __future__ import annotations

import casadi as ca
import numpy as np


class NotStagewise(Exception):
    """The NLP's equations are not interval by interval (another transcription's rows)."""


class Intervals:
    """Where each interval's variables and equations are in the NLP's decision vector and
    its equation rows. Interval k's local vector is (x_k, u_k-1, u_k, v_k, x_k+1): ``L[k]``
    its positions (-1 where u_k-1 does not exist, k = 0)."""

    def __init__(self, nlp, H_sparsity: ca.Sparsity, A_sparsity: ca.Sparsity):
        core, ph = nlp.core, nlp.phase
        if len(nlp.phases) != 1 or ph.ZP or not ph.XC:
            raise NotStagewise("more than one phase, carried controls or no inner states")
        n = core.shape[0]
        X = [core.positions([x]) for x in ph.X]
        U = [core.positions([z]) for z in ph.Z]
        V = [core.positions([v]) for v in ph.XC]
        self.N, self.nx, self.nu, self.nv = len(U), len(X[0]), len(U[0]), len(V[0])
        N, nx, nu = self.N, self.nx, self.nu
        self.nz = nx + 2 * nu                       # the stage's (x, u_prev, u)
        self.nL = self.nz + self.nv + nx
        L = np.full((N, self.nL), -1)
        for k in range(N):
            L[k, :nx] = X[k]
            if k:
                L[k, nx:nx + nu] = U[k - 1]
            L[k, nx + nu:self.nz] = U[k]
            L[k, self.nz:self.nz + self.nv] = V[k]
            L[k, self.nz + self.nv:] = X[k + 1]
        self.L, self.n = L, n
        self.component = np.concatenate([np.arange(self.nv) % nx, np.arange(nx)])
        """The state component of each of v_k, x_k+1's local positions."""
        self._membership()
        self.hessian = self._pairs(*(np.array(a) for a in H_sparsity.get_triplet()))
        self._equations(A_sparsity)

    def component_of(self, var: int) -> int:
        """The state component a state variable (a node's or an inner point's) is."""
        j = int(self.first[var, 1])
        if j < self.nx:
            return j
        if j < self.nz:
            raise ValueError(f"variable {var} is a control")
        return int(self.component[j - self.nz])

    def _membership(self) -> None:
        """For each variable, the (at most two) intervals it belongs to and its local
        position in each; the gradient's entries go to the first."""
        n, N = self.n, self.N
        self.first = np.full((n, 2), -1)      # (interval, local position)
        self.second = np.full((n, 2), -1)
        for k in range(N):
            for j in np.flatnonzero(self.L[k] >= 0):
                v = self.L[k, j]
                slot = self.first if self.first[v, 0] < 0 else self.second
                slot[v] = (k, j)
        if np.any(self.first[:, 0] < 0):
            raise NotStagewise("a variable outside every interval")

    def _pairs(self, r: np.ndarray, c: np.ndarray):
        """Each Hessian nonzero's (interval, local row, local column): the first interval
        holding both variables."""
        out = np.full((len(r), 3), -1)
        for a in (self.first, self.second):
            for b in (self.first, self.second):
                ok = (a[r, 0] >= 0) & (a[r, 0] == b[c, 0]) & ((out[:, 0] < 0) | (a[r, 0] < out[:, 0]))
                out[ok] = np.stack([a[r, 0], a[r, 1], b[c, 1]], 1)[ok]
        if np.any(out[:, 0] < 0):
            raise NotStagewise("the objective couples variables of intervals apart")
        return out[:, 0], out[:, 1], out[:, 2]

    def _equations(self, A_sparsity: ca.Sparsity) -> None:
        """The equation rows of each interval (its unknowns v_k, x_k+1 as many), and each
        nonzero's (interval, local row, local column)."""
        N = self.N
        r, c = (np.array(a) for a in A_sparsity.get_triplet())
        # a row belongs to the latest interval of its variables, each variable's first (a
        # node x_k+1 is interval k's end, u_k interval k's before it is k+1's u_prev)
        owner = self.first[:, 0].copy()
        owner[self.L[0, :self.nx]] = -1
        row_k = np.full(A_sparsity.size1(), -1)
        np.maximum.at(row_k, r, owner[c])
        nW = self.nv + self.nx
        if row_k.min() < 0 or np.any(np.bincount(row_k, minlength=N) != nW):
            raise NotStagewise("an interval's equations are not as many as its unknowns")
        order = np.argsort(row_k, kind="stable")
        local_row = np.empty(len(row_k), int)
        local_row[order] = np.tile(np.arange(nW), N)
        self.rows = order.reshape(N, nW)
        k = row_k[r]
        col = np.where(self.first[c, 0] == k, self.first[c, 1],
                       np.where(self.second[c, 0] == k, self.second[c, 1], -1))
        if np.any(col < 0) or np.any((col >= self.nx) & (col < self.nx + self.nu)):
            raise NotStagewise("an equation outside its interval")
        self.equations = (row_k[r], local_row[r], col)
