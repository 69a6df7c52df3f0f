"""A robust plan solved case by case: a sequential quadratic programme on the shared controls,
each case's states condensed out of its own linearisation (``solve_decomposed``).

The robust NLP (``robust.RobustNlp``) couples its cases only through the controls z. Each
case c is an NLP of its own on z: its states x_c are fixed by its collocation equations
h_c(x_c, z) = 0 given z, and it has its objective J_c and its state bounds (path limits
among them). One iteration (an Sl1QP trust-region SQP: Fletcher, *Practical Methods of
Optimization*, 1987, ch. 14; Nocedal & Wright, *Numerical Optimization*, 2006, sec. 18.5;
the condensing of Biegler, *Nonlinear Programming*, SIAM 2010, ch. 10):

1. every case, alone (``CaseBlock.linearise``, on any worker): its objective's gradient and
   Hessian and its constraints' Jacobian at (x_c, z); the linearised collocation equations
   give the states' step as an affine function of the controls' step, dx_c = T_c dz, so its
   objective becomes a quadratic in dz (H_c, g_c) and its bounds rows D_c dz in [l_c, u_c];
2. the master's QP in dz (nz = 240 for the default rise, whatever the cases) within a box
   |dz| <= radius: the cases' quadratics combined as the robust NLP combines their objectives
   (``mean``: their weighted mean; ``worst``: an epigraph variable t over their linearised
   objectives, each case's curvature weighted by its row's multiplier), the shared rate term,
   the regret bound as a row, and every case's bounds rows near their limits (the others are
   checked on the workers after the solve and join where the step breaks them). A row
   violated at the iterate, and every row of a soft limit, is elastic: its violation a
   non-negative variable priced in the QP's objective (a soft limit at ``soft_weight`` per
   unit, as the monolithic NLP prices its slacks; a hard row at the merit's penalty nu), so
   the QP always has an answer;
3. every case, alone (``CaseBlock.trial``): its states moved by the step, then restored onto
   its collocation equations by Newton's method with z fixed (a feasible path: every iterate is
   a trajectory of every case's model); the step is taken if the L1 merit function (the
   combined objective, the soft limits' penalties and nu times the hard rows' violations)
   falls by a fair part of what the QP predicted, and the radius follows the ratio of the two.

The Hessian is the objectives' own (a sum of squares and terms linear in the states, exact and
positive semi-definite; the collocation equations' curvature left out, as in the real-time
iteration, ``closedloop/rti.py``). The iteration stops when the QP's step predicts a fall of
the merit below ``DUAL_TOL`` (relative) with no hard row violated: the dual and the primal
residual of summary.json. A case's work per iteration is the same whatever the number of
cases; only the QP's rows grow with them.
"""
from __future__ import annotations

import copy
import dataclasses
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .. import interrupt
from ..progress import QUIET, Reporter
from ..scenario.settings import Optimisation, Plant, Robust, Scenario
from ..simulate import SimulationResult, simulate
from .blocksolve import BlockTriangular
from .buffered import Buffered
from .cases import Case, build_cases
from .core import PointIterate, one_entry_rows, silenced_stdout, step_bounds
from .problem import ControlSchedule, build_problem
from .result import OptimalResult
from .robust import Finished, RobustNlp, answer_of_robust, case_outcomes, case_run

#: A bounds row enters the master's QP when it is within this (scaled) of its limit at the
#: current iterate; the others are checked after the QP and join where the step breaks them.
WORKING_MARGIN = 0.1
MAX_ROUNDS = 20
#: The largest hard rows' violation (scaled, summed) of a converged answer.
PRIMAL_TOL = 1e-8
#: Newton's method on one case's collocation equations (scaled residual, iterations).
NEWTON_TOL = 1e-10
NEWTON_MAX = 12
#: A trial's restoration first steps on the Jacobian factorised at the linearisation (the
#: chord method: one residual and one substitution a step, against a Jacobian and a
#: factorisation for Newton's) while each step cuts the residual by at least this factor,
#: up to this many steps; then Newton's method from where it stopped.
CHORD_RATE = 0.5
CHORD_MAX = 10
#: The trust region on the scaled controls' step: its first and largest radius, the ratio of
#: the merit's actual to predicted fall below which a step is refused (and the radius cut),
#: and above which a step on the boundary doubles it (Nocedal & Wright, algorithm 4.1).
RADIUS = (1.0, 10.0)
ACCEPT, EXPAND, SHRINK = 1e-4, 0.75, 0.25
#: What a refused or poor step's length is multiplied by to give the next radius.
CUT = 0.5
#: A hard row's violation below this (scaled) is the restoration's and the QP's rounding,
#: not a violation: the merit does not count it.
VIOLATION_FLOOR = 1e-9
RADIUS_MIN = 1e-8
#: The penalty on a hard row's violation in the merit and the QP (per scaled unit) at the
#: start, and its largest. It is raised tenfold where the QP's step, short of the trust
#: region's boundary, leaves a violated row violated (the penalty then buys the objective
#: rather than feasibility: the steering rule of Byrd, Nocedal & Waltz 2008, "Steering exact
#: penalty methods for nonlinear programming", Optim. Methods Softw. 23(2), simplified), or
#: where the iterate is stationary for the merit with a row still violated; at the largest
#: such an iterate is reported infeasible (Fletcher 1987, section 14.4). And it is raised to
#: the first tenfold above the QP's largest multiplier of a hard row (a row held, not
#: elastic): below it the merit is not exact (Nocedal & Wright 2006, theorem 17.3), so a step
#: that breaks the row for the objective is accepted, and the next QPs, pricing the broken row
#: at nu, break it further while their steps fill the trust region.
NU = (10.0, 1e7)
#: A small multiple of the identity added to the QP's Hessian (the combined objective's is
#: only semi-definite, and DAQP's dual method needs a definite one), and an elastic
#: variable's curvature.
REGULARISATION = 1e-8
ELASTIC_CURVATURE = 1e-6
#: The master's QP solver: qpOASES' dense active-set method (Ferreau, Kirches, Potschka, Bock
#: & Diehl 2014, "qpOASES: a parametric active-set algorithm for quadratic programming",
#: Math. Prog. Comp. 6(4)), which holds every row to machine precision where DAQP, as fast
#: here, returned answers 1e-3 outside rows of these QPs and called them optimal.
DENSE_QP = "qpoases"
#: Its options, in the order tried: where its homotopy's initialisation fails ("QP could not
#: be solved", met on a worst-case QP of 241 variables and 546 rows that PIQP and OSQP solve),
#: the same QP again without ramping (qpOASES' perturbation of its start's multipliers and
#: bounds), which solved it to the same answer.
DENSE_QP_OPTIONS = ({"printLevel": "none", "error_on_fail": False},
                    {"printLevel": "none", "error_on_fail": False, "enableRamping": False})


