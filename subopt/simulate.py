"""Forward simulation of a scenario with a stiff integrator (CVODES, BDF).

The flood ports make the tank pressure relax in milliseconds (Jacobian eigenvalues of
-1e3..-1e4 1/s at the start of a blow, ~-4 1/s later): explicit Runge-Kutta on coarse steps
diverges, so the integrator is CVODES's variable-order BDF with Newton iterations on the exact
(CasADi) Jacobian.

Time is cut into segments at every output sample and every schedule breakpoint. On a segment
[a, b] the controls and inputs vary linearly from their value just after a to their value just
before b, which reproduces both ``linear`` and ``hold`` tables exactly. One integrator serves
every segment: it integrates over normalised time s in [0, 1] with the segment's length as a
parameter, on the state scaled to order one.
"""
from __future__ import annotations

import difflib
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from . import interrupt, writers
from .errors import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK
from .model import STATE_COLUMNS, Model, build_model, renumbered, same_equations
from .progress import QUIET, Reporter
from .scenario.settings import Fault, Scenario


@dataclass
class SimulationResult(writers.Saveable):
    """A simulated run: samples of states, controls, inputs and outputs against time."""

    scenario: Scenario
    model: Model
    t: np.ndarray
    x: np.ndarray
    """States, one row per sample (SI units, unscaled)."""
    u: np.ndarray
    """Valve apertures, one row per sample."""
    w: np.ndarray
    """Exogenous inputs, one row per sample."""
    y: dict[str, np.ndarray]
    """Outputs by name (the model's algebraic quantities)."""
    status: str = "completed"
    """``completed`` (ran to the end), ``stopped`` (a stop event), ``failed`` or ``interrupted``."""
    message: str = ""
    stats: dict = field(default_factory=dict)


    @property
    def reached_stop_depth(self) -> bool:
        """Whether the run ended at its stop depth (``stop.depth_m``), not at another stop
        event (a recovery's lost boat) or at its duration."""
        depth = self.scenario.stop.depth
        return (self.status == "stopped" and depth is not None
                and float(self["depth_m"][-1]) <= depth + 1e-6)

    @property
    def exit_code(self) -> int:
        """0 for a run that ended normally (its duration or a stop event), 1 for a failed one,
        130 for an interrupted one (``errors``)."""
        if self.status == "interrupted":
            return EXIT_INTERRUPTED
        return EXIT_OK if self.status in ("completed", "stopped") else EXIT_FAILED

    def states_at(self, names: list[str], t) -> np.ndarray:
        """The states ``names`` interpolated linearly at times t: one row per time. An input's
        name (``stern_planes``) gives its samples: an NLP whose actuator is free holds it as
        a state."""
        m = self.model
        if not any(n in m.input_names and n not in m.state_names for n in names):
            return interp_columns(self.t, self.x, [m.index(n) for n in names], t)
        cols = [self.w[:, m.input_names.index(n)] if n in m.input_names else self.x[:, m.index(n)]
                for n in names]
        return interp_columns(self.t, np.column_stack(cols), list(range(len(names))), t)

    def __getitem__(self, name: str) -> np.ndarray:
        """A column by the name trajectory.csv gives it (``roll_deg``, ``MBT3.blow``,
        ``MBT3.tank_air_kg``), or another output of the model (``MBT3.port_depth_m``): one set
        of names, in the columns' units. The hull's states are reached by their columns
        (``eta.phi`` is ``roll_deg``)."""
        m = self.model
        if name in self.y:
            return self.y[name]
        if name in m.control_names:
            return self.u[:, m.control_names.index(name)]
        if name in m.state_names and name not in STATE_COLUMNS:
            return self.x[:, m.index(name)]
        if name in STATE_COLUMNS:
            raise KeyError(f"{name!r} is a model state; its column is "
                           f"{STATE_COLUMNS[name][0]!r}")
        names = self.columns()
        close = difflib.get_close_matches(name, names, n=3, cutoff=0.5)
        hint = f" (did you mean {' or '.join(map(repr, close))}?)" if close else ""
        raise KeyError(f"no column {name!r}{hint}; the columns are: {', '.join(names)}")

    def columns(self) -> list[str]:
        """Every name ``result[name]`` takes: the outputs (trajectory.csv's columns among them),
        the valve apertures and the tanks' states."""
        m = self.model
        return list(self.y) + list(m.control_names) + [
            n for n in m.state_names if n not in STATE_COLUMNS and n not in self.y]


