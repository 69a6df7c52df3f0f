"""The real-time iteration (Diehl, Bock & Schloeder 2005, "A real-time iteration scheme for
nonlinear optimization in optimal feedback control", SIAM J. Control Optim. 43(5)): one SQP step
per interval instead of a solve to tolerance.

Each step has two phases. The *preparation*, before the measurement arrives: the NLP is
linearised at the previous answer (on the shrinking grid it is already the shifted guess): the
constraint Jacobian, the objective's gradient and its Hessian. The objective is a sum of squares
of states and controls plus terms linear in the states (problem.py), so its Hessian is exact
and positive semi-definite, and the constraints' curvature is left out: a Gauss-Newton SQP
step. The linearised collocation equations then give every state as an affine function of the
controls and of the initial state, which the measurement will fix (condensing); the QP becomes
a dense one in the controls still free. The *feedback*, once the state is measured: the initial
state enters that QP's gradient and bounds through matrices prepared for it, and the dense QP is
solved; the step is applied in full. Everything is posed on the NLP's scaled variables and
constraints (the scaling of ``Nlp``), where its entries are of order one.

Where the linearised rows cannot all be met (the plant's state is not on the model's trajectory,
its tanks following the simulation's narrower gates; a limit no plan holds from the measured
state), a physical bound that the prediction with the previous controls already violates is
moved to that violation (Powell 1978: the step may not make it worse), and a path limit's rows
that the QP cannot meet are solved again in elastic mode (Gill, Murray & Saunders 2005, "SNOPT:
an SQP algorithm for large-scale constrained optimization", SIAM Review 47(1), section 1.1):
each such row that the prediction already violates gets a non-negative slack priced as the
NLP's soft limits price a violation (``soft_weight`` per unit of the limit), an exact L1
penalty; the step is then the least violating one, and it always exists (the previous controls
with those violations as slacks meet every row). Each step reports its plan's largest
violation of each path limit, in the limit's unit.
A step whose QP fails all the same is a fallback (the previous plan goes on). Its linearisation point is then
stale and, shifted, no longer a trajectory of the model: the next preparation first re-solves the
window to tolerance from the predicted state (IPOPT, as ``full`` does) and linearises there.
"""
from __future__ import annotations

import time

import casadi as ca
import numpy as np

from ..ocp.result import OptimalResult
from ..progress import QUIET, Reporter
from ..scenario.settings import Fault, Scenario
from ..ocp.core import PointIterate, one_entry_rows, step_bounds
from .controller import Controller, Step
from .intervals import Intervals, NotStagewise
from .stagewise import StagewiseQp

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


#: The QP of the condensed feedback: dense, in the controls only (240 at N = 30), with the
#: states' bounds as its rows. DAQP (Arnström, Bemporad & Axehill 2022, "A dual active-set
#: solver for embedded quadratic programming using recursive LDL' updates", IEEE TAC 67(8)).
DENSE_QP = "daqp"
DENSE_QP_OPTIONS = {"error_on_fail": False}
#: A state row enters the dense QP when it is within this (scaled: about 0.01 rad of pitch,
#: 1 m of depth) of its bound at the predicted state, plus what the last step moved it. The
#: QP's cost grows with its rows (DAQP factors them against H); the rows left out are checked
#: after the solve, and any the step violates are added and the QP solved again.
WORKING_MARGIN = 0.1
MAX_ROUNDS = 20
#: The curvature of an elastic slack in the QP (scaled units): DAQP's dual method needs a
#: positive definite Hessian, and this is small beside every price.
ELASTIC_CURVATURE = 1e-4
#: From this many free controls on, ``form: auto`` keeps the QP on the nodes
#: (``stagewise.py``): condensing costs the square of the horizon and the dense QP its cube.
#: Measured (docs/performance.md, *Closed loop*): at N = 30 (240 controls) the condensed QP's
#: p95 is 8-25 ms, at N = 100 (800) condensing alone takes 1.3-2.7 s a step.
STAGEWISE_FROM = 400