@dataclass
class Linearised:
    """What a case sends the master at an iterate (dz: the scaled controls' step)."""

    value: float
    """J_c at the iterate (without the shared rate term and the soft limits' penalties)."""
    gradient: np.ndarray
    hessian: np.ndarray
    rows: np.ndarray
    """The bounds rows near their limits (indices among the case's bounded states)."""
    D: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    """Those rows: lo <= D dz <= hi."""
    price: np.ndarray
    """Those rows' price per scaled unit of violation: a soft limit's (``soft_weight`` per
    unit), 0 for a hard row (the merit's nu prices it)."""
    soft: float
    """The soft limits' penalty at the iterate."""
    violation: float
    """The hard rows' violation at the iterate (sum, scaled)."""
    z_lo: np.ndarray
    z_hi: np.ndarray
    """The controls' step bounds."""


@dataclass
class Trial:
    """A case at a trial step: J_c, its soft penalty, its hard rows' violation, its iterate."""

    value: float
    soft: float
    violation: float
    y: np.ndarray
    shift: np.ndarray | None = None
    """Each bounds row's value at the trial beyond its linearised prediction (scaled): the
    second-order correction's (``_corrected``)."""


class CaseNlp(RobustNlp):
    """A case's own NLP for the decomposed solve: its soft limits held as hard rows (their
    slacks are the master's elastic variables, priced as the monolithic NLP prices them), and
    no solver of its own."""

    def _held_soft(self, pc) -> bool:
        return False


#: The parameters of a ``FaultedNlp``: interval k's free valves deliver keep_k * z_k + add_k
#: (+ hold_k * z_f, z_f the commands of the interval f its stuck valves failed in), nz x N
#: each; and the scheduled valves' apertures, one column an interval.
FAULT_PARAMETERS = ("fault_keep", "fault_add")
HOLD_PARAMETER = "fault_hold"
SCHEDULED_PARAMETER = "fault_u"


def stuck_from(case: Case, t_grid: np.ndarray):
    """The interval a case's stuck free valves failed in (None: none is stuck); "several"
    where they failed in more than one."""
    free = {c.name for c in case.prob.free}
    at = {k for f, k in case.fault_nodes(t_grid) if f.control in free and f.fails == "stuck"}
    return None if not at else (at.pop() if len(at) == 1 else "several")


class FaultedNlp(CaseNlp):
    """A case's NLP whose valve faults are parameters, not the expressions of
    ``Case.control_map`` and ``Case.fixed_inputs``: one NLP, differentiated once, serves
    every case of one boat whose stuck valves (if any) failed in interval ``held_from``
    (``CaseBlock.like``). A failed valve delivers an affine function of its commands
    (``Fault.aperture``: 0, 1, or what it was commanded when it failed), so each fault is the
    same expression with other numbers, and values of 1 and 0 give the case's own NLP's
    numbers exactly. The stuck valves' interval is the NLP's, not a parameter: as a
    parameter every interval's equations would depend on every interval's commands, a dense
    Jacobian that doubled a linearisation's time."""

    def __init__(self, *args, held_from: int | None = None, **kwargs):
        self.held_from = held_from
        super().__init__(*args, **kwargs)

    def _stages(self):
        N, prob, t = self.opt.intervals, self.prob, self._times()
        U = self.core.parameter(SCHEDULED_PARAMETER, len(prob.fixed_controls(0.0)), N)
        self.core.parameters[SCHEDULED_PARAMETER] = np.array(
            [prob.fixed_controls(tk) for tk in t]).T
        on = [1.0 if tk >= self.opt.pitch_tracking_from else 0.0 for tk in t]
        return [self.h] * N, lambda k: (U[:, k], prob.inputs(t[k]), on[k])

    def _control_map(self, controls):
        N, nz = self.opt.intervals, self.prob.nz
        keep, add = (self.core.parameter(n, nz, N) for n in FAULT_PARAMETERS)
        self.core.parameters[FAULT_PARAMETERS[0]] = np.ones((nz, N))
        self.core.parameters[FAULT_PARAMETERS[1]] = np.zeros((nz, N))
        if self.held_from is None:
            return lambda k, z: keep[:, k] * z + add[:, k]
        hold, held = self.core.parameter(HOLD_PARAMETER, nz, N), controls[self.held_from]
        self.core.parameters[HOLD_PARAMETER] = np.zeros((nz, N))
        return lambda k, z: keep[:, k] * z + add[:, k] + hold[:, k] * held

    def _times(self) -> list[float]:
        """Each interval's start as the transcription sums it (``transcribe``)."""
        t, out = 0.0, []
        for _ in range(self.opt.intervals):
            out.append(t)
            t += self.h
        return out

    def values_of(self, case: Case) -> dict | None:
        """This NLP's parameters for ``case`` (on its problem): None where its faults are not
        of this form (two faults on one free valve; a stuck valve failed in another interval
        than ``held_from``), or its grid's times are not the sums the faults' stage inputs
        would be evaluated at."""
        N, nz, prob = self.opt.intervals, self.prob.nz, self.prob
        if (not np.array_equal(self._times(), self.t_grid[:-1])
                or stuck_from(case, self.t_grid) != self.held_from):
            return None
        keep, add, hold = np.ones((nz, N)), np.zeros((nz, N)), np.zeros((nz, N))
        free = [c.name for c in prob.free]
        acting = [(f, k) for f, k in case.fault_nodes(self.t_grid) if f.control in free]
        if len({f.control for f, _ in acting}) < len(acting):
            return None
        for f, k in acting:
            i, a0 = free.index(f.control), f.aperture(0.0, 0.0)
            keep[i, k:] = f.aperture(1.0, 0.0) - a0
            add[i, k:] = a0
            hold[i, k:] = f.aperture(0.0, 1.0) - a0
        fixed = case.fixed_inputs(self.t_grid, self.opt.pitch_tracking_from)
        u = (self.core.parameters.value(SCHEDULED_PARAMETER) if fixed is None
             else np.array([np.ravel(fixed(k)[0]) for k in range(N)]).T)
        out = dict(zip(FAULT_PARAMETERS + (SCHEDULED_PARAMETER,), (keep, add, u)))
        if self.held_from is not None:
            out[HOLD_PARAMETER] = hold
        return out