@dataclass(frozen=True)
class Trajectory:
    """States against time, by name: what one solve hands the next as its initial guess (an
    NLP's iterate at its nodes and collocation points, ``Nlp.trajectory``)."""

    t: np.ndarray
    x: np.ndarray
    """One row per time, one column per name."""
    names: list[str]

    def states_at(self, names: list[str], t) -> np.ndarray:
        """The states ``names`` interpolated linearly at times t: one row per time."""
        return interp_columns(self.t, self.x, [self.names.index(n) for n in names], t)


def interp_columns(t_src: np.ndarray, x_src: np.ndarray, columns: list[int], t) -> np.ndarray:
    t = np.atleast_1d(t)
    return np.array([np.interp(t, t_src, x_src[:, i]) for i in columns]).reshape(
        len(columns), len(t)).T


def time_grid(duration: float, step: float, breakpoints) -> np.ndarray:
    n = int(np.floor(duration / step + 1e-9))
    ts = set(np.round(np.arange(n + 1) * step, 9)) | {round(duration, 9)}
    ts |= {round(b, 9) for b in breakpoints if 0 < b < duration}
    return np.array(sorted(ts))


#: Output samples one integrator call covers where the controls stay linear (no breakpoint
#: inside): CVODES keeps its steps across them instead of starting afresh at each sample, 5x
#: faster on the standard rise (0.72 s against 0.14 s for 37 s of rise).
CHUNK = 10


#: Integrators built, by model equations (the SX object itself), scale and tolerances: a
#: model ``renumbered`` for another case shares its equations, and its integrators (35 ms a
#: simulation). The newest few are kept, each holding its equations so that their id stays
#: theirs.
_INTEGRATORS: dict = {}
_KEEP = 8


def segment_integrator(model: Model, rtol: float, atol: float, outputs: int = 1) -> ca.Function:
    """``make_segment_integrator``, built once per model equations, scale and tolerances."""
    key = (id(model.ode), model.x_scale.tobytes(), rtol, atol, outputs)
    hit = _INTEGRATORS.pop(key, None)
    if hit is None:
        hit = (model.ode, make_segment_integrator(model, rtol, atol, outputs))
    _INTEGRATORS[key] = hit   # the newest last
    while len(_INTEGRATORS) > _KEEP:
        _INTEGRATORS.pop(next(iter(_INTEGRATORS)))
    return hit[1]


def make_segment_integrator(model: Model, rtol: float, atol: float,
                            outputs: int = 1) -> ca.Function:
    """CVODES over normalised time s in [0, 1]; p = [u_a, u_b, w_a, w_b, length]; the states at
    ``outputs`` equally spaced times (s = 1/outputs, ..., 1)."""
    nu, nw = model.u.numel(), model.w.numel()
    xs = ca.SX.sym("xs", model.x.numel())
    ua, ub = ca.SX.sym("ua", nu), ca.SX.sym("ub", nu)
    wa, wb = ca.SX.sym("wa", nw), ca.SX.sym("wb", nw)
    length, s = ca.SX.sym("length"), ca.SX.sym("s")
    scale = ca.DM(model.x_scale)
    f = ca.Function("f", [model.x, model.u, model.w], [model.ode])
    rhs = length * f(xs * scale, ua + s * (ub - ua), wa + s * (wb - wa)) / scale
    dae = {"x": xs, "p": ca.vertcat(ua, ub, wa, wb, length), "t": s, "ode": rhs}
    opts = {"abstol": atol, "reltol": rtol, "max_num_steps": 200000, "linear_solver": "csparse"}
    grid = 1.0 if outputs == 1 else [k / outputs for k in range(1, outputs + 1)]
    return ca.integrator("segment" if outputs == 1 else "chunk", "cvodes", dae, 0.0, grid, opts)


