"""Linear systems of a transcription's equations in their states, solved block by block.

A collocation's (or a shooting's) equations in its states, the controls and the initial state
fixed, are block triangular: the states of interval k depend on those of the intervals before
it, never after. The Dulmage-Mendelsohn decomposition of the Jacobian's pattern (CasADi's
``Sparsity.btf``; Pothen & Fan 1990, "Computing the block triangular form of a sparse
matrix", ACM TOMS 16(4)) finds those blocks without being told the transcription: for the
default rise, 30 blocks of 42 equations. Factorised, each diagonal block is a small dense
matrix, and a solve is one substitution through the blocks with dense products, so many
right-hand sides (the states' response to every control) cost little more than one, and a
factorisation is kept for as many solves as its user wants (the chord steps of a
restoration), where CasADi's ``Linsol.solve`` factorises again at every call.
"""
from __future__ import annotations

import casadi as ca
import numpy as np


class BlockTriangular:
    """Solves A x = b for square matrices A of one pattern with a block triangular form:
    ``factors = factorise(nonzeros)`` once per matrix (its nonzeros in CasADi's order), then
    ``solve(factors, b)`` for any number of right-hand sides (b of shape (n,) or (n, k))."""

    def __init__(self, sparsity: ca.Sparsity):
        if sparsity.size1() != sparsity.size2():
            raise ValueError("a block triangular solve needs a square matrix")
        self.n = sparsity.size1()
        nb, rowperm, colperm, rowblock, colblock, _, _ = sparsity.btf()
        rowperm, colperm = np.array(rowperm, dtype=int), np.array(colperm, dtype=int)
        rows, cols = (np.array(v, dtype=int) for v in sparsity.get_triplet())
        if not np.array_equal(rowblock, colblock):
            raise ValueError("a structurally singular matrix (its blocks are not square)")
        # each original row and column -> its block, and its place in the block
        spans = [(rowperm[rowblock[i]:rowblock[i + 1]], colperm[colblock[i]:colblock[i + 1]])
                 for i in range(nb)]
        row_of, col_of = np.empty(self.n, dtype=int), np.empty(self.n, dtype=int)
        row_at, col_at = np.empty(self.n, dtype=int), np.empty(self.n, dtype=int)
        for i, (r, c) in enumerate(spans):
            row_of[r], col_of[c] = i, i
            row_at[r], col_at[c] = np.arange(len(r)), np.arange(len(c))
        rb, cb = row_of[rows], col_of[cols]
        if np.all(cb <= rb):
            order = range(nb)            # lower: each block needs the blocks before it
        elif np.all(cb >= rb):
            order = range(nb - 1, -1, -1)
        else:
            raise ValueError("a pattern with no block triangular form")
        # every diagonal block's nonzeros in one array, the blocks' squares laid end to end
        # (equal squares: a stack, inverted in one call), and every coupling's in another
        self._blocks, diag_at, off_at, diag_nz, off_nz = [], [], [], [], []
        start = off_start = 0
        for i in order:
            r, c = spans[i]
            mine = np.flatnonzero(rb == i)
            diag, off = mine[cb[mine] == i], mine[cb[mine] != i]
            off_cols = np.unique(cols[off])
            s, width = len(r), len(off_cols)
            diag_at.append(start + row_at[rows[diag]] * s + col_at[cols[diag]])
            off_at.append(off_start + row_at[rows[off]] * width
                          + np.searchsorted(off_cols, cols[off]))
            diag_nz.append(diag)
            off_nz.append(off)
            self._blocks.append(_Block(r, c, off_cols, slice(start, start + s * s),
                                       slice(off_start, off_start + s * width)))
            start, off_start = start + s * s, off_start + s * width
        self._diag_size, self._off_size = start, off_start
        self._diag_at, self._off_at = np.concatenate(diag_at), np.concatenate(off_at)
        self._diag_nz, self._off_nz = np.concatenate(diag_nz), np.concatenate(off_nz)
        sizes = {len(blk.rows) for blk in self._blocks}
        self._stack = (nb, *sizes, *sizes) if len(sizes) == 1 else None

    def factorise(self, nonzeros: np.ndarray) -> list:
        """A's numbers (its nonzeros in CasADi's column-major order): each diagonal block
        inverted (dense LU with partial pivoting), each block's coupling to the others: the
        factors ``solve`` takes."""
        D = np.zeros(self._diag_size)
        D[self._diag_at] = nonzeros[self._diag_nz]
        C = np.zeros(self._off_size)
        C[self._off_at] = nonzeros[self._off_nz]
        if self._stack is not None:
            inverses = np.linalg.inv(D.reshape(self._stack))
        else:
            inverses = [np.linalg.inv(D[blk.diag_slice].reshape(len(blk.rows), -1))
                        for blk in self._blocks]
        return [(inv, C[blk.off_slice].reshape(len(blk.rows), -1))
                for blk, inv in zip(self._blocks, inverses)]

    def solve(self, factors: list, b: np.ndarray) -> np.ndarray:
        """x with A x = b, A given by its ``factors``."""
        x = np.zeros(np.shape(b))
        for blk, (inv, C) in zip(self._blocks, factors):
            rhs = b[blk.rows]
            if len(blk.off_cols):
                rhs = rhs - C @ x[blk.off_cols]
            x[blk.cols] = inv @ rhs
        return x


class _Block:
    """One diagonal block: its rows and columns (original numbering), the columns it is
    coupled to, and where its square and its coupling sit in ``factorise``'s arrays."""

    __slots__ = ("cols", "diag_slice", "off_cols", "off_slice", "rows")

    def __init__(self, rows, cols, off_cols, diag_slice, off_slice):
        self.rows, self.cols, self.off_cols = rows, cols, off_cols
        self.diag_slice, self.off_slice = diag_slice, off_slice
