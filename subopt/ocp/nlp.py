"""The NLP of one scenario, composed once on the core and solvable many times.

``Nlp`` composes the problem's phases on a ``core.Core``: the initial state as a parameter, the
horizon (and, with ``after_horizon: constrain``, the phase after it, ``phases.after_horizon``),
the physical state bounds and the scaling of every phase (``phases``), the path constraints
of the constraint table (``scenario.limits``: hard, or soft by an exact L1 penalty), the
control bounds as parameters and the objective (eq. 15 with the weights of
``ObjectiveWeights``). Its constructor is that composition, step by step; each step is a
method that a composition overrides: the moving window of the closed loop and the sweeps
(``window.WindowNlp``: stages as parameters), the robust plan (``robust.RobustNlp``: every
case's phase on shared controls). A re-plan from a new state (``resolve``) or the feasibility
pass (the controls frozen at their schedule) sets numbers and re-uses the built solver.
``solve.py`` drives it.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..progress import QUIET, Reporter
from ..scenario.limits import PathLimit
from ..scenario.settings import Optimisation, Scenario
from ..simulate import SimulationResult, Trajectory
from .core import Core, Iterate
from .phases import Phase, after_horizon, bound_states, guess_states, scale_states
from .problem import DEPTH, INTEGRAL_TERMS, Problem, problem_for
from .status import USABLE
from .threads import set_solver_threads
from .transcription import make_transcription


@dataclass(frozen=True)
class PathRow:
    """One path constraint at one point, as the diagnosis reads it back."""

    name: str
    """``pitch``, or ``pitch (case)`` for a robust case's."""
    time_s: float
    value: ca.MX
    lower: float
    """Its limits as the NLP holds them [SI]."""
    upper: float
    limit: PathLimit
    """Its row of the constraint table."""

    @property
    def scale(self) -> float:
        return self.limit.scale


