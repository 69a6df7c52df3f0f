"""Re-plans by an active-set Newton method on the NLP IPOPT solves: how far from the answer
Newton's method converges at all, without a line search.

    python -m studies.active_set_replan [-N 30] [--offsets 0.01,0.03,0.1,0.3,1] [--json FILE]

Why: a re-plan in 0.2 s at N = 100 leaves room for 2 or 3 iterations of ~50 ms. IPOPT needs 14
at the benchmark's upset (1 deg more roll, 3 m deeper), most of them to find the new active set
(README, *Performance*). An active-set method changes many bounds per iteration and converges
quadratically once it has them, so it needs only a few iterations where its full Newton steps
converge at all. This script measures where that is.

Method: the NLP exactly as IPOPT gets it from CasADi (scaled variables; ``detect_simple_bounds``
has moved the bounds on single variables to x). A primal-dual active-set iteration, which is a
semismooth Newton method (Hintermueller, Ito and Kunisch 2002, SIAM J. Optim. 13(3), 865-888):
at each iterate a bound or an inequality is taken as active when lam + c (value - bound) is on
its side (c = 1 unless --c), the KKT system with the active ones as equalities and exact second
derivatives is solved (CasADi's sparse QR: its ``mumps`` linsol returned the right-hand side
unchanged on this unsymmetric system, and ``ldl`` met zero pivots), and the full step is taken.
Converged: stationarity, constraint violation and the multipliers of inactive rows below the
tolerance, with the active set unchanged over the last step. No line search, no
regularisation: this measures the reach of Newton's method, not a finished solver.

Two starts: IPOPT's answer (a barrier parameter of 1e-6 / 11: the active bounds are 1e-7 or
so inside) and, where that Newton iteration converges, the exact KKT point it reaches. Each
re-plan changes only the initial state, by s x (1 deg, 3 m). Wall times are for CasADi's QR,
several times slower per iteration than MUMPS in IPOPT: read the iterations. What it found is
in the README (*Performance*, "Why an active-set (SQP) Newton re-plan does not work here").
"""
from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")   # as subopt sets it, before anything loads casadi

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

from benchmarks.solve_time import PERTURB, machine, perturbed  # noqa: E402
from studies.replan import nominal  # noqa: E402

OFFSETS = (0.01, 0.03, 0.1, 0.3, 1.0)
C = 1.0   # the active-set rule's constant, in the scaled problem (--c)


def _vec(v) -> np.ndarray:
    return np.ravel(np.asarray(v, dtype=float))


