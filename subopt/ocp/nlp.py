"""The NLP of one scenario, assembled once and solvable many times.

``Nlp`` turns a ``Problem`` and a transcription into an Opti problem: variables stage by stage,
the physical state bounds, the path constraints, the objective (eq. 15 with the weights of
``ObjectiveWeights``), the scaling and the initial guess. The initial state and the control
bounds are parameters, so a re-plan from a new state (``Nlp.resolve``) or the feasibility pass
(the controls frozen at their schedule) re-uses the built solver. ``solve.py`` drives it.
"""
from __future__ import annotations

import os
import sys
import time
from contextlib import contextmanager
import casadi as ca
import numpy as np

from .. import interrupt
from ..progress import QUIET, Reporter
from .threads import set_solver_threads
from ..scenario.settings import Optimisation, Scenario
from ..simulate import SimulationResult, Trajectory
from .problem import DEPTH, INTEGRAL_TERMS, problem_for
from .status import USABLE, map_status
from .transcription import Phase, make_transcription


@contextmanager
def silenced_stdout():
    """The process's standard output (file descriptor 1, where IPOPT writes) sent to
    /dev/null for the block."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


class Iterate:
    """The solver's answer, converged or not: values of the last iterate, the stats and the
    wall time of the call."""

    def __init__(self, opti: ca.Opti, max_iterations: int | None = None):
        self.error = ""
        self.retried = None   # a re-plan run again cold: the warm attempt's status
        t = time.perf_counter()
        try:
            with interrupt.handle_signals(raising=True):   # how IPOPT hears of a Ctrl-C
                sol = opti.solve_limited()
            self.value = sol.value
        except (RuntimeError, interrupt.Interrupted) as exc:   # the last iterate is still there
            self.value = _last_iterate(opti)
            self.error = (str(exc).strip().splitlines() or [type(exc).__name__])[-1][:300]
        self.wall_s = time.perf_counter() - t
        try:
            self.stats = dict(opti.stats())
        except RuntimeError:
            self.stats = {}
        if not self.stats.get("return_status"):
            self.stats.setdefault("return_status", self.error or "unknown")
        n = int(self.stats.get("iter_count", 0) or 0)
        # a solver that never started (IPOPT's Invalid_Option) leaves iter_count unset
        self.iterations = n if 0 <= n <= (max_iterations or n) + 1 else 0
        self.stats["iter_count"] = self.iterations
        self.status = "interrupted" if interrupt.requested() else map_status(self.stats, max_iterations)

    @property
    def derivative_s(self) -> float:
        """Wall time spent evaluating the NLP's functions and derivatives [s]."""
        return float(sum(v for k, v in self.stats.items() if k.startswith("t_wall_nlp_")))

    def record(self, name: str) -> dict:
        return {"pass": name, "status": self.status,
                "solver_status": str(self.stats.get("return_status")),
                "iterations": self.iterations, "wall_s": self.wall_s,
                "derivative_s": self.derivative_s}


def _last_iterate(opti: ca.Opti):
    """opti.debug.value, or the initial guess when the solver never started (an interruption
    while it was being built, a function that failed at the first point); NaN where the
    expression cannot be evaluated there either (multiple shooting: the integrator's Newton
    solve failed), so that the failure is reported, not raised."""
    def value(expr):
        try:
            return opti.debug.value(expr)
        except RuntimeError:
            pass
        try:
            return opti.debug.value(expr, opti.initial())
        except RuntimeError:
            return ca.DM.nan(*expr.shape)
    return value


def _node_times(p: Phase) -> np.ndarray:
    h = [float(x) if not isinstance(x, ca.MX) else None for x in p.durations]
    if any(v is None for v in h):
        # free duration: the nominal step is the guess
        n = len(h)
        return np.array([p.t0 + k * (p.path_points[-1][0] - p.t0) / n for k in range(n + 1)])
    return p.t0 + np.concatenate([[0.0], np.cumsum(h)])


