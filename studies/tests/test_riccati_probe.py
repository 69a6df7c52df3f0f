"""The Riccati probe (``benchmarks/riccati_probe.py``) solves the problem it times: its answer
is the dense KKT solution of the uncondensed problem (node states, controls and interior
states, the collocation rows as constraints)."""
import importlib

import numpy as np



def test_the_riccati_step_is_the_dense_kkt_solution():
    probe = importlib.import_module("studies.riccati_probe")
    N, nx, nu, nv = 4, 3, 2, 3
    s = probe.synthetic(N, nx=nx, nu=nu, nv=nv, seed=1)
    X, U, V = probe.step(s)
    n_x, n_u = (N + 1) * nx, N * nu
    nw = n_x + n_u + N * nv
    cols = np.arange(nw)
    x_, u_, v_ = (lambda k: cols[k * nx:(k + 1) * nx], lambda k: cols[n_x + k * nu:n_x + (k + 1) * nu],
                  lambda k: cols[n_x + n_u + k * nv:n_x + n_u + (k + 1) * nv])
    Q, q = np.zeros((nw, nw)), np.zeros(nw)
    E, e = np.zeros((nx + N * (nv + nx), nw)), np.zeros(nx + N * (nv + nx))
    E[:nx, x_(0)] = np.eye(nx)                                         # x_0 = 0
    for k in range(N):
        y = np.r_[x_(k), u_(k), v_(k), x_(k + 1)]                      # the interval's W_k
        Q[np.ix_(y, y)] += s["W"][k]
        q[y] += s["g"][k][:, 0]
        rows = slice(nx + k * (nv + nx), nx + (k + 1) * (nv + nx))     # M (v, x1) + R z = r
        E[rows, np.r_[v_(k), x_(k + 1)]] = s["M"][k]
        E[rows, np.r_[x_(k), u_(k)]] = s["R"][k]
        e[rows] = s["r"][k][:, 0]
    Q[np.ix_(x_(N), x_(N))] += s["P_N"]
    kkt = np.block([[Q, E.T], [E, np.zeros((len(e), len(e)))]])
    w = np.linalg.solve(kkt, np.concatenate([-q, e]))[:nw]
    assert np.allclose(X.ravel(), w[:n_x], atol=1e-10)
    assert np.allclose(U.ravel(), w[n_x:n_x + n_u], atol=1e-10)
    assert np.allclose(V.ravel(), w[n_x + n_u:], atol=1e-10)
