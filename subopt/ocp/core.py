"""The optimal-control core: a small NLP, and the one place that speaks to CasADi's ``Opti``.

A ``Core`` holds decision variables (declared stage by stage by the transcriptions),
parameters by name (``core.parameters["x0"] = x``), constraints with their scales, soft
constraints (an exact L1 penalty on a non-negative slack), an objective, and a solver. Its
public start is ``start(primal, dual)``; ``solve(report, max_iterations)`` returns an
``Iterate`` (the answer, converged or not), and ``answer(it)`` its primal and dual vectors,
the start of the next solve of the same NLP. Everything above (the phases of ``nlp.py``, the
moving window of ``window.py``, the robust cases of ``robust.py``, the closed loop, the
sweeps) declares and reads through this interface, so that a structure-exploiting solver or
a decomposition can take the NLP's place behind it (docs/solving.md, *The core*).
"""
from __future__ import annotations

import os
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .. import interrupt
from .status import map_status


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


class _WithoutInterruptNoise:
    """sys.stderr for the solver call, less CasADi's own warnings of an interruption (its
    ``KeyboardInterruptException``, then an empty one): a Ctrl-C is reported once, as
    subopt's status. CasADi writes a log line in pieces, so its lines are held until whole;
    everything else (the live progress line) passes at once."""

    START = "CasADi - "

    def __init__(self, stream):
        self._stream, self._held = stream, ""

    def write(self, text: str) -> int:
        if not (self._held or text.startswith(self.START)):
            return self._stream.write(text)
        self._held += text
        while "\n" in self._held:
            line, _, self._held = self._held.partition("\n")
            noise = "KeyboardInterruptException" in line or (
                'WARNING("")' in line and interrupt.requested())
            if not noise:
                self._stream.write(line + "\n")
        return len(text)

    def release(self) -> None:
        if self._held:
            self._stream.write(self._held)
            self._held = ""

    def __getattr__(self, name):
        return getattr(self._stream, name)


@contextmanager
def _quiet_interruption():
    saved = sys.stderr
    sys.stderr = quiet = _WithoutInterruptNoise(saved)
    try:
        yield
    finally:
        quiet.release()
        sys.stderr = saved


@dataclass(frozen=True)
class SoftRow:
    """A soft constraint: ``value <= upper + slack`` (or ``>= lower - slack``), slack >= 0,
    its penalty ``weight * slack / unit`` in the objective (an exact L1 penalty: a weight
    above the constraint's multiplier gives the hard constraint's answer whenever that one
    exists)."""

    name: str
    time_s: float
    slack: ca.MX
    unit: float
    """One unit of the constraint in SI (1 deg of pitch in rad): violations are reported in it."""


@dataclass(frozen=True)
class SoftViolation:
    """How far a soft constraint is passed in an answer, in its unit."""

    amount: float
    """The largest violation (0: met everywhere)."""
    time_s: float | None = None
    """When it is largest (None: met everywhere)."""
    first_s: float | None = None
    """The first point where it is passed by more than the tolerance (None: nowhere)."""


class Parameters:
    """The NLP's parameters by name: ``parameters["x0"] = value`` sets one,
    ``parameters["x0"]`` is its symbol, ``parameters.value("x0")`` its value."""

    def __init__(self, opti: ca.Opti):
        self._opti, self._symbols = opti, {}

    def declare(self, name: str, symbol: ca.MX) -> ca.MX:
        if name in self._symbols:
            raise KeyError(f"parameter {name!r} is declared already")
        self._symbols[name] = symbol
        return symbol

    def __getitem__(self, name: str) -> ca.MX:
        return self._symbols[name]

    def __setitem__(self, name: str, value) -> None:
        self._opti.set_value(self._symbols[name], value)

    def update(self, values: dict) -> None:
        """Set each of ``values`` (name -> value), as a dict's ``update`` does."""
        for name, value in values.items():
            self[name] = value

    def __contains__(self, name: str) -> bool:
        return name in self._symbols

    def __iter__(self):
        return iter(self._symbols)

    def value(self, name: str) -> np.ndarray:
        return np.array(self._opti.value(self._symbols[name]), dtype=float)