class CaseBlock:
    """One case's NLP (``CaseNlp``), linearised and condensed onto the shared controls, moved
    along a step and restored onto its equations. Every call takes the iterate y (the master
    keeps every case's), so a block rebuilt elsewhere (a worker lost) answers as this one
    would."""

    def __init__(self, nlp: CaseNlp, rate_weight: float, soft_weight: float,
                 nominal_plan: SimulationResult):
        self.nlp, self.nominal_plan = nlp, nominal_plan
        core = nlp.core
        sym = core.symbols()
        X, P = sym.x, sym.p
        self.sx = np.array(sym.x_scale).ravel()
        sg = sym.g_scale
        Sx = ca.diag(sym.x_scale)
        self.rate = rate_weight * nlp.rate
        f = nlp.case_J[0] - self.rate   # the shared rate term is the master's
        Js = ca.diag(1.0 / sg) @ ca.jacobian(sym.g, X) @ Sx
        # each row of one entry bounds one variable (the step's bounds); the others are the
        # collocation (and continuity) equations
        single, eq, self._col = one_entry_rows(Js)
        self.U = core.positions(nlp.phase.Z)
        X0 = core.positions([nlp.phase.X[0]])
        n = X.numel()
        self.S = np.setdiff1d(np.arange(n), np.concatenate([self.U, X0]))
        if len(self.S) != len(eq):
            raise ValueError("a case with variables other than its controls, its initial "
                             "state and the states its equations fix")
        A_S = Js[eq, :][:, self.S.tolist()]
        A_U = ca.densify(Js[eq, :][:, self.U.tolist()])
        # A_S solved interval by interval (``BlockTriangular``), the functions' results handed
        # to numpy without a DM between (``Buffered``)
        self._lin = Buffered(ca.Function("case_lin", [X, P], [
            Sx @ ca.hessian(f, X)[0] @ Sx, self.sx * ca.gradient(f, X), f, A_S, A_U]))
        self._solver = BlockTriangular(A_S.sparsity())
        self._h_rows, self._h_cols = (np.array(v, dtype=int) for v in
                                      self._lin.f.sparsity_out(0).get_triplet())
        self._f = Buffered(ca.Function("case_f", [X, P], [f]))
        r = (sym.g[eq] - sym.lbg[eq]) / sg[eq]
        self._residual = Buffered(ca.Function("case_residual", [X, P], [r]))
        self._jacobian = Buffered(ca.Function("case_jacobian", [X, P], [A_S]))
        self._single = Buffered(ca.Function("case_single", [X, P], [
            sym.g[single] / sg[single], sym.lbg[single] / sg[single],
            sym.ubg[single] / sg[single]]))
        # each such row's coefficient on its variable: constant for a bound on a variable
        # itself (evaluated once, not the Jacobian at every call)
        coef = ca.sum2(Js[single, :])
        self._coef = Buffered(ca.Function("case_coef", [X, P], [coef]))
        self.p = core.parameter_vector()
        self._coef_fixed = None if ca.depends_on(coef, X) else self._coef(
            np.zeros(X.numel()), self.p)[0]
        self._price = self._soft_prices(soft_weight)
        self._at = None   # the iterate of the last linearisation
        self._y0 = nlp.core.guess_vector()
        self._values: dict = {}   # the parameters this case sets on a shared NLP

    def like(self, values: dict, nominal_plan: SimulationResult) -> "CaseBlock":
        """The block of another case on this block's NLP (a ``FaultedNlp``) and functions:
        ``values`` its parameters, which the NLP holds now, with its guess (its own nominal
        plan flown, set by ``set_guess``: ``build_block``). Only the iterate's state is its
        own; the functions are shared, which is safe since a process calls its blocks one at
        a time."""
        other = copy.copy(self)
        other._values, other.nominal_plan, other._at = dict(values), nominal_plan, None
        other.p, other._y0 = self.nlp.core.parameter_vector(), self.nlp.core.guess_vector()
        if other._coef_fixed is not None:
            other._coef_fixed = other._coef(np.zeros(len(self.sx)), other.p)[0]
        return other

    def _own(self) -> None:
        """The shared NLP's parameters set to this case's (for what reads them from the NLP
        rather than from ``p``: the guess, the answer's states and objective)."""
        self.nlp.core.parameters.update(self._values)

    def _soft_prices(self, soft_weight: float) -> np.ndarray:
        """The price of a scaled unit of each variable's violation: ``soft_weight`` per unit
        of the soft limit that bounds it (the monolithic NLP's slack penalty), 0 elsewhere."""
        price = np.zeros(len(self.sx))
        rows = [r for r in self.nlp.path_rows if r.limit.soft]
        if rows:
            cols = self.nlp.core.positions([r.value for r in rows])
            price[cols] = soft_weight * self.sx[cols] / np.array([r.scale for r in rows])
        return price

    # -- the master's calls, each with the iterate y --------------------------------------
    def start(self) -> tuple[np.ndarray, bool]:
        """The NLP's guess (the nominal optimum's plan flown by this case's boat) restored
        onto the case's equations, and True; the guess and False where Newton's method does
        not converge."""
        y = self._y0
        restored = self._restore(y)
        return (y, False) if restored is None else (restored, True)

    def rate_hessian(self) -> np.ndarray:
        """The Hessian of the shared rate term (a quadratic in the controls, zero at zero) in
        the scaled controls."""
        X = self.nlp.core.symbols().x
        H = np.array(ca.densify(ca.Function("rate_h", [X], [ca.hessian(self.rate, X)[0]])(
            np.zeros(X.numel()))))[np.ix_(self.U, self.U)]
        su = self.sx[self.U]
        return su[:, None] * H * su[None, :]

    def linearise(self, y: np.ndarray) -> Linearised:
        """The case's objective as a quadratic in dz, and its bounds rows near their limits
        (``WORKING_MARGIN``) or past them."""
        H, g, f, A_S, A_U = self._lin(y, self.p)
        self._factors = self._solver.factorise(A_S)
        M = self._solver.solve(self._factors, A_U)
        T = np.zeros((len(y), len(self.U)))
        T[self.S] = -M
        T[self.U, np.arange(len(self.U))] = 1.0
        Hz = self._condensed(H, T)
        lbx, ubx, over = self._step_bounds(y)
        bounded = np.flatnonzero(np.isfinite(lbx[self.S]) | np.isfinite(ubx[self.S]))
        self._T, self._D, self._bounded = T, -M[bounded], bounded
        self._lo, self._hi = lbx[self.S][bounded], ubx[self.S][bounded]
        self._row_price = self._price[self.S][bounded]
        self._at = np.array(y)
        rows = np.flatnonzero(np.minimum(-self._lo, self._hi) < WORKING_MARGIN)
        soft, hard = self._penalties(over)
        return Linearised(float(f), T.T @ g, 0.5 * (Hz + Hz.T), rows,
                          self._D[rows], self._lo[rows], self._hi[rows], self._row_price[rows],
                          soft, hard, lbx[self.U], ubx[self.U])

    def broken(self, y: np.ndarray, dz: np.ndarray, known: np.ndarray):
        """The bounds rows outside ``known`` that the step dz breaks: (rows, D, lo, hi,
        price)."""
        self._at_y(y)
        Ddz = self._D @ dz
        tol = 1e-8 * (1.0 + np.abs(Ddz))
        out = np.setdiff1d(np.flatnonzero((Ddz < self._lo - tol) | (Ddz > self._hi + tol)),
                           known)
        return out, self._D[out], self._lo[out], self._hi[out], self._row_price[out]

    def trial(self, y: np.ndarray, dz: np.ndarray) -> Trial | None:
        """y moved by the step dz (the states by their linearised response) and restored onto
        the case's equations with its controls fixed; None where Newton's method fails."""
        self._at_y(y)
        y_new = self._restore(self._chord(y + self.sx * (self._T @ dz)))
        if y_new is None:
            return None
        soft, hard = self._penalties(self._step_bounds(y_new)[2])
        Sb = self.S[self._bounded]
        shift = (y_new[Sb] - y[Sb]) / self.sx[Sb] - self._D @ dz
        return Trial(float(self._f(y_new, self.p)[0]), soft, hard, y_new, shift)

    def broken_bounds(self, y: np.ndarray, top: int = 3) -> list[str]:
        """The hard bounds the iterate breaks most (scaled), by state and time: what a plan
        that is not feasible is told by."""
        _, _, over = self._step_bounds(y)
        over = np.where(self._price > 0, 0.0, over)
        out = []
        for i in np.argsort(-over)[:top]:
            if over[i] <= VIOLATION_FLOOR:
                break
            state, t = self._where().get(int(i), ("a variable", float("nan")))
            out.append(f"{state} at {t:.1f} s by {over[i]:.3g} (scaled)")
        return out

    def _where(self) -> dict:
        """Each state variable's column -> (its state's name, its time)."""
        if not hasattr(self, "_names"):
            names = self.nlp.prob.state_names
            self._names = {}
            for tp, xk in self.nlp.phase.path_points:
                for j, col in enumerate(self.nlp.core.positions([xk])):
                    self._names[int(col)] = (names[j], float(tp))
        return self._names

    def finish(self, y: np.ndarray, t_grid: np.ndarray, Z: np.ndarray, scenario: Scenario,
               boat) -> Finished:
        """The case at the answer: its states at the nodes, its objective, and the plan
        (commands ``Z`` per interval of ``t_grid``) re-simulated on its boat."""
        self._own()
        it = PointIterate(self.nlp.core, y)
        plan = ControlSchedule(self.nlp.prob, t_grid, Z)
        return Finished(self.nlp.states(it), float(it.value(self.nlp.case_J[0])),
                        case_run(scenario, boat, plan, self.nominal_plan), self.nominal_plan,
                        self.broken_bounds(y))

    # -- inside ---------------------------------------------------------------------------
    def _at_y(self, y: np.ndarray) -> None:
        if self._at is None or not np.array_equal(self._at, y):
            self.linearise(y)

    def _condensed(self, h: np.ndarray, T: np.ndarray) -> np.ndarray:
        """T' H T for the Hessian H given by its nonzeros ``h``, on the rows and columns where
        H is not zero: the objective's curvature lies on a few states (roll, pitch, depth),
        a fifth of the variables, and the rest of its pattern holds terms the scenario's
        weights make zero."""
        on = h != 0.0
        R, at = np.unique(self._h_rows[on], return_inverse=True)
        H_R = np.zeros((len(R), len(R)))
        H_R[at, np.searchsorted(R, self._h_cols[on])] = h[on]
        T_R = T[R]
        return T_R.T @ (H_R @ T_R)

    def _step_bounds(self, y: np.ndarray):
        """Each variable's step bounds (scaled; infinite where none) from the rows of one
        entry linearised at y, and each variable's violation of them there (scaled)."""
        g, lbg, ubg = self._single(y, self.p)
        c = self._coef(y, self.p)[0] if self._coef_fixed is None else self._coef_fixed
        lbx, ubx = step_bounds(lbg - g, ubg - g, c, self._col, len(y))
        over = np.maximum(0.0, np.maximum(lbx, -ubx))
        return lbx, ubx, over

    def _penalties(self, over: np.ndarray) -> tuple[float, float]:
        """The soft limits' penalty and the hard rows' violation (summed, scaled)."""
        soft = self._price > 0
        hard = over[~soft]
        return float(self._price[soft] @ over[soft]), float(hard[hard > VIOLATION_FLOOR].sum())

    def _chord(self, y: np.ndarray) -> np.ndarray:
        """y moved towards the case's equations by chord steps on the Jacobian factorised at
        the last linearisation while each halves the residual (``CHORD_RATE``; a step that
        does not is undone)."""
        y = np.array(y, dtype=float)
        last, before = np.inf, y
        for _ in range(CHORD_MAX):
            r = self._residual(y, self.p)[0]
            size = np.max(np.abs(r))
            if not size <= CHORD_RATE * last:   # slower, worse, or not finite
                return before
            if size < NEWTON_TOL:
                return y
            before, last = y, size
            y = y.copy()
            y[self.S] -= self.sx[self.S] * self._solver.solve(self._factors, r)
        return y

    def _restore(self, y: np.ndarray) -> np.ndarray | None:
        """y restored onto the case's equations by Newton's method, its controls and initial
        state fixed; None where it does not converge."""
        y = np.array(y, dtype=float)
        for _ in range(NEWTON_MAX):
            r = self._residual(y, self.p)[0]
            if not np.all(np.isfinite(r)):
                return None
            if np.max(np.abs(r)) < NEWTON_TOL:
                return y
            factors = self._solver.factorise(self._jacobian(y, self.p)[0])
            y[self.S] -= self.sx[self.S] * self._solver.solve(factors, r)
        return None


