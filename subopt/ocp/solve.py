"""Solve the problem: NLP assembly, scaling, initial guess, solver, status, re-simulation.

Status vocabulary (the same in summary.json, exit codes and plot titles):

=================  ===================================================  =========
status             meaning                                              exit code
=================  ===================================================  =========
``converged``      the solver met its tolerance                         0
``acceptable``     met IPOPT's looser "acceptable" tolerances only      3
``limit``          stopped at the iteration or time limit               4
``infeasible``     the constraints cannot be met (or restoration fail)  5
``invalid_number`` a function gave NaN or Inf                           6
``error``          any other solver failure                             7
=================  ===================================================  =========
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..scenario.settings import Optimisation, Scenario
from ..simulate import SimulationResult, simulate
from .problem import I_DEPTH, INTEGRAL_TERMS, Problem, build_problem
from .transcription import Phase, make_transcription

STATUSES = ("converged", "acceptable", "limit", "infeasible", "invalid_number", "error")
EXIT_CODES = {"converged": 0, "acceptable": 3, "limit": 4, "infeasible": 5,
              "invalid_number": 6, "error": 7}

_IPOPT = {
    "Solve_Succeeded": "converged",
    "Solved_To_Acceptable_Level": "acceptable",
    "Maximum_Iterations_Exceeded": "limit",
    "Maximum_CpuTime_Exceeded": "limit",
    "Maximum_WallTime_Exceeded": "limit",
    "Infeasible_Problem_Detected": "infeasible",
    "Restoration_Failed": "infeasible",
    "Invalid_Number_Detected": "invalid_number",
}
_UNIFIED = {"SOLVER_RET_SUCCESS": "converged", "SOLVER_RET_LIMITED": "limit",
            "SOLVER_RET_NAN": "invalid_number", "SOLVER_RET_INFEASIBLE": "infeasible"}


def map_status(stats: dict) -> str:
    """One vocabulary from IPOPT's or FATROP's own return status."""
    rs = str(stats.get("return_status", ""))
    if rs in _IPOPT:
        return _IPOPT[rs]
    if stats.get("success"):
        return "converged"
    low = rs.lower()
    if "iter" in low or "time" in low:
        return "limit"
    if "infeas" in low:
        return "infeasible"
    if "nan" in low or "invalid" in low:
        return "invalid_number"
    return _UNIFIED.get(str(stats.get("unified_return_status", "")), "error")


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
    resim: SimulationResult
    gap: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    phase2: dict = field(default_factory=dict)
    history: dict = field(default_factory=dict)
    passes: list = field(default_factory=list)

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


class _Iterate:
    """The solver's answer, converged or not: values of the last iterate and the stats."""

    def __init__(self, opti: ca.Opti):
        self.error = ""
        try:
            sol = opti.solve_limited()
            self.value = sol.value
        except RuntimeError as exc:   # failed solves still leave their last iterate
            self.value = opti.debug.value
            self.error = str(exc).strip().splitlines()[-1][:300]
        try:
            self.stats = dict(opti.stats())
        except RuntimeError:
            self.stats = {}
        if not self.stats.get("return_status"):
            self.stats.setdefault("return_status", self.error or "unknown")


def _interp_states(res: SimulationResult, n: int, t) -> np.ndarray:
    t = np.atleast_1d(t)
    return np.array([np.interp(t, res.t, res.x[:, i]) for i in range(n)]).T