def simulate(scenario: Scenario, model: Model | None = None, controls=None, *,
             report: Reporter = QUIET, label: str = "simulation") -> SimulationResult:
    """Simulate the scenario forward in time.

    ``controls`` optionally replaces the scenario's valve schedules: a callable
    (t, side) -> aperture vector (the optimiser's re-simulation uses it). ``report``: a live
    line of the simulated time (``progress.Reporter``), named ``label``.
    """
    sim = Simulator(scenario, model)
    sim.advance(controls, scenario.simulation.duration, report=report, label=label)
    return sim.result()


def model_like(run: SimulationResult, sc: Scenario) -> Model | None:
    """``run``'s model renumbered for ``sc`` where they are one set of equations (they differ
    in valve and actuator schedules, the start or the coefficients the model takes as inputs:
    ``model.same_equations``), else None (``simulate`` builds ``sc``'s): no second build of
    the equations, and ``run``'s integrators with them (``segment_integrator``)."""
    sc0, m = run.scenario, run.model
    if not (sc0.is_free and not m.quasi_static and same_equations(sc0, sc)):
        return None
    model = renumbered(m, sc)
    return model if len(model.inputs) == len(m.input_names) else None   # no disturbances


def scheduled_controls(scenario: Scenario):
    """The scenario's own valve schedules as a callable (t, side) -> apertures, with their
    breakpoints."""
    schedules = [(scenario.valves[t.name].blow, scenario.valves[t.name].vent)
                 for t in scenario.tanks]

    def controls(t: float, side: str = "right") -> np.ndarray:
        return np.array([s(t, side) for pair in schedules for s in pair])
    controls.breakpoints = tuple(b for pair in schedules for s in pair for b in s.breakpoints)
    return controls


class Faulted:
    """Commanded apertures as the valves deliver them: a failed valve, from its failure on,
    is shut, open or stuck (``Fault.aperture``); a callable (t, side) -> u for ``simulate``."""

    def __init__(self, commanded, faults: tuple[Fault, ...], control_names: list[str],
                 held: dict[str, float]):
        self.commanded, self.faults, self.held = commanded, faults, held
        self.index = {f.control: control_names.index(f.control) for f in faults}

    @property
    def breakpoints(self):
        return tuple(getattr(self.commanded, "breakpoints", ())) + tuple(f.at for f in self.faults)

    def __call__(self, t: float, side: str = "right") -> np.ndarray:
        u = np.array(self.commanded(t, side), dtype=float)
        for f in self.faults:
            failed = t >= f.at if side == "right" else t > f.at
            if failed:
                i = self.index[f.control]
                u[i] = f.aperture(u[i], self.held.get(f.control, u[i]))
        return u


def with_faults(commanded, faults: tuple[Fault, ...], control_names: list[str]) -> Faulted:
    """A fixed time table of commands (a plan, the schedules) as faulted valves deliver it: a
    stuck valve holds what the table commands when it fails."""
    held = {}
    for f in faults:
        if f.fails == "stuck":
            held[f.control] = float(commanded(f.at, "right")[control_names.index(f.control)])
    return Faulted(commanded, faults, control_names, held)


