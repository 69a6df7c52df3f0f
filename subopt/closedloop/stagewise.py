"""The real-time iteration's QP on the nodes, stage by stage, and its feedback: the QP's answer
for the measured state from an active-set strategy warm-started at the predicted one.

Where the horizon is long (N = 100: 800 controls), condensing the whole QP onto the controls
(``rti``'s dense form) costs seconds a step and its dense QP hundreds of milliseconds. This QP
keeps the structure of an optimal-control problem instead, which a Riccati recursion solves in
time linear in N (Rao, Wright & Rawlings 1998, "Application of interior-point methods to model
predictive control", J. Optim. Theory Appl. 99(3)):

* **The stages** (``intervals.Intervals``). Interval k's linearised collocation equations give
  its inner states v_k and its end node x_k+1 from its start node and its controls, as an
  implicit integrator's sensitivities do (Quirynen, Gros, Houska & Diehl 2017, "Lifted
  collocation integrators for direct optimal control in ACADO toolkit", Math. Program. Comput.
  9): x~_k+1 = A_k x~_k + B_k u_k + c_k, with x~_k = (x_k, u_k-1) and every local variable
  affine in (x~_k, u_k). The objective's terms on the interval become the stage's Hessian and
  gradient; the bounds of v_k and x_k+1 become rows of stage k.
* **Soft path limits, relaxed physical bounds.** A path limit's rows get a non-negative slack
  per stage and limit, priced as the NLP's soft limits price a violation (an exact L1
  penalty). A bound without a slack that the unchanged controls already violate is moved to
  that violation (``_relax``). The QP then has an answer from any measured state.
* **The preparation**, before the measurement: the QP's answer at the state predicted for the
  interval's end, by the primal-dual active-set strategy (Hintermueller, Ito & Kunisch 2002,
  "The primal-dual active set strategy as a semismooth Newton method", SIAM J. Optim. 13(3))
  from the last step's active set, each iterate one Riccati recursion with the held bounds as
  equalities; where it does not settle, from the active set of HPIPM's answer (Frison & Diehl
  2020, "HPIPM: a high-performance quadratic programming framework for model predictive
  control", IFAC-PapersOnLine 53(2); CasADi's ``hpipm`` plugin), whose QP keeps each stage's
  ``SLOTS`` rows nearest their bound. Then the answer's derivative in the initial state at
  that active set: the recursion's gains, run forward.
* **The feedback**, once the state is measured: the prepared answer moved to it along that
  derivative (the tangential predictor of the initial-value embedding: Diehl, Bock & Schloeder
  2005, section 4; Zavala & Biegler 2009, "The advanced-step NMPC controller: optimality,
  stability and robustness", Automatica 45(1)), a matrix-vector product. It is the QP's answer
  where the active set does not change: every free bound is checked, and every held one's
  multiplier must keep its sign. Where one does not, the active-set strategy goes on from
  there (the controls' boxes first, then the rows: bounds on the variables are the case where
  it settles in a few rounds); where it does not settle in ``ACTIVE_SET_ROUNDS``, HPIPM solves
  the QP at the measured state.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .intervals import Intervals

#: HPIPM's options. ``robust`` (iterative refinement of the Newton steps) converges on these
#: QPs where ``speed`` and ``balance`` stall at their iteration limit on N = 100; the
#: sensitivity needs the solution's active set, so the QP is solved to HPIPM's tolerances.
HPIPM_OPTIONS = {"mode": "robust", "iter_max": 60}
#: ... and where that fails, once more in ``balance`` mode: on a QP whose stage dynamics
#: reach 3e5 (scaled; the mismatch plant at N = 30) ``robust`` did not converge in 200
#: iterations, ``balance`` did in 35.
HPIPM_RETRY_OPTIONS = {"mode": "balance", "iter_max": 60}
#: The bound that stands for "none" (HPIPM boxes every variable): scaled units, where the
#: variables are of order one and their real bounds within a few hundred.
HPIPM_INF = 1e4
#: General rows a stage keeps (more, in steps of this, where more are violated at once), and
#: the scaled distance to its bound within which a row is kept.
SLOTS = 8
WORKING_MARGIN = 0.1
#: HPIPM's solves in a row, each with the rows the last answer violated among those left out.
MAX_ROUNDS = 10
#: The curvature of a slack (scaled): keeps HPIPM's Riccati factor positive definite; small
#: beside every price.
SLACK_CURVATURE = 1e-4
#: A held row's penalty in the Riccati recursion (scaled): the row then holds to its
#: multiplier over this, and the stage's factor keeps about ten of its sixteen digits.
PENALTY = 1e6
#: Rounds of the active-set strategy in the feedback before HPIPM solves instead.
ACTIVE_SET_ROUNDS = 8
#: ... and in the preparation, where it refines HPIPM's active set.
PREPARATION_ROUNDS = 10
#: A bound or row is violated beyond this (scaled).
FEASIBILITY_TOL = 1e-6
#: An active multiplier the prediction turns by less than this (the wrong sign) is taken as
#: zero: the stationarity residual it leaves is within what an inexact QP solve leaves.
DUAL_TOL = 1e-5


class StagewiseQp:
    """The RTI step's QP on the nodes (module docstring): ``prepare`` at the linearisation
    and the predicted state, then ``feedback`` for the measured one."""

    def __init__(self, iv: Intervals, price: dict[int, float]):
        """``price``: the state components with a slack (the path limits'), each with its
        price per scaled unit of violation."""
        self.iv = iv
        N, nx, nu = iv.N, iv.nx, iv.nu
        own = sorted(price)
        self.ns = len(own)
        self.slack_of = np.full(nx, -1)
        """Each state component's slack (its index among the stage's slacks; -1: none)."""
        self.slack_of[own] = np.arange(len(own))
        self.price = np.array([price[c] for c in own], float)
        self.nxt, self.nut = nx + nu, nu + self.ns
        blk = self.nxt + self.nut
        self.blk = blk
        self._ABt = None   # (the AB it was made from, its stages transposed)
        self.xoff = np.arange(N + 1) * blk
        self.nvar = N * blk + self.nxt
        self._forms: dict[int, tuple] = {}
        self._resize(SLOTS)
        self.prepared = False
        self.ws = None
        """The working set of the last prepared answer (``WorkingSet``)."""

    def _resize(self, ng: int) -> None:
        """``ng`` general rows a stage: the QP's layout and its HPIPM solver (each built once)."""
        self.ng = ng
        if ng not in self._forms:
            self._layout()
            self._forms[ng] = (self.A_sp, self.amap, self.g_rows, self.ncon, {})
        self.A_sp, self.amap, self.g_rows, self.ncon, self._solvers = self._forms[ng]

    def _hpipm(self, options: dict) -> ca.Function:
        """HPIPM on the current layout with ``options`` (built once each)."""
        key = options["mode"]
        if key not in self._solvers:
            N = self.iv.N
            opts = {"N": N, "nx": [self.nxt] * (N + 1), "nu": [self.nut] * N + [0],
                    "ng": [self.ng] * N + [0], "hpipm": options, "inf": HPIPM_INF,
                    "error_on_fail": False}
            self._solvers[key] = ca.conic("rti_stagewise", "hpipm",
                                          {"h": self.H_sp, "a": self.A_sp}, opts)
        return self._solvers[key]

    def _layout(self) -> None:
        """The QP's sparsity: each stage's dense (x~, u) block of H; A's gap rows
        [A_k B_k -I] and general rows [C_k D_k], stage by stage."""
        N, blk, nxt, ng = self.iv.N, self.blk, self.nxt, self.ng
        xo = self.xoff
        i, j = np.meshgrid(np.arange(blk), np.arange(blk), indexing="ij")
        hr, hc = (xo[:N, None, None] + i).ravel(), (xo[:N, None, None] + j).ravel()
        self.H_sp, hmap = ca.Sparsity.triplet(self.nvar, self.nvar, hr.tolist(), hc.tolist(), True)
        r0 = np.arange(N) * (nxt + ng)
        self.gap_rows = (r0[:, None] + np.arange(nxt)).ravel()
        self.g_rows = (r0[:, None] + nxt + np.arange(ng)).ravel()
        i, j = np.meshgrid(np.arange(nxt), np.arange(blk), indexing="ij")
        a1 = ((r0[:, None, None] + i).ravel(), (xo[:N, None, None] + j).ravel())
        a2 = (self.gap_rows, (xo[1:, None] + np.arange(nxt)).ravel())
        i, j = np.meshgrid(np.arange(ng), np.arange(blk), indexing="ij")
        a3 = ((r0[:, None, None] + nxt + i).ravel(), (xo[:N, None, None] + j).ravel())
        rows = np.concatenate([a1[0], a2[0], a3[0]])
        cols = np.concatenate([a1[1], a2[1], a3[1]])
        self.ncon = N * (nxt + ng)
        self.A_sp, amap = ca.Sparsity.triplet(self.ncon, self.nvar, rows.tolist(), cols.tolist(), True)
        self.hmap, self.amap = np.array(hmap), np.array(amap)
        # the stage's controls (and slacks) in the QP's vector
        self.u_cols = (xo[:N, None] + nxt + np.arange(self.nut)).ravel()

    # -- the preparation -------------------------------------------------------------------
    def prepare(self, Hs, gs, As, b, lbx, ubx, d_pred: np.ndarray) -> None:
        """The QP at the linearisation (scaled H, gradient, equation rows A dy = b, the
        step's bounds), solved at the predicted initial state ``d_pred`` (scaled step of x_0),
        with its sensitivity to it. The active-set strategy starts from the last step's
        active set, which changes little from one step to the next; where it does not settle,
        from HPIPM's answer. ``prepared`` is False where neither found it (the feedback then
        solves at the measured state)."""
        self._condense(Hs, gs, As, b)
        self._bounds(lbx, ubx)
        self.d_pred = np.array(d_pred, float)
        self._relax(self.d_pred)
        self.prepared = False
        found = None if self.ws is None else self._settle(self.ws, self.d_pred)
        if found is None:
            sol = self._solve(self.d_pred)
            found = None if sol is None else self._settle(self._working_set(sol[0], *sol[1]),
                                                          self.d_pred)
        self.ws = None if found is None else found[1]
        if found is not None:
            self.z_pred = found[0]
            self._sensitivity()
            self.prepared = True

    def _settle(self, ws: WorkingSet, d: np.ndarray):
        """The answer at x_0's step d from the working set ws, refined by the active-set
        strategy: (z, its working set), or None."""
        z = self._riccati(ws, d)
        changes = self._changes(ws, z)
        if changes is None:
            return z, ws
        found = self._active_set(ws, changes, d, PREPARATION_ROUNDS)
        return None if found is None else found[:2]

    def _condense(self, Hs, gs, As, b) -> None:
        """Each interval's local variables affine in its stage's (x, u_prev, u): T_k, t_k;
        the stage's Hessian and gradient; the dynamics of x~."""
        iv = self.iv
        N, nx, nu, nz, nL = iv.N, iv.nx, iv.nu, iv.nz, iv.nL
        W = np.zeros((N, nL, nL))
        k, i, j = iv.hessian
        W[k, i, j] = np.array(Hs.nonzeros())
        gl = np.zeros((N, nL))
        gl[iv.first[:, 0], iv.first[:, 1]] = np.array(gs).ravel()
        Aloc = np.zeros((N, iv.nv + nx, nL))
        k, i, j = iv.equations
        Aloc[k, i, j] = np.array(As.nonzeros())
        rhs = np.concatenate([-Aloc[:, :, :nz], b[iv.rows][:, :, None]], axis=2)
        M = np.linalg.solve(Aloc[:, :, nz:], rhs)
        T = np.zeros((N, nL, nz))
        T[:, :nz] = np.eye(nz)
        T[:, nz:] = M[:, :, :nz]
        t = np.zeros((N, nL))
        t[:, nz:] = M[:, :, nz]
        Tt = T.transpose(0, 2, 1)
        Hz = Tt @ W @ T
        hz = np.einsum("kij,kj->ki", Tt, gl + np.einsum("kij,kj->ki", W, t))
        self.T, self.t = T, t
        blk = self.blk
        Hb = np.zeros((N, blk, blk))
        Hb[:, :nz, :nz] = 0.5 * (Hz + Hz.transpose(0, 2, 1))
        Hb[:, nz:, nz:] = SLACK_CURVATURE * np.eye(self.ns)
        g = np.zeros(self.nvar)
        at = self.xoff[:N, None] + np.arange(blk)
        g[at] = np.concatenate([hz, np.broadcast_to(self.price, (N, self.ns))], 1)
        AB = np.zeros((N, self.nxt, blk))
        AB[:, :nx, :nz] = T[:, nz + iv.nv:]
        AB[:, nx:, nx + nu:nz] = np.eye(nu)
        c = np.zeros((N, self.nxt))
        c[:, :nx] = t[:, nz + iv.nv:]
        self.H = np.zeros(len(self.hmap))
        self.H[self.hmap] = Hb.ravel()
        self.g, self.AB, self.c = g, AB, c
        self.Hb, self.gb = Hb, g[at]

    def _bounds(self, lbx, ubx) -> None:
        """The QP's boxes: the controls' step bounds, slacks >= 0; x~_0 fixed in ``_solve``."""
        iv = self.iv
        lb, ub = np.full(self.nvar, -np.inf), np.full(self.nvar, np.inf)
        u = self.u_cols.reshape(iv.N, self.nut)
        controls = iv.L[:, iv.nx + iv.nu:iv.nz]
        lb[u[:, :iv.nu]], ub[u[:, :iv.nu]] = lbx[controls], ubx[controls]
        lb[u[:, iv.nu:]] = 0.0
        self.lb, self.ub = lb, ub
        self.lo_u, self.hi_u = lb[u], ub[u]
        self.held = np.isclose(self.lo_u, self.hi_u, rtol=0.0, atol=1e-12)
        """Controls whose bounds are equal (the past, a failed valve): always fixed."""
        self.bound_lb = lbx[iv.L[:, iv.nz:]] - self.t[:, iv.nz:]
        self.bound_ub = ubx[iv.L[:, iv.nz:]] - self.t[:, iv.nz:]

    def _relax(self, d: np.ndarray) -> None:
        """The local bounds (``loc_lb``, ``loc_ub``) for x_0's step d: a bound without a slack
        that the unchanged controls already violate from there is moved to that violation
        (Powell 1978, "A fast algorithm for nonlinearly constrained optimization
        calculations", Lecture Notes in Math. 630: the linearised constraints relaxed so that
        the QP has a solution). The plant may sit past a bound the model keeps (its tanks
        follow the simulation's narrower gates); the step may then not make it worse, and the
        QP keeps an answer. The path limits have their slacks instead, priced."""
        iv = self.iv
        z0 = self._forward(np.concatenate([d, np.zeros(iv.nu)]),
                           np.zeros((iv.N, self.nut, self.nxt)), self._zero_controls(), self.c)
        loc0 = self._local(z0)
        hard = self.slack_of[iv.component] < 0
        self.loc_lb = np.where(hard, np.minimum(self.bound_lb, loc0), self.bound_lb)
        self.loc_ub = np.where(hard, np.maximum(self.bound_ub, loc0), self.bound_ub)

    def _zero_controls(self) -> np.ndarray:
        """Every stage's controls unchanged (the held ones at their value), slacks zero."""
        return np.where(self.held, self.lo_u, 0.0)

    def _distance(self) -> np.ndarray:
        """Each local bound's scaled room at the zero step (lower bounds, then upper)."""
        return np.concatenate([-self.loc_lb, self.loc_ub], 1)

    def _rows(self, dist: np.ndarray, keep: np.ndarray | None = None) -> None:
        """Each stage's general rows: the ``SLOTS`` bounds of v_k, x_k+1 nearest theirs
        (``keep``: (stage, bound) pairs that must be among them), the rest of the slots
        unbounded."""
        iv, N, nz, ng = self.iv, self.iv.N, self.iv.nz, self.ng
        nW = iv.nv + iv.nx
        d = dist.copy()
        if keep is not None:
            d[keep[:, 0], keep[:, 1]] = -np.inf
        order = np.argsort(d, axis=1, kind="stable")[:, :ng]
        upper, local = order >= nW, order % nW
        kk = np.arange(N)[:, None]
        CD = np.zeros((N, ng, self.blk))
        CD[:, :, :nz] = self.T[kk, nz + local]
        j = self.slack_of[iv.component[local]]
        ki, ri = np.nonzero(j >= 0)
        CD[ki, ri, nz + j[ki, ri]] = np.where(upper[ki, ri], -1.0, 1.0)
        lg = np.where(upper, -np.inf, self.loc_lb[kk, local])
        ug = np.where(upper, self.loc_ub[kk, local], np.inf)
        far = d[kk, order] > WORKING_MARGIN
        lg[far], ug[far] = -np.inf, np.inf
        self.order, self.CD, self.lg, self.ug = order, CD, lg, ug
        A = np.concatenate([self.AB.ravel(), -np.ones(N * self.nxt), CD.ravel()])
        self.A = np.zeros(len(self.amap))
        self.A[self.amap] = A
        self.lba = np.concatenate([-self.c, lg], 1).ravel()
        self.uba = np.concatenate([-self.c, ug], 1).ravel()

    def _solve(self, d: np.ndarray):
        """HPIPM's answer with x_0's step d, the previous controls' part of x~_0 zero, on each
        stage's ``SLOTS`` rows nearest their bound; again with the bounds it violates among
        those left out, until it violates none; (z, lam_a, lam_x) or None."""
        self._resize(SLOTS)
        self._rows(self._distance())
        nx = self.iv.nx
        lb, ub = self.lb.copy(), self.ub.copy()
        lb[:self.nxt], ub[:self.nxt] = 0.0, 0.0
        lb[:nx], ub[:nx] = d, d
        for _ in range(MAX_ROUNDS):
            for options in (HPIPM_OPTIONS, HPIPM_RETRY_OPTIONS):
                solver = self._hpipm(options)
                sol = solver(h=ca.DM(self.H_sp, self.H), g=self.g, a=ca.DM(self.A_sp, self.A),
                             lba=self.lba, uba=self.uba, lbx=lb, ubx=ub)
                self.stats = solver.stats()
                z = np.array(sol["x"]).ravel()
                if self.stats.get("return_status") == 0 and np.all(np.isfinite(z)):
                    break
            else:
                return None
            out = self._violated(z)
            if not len(out):
                return z, (np.array(sol["lam_a"]).ravel(), np.array(sol["lam_x"]).ravel())
            keep = np.concatenate([self._kept(), out])
            need = int(np.bincount(keep[:, 0], minlength=self.iv.N).max())
            if need > self.ng:   # more rows than slots: a stage's worth more of each
                self._resize(SLOTS * -(-need // SLOTS))
            self._rows(self._distance(), keep=keep)
        return None

    def _local(self, z: np.ndarray) -> np.ndarray:
        """Interval by interval, the local (v_k, x_k+1) steps the QP's answer z gives."""
        iv = self.iv
        Z = z[self.xoff[:iv.N, None] + np.arange(iv.nz)]
        return np.einsum("kij,kj->ki", self.T[:, iv.nz:], Z)

    def _violated(self, z: np.ndarray) -> np.ndarray:
        """(stage, bound) pairs of the v_k, x_k+1 bounds z violates, beyond any slack its
        stage has for them."""
        iv = self.iv
        loc = self._local(z)
        s = z[self.u_cols].reshape(iv.N, self.nut)[:, iv.nu:]
        j = self.slack_of[iv.component]
        room = np.where(j >= 0, s[:, np.maximum(j, 0)], 0.0)
        tol = FEASIBILITY_TOL + room
        viol = np.concatenate([self.loc_lb - tol - loc, loc - self.loc_ub - tol], 1)
        return np.argwhere(viol > 0)

    def _kept(self) -> np.ndarray:
        """The (stage, bound) pairs now in the rows and bounded."""
        bounded = np.isfinite(self.lg) | np.isfinite(self.ug)
        k, r = np.nonzero(bounded)
        return np.stack([k, self.order[k, r]], 1)

    # -- the feedback: the active set's affine solution ------------------------------------
    def _working_set(self, z: np.ndarray, lam_a: np.ndarray, lam_x: np.ndarray) -> WorkingSet:
        """The active set of HPIPM's answer z: the boxes and general rows whose multiplier
        exceeds their distance to the bound (an interior point's multipliers are never zero:
        at an inactive bound they are the barrier parameter over that distance), and the
        controls whose bounds are equal (held)."""
        N, blk = self.iv.N, self.blk
        lu = lam_x[self.u_cols].reshape(N, self.nut)
        u = z[self.u_cols].reshape(N, self.nut)
        at_lo = (lu < 0) & (u - self.lo_u < -lu)
        at_hi = (lu > 0) & (self.hi_u - u < lu)
        la = lam_a[self.g_rows].reshape(N, self.ng)
        row = np.einsum("kri,ki->kr", self.CD, z[self.xoff[:N, None] + np.arange(blk)])
        active = ((la < 0) & (row - self.lg < -la)) | ((la > 0) & (self.ug - row < la))
        k, r = np.nonzero(active)
        return WorkingSet(at_lo | at_hi, at_hi, k, self.order[k, r])

    def _row(self, k: np.ndarray, b: np.ndarray):
        """Local bounds b of stages k (lower ones first, then upper: ``_distance``'s order) as
        rows on the stage's (x~, u): coefficients (m, blk) and the values they are held at."""
        iv = self.iv
        nW = iv.nv + iv.nx
        upper, local = b >= nW, b % nW
        C = np.zeros((len(k), self.blk))
        C[:, :iv.nz] = self.T[k, iv.nz + local]
        j = self.slack_of[iv.component[local]]
        m = np.flatnonzero(j >= 0)
        C[m, iv.nz + j[m]] = np.where(upper[m], -1.0, 1.0)
        value = np.where(upper, self.loc_ub[k, local], self.loc_lb[k, local])
        return C, value, upper

    def _riccati(self, ws: WorkingSet, d: np.ndarray) -> np.ndarray:
        """The QP's answer for x_0's step d with the working set's bounds held as equalities
        (its rows by the penalty ``PENALTY``), by the Riccati recursion over the stages; keeps
        the gains, the cost-to-go and the penalised stage data for the multipliers and the
        sensitivity."""
        iv, N, nxt = self.iv, self.iv.N, self.nxt
        C, value, _ = self._row(ws.k, ws.b)
        Hp = self.Hb.copy()
        gp = self.gb.copy()
        np.add.at(Hp, ws.k, PENALTY * C[:, :, None] * C[:, None, :])
        np.add.at(gp, ws.k, -PENALTY * C * value[:, None])
        self.Hp, self.gp = Hp, gp
        P, p = np.zeros((N + 1, nxt, nxt)), np.zeros((N + 1, nxt))
        K, kff = np.zeros((N, self.nut, nxt)), np.zeros((N, self.nut))
        fixed = ws.fixed | self.held
        value = np.where(ws.upper & ~self.held, self.hi_u, self.lo_u)
        # a fixed control's row of the stage's system is u_j = value: its gain row is zero
        eye = np.eye(self.nut)
        ABt = self._transposed()
        rhs = np.empty((self.nut, nxt + 1))
        for k in range(N - 1, -1, -1):
            At, Pn = ABt[k], P[k + 1]
            Q = Hp[k] + (At @ Pn) @ self.AB[k]
            q = gp[k] + At @ (Pn @ self.c[k] + p[k + 1])
            F = fixed[k]
            rhs[:, :nxt], rhs[:, nxt] = -Q[nxt:, :nxt], -q[nxt:]
            if F.any():
                M = np.where(F[:, None], eye, Q[nxt:, nxt:])
                rhs[F], rhs[F, nxt] = 0.0, value[k, F]
            else:
                M = Q[nxt:, nxt:]
            G = np.linalg.solve(M, rhs)
            K[k], kff[k] = G[:, :nxt], G[:, nxt]
            QG = Q[:nxt, nxt:] @ G
            Pk = Q[:nxt, :nxt] + QG[:, :nxt]
            P[k] = 0.5 * (Pk + Pk.T)
            p[k] = q[:nxt] + QG[:, nxt]
        self.P, self.p, self.K, self.kff = P, p, K, kff
        return self._forward(np.concatenate([d, np.zeros(iv.nu)]), K, kff, self.c)

    def _transposed(self) -> np.ndarray:
        """Each stage's dynamics matrix transposed, contiguous: made once per linearisation
        (``AB``), used by every Riccati recursion on it."""
        if self._ABt is None or self._ABt[0] is not self.AB:
            self._ABt = (self.AB, np.ascontiguousarray(self.AB.transpose(0, 2, 1)))
        return self._ABt[1]

    def _forward(self, x0: np.ndarray, K, kff, c) -> np.ndarray:
        """The QP's vector from x~_0 under the stages' affine laws u = K x~ + k (columns: one
        forward pass each)."""
        nxt, blk = self.nxt, self.blk
        z = np.zeros((self.nvar,) + x0.shape[1:])
        x = x0
        for k in range(self.iv.N):
            u = K[k] @ x + (kff[k] if x.ndim == 1 else 0.0)
            o = self.xoff[k]
            z[o:o + nxt], z[o + nxt:o + blk] = x, u
            x = self.AB[k] @ z[o:o + blk] + (c[k] if x.ndim == 1 else 0.0)
        z[self.xoff[-1]:] = x
        return z

    def _multipliers(self, ws: WorkingSet, z: np.ndarray):
        """The working set's multipliers at z (CasADi's sign: negative at a lower bound):
        of the held boxes (stage by stage, every control; read where fixed) and of its rows."""
        N, nxt, blk = self.iv.N, self.nxt, self.blk
        Z = z[self.xoff[:N, None] + np.arange(blk)]
        xn = z[self.xoff[1:, None] + np.arange(nxt)]
        pi = np.einsum("kij,kj->ki", self.P[1:], xn) + self.p[1:]
        grad = np.einsum("kij,kj->ki", self.Hp, Z) + self.gp
        mu = -(grad[:, nxt:] + np.einsum("kij,ki->kj", self.AB[:, :, nxt:], pi))
        C, value, upper = self._row(ws.k, ws.b)
        nu = PENALTY * (np.einsum("mi,mi->m", C, Z[ws.k]) - value)
        return mu, nu, upper

    def _changes(self, ws: WorkingSet, z: np.ndarray):
        """What the answer z at the working set breaks: (held boxes whose multiplier has the
        wrong sign, rows likewise, free controls out of their box, local bounds violated);
        None if nothing (z is then the QP's answer)."""
        N = self.iv.N
        mu, nu, upper = self._multipliers(ws, z)
        lo, hi = self.lo_u, self.hi_u
        free = ~(ws.fixed | self.held)
        wrong_box = ws.fixed & ~self.held & np.where(ws.upper, mu < -DUAL_TOL, mu > DUAL_TOL)
        wrong_row = np.where(upper, nu < -DUAL_TOL, nu > DUAL_TOL)
        u = z[self.u_cols].reshape(N, self.nut)
        out_lo = free & (u < lo - FEASIBILITY_TOL)
        out_hi = free & (u > hi + FEASIBILITY_TOL)
        violated = self._violated(z)
        held = {(int(a), int(b)) for a, b in zip(ws.k, ws.b)}
        violated = np.array([v for v in violated if (int(v[0]), int(v[1])) not in held],
                            int).reshape(-1, 2)
        if not (wrong_box.any() or wrong_row.any() or out_lo.any() or out_hi.any()
                or len(violated)):
            return None
        return wrong_box, wrong_row, out_lo, out_hi, violated

    def _sensitivity(self) -> None:
        """The prepared answer's derivative in x_0's step: the forward pass of the gains."""
        E = np.zeros((self.nxt, self.iv.nx))
        E[np.arange(self.iv.nx), np.arange(self.iv.nx)] = 1.0
        self.S_z = self._forward(E, self.K, None, None)

    def _active_set(self, ws: WorkingSet, changes, d: np.ndarray,
                    rounds: int = ACTIVE_SET_ROUNDS):
        """The QP's answer for x_0's step d by the primal-dual active-set strategy
        (Hintermueller, Ito & Kunisch 2002, "The primal-dual active set strategy as a
        semismooth Newton method", SIAM J. Optim. 13(3)) from the working set ws, whose
        answer broke ``changes``: every bound of the wrong multiplier sign released and every
        violated one held, together, at each round. (z, its working set, the rounds), or None
        if it has not settled in ``rounds``."""
        for n in range(1, rounds + 1):
            ws = ws.changed(changes)
            z = self._riccati(ws, d)
            changes = self._changes(ws, z)
            if changes is None:
                return z, ws, n
        return None

    def feedback(self, d: np.ndarray):
        """The QP's answer for x_0's step d as the NLP's full scaled step (None if every
        method failed), and how it was found: ``{"method": "predicted" | "active_set" |
        "hpipm", "iter_count": the active-set rounds or HPIPM's iterations (0 predicted)}``."""
        if self.prepared:
            z = self.z_pred + self.S_z @ (d - self.d_pred)
            changes = self._changes(self.ws, z)
            if changes is None:
                return self.full_step(z), {"method": "predicted", "iter_count": 0, "success": True}
            found = self._active_set(self.ws, changes, d)
            if found is not None:
                return self.full_step(found[0]), {"method": "active_set",
                                                  "iter_count": found[2], "success": True}
        self._relax(d)
        sol = self._solve(d)
        stats = {"method": "hpipm", "iter_count": int(self.stats.get("iter_count", 0)),
                 "success": sol is not None, "return_status": self.stats.get("return_status")}
        return (None if sol is None else self.full_step(sol[0])), stats

    def full_step(self, z: np.ndarray) -> np.ndarray:
        """The NLP's scaled step from the QP's answer: every interval's local variables."""
        iv = self.iv
        Z = z[self.xoff[:iv.N, None] + np.arange(iv.nz)]
        loc = np.einsum("kij,kj->ki", self.T, Z) + self.t
        dy = np.zeros(iv.n)
        on = iv.L >= 0
        dy[iv.L[on]] = loc[on]
        return dy


class WorkingSet:
    """Which bounds a solve holds: the controls (and slacks) ``fixed`` per stage, at their
    upper bound where ``upper``, else their lower (those whose bounds are equal are fixed
    whatever this says: ``StagewiseQp.held``); and the local bounds held as rows (stage
    ``k``, bound ``b`` in ``StagewiseQp._distance``'s order). Sides, not values: the same set
    serves the next step's bounds."""

    def __init__(self, fixed, upper, k, b):
        self.fixed, self.upper = fixed, upper
        self.k, self.b = np.asarray(k, int), np.asarray(b, int)

    def changed(self, changes) -> WorkingSet:
        """This set with ``StagewiseQp._changes``' findings applied: released where the
        multiplier's sign is wrong, held where violated."""
        wrong_box, wrong_row, out_lo, out_hi, violated = changes
        if wrong_box.any() or out_lo.any() or out_hi.any():   # the boxes first
            wrong_row = np.zeros_like(wrong_row)
            violated = violated[:0]
        fixed = (self.fixed & ~wrong_box) | out_lo | out_hi
        upper = np.where(out_hi, True, np.where(out_lo, False, self.upper))
        keep = ~wrong_row
        k = np.concatenate([self.k[keep], violated[:, 0]])
        b = np.concatenate([self.b[keep], violated[:, 1]])
        return WorkingSet(fixed, upper, k, b)
