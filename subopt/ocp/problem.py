"""The optimal-control problem, defined once and independent of any transcription.

Font et al. (2011), eq. (15): minimise J(u) = Phi(x(t_f)) + int_0^t_f F(t, x) dt subject to
the state law A(x) x' = f(t, x, u), x(0) = x_0 and 0 <= s_i, v_i <= 1, x(t) in Omega. Here:

* the controls z are the free valve apertures (a subset of u, the blow and vent of each
  tank), then the rates of the free actuators (planes, rudder, shaft), whose positions are
  states (a rate-limited actuator cannot jump); the other valves and actuators follow their
  schedules;
* Omega is the path constraint set: pitch <= limit, optionally |roll| <= limit, depth >= limit;
* J is a weighted sum of named, normalised terms (``ObjectiveWeights``).

Only the dynamic states enter the NLP; the accounting states of ``model.py`` are re-computed by
the re-simulation.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .. import units
from ..errors import ScenarioError
from ..model import Model, build_model, renumbered, same_equations
# the hull's states the objective and the constraints name, from the constraint table
from ..scenario.limits import DEPTH, PITCH, ROLL, PathLimit, path_table  # noqa: F401
from ..scenario.settings import Optimisation, Scenario, Schedule

DEG = units.RAD_PER_DEG
#: Integral terms of the objective, in the order of Problem.stage_cost's output.
INTEGRAL_TERMS = ("roll", "pitch_tracking", "effort", "actuator_effort", "actuator_rate")


@dataclass(frozen=True)
class FreeControl:
    name: str          # e.g. "MBT2.blow"
    index: int         # index in the model's control vector u
    lower: float
    upper: float


@dataclass(frozen=True)
class FreeActuator:
    """A free actuator: an NLP state delta (``name``, the model's input it replaces) whose
    rate is a control within +-``rate``, so its plan is continuous and rate-limited."""

    name: str          # e.g. "stern_planes" (vessel.ACTUATOR_NAMES)
    input: int         # index in the model's inputs w
    lower: float       # [rad] or [rev/s]
    upper: float
    rate: float        # [rad/s] or [rev/s²]
    travel: float      # the vessel's travel, the scale of the effort term and of the state
    rate_max: float    # the vessel's rate limit, the scale of the rate term


@dataclass
class PathConstraint:
    """A row of the path-constraint table (``scenario.limits``) on the NLP's states."""

    limit: PathLimit
    expr: ca.SX        # function of x (dynamic states)

    @property
    def name(self) -> str:
        return self.limit.name

    @property
    def lower(self) -> float:
        """The lower limit as the NLP holds it (``PathLimit.held``) [SI]."""
        return self.limit.held[0]

    @property
    def upper(self) -> float:
        return self.limit.held[1]

    @property
    def scale(self) -> float:
        return self.limit.scale

    @property
    def soft(self) -> bool:
        return self.limit.soft


@dataclass
class Problem:
    """Everything a transcription needs, as CasADi functions and numbers."""

    scenario: Scenario
    settings: Optimisation
    model: Model
    nx: int
    free: list[FreeControl]
    f: ca.Function
    """(x, z, u_fixed, w) -> x_dot, the dynamic states only."""
    stage_cost: ca.Function
    """(x, z, tracking_on) -> the unweighted integrands of INTEGRAL_TERMS [1/s] (normalised
    by T); the transcription integrates them and the objective weighs them."""
    terminal_cost: ca.Function
    """(x_T) -> Phi."""
    path: list[PathConstraint]
    x0: np.ndarray
    x_scale: np.ndarray
    x_lower: np.ndarray
    x_upper: np.ndarray
    state_names: list[str] = field(default_factory=list)
    """Names of the NLP's states: the model's dynamic states that the objective and the
    constraints see (``observed_states``)."""
    quasi_static: list = field(default_factory=list)
    """Tanks modelled in equilibrium (no states) in the NLP."""
    terms: dict[str, ca.Function] = field(default_factory=dict)
    """The terminal terms alone, for reporting: name -> function of x_T."""
    actuators: list[FreeActuator] = field(default_factory=list)
    """Free actuators: the last states of x are their positions, the last controls of z
    their rates."""

    @property
    def nz(self) -> int:
        """The NLP's controls per interval: the free valves, then the actuators' rates."""
        return len(self.free) + len(self.actuators)

    @property
    def nv(self) -> int:
        """The free valves among the controls (the first nv)."""
        return len(self.free)

    def control_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) of each control: a valve's bounds, an actuator's +-rate."""
        return (np.array([c.lower for c in self.free] + [-a.rate for a in self.actuators]),
                np.array([c.upper for c in self.free] + [a.rate for a in self.actuators]))

    def fixed_controls(self, t: float, side: str = "right") -> np.ndarray:
        """The scheduled apertures at time t (the free entries are overwritten by z); at a jump
        of a ``hold`` table, ``side`` picks the value just before or from t on."""
        sc = self.scenario
        return np.array([s(t, side) for tk in sc.tanks
                         for s in (sc.valves[tk.name].blow, sc.valves[tk.name].vent)])

    def scheduled_z(self, t: float) -> np.ndarray:
        """The scheduled values of the free controls (the initial guess, scenario 1); a free
        actuator's rate 0: it holds its value at t = 0, where its state starts."""
        u = self.fixed_controls(t)
        return np.array([u[c.index] for c in self.free] + [0.0] * len(self.actuators))

    def index(self, name: str) -> int:
        """Position of the state ``name`` (``eta.z_n``) in the NLP's states."""
        try:
            return self.state_names.index(name)
        except ValueError:
            raise KeyError(f"the NLP has no state {name!r}") from None

    def offset_x0(self, roll: float = 0.0, depth: float = 0.0) -> np.ndarray:
        """The initial state (NLP states) with roll [rad] and depth [m] added: the start of a
        re-plan when the boat is not where the plan began."""
        x = np.array(self.x0, dtype=float)
        x[self.index(ROLL)] += roll
        x[self.index(DEPTH)] += depth
        return x

    def inputs(self, t: float) -> np.ndarray:
        return np.array([s(t) for s in self.model.inputs])

    path_fn: ca.Function = None
    """(x) -> the path-constrained quantities, in the order of ``path``."""