def _guess_from(result_like, prob: Problem, t) -> np.ndarray:
    return _interp_states(result_like, prob.model.n_dynamic, t)[:, prob.state_index]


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
    standard = standard or simulate(scenario)
    staged, staged_time = [], 0.0
    if opt.controls == "blow+vent" and opt.staged and warm_start is None:
        if not quiet:
            log("== stage 1: blow-only (blow+vent starts from its optimum)")
        first = solve(scenario, dataclasses.replace(opt, controls="blow"), quiet=quiet,
                      standard=standard, log=log, scale_multiplier=scale_multiplier)
        staged = [dict(p, stage="blow-only") for p in first.passes]
        staged_time = first.solve_time
        if first.status in ("converged", "acceptable"):
            warm_start = first
        if not quiet:
            log("== stage 2: blow+vent")
    t_build = time.perf_counter()
    prob = build_problem(scenario, opt)
    prob.x_scale = prob.x_scale * scale_multiplier
    N, T = opt.intervals, opt.horizon
    h = T / N
    t_grid = np.linspace(0.0, T, N + 1)
    tr = make_transcription(opt)

    opti = ca.Opti()
    x0 = opti.variable(prob.nx)
    opti.subject_to(x0 == ca.DM(prob.x0), ca.DM(prob.x_scale))
    ph = tr.transcribe(opti, prob, x0, 0.0, [h] * N, [h] * N, "free", opt.pitch_tracking_from)
    phases = [ph]
    T2 = None
    if opt.after_horizon == "constrain":
        if scenario.stop.depth is None:
            raise ValueError("after_horizon: constrain needs a stop depth")
        N2 = opt.after_intervals
        T2 = opti.variable()
        t_std = standard.t[-1]
        h2n = max(t_std - T, 1.0) / N2
        ph2 = tr.transcribe(opti, prob, ph.X[-1], T, [T2 / N2] * N2, [h2n] * N2, "fixed", 0.0)
        opti.subject_to(opti.bounded(1.0, T2, 600.0))
        opti.subject_to(ph2.X[-1][I_DEPTH] == scenario.stop.depth)
        phases.append(ph2)

    # physical state bounds (simple bounds: IPOPT keeps its iterates inside them)
    for p_ in phases:
        for xk in p_.X[1:]:
            opti.subject_to(opti.bounded(ca.DM(prob.x_lower), xk, ca.DM(prob.x_upper)))
        for xc in p_.XC:
            for j in range(xc.shape[1]):
                opti.subject_to(opti.bounded(ca.DM(prob.x_lower), xc[:, j], ca.DM(prob.x_upper)))

    # path constraints at every node and collocation point of every phase
    for p_ in phases:
        for _, xk in p_.path_points:
            vals = prob.path_fn(xk)
            for i, pc in enumerate(prob.path):
                if np.isfinite(pc.upper):
                    opti.subject_to(vals[i] <= pc.upper, pc.scale)
                if np.isfinite(pc.lower):
                    opti.subject_to(vals[i] >= pc.lower, pc.scale)
    if opt.final_depth_max is not None:
        opti.subject_to(ph.X[-1][I_DEPTH] <= opt.final_depth_max)

    # control bounds as parameters: the feasibility pass freezes them at the schedule
    lo = opti.parameter(prob.nz, N)
    hi = opti.parameter(prob.nz, N)
    Zm = ca.horzcat(*ph.Z)
    opti.subject_to(opti.bounded(lo, Zm, hi))
    rate = 0
    for k in range(1, N):
        rate += ca.sumsqr((ph.Z[k] - ph.Z[k - 1]) / h) * h
    rate = rate / max(prob.nz, 1) / T
    Wv = ca.DM([getattr(opt.weights, n) for n in INTEGRAL_TERMS])
    J = ca.dot(Wv, ph.integral) + prob.terminal_cost(ph.X[-1]) + opt.weights.rate * rate
    opti.minimize(J)

    if opt.scaling:
        for p_ in phases:
            for xk in p_.X[1:] if p_ is not ph else p_.X:
                opti.set_linear_scale(xk, ca.DM(prob.x_scale))
            for xc in p_.XC:
                opti.set_linear_scale(xc, ca.repmat(ca.DM(prob.x_scale), 1, xc.shape[1]))
        if T2 is not None:
            opti.set_linear_scale(T2, 10.0)

    # initial guess: the simulated standard manoeuvre, or a warm start
    guess_src, z_guess = standard, np.array([prob.scheduled_z(t) for t in t_grid[:-1]])
    if warm_start is not None:
        ws = warm_start if isinstance(warm_start, dict) else {
            "t": warm_start.t_grid, "Z": warm_start.Z, "names": warm_start.control_names,
            "resim": warm_start.resim}
        guess_src = ws["resim"]
        tm = 0.5 * (t_grid[:-1] + t_grid[1:])
        src_t = np.asarray(ws["t"])
        for i, c in enumerate(prob.free):
            if c.name in ws["names"]:
                zs = np.asarray(ws["Z"])[:, ws["names"].index(c.name)]
                k = np.clip(np.searchsorted(src_t, tm, side="right") - 1, 0, len(zs) - 1)
                z_guess[:, i] = zs[k]
    opti.set_initial(x0, prob.x0)
    for p_, tlist in ((p_, _node_times(p_)) for p_ in phases):
        xs = _guess_from(guess_src, prob, tlist)
        for k, xk in enumerate(p_.X):
            if not (p_ is not ph and k == 0):
                opti.set_initial(xk, xs[k])
        for k, xc in enumerate(p_.XC):
            tc = tlist[k] + p_.tau * (tlist[k + 1] - tlist[k])
            opti.set_initial(xc, _guess_from(guess_src, prob, tc).T)
    if T2 is not None:
        opti.set_initial(T2, max(standard.t[-1] - T, 1.0))
    for k, z in enumerate(ph.Z):
        opti.set_initial(z, z_guess[k])

    lo_free = np.array([[c.lower] * N for c in prob.free]).reshape(prob.nz, N)
    hi_free = np.array([[c.upper] * N for c in prob.free]).reshape(prob.nz, N)
    z_sched = np.array([prob.scheduled_z(t) for t in t_grid[:-1]]).T.reshape(prob.nz, N)

    opti.solver(*_solver_options(opt, quiet, expand=tr.name == "collocation"))
    build_time = time.perf_counter() - t_build

    passes, t_solve, iters = [], time.perf_counter(), 0
    sol_stats = {}
    if opt.feasibility_pass and warm_start is None:
        opti.set_value(lo, z_sched)
        opti.set_value(hi, z_sched)
        if not quiet:
            log("-- feasibility pass: controls frozen at the schedule (scenario 1)")
        sol = _Iterate(opti)
        st = sol.stats
        passes.append({"pass": "feasibility", "status": map_status(st),
                       "solver_status": str(st.get("return_status")), "iterations": int(st.get("iter_count", 0))})
        iters += int(st.get("iter_count", 0))
        opti.set_initial(opti.x, sol.value(opti.x))
    opti.set_value(lo, lo_free)
    opti.set_value(hi, hi_free)
    if not quiet:
        log(f"-- optimisation: {prob.nz} free valves, {opt.transcription}, N = {N}, {opt.solver}")
    sol = _Iterate(opti)
    sol_stats = sol.stats
    iters += int(sol_stats.get("iter_count", 0))
    solve_time = time.perf_counter() - t_solve
    status = map_status(sol_stats)
    passes.append({"pass": "optimisation", "status": status,
                   "solver_status": str(sol_stats.get("return_status")),
                   "iterations": int(sol_stats.get("iter_count", 0))})

    X = np.array([np.array(sol.value(xk)).ravel() for xk in ph.X])
    Z = np.array([np.array(sol.value(z)).ravel() for z in ph.Z]).reshape(N, prob.nz)
    objective = float(sol.value(J))
    terms = _terms(prob, opt, ph, sol, X, Z, rate)
    phase2 = {}
    if T2 is not None:
        phase2 = {"duration_s": float(sol.value(T2)), "final_time_s": T + float(sol.value(T2))}

    sched = ControlSchedule(prob, t_grid, Z)
    resim = simulate(scenario, controls=sched)
    res = OptimalResult(
        scenario=scenario, settings=opt, status=status,
        solver_status=str(sol_stats.get("return_status")), iterations=iters,
        build_time=build_time, solve_time=solve_time, objective=objective, terms=terms,
        t_grid=t_grid, X=X, Z=Z, control_names=[c.name for c in prob.free],
        standard=standard, resim=resim, phase2=phase2, passes=passes,
        history={k: list(map(float, v)) for k, v in
                 sol_stats.get("iterations", {}).items() if k in ("obj", "inf_pr", "inf_du")})
    res.passes = staged + passes
    res.iterations += sum(p["iterations"] for p in staged)
    res.solve_time += staged_time   # the whole solve, both stages
    res.gap = resim_gap(prob, res)
    res.metrics = metrics(res)
    return res


