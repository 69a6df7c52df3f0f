"""Solve the problem: the staged passes, the warm start, the answer and its re-simulation.

``nlp.py`` assembles the NLP; this module drives it (a coarse grid first, the feasibility
pass, blow-only before blow+vent when blow+vent alone fails, a warm start from an earlier
result), reads the answer, re-simulates the optimal controls over the whole run and measures
the manoeuvre. Statuses and exit codes:
``status.py``.
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from .. import interrupt, units
from ..scenario.settings import Optimisation, Scenario
from ..simulate import SimulationResult, simulate
from .diagnose import diagnose
from .nlp import Iterate, Nlp, interp_states
from .problem import I_DEPTH, I_PITCH, I_ROLL, INTEGRAL_TERMS, Problem
from .status import EXIT_CODES, STATUSES, USABLE, map_status

__all__ = ["EXIT_CODES", "STATUSES", "map_status", "solve", "OptimalResult", "Replan",
           "ControlSchedule"]


@dataclass
class ControlSchedule:
    """Piecewise-constant optimal controls on the grid, the schedule elsewhere: a callable
    (t, side) -> u for ``simulate``."""

    problem: Problem
    t_grid: np.ndarray
    Z: np.ndarray

    @property
    def breakpoints(self):
        return tuple(self.t_grid)

    def __call__(self, t: float, side: str = "right") -> np.ndarray:
        p = self.problem
        u = p.fixed_controls(t, side)
        tg = self.t_grid
        inside = tg[0] <= t < tg[-1] if side == "right" else tg[0] < t <= tg[-1]
        if inside:
            k = np.searchsorted(tg, t, side="right" if side == "right" else "left") - 1
            k = min(max(k, 0), len(self.Z) - 1)
            for i, c in enumerate(p.free):
                u[c.index] = self.Z[k, i]
        return u


@dataclass
class OptimalResult:
    """A solve: status, the NLP solution, and its re-simulation over the whole run."""

    scenario: Scenario
    settings: Optimisation
    status: str
    solver_status: str
    iterations: int
    build_time: float
    solve_time: float
    objective: float | None
    terms: dict
    t_grid: np.ndarray
    X: np.ndarray
    """NLP states at the grid nodes (rows), SI units."""
    Z: np.ndarray
    """Free controls per interval (rows)."""
    control_names: list[str]
    standard: SimulationResult
    resim: SimulationResult | None
    """The re-simulation of the optimal controls over the whole run (``_resimulate``): the
    answer's only; None for the passes before it."""
    gap: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    phase2: dict = field(default_factory=dict)
    history: dict = field(default_factory=dict)
    passes: list = field(default_factory=list)
    diagnosis: dict = field(default_factory=dict)
    """Why a solve failed: the most violated constraints, the first NaN (``diagnose.py``)."""
    compile_info: dict = field(default_factory=dict)
    nlp: Nlp | None = field(default=None, repr=False)
    """The built NLP, for a re-plan from a new state (``Nlp.resolve``)."""
    iterate: Iterate | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        return self.status == "converged"

    def value(self, name: str) -> np.ndarray:
        """A free control by name (per interval) or a re-simulated column."""
        if name in self.control_names:
            return self.Z[:, self.control_names.index(name)]
        return self.resim[name]

    def sample(self, name: str, t) -> np.ndarray:
        """A re-simulated column interpolated at times t."""
        return np.interp(t, self.resim.t, self.resim[name])

    @property
    def exit_code(self) -> int:
        return EXIT_CODES[self.status]

    def replan(self, *, roll: float = 0.0, depth: float = 0.0) -> Replan:
        """Re-plan from this answer's initial state rolled by ``roll`` [rad] and deepened by
        ``depth`` [m]: what an on-board re-plan does when the boat is not where the plan
        began. The built NLP is solved again, warm-started from this answer (``Nlp.resolve``:
        a barrier parameter near the answer's; if that fails, again with the usual options,
        both counted). Nothing is re-simulated, to keep it fast. Times and iterations against
        the size of the upset: README, *Performance* (``benchmarks/replan.py``)."""
        if self.nlp is None or self.iterate is None:
            raise ValueError("this result holds no built NLP to re-plan on")
        it = self.nlp.resolve(self.nlp.prob.offset_x0(roll, depth), self.iterate)
        usable = it.status in USABLE
        return Replan(status=it.status, iterations=it.iterations, wall_s=it.wall_s,
                      retried=it.retried, t_grid=self.t_grid, control_names=self.control_names,
                      Z=self.nlp.controls(it) if usable else None,
                      objective=float(it.value(self.nlp.J)) if usable else None)