def free_controls(sc: Scenario, opt: Optimisation) -> list[FreeControl]:
    names = [t.name for t in sc.tanks]
    out = []
    for tank, kinds in opt.valves.items():
        i = names.index(tank)
        for k, kind in enumerate(("blow", "vent")):
            bounds = kinds.get(kind)
            if bounds is None or (kind == "vent" and opt.controls == "blow"):
                continue
            out.append(FreeControl(f"{tank}.{kind}", 2 * i + k, bounds[0], bounds[1]))
    return sorted(out, key=lambda c: c.index)


def what_solves(sc: Scenario) -> str:
    """What ``subopt check`` says of the optimisation: its free valves, or why it cannot be
    solved."""
    if not sc.is_free:
        return "simulation only (captive motion)"
    if not sc.optimisation.valves:
        return "simulation only (no optimisation section)"
    opt = sc.optimisation
    names = [c.name for c in free_controls(sc, opt)]
    out = f"optimisation of {len(names)} free valve(s) ({', '.join(names)})"
    if opt.actuators:
        out += (f" and {len(opt.actuators)} free actuator(s) ({', '.join(opt.actuators)}, "
                "rate-limited)")
    if opt.after_horizon == "constrain":
        out += ", to the stop depth (free final time)"
    rb = sc.optimisation.robust
    if rb is not None:
        names = [c.name for c in rb.cases]
        shown = "; ".join(names if len(names) <= 6 else names[:4] + [f"... {len(names) - 5} "
                                                                    "more", names[-1]])
        how = "case by case" if rb.decomposed else "in one NLP"
        out += (f", one plan for {len(rb.cases)} cases by their {rb.combine} ({shown}), "
                f"solved {how}")
    return out


