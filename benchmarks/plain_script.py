"""The plain script, as a baseline: the optimal-control problem as a user would first write it.

Opti, MX, Radau collocation written out in a loop, IPOPT with MUMPS; no scaling, no feasibility
pass, no staging (blow+vent at once), no expansion, no code generation. It uses subopt's model
and objective (``Problem``: the same right-hand side, integrands and weights) and starts from
the same simulated standard rise, so only the way the NLP is posed and solved differs.
"""
from __future__ import annotations

import time

import casadi as ca
import numpy as np

from subopt.ocp.problem import INTEGRAL_TERMS, build_problem
from subopt.ocp.status import map_status
from subopt.ocp.transcription import collocation_coefficients


def plain_script(sc, opt, standard, cap_s: float) -> dict:
    t0 = time.perf_counter()
    prob = build_problem(sc, opt)
    N, T, d = opt.intervals, opt.horizon, opt.degree
    h = T / N
    tau, C, D, B = collocation_coefficients(d, opt.scheme)
    guess = standard.states_at(prob.state_names, np.linspace(0, T, N * (d + 1) + 1))
    Wv = ca.DM([getattr(opt.weights, k) for k in INTEGRAL_TERMS])
    opti = ca.Opti()
    X = opti.variable(prob.nx, N + 1)
    Zv = opti.variable(prob.nz, N)
    opti.subject_to(X[:, 0] == prob.x0)
    J = 0
    for k in range(N):
        t = k * h
        uf, w = prob.fixed_controls(t), prob.inputs(t)
        on = 1.0 if t >= opt.pitch_tracking_from else 0.0
        Xc = opti.variable(prob.nx, d)
        opti.set_initial(Xc, guess[k * (d + 1) + 1:(k + 1) * (d + 1)].T)
        Xall = ca.horzcat(X[:, k], Xc)
        for j in range(d):
            opti.subject_to(h * prob.f(Xc[:, j], Zv[:, k], uf, w) == Xall @ C[:, j])
            J += B[j] * h * ca.dot(Wv, prob.stage_cost(Xc[:, j], Zv[:, k], on))
            if opt.pitch_max is not None:
                opti.subject_to(Xc[4, j] <= opt.pitch_max)
        opti.subject_to(X[:, k + 1] == Xall @ D)
        opti.subject_to(opti.bounded(prob.x_lower, X[:, k + 1], prob.x_upper))
        if k:
            J += opt.weights.rate * ca.sumsqr((Zv[:, k] - Zv[:, k - 1]) / h) * h / prob.nz / T
    J += prob.terminal_cost(X[:, N])
    for i, c in enumerate(prob.free):
        opti.subject_to(opti.bounded(c.lower, Zv[i, :], c.upper))
    opti.minimize(J)
    opti.set_initial(X, guess[::d + 1].T)
    opti.set_initial(Zv, np.array([prob.scheduled_z(k * h) for k in range(N)]).T)
    opti.solver("ipopt", {"print_time": False},
                {"print_level": 0, "sb": "yes", "max_wall_time": cap_s, "max_iter": 3000})
    build_s = time.perf_counter() - t0
    t1 = time.perf_counter()
    try:
        opti.solve()
    except RuntimeError:
        pass
    solve_s = time.perf_counter() - t1
    st = opti.stats()
    status = map_status(st, 3000)
    obj = float(opti.debug.value(J))
    return {"status": status, "converged": status == "converged", "build_s": build_s,
            "solve_s": solve_s, "iterations": int(st.get("iter_count", 0)),
            "objective": obj if np.isfinite(obj) else None}