def _node_times(p: Phase) -> np.ndarray:
    h = [float(x) if not isinstance(x, ca.MX) else None for x in p.durations]
    if any(v is None for v in h):
        # free duration: the nominal step is the guess; the caller's nominal times
        n = len(h)
        return np.array([p.t0 + k * (p.path_points[-1][0] - p.t0) / n for k in range(n + 1)])
    return p.t0 + np.concatenate([[0.0], np.cumsum(h)])


def _terms(prob, opt, ph, sol, X, Z, rate):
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
    xs = _interp_states(res.resim, prob.model.n_dynamic, res.t_grid)[:, prob.state_index]
    d = np.abs(xs - res.X) / prob.x_scale
    i, k = np.unravel_index(np.argmax(d), d.shape)
    names = [prob.model.state_names[j] for j in prob.state_index]
    phys = {}
    for nm, idx, f in (("depth_m", 2, 1.0), ("roll_deg", 3, 180 / np.pi), ("pitch_deg", 4, 180 / np.pi)):
        phys[nm] = float(np.max(np.abs(xs[:, idx] - res.X[:, idx])) * f)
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


def _solver_options(opt: Optimisation, quiet: bool, expand: bool):
    common = {"expand": expand, "print_time": False, "detect_simple_bounds": True}
    if opt.solver == "fatrop":
        return ("fatrop", {**common, "structure_detection": "auto", "debug": False,
                           "fatrop": {"max_iter": opt.max_iterations, "tol": opt.tolerance,
                                      "mu_init": 0.1, "print_level": 0 if quiet else 5}})
    ipopt = {"max_iter": opt.max_iterations, "tol": opt.tolerance,
             "max_wall_time": opt.max_wall_time, "mu_strategy": "monotone",
             "print_level": 0 if quiet else 5, "sb": "yes", "linear_solver": "mumps"}
    ipopt.update(opt.solver_options)
    return ("ipopt", common, ipopt)