@dataclass
class Replan:
    """A re-plan from a new initial state (``OptimalResult.replan``)."""

    status: str
    """As a solve's (``status.py``): only ``converged`` is optimal."""
    iterations: int
    """Solver iterations, a cold retry's included."""
    wall_s: float
    """Wall time of the solver call(s) [s]."""
    retried: str | None
    """The warm attempt's status when it failed and the re-plan ran again cold, else None."""
    t_grid: np.ndarray
    """The control grid [s]."""
    control_names: list[str]
    Z: np.ndarray | None
    """The free controls per interval (rows), in ``control_names`` order; None when the
    re-plan gave no usable answer."""
    objective: float | None

    @property
    def ok(self) -> bool:
        return self.status == "converged"


def solve(scenario: Scenario, settings: Optimisation | None = None, *, quiet: bool = False,
          warm_start: "OptimalResult | dict | None" = None, standard: SimulationResult | None = None,
          log=print, scale_multiplier: float = 1.0) -> OptimalResult:
    """Build and solve the optimal-control problem of the scenario.

    ``warm_start``: an earlier OptimalResult or the data of an earlier results folder
    ({"t": ..., "Z": ..., "names": ..., "resim": SimulationResult}), interpolated onto this grid.
    ``scale_multiplier`` multiplies every declared state magnitude (a check that the scaling
    changes how the solver sees the problem, not its optimum).
    """
    opt = settings or scenario.optimisation
    with interrupt.handle_signals():   # a signal stops the run between passes (and IPOPT in one)
        return _resimulate(_solve(scenario, opt, quiet, warm_start, standard, log,
                                  scale_multiplier))


def _stop_if_asked(where: str) -> None:
    if interrupt.requested():   # nothing to keep yet
        raise interrupt.Interrupted(f"{interrupt.requested()} {where}")


#: Grid continuation: the grids are coarse_intervals times a power of this, each at most half
#: the next (N = 100: 10, 30, 100; N = 50: 10, 50). Measured at N = 100, twice each: grids 10,
#: 30, 100 in 1.22-1.23 s of solving (11 iterations on N = 100), 11, 33, 100 in 1.15-1.19 s,
#: 10, 100 in 1.29-1.37 s (19); at N = 50, 17, 50 took 1.35 s (94 iterations on 17) against
#: 1.02 s for 10, 50.
COARSENING = 3

#: The coarser grids of the continuation are solved to this tolerance (or the user's, if
#: looser): only their trajectory is used, as the next grid's start. Measured at N = 100 (10,
#: 30, 100): 0.93 s of solving against 1.07 s, 68 iterations against 86 (N = 10: 49 against
#: 62, N = 30: 8 against 13), the same 11 on N = 100 and the same optimum to 1e-8; 1e-3 gave
#: the same iterations as 1e-4.
COARSE_TOLERANCE = 1e-4


def _solve(scenario, opt, quiet, warm_start, standard, log, scale_multiplier) -> OptimalResult:
    """Grid continuation (``opt.coarse_intervals``): a coarser grid first (itself started the
    same way), then this grid from its optimum (``_from_result``); this grid cold if either
    fails."""
    standard = standard or simulate(scenario)
    _stop_if_asked("during the standard simulation")
    args = (quiet, standard, log, scale_multiplier)
    nc, N = opt.coarse_intervals, opt.intervals
    if warm_start is not None or not nc or N < 2 * nc:
        return _solve_grid(scenario, opt, warm_start, *args)
    n_start = nc   # the finest of nc, 3 nc, 9 nc ... that is at most half of N
    while 2 * COARSENING * n_start <= N:
        n_start *= COARSENING
    label = f"coarse grid, N = {n_start}"
    if not quiet:
        log(f"== {label}: the start of N = {N}")
    coarse_opt = dataclasses.replace(opt, intervals=n_start,
                                     tolerance=max(opt.tolerance, COARSE_TOLERANCE))
    coarse = _solve(scenario, coarse_opt, quiet, None, *args[1:])
    runs = [(coarse, label)]
    if coarse.status == "interrupted":
        return _combined(coarse, runs)
    if coarse.status in USABLE:
        if not quiet:
            log(f"== N = {N}, from the coarse optimum")
        fine = _from_result(scenario, opt, coarse, *args, near=True)
        if fine.status in (*USABLE, "interrupted"):
            return _combined(fine, runs + [(fine, None)])
        runs.append((fine, "from the coarse grid"))
        why = f"N = {N} from the coarse optimum ended {fine.status}"
    else:
        why = f"the coarse grid ended {coarse.status}"
    if not quiet:
        log(f"== {why}: N = {N} cold")
    res = _solve_grid(scenario, opt, None, *args)
    return _combined(res, runs + [(res, None)])