@dataclass(frozen=True)
class Symbols:
    """The NLP as expressions, for a method that forms its own subproblems (the real-time
    iteration's QP): decision vector, parameters, objective, constraints and their bounds,
    and the scales the solver sees."""

    x: ca.MX
    p: ca.MX
    f: ca.MX
    g: ca.MX
    lbg: ca.MX
    ubg: ca.MX
    x_scale: ca.DM
    g_scale: ca.DM


class Core:
    """A small NLP: variables, named parameters, scaled and soft constraints, an objective and
    its solver, solved from a primal-dual start."""

    def __init__(self):
        self._opti = ca.Opti()
        self.parameters = Parameters(self._opti)
        self.soft: list[SoftRow] = []
        self.objective = None
        self._callback = None

    # -- declaring ------------------------------------------------------------------------
    def variable(self, rows: int = 1, cols: int = 1) -> ca.MX:
        return self._opti.variable(rows, cols)

    def parameter(self, name: str, rows: int = 1, cols: int = 1) -> ca.MX:
        return self.parameters.declare(name, self._opti.parameter(rows, cols))

    def constrain(self, relation, scale=None) -> None:
        """A constraint (``x == y``, ``e <= c``), with its scale (what the solver divides its
        residual by) if given."""
        if scale is None:
            self._opti.subject_to(relation)
        else:
            self._opti.subject_to(relation, scale)

    def bound(self, lower, expr, upper) -> None:
        """lower <= expr <= upper (a simple bound where expr is a variable)."""
        self._opti.subject_to(self._opti.bounded(lower, expr, upper))

    def soft_bound(self, name: str, time_s: float, up, down, lower: float, upper: float,
                   unit: float) -> None:
        """``up <= upper`` and ``down >= lower`` (the same value, or a relaxed one each side;
        an infinite limit is no constraint), softened by one non-negative slack in SI whose
        penalty enters the objective at ``minimize``; ``unit`` (one unit of the constraint in
        SI) scales its rows and its slack."""
        s = self.variable()
        self.bound(0.0, s, np.inf)
        if np.isfinite(upper):
            self.constrain(up - s <= upper, unit)
        if np.isfinite(lower):
            self.constrain(down + s >= lower, unit)
        self.scale(s, unit)
        self.soft.append(SoftRow(name, float(time_s), s, unit))

    def minimize(self, objective, soft_weight: float = 0.0) -> None:
        """The objective; the soft constraints' L1 penalty (``soft_weight`` per unit of
        violation at each point) is added to it."""
        self.objective = objective
        penalty = sum(r.slack / r.unit for r in self.soft)
        self._opti.minimize(objective + soft_weight * penalty if self.soft else objective)

    def scale(self, variable, scale) -> None:
        """The variable's magnitude: the solver sees variable / scale."""
        self._opti.set_linear_scale(variable, scale)

    def guess(self, variable, value) -> None:
        """The initial value of one variable (a cold start, or part of a warm one)."""
        self._opti.set_initial(variable, value)

    def at_guess(self, expr) -> np.ndarray:
        """An expression's value at the current initial guess."""
        return np.array(self._opti.debug.value(expr, self._opti.initial()), dtype=float)

    @property
    def opti(self) -> ca.Opti:
        """The Opti problem behind the core, for probes of the solver's own internals
        (``studies/``: IPOPT's KKT functions); subopt's own code speaks to the core only."""
        return self._opti

    # -- the decision vector ---------------------------------------------------------------
    @property
    def x(self) -> ca.MX:
        """The decision vector, every variable in their declaration order."""
        return self._opti.x

    @property
    def shape(self) -> tuple[int, int]:
        """(variables, constraints): two NLPs of one shape take each other's answers."""
        return self._opti.nx, self._opti.ng

    def start(self, primal=None, dual=None) -> None:
        """The next solve's start: the decision vector and the constraints' multipliers
        (None: keep what is set)."""
        if primal is not None:
            self._opti.set_initial(self._opti.x, primal)
        if dual is not None:
            self._opti.set_initial(self._opti.lam_g, dual)

    def answer(self, it: "Iterate") -> tuple[np.ndarray, np.ndarray]:
        """An iterate's primal and dual vectors: ``start``'s arguments."""
        return (np.array(it.value(self._opti.x), dtype=float).ravel(),
                np.array(it.value(self._opti.lam_g), dtype=float).ravel())

    def guess_vector(self) -> np.ndarray:
        """The current initial guess as the decision vector."""
        return self.at_guess(self._opti.x).ravel()

    def value_at(self, expr, primal: np.ndarray) -> np.ndarray:
        """An expression's value at the decision vector ``primal`` (which becomes the guess)."""
        self._opti.set_initial(self._opti.x, primal)
        return self.at_guess(expr)

    def positions(self, exprs: list) -> np.ndarray:
        """Positions in the decision vector of the variables ``exprs`` (in their order)."""
        d = np.array(ca.DM(ca.jacobian(ca.vec(ca.horzcat(*exprs)), self._opti.x).sparsity(), 1))
        return np.argmax(d, axis=1)

    def parameter_positions(self, name: str) -> np.ndarray:
        """Positions of a named parameter's entries in the parameter vector of ``symbols``."""
        d = np.array(ca.DM(ca.jacobian(self._opti.p, self.parameters[name]).sparsity(), 1))
        return np.argmax(d, axis=0)

    def parameter_vector(self) -> np.ndarray:
        """Every parameter's value, in the order of ``symbols().p``."""
        return np.array(self._opti.value(self._opti.p), dtype=float).ravel()

    def symbols(self) -> Symbols:
        o = self._opti
        return Symbols(o.x, o.p, o.f, o.g, o.lbg, o.ubg, ca.DM(o.advanced.x_linear_scale),
                       ca.DM(o.advanced.g_linear_scale))

    def soft_violations(self, it: "Iterate", tolerance: float = 1e-6) -> dict[str, "SoftViolation"]:
        """Each soft constraint's violation at the iterate, in its unit (name ->
        ``SoftViolation``): the largest and when, and the first point past ``tolerance``."""
        if not self.soft:
            return {}
        s = np.array(it.value(ca.vertcat(*[r.slack for r in self.soft])), dtype=float).ravel()
        out: dict[str, SoftViolation] = {r.name: SoftViolation(0.0) for r in self.soft}
        for r, v in sorted(zip(self.soft, s), key=lambda p: p[0].time_s):
            amount = max(float(v), 0.0) / r.unit if np.isfinite(v) else np.inf
            was = out[r.name]
            first = was.first_s if was.first_s is not None or amount <= tolerance else r.time_s
            largest = (amount, r.time_s) if amount > was.amount else (was.amount, was.time_s)
            out[r.name] = SoftViolation(*largest, first)
        return out

    # -- solving --------------------------------------------------------------------------
    def use_solver(self, options: tuple, callback: bool) -> None:
        """nlpsol's plugin and options (``("ipopt", common, ipopt)``), with IPOPT's iteration
        callback if asked (live progress, the history, ``build``)."""
        if callback:
            if self._callback is None:
                self._callback = _IterationCallback(self._opti)
            options[1].update(self._callback.options)
        self._opti.solver(*options)

    @property
    def solver_built(self) -> bool:
        return not self._opti.advanced.solver_dirty()

    def build(self) -> None:
        """Build the solver now, not at the next solve. Opti builds it lazily, at the first
        solve after a change of options (the NLP's derivative graphs: 0.45 s at N = 100), and
        has no call to build it alone; so IPOPT is started from the current guess and stopped
        at its first iterate by the iteration callback, its own output silenced: its
        'stopping as requested' is not a failure. Without the callback (FATROP) the build
        stays lazy."""
        if self._callback is None:
            return
        self._callback.armed = True
        try:
            with silenced_stdout():
                self._opti.solve_limited()
        except RuntimeError:   # User_Requested_Stop, as meant (or a start it cannot evaluate)
            pass
        finally:
            self._callback.armed = False

    def solve(self, report=None, max_iterations: int | None = None) -> "Iterate":
        """One solver call from the current start; progress to ``report`` (IPOPT)."""
        cb = self._callback
        if cb is not None:
            cb.begin(report, self._opti)
        try:
            return Iterate(self._opti, max_iterations)
        finally:
            if cb is not None:
                cb.report = None

    @property
    def last_objective(self) -> float | None:
        """The objective of the last iteration the callback saw (None without one)."""
        return None if self._callback is None else self._callback.objective