# -- building the cases -------------------------------------------------------------------
@dataclass(frozen=True)
class CaseSpec:
    """What builds one case's block anywhere (a worker): the scenario, the robust settings,
    the case's place among them and the nominal optimum's plan (the start)."""

    scenario: Scenario
    opt: Optimisation
    index: int
    t_grid: np.ndarray
    Z: np.ndarray
    key: tuple = field(init=False, repr=False, compare=False)
    """The case's name among a worker's blocks: its problem's (``problem_id``) and its
    index; named once where the spec is made (the scenario's repr takes milliseconds, and
    every call on a worker looks its block up by it)."""

    def __post_init__(self):
        object.__setattr__(self, "key", (problem_id(self.scenario, self.opt, self.Z),
                                         self.index))


def problem_id(scenario: Scenario, opt: Optimisation, Z: np.ndarray) -> str:
    """One robust problem's name among a worker's blocks: its scenario, settings and start."""
    return f"{scenario.name}:{hash((repr((scenario, opt)), Z.tobytes())) & 0xFFFFFFFF:08x}"


class Shared:
    """What a robust problem's cases share where they are built: the standard run, the
    nominal problem and the cases (``build_cases``)."""

    def __init__(self, scenario: Scenario, opt: Optimisation, nominal_prob=None,
                 standard: SimulationResult | None = None):
        nominal_opt = dataclasses.replace(opt, robust=None)
        self.standard = standard if standard is not None else simulate(scenario)
        self.prob = (nominal_prob if nominal_prob is not None
                     else build_problem(scenario, nominal_opt))
        self.cases = build_cases(scenario, opt, self.prob)
        self.templates: dict = {}
        """A block on a ``FaultedNlp`` for each template that more than one case shares
        (``template_key``): the NLP and functions their blocks take (``CaseBlock.like``)."""

    def template_key(self, index: int, t_grid: np.ndarray):
        """The template case ``index`` is built on (``FaultedNlp``): its problem's id and the
        interval its stuck valves failed in; None where it is built on an NLP of its own: the
        first case (whose NLP is the result's), a case whose stuck valves failed in several
        intervals, and a case no other after the first shares a template with."""
        def key(c):
            at = stuck_from(c, t_grid)
            return None if at == "several" else (id(c.prob), at)
        mine = key(self.cases[index])
        if index == 0 or mine is None:
            return None
        return mine if sum(key(c) == mine for c in self.cases[1:]) > 1 else None


