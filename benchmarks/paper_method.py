"""The paper's method, as a baseline: single shooting, an adaptive explicit Runge-Kutta 4(5)
integrator, the gradient from the adjoint equations, and a bound-constrained quasi-Newton loop.

Font et al. (2011) compute the optimal valve apertures with a descent method whose gradient
comes from the adjoint system, integrating the state with MATLAB's ode45. Here: scipy's RK45
(Dormand-Prince, the method of ode45) for the state and the adjoint, and L-BFGS-B for the
bounds 0 <= s, v <= 1. Same model (the NLP's: smoothing widths and quasi-static shut tanks),
same control grid and same objective as subopt's NLP; the pitch limit is a quadratic penalty,
inactive at the default optimum.

Adjoint (Pontryagin; e.g. Bryson & Ho, *Applied Optimal Control*, 1975, ch. 2): with
J = Phi(x(T)) + int L(x, z) dt + R(z) and x' = f(x, z),

    lambda' = -f_x^T lambda - L_x,   lambda(T) = Phi_x(x(T)),
    dJ/dz_k = int_{t_k}^{t_k+1} (f_z^T lambda + L_z) dt + dR/dz_k.
"""
from __future__ import annotations

import time

import casadi as ca
import numpy as np

from subopt.ocp.problem import INTEGRAL_TERMS, Problem

PENALTY = 1.0e4   # weight of the pitch-limit penalty [1/deg^2 per s, normalised by T]