class PointIterate:
    """An NLP's values at a given decision vector, read as a solver's ``Iterate`` is: a
    trajectory read from a closed loop's answer, or the answer of a solve that is not the
    NLP's own solver's (``decomposed.py``)."""

    def __init__(self, core: "Core", y: np.ndarray, status: str = "", iterations: int = 0,
                 wall_s: float = 0.0, message: str = ""):
        self.core, self.y, self.status = core, y, status
        self.iterations, self.wall_s = iterations, wall_s
        self.stats = {"return_status": message, "iter_count": iterations}
        self.error, self.retried = "", None

    def value(self, expr):
        return self.core.value_at(expr, self.y)

    @property
    def derivative_s(self) -> float:
        return 0.0

    def record(self, name: str) -> dict:
        return {"pass": name, "status": self.status, "solver_status": self.stats["return_status"],
                "iterations": self.iterations, "wall_s": self.wall_s, "derivative_s": 0.0}


def one_entry_rows(J) -> tuple[list, list, np.ndarray]:
    """The rows of a constraint Jacobian with one entry (each bounds one variable: the
    simple bounds, the path limits on a state), the others (the equations), and the variable
    each one-entry row bounds, in their order."""
    per_row = np.diff(np.array(J.sparsity().T.colind()))
    single = np.flatnonzero(per_row == 1).tolist()
    trip = ca.DM(J.sparsity(), 1)[single, :].sparsity().get_triplet()
    return single, np.flatnonzero(per_row != 1).tolist(), np.array(trip[1])[np.argsort(trip[0])]