def _solve_grid(scenario, opt, warm_start, quiet, standard, log,
                scale_multiplier) -> OptimalResult:
    """One grid: from a warm start (``_from_result``), or, for blow+vent, directly or staged
    from blow-only (``opt.staged``)."""
    args = (quiet, standard, log, scale_multiplier)
    if warm_start is not None:
        return _from_result(scenario, opt, warm_start, *args)
    begins = opt.controls == "blow+vent"
    if begins and opt.staged == "always":
        return _staged(scenario, opt, *args)
    res = _solve_once(scenario, opt, None, *args)
    if begins and opt.staged == "fallback" and res.status not in (*USABLE, "interrupted"):
        if not quiet:
            log(f"== blow+vent directly ended {res.status}: again, from the blow-only optimum")
        return _staged(scenario, opt, *args, direct=res)
    return res


def _staged(scenario, opt, quiet, standard, log, scale_multiplier,
            direct: OptimalResult | None = None) -> OptimalResult:
    """Blow-only first, then blow+vent from its optimum (ocp-lessons.md). ``direct``: the
    failed direct attempt, counted in the answer."""
    before = [(direct, "blow+vent directly")] if direct is not None else []
    if not quiet:
        log("== stage 1: blow-only (blow+vent starts from its optimum)")
    first = _solve_once(scenario, dataclasses.replace(opt, controls="blow"), None, quiet,
                        standard, log, scale_multiplier)
    if first.status == "interrupted":
        return _combined(first, before + [(first, "blow-only")])
    ok = first.status in USABLE
    if direct is not None and not ok:
        # blow+vent without a warm start would repeat the direct attempt: its answer stands
        return _combined(direct, before + [(first, "blow-only")])
    if not quiet:
        log("== stage 2: blow+vent")
    args = (quiet, standard, log, scale_multiplier)
    if ok:
        res = _from_result(scenario, opt, first, *args)
    else:
        res = _solve_once(scenario, opt, None, *args)
    return _combined(res, before + [(first, "blow-only"), (res, None)])


def _from_result(scenario, opt, start, quiet, standard, log, scale_multiplier,
                 near: bool = False) -> OptimalResult:
    """A solve from an earlier result (a coarse grid, blow-only, ``--warm-start``): with the
    warm-start options (``Nlp.warm_solver``; ``near``: the start is this problem's answer on a
    coarser grid), and if that fails, again from the same start with the usual options; both
    counted. Measured (N = 30, blow+vent from the blow-only optimum):
    26 iterations against 69 with the usual options, to the same optimum (from its
    re-simulation; from its NLP trajectory, 17)."""
    args = (quiet, standard, log, scale_multiplier)
    res = _solve_once(scenario, opt, start, *args, warm=True, near=near)
    if res.status in (*USABLE, "interrupted"):
        return res
    if not quiet:
        log(f"== the warm start ended {res.status}: again, with the usual options")
    again = _solve_once(scenario, opt, start, *args)
    return _combined(again, [(res, "warm start"), (again, None)])


def _combined(answer: OptimalResult, runs: list) -> OptimalResult:
    """The answer, with the passes of every run in the order they ran (labelled with their
    stage) and their iterations and time counted: the whole solve. ``runs``: (result, stage
    label or None), the answer among them."""
    passes = []
    for r, stage in runs:
        passes += [dict(p, stage=f"{stage}, {p['stage']}" if p.get("stage") else stage)
                   if stage else p for p in r.passes]
        if r is not answer:
            answer.iterations += r.iterations
            answer.solve_time += r.solve_time
            answer.build_time += r.build_time
    answer.passes = passes
    return answer