class Nlp:
    """The transcribed problem, with the handles the solver layer needs."""

    def __init__(self, scenario: Scenario, opt: Optimisation, standard: SimulationResult, *,
                 report: Reporter = QUIET, warm: bool = False, near: bool = False,
                 moving: bool = False, near_options: dict | None = None,
                 far_options: dict | None = None, cases: list | None = None,
                 path_limits: bool = False):
        """``warm``: with the warm-start options from the start (``warm_solver``): for a start
        from the same problem's answer on a coarser grid if ``near`` (``IPOPT_NEAR``), from
        another problem's answer otherwise (``IPOPT_WARM``). ``moving``: a closed loop's NLP,
        whose stages are parameters (``set_stages``): each interval's duration, fixed valves,
        actuators and tracking flag, and whether each path point is constrained; at their
        defaults it is the same problem. ``near_options``: IPOPT's options for a start near
        the answer, in place of ``IPOPT_NEAR`` (a closed loop's re-plans); ``far_options``: for
        a start from another problem's answer, in place of ``IPOPT_WARM`` (a robust plan's,
        ``IPOPT_ROBUST``). ``cases``: a robust plan's boats (``cases.Case``): each its own
        states, path constraints and objective, the controls shared; the first is the one
        ``phase``, ``states`` and ``set_initial_state`` speak of. ``path_limits``: the path
        constraints' limits are parameters too (``set_path_limits``; a sweep's cases differ in
        them)."""
        t0 = time.perf_counter()
        self.scenario, self.opt, self.standard = scenario, opt, standard
        self.report = report
        prob = self.prob = cases[0].prob if cases else problem_for(scenario, opt)
        if cases and (moving or opt.after_horizon == "constrain" or opt.solver == "fatrop"):
            raise ValueError("a robust plan is one phase, solved by IPOPT, not re-planned")
        if prob.actuators and (moving or cases):
            raise ValueError("free actuators are planned in one solve, not re-planned or robust")
        N, T = opt.intervals, opt.horizon
        h = T / N
        self.t_grid = np.linspace(0.0, T, N + 1)
        tr = self.transcription = make_transcription(opt, report)
        # FATROP needs every objective term to couple one stage: carry z_k-1 for the rate term
        carry = opt.solver == "fatrop" and opt.weights.rate > 0

        opti = self.opti = ca.Opti()
        self.p_x0 = opti.parameter(prob.nx)
        x0 = opti.variable(prob.nx)
        opti.subject_to(x0 == self.p_x0, ca.DM(prob.x_scale))
        self.near_options = near_options or IPOPT_NEAR
        self.far_options = far_options or IPOPT_WARM
        durations = [h] * N
        stages = None   # k -> stage k's parameters (u_fixed, w, tracking on), when moving
        if moving:
            if opt.after_horizon == "constrain":
                raise ValueError("a moving window has no after-horizon phase")
            nu, nw = prob.model.u.numel(), prob.model.w.numel()
            self.p_h, self.p_on = opti.parameter(N), opti.parameter(N)
            self.p_uf, self.p_w = opti.parameter(nu, N), opti.parameter(nw, N)
            durations = [self.p_h[k] for k in range(N)]

            stages = lambda k: (self.p_uf[:, k], self.p_w[:, k], self.p_on[k])  # noqa: E731
        shared = "free"
        if cases:   # the controls first, then each case's phase on them
            shared = [opti.variable(prob.nz) for _ in range(N)]
            stages = cases[0].fixed_inputs(self.t_grid, opt.pitch_tracking_from)
        ph = self.phase = tr.transcribe(
            opti, prob, x0, 0.0, durations, [h] * N, shared, opt.pitch_tracking_from,
            carry_controls=carry, stage_inputs=stages,
            control_map=cases[0].control_map(self.t_grid, shared) if cases else None)
        phases = self.phases = [ph]
        self.case_phases = [ph]
        """Each case's phase (one: the scenario's own boat)."""
        self.p_x0_cases = [self.p_x0]
        for c in (cases or [])[1:]:
            p_x0 = opti.parameter(c.prob.nx)
            x0c = opti.variable(c.prob.nx)
            opti.subject_to(x0c == p_x0, ca.DM(c.prob.x_scale))
            self.case_phases.append(tr.transcribe(
                opti, c.prob, x0c, 0.0, durations, [h] * N, shared, opt.pitch_tracking_from,
                stage_inputs=c.fixed_inputs(self.t_grid, opt.pitch_tracking_from),
                control_map=c.control_map(self.t_grid, shared)))
            self.p_x0_cases.append(p_x0)
        self.cases = cases or []
        case_probs = [c.prob for c in cases] if cases else [prob]
        # every phase with its problem and whether its first node is another phase's last
        every = [(p_, pr, False) for p_, pr in zip(self.case_phases, case_probs)]
        self.T2 = None
        if opt.after_horizon == "constrain":
            if scenario.stop.depth is None:
                raise ValueError("after_horizon: constrain needs a stop depth")
            N2 = opt.after_intervals
            self.T2 = opti.variable()
            h2n = max(standard.t[-1] - T, 1.0) / N2
            # the valves follow their schedules (the paper's rule); free actuators stay free
            after = "fixed"
            if prob.actuators:
                na = len(prob.actuators)
                lo_r, hi_r = (ca.DM(b[prob.nv:]) for b in prob.control_bounds())
                after = []
                for k in range(N2):
                    r = opti.variable(na)
                    opti.subject_to(opti.bounded(lo_r, r, hi_r))
                    after.append(ca.vertcat(ca.DM(prob.scheduled_z(T + k * h2n)[:prob.nv]), r))
            ph2 = tr.transcribe(opti, prob, ph.X[-1], T, [self.T2 / N2] * N2, [h2n] * N2,
                                after, 0.0)
            opti.subject_to(opti.bounded(1.0, self.T2, 600.0))
            opti.subject_to(ph2.X[-1][prob.index(DEPTH)] == scenario.stop.depth)
            phases.append(ph2)
            every.append((ph2, prob, True))
        self._every = every

        # physical state bounds (simple bounds: the solver keeps its iterates inside them)
        for p_, pr, _ in every:
            lo_x, hi_x = ca.DM(pr.x_lower), ca.DM(pr.x_upper)
            for xk in p_.X[1:]:
                opti.subject_to(opti.bounded(lo_x, xk, hi_x))
            for xc in p_.XC:
                for j in range(xc.shape[1]):
                    opti.subject_to(opti.bounded(lo_x, xc[:, j], hi_x))

        # path constraints at every node and collocation point of every phase
        self.path_rows = []   # (name, nominal time, MX value, lower, upper, display factor)
        n_points = sum(len(p_.path_points) for p_, _, _ in every)
        self.p_relax = opti.parameter(n_points) if moving else None
        # a path constraint's limits: numbers, or parameters (lower, upper) per constraint
        limits = [(pc.lower, pc.upper) for pc in prob.path]
        self.p_limits = None
        if path_limits and not cases:
            self.p_limits = opti.parameter(len(prob.path), 2)
            limits = [(self.p_limits[i, 0], self.p_limits[i, 1]) for i in range(len(prob.path))]
            self.set_path_limits([(pc.lower, pc.upper) for pc in prob.path])
        j = 0
        named = {id(p_): f" ({c.name})" for p_, c in zip(self.case_phases, self.cases)}
        for p_, pr, _ in every:
            for tp, xk in p_.path_points:
                vals = pr.path_fn(xk)
                relax = self.p_relax[j] if moving else None
                j += 1
                for i, pc in enumerate(pr.path):
                    self.path_rows.append((pc.name + named.get(id(p_), ""), tp, vals[i],
                                           pc.lower, pc.upper, pc.scale))
                    lower, upper = limits[i] if pr is prob else (pc.lower, pc.upper)
                    if np.isfinite(pc.upper):
                        up = vals[i] if relax is None else vals[i] - relax
                        opti.subject_to(up <= upper, pc.scale)
                    if np.isfinite(pc.lower):
                        down = vals[i] if relax is None else vals[i] + relax
                        opti.subject_to(down >= lower, pc.scale)
        if opt.final_depth_max is not None:
            for p_, pr in zip(self.case_phases, case_probs):
                opti.subject_to(p_.X[-1][pr.index(DEPTH)] <= opt.final_depth_max)

        # control bounds as parameters: the feasibility pass freezes them at the schedule
        self.lo, self.hi = opti.parameter(prob.nz, N), opti.parameter(prob.nz, N)
        opti.subject_to(opti.bounded(self.lo, ca.horzcat(*ph.Z), self.hi))
        rate, nv = 0, prob.nv   # of the valves (an actuator's rate is its own term)
        for k in range(1, N):
            prev = ph.ZP[k - 1] if carry else ph.Z[k - 1]
            rate += ca.sumsqr((ph.Z[k][:nv] - prev[:nv]) / h) * h
        self.rate = rate / max(nv, 1) / T
        Wv = ca.DM([getattr(opt.weights, n) for n in INTEGRAL_TERMS])
        # the phase after the horizon adds its integral terms and the time to the stop depth
        after_J = 0 if self.T2 is None else (ca.dot(Wv, phases[1].integral)
                                             + opt.weights.time * (T + self.T2))
        self.case_J = [ca.dot(Wv, p_.integral) + pr.terminal_cost(p_.X[-1])
                       + opt.weights.rate * self.rate + after_J
                       for p_, pr in zip(self.case_phases, case_probs)]
        """Each case's objective (eq. 15 on its boat)."""
        self.J, self.epigraph, self._lifted = self.case_J[0], None, []
        if cases and opt.robust.combine == "worst":
            self.epigraph = opti.variable()   # the largest case objective but the shared rate
            tie = 0
            for p_, pr in zip(self.case_phases, case_probs):
                # each interval's cost a variable: the epigraph rows then hold N + nx entries,
                # not every state of the case (which made their Jacobian 9x dearer)
                case_cost = pr.terminal_cost(p_.X[-1])
                for q in p_.stage_costs:
                    v, cost = opti.variable(), ca.dot(Wv, q)
                    opti.subject_to(v == cost)
                    self._lifted.append((v, cost))
                    case_cost += v
                opti.subject_to(case_cost <= self.epigraph)
                tie += case_cost
            self.J = (self.epigraph + opt.robust.tie_break * tie / len(cases)
                      + opt.weights.rate * self.rate)
        elif cases:
            self.J = sum(c.weight * Jc for c, Jc in zip(cases, self.case_J))
        self.p_regret = None
        if cases and opt.robust.regret_max is not None:   # J_nominal <= (1 + r) J*_nominal
            self.p_regret = opti.parameter()
            i = next(i for i, c in enumerate(cases) if c.nominal)
            opti.subject_to(self.case_J[i] <= self.p_regret)
            opti.set_value(self.p_regret, 1e20)   # unbounded until the nominal optimum is known
        opti.minimize(self.J)

        if opt.scaling:
            for p_, pr, continued in every:
                sx = ca.DM(pr.x_scale)
                for xk in p_.X[1:] if continued else p_.X:
                    opti.set_linear_scale(xk, sx)
                for xc in p_.XC:
                    opti.set_linear_scale(xc, ca.repmat(sx, 1, xc.shape[1]))
            if self.T2 is not None:
                opti.set_linear_scale(self.T2, 10.0)

        lo_z, hi_z = prob.control_bounds()
        self.lo_free = np.repeat(lo_z[:, None], N, axis=1)
        self.hi_free = np.repeat(hi_z[:, None], N, axis=1)
        self.z_sched = np.array([prob.scheduled_z(t) for t in self.t_grid[:-1]]).T.reshape(prob.nz, N)
        opti.set_value(self.p_x0, prob.x0)
        self.set_case_initial_states()
        if moving:
            self.path_times = np.array([float(tp) for p_ in phases for tp, _ in p_.path_points])
            self.set_stages(np.full(N, h), *self.scheduled_stages(self.t_grid[:-1]),
                            np.zeros(n_points))
        self.free_controls(True)
        self.compile_info = dict(tr.compile_info)
        self.expand = (opt.derivatives == "sx"
                       or self.compile_info.get("fallback", "").startswith("sx"))
        self._callback = _IterationCallback(opti) if opt.solver == "ipopt" else None
        self.set_guess(standard, self.scheduled_guess())   # the cold start; a warm one replaces it
        self.warm_solver(warm, near=near)
        self.build_s = time.perf_counter() - t0

    # -- inputs --------------------------------------------------------------------------
    def free_controls(self, free: bool) -> None:
        """Free the controls within their bounds, or freeze the valves at their schedule (the
        feasibility pass). Free actuators stay free: with the valves frozen they are what can
        hold the path constraints after the horizon, where the valves alone cannot (the
        optimisation would start from an infeasible point)."""
        nv = self.prob.nv
        lo, hi = self.lo_free.copy(), self.hi_free.copy()
        if not free:
            lo[:nv], hi[:nv] = self.z_sched[:nv], self.z_sched[:nv]
        self.opti.set_value(self.lo, lo)
        self.opti.set_value(self.hi, hi)

    def scheduled_stages(self, times: np.ndarray) -> tuple:
        """(u_fixed, w, tracking on) of stages starting at ``times``, from the scenario's
        schedules: the moving window's stage parameters (``set_stages``)."""
        prob = self.prob
        uf = np.array([prob.fixed_controls(t) for t in times]).T
        w = np.array([prob.inputs(t) for t in times]).T
        on = np.array([1.0 if t >= self.opt.pitch_tracking_from else 0.0 for t in times])
        return uf, w, on

    def set_stages(self, h, uf, w, on, relax) -> None:
        """A moving NLP's stage parameters: each interval's duration [s] (0: an interval of
        the past, which carries its start state unchanged and adds nothing to the objective),
        fixed valves (columns), actuators (columns) and tracking flag, and each path point's
        relaxation (0: constrained; large: not, the measured start and the past)."""
        opti = self.opti
        opti.set_value(self.p_h, h)
        opti.set_value(self.p_uf, uf)
        opti.set_value(self.p_w, w)
        opti.set_value(self.p_on, on)
        opti.set_value(self.p_relax, relax)

    def set_path_limits(self, limits: list[tuple[float, float]]) -> None:
        """The path constraints' (lower, upper) limits (``path_limits``), in the order of the
        problem's ``path`` (an infinite side is not a constraint: its parameter is unused)."""
        vals = np.array(limits, dtype=float).reshape(-1, 2)
        self.opti.set_value(self.p_limits, np.where(np.isfinite(vals), vals, 0.0))

    def set_bounds(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """The free controls' bounds per interval (rows: controls, columns: intervals)."""
        self.opti.set_value(self.lo, lo)
        self.opti.set_value(self.hi, hi)

    def set_initial_state(self, x0: np.ndarray) -> None:
        """The NLP's initial state (dynamic states of the NLP, SI units)."""
        self.opti.set_value(self.p_x0, x0)

    def set_case_initial_states(self) -> None:
        """Each case's initial state, its own boat's."""
        for p_x0, c in zip(self.p_x0_cases, self.cases):
            self.opti.set_value(p_x0, c.prob.x0)

    def set_guess(self, src: SimulationResult | Trajectory, z_guess: np.ndarray,
                  case_sources: list | None = None) -> None:
        """States from a simulation or a trajectory, by name, interpolated onto every node and
        collocation point; controls per interval (rows). ``case_sources``: each case's own
        (a robust plan's; by default ``src`` for every case)."""
        opti, ph = self.opti, self.phase
        sources = case_sources or [src] * len(self.case_phases)
        by_phase = {id(p_): s_ for p_, s_ in zip(self.case_phases, sources)}
        for p_, pr, continued in self._every:
            source = by_phase.get(id(p_), src)
            tlist = _node_times(p_)
            xs = source.states_at(pr.state_names, tlist)
            for k, xk in enumerate(p_.X):
                if not (continued and k == 0):
                    opti.set_initial(xk, xs[k])
            for k, xc in enumerate(p_.XC):
                tc = tlist[k] + p_.tau * (tlist[k + 1] - tlist[k])
                opti.set_initial(xc, source.states_at(pr.state_names, tc).T)
        T2 = None
        if self.T2 is not None:
            T2 = max(float(src.t[-1]) - self.opt.horizon, 1.0)   # the guess's own rise
            opti.set_initial(self.T2, T2)
        z_guess = self._with_rates(src, z_guess, T2)
        for k, z in enumerate(ph.Z):
            opti.set_initial(z, z_guess[k])
        for k, zp in enumerate(ph.ZP):
            opti.set_initial(zp, z_guess[k])
        if self.epigraph is not None:   # at the guess's costs and largest case objective
            start = opti.initial()
            for v, expr in self._lifted:
                opti.set_initial(v, float(opti.debug.value(expr, start)))
            opti.set_initial(self.epigraph, max(float(opti.debug.value(Jc, start))
                                                for Jc in self.case_J)
                             - float(opti.debug.value(self.rate, start))
                             * self.opt.weights.rate)

    def _with_rates(self, src, z_guess: np.ndarray, T2: float | None) -> np.ndarray:
        """The valves' guess ``z_guess`` (one row per interval) with the free actuators'
        rates appended: the slopes of their guessed positions between the nodes, within
        their limits; on the phase after the horizon too (its own variables)."""
        prob = self.prob
        if not prob.actuators:
            return z_guess
        names = [a.name for a in prob.actuators]
        lo, hi = (b[prob.nv:] for b in prob.control_bounds())

        def slopes(t):
            d = src.states_at(names, t)
            return np.clip(np.diff(d, axis=0) / np.diff(t)[:, None], lo, hi)
        rates = slopes(self.t_grid)
        if T2 is not None:
            N2 = self.opt.after_intervals
            t2 = self.opt.horizon + np.linspace(0.0, T2, N2 + 1)
            for r_var, r in zip(self._after_rates(), slopes(t2)):
                self.opti.set_initial(r_var, r)
        return np.hstack([np.asarray(z_guess, dtype=float)[:, :prob.nv], rates])

    def _after_rates(self) -> list:
        """The free actuators' rate variables of the phase after the horizon."""
        if self.T2 is None or not self.prob.actuators:
            return []
        return [z[self.prob.nv:] for z in self.phases[1].Z]

    def scheduled_guess(self) -> np.ndarray:
        """The scheduled valve apertures, one row per interval (the cold start)."""
        return self.z_sched[:self.prob.nv].T.copy()

    # -- solving -------------------------------------------------------------------------
    def run(self, label: str = "solve") -> Iterate:
        """One solver call from the current start; ``label`` names the pass in the progress."""
        report, cb = self.report, self._callback
        report.start(f"N = {self.opt.intervals} {self.opt.controls}, {label}")
        if cb is not None:
            cb.begin(report, self.opti)
        try:
            it = Iterate(self.opti, WARM_MAX_ITER if self.warm else self.opt.max_iterations)
        finally:
            if cb is not None:
                cb.report = None
        shown = "" if cb is None else f", objective {cb.objective:.6g}"
        report.end(f"{it.status} after {it.iterations} iterations{shown}")
        return it

    def start_from(self, it: Iterate) -> None:
        """Primal start of the next run at the iterate's values."""
        self.opti.set_initial(self.opti.x, it.value(self.opti.x))

    def warm_solver(self, warm: bool = True, near: bool = True) -> float:
        """Switch to the warm-start options, or back to the usual ones, and build the solver
        for them (``build_solver``); returns the time that took [s]. The warm-start options
        start the barrier parameter near the answer's and, for IPOPT, the iterate barely
        inside its bounds: ``IPOPT_NEAR`` for a start from this problem's own answer (``near``:
        a re-plan, the next grid of the ladder), ``IPOPT_WARM`` for another problem's (blow+vent
        from blow-only, ``--warm-start``). docs/performance.md, *Warm starts*."""
        t0 = time.perf_counter()
        self.warm, self.near = warm, near
        self.use_solver_options(solver_options(self.opt, self.report.verbose, self.expand,
                                               warm=warm, ipopt_warm=self.ipopt_warm))
        return time.perf_counter() - t0

    @property
    def ipopt_warm(self) -> dict:
        """IPOPT's warm-start options in force (``warm_solver``)."""
        return self.near_options if self.near else self.far_options

    def use_solver_options(self, opts: tuple) -> None:
        """Set nlpsol options (``solver_options``' form) and build the solver for them."""
        set_solver_threads()
        if self._callback is not None:
            opts[1].update(self._callback.options)
        self.opti.solver(*opts)
        self.build_solver()

    def build_solver(self) -> None:
        """Build the solver now, not at the next run. Opti builds it lazily, at the first solve
        after a change of options (the NLP's derivative graphs: 0.45 s at N = 100), and has no
        call to build it alone; so IPOPT is started from the current guess and stopped at its
        first iterate by an iteration callback (``_IterationCallback``), its own output
        silenced: its 'stopping as requested' is not a failure. FATROP keeps the lazy build
        (it has no iteration callback)."""
        if self._callback is None:
            return
        self.report.step("-- building the solver: IPOPT starts and is stopped at its first point")
        self._callback.armed = True
        try:
            with silenced_stdout():
                self.opti.solve_limited()
        except RuntimeError:   # User_Requested_Stop, as meant (or a start it cannot evaluate)
            pass
        finally:
            self._callback.armed = False

    def resolve(self, x0: np.ndarray, previous: Iterate) -> Iterate:
        """Re-plan from a new initial state, starting from the previous answer, with the
        warm-start options for it (``IPOPT_NEAR``): what an on-board re-plan does. If the
        warm start fails, the re-plan runs again with the usual options from the same start;
        the answer counts the iterations and time of both (``retried`` names the first one's
        status)."""
        if not self.warm or not self.near:   # a start from its own answer
            self.warm_solver()
        first = self._resolve_from(x0, previous)
        if first.status in (*USABLE, "interrupted"):
            return first
        rebuild_s = self.warm_solver(False)
        it = self._resolve_from(x0, previous)
        it.wall_s += first.wall_s + rebuild_s
        it.iterations += first.iterations
        it.retried = first.status
        return it

    def _resolve_from(self, x0: np.ndarray, previous: Iterate) -> Iterate:
        self.set_initial_state(x0)
        self.opti.set_initial(self.opti.x, previous.value(self.opti.x))
        self.opti.set_initial(self.opti.lam_g, previous.value(self.opti.lam_g))
        return self.run()

    # -- reading the answer --------------------------------------------------------------
    def states(self, it: Iterate, case: int = 0) -> np.ndarray:
        """The states at the nodes (rows), of the first case or of case ``case``."""
        return np.array([np.array(it.value(xk)).ravel() for xk in self.case_phases[case].X])

    def trajectory(self, it: Iterate) -> Trajectory:
        """The iterate's states at every node and collocation point of every phase: the start
        of another NLP of the problem, on another grid or with another control set
        (``set_guess``)."""
        prob = self.prob
        pts = sorted(((float(tp), x) for p_ in self.phases for tp, x in p_.path_points),
                     key=lambda p: p[0])
        values = np.array(it.value(ca.horzcat(*[x for _, x in pts])), dtype=float).reshape(
            prob.nx, len(pts))
        t, first = np.unique([tp for tp, _ in pts], return_index=True)   # a node ends an interval
        return Trajectory(t=t, x=values[:, first].T, names=list(prob.state_names))

    def controls(self, it: Iterate) -> np.ndarray:
        """The free valves' apertures, one row per interval of the horizon."""
        N, nz = self.opt.intervals, self.prob.nz
        Z = np.array([np.array(it.value(z)).ravel() for z in self.phase.Z]).reshape(N, nz)
        return Z[:, :self.prob.nv]

    def actuator_plan(self, it: Iterate) -> tuple[np.ndarray, np.ndarray]:
        """The free actuators' planned positions at every node of every phase: (times [s],
        one row per node and one column per actuator), in the order of ``prob.actuators``."""
        prob = self.prob
        cols = [prob.index(a.name) for a in prob.actuators]
        t, D = [], []
        for i, p_ in enumerate(self.phases):
            h = [float(it.value(d)) if isinstance(d, ca.MX) else float(d) for d in p_.durations]
            times = p_.t0 + np.concatenate([[0.0], np.cumsum(h)])
            X = np.array([np.array(it.value(xk)).ravel() for xk in p_.X])
            keep = slice(1 if i else 0, None)   # a phase's first node is the last one's end
            t.extend(times[keep])
            D.extend(X[keep][:, cols])
        return np.array(t), np.array(D).reshape(len(t), len(cols))


class _IterationCallback(ca.Callback):
    """IPOPT's iteration callback, every iteration: while ``armed`` it stops the solver at its
    first iterate (how ``Nlp.build_solver`` makes Opti build the solver without solving);
    otherwise it counts the iterations and gives the live progress line its objective and
    constraint violation (``progress.Reporter``). Being called every iteration also makes
    CasADi keep the whole history in the solver's statistics (obj, inf_pr, inf_du, mu), which
    summary.json records; about 0.1 ms an iteration at N = 100."""

    def __init__(self, opti: ca.Opti):
        ca.Callback.__init__(self)
        self.armed = False
        self.report = None
        self.iterations, self.objective = 0, float("nan")
        self._bounds = None
        nx, ng, np_ = opti.nx, opti.ng, opti.np
        # the inputs are nlpsol's outputs: x, f, g, lam_x, lam_g, lam_p
        self._sizes = [(nx, 1), (1, 1), (ng, 1), (nx, 1), (ng, 1), (np_, 1)]
        self.construct("subopt_iteration_callback", {})
        self.options = {"iteration_callback": self, "iteration_callback_step": 1}

    def begin(self, report, opti: ca.Opti) -> None:
        """A run begins: report to ``report``, with the constraint bounds of its parameters."""
        self.report, self.iterations, self.objective = report, 0, float("nan")
        self._bounds = None
        if report is not None and not report.quiet:
            self._bounds = (np.array(opti.value(opti.lbg)).ravel(),
                            np.array(opti.value(opti.ubg)).ravel())

    def get_n_in(self):
        return 6

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(*self._sizes[i])

    def eval(self, arg):
        if self.armed:
            return [1.0]
        self.objective = float(arg[1])
        if self.report is not None and self._bounds is not None:
            g = np.array(arg[2]).ravel()
            lo, hi = self._bounds
            viol = float(np.max(np.maximum(lo - g, g - hi), initial=0.0))
            self.report.update(f"iteration {self.iterations}, objective {self.objective:.6g}, "
                               f"constraint violation {viol:.1e}")
        self.iterations += 1
        return [0.0]


WARM_MAX_ITER = 200
"""Iteration cap of a warm re-plan before it is run again cold (warm re-plans of the default
rise take 9-50 iterations at N = 30 and 100)."""

#: IPOPT's warm-start options for a start from another problem's answer (blow+vent from the
#: blow-only optimum, ``--warm-start``): a small barrier parameter, the start barely inside
#: its bounds, and the bound multipliers starting near their values at a small barrier
#: parameter (1e-3, not IPOPT's 1), so that the dual steps are not cut for many iterations.
#: Their measured effect: docs/performance.md, *Warm re-plans*.
IPOPT_WARM = {"mu_init": 1e-6, "bound_push": 1e-9, "bound_frac": 1e-9,
              "bound_mult_init_val": 1e-3}

#: ... and for a start from this problem's own answer (a re-plan, the next grid of the
#: ladder): the barrier parameter where a solve to the default tolerance ends, tol /
#: (barrier_tol_factor + 1) = 1e-6 / 11, so a start from the answer pays no last barrier stage.
IPOPT_NEAR = {**IPOPT_WARM, "mu_init": 1e-6 / 11}

#: ... and for a robust plan from the nominal optimum, whose neighbourhood the robust optimum
#: is not: a larger barrier parameter. Measured from the nominal optimum of the default rise
#: (docs/performance.md, *Robust plans*): robust_rise in 46 iterations against 160 that ended
#: infeasible and 63 more with the usual options; 4 cases by their mean 57 against 291.
IPOPT_ROBUST = {**IPOPT_WARM, "mu_init": 1e-4}


def solver_options(opt: Optimisation, verbose: bool, expand: bool, warm: bool = False,
                   ipopt_warm: dict = IPOPT_NEAR):
    """nlpsol options. ``verbose``: the solver prints its own log. ``warm``: for a start near
    the answer (a small barrier parameter; IPOPT: the options ``ipopt_warm``), with at most
    WARM_MAX_ITER iterations."""
    common = {"expand": expand, "print_time": False, "detect_simple_bounds": True}
    max_iter = min(opt.max_iterations, WARM_MAX_ITER) if warm else opt.max_iterations
    if opt.solver == "fatrop":
        # FATROP 1.1.8 has no warm_start_init_point: a warm start is a primal start with a
        # small barrier parameter
        fat = {"max_iter": max_iter, "tol": opt.tolerance,
               "mu_init": 1e-4 if warm else 0.1, "print_level": 5 if verbose else 0}
        return ("fatrop", {**common, "structure_detection": "auto", "debug": False,
                           "fatrop": fat})
    # MUMPS's ordering METIS (mumps_pivot_order 5): 15x faster than AMD on the feasibility
    # pass's square system (docs/performance.md, *MUMPS's ordering*)
    ipopt = {"max_iter": max_iter, "tol": opt.tolerance,
             "max_wall_time": opt.max_wall_time, "mu_strategy": "monotone",
             "print_level": 5 if verbose else 0, "sb": "yes", "linear_solver": "mumps",
             "mumps_pivot_order": 5,
             **(ipopt_warm if warm else {})}
    ipopt.update(opt.solver_options)
    return ("ipopt", common, ipopt)