def build_block(spec: CaseSpec, shared: Shared, nominal_run: SimulationResult | None = None
                ) -> CaseBlock:
    """The block of case ``spec.index``: its NLP from the nominal plan flown by its boat
    (``nominal_run``, or simulated here)."""
    sc, opt = spec.scenario, spec.opt
    rc, case = opt.robust.cases[spec.index], shared.cases[spec.index]
    plan = ControlSchedule(shared.prob, spec.t_grid, spec.Z)
    run = (nominal_run if nominal_run is not None
           else case_run(sc, rc.boat, plan, shared.standard))
    one = dataclasses.replace(opt, robust=Robust((rc,), "mean", (1.0,)))
    key = shared.template_key(spec.index, spec.t_grid)
    if key is not None:
        template = shared.templates.get(key)
        if template is None:
            nlp = FaultedNlp(sc, one, shared.standard, [case], solver=False, held_from=key[1])
            template = shared.templates[key] = CaseBlock(nlp, opt.weights.rate,
                                                         opt.soft_weight, run)
        values = template.nlp.values_of(case)
        if values is not None:
            template.nlp.core.parameters.update(values)   # before the guess, which may read them
            template.nlp.set_guess(shared.standard, spec.Z, case_sources=[run])
            return template.like(values, run)
    nlp = CaseNlp(sc, one, shared.standard, [case], solver=False)
    nlp.set_guess(shared.standard, spec.Z, case_sources=[run])
    return CaseBlock(nlp, opt.weights.rate, opt.soft_weight, run)


def trials(blocks_ys, dz: np.ndarray) -> list:
    """Each (block, iterate)'s trial of the step dz in turn, None for the rest once one
    fails: a step that one case cannot follow is refused whatever the others give
    (``_point``), so their restorations would be wasted."""
    out, pairs = [], list(blocks_ys)
    for block, y in pairs:
        out.append(block.trial(y, dz))
        if out[-1] is None:
            return out + [None] * (len(pairs) - len(out))
    return out


class LocalCases:
    """The cases' blocks in this process, called one after the other: the master's
    interface to its cases (``sweep/robust.py``'s Dask cases have the same calls)."""

    def __init__(self, specs: list[CaseSpec], shared: Shared, nominal_runs: list):
        self.blocks = [build_block(s, shared, r) for s, r in zip(specs, nominal_runs)]
        first = self.blocks[0]
        self.nlp0 = first.nlp
        """The first case's NLP: the result's (its states, terms and diagnosis)."""
        self.controls_at = (first.U, first.sx)
        """Where the controls sit in a case's decision vector, and its scales."""

    def start(self) -> list:
        return [b.start() for b in self.blocks]

    def rate_hessian(self) -> np.ndarray:
        return self.blocks[0].rate_hessian()

    def linearise(self, ys: list) -> list[Linearised]:
        return [b.linearise(y) for b, y in zip(self.blocks, ys)]

    def broken(self, ys: list, dz: np.ndarray, known: list) -> list:
        return [b.broken(y, dz, k) for b, y, k in zip(self.blocks, ys, known)]

    def trial(self, ys: list, dz: np.ndarray) -> list:
        return trials(zip(self.blocks, ys), dz)

    def finish(self, ys: list, t_grid, Z, scenario, boats) -> list[Finished]:
        return [b.finish(y, t_grid, Z, scenario, boat)
                for b, y, boat in zip(self.blocks, ys, boats)]

    def close(self) -> None:
        pass


class LocalEngine:
    """Runs the cases in this process (``solve``'s default; the command line's is Dask's)."""

    workers = 1

    def cases(self, specs: list[CaseSpec], shared: Shared, nominal_runs: list, report):
        return LocalCases(specs, shared, nominal_runs)


# -- the master ---------------------------------------------------------------------------
@dataclass
class Outer:
    """One outer iteration, as the live line and summary.json show it."""

    iteration: int
    objective: float
    """The robust NLP's objective at the iterate (the soft limits' penalties in it)."""
    primal: float
    """The hard rows' violation over every case and the regret bound's, at the iterate
    (scaled): the primal residual."""
    dual: float
    """The fall of the merit the QP's step predicts, relative to the objective: the dual
    residual (zero at a KKT point)."""
    radius: float
    """The trust region's radius the step was taken in (scaled controls)."""
    rows: int
    """The QP's bounds rows (the cases' rows near their limits)."""
    wall_s: float

    def progress(self) -> str:
        return (f"outer iteration {self.iteration}, objective {self.objective:.6g}, primal "
                f"{self.primal:.1e}, dual {self.dual:.1e}")

    def line(self) -> str:
        return (f"-- outer {self.iteration}: objective {self.objective:.8g}, primal "
                f"{self.primal:.1e}, dual {self.dual:.1e}, radius {self.radius:.3g}, "
                f"{self.rows} rows, {self.wall_s:.2f} s")


@dataclass
class Combination:
    """How the cases' objectives combine (``optimisation.robust``), with the shared rate."""

    combine: str
    weights: np.ndarray
    tie_break: float
    rate_hessian: np.ndarray
    regret_bound: float | None = None
    nominal: int | None = None

    def rate(self, z: np.ndarray) -> float:
        return float(0.5 * z @ self.rate_hessian @ z)

    def value(self, values, z: np.ndarray) -> float:
        """The robust NLP's objective from the cases' J_c and the controls z (scaled), the
        soft limits' penalties apart."""
        v = np.asarray(values, dtype=float)
        if self.combine == "worst":
            return float(v.max() + self.tie_break * v.mean() + self.rate(z))
        return float(self.weights @ v + self.rate(z))

    def regret_violation(self, values, z: np.ndarray) -> float:
        if self.regret_bound is None:
            return 0.0
        return max(0.0, values[self.nominal] + self.rate(z) - self.regret_bound)


@dataclass
class Point:
    """The master's iterate: every case's, the controls, and the merit's parts there."""

    ys: list
    z: np.ndarray
    values: list
    soft: float
    violation: float
    """The hard rows' violation, the regret bound's with it."""

    def merit(self, comb: Combination, nu: float) -> float:
        return comb.value(self.values, self.z) + self.soft + nu * self.violation

    def objective(self, comb: Combination) -> float:
        return comb.value(self.values, self.z) + self.soft


@dataclass
class SqpAnswer:
    status: str
    message: str
    z: np.ndarray
    ys: list
    history: list = field(default_factory=list)
    objective: float | None = None
    """The robust NLP's objective at ``z`` (the soft limits' penalties in it)."""