class Simulator:
    """The scenario's model integrated piece by piece (``advance``), each piece with its own
    controls: one run for ``simulate``, one control interval at a time for a closed loop's
    plant. The samples are the output step's grid from t = 0, plus every breakpoint."""

    def __init__(self, scenario: Scenario, model: Model | None = None):
        self.scenario, self.model = scenario, model or build_model(scenario)
        set_, model = scenario.simulation, self.model
        self._integ = segment_integrator(model, set_.relative_tolerance,
                                         set_.absolute_tolerance)
        self._chunk = segment_integrator(model, set_.relative_tolerance,
                                         set_.absolute_tolerance, CHUNK)
        self._events = [(name, ca.Function(name, [model.x, model.w], [g]))
                        for name, g in model.events.items()]
        self._input_breaks = [b for s in model.inputs for b in s.breakpoints]
        self.xs = model.x0 / model.x_scale
        self.T, self.X, self.U, self.W = [], [], [], []
        self.status, self.message, self.n_steps, self.wall_s = "completed", "", 0, 0.0

    @property
    def t(self) -> float:
        return self.T[-1] if self.T else 0.0

    @property
    def x(self) -> np.ndarray:
        """The current state (SI units)."""
        return self.xs * self.model.x_scale

    @property
    def running(self) -> bool:
        """Neither stopped by an event nor failed nor interrupted."""
        return self.status == "completed"

    def inputs(self, t: float, side: str = "right") -> np.ndarray:
        return np.array([s(t, side) for s in self.model.inputs])

    def resume(self) -> None:
        """After an interruption, let ``advance`` go on from where it stopped."""
        if self.status == "interrupted":
            self.status, self.message = "completed", ""

    def advance(self, controls, until: float, *, report: Reporter = QUIET,
                label: str = "simulation") -> str:
        """Integrate from the current time to ``until`` (at most the run's duration) with
        ``controls`` (a callable (t, side) -> apertures, with optional ``breakpoints``; None:
        the scenario's schedules), unless the run has ended; returns the status."""
        if controls is None:
            controls = scheduled_controls(self.scenario)
        until = min(until, self.scenario.simulation.duration)
        if not self.running or until <= self.t + 1e-12:
            return self.status
        breaks = list(getattr(controls, "breakpoints", ())) + self._input_breaks
        grid = time_grid(self.scenario.simulation.duration, self.scenario.simulation.output_step,
                         breaks)
        a = self.t
        grid = np.array([a] + [g for g in grid if a + 1e-9 < g < until - 1e-9] + [until])
        if not self.T:
            self.T, self.X = [a], [self.x]
            self.U, self.W = [controls(a)], [self.inputs(a)]
        t0 = time.perf_counter()
        report.start(label)
        with interrupt.handle_signals():   # a signal stops the loop between two segments
            *_, status, message, n_steps = _march(
                (self._integ, self._chunk), {round(b, 9) for b in breaks}, self._events, grid,
                controls, self.inputs, self.model.x_scale, self.xs, self.T, self.X, self.U,
                self.W, report)
        self.wall_s += time.perf_counter() - t0
        self.xs = self.X[-1] / self.model.x_scale
        self.status, self.message = status, message
        self.n_steps += n_steps
        report.end(f"{status} at t = {self.t:.1f} s")
        return status

    def result(self) -> SimulationResult:
        return _result(self.scenario, self.model, self.scenario.simulation, self.T, self.X,
                       self.U, self.W, self.status, self.message, self.n_steps, self.wall_s)


def _run(grid, i: int, breaks: set) -> int:
    """How many segments from grid[i] on one call covers: CHUNK equal ones with no breakpoint
    inside (the controls linear across them), else 1."""
    if i + CHUNK >= len(grid):
        return 1
    h = grid[i + 1] - grid[i]
    if any(abs(grid[i + j + 1] - grid[i + j] - h) > 1e-9 for j in range(CHUNK)):
        return 1
    return 1 if any(grid[i + j] in breaks for j in range(1, CHUNK)) else CHUNK