def check_against_standard(sc: Scenario, standard, opt: Optimisation | None = None) -> list[str]:
    """What the scenario's own run says of its optimisation, before any solve: a horizon that
    outlasts the rise is refused (the NLP would carry the boat past the stop depth, where the
    model does not hold, and IPOPT wanders: 4110 iterations on a 60 s horizon against a 40.5 s
    rise); a stop depth the run never reaches is a warning (no time to the stop depth)."""
    opt = opt or sc.optimisation
    if (standard.status == "stopped" and opt.after_horizon == "simulate"
            and standard.t[-1] < opt.horizon and standard.reached_stop_depth):
        raise sc.error("optimisation.horizon_s",
                       f"the scenario's own run reaches the stop depth at {standard.t[-1]:.1f} s, "
                       f"before the end of the horizon: expected a horizon within the rise, got "
                       f"{opt.horizon:g}")
    if sc.stop.depth is not None and standard.status == "completed":
        return [str(sc.error("stop.depth_m", f"the scenario's own run does not reach "
                             f"{sc.stop.depth:g} m in {standard.t[-1]:g} s "
                             "(simulation.duration_s): no time to the stop depth to compare"))]
    return []


def require_free_controls(sc: Scenario, opt: Optimisation,
                          what: str | None = None) -> list[FreeControl]:
    """``free_controls``, refusing none: an NLP without controls is not a problem to solve
    (CasADi would fail on an empty bound constraint). ``what``: what chose the control set,
    for the message (the scenario's own ``controls`` unless given)."""
    free = free_controls(sc, opt)
    if free:
        return free
    if not opt.valves:
        raise ScenarioError("no optimisation section: expected one with at least one free valve "
                            "(optimisation.valves, e.g. MBT2: {blow: [0, 1]})", sc.source)
    if opt.controls == "blow":
        what = what or "controls 'blow'"
        raise ScenarioError(f"{what} holds the vents shut, and no blow valve is free: expected "
                            "a free blow valve", sc.source, key="optimisation.valves")
    raise ScenarioError("no valve is free: expected one with bounds [lower, upper]", sc.source,
                        key="optimisation.valves")


def shut_tanks(sc: Scenario, opt: Optimisation, free: list[FreeControl]) -> tuple[str, ...]:
    """The tanks the NLP models quasi-statically (``quasi_static_shut_tanks``): no valve free
    and both scheduled shut throughout, so they only follow the sea's pressure."""
    if not opt.quasi_static_shut_tanks:
        return ()
    free_tanks = {c.name.split(".")[0] for c in free}
    return tuple(t.name for t in sc.tanks if t.name not in free_tanks
                 and all(s_.is_constant and s_.values[0] == 0.0
                         for s_ in (sc.valves[t.name].blow, sc.valves[t.name].vent)))


#: Settings that shape the grid and its solve, not the problem: the grids of a continuation
#: differ in these only.
GRID_ONLY = ("intervals", "after_intervals", "tolerance")

#: The last problem built, with its scenario: the next grid of a continuation takes it
#: (``problem_for``) instead of building the same again (0.1 s).
_LAST: list = []


def problem_for(sc: Scenario, opt: Optimisation) -> Problem:
    """``build_problem``'s problem, the last one if it was built from this scenario and from
    settings that differ from these in the grid only (``GRID_ONLY``)."""
    if _LAST and _LAST[0] is sc and all(
            getattr(_LAST[1], f.name) == getattr(opt, f.name)
            for f in dataclasses.fields(opt) if f.name not in GRID_ONLY):
        return dataclasses.replace(_LAST[2], settings=opt)
    prob = build_problem(sc, opt)
    _LAST[:] = [sc, opt, prob]
    return prob