class _DenseQp:
    """One qpOASES object of one QP shape, called through numpy buffers (``Buffered``): the
    dense matrices of a master QP (a few hundred thousand numbers) cost more to turn into
    DMs than a hot-started solve takes."""

    def __init__(self, n: int, m: int, options: dict):
        with silenced_stdout():   # qpOASES' banner, printed where its memory is made
            self.f = ca.conic("robust_qp", DENSE_QP, {"h": ca.Sparsity.dense(n, n),
                                                      "a": ca.Sparsity.dense(m, n)}, options)
            self.call = Buffered(self.f)
        self.zeros = {k: np.zeros(self.f.nnz_in(k)) for k in self.f.name_in()}

    def __call__(self, args: dict):
        """The answer {x, lam_a}, or None where qpOASES fails."""
        with silenced_stdout():   # qpOASES' banner, where a solve makes its memory anew
            x, _, lam_a, _ = self.call(*(args.get(k, z) for k, z in self.zeros.items()))
        if self.call.stats().get("success") and np.all(np.isfinite(x)):
            return {"x": x, "lam_a": lam_a}
        return None


def _dense_qp(cache: dict, args: dict):
    """The QP's answer (a dict of numpy arrays) by the first of ``DENSE_QP_OPTIONS`` that
    solves it, or None. A solver object is kept per QP shape, since qpOASES called again on
    a QP of the shape it last solved starts from its last working set; one that failed is
    dropped and the QP tried again from nothing, since after some failures (a singular working
    set) it refuses every later QP ("previous QP is not solved"), and a working set carried
    over can be the failure's cause where a cold start succeeds."""
    n, m = args["h"].shape[0], args["a"].shape[0]
    for options in DENSE_QP_OPTIONS:
        key = (n, m, repr(options))
        for _ in range(2 if key in cache else 1):
            if key not in cache:
                cache[key] = _DenseQp(n, m, options)
            sol = cache[key](args)
            if sol is not None:
                return sol
            del cache[key]
    return None


@dataclass
class Rows:
    """The QP's bounds rows of one case: lo <= D dz <= hi, each row's price (> 0: elastic),
    and each row's index among the case's bounded states (what names it from QP to QP)."""

    D: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    price: np.ndarray
    ids: np.ndarray

    def add(self, ids, D, lo, hi, price) -> None:
        self.D, self.lo = np.vstack([self.D, D]), np.concatenate([self.lo, lo])
        self.hi, self.price = np.concatenate([self.hi, hi]), np.concatenate([self.price, price])
        self.ids = np.concatenate([self.ids, ids])


#: The master QP's places grow to this multiple of the rows (or elastic variables) that
#: overflowed them, rounded up to a multiple of ``PLACES_QUANTUM``.
PLACES_GROWTH = 1.25
PLACES_QUANTUM = 32


class Places:
    """Where each row of the master's QP goes, kept from QP to QP: qpOASES' working set names
    rows and variables by position, so it means the same constraints at the next QP (and
    starts it from there: hot) only if each case's row and each elastic variable keep their
    places. A row takes a place the first time it enters and keeps it; a place left empty
    holds a free row (no coefficients, no bounds), an elastic variable's a variable fixed at
    zero. When the rows overflow the places, they are laid out anew from the QP at hand, with
    room to grow (a new shape: one cold start)."""

    def __init__(self):
        self.table: dict = {}
        self.size = 0

    def of(self, ids: list) -> np.ndarray:
        new = [i for i in ids if i not in self.table]
        if len(self.table) + len(new) > self.size:
            self.table.clear()
            self.size = PLACES_QUANTUM * int(np.ceil(PLACES_GROWTH * len(ids) / PLACES_QUANTUM))
            new = ids
        for i in new:
            self.table[i] = len(self.table)
        return np.fromiter((self.table[i] for i in ids), dtype=int, count=len(ids))


@dataclass
class MasterLayout:
    """The master's QP solver objects and the places of its rows and elastic variables."""

    solvers: dict = field(default_factory=dict)
    rows: Places = field(default_factory=Places)
    elastic: Places = field(default_factory=Places)


def _objective_model(comb: Combination, lins: list[Linearised], z, lam):
    """The combined objective's quadratic model in dz: (H, g)."""
    nc = len(lins)
    Hr, gr = comb.rate_hessian, comb.rate_hessian @ z
    if comb.combine == "worst":
        sig = lam["epi"] + comb.tie_break / nc
        g = comb.tie_break / nc * sum(L.gradient for L in lins) + gr
    else:
        sig = comb.weights
        g = sum(w * L.gradient for w, L in zip(sig, lins)) + gr
    H = sum(s * L.hessian for s, L in zip(sig, lins)) + Hr
    if comb.regret_bound is not None:
        H = H + lam["regret"] * (lins[comb.nominal].hessian + Hr)
    return H, g