class PaperMethod:
    """Objective and adjoint gradient of the single-shooting problem."""

    def __init__(self, prob: Problem, rtol: float = 1e-6, atol: float = 1e-8):
        from scipy.integrate import solve_ivp   # benchmark-only dependency (extra "bench")
        self.solve_ivp = solve_ivp
        self.prob, self.rtol, self.atol = prob, rtol, atol
        opt = prob.settings
        self.N, self.T = opt.intervals, opt.horizon
        self.h = self.T / self.N
        self.t_grid = np.linspace(0.0, self.T, self.N + 1)
        nx, nz = prob.nx, prob.nz
        x, z = ca.SX.sym("x", nx), ca.SX.sym("z", nz)
        uf = ca.SX.sym("uf", prob.model.u.numel())
        w = ca.SX.sym("w", prob.model.w.numel())
        on, lam = ca.SX.sym("on"), ca.SX.sym("lam", nx)
        Wv = ca.DM([getattr(opt.weights, n) for n in INTEGRAL_TERMS])
        L = ca.dot(Wv, prob.stage_cost(x, z, on))
        if opt.pitch_max is not None:
            excess = ca.fmax(x[4] - opt.pitch_max, 0) / (np.pi / 180)
            L += PENALTY * excess ** 2 / self.T
        xdot = prob.f(x, z, uf, w)
        H = ca.dot(lam, xdot) + L
        self.rhs = ca.Function("rhs", [x, z, uf, w, on], [xdot, L])
        self.adj = ca.Function("adj", [x, z, uf, w, on, lam],
                               [-ca.gradient(H, x), ca.gradient(H, z)])
        xT = ca.SX.sym("xT", nx)
        phi = prob.terminal_cost(xT)
        self.phi = ca.Function("phi", [xT], [phi, ca.gradient(phi, xT)])
        self.lo = np.array([c.lower for c in prob.free] * self.N)
        self.hi = np.array([c.upper for c in prob.free] * self.N)
        self.evaluations = 0
        self.rhs_calls = 0

    def _interval(self, k: int):
        t = self.t_grid[k]
        on = 1.0 if t >= self.prob.settings.pitch_tracking_from else 0.0
        return self.prob.fixed_controls(t), self.prob.inputs(t), on

    def objective_and_gradient(self, zflat: np.ndarray) -> tuple[float, np.ndarray]:
        prob, nx, nz = self.prob, self.prob.nx, self.prob.nz
        Z = zflat.reshape(self.N, nz)
        self.evaluations += 1
        # forward sweep: the state and the running cost, interval by interval (z is constant)
        x, J, dense = np.array(prob.x0, dtype=float), 0.0, []
        for k in range(self.N):
            uf, w, on = self._interval(k)

            def fwd(t, y, z=Z[k], uf=uf, w=w, on=on):
                self.rhs_calls += 1
                xd, L = self.rhs(y[:nx], z, uf, w, on)
                return np.append(np.array(xd).ravel(), float(L))

            sol = self.solve_ivp(fwd, (self.t_grid[k], self.t_grid[k + 1]), np.append(x, 0.0),
                                 method="RK45", rtol=self.rtol, atol=self.atol, dense_output=True)
            if not sol.success:
                return np.inf, np.zeros_like(zflat)
            dense.append(sol.sol)
            x, J = sol.y[:nx, -1], J + sol.y[nx, -1]
        phi, dphi = self.phi(x)
        J += float(phi)
        # valve-rate term, explicit in z
        opt = prob.settings
        dZ = np.diff(Z, axis=0) / self.h
        J += opt.weights.rate * float(np.sum(dZ ** 2) * self.h) / max(nz, 1) / self.T
        g = np.zeros((self.N, nz))
        c = 2 * opt.weights.rate / self.h / max(nz, 1) / self.T
        g[1:] += c * (Z[1:] - Z[:-1])
        g[:-1] -= c * (Z[1:] - Z[:-1])
        # backward sweep: the adjoint and the gradient integrals
        lam = np.array(dphi, dtype=float).ravel()
        for k in reversed(range(self.N)):
            uf, w, on = self._interval(k)

            def bwd(t, y, z=Z[k], uf=uf, w=w, on=on, xs=dense[k]):
                self.rhs_calls += 1
                dl, dz = self.adj(xs(t)[:nx], z, uf, w, on, y[:nx])
                return np.concatenate([np.array(dl).ravel(), -np.array(dz).ravel()])

            sol = self.solve_ivp(bwd, (self.t_grid[k + 1], self.t_grid[k]),
                                 np.append(lam, np.zeros(nz)), method="RK45",
                                 rtol=self.rtol, atol=self.atol)
            if not sol.success:
                return np.inf, np.zeros_like(zflat)
            lam = sol.y[:nx, -1]
            g[k] += sol.y[nx:, -1]
        return J, g.ravel()

    def solve(self, z0: np.ndarray, target: float, time_cap: float) -> dict:
        """L-BFGS-B until the objective is within 0.1 % of ``target`` or ``time_cap`` [s]."""
        from scipy.optimize import minimize
        t0 = time.perf_counter()
        best = {"J": np.inf, "reached": False, "capped": False, "iterations": 0}

        def fg(zf):
            J, g = self.objective_and_gradient(zf)
            if J < best["J"]:
                best["J"] = J
            if J <= target * (1 + 1e-3):
                best["reached"], best["time_s"] = True, time.perf_counter() - t0
            return J, g

        def stop(xk):
            best["iterations"] += 1
            if best["reached"]:
                raise StopIteration
            if time.perf_counter() - t0 > time_cap:
                best["capped"] = True
                raise StopIteration

        minimize(fg, z0, jac=True, method="L-BFGS-B", bounds=list(zip(self.lo, self.hi)),
                 callback=stop, options={"maxiter": 100000, "maxfun": 100000})
        wall = time.perf_counter() - t0
        best.setdefault("time_s", wall)
        best.update(wall_s=wall, evaluations=self.evaluations, rhs_calls=self.rhs_calls)
        return best


def check_gradient(prob: Problem, z: np.ndarray, eps: float = 1e-6, idx=(0, 1, 5)) -> list:
    """Adjoint gradient against central differences at a few entries (relative errors)."""
    pm = PaperMethod(prob, rtol=1e-10, atol=1e-12)
    _, g = pm.objective_and_gradient(z)
    out = []
    for i in idx:
        e = np.zeros_like(z)
        e[i] = eps
        fd = (pm.objective_and_gradient(z + e)[0] - pm.objective_and_gradient(z - e)[0]) / (2 * eps)
        out.append(abs(fd - g[i]) / max(abs(fd), 1e-12))
    return out
