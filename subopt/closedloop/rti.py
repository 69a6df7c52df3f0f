"""The real-time iteration (Diehl, Bock & Schloeder 2005, "A real-time iteration scheme for
nonlinear optimization in optimal feedback control", SIAM J. Control Optim. 43(5)): one SQP step
per interval instead of a solve to tolerance.

Each step has two phases. The *preparation*, before the measurement arrives: the NLP is
linearised at the previous answer (on the shrinking grid it is already the shifted guess): the
constraint Jacobian, the objective's gradient and its Hessian. The objective is a sum of squares
of states and controls plus terms linear in the states (problem.py), so its Hessian is exact
and positive semi-definite, and the constraints' curvature is left out: a Gauss-Newton SQP
step. The *feedback*, once the state is measured: the initial-state constraint is linear in the
measurement, so only the constraint residual is evaluated again and one sparse QP is solved;
the step is applied in full. The QP is posed on the NLP's scaled variables and constraints (the
scaling of ``Nlp``), where its entries are of order one.
"""
from __future__ import annotations

import time

import casadi as ca
import numpy as np

from ..ocp.result import OptimalResult
from ..progress import QUIET, Reporter
from ..scenario.settings import Fault, Scenario
from .controller import Controller, DecisionVector, Step

#: The QP solver of the feedback phase (a CasADi ``conic`` plugin) and its options: OSQP (ADMM
#: on the sparse KKT system, factorised once per QP), warm-started from the previous step's
#: primal and dual values. Measured at N = 30 (docs/performance.md, *Closed loop*): 30 ms a QP
#: warm, against 86 ms for CasADi's active-set qrqp, which refactorises at every iteration.
QP_SOLVER = "qrqp"
QP_OPTIONS = {
    "osqp": {"error_on_fail": False, "osqp": {"verbose": False, "eps_abs": 1e-5,
                                              "eps_rel": 1e-5, "max_iter": 10000,
                                              "polish": True},
             "warm_start_primal": True, "warm_start_dual": True},
    "qrqp": {"print_iter": False, "print_header": False, "print_info": False,
             "error_on_fail": False, "max_iter": 1000},
}


class RtiController(Controller):
    """A ``Controller`` whose re-plan is one Gauss-Newton SQP step (``step``)."""

    def __init__(self, sc: Scenario, plan: OptimalResult, report: Reporter = QUIET,
                 qp_solver: str = QP_SOLVER, qp_options: dict | None = None):
        super().__init__(sc, plan, report)
        opti = self.nlp.opti
        X, P = opti.x, opti.p
        sx = ca.DM(opti.advanced.x_linear_scale)
        sg = ca.DM(opti.advanced.g_linear_scale)
        self.sx = np.array(sx).ravel()
        Sx, Sg = ca.diag(sx), ca.diag(1.0 / sg)
        H = ca.hessian(opti.f, X)[0]
        grad = ca.gradient(opti.f, X)
        J = ca.jacobian(opti.g, X)
        # rows of one entry (the simple bounds of states and controls, and the path
        # constraints on a state) are bounds of the step, not rows of the QP's A: half the rows
        Js = Sg @ J @ Sx
        per_row = np.diff(np.array(Js.sparsity().T.colind()))   # entries of each row
        self._single = np.flatnonzero(per_row == 1)
        self._rows = np.flatnonzero(per_row != 1)
        single = ca.DM(Js.sparsity(), 1)[self._single.tolist(), :]
        self._col = np.array(single.sparsity().get_triplet()[1])[np.argsort(
            single.sparsity().get_triplet()[0])]
        self._prepare = ca.Function("rti_prepare", [X, P], [
            Sx @ H @ Sx, sx * grad, Js[self._rows.tolist(), :],
            ca.sum2(Js[self._single.tolist(), :])])
        self._residual = ca.Function("rti_residual", [X, P],
                                     [opti.g / sg, opti.lbg / sg, opti.ubg / sg])
        self._controls = ca.Function("rti_controls", [X], [ca.horzcat(*self.nlp.phase.Z).T])
        Hs, As = self._prepare.sparsity_out(0), self._prepare.sparsity_out(2)
        self.qp = ca.conic("rti_qp", qp_solver, {"h": Hs, "a": As},
                           {**QP_OPTIONS.get(qp_solver, {}), **(qp_options or {})})
        self._lam_a = self._lam_x = None
        self._dy = None
        self._x0_rows = self._parameter_rows(self.nlp.p_x0)
        # the first QP from the plan itself, before the loop: its active set and duals are the
        # first step's warm start (a cold QP takes ten times as long)
        self.step(0.0, np.array(self.prob.x0), [], {})

    def _parameter_rows(self, par) -> np.ndarray:
        """Positions of a parameter's entries in the NLP's parameter vector ``opti.p``."""
        d = np.array(ca.DM(ca.jacobian(self.nlp.opti.p, par).sparsity(), 1))
        return np.argmax(d, axis=0)

    def predicted(self, t: float) -> np.ndarray:
        """The previous answer's state at time t: the preparation's stand-in for the
        measurement."""
        tr = self.nlp.trajectory(DecisionVector(self.nlp, self.w))
        return tr.states_at(self.names, t - (self.t_start if self.receding else 0.0))[0]

    def step(self, t: float, x_measured: np.ndarray, faults: list[Fault],
             held: dict[str, float]) -> Step:
        nlp, opti = self.nlp, self.nlp.opti
        # preparation: before the measurement
        t0 = time.perf_counter()
        self.shift(t)
        self.parameters(t, faults, held)
        nlp.set_initial_state(self.predicted(t))
        p = np.array(opti.value(opti.p)).ravel()
        Hs, gs, As, coef = self._prepare(self.w, p)
        coef = np.array(coef).ravel()
        prepare_s = time.perf_counter() - t0
        # feedback: the measurement enters the initial-state rows, one QP
        t1 = time.perf_counter()
        p[self._x0_rows] = x_measured
        g, lbg, ubg = (np.array(v).ravel() for v in self._residual(self.w, p))
        lo, hi = lbg - g, ubg - g
        lbx, ubx = np.full(len(self.w), -np.inf), np.full(len(self.w), np.inf)
        a, b = lo[self._single] / coef, hi[self._single] / coef
        a, b = np.minimum(a, b), np.maximum(a, b)   # a negative coefficient swaps them
        np.maximum.at(lbx, self._col, a)
        np.minimum.at(ubx, self._col, b)
        args = dict(h=Hs, g=gs, a=As, lba=lo[self._rows], uba=hi[self._rows], lbx=lbx, ubx=ubx)
        if self._lam_a is not None:
            args.update(x0=self._dy, lam_a0=self._lam_a, lam_x0=self._lam_x)
        sol = self.qp(**args)
        ok = bool(self.qp.stats().get("success", False))
        dy = np.array(sol["x"]).ravel()
        ok = ok and bool(np.all(np.isfinite(dy)))
        if ok:
            self.w = self.w + self.sx * dy
            self._dy = dy
            self._lam_a, self._lam_x = np.array(sol["lam_a"]).ravel(), np.array(sol["lam_x"]).ravel()
            self.Z = np.array(self._controls(self.w))
        wall = time.perf_counter() - t1
        nlp.set_initial_state(x_measured)
        return Step(t_s=t, status="converged" if ok else "error",
                    iterations=max(int(self.qp.stats().get("iter_count", 0) or 0), 0), wall_s=wall,
                    fallback=not ok, objective=None, prepare_s=prepare_s)