def _solve_once(scenario, opt, warm_start, quiet, standard, log, scale_multiplier,
                warm: bool = False, near: bool = False) -> OptimalResult:
    """One NLP: built, started (feasibility pass or warm start) and solved; the answer of the
    whole solve is re-simulated afterwards (``_resimulate``).
    ``warm``: with the warm-start options (``Nlp.warm_solver``), for a start near the answer;
    ``near``: the answer of the same problem on a coarser grid."""
    nlp = Nlp(scenario, opt, standard, quiet=quiet, log=log, scale_multiplier=scale_multiplier,
              warm=warm, near=near)
    _stop_if_asked("while the NLP was being built")
    prob, N, T, t_grid = nlp.prob, opt.intervals, opt.horizon, nlp.t_grid

    # initial guess: the build set the cold one (the simulated standard manoeuvre, the
    # scheduled controls); a warm start replaces it
    if warm_start is not None:
        z_guess = nlp.scheduled_guess()
        if isinstance(warm_start, dict):   # a results folder: its re-simulation
            ws, guess_src = warm_start, warm_start["resim"]
        else:   # an earlier pass: its NLP trajectory
            ws = {"t": warm_start.t_grid, "Z": warm_start.Z, "names": warm_start.control_names}
            guess_src = warm_start.nlp.trajectory(warm_start.iterate)
        tm = 0.5 * (t_grid[:-1] + t_grid[1:])
        src_t = np.asarray(ws["t"])
        for i, c in enumerate(prob.free):
            if c.name in ws["names"]:
                zs = np.asarray(ws["Z"])[:, ws["names"].index(c.name)]
                k = np.clip(np.searchsorted(src_t, tm, side="right") - 1, 0, len(zs) - 1)
                z_guess[:, i] = zs[k]
        nlp.set_guess(guess_src, z_guess)

    passes, t_solve, sol = [], time.perf_counter(), None
    if opt.feasibility_pass and warm_start is None:
        nlp.free_controls(False)
        if not quiet:
            log("-- feasibility pass: controls frozen at the schedule (scenario 1)")
        it = nlp.run()
        passes.append(it.record("feasibility"))
        nlp.start_from(it)
        nlp.free_controls(True)
        if interrupt.requested():   # stopped in the feasibility pass: that is the answer
            sol = it
    if sol is None:
        if not quiet:
            log(f"-- optimisation: {prob.nz} free valves, {opt.transcription}, N = {N}, "
                f"{opt.solver}, derivatives {opt.derivatives}")
        sol = nlp.run()
        passes.append(sol.record("optimisation"))
    solve_time = time.perf_counter() - t_solve
    sol_stats, status = sol.stats, sol.status

    X, Z = nlp.states(sol), nlp.controls(sol)
    objective = _finite(sol.value(nlp.J))
    terms = _terms(prob, opt, nlp.phase, sol, X, nlp.rate)
    phase2 = {}
    if nlp.T2 is not None:
        d2 = float(sol.value(nlp.T2))
        phase2 = {"duration_s": d2, "final_time_s": T + d2}

    Z = np.where(np.isfinite(Z), Z, nlp.scheduled_guess())   # a NaN iterate: the schedule
    res = OptimalResult(
        scenario=scenario, settings=opt, status=status,
        solver_status=str(sol_stats.get("return_status")),
        iterations=sum(p["iterations"] for p in passes),
        build_time=nlp.build_s, solve_time=solve_time, objective=objective, terms=terms,
        t_grid=t_grid, X=X, Z=Z, control_names=[c.name for c in prob.free],
        standard=standard, resim=None, phase2=phase2, passes=passes,
        history={k: list(map(float, v)) for k, v in
                 sol_stats.get("iterations", {}).items() if k in ("obj", "inf_pr", "inf_du")})
    res.compile_info, res.nlp, res.iterate = nlp.compile_info, nlp, sol
    if status != "converged":
        res.diagnosis = diagnose(nlp, sol)
    return res


