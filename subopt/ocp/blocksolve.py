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
        row_of, col_of = np.empty(self.n, dtype=int), np.empty(self.n, dtype=int)
        row_at, col_at = np.empty(self.n, dtype=int), np.empty(self.n, dtype=int)
        for i in range(nb):
            r = rowperm[rowblock[i]:rowblock[i + 1]]
            c = colperm[colblock[i]:colblock[i + 1]]
            row_of[r], col_of[c] = i, i
            row_at[r], col_at[c] = np.arange(len(r)), np.arange(len(c))
        rb, cb = row_of[rows], col_of[cols]
        if np.all(cb <= rb):
            order = range(nb)            # lower: each block needs the blocks before it
        elif np.all(cb >= rb):
            order = range(nb - 1, -1, -1)
        else:
            raise ValueError("a pattern with no block triangular form")
        self._blocks = []
        for i in order:
            r = rowperm[rowblock[i]:rowblock[i + 1]]
            c = colperm[colblock[i]:colblock[i + 1]]
            mine = np.flatnonzero(rb == i)
            diag = mine[cb[mine] == i]
            off = mine[cb[mine] != i]
            off_cols = np.unique(cols[off])
            self._blocks.append(_Block(r, c, diag, row_at[rows[diag]], col_at[cols[diag]],
                                       off, off_cols, row_at[rows[off]],
                                       np.searchsorted(off_cols, cols[off])))
        self._gather()

    def _gather(self) -> None:
        """Where every block's nonzeros go in one array for all diagonal blocks (a stack of
        equal squares, inverted in one call, or their sizes laid end to end) and one for all
        couplings (each block's rows by its coupled columns, laid end to end)."""
        sizes = [len(b.rows) for b in self._blocks]
        self._equal = len(set(sizes)) == 1
        diag_at, off_at, diag_nz, off_nz = [], [], [], []
        start = off_start = 0
        for i, blk in enumerate(self._blocks):
            s = len(blk.rows)
            if self._equal:
                diag_at.append(np.stack([np.full(len(blk.diag), i), blk.diag_r, blk.diag_c]))
            else:
                diag_at.append(start + blk.diag_r * s + blk.diag_c)
                blk.diag_slice = slice(start, start + s * s)
            start += s * s
            width = len(blk.off_cols)
            off_at.append(off_start + blk.off_r * width + blk.off_c)
            blk.off_slice = slice(off_start, off_start + s * width)
            off_start += s * width
            diag_nz.append(blk.diag)
            off_nz.append(blk.off)
        if self._equal:
            self._diag_shape = (len(sizes), sizes[0], sizes[0])
            self._diag_at = tuple(np.concatenate(diag_at, axis=1))
        else:
            self._diag_shape = (start,)
            self._diag_at = np.concatenate(diag_at)
        self._off_size, self._off_at = off_start, np.concatenate(off_at)
        self._diag_nz, self._off_nz = np.concatenate(diag_nz), np.concatenate(off_nz)

    def _diagonal_blocks(self, D: np.ndarray):
        for blk in self._blocks:
            s = len(blk.rows)
            yield D[blk.diag_slice].reshape(s, s)

    def factorise(self, nonzeros: np.ndarray) -> list:
        """A's numbers (its nonzeros in CasADi's column-major order): each diagonal block
        inverted (dense LU with partial pivoting), each block's coupling to the others: the
        factors ``solve`` takes."""
        D = np.zeros(self._diag_shape)
        D[self._diag_at] = nonzeros[self._diag_nz]
        C = np.zeros(self._off_size)
        C[self._off_at] = nonzeros[self._off_nz]
        inverses = np.linalg.inv(D) if self._equal else [np.linalg.inv(d) for d in
                                                         self._diagonal_blocks(D)]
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
    """One diagonal block: its rows and columns (original numbering), where its own and its
    coupling nonzeros sit among A's and inside the block's dense matrices."""

    __slots__ = ("rows", "cols", "diag", "diag_r", "diag_c", "off", "off_cols", "off_r",
                 "off_c", "diag_slice", "off_slice")

    def __init__(self, rows, cols, diag, diag_r, diag_c, off, off_cols, off_r, off_c):
        self.rows, self.cols = rows, cols
        self.diag, self.diag_r, self.diag_c = diag, diag_r, diag_c
        self.off, self.off_cols, self.off_r, self.off_c = off, off_cols, off_r, off_c