def build_problem(sc: Scenario, opt: Optimisation | None = None) -> Problem:
    opt = opt or sc.optimisation
    if not sc.is_free:
        raise ValueError("an optimal-control problem needs free motion")
    free = require_free_controls(sc, opt)
    qs = shut_tanks(sc, opt, free)
    model = build_model(sc, opt.smoothing, quasi_static=qs)
    n = model.n_dynamic
    x = ca.SX.sym("x", n)
    z = ca.SX.sym("z", len(free))
    uf = ca.SX.sym("u_fixed", model.u.numel())
    parts = [uf[i] for i in range(uf.numel())]
    for k, c in enumerate(free):
        parts[c.index] = z[k]
    u = ca.vertcat(*parts)
    xfull = ca.vertcat(x, ca.DM.zeros(model.x.numel() - n))   # accounting states: no feedback
    f_full = ca.Function("f_full", [model.x, model.u, model.w], [model.ode])
    xdot = f_full(xfull, u, model.w)[:n]
    air_used = ca.Function("air_used", [model.x], [model.outputs["air_used_kg"]])

    T, W = opt.horizon, opt.weights
    on = ca.SX.sym("tracking_on")
    depth, roll, pitch = (x[model.index(name)] for name in (DEPTH, ROLL, PITCH))
    roll_ms = (roll / DEG) ** 2 / T
    pitch_ms = on * ((pitch - opt.pitch_target) / DEG) ** 2 / T
    effort = ca.sumsqr(z) / max(len(free), 1) / T
    integrand = ca.vertcat(roll_ms, pitch_ms, effort)   # unweighted, in INTEGRAL_TERMS order
    air_t = air_used(xfull) / 1000.0
    terminal = W.final_depth * depth + W.air * air_t
    exprs = {"pitch": pitch, "roll": roll, "depth": depth}
    path = [PathConstraint(pl, exprs[pl.name]) for pl in path_table(opt)]

    # only the states the objective and the constraints see, directly or through the others'
    # dynamics, enter the NLP (the default rise: all but x_n, y_n and psi, which no force
    # depends on). The others are held at their initial values, exact since nothing depends on
    # them; the re-simulation computes them.
    outputs = [integrand, terminal, depth, air_t, *[pc.expr for pc in path]]
    need = observed_states(xdot, ca.vertcat(*outputs), x)
    xr = ca.SX.sym("x", len(need))
    x_at = [ca.SX(float(model.x0[i])) for i in range(n)]
    for r, j in enumerate(need):
        x_at[j] = xr[r]
    restrict = ca.Function("restrict", [x, z, uf, model.w, on], [xdot[need], *outputs])
    xdot, integrand, terminal, depth, air_t, *pexpr = restrict(ca.vertcat(*x_at), z, uf,
                                                                model.w, on)
    for pc, e in zip(path, pexpr):
        pc.expr = e
    x = xr
    acts = free_actuators(sc, opt, model)
    d = ca.SX.sym("delta", len(acts))
    r = ca.SX.sym("rate", len(acts))
    if acts:   # each free input of w is the state delta, its rate the control r
        xdot, integrand = ca.substitute([xdot, integrand], [model.w[a.input] for a in acts],
                                        [d[i] for i in range(len(acts))])
        travel = ca.DM([a.travel for a in acts])
        rate_max = ca.DM([a.rate_max for a in acts])
        integrand = ca.vertcat(integrand, ca.sumsqr(d / travel) / len(acts) / T,
                               ca.sumsqr(r / rate_max) / len(acts) / T)
        xdot = ca.vertcat(xdot, r)
    else:
        integrand = ca.vertcat(integrand, 0, 0)
    xa, za = ca.vertcat(x, d), ca.vertcat(z, r)
    f = ca.Function("f", [xa, za, uf, model.w], [xdot], ["x", "z", "u_fixed", "w"], ["xdot"])
    terms = {
        "final_depth": ca.Function("final_depth", [xa], [depth]),
        "air": ca.Function("air", [xa], [air_t]),
    }
    start = [float(model.inputs[a.input](0.0)) for a in acts]
    return Problem(
        scenario=sc, settings=opt, model=model, nx=len(need) + len(acts), free=free, f=f,
        stage_cost=ca.Function("l", [xa, za, on], [integrand]),
        terminal_cost=ca.Function("phi", [xa], [terminal]),
        path=path, x0=np.array([*model.x0[need], *start]),
        x_scale=np.array([*model.x_scale[need], *[a.travel for a in acts]]), terms=terms,
        x_lower=np.array([*model.x_lower[need], *[a.lower for a in acts]]),
        x_upper=np.array([*model.x_upper[need], *[a.upper for a in acts]]),
        state_names=[model.state_names[j] for j in need] + [a.name for a in acts],
        quasi_static=list(qs), actuators=acts,
        path_fn=ca.Function("path", [xa], [ca.vertcat(*[p.expr for p in path])]))


