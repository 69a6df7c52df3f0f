"""The optimal-control problem, defined once and independent of any transcription.

Font et al. (2011), eq. (15): minimise J(u) = Phi(x(t_f)) + int_0^t_f F(t, x) dt subject to
the state law A(x) x' = f(t, x, u), x(0) = x_0 and 0 <= s_i, v_i <= 1, x(t) in Omega. Here:

* the controls z are the free valve apertures (a subset of u, the blow and vent of each
  tank); the other valves follow their schedules;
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
from ..model import Model, build_model
from ..physics import tanks as tk
from ..physics import vessel
from ..scenario.settings import Optimisation, Scenario

DEG = units.RAD_PER_DEG
#: Integral terms of the objective, in the order of Problem.stage_cost's output.
INTEGRAL_TERMS = ("roll", "pitch_tracking", "effort")
# indices of the free hull's states in the model's dynamic states (physics/vessel.py order);
# ``Problem.at`` gives their positions in the NLP's states
I_DEPTH, I_ROLL, I_PITCH = 2, 3, 4


@dataclass(frozen=True)
class FreeControl:
    name: str          # e.g. "MBT2.blow"
    index: int         # index in the model's control vector u
    lower: float
    upper: float


@dataclass
class PathConstraint:
    name: str
    expr: ca.SX        # function of x (dynamic states)
    lower: float
    upper: float
    scale: float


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
    state_index: np.ndarray = None
    """Indices, in the model's dynamic states, of the NLP's states."""
    quasi_static: list = field(default_factory=list)
    """Tanks modelled in equilibrium (no states) in the NLP."""
    terms: dict[str, ca.Function] = field(default_factory=dict)
    """The terminal terms alone, for reporting: name -> function of x_T."""

    @property
    def nz(self) -> int:
        return len(self.free)

    @property
    def state_names(self) -> list[str]:
        """Names of the NLP's states (the model's dynamic states kept in the NLP)."""
        return [self.model.state_names[j] for j in self.state_index]

    def fixed_controls(self, t: float, side: str = "right") -> np.ndarray:
        """The scheduled apertures at time t (the free entries are overwritten by z); at a jump
        of a ``hold`` table, ``side`` picks the value just before or from t on."""
        sc = self.scenario
        return np.array([s(t, side) for tk in sc.tanks
                         for s in (sc.valves[tk.name].blow, sc.valves[tk.name].vent)])

    def scheduled_z(self, t: float) -> np.ndarray:
        """The scheduled values of the free controls (the initial guess, scenario 1)."""
        u = self.fixed_controls(t)
        return np.array([u[c.index] for c in self.free])

    def at(self, i_model: int) -> int:
        """Position in the NLP's states of the model's dynamic state ``i_model`` (I_DEPTH...)."""
        return int(np.flatnonzero(self.state_index == i_model)[0])

    def offset_x0(self, roll: float = 0.0, depth: float = 0.0) -> np.ndarray:
        """The initial state (NLP states) with roll [rad] and depth [m] added: the start of a
        re-plan when the boat is not where the plan began."""
        x = np.array(self.x0, dtype=float)
        x[self.at(I_ROLL)] += roll
        x[self.at(I_DEPTH)] += depth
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


def build_problem(sc: Scenario, opt: Optimisation | None = None) -> Problem:
    opt = opt or sc.optimisation
    if not sc.is_free:
        raise ValueError("an optimal-control problem needs free motion")
    model = build_model(sc, opt.smoothing)
    n = model.n_dynamic
    free = require_free_controls(sc, opt)
    # shut tanks: valves not free and scheduled shut throughout -> quasi-static in the NLP
    free_tanks = {c.name.split(".")[0] for c in free}
    qs = [i for i, t in enumerate(sc.tanks) if opt.quasi_static_shut_tanks
          and t.name not in free_tanks
          and all(s_.is_constant and s_.values[0] == 0.0
                  for s_ in (sc.valves[t.name].blow, sc.valves[t.name].vent))]
    keep = [i for i in range(n) if not (i >= 12 and (i - 12) // 3 in qs)]
    x = ca.SX.sym("x", len(keep))
    full = [None] * n
    for j, i in enumerate(keep):
        full[i] = x[j]
    ports, _ = vessel.port_and_vent_depths(dataclasses.replace(sc.vessel, tanks=sc.tanks), x[0:6])
    for i in qs:
        t = sc.tanks[i]
        m_f0, m_b0 = model.x0[12 + 3 * i], model.x0[13 + 3 * i]
        full[12 + 3 * i] = ca.SX(m_f0)
        full[13 + 3 * i] = ca.SX(m_b0)
        full[14 + 3 * i] = tk.quasi_static_pressure(t, sc.environment, m_b0, ports[i])
    x_dyn = ca.vertcat(*full)
    z = ca.SX.sym("z", len(free))
    uf = ca.SX.sym("u_fixed", model.u.numel())
    parts = [uf[i] for i in range(uf.numel())]
    for k, c in enumerate(free):
        parts[c.index] = z[k]
    u = ca.vertcat(*parts)
    f_full = ca.Function("f_full", [model.x, model.u, model.w], [model.ode])
    xfull = ca.vertcat(x_dyn, ca.DM.zeros(model.x.numel() - n))
    xdot = f_full(xfull, u, model.w)[keep]

    T, W = opt.horizon, opt.weights
    on = ca.SX.sym("tracking_on")
    roll_ms = (x_dyn[I_ROLL] / DEG) ** 2 / T
    pitch_ms = on * ((x_dyn[I_PITCH] - opt.pitch_target) / DEG) ** 2 / T
    effort = ca.sumsqr(z) / max(len(free), 1) / T
    integrand = ca.vertcat(roll_ms, pitch_ms, effort)   # unweighted, in INTEGRAL_TERMS order
    m_f = ca.vertcat(*[x_dyn[12 + 3 * i] for i in range(len(sc.tanks))])
    air_t = (sum(t.bottle_initial_mass for t in sc.tanks) - ca.sum1(m_f)) / 1000.0
    terminal = W.final_depth * x_dyn[I_DEPTH] + W.air * air_t
    path = []
    if opt.pitch_max is not None:
        path.append(PathConstraint("pitch", x_dyn[I_PITCH], -np.inf, opt.pitch_max, DEG))
    if opt.roll_max is not None:
        path.append(PathConstraint("roll", x_dyn[I_ROLL], -opt.roll_max, opt.roll_max, DEG))
    if opt.depth_min is not None:
        path.append(PathConstraint("depth", x_dyn[I_DEPTH], opt.depth_min, np.inf, 1.0))

    # only the states the objective and the constraints see, directly or through the others'
    # dynamics, enter the NLP (the default rise: all but x_n, y_n and psi, which no force
    # depends on). The others are held at their initial values, exact since nothing depends on
    # them; the re-simulation computes them.
    outputs = [integrand, terminal, x_dyn[I_DEPTH], air_t, *[pc.expr for pc in path]]
    need = observed_states(xdot, ca.vertcat(*outputs), x)
    xr = ca.SX.sym("x", len(need))
    x_at = [ca.SX(float(model.x0[i])) for i in keep]
    for r, j in enumerate(need):
        x_at[j] = xr[r]
    restrict = ca.Function("restrict", [x, z, uf, model.w, on], [xdot[need], *outputs])
    xdot, integrand, terminal, depth, air_t, *pexpr = restrict(ca.vertcat(*x_at), z, uf,
                                                                model.w, on)
    for pc, e in zip(path, pexpr):
        pc.expr = e
    x, keep = xr, [keep[j] for j in need]
    f = ca.Function("f", [x, z, uf, model.w], [xdot], ["x", "z", "u_fixed", "w"], ["xdot"])
    terms = {
        "final_depth": ca.Function("final_depth", [x], [depth]),
        "air": ca.Function("air", [x], [air_t]),
    }
    prob = Problem(
        scenario=sc, settings=opt, model=model, nx=len(keep), free=free, f=f,
        stage_cost=ca.Function("l", [x, z, on], [integrand]),
        terminal_cost=ca.Function("phi", [x], [terminal]),
        path=path, x0=model.x0[keep], x_scale=model.x_scale[keep], terms=terms,
        x_lower=model.x_lower[keep], x_upper=model.x_upper[keep], state_index=np.array(keep),
        quasi_static=[sc.tanks[i].name for i in qs],
        path_fn=ca.Function("path", [x], [ca.vertcat(*[p.expr for p in path])]))
    return prob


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