def _march(integrators, breaks, events, grid, controls, inputs, scale, xs, T, X, U, W, report):
    """Integrate up to the end of the grid, a stop event, a failure or an interruption: a chunk
    of CHUNK samples at a time where the controls stay linear, else one segment; a stop event
    is located in the segment where it happens."""
    integ, chunk = integrators
    status, message, n_steps, i, n = "completed", "", 0, 0, len(grid) - 1
    while i < n:
        k = _run(grid, i, breaks)
        a, b = grid[i], grid[i + k]
        ua, ub = controls(a, "right"), controls(b, "left")
        wa, wb = inputs(a, "right"), inputs(b, "left")
        if interrupt.requested():
            status, message = "interrupted", f"interrupted ({interrupt.requested()}) at t = {a:.3f} s"
            break
        try:
            states = _step(chunk if k > 1 else integ, xs, ua, ub, wa, wb, b - a).reshape(len(xs), k)
        except RuntimeError as exc:
            status, message = "failed", f"integrator failed between t = {a:.3f} s and {b:.3f} s: " \
                                        f"{str(exc).splitlines()[-1][:200]}"
            break
        report.update(f"t = {b:.1f} of {grid[-1]:g} s")
        hit, t_prev, u_prev, w_prev = None, a, ua, wa
        for j in range(k):
            t_j = grid[i + j + 1]
            u_j, w_j = (ub, wb) if j == k - 1 else (controls(t_j, "left"), inputs(t_j, "left"))
            xb = states[:, j]
            n_steps += 1
            for name, g in events:
                if float(g(xb * scale, w_j)) <= 0.0 < float(g(xs * scale, w_prev)):
                    hit = name
            if hit is not None:
                g = dict(events)[hit]
                theta, xb = _locate(integ, g, xs, u_prev, u_j, w_prev, w_j, t_j - t_prev, scale)
                t_j = t_prev + theta * (t_j - t_prev)
                u_j, w_j = u_prev + theta * (u_j - u_prev), w_prev + theta * (w_j - w_prev)
                status, message = "stopped", f"stop event '{hit}' at t = {t_j:.3f} s"
            xs = xb
            T.append(t_j), X.append(xs * scale), U.append(u_j), W.append(w_j)
            if hit is not None:
                break
            t_prev, u_prev, w_prev = t_j, u_j, w_j
        if hit is not None:
            break
        i += k
    return T, X, U, W, status, message, n_steps


def _result(scenario, model, set_, T, X, U, W, status, message, n_steps, wall):
    t_arr, x_arr, u_arr, w_arr = map(np.array, (T, X, U, W))
    yf = model.output_function().map(len(t_arr))
    y_all = np.array(yf(x_arr.T, u_arr.T, w_arr.T)).reshape(len(model.outputs), len(t_arr))
    y = {name: y_all[i] for i, name in enumerate(model.outputs)}
    stats = {"integrator": "cvodes (BDF)", "relative_tolerance": set_.relative_tolerance,
             "absolute_tolerance": set_.absolute_tolerance, "segments": n_steps,
             "wall_time_s": wall}
    return SimulationResult(scenario, model, t_arr, x_arr, u_arr, w_arr, y, status, message, stats)


def _step(integ, xs, ua, ub, wa, wb, length):
    p = np.concatenate([ua, ub, wa, wb, [length]])
    out = np.array(integ(x0=xs, p=p)["xf"]).ravel()
    if not np.all(np.isfinite(out)):
        raise RuntimeError("the state became NaN or infinite")
    return out


def _locate(integ, g, xs, ua, ub, wa, wb, length, scale, iters: int = 30):
    """Fraction theta of the segment where the event function g crosses 0 (Illinois method)."""
    def value(theta):
        ut, wt = ua + theta * (ub - ua), wa + theta * (wb - wa)
        x = _step(integ, xs, ua, ut, wa, wt, theta * length)
        return float(g(x * scale, wt)), x
    lo, glo = 0.0, float(g(xs * scale, wa))
    hi, (ghi, xhi) = 1.0, value(1.0)
    side = 0
    for _ in range(iters):
        theta = (lo * ghi - hi * glo) / (ghi - glo)
        gt, xt = value(theta)
        if abs(gt) < 1e-9 or (hi - lo) * length < 1e-6:
            return theta, xt
        if gt > 0:
            lo, glo = theta, gt
            if side == -1:
                ghi *= 0.5
            side = -1
        else:
            hi, ghi, xhi = theta, gt, xt
            if side == 1:
                glo *= 0.5
            side = 1
    return hi, xhi