def qp_form(form: str, n_controls: int) -> str:
    """The QP form ``mpc.rti_qp`` asks for on a window of ``n_controls`` free controls
    (``auto`` resolved), before the NLP's rows are known to allow it."""
    if form != "auto":
        return form
    return "stagewise" if n_controls >= STAGEWISE_FROM else "condensed"


class RtiController(Controller):
    """A ``Controller`` whose re-plan is one Gauss-Newton SQP step (``step``)."""

    def __init__(self, sc: Scenario, plan: OptimalResult, report: Reporter = QUIET,
                 qp_solver: str = QP_SOLVER, qp_options: dict | None = None,
                 form: str = "auto"):
        """``form``: ``condensed`` (the states eliminated in the preparation, a dense QP in
        the controls solved in the feedback: ``DENSE_QP``), ``stagewise`` (the QP on the
        nodes, HPIPM: ``stagewise.py``), ``sparse`` (the QP in every variable:
        ``qp_solver``), or ``auto`` (``qp_form``); each where the NLP's rows allow it, else
        sparse."""
        # hard path constraints: the QP's rows (the soft ones' slacks are not in its partition)
        super().__init__(sc, plan, report, soft=False)
        sym = self.nlp.core.symbols()
        X, P = sym.x, sym.p
        sx, sg = sym.x_scale, sym.g_scale
        self.sx = np.array(sx).ravel()
        Sx, Sg = ca.diag(sx), ca.diag(1.0 / sg)
        H = ca.hessian(sym.f, X)[0]
        grad = ca.gradient(sym.f, X)
        J = ca.jacobian(sym.g, X)
        # rows of one entry (the simple bounds of states and controls, and the path
        # constraints on a state) are bounds of the step, not rows of the QP's A: half the rows
        Js = Sg @ J @ Sx
        single, rows, self._col = one_entry_rows(Js)
        self._single, self._rows = np.array(single, dtype=int), np.array(rows, dtype=int)
        self._prepare = ca.Function("rti_prepare", [X, P], [
            Sx @ H @ Sx, sx * grad, Js[self._rows.tolist(), :],
            ca.sum2(Js[self._single.tolist(), :])])
        self._residual = ca.Function("rti_residual", [X, P],
                                     [sym.g / sg, sym.lbg / sg, sym.ubg / sg])
        self._controls = ca.Function("rti_controls", [X], [ca.horzcat(*self.nlp.phase.Z).T])
        self.qp = None
        """The sparse QP, built where the condensed one cannot serve."""
        self._lam_a = self._lam_x = None
        self._dy = None
        self._w_good = None
        self._failed = False
        """The last step failed: the next preparation re-anchors on a solve to tolerance."""
        self._x0_rows = self.nlp.core.parameter_positions("x0")
        self._limits_setup(X, P)
        self._X0 = self.nlp.core.positions([self.nlp.phase.X[0]])
        self._U = self.nlp.core.positions(self.nlp.phase.Z)   # interval by interval
        chosen = qp_form(form, len(self._U))
        self.stage = self._stagewise_setup() if chosen == "stagewise" else None
        """The stage-wise QP (``stagewise.StagewiseQp``), where it serves."""
        # auto falls back on the condensed QP where the stage-wise one does not fit
        self.condensed = (self.stage is None and (chosen == "condensed" or form == "auto")
                          and self._condensing_setup())
        if self.stage is None and not self.condensed:
            Hs, As = self._prepare.sparsity_out(0), self._prepare.sparsity_out(2)
            self.qp = ca.conic("rti_qp", qp_solver, {"h": Hs, "a": As},
                               {**QP_OPTIONS.get(qp_solver, {}), **(qp_options or {})})
        # a first iteration from the plan itself, before the loop: it builds what every step
        # re-uses (the symbolic factorisation, the QP solvers; the sparse QP's active set)
        self.step(0.0, np.array(self.prob.x0), [], {})

    def _limits_setup(self, X, P) -> None:
        """The path limits' values at every point (``_path``), their points' relaxations, the
        variables they bound (``_soft``), and the price of a scaled unit of such a variable's
        violation in elastic mode (``_price``): ``soft_weight`` per unit of the limit that
        bounds it (a physical bound is never elastic: ``_relaxed``)."""
        nlp = self.nlp
        rows = nlp.path_rows
        values = ca.vertcat(*[r.value for r in rows]) if rows else ca.DM(0, 1)
        self._path = ca.Function("rti_path", [X, P], [values, nlp.core.parameters["relax"]])
        self._path_rows = rows
        self._path_per_point = len(self.prob.path)
        price = np.ones(X.numel())
        self._soft = np.zeros(X.numel(), bool)   # the variables a path limit bounds
        if rows:
            cols = nlp.core.positions([r.value for r in rows])
            price[cols] = self.sx[cols] / np.array([r.scale for r in rows])
            self._soft[cols] = True
        self._price = self.opt.soft_weight * price

    def _stagewise_setup(self) -> StagewiseQp | None:
        """The stage-wise QP on this NLP's intervals, its path limits' components soft; None
        where the NLP's equations are not interval by interval."""
        Hs, As = self._prepare.sparsity_out(0), self._prepare.sparsity_out(2)
        try:
            iv = Intervals(self.nlp, Hs, As)
        except NotStagewise:
            return None
        price: dict[int, float] = {}
        if self._path_rows:
            for col in self.nlp.core.positions([r.value for r in self._path_rows]):
                price[iv.component_of(int(col))] = self._price[col]
        return StagewiseQp(iv, price)

    def violations(self) -> dict[str, float]:
        """The current plan's largest violation of each path limit, in its unit (0 where it
        holds): on the constrained points (the start and the past are not)."""
        if not self._path_rows:
            return {}
        v, relax = (np.array(a).ravel() for a in self._path(self.w, self.nlp.core.parameter_vector()))
        constrained = np.repeat(relax == 0.0, self._path_per_point)
        out: dict[str, float] = {}
        for r, x, on in zip(self._path_rows, v, constrained):
            over = max(x - r.upper, r.lower - x, 0.0) / r.scale if on else 0.0
            out[r.name] = max(out.get(r.name, 0.0), over)
        return out

    def _condensing_setup(self) -> bool:
        """The partition of the scaled step: the controls U, the initial state X0 (fixed by the
        measurement), the other states S (fixed by the equality rows given U and X0), and the
        sparse LU of the equality rows in S, factorised again at each preparation. False
        where the rows with more than one entry are not the equations of the states (a
        transcription with other such rows): the sparse QP then serves."""
        core = self.nlp.core
        n = core.shape[0]
        self._S = np.setdiff1d(np.arange(n), np.concatenate([self._U, self._X0]))
        if len(self._S) != len(self._rows):
            return False
        self._A_S = ca.DM(self._prepare.sparsity_out(2), 1)[:, self._S.tolist()].sparsity()
        self._lu = ca.Linsol("rti_condense", "csparse", self._A_S)
        self._dense_qps: dict[int, ca.Function] = {}
        self._cond = None
        self._du = None
        return True

    def _condense(self, Hs, gs, As, lbx, ubx, b, x_predicted) -> None:
        """Eliminate the states S: dS = m_b - M_U dU - M_X0 dX0 from the equality rows
        A dy = b; the QP in dU keeps the states' bounds as its rows (Biegler 2010, ch. 10:
        condensing)."""
        S, U, X0 = self._S, self._U, self._X0
        A = ca.DM(As)
        A_S = A[:, S.tolist()]
        rhs = ca.horzcat(A[:, U.tolist()], A[:, X0.tolist()], ca.DM(b))
        if self._cond is None:
            self._lu.sfact(A_S)
        self._lu.nfact(A_S)
        M = np.array(self._lu.solve(A_S, rhs))
        M_U, M_X0, m_b = M[:, :len(U)], M[:, len(U):len(U) + len(X0)], M[:, -1]
        n = gs.numel()
        T = np.zeros((n, len(U)))
        T[S] = -M_U
        T[U, np.arange(len(U))] = 1.0
        Y = np.zeros((n, len(X0)))
        Y[S] = -M_X0
        Y[X0, np.arange(len(X0))] = 1.0
        y_b = np.zeros(n)
        y_b[S] = m_b
        HT = np.array(ca.mtimes(Hs, ca.DM(T)))
        H_c = T.T @ HT
        g = np.array(gs).ravel()
        g_c0 = T.T @ (np.array(ca.mtimes(Hs, ca.DM(y_b))).ravel() + g)
        H_c, G, D = 0.5 * (H_c + H_c.T), HT.T @ Y, -M_U
        # controls held by their bounds (the past, a failed valve) leave the QP: what is left
        # shrinks with the horizon
        lbU, ubU = lbx[U], ubx[U]
        free = ~np.isclose(lbU, ubU, rtol=0.0, atol=1e-12)
        u_x = lbU[~free]
        Dx_ux = D[:, ~free] @ u_x
        self._cond = c = {
            "H": ca.DM(H_c[np.ix_(free, free)]), "g0": g_c0[free] + H_c[np.ix_(free, ~free)] @ u_x,
            "G": G[free], "D": D[:, free], "Dx_ux": Dx_ux, "lbD": lbx[S] - m_b - Dx_ux,
            "ubD": ubx[S] - m_b - Dx_ux, "M_X0": M_X0, "m_b": m_b, "lbU": lbU[free],
            "ubU": ubU[free], "free": free, "u_x": u_x}
        # the state rows the step may reach: those within WORKING_MARGIN (scaled) of their
        # bound at the predicted state; the feedback adds any other the step violates
        shift = M_X0 @ ((x_predicted - self.w[X0]) / self.sx[X0])
        slack = np.minimum(-(c["lbD"] + shift), c["ubD"] + shift)
        moved = np.abs(c["D"] @ self._du[free]) if self._du is not None else 0.0
        self._working(np.flatnonzero(slack < WORKING_MARGIN + moved))

    def _working(self, rows: np.ndarray) -> None:
        """The dense QP on the state rows ``rows`` (converted once, before the feedback)."""
        c = self._cond
        c["rows"] = rows
        n = int(c["free"].sum())
        c["D_w"] = ca.DM(c["D"][rows]) if len(rows) else ca.DM(0, n)
        key = (n, len(rows))
        if key not in self._dense_qps:
            self._dense_qps[key] = ca.conic("rti_dense_qp", DENSE_QP,
                                            {"h": ca.Sparsity.dense(n, n),
                                             "a": ca.Sparsity.dense(len(rows), n)},
                                            DENSE_QP_OPTIONS)

    def _dense_solve(self, g, lo, hi):
        """The dense QP in the free controls on the working rows: (du or None, stats)."""
        c = self._cond
        qp = self._dense_qps[(int(c["free"].sum()), len(c["rows"]))]
        return _answer(qp, qp(h=c["H"], g=g, a=c["D_w"], lba=lo, uba=hi, lbx=c["lbU"],
                              ubx=c["ubU"]))

    def _elastic_solve(self, g, lo, hi):
        """The QP in elastic mode: each working row that the prediction (the step du = 0)
        already violates gets a slack s >= 0, lo - s <= D du <= hi + s, priced at ``_price``
        (its curvature ``ELASTIC_CURVATURE``: DAQP's dual method needs a positive definite
        Hessian); the other rows stay hard. du = 0 with those violations as slacks meets every
        row, so this QP always has an answer. (du or None, stats)."""
        c = self._cond
        rows, n = c["rows"], int(c["free"].sum())
        tol = 1e-9
        el = (lo > tol) | (hi < -tol)
        m = int(el.sum())
        key = ("elastic", n, len(rows) - m, m)
        if key not in self._dense_qps:
            self._dense_qps[key] = ca.conic("rti_elastic_qp", DENSE_QP,
                                            {"h": ca.Sparsity.dense(n + m, n + m),
                                             "a": ca.Sparsity.dense(len(rows) + m, n + m)},
                                            DENSE_QP_OPTIONS)
        H = np.zeros((n + m, n + m))
        H[:n, :n] = np.array(c["H"])
        H[n:, n:] = ELASTIC_CURVATURE * np.eye(m)
        D = np.array(c["D_w"])
        eye = np.eye(m)
        A = np.block([[D[~el], np.zeros((len(rows) - m, m))], [D[el], -eye], [D[el], eye]])
        inf = np.full(m, np.inf)
        qp = self._dense_qps[key]
        sol = qp(h=H, g=np.concatenate([g, self._price[self._S[rows[el]]]]), a=A,
                 lba=np.concatenate([lo[~el], -inf, lo[el]]),
                 uba=np.concatenate([hi[~el], hi[el], inf]),
                 lbx=np.concatenate([c["lbU"], np.zeros(m)]),
                 ubx=np.concatenate([c["ubU"], inf]))
        x, stats = _answer(qp, sol)
        return (None if x is None else x[:n]), stats

    def _feedback_condensed(self, x_measured: np.ndarray):
        """The QP in the controls for the measured state, on the working rows, again with the
        rows its answer violates until it violates none; returns the full scaled step (None if
        a QP failed) and the last QP's statistics."""
        c, X0 = self._cond, self._X0
        d = (x_measured - self.w[X0]) / self.sx[X0]
        shift = c["M_X0"] @ d
        lo, hi, g = c["lbD"] + shift, c["ubD"] + shift, c["g0"] + c["G"] @ d
        lo, hi = self._relaxed(lo, hi)
        elastic = False
        for _ in range(MAX_ROUNDS):
            rows = c["rows"]
            du, stats = (self._elastic_solve(g, lo[rows], hi[rows]) if elastic
                         else self._dense_solve(g, lo[rows], hi[rows]))
            if du is None and not elastic:   # no step meets every row: the least violating
                elastic = True
                du, stats = self._elastic_solve(g, lo[rows], hi[rows])
            if du is None:
                return None, stats
            Ddu = c["D"] @ du
            tol = 1e-8 * (1.0 + np.abs(Ddu))
            # a row outside the working set that the step violates joins it (in elastic mode,
            # to be priced)
            out = np.setdiff1d(np.flatnonzero((Ddu < lo - tol) | (Ddu > hi + tol)), rows)
            if not out.size:
                break
            self._working(np.union1d(rows, out))
        else:
            return None, {"success": False, "return_status": "working rows did not settle"}
        full = np.zeros(len(self._U))
        full[c["free"]], full[~c["free"]] = du, c["u_x"]
        self._du = full
        dy = np.zeros(len(self.w))
        dy[self._U] = full
        dy[X0] = d
        dy[self._S] = c["m_b"] + Ddu + c["Dx_ux"] - shift   # D = -M_U
        return dy, stats

    def _relaxed(self, lo: np.ndarray, hi: np.ndarray):
        """The state rows' bounds on the step, a physical bound that the unchanged controls
        (du = 0) already violate from the measured state moved to that violation (Powell
        1978, "A fast algorithm for nonlinearly constrained optimization calculations",
        Lecture Notes in Math. 630), as the stage-wise QP moves it (``StagewiseQp._relax``):
        the plant may sit past a bound the model keeps (its tanks follow the simulation's
        narrower gates), and the step may then not make it worse. The path limits' rows keep
        their bounds: where du = 0 violates them, elastic mode prices the violation."""
        hard = ~self._soft[self._S]
        return np.where(hard, np.minimum(lo, 0.0), lo), np.where(hard, np.maximum(hi, 0.0), hi)

    def _bounds(self, p: np.ndarray, coef: np.ndarray):
        """The QP's rows' bounds (lo, hi) and the step's bounds (lbx, ubx), from the residual
        at the current answer with parameters p: a row of one entry bounds its variable."""
        g, lbg, ubg = (np.array(v).ravel() for v in self._residual(self.w, p))
        lo, hi = lbg - g, ubg - g
        lbx, ubx = step_bounds(lo[self._single], hi[self._single], coef, self._col, len(self.w))
        return lo, hi, lbx, ubx

    def predicted(self, t: float) -> np.ndarray:
        """The previous answer's state at time t: the preparation's stand-in for the
        measurement."""
        tr = self.nlp.trajectory(PointIterate(self.nlp.core, self.w))
        return tr.states_at(self.names, t - (self.t_start if self.receding else 0.0))[0]

    def step(self, t: float, x_measured: np.ndarray, faults: list[Fault],
             held: dict[str, float]) -> Step:
        """One real-time iteration: the preparation at the previous answer (``prepare_s``),
        then the feedback for the measured state (the latency, ``wall_s``)."""
        t0 = time.perf_counter()
        anchor = self._failed
        if anchor:   # after a failed step, a consistent answer first (below)
            Controller.step(self, t, self.predicted(t), faults, held)
        prepared = self._preparation(t, faults, held)
        prepare_s = time.perf_counter() - t0
        t1 = time.perf_counter()
        dy, stats = (None, {"return_status": "the NLP's functions are not finite at the "
                            "previous answer"}) if prepared is None else self._feedback(
                                prepared, x_measured)
        ok = dy is not None
        if ok:
            self.w = self.w + self.sx * dy
            self.Z = np.array(self._controls(self.w))
        wall = time.perf_counter() - t1
        self.nlp.set_initial_state(x_measured)
        status = "converged" if ok else ("invalid_number" if prepared is None else "error")
        self._failed = not ok
        return Step(t_s=t, status=status, iterations=max(int(stats.get("iter_count", 0) or 0), 0),
                    wall_s=wall, fallback=not ok, objective=None, prepare_s=prepare_s,
                    reanchored=anchor, violations=self.violations() if ok else {})

    def _preparation(self, t: float, faults: list[Fault], held: dict[str, float]):
        """The window at t, linearised at the previous answer (or, where the NLP's functions
        are not finite there, at the last answer where they were); None if at neither."""
        nlp = self.nlp
        self.shift(t)
        self.parameters(t, faults, held)
        x_pred = self.predicted(t)
        nlp.set_initial_state(x_pred)
        p = nlp.core.parameter_vector()
        for w in (self.w, self._w_good):
            if w is None:
                continue
            self.w = w
            Hs, gs, As, coef = self._prepare(w, p)
            coef = np.array(coef).ravel()
            lo, hi, lbx, ubx = self._bounds(p, coef)
            if all(np.all(np.isfinite(np.array(v.nonzeros() if hasattr(v, "nonzeros") else v)))
                   for v in (Hs, gs, As, lo[self._rows], hi[self._rows])):
                self._w_good = w
                break
        else:
            return None
        if self.stage is not None:   # solved at the predicted state, and its sensitivity
            X0 = self._X0
            self.stage.prepare(Hs, gs, As, lo[self._rows], lbx, ubx,
                               (x_pred - self.w[X0]) / self.sx[X0])
        elif self.condensed:   # the QP in the controls, for any initial state
            self._condense(Hs, gs, As, lbx, ubx, lo[self._rows], x_pred)
        return p, Hs, gs, As, coef

    def _feedback(self, prepared, x_measured: np.ndarray):
        """The step for the measured state (None if its QP failed), and the QP's stats."""
        if self.stage is not None:
            X0 = self._X0
            return self.stage.feedback((x_measured - self.w[X0]) / self.sx[X0])
        if self.condensed:
            return self._feedback_condensed(x_measured)
        p, Hs, gs, As, coef = prepared
        p[self._x0_rows] = x_measured   # the measurement enters the initial-state rows
        lo, hi, lbx, ubx = self._bounds(p, coef)
        args = dict(h=Hs, g=gs, a=As, lba=lo[self._rows], uba=hi[self._rows], lbx=lbx, ubx=ubx)
        if self._lam_a is not None:
            args.update(x0=self._dy, lam_a0=self._lam_a, lam_x0=self._lam_x)
        sol = self.qp(**args)
        dy, stats = _answer(self.qp, sol)
        if dy is None:
            return None, stats
        self._dy = dy
        self._lam_a, self._lam_x = np.array(sol["lam_a"]).ravel(), np.array(sol["lam_x"]).ravel()
        return dy, stats


def _answer(qp: ca.Function, sol: dict):
    """A QP's primal answer, or None where it failed or is not finite; and its stats."""
    stats = qp.stats()
    x = np.array(sol["x"]).ravel()
    if not (stats.get("success", False) and np.all(np.isfinite(x))):
        return None, stats
    return x, stats