class ActiveSetNewton:
    """The primal-dual active-set Newton iteration on an Opti problem IPOPT has solved."""

    def __init__(self, opti, x0, c: float = C):
        """``opti``: the solved Opti problem (``Nlp.core.opti``); ``x0``: its initial-state
        parameter (``Nlp.core.parameters["x0"]``)."""
        self.c = c
        opti = self.opti = opti
        adv = opti.advanced
        S = adv.casadi_solver
        self.hess = S.get_function("nlp_hess_l")     # upper triangle, reduced rows
        self.jac_g = S.get_function("nlp_jac_g")
        self.grad_f = S.get_function("nlp_grad_f")
        self.oracle = S.oracle()
        self.n, ng = adv.nx, adv.ng
        red_g = np.array([adv.g_index_reduce_g(i) for i in range(ng)])
        red_x = np.array([adv.g_index_reduce_x(i) for i in range(ng)])
        self.is_bound = red_x >= 0
        self.bound_var = red_x[self.is_bound]
        self.rows = np.where(~self.is_bound)[0][np.argsort(red_g[~self.is_bound])]
        self.m = len(self.rows)
        # each bound row is a x_j + b in the scaled variable x_j: a and b from two evaluations
        self.g_scale = _vec(opti.g_linear_scale)
        x_scale, x_off = _vec(opti.x_linear_scale), _vec(opti.x_linear_scale_offset)
        g_full = ca.Function("g_full", [opti.x, opti.p], [opti.g])
        self.p0 = _vec(adv.arg()["p"])
        g0 = _vec(g_full(x_off, self.p0)) / self.g_scale
        g1 = _vec(g_full(x_scale + x_off, self.p0)) / self.g_scale
        self.a, self.b = (g1 - g0)[self.is_bound], g0[self.is_bound]
        self.g_bounds = ca.Function("g_bounds", [opti.p], [opti.lbg, opti.ubg])
        self.i_x0 = _vec(ca.Function("i", [opti.p], [x0])(np.arange(len(self.p0)))).astype(int)
        # the KKT matrix on a fixed pattern; rows (and columns) of inactive parts replaced by I
        Hs, Js = ca.MX.sym("H", self.hess.sparsity_out(0)), ca.MX.sym("J", self.jac_g.sparsity_out(1))
        keep = ca.MX.sym("keep", self.n + self.m)
        H = Hs + ca.triu(Hs, False).T
        K = ca.vertcat(ca.horzcat(H, Js.T), ca.horzcat(Js, ca.MX(self.m, self.m)))
        pattern = (K + ca.MX.eye(self.n + self.m)).sparsity()
        self.K_full = ca.Function("K_full", [Hs, Js], [ca.project(K, pattern)])
        self.K_kept = ca.Function("K_kept", [Hs, Js, keep], [ca.project(
            ca.diag(keep) @ K @ ca.diag(keep) + ca.diag(1 - keep), pattern)])
        self.H_full = ca.Function("H_full", [Hs], [H])
        self.linsol = ca.Linsol("kkt", "qr", pattern)
        self.linsol.sfact(ca.DM(pattern, 1.0))

    def problem(self, x0: np.ndarray):
        """Parameters and bounds (lbx, ubx, lbg, ubg of the reduced NLP) for initial state x0."""
        p = self.p0.copy()
        p[self.i_x0] = x0
        lbg, ubg = (_vec(v) / self.g_scale for v in self.g_bounds(p))
        lo = (lbg[self.is_bound] - self.b) / self.a
        hi = (ubg[self.is_bound] - self.b) / self.a
        lbx, ubx = np.full(self.n, -np.inf), np.full(self.n, np.inf)
        np.maximum.at(lbx, self.bound_var, np.minimum(lo, hi))
        np.minimum.at(ubx, self.bound_var, np.maximum(lo, hi))
        return p, lbx, ubx, lbg[self.rows], ubg[self.rows]

    def start(self):
        """(x, lam_x, lam_g) of the reduced NLP at the Opti problem's last answer."""
        res = {k: _vec(v) for k, v in self.opti.advanced.res().items()}
        lam_x = res["lam_x"].copy()
        np.add.at(lam_x, self.bound_var, res["lam_g"][self.is_bound] * self.a)
        return res["x"], lam_x, res["lam_g"][self.rows]

    def solve(self, x, lam_x, lam_g, prob, tol: float = 1e-6, max_iter: int = 12) -> dict:
        """Full active-set Newton steps from (x, lam_x, lam_g) until converged, singular, or
        max_iter; the history has, per iterate, stationarity, violation, the largest multiplier
        of an inactive row and the number of active bounds."""
        p, lbx, ubx, lbg, ubg = prob
        n, t0, history, last, outcome = self.n, time.perf_counter(), [], None, "iteration limit"
        eq_x, eq_g = lbx == ubx, lbg == ubg
        for k in range(max_iter + 1):
            _, gf = self.grad_f(x, p)
            g, J = self.jac_g(x, p)
            gf, g = _vec(gf), _vec(g)
            stat = np.max(np.abs(gf + _vec(J.T @ ca.DM(lam_g)) + lam_x))
            viol = max(np.max(np.maximum(lbx - x, 0)), np.max(np.maximum(x - ubx, 0)),
                       np.max(np.maximum(lbg - g, 0)), np.max(np.maximum(g - ubg, 0)))
            up_x = (lam_x + self.c * (x - ubx) > 0) | eq_x
            lo_x = (lam_x + self.c * (x - lbx) < 0) & ~up_x
            up_g = (lam_g + self.c * (g - ubg) > 0) | eq_g
            lo_g = (lam_g + self.c * (g - lbg) < 0) & ~up_g
            act_x, act_g = up_x | lo_x, up_g | lo_g
            comp = max(np.max(np.abs(lam_x[~act_x]), initial=0.0),
                       np.max(np.abs(lam_g[~act_g]), initial=0.0))
            sets = (up_x.tobytes(), lo_x.tobytes(), up_g.tobytes(), lo_g.tobytes())
            history.append({"stationarity": float(stat), "violation": float(viol),
                            "complementarity": float(comp), "active_bounds": int(act_x.sum()),
                            "active_inequalities": int((act_g & ~eq_g).sum())})
            if not np.isfinite(stat + viol):
                outcome = "not finite"
                break
            if max(stat, viol, comp) < tol and sets == last:
                outcome = "converged"
                break
            if k == max_iter:
                break
            last = sets
            H = self.hess(x, p, 1.0, lam_g)
            step_x = -gf
            step_x[act_x] = np.where(up_x, ubx, lbx)[act_x] - x[act_x]
            rhs_g = np.where(up_g, ubg, lbg) - g
            rhs = np.r_[step_x, rhs_g]
            fixed = np.r_[act_x, ~act_g]
            known = np.where(fixed, rhs, 0.0)
            known[n:] = 0.0            # inactive rows: multiplier 0
            rhs = rhs - _vec(self.K_full(H, J) @ ca.DM(known))   # symmetric elimination
            rhs[fixed] = known[fixed]
            K = self.K_kept(H, J, (~fixed).astype(float))
            try:
                self.linsol.nfact(K)
            except RuntimeError:
                outcome = "singular KKT matrix"
                break
            sol = _vec(self.linsol.solve(K, ca.DM(rhs)))
            dx, lam_g_new = sol[:n], sol[n:]
            r = -(gf + _vec(self.H_full(H) @ ca.DM(dx)) + _vec(J.T @ ca.DM(lam_g_new)))
            x, lam_g, lam_x = x + dx, lam_g_new, np.where(act_x, r, 0.0)
        return {"outcome": outcome, "iterations": len(history) - 1, "history": history,
                "wall_s": time.perf_counter() - t0, "x": x, "lam_x": lam_x, "lam_g": lam_g,
                "objective": float(self.oracle(x, p)[0])}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-N", type=int, default=30, help="control intervals (default 30)")
    ap.add_argument("--offsets", default=",".join(str(s) for s in OFFSETS),
                    help="multiples of the benchmark's upset (1 deg of roll, 3 m of depth)")
    ap.add_argument("--c", type=float, default=C, help=f"the active-set rule's c (default {C:g})")
    ap.add_argument("--json", metavar="FILE", help="write the results as JSON")
    a = ap.parse_args(argv)

    r = nominal(a.N)
    if r is None:
        return 1
    newton = ActiveSetNewton(r.nlp.core.opti, r.nlp.core.parameters["x0"], a.c)
    at_rest = newton.problem(r.nlp.prob.x0)
    start = newton.start()
    exact = newton.solve(*start, at_rest, tol=1e-9)
    rows = [("IPOPT's answer", 0.0, exact)]
    if exact["outcome"] == "converged":
        start = (exact["x"], exact["lam_x"], exact["lam_g"])
    for s in (float(v) for v in a.offsets.split(",")):
        out = newton.solve(*start, newton.problem(perturbed(r.nlp.prob, s)))
        rows.append(("exact answer" if exact["outcome"] == "converged" else "IPOPT's answer",
                     s, out))
    print(f"N = {a.N}, c = {a.c:g}: nominal solve {r.iterations} IPOPT iterations, objective "
          f"{float(r.iterate.value(r.nlp.J)):.7f}")
    print(f"\n| start | offset x ({PERTURB['roll_deg']} deg, {PERTURB['depth_m']} m) | outcome | "
          "Newton steps | violation after each step | active bounds | objective | wall s |")
    print("|---|---|---|---|---|---|---|---|")
    for name, s, out in rows:
        h = out["history"]
        viol = ", ".join(f"{e['violation']:.1e}" for e in h[1:6])
        print(f"| {name} | {s:g} | {out['outcome']} | {out['iterations']} | {viol} | "
              f"{h[0]['active_bounds']} -> {h[-1]['active_bounds']} | {out['objective']:.7f} | "
              f"{out['wall_s']:.2f} |")
    if a.json:
        Path(a.json).write_text(json.dumps({
            "machine": machine(), "N": a.N, "c": a.c,
            "runs": [{"start": n, "offset": s, "outcome": o["outcome"],
                      "iterations": o["iterations"], "history": o["history"],
                      "objective": o["objective"], "wall_s": o["wall_s"]}
                     for n, s, o in rows]}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