class Nlp:
    """The transcribed problem of one boat, with the handles the solver layer needs."""

    def __init__(self, scenario: Scenario, opt: Optimisation, standard: SimulationResult, *,
                 report: Reporter = QUIET, warm: bool = False, near: bool = False,
                 near_options: dict | None = None, far_options: dict | None = None,
                 inputs_as_parameters: bool = False, solver: bool = True):
        """``warm``: with the warm-start options from the start (``warm_solver``): for a start
        from the same problem's answer on a coarser grid if ``near`` (``IPOPT_NEAR``, or
        ``near_options``: a closed loop's re-plans), from another problem's answer otherwise
        (``IPOPT_WARM``, or ``far_options``: a robust plan's ``IPOPT_ROBUST``).
        ``inputs_as_parameters``: the model's inputs at each stage (a breach's area, the
        coefficients the model takes as inputs) are parameters (``set_inputs``), so that one
        built NLP serves every scenario that differs from this one only in them.
        ``solver``: False for a method that forms its own subproblems from ``symbols`` (a
        robust plan's cases, ``decomposed.py``): no solver is built."""
        t0 = time.perf_counter()
        self.inputs_as_parameters = inputs_as_parameters
        self.scenario, self.opt, self.standard, self.report = scenario, opt, standard, report
        self.near_options = near_options or IPOPT_NEAR
        self.far_options = far_options or IPOPT_WARM
        self.prob = self._problem()
        self._refuse()
        self.h = opt.horizon / opt.intervals
        self.t_grid = np.linspace(0.0, opt.horizon, opt.intervals + 1)
        self.transcription = make_transcription(opt, report)
        self.core = Core()
        self._declare_phases()
        bound_states(self.core, self.every_phase)
        self._path_constraints()
        self._terminal_constraints()
        self._control_bounds()
        self._objective()
        if opt.scaling:
            scale_states(self.core, self.every_phase)
        self._defaults()
        self.compile_info = dict(self.transcription.compile_info)
        self.expand = (opt.derivatives == "sx"
                       or self.compile_info.get("fallback", "").startswith("sx"))
        self.set_guess(standard, self.scheduled_guess())   # the cold start; a warm one replaces it
        self.warm, self.near = warm, near
        if solver:
            self.warm_solver(warm, near=near)
        self.build_s = time.perf_counter() - t0

    # -- the composition's steps (a composition overrides these) ---------------------------
    def _problem(self) -> Problem:
        return problem_for(self.scenario, self.opt)

    def _refuse(self) -> None:
        """What this NLP cannot pose, refused before anything is declared."""
        if self.opt.after_horizon == "constrain" and self.scenario.stop.depth is None:
            raise ValueError("after_horizon: constrain needs a stop depth")

    def _initial_state(self, name: str, prob: Problem):
        """The first node of a phase that starts from a given state: a variable equal to the
        parameter ``name``."""
        p = self.core.parameter(name, prob.nx)
        x0 = self.core.variable(prob.nx)
        self.core.constrain(x0 == p, ca.DM(prob.x_scale))
        return x0

    def _stages(self) -> tuple[list, object]:
        """The horizon's interval durations, and its stage inputs (None: the schedules at
        each stage's time; with ``inputs_as_parameters``, the model's inputs parameters)."""
        durations = [self.h] * self.opt.intervals
        if not self._takes_inputs():
            return durations, None
        return durations, self._input_stages("w_in", self.t_grid[:-1],
                                             self.opt.pitch_tracking_from)

    def _takes_inputs(self) -> bool:
        return self.inputs_as_parameters and self.prob.model.w.numel() > 0

    def _input_stages(self, name: str, times: np.ndarray, tracking_from: float):
        """k -> (u_fixed, w, tracking on) of stages starting at ``times``: the schedules, but
        the model's inputs the columns of a parameter ``name`` (``set_inputs``)."""
        prob = self.prob
        W = self.core.parameter(name, prob.model.w.numel(), len(times))
        self._input_times[name] = times
        return lambda k: (prob.fixed_controls(times[k]), W[:, k],
                          1.0 if times[k] >= tracking_from else 0.0)

    def set_inputs(self, model) -> None:
        """The model's inputs of another scenario with these equations (``model.renumbered``)
        at every stage (``inputs_as_parameters``)."""
        for name, times in self._input_times.items():
            self.core.parameters[name] = np.array([[s(t) for s in model.inputs]
                                                   for t in times]).T

    def _controls(self):
        """The horizon's controls: ``free`` (its own variables), or each stage's, declared."""
        return "free"

    def _control_map(self, controls):
        """(k, z) -> the apertures delivered for the commands z (None: z itself)."""
        return None

    def _other_cases(self, durations: list, controls) -> list[Phase]:
        """Phases of other boats on the same controls (a robust plan's)."""
        return []

    def _declare_phases(self) -> None:
        """The horizon from the initial state, the other cases' horizons, the phase after the
        horizon; ``phases`` are the scenario's own boat's, ``case_phases`` every case's
        horizon, ``every_phase`` all of them."""
        N, prob = self.opt.intervals, self.prob
        self._input_times: dict[str, np.ndarray] = {}
        x0 = self._initial_state("x0", prob)
        durations, stages = self._stages()
        controls = self._controls()
        horizon = self.transcription.transcribe(
            self.core, prob, x0, 0.0, durations, [self.h] * N, controls,
            self.opt.pitch_tracking_from, stage_inputs=stages,
            control_map=self._control_map(controls))
        self.phase = horizon
        self.case_phases = [horizon] + self._other_cases(durations, controls)
        self.phases = [horizon]
        if self.opt.after_horizon == "constrain":
            inputs_at = ((lambda times: self._input_stages("w_after", times, 0.0))
                         if self._takes_inputs() else None)
            self.phases.append(after_horizon(
                self.core, self.transcription, prob, horizon, self.opt.horizon,
                self.opt.after_intervals,   # the standard's own rise (a lost one's: 1 s)
                max(self.standard.t[-1] - self.opt.horizon, 1.0),
                self.scenario.stop.depth, prob.index(DEPTH), inputs_at=inputs_at))
        self.every_phase = self.case_phases + self.phases[1:]
        self.T2 = self.phases[-1].duration if len(self.phases) > 1 else None

    def _relaxation(self, points: int):
        """Each path point's relaxation (a parameter vector; None: none)."""
        return None

    def _path_limits(self) -> list[tuple]:
        """The scenario's own boat's path limits as held: (lower, upper) per constraint."""
        return [(pc.lower, pc.upper) for pc in self.prob.path]

    def _path_constraints(self) -> None:
        """Every path constraint of the table at every node and collocation point of every
        phase: hard, or soft (an L1 penalty on a slack, ``Core.soft_bound``)."""
        points = sum(len(p.path_points) for p in self.every_phase)
        relax = self._relaxation(points)
        limits = self._path_limits()
        self.path_rows: list[PathRow] = []
        j = 0
        for p in self.every_phase:
            for tp, xk in p.path_points:
                r = None if relax is None else relax[j]
                j += 1
                self._point_constraints(p, tp, p.prob.path_fn(xk), r, limits)

    def _point_constraints(self, p: Phase, tp: float, vals, relax, limits) -> None:
        for i, pc in enumerate(p.prob.path):
            self.path_rows.append(PathRow(pc.name + p.label, tp, vals[i], pc.lower, pc.upper,
                                          pc.limit))
            lower, upper = limits[i] if p.prob is self.prob else (pc.lower, pc.upper)
            up = vals[i] if relax is None else vals[i] - relax
            down = vals[i] if relax is None else vals[i] + relax
            if self._held_soft(pc):
                self.core.soft_bound(pc.name + p.label, tp, up, down, lower, upper, pc.scale)
                continue
            if np.isfinite(pc.upper):
                self.core.constrain(up <= upper, pc.scale)
            if np.isfinite(pc.lower):
                self.core.constrain(down >= lower, pc.scale)

    def _held_soft(self, pc) -> bool:
        """Whether the path constraint ``pc`` is held soft here (its slack a variable)."""
        return pc.soft

    def _terminal_constraints(self) -> None:
        if self.opt.final_depth_max is not None:
            for p in self.case_phases:
                self.core.constrain(p.X[-1][p.prob.index(DEPTH)] <= self.opt.final_depth_max)

    def _control_bounds(self) -> None:
        """The controls' bounds as parameters: the feasibility pass freezes them at the
        schedule, a closed loop at what was applied."""
        nz, N = self.prob.nz, self.opt.intervals
        lo, hi = self.core.parameter("lo", nz, N), self.core.parameter("hi", nz, N)
        self.core.bound(lo, ca.horzcat(*self.phase.Z), hi)

    def _objective(self) -> None:
        """Eq. 15 on each case (``case_J``), combined (``_combine``) into ``J``."""
        opt, ph, nv = self.opt, self.phase, self.prob.nv
        rate = 0   # of the valves (an actuator's rate is its own term)
        for k in range(1, opt.intervals):
            prev = ph.ZP[k - 1] if self.transcription.carry_controls else ph.Z[k - 1]
            rate += ca.sumsqr((ph.Z[k][:nv] - prev[:nv]) / self.h) * self.h
        self.rate = rate / max(nv, 1) / opt.horizon
        Wv = ca.DM([getattr(opt.weights, n) for n in INTEGRAL_TERMS])
        # the phase after the horizon adds its integral terms and the time to the stop depth
        after_J = 0 if self.T2 is None else (ca.dot(Wv, self.phases[1].integral)
                                             + opt.weights.time * (opt.horizon + self.T2))
        self.case_J = [ca.dot(Wv, p.integral) + p.prob.terminal_cost(p.X[-1])
                       + opt.weights.rate * self.rate + after_J for p in self.case_phases]
        """Each case's objective (eq. 15 on its boat)."""
        self.Wv = Wv
        self.J = self._combine()
        self.core.minimize(self.J, opt.soft_weight)

    def _combine(self):
        """The objective of the cases' objectives: the one boat's own."""
        return self.case_J[0]

    def _defaults(self) -> None:
        """The parameters' values of the scenario's own problem: its initial state(s), its
        controls free within their bounds."""
        prob, N = self.prob, self.opt.intervals
        lo_z, hi_z = prob.control_bounds()
        self.lo_free = np.repeat(lo_z[:, None], N, axis=1)
        self.hi_free = np.repeat(hi_z[:, None], N, axis=1)
        self.z_sched = np.array([prob.scheduled_z(t)
                                 for t in self.t_grid[:-1]]).T.reshape(prob.nz, N)
        # before free_from the plan does not act: each free control held at its schedule
        held = self.t_grid[:-1] < self.opt.free_from - 1e-9
        self.lo_free[:, held] = self.hi_free[:, held] = self.z_sched[:, held]
        self.core.parameters["x0"] = prob.x0
        self.set_case_initial_states()
        self.free_controls(True)
        self.set_inputs(prob.model)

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
        self.set_bounds(lo, hi)

    def set_bounds(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """The free controls' bounds per interval (rows: controls, columns: intervals)."""
        self.core.parameters["lo"] = lo
        self.core.parameters["hi"] = hi

    def set_initial_state(self, x0: np.ndarray) -> None:
        """The NLP's initial state (dynamic states of the NLP, SI units)."""
        self.core.parameters["x0"] = x0

    def set_case_initial_states(self) -> None:
        """Each case's initial state, its own boat's (one boat: set with ``x0``)."""

    def set_guess(self, src: SimulationResult | Trajectory, z_guess: np.ndarray,
                  case_sources: list | None = None) -> None:
        """States from a simulation or a trajectory, by name, interpolated onto every node and
        collocation point; controls per interval (rows). ``case_sources``: each case's own
        (a robust plan's; by default ``src`` for every case)."""
        core = self.core
        sources = case_sources or [src] * len(self.case_phases)
        by_phase = {id(p): s_ for p, s_ in zip(self.case_phases, sources)}
        for p in self.every_phase:
            guess_states(core, p, by_phase.get(id(p), src))
        T2 = None
        if self.T2 is not None:
            T2 = max(float(src.t[-1]) - self.opt.horizon, 1.0)   # the guess's own rise
            core.guess(self.T2, T2)
        z_guess = self._with_rates(src, z_guess, T2)
        for k, z in enumerate(self.phase.Z):
            core.guess(z, z_guess[k])
        for k, zp in enumerate(self.phase.ZP):
            core.guess(zp, z_guess[k])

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
                self.core.guess(r_var, r)
        return np.hstack([np.asarray(z_guess, dtype=float)[:, :prob.nv], rates])

    def _after_rates(self) -> list:
        """The free actuators' rate variables of the phase after the horizon."""
        if self.T2 is None or not self.prob.actuators:
            return []
        return [z[self.prob.nv:] for z in self.phases[1].Z]

    def scheduled_guess(self) -> np.ndarray:
        """The scheduled valve apertures, one row per interval (the cold start)."""
        return self.z_sched[:self.prob.nv].T.copy()

    # -- the start and the solve ----------------------------------------------------------
    def start(self, primal=None, dual=None) -> None:
        """The next run's start: a decision vector and the constraints' multipliers, of this
        NLP or of one of its shape (``takes_answer_of``); None keeps what is set."""
        self.core.start(primal, dual)

    def answer(self, it: Iterate) -> tuple[np.ndarray, np.ndarray]:
        """The iterate's primal and dual vectors (``start``'s arguments)."""
        return self.core.answer(it)

    def takes_answer_of(self, other: "Nlp | None") -> bool:
        """Whether ``other``'s answers start this NLP as they are: the same variables and
        constraints in the same order."""
        return (other is not None and other.prob.state_names == self.prob.state_names
                and other.core.shape == self.core.shape)

    def run(self, label: str = "solve") -> Iterate:
        """One solver call from the current start; ``label`` names the pass in the progress."""
        report = self.report
        report.start(f"N = {self.opt.intervals} {self.opt.controls}, {label}")
        it = self.core.solve(report, WARM_MAX_ITER if self.warm else self.opt.max_iterations)
        objective = self.core.last_objective
        shown = "" if objective is None else f", objective {objective:.6g}"
        report.end(f"{it.status} after {it.iterations} iterations{shown}")
        return it

    def start_from(self, it: Iterate) -> None:
        """Primal start of the next run at the iterate's values."""
        self.start(self.answer(it)[0])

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
        self.core.use_solver(opts, callback=self.opt.solver == "ipopt")
        self.build_solver()

    def build_solver(self) -> None:
        """Build the solver now, not at the next run (``Core.build``): IPOPT started and
        stopped at its first point. FATROP keeps the lazy build."""
        if self.opt.solver == "ipopt":
            self.report.step("-- building the solver: IPOPT starts and is stopped at its "
                             "first point")
        self.core.build()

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
        self.start(*self.answer(previous))
        return self.run()

    # -- reading the answer --------------------------------------------------------------
    def states(self, it: Iterate, case: int = 0) -> np.ndarray:
        """The states at the nodes (rows), of the first case or of case ``case``."""
        X = self.case_phases[case].X
        return np.array(it.value(ca.horzcat(*X)), dtype=float).reshape(-1, len(X)).T

    def soft_violations(self, it: Iterate) -> dict:
        """Each soft path constraint's violation at the iterate, in its unit
        (``Core.soft_violations``: name -> ``SoftViolation``)."""
        return self.core.soft_violations(it)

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
    # a NaN the solver steps back from is the solver's business: its warning (one per
    # evaluation, from CasADi's C++, past Python's filters) only with the solver's own log
    common = {"expand": expand, "print_time": False, "detect_simple_bounds": True,
              "show_eval_warnings": verbose}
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