def _master_qp(comb: Combination, lins: list[Linearised], z, lam, rows: list[Rows],
               radius: float, nu: float, layout: MasterLayout, regret_shift: float = 0.0):
    """The QP in dz (with, for ``worst``, the epigraph t; and the elastic rows' violations)
    within the box |dz| <= radius: a dict of the step ``dz``, the epigraph rows' multipliers
    and the regret row's, and the merit's fall it predicts; None if the QP fails.

    Its layout (``MasterLayout``): the variables dz, t, then the elastic variables' places;
    the rows: the epigraph's (one a case), then the bounds rows' places (a hard row lo <= D dz
    <= hi; an elastic one D dz - e <= hi), then one row an elastic place (D dz + e >= lo)."""
    nz, nc = len(z), len(lins)
    worst = comb.combine == "worst"
    H, g0 = _objective_model(comb, lins, z, lam)
    D = np.vstack([r.D for r in rows])
    lo, hi = np.concatenate([r.lo for r in rows]), np.concatenate([r.hi for r in rows])
    price = np.concatenate([r.price for r in rows])
    ids = [(c, int(i)) for c, r in enumerate(rows) for i in r.ids]
    regret = comb.regret_bound is not None
    if regret:   # the last row: J_nominal + rate, linearised, <= bound
        L = lins[comb.nominal]
        D = np.vstack([D, L.gradient + comb.rate_hessian @ z])
        lo, price = np.append(lo, -np.inf), np.append(price, 0.0)
        hi = np.append(hi, comb.regret_bound - L.value - comb.rate(z) - regret_shift)
        ids.append(("regret",))
    violated = (lo > 0) | (hi < 0)   # at dz = 0: elastic, priced at nu
    el = (price > 0) | violated
    cost = np.where(price > 0, price, nu)[el]
    place = layout.rows.of(ids)
    eplace = layout.elastic.of([i for i, e in zip(ids, el) if e])
    nt, ne, nr = (1 if worst else 0), layout.elastic.size, layout.rows.size
    ne0, nr0 = nz + nt, nc if worst else 0   # the first elastic variable's column, bound row
    nv = ne0 + ne
    Hq = np.zeros((nv, nv))
    Hq[:nz, :nz] = H + REGULARISATION * (1.0 + np.abs(np.diag(H)).max()) * np.eye(nz)
    Hq[nz:ne0, nz:ne0] = REGULARISATION
    Hq[ne0:, ne0:] = ELASTIC_CURVATURE * np.eye(ne)
    ecol, rk = ne0 + eplace, nr0 + place
    erow = nr0 + nr + eplace
    gq = np.zeros(nv)
    gq[:nz], gq[nz:ne0], gq[ecol] = g0, 1.0, cost
    A = np.zeros((nr0 + nr + ne, nv))
    lba, uba = np.full(len(A), -np.inf), np.full(len(A), np.inf)
    if worst:   # J_c + g_c dz - t <= 0
        A[:nc, :nz], A[:nc, nz] = np.array([L.gradient for L in lins]), -1.0
        uba[:nc] = -np.array([L.value for L in lins])
    A[rk, :nz] = D
    lba[rk[~el]], uba[rk] = lo[~el], hi
    A[rk[el], ecol], A[erow, :nz], A[erow, ecol] = -1.0, D[el], 1.0
    lba[erow] = lo[el]
    box = np.full(nz, radius)
    lbx = np.concatenate([np.maximum(lins[0].z_lo, -box), [-np.inf] * nt, np.zeros(ne)])
    ubx = np.concatenate([np.minimum(lins[0].z_hi, box), [np.inf] * nt, np.zeros(ne)])
    ubx[ecol] = np.inf
    sol = _dense_qp(layout.solvers, {"h": Hq, "g": gq, "a": A, "lba": lba, "uba": uba,
                                     "lbx": lbx, "ubx": ubx})
    if sol is None:
        return None
    x, la = sol["x"], np.abs(sol["lam_a"])
    dz, e = x[:nz], x[ecol]
    # each row's multiplier: a hard row's own, an elastic row's the sum of its two sides'
    row_lam = la[rk]
    row_lam[el] += la[erow]
    out = {"dz": dz, "epi": la[:nc] if worst else None,
           "regret": float(row_lam[-1]) if regret else 0.0,
           "hard_multiplier": float(row_lam[~el].max()) if (~el).any() else 0.0}
    model = g0 @ dz + 0.5 * dz @ H @ dz + cost @ e
    out["left"] = float(e[price[el] == 0].sum())   # the hard rows' violation after the step
    if worst:
        model += x[nz] - max(L.value for L in lins)
    # the merit at dz = 0 prices the elastic rows' violations: lo > 0 or hi < 0 there
    now = cost @ np.maximum(np.maximum(lo[el], -hi[el]), 0.0)
    out["predicted"] = float(now - model)
    return out


def _step(cases, comb, lins, point: Point, lam, radius, nu, cache):
    """The QP's step on the working rows, the rows the step breaks added until it breaks
    none: (the QP's answer or None, the rows per case)."""
    rows = [Rows(L.D, L.lo, L.hi, L.price, L.rows) for L in lins]
    for _ in range(MAX_ROUNDS):
        sol = _master_qp(comb, lins, point.z, lam, rows, radius, nu, cache)
        if sol is None:
            return None, rows
        more = False
        for c, (r, *parts) in enumerate(cases.broken(point.ys, sol["dz"],
                                                     [rc.ids for rc in rows])):
            if len(r):
                more = True
                rows[c].add(r, *parts)
        if not more:
            return sol, rows
    return None, rows


def _corrected(comb, lins, point: Point, lam, radius, nu, cache, rows, trials, dz):
    """The second-order correction of a refused step dz (Nocedal & Wright 2006, sec. 18.5;
    against the Maratos effect of the merit's kinks): the same QP with every row moved by
    what its value at the trial passed its linearised prediction, and each case's objective by
    its own; the new step's QP answer, or None."""
    if any(t is None or t.shift is None for t in trials):
        return None
    moved = [Rows(r.D, r.lo - t.shift[r.ids], r.hi - t.shift[r.ids], r.price, r.ids)
             for r, t in zip(rows, trials)]
    shifted = [dataclasses.replace(L, value=t.value - L.gradient @ dz)
               for L, t in zip(lins, trials)]
    rate = 0.5 * dz @ comb.rate_hessian @ dz
    return _master_qp(comb, shifted, point.z, lam, moved, radius, nu, cache, rate)


def _point(trials: list, z: np.ndarray, comb: Combination) -> Point | None:
    if any(t is None for t in trials):
        return None
    values = [t.value for t in trials]
    return Point([t.y for t in trials], z, values, sum(t.soft for t in trials),
                 sum(t.violation for t in trials) + comb.regret_violation(values, z))


def sqp(cases, comb: Combination, ys: list, z: np.ndarray, *, tol: float,
        max_iter: int, report: Reporter = QUIET) -> SqpAnswer:
    """The robust NLP's KKT point by a trust-region SQP on the shared controls (the
    module's docstring), from every case's iterate ``ys`` on the controls z (scaled)."""
    lam = {"epi": np.full(len(ys), 1.0 / len(ys)), "regret": 0.0}
    nu, radius, cache, history = NU[0], RADIUS[0], MasterLayout(), []
    point = None
    status, message = "limit", f"{max_iter} outer iterations"
    report.start(f"robust plan of {len(ys)} cases, decomposed by case")
    for it in range(max_iter):
        if interrupt.requested():
            status, message = "interrupted", f"{interrupt.requested()} after {it} iterations"
            break
        t0 = time.perf_counter()
        lins = cases.linearise(ys if point is None else point.ys)
        values = [L.value for L in lins]
        point = Point(ys if point is None else point.ys, z, values, sum(L.soft for L in lins),
                      sum(L.violation for L in lins) + comb.regret_violation(values, z))
        step = _trust_region_step(cases, comb, lins, point, lam, radius, nu, cache, tol)
        if step is None:
            status, message = "error", "the QP on the shared controls failed"
            break
        sol, new, radius, nu, n_rows = step
        F = point.objective(comb)
        dual = max(sol["predicted"], 0.0) / (1.0 + abs(F))
        if dual < tol and point.violation < PRIMAL_TOL:
            status, message = "converged", f"converged after {it} outer iterations"
        elif new is None and point.violation >= PRIMAL_TOL:
            status, message = "infeasible", (f"no step lowers the hard rows' violation "
                                             f"({point.violation:.3g}, scaled)")
        elif new is None:
            status, message = "error", ("the trust region shrank to nothing: no step lowers "
                                        "the merit")
        history.append(Outer(it, F, point.violation, dual, radius, n_rows,
                             time.perf_counter() - t0))
        report.step(history[-1].line())
        report.update(history[-1].progress(), force=True)
        if status != "limit":
            break
        point, z = new, new.z
        if sol["epi"] is not None:
            lam["epi"] = sol["epi"]
        lam["regret"] = sol["regret"]
    shown = f", objective {history[-1].objective:.6g}" if history else ""
    report.end(f"{status} after {len(history)} outer iterations{shown}")
    if point is None:
        return SqpAnswer(status, message, z, ys, history)
    return SqpAnswer(status, message, z, point.ys, history, point.objective(comb))