def free_actuators(sc: Scenario, opt: Optimisation, model: Model) -> list[FreeActuator]:
    """The actuators ``optimisation.actuators`` frees, in the model's input order."""
    out = []
    for name, (lo, hi, rate) in opt.actuators.items():
        _, travel, rate_max = sc.vessel.limits.of(name)
        out.append(FreeActuator(name, model.input_names.index(name), lo, hi, rate,
                                travel, rate_max))
    return sorted(out, key=lambda a: a.input)


def planned_scenario(sc: Scenario, prob: Problem, times: np.ndarray, D: np.ndarray) -> Scenario:
    """The scenario with each free actuator's schedule its plan: linear between the NLP's
    nodes ``times`` (D: one row per node, one column per actuator), held after the last, as
    the NLP's rate-controlled state moves. Without free actuators, the scenario itself."""
    if not prob.actuators:
        return sc
    plans = {a.name: Schedule(tuple(float(t) for t in times), tuple(float(v) for v in D[:, i]),
                              "linear") for i, a in enumerate(prob.actuators)}
    return dataclasses.replace(sc, actuators=dataclasses.replace(sc.actuators, **plans))


def problem_on(prob: Problem, sc: Scenario) -> Problem | None:
    """``sc``'s problem on ``prob``'s equations, where they are one set (``same_equations``:
    they differ only in what the model takes as inputs, its start and its schedules): ``sc``'s
    numbers (start, input schedules) and ``prob``'s functions, so nothing is built or compiled
    for it; None where the equations differ or ``sc``'s start lies outside ``prob``'s state
    bounds. How a sweep's cases share their worker's NLP and a robust plan's coefficient
    cases the nominal library."""
    if not same_equations(sc, prob.scenario) or prob.actuators:
        return None
    model = renumbered(prob.model, sc)
    need = [model.state_names.index(n) for n in prob.state_names]
    out = dataclasses.replace(prob, scenario=sc, model=model, x0=model.x0[need])
    inside = np.all(out.x0 >= prob.x_lower) and np.all(out.x0 <= prob.x_upper)
    return out if inside else None


def same_problem(a: Scenario, b: Scenario) -> bool:
    """Whether two scenarios pose one NLP up to its parameters: the same model equations
    (``model.same_equations``), valve schedules and optimisation settings, but for the free
    valves' bounds and the path constraints' limits, which a sweep's NLP takes as parameters
    (only which valves are free and which limits are set count)."""
    def structure(opt: Optimisation) -> Optimisation:
        free = {t: {k: b is not None for k, b in kinds.items()} for t, kinds in opt.valves.items()}
        limits = {k: getattr(opt, k) is not None
                  for k in ("pitch_max", "roll_max", "depth_min", "depth_max")}
        return dataclasses.replace(opt, valves=free, **limits)
    return (same_equations(a, b) and a.valves == b.valves
            and structure(a.optimisation) == structure(b.optimisation))


def observed_states(xdot: ca.SX, outputs: ca.SX, x: ca.SX) -> list[int]:
    """Positions in x of the states the outputs depend on, directly or through the dynamics
    of states they depend on (the closure over the structural Jacobian of xdot), in order."""
    A = np.array(ca.DM(ca.jacobian(xdot, x).sparsity(), 1)) != 0
    need = set(np.flatnonzero(np.array(ca.DM(ca.jacobian(outputs, x).sparsity(), 1)).any(0)))
    new = need
    while new:
        new = set(np.flatnonzero(A[sorted(new)].any(0))) - need
        need |= new
    return sorted(int(j) for j in need)


@dataclass
class ControlSchedule:
    """Piecewise-constant free controls on a grid, the schedule elsewhere: a callable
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
        k = interval_at(self.t_grid, t, side)
        if k is not None:
            for i, c in enumerate(p.free):
                u[c.index] = self.Z[k, i]
        return u


def interval_at(t_grid: np.ndarray, t: float, side: str = "right") -> int | None:
    """The control interval of ``t_grid`` that holds time t (at a node, the one from t on if
    ``side`` is right, the one up to t if left), or None outside the grid."""
    inside = t_grid[0] <= t < t_grid[-1] if side == "right" else t_grid[0] < t <= t_grid[-1]
    if not inside:
        return None
    k = int(np.searchsorted(t_grid, t, side="right" if side == "right" else "left")) - 1
    return min(max(k, 0), len(t_grid) - 2)
