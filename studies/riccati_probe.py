"""What one interior-point iteration's linear algebra would cost in a solver of our own: the
collocation states condensed interval by interval, then a Riccati recursion over the nodes.

    python -m studies.riccati_probe [-N 100] [--repeat 50]

A probe for the README's *What cheaper iterations could give at N = 100*: IPOPT's MUMPS takes
about 28 ms an iteration on the default problem at N = 100 (a KKT system of 9,200 rows). This
times the structure-exploiting alternative on a synthetic system of the same shape (21 node
states, 8 controls, Radau degree 2: one interior collocation state of 21 per interval, its
last point the next node), with random, well-conditioned blocks. It measures cost, not
convergence: the blocks are not the NLP's.

Per interval k, the linearised collocation equations (42 rows) give the interior state v_k and
the next node x_k+1 from z_k = (x_k, u_k): M_k (v_k, x_k+1) + R_k z_k = r_k, so
x_k+1 = A_k x_k + B_k u_k + c_k (Biegler, *Nonlinear Programming*, SIAM 2010, ch. 10:
condensing the collocation equations). The interval's Lagrangian Hessian W_k over
(z_k, v_k, x_k+1) becomes the stage's H_k = T_k' W_k T_k, T_k the map from z_k. The stage
problems are then solved by the discrete-time Riccati recursion of an LQ problem (Rao, Wright
and Rawlings 1998, "Application of interior-point methods to model predictive control"),
with x_0 fixed (the initial state) and a terminal weight P_N.
"""
from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

NX, NU, NV = 21, 8, 21   # the default problem: node states, free valves, interior states


def synthetic(N: int, nx: int = NX, nu: int = NU, nv: int = NV, seed: int = 0) -> dict:
    """Random blocks of the default problem's shape: M well conditioned, W positive definite,
    the coupling small enough that the dynamics do not blow up over N intervals."""
    rng = np.random.default_rng(seed)
    nz, nw = nx + nu, nx + nu + nv + nx
    M = rng.standard_normal((N, nv + nx, nv + nx)) + 5 * np.eye(nv + nx)
    W = 0.1 * rng.standard_normal((N, nw, nw))
    return {"M": M, "R": 0.05 * rng.standard_normal((N, nv + nx, nz)),
            "r": rng.standard_normal((N, nv + nx, 1)),
            "W": W @ W.transpose(0, 2, 1) + np.eye(nw), "g": rng.standard_normal((N, nw, 1)),
            "P_N": np.eye(nx), "nx": nx, "nu": nu, "nv": nv}


def condense(s: dict):
    """Per interval, all at once: the dynamics (A, B, c), the interior states' map (V, v_c)
    and the stage's Hessian and gradient in z = (x, u)."""
    nx, nu, nv = s["nx"], s["nu"], s["nv"]
    nz, N = nx + nu, len(s["M"])
    sol = np.linalg.solve(s["M"], np.concatenate([-s["R"], s["r"]], axis=2))
    S, c0 = sol[:, :, :nz], sol[:, :, nz:]                  # (v, x1) = S z + c0
    T = np.concatenate([np.broadcast_to(np.eye(nz), (N, nz, nz)), S], axis=1)
    t0 = np.concatenate([np.zeros((N, nz, 1)), c0], axis=1)
    Tt = T.transpose(0, 2, 1)
    H = Tt @ s["W"] @ T
    h = Tt @ (s["g"] + s["W"] @ t0)
    return S[:, nv:, :nx], S[:, nv:, nx:], c0[:, nv:], S[:, :nv], c0[:, :nv], H, h


def riccati(A, B, c, H, h, P_N) -> tuple[np.ndarray, np.ndarray]:
    """min sum_k 1/2 z_k' H_k z_k + h_k' z_k + 1/2 x_N' P_N x_N, z_k = (x_k, u_k), subject to
    x_k+1 = A_k x_k + B_k u_k + c_k and x_0 = 0: the node states and controls (rows)."""
    N, nx, nu = len(A), A.shape[1], B.shape[2]
    P, p = P_N, np.zeros((nx, 1))
    K, kff = np.empty((N, nu, nx)), np.empty((N, nu, 1))
    for k in range(N - 1, -1, -1):
        AB = np.concatenate([A[k], B[k]], axis=1)
        Q = H[k] + AB.T @ P @ AB
        q = h[k] + AB.T @ (P @ c[k] + p)
        L = np.linalg.cholesky(Q[nx:, nx:])
        G = -np.linalg.solve(L.T, np.linalg.solve(L, np.concatenate([Q[nx:, :nx], q[nx:]], 1)))
        K[k], kff[k] = G[:, :nx], G[:, nx:]
        P = Q[:nx, :nx] + Q[nx:, :nx].T @ K[k]
        p = q[:nx] + Q[nx:, :nx].T @ kff[k]
    X, U = np.zeros((N + 1, nx)), np.zeros((N, nu))
    x = np.zeros((nx, 1))
    for k in range(N):
        u = K[k] @ x + kff[k]
        X[k], U[k] = x[:, 0], u[:, 0]
        x = A[k] @ x + B[k] @ u + c[k]
    X[N] = x[:, 0]
    return X, U


def step(s: dict):
    """One iteration's linear algebra: condense, recurse, recover the interior states."""
    A, B, c, V, vc, H, h = condense(s)
    X, U = riccati(A, B, c, H, h, s["P_N"])
    Z = np.concatenate([X[:-1], U], axis=1)[:, :, None]
    return X, U, (V @ Z + vc)[:, :, 0]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-N", type=int, default=100, help="control intervals (default 100)")
    ap.add_argument("--repeat", type=int, default=50, help="timed solves (default 50)")
    a = ap.parse_args(argv)
    s = synthetic(a.N)
    for _ in range(3):
        step(s)
    t = time.perf_counter()
    for _ in range(a.repeat):
        step(s)
    total = (time.perf_counter() - t) / a.repeat
    t = time.perf_counter()
    for _ in range(a.repeat):
        condense(s)
    batched = (time.perf_counter() - t) / a.repeat
    print(f"N = {a.N} ({NX} states, {NU} controls, {NV} interior states an interval): "
          f"{total * 1e3:.1f} ms a solve in numpy, {batched * 1e3:.1f} ms of it the batched "
          f"condensing, the rest the recursion's {2 * a.N} sequential steps")
    return 0


if __name__ == "__main__":
    sys.exit(main())