def _resimulate(res: OptimalResult) -> OptimalResult:
    """The answer's optimal controls re-simulated over the whole run (the simulation's tight
    tolerances and smoothing, every tank dynamic), and what is measured on that: the gap to the
    NLP's trajectory and the manoeuvre metrics. Only the answer is re-simulated: the passes
    before it start each other from their NLP trajectories (a coarse grid's re-simulation,
    about 1 s, was as good a start as its trajectory: 26 against 25 fine iterations)."""
    if res.status == "interrupted":
        interrupt.reset()   # the re-simulation of what there is runs; a second signal stops it
    res.resim = simulate(res.scenario, controls=ControlSchedule(res.nlp.prob, res.t_grid, res.Z))
    if res.status == "interrupted":
        interrupt.reset()
    res.gap = resim_gap(res.nlp.prob, res)
    res.metrics = metrics(res)
    return res


def _finite(v) -> float | None:
    v = float(v)
    return v if np.isfinite(v) else None


def _terms(prob, opt, ph, sol, X, rate):
    """Each objective term, unweighted, at the solution; sum(weights[k] * terms[k]) is the
    objective."""
    out = {n: float(v) for n, v in zip(INTEGRAL_TERMS, np.array(sol.value(ph.integral)).ravel())}
    out["final_depth"] = float(prob.terms["final_depth"](X[-1]))
    out["air"] = float(prob.terms["air"](X[-1]))
    out["rate"] = float(sol.value(rate))
    return {"values": out, "weights": dataclasses.asdict(opt.weights),
            "units": {"roll": "deg^2 (mean square)", "pitch_tracking": "deg^2 (mean square)",
                      "effort": "- (mean square aperture)", "final_depth": "m", "air": "t",
                      "rate": "1/s^2 (mean square)"}}


def resim_gap(prob: Problem, res: OptimalResult) -> dict:
    """Largest difference between the NLP states at the nodes and the re-simulation."""
    xs = interp_states(res.resim, prob.model.n_dynamic, res.t_grid)[:, prob.state_index]
    d = np.abs(xs - res.X) / prob.x_scale
    i, k = np.unravel_index(np.argmax(d), d.shape)
    names = prob.state_names
    phys = {}
    for nm, i_model, f in (("depth_m", I_DEPTH, 1.0), ("roll_deg", I_ROLL, 1 / units.RAD_PER_DEG),
                           ("pitch_deg", I_PITCH, 1 / units.RAD_PER_DEG)):
        j = prob.at(i_model)
        phys[nm] = float(np.max(np.abs(xs[:, j] - res.X[:, j])) * f)
    return {"max_scaled": float(d.max()), "state": names[k], "time_s": float(res.t_grid[i]),
            "max_abs": phys}


def metrics(res: OptimalResult) -> dict:
    """The manoeuvre metrics of the re-simulated whole run, and of the standard one."""
    def m(r: SimulationResult, T: float) -> dict:
        t = r.t
        w = t <= T + 1e-9
        late = (t >= 5.0) & w
        air = sum(tk.bottle_initial_mass - float(r[f"{tk.name}.bottle_air_kg"][-1])
                  for tk in r.scenario.tanks)
        reached = r.status == "stopped"
        return {
            "max_abs_roll_window_deg": float(np.max(np.abs(r["roll_deg"][w]))),
            "rms_roll_after_5s_window_deg": float(np.sqrt(np.mean(r["roll_deg"][late] ** 2))) if late.any() else None,
            "max_abs_roll_deg": float(np.max(np.abs(r["roll_deg"]))),
            "max_pitch_window_deg": float(np.max(r["pitch_deg"][w])),
            "max_pitch_deg": float(np.max(r["pitch_deg"])),
            "depth_at_horizon_m": float(np.interp(T, t, r["depth_m"])),
            "time_to_stop_depth_s": float(t[-1]) if reached else None,
            "air_used_kg": air,
        }
    T = res.settings.horizon
    opt, std = m(res.resim, T), m(res.standard, T)
    limit = res.settings.pitch_max
    ok_window = limit is None or opt["max_pitch_window_deg"] <= np.degrees(limit) + 0.05
    ok_all = limit is None or opt["max_pitch_deg"] <= np.degrees(limit) + 0.05
    return {"optimal": opt, "standard": std,
            "pitch_limit_deg": None if limit is None else float(np.degrees(limit)),
            "pitch_limit_met_in_window": bool(ok_window), "pitch_limit_met_whole_run": bool(ok_all)}
