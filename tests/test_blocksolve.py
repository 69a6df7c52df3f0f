"""Linear systems solved through their block triangular form (``ocp/blocksolve.py``), and
CasADi functions evaluated into numpy buffers (``ocp/buffered.py``): the decomposed robust
solve's linear algebra.

Asserted: on patterns of each kind the solve gives what a dense solve gives (lower and upper
block triangular, blocks of one size and of several, one right-hand side and many); a
factorisation is the matrix it was given, not the last one factorised; a pattern that is
not block triangular is refused (a case of the default rise, condensed through it:
test_decomposed.py); a buffered function gives what the function gives, in numpy's shapes,
and a result kept is not overwritten by the next call.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from subopt.ocp.blocksolve import BlockTriangular
from subopt.ocp.buffered import Buffered


def block_matrix(sizes, upper=False, seed=0):
    """A random block triangular matrix (well conditioned blocks, sparse couplings to the
    block before), shuffled so that its form has to be found."""
    rng = np.random.default_rng(seed)
    n = sum(sizes)
    A = np.zeros((n, n))
    starts = np.cumsum([0, *sizes])
    for i, s in enumerate(sizes):
        a, b = starts[i], starts[i + 1]
        A[a:b, a:b] = rng.standard_normal((s, s)) + 4 * s * np.eye(s)
        if i:
            p = starts[i - 1]
            A[a, p:a] = rng.standard_normal(a - p)   # one row coupled to the block before
    if upper:
        A = A.T
    rows, cols = rng.permutation(n), rng.permutation(n)
    return A[np.ix_(rows, cols)]


def solver_of(A):
    sp = ca.DM(A).sparsity()
    return BlockTriangular(sp), np.array(ca.DM(A).nonzeros())


@pytest.mark.parametrize("sizes, upper", [((3, 3, 3, 3), False), ((2, 5, 1, 4), False),
                                          ((3, 3, 3), True), ((1, 4, 2), True)])
def test_the_block_solve_equals_a_dense_solve(sizes, upper):
    A = block_matrix(sizes, upper)
    bt, nz = solver_of(A)
    factors = bt.factorise(nz)
    rng = np.random.default_rng(1)
    b, B = rng.standard_normal(len(A)), rng.standard_normal((len(A), 7))
    np.testing.assert_allclose(bt.solve(factors, b), np.linalg.solve(A, b), rtol=1e-12,
                               atol=1e-12)
    np.testing.assert_allclose(bt.solve(factors, B), np.linalg.solve(A, B), rtol=1e-12,
                               atol=1e-12)


def test_a_factorisation_solves_with_its_own_matrix_after_another_one():
    A1 = block_matrix((3, 3, 3), seed=2)
    A2 = A1.copy()
    A2[A2 != 0] *= 1.5
    bt, nz1 = solver_of(A1)
    f1 = bt.factorise(nz1)
    bt.factorise(np.array(ca.DM(A2).nonzeros()))
    b = np.arange(len(A1), dtype=float)
    np.testing.assert_allclose(bt.solve(f1, b), np.linalg.solve(A1, b), rtol=1e-12)


def test_a_pattern_without_a_block_triangular_form_is_refused():
    with pytest.raises(ValueError, match="structurally singular"):
        BlockTriangular(ca.Sparsity.triplet(3, 3, [0, 1, 2], [0, 0, 1]))


def test_a_buffered_function_gives_the_function_s_results_and_keeps_none_of_them():
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p", 2)
    f = ca.Function("f", [x, p], [ca.sum1(x) * p[0], x * p[1], ca.vertcat(x.T, 2 * x.T),
                                  ca.diag(x)])
    b = Buffered(f)
    a1, a2 = np.array([1.0, 2.0, 3.0]), np.array([0.5, -2.0])
    first = b(a1, a2)
    s, v, M, d = first
    assert s.shape == () and float(s) == pytest.approx(3.0)
    np.testing.assert_array_equal(v, [-2.0, -4.0, -6.0])
    np.testing.assert_array_equal(M, np.array(f(a1, a2)[2]))
    np.testing.assert_array_equal(d, np.array(ca.DM(f(a1, a2)[3]).nonzeros()))
    b(2 * a1, a2)
    np.testing.assert_array_equal(first[1], [-2.0, -4.0, -6.0])