def _trust_region_step(cases, comb, lins, point: Point, lam, radius, nu, cache, tol):
    """A step the merit accepts from ``point``: (the QP's answer, the new point or None if
    the step is below tolerance or none is accepted, the next radius, the penalty nu, the
    QP's rows); None if a QP fails."""
    while True:
        sol, rows = _step(cases, comb, lins, point, lam, radius, nu, cache)
        n_rows = int(sum(len(r.ids) for r in rows))
        if sol is None:
            return None
        dz = sol["dz"]
        size = float(np.abs(dz).max())
        if sol["left"] > PRIMAL_TOL and size < 0.99 * radius and nu < NU[1]:
            nu *= 10.0   # the step could have restored more: the violation dearer
            continue
        if sol["hard_multiplier"] >= nu and nu < NU[1]:
            # a hard row worth more than its violation's price: the merit is not exact, and
            # the next steps would buy the objective with that row's violation
            nu = min(NU[1], nu * 10.0 ** np.ceil(np.log10(sol["hard_multiplier"] / nu) + 1e-12))
            continue
        pred = sol["predicted"]
        F = point.objective(comb)
        if pred <= tol * (1.0 + abs(F)) or radius < RADIUS_MIN:
            if point.violation >= PRIMAL_TOL and nu < NU[1]:
                nu *= 10.0   # stationary for the merit, not feasible: the violation dearer
                continue
            return sol, None, radius, nu, n_rows
        trials = cases.trial(point.ys, dz)
        new = _point(trials, point.z + dz, comb)
        merit = point.merit(comb, nu)
        ratio = -np.inf if new is None else (merit - new.merit(comb, nu)) / pred
        if ratio <= ACCEPT and new is not None:   # refused: corrected for the rows' curvature
            soc = _corrected(comb, lins, point, lam, radius, nu, cache, rows, trials, dz)
            if soc is not None:
                better = _point(cases.trial(point.ys, soc["dz"]), point.z + soc["dz"], comb)
                if better is not None and (merit - better.merit(comb, nu)) / pred > ACCEPT:
                    # taken, but the model failed at the step's length: the radius is cut
                    # as for a refused step, or the next step lands on it to fail again
                    return soc, better, CUT * size, nu, n_rows
        if ratio < SHRINK:
            radius = CUT * size
        elif ratio > EXPAND and size >= 0.99 * radius:
            radius = min(2.0 * radius, RADIUS[1])
        if ratio > ACCEPT:
            return sol, new, radius, nu, n_rows


# -- the solve ----------------------------------------------------------------------------
#: The outer iterations' limit and the dual residual of a converged answer.
MAX_OUTER = 100
DUAL_TOL = 1e-8


def decomposes(opt: Optimisation) -> bool:
    """Whether the robust plan of ``opt`` is solved case by case (``robust.method``)."""
    return opt.robust is not None and opt.robust.decomposed


def solve_decomposed(scenario: Scenario, opt: Optimisation, nominal: OptimalResult,
                     report: Reporter, engine=None) -> OptimalResult:
    """The robust plan of ``opt.robust`` by SQP on the shared controls, each case on its own
    (on ``engine``'s workers; by default in this process), from the nominal optimum; every
    case re-simulated under it, the nominal optimum beside it."""
    engine = engine or LocalEngine()
    rb = opt.robust
    shared = Shared(scenario, opt, nominal.nlp.prob, nominal.standard)
    boats = [c.boat for c in rb.cases]
    specs = [CaseSpec(scenario, opt, i, nominal.t_grid, nominal.Z) for i in range(len(boats))]
    runs = [nominal.resim if b == Plant() else None for b in boats]
    t0 = time.perf_counter()
    report.step(f"== robust plan: {len(boats)} cases, combined by their {rb.combine}, "
                f"decomposed by case on {engine.workers} worker(s)")
    cases = engine.cases(specs, shared, runs, report)
    try:
        ans, comb = _run(cases, shared, opt, nominal, report)
        nlp0 = cases.nlp0
        it0 = PointIterate(nlp0.core, ans.ys[0], ans.status, len(ans.history),
                           time.perf_counter() - t0, ans.message)
        it0.stats["iterations"] = {"obj": [o.objective for o in ans.history],
                                   "inf_pr": [o.primal for o in ans.history],
                                   "inf_du": [o.dual for o in ans.history]}
        Z = nlp0.controls(it0)
        report.step(f"== the robust plan on each of {len(boats)} cases")
        if ans.status == "interrupted":
            interrupt.reset()   # the re-simulations of what there is run
        finished = cases.finish(ans.ys, nominal.t_grid, Z, scenario, boats)
        if ans.status == "interrupted":
            interrupt.reset()
    finally:
        cases.close()
    solve_s = time.perf_counter() - t0
    res = answer_of_robust(scenario, opt, nlp0, it0, [it0.record("robust, decomposed")],
                           solve_s, nominal)
    res.objective = ans.objective
    broken = [f"{c.name}: {', '.join(f.broken)}" for c, f in zip(shared.cases, finished)
              if f.broken]
    if broken and ans.status != "converged":
        res.solver_status = f"{ans.message}; hard bounds still broken: {'; '.join(broken)}"
    res = case_outcomes(res, shared.cases, finished, nominal)
    res.robust.decomposition = {
        "method": "decomposed", "workers": engine.workers, "outer_iterations": len(ans.history),
        "status": ans.status, "message": ans.message,
        "history": [dataclasses.asdict(o) for o in ans.history]}
    return res


def _run(cases, shared: Shared, opt: Optimisation, nominal: OptimalResult, report: Reporter):
    """The SQP from every case's start: (its answer, the combination)."""
    rb = opt.robust
    ys = cases.start()
    z_pos, sx = cases.controls_at
    nominal_i = next((i for i, c in enumerate(shared.cases) if c.nominal), None)
    bound = None
    if rb.regret_max is not None and nominal.objective is not None:
        bound = (1.0 + rb.regret_max) * nominal.objective
        report.step(f"-- the nominal case's objective at most {bound:.6g} "
                    f"({rb.regret_max:.0%} above the nominal optimum's)")
    comb = Combination(rb.combine, np.array([c.weight for c in shared.cases]), rb.tie_break,
                       cases.rate_hessian(), bound, nominal_i if bound is not None else None)
    z = ys[0][0][z_pos] / sx[z_pos]
    bad = [shared.cases[i].name for i, (_, ok) in enumerate(ys) if not ok]
    ys = [y for y, _ in ys]
    if bad:
        return SqpAnswer("error", f"the nominal plan is not a trajectory of {', '.join(bad)} "
                         "(Newton's method on its equations failed)", z, ys), comb
    return sqp(cases, comb, ys, z, tol=DUAL_TOL, max_iter=MAX_OUTER, report=report), comb