def step_bounds(lo: np.ndarray, hi: np.ndarray, coef: np.ndarray, cols: np.ndarray,
                n: int) -> tuple[np.ndarray, np.ndarray]:
    """Each of n variables' step bounds from its one-entry rows: a row's room lo <= coef *
    step <= hi (a negative coefficient swaps them); infinite where no row bounds it."""
    a, b = lo / coef, hi / coef
    a, b = np.minimum(a, b), np.maximum(a, b)
    lbx, ubx = np.full(n, -np.inf), np.full(n, np.inf)
    np.maximum.at(lbx, cols, a)
    np.minimum.at(ubx, cols, b)
    return lbx, ubx


class Iterate:
    """The solver's answer, converged or not: values of the last iterate, the stats and the
    wall time of the call."""

    def __init__(self, opti: ca.Opti, max_iterations: int | None = None):
        self.error = ""
        self.retried = None   # a re-plan run again cold: the warm attempt's status
        t = time.perf_counter()
        try:
            # how IPOPT hears of a Ctrl-C
            with interrupt.handle_signals(raising=True), _quiet_interruption():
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
        self.status = ("interrupted" if interrupt.requested()
                       else map_status(self.stats, max_iterations))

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


class _IterationCallback(ca.Callback):
    """IPOPT's iteration callback, every iteration: while ``armed`` it stops the solver at its
    first iterate (how ``Core.build`` makes Opti build the solver without solving); otherwise
    it counts the iterations and gives the live progress line its objective and constraint
    violation (``progress.Reporter``). Being called every iteration also makes CasADi keep the
    whole history in the solver's statistics (obj, inf_pr, inf_du, mu), which summary.json
    records; about 0.1 ms an iteration at N = 100."""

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
