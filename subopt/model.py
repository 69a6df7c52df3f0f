"""The scenario's dynamic model as CasADi SX: x' = f(x, u, w).

* x: the states (per tank m_F, m_B, p_B; for a free hull also position, attitude, velocities),
  followed by "accounting" states that only integrate flows for the records (cumulative vented
  and blown-through air, water volume out). They never feed back into the dynamics.
* u: the valve apertures, (blow, vent) of each tank in order: the optimiser's controls.
* w: exogenous inputs given by schedules (captive depth; later planes, rudder, shaft speed).

Everything here is symbolic and SI; ``simulate.py`` integrates it, the OCP transcribes it.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from . import units
from .physics import flooding as fl
from .physics import hydrodynamics, kinematics
from .physics import tanks as tk
from .physics import vessel
from .scenario.settings import Scenario, Schedule

#: Per-tank output columns (besides the states), with the TankFlows field each comes from.
TANK_OUTPUTS = {
    "bottle_pressure_pa": "bottle_pressure",
    "bottle_temperature_K": "bottle_temperature",
    "air_volume_m3": "air_volume",
    "water_expelled_kg": "water_expelled",
    "port_dp_pa": "port_dp",
    "water_outflow_m3_s": "water_outflow",
    "blow_flow_kg_s": "blow_flow",
    "vent_flow_kg_s": "vent_flow",
    "blowthrough_flow_kg_s": "blowthrough_flow",
}
#: Accounting states per tank: name -> TankFlows field integrated.
TANK_ACCOUNTS = {
    "vented_air_kg": "vent_flow",
    "blowthrough_air_kg": "blowthrough_flow",
    "water_out_m3": "water_outflow",
}


@dataclass
class Model:
    """A dynamic model ready to integrate or transcribe. Its states, controls and outputs are
    reached by name (``index``, ``tank_slice``, ``outputs``), never by position."""

    x: ca.SX
    u: ca.SX
    w: ca.SX
    ode: ca.SX
    x0: np.ndarray
    x_scale: np.ndarray
    state_names: list[str]
    control_names: list[str]
    input_names: list[str]
    inputs: list[Schedule]
    """Schedules of the exogenous inputs w, one per entry of ``input_names``."""
    outputs: dict[str, ca.SX] = field(default_factory=dict)
    n_dynamic: int = 0
    """The first n_dynamic states are the dynamics; the rest are accounting states."""
    events: dict[str, ca.SX] = field(default_factory=dict)
    """Stop events: functions of (x, w), positive while the run goes on; it stops at 0."""
    vessel_columns: tuple[str, ...] = ()
    """Vessel columns of trajectory.csv (free motion), ahead of the tank columns."""
    x_lower: np.ndarray | None = None
    """Physical lower bounds of the dynamic states (where the model is defined), for the NLP."""
    x_upper: np.ndarray | None = None
    quasi_static: tuple[str, ...] = ()
    """Tanks in equilibrium with the sea (``build_model(quasi_static=...)``): no states."""

    def without_equations(self) -> "Model":
        """The model's names, scales and bounds without its expressions: what a run sent from
        one process to another needs to be read by name (CasADi's SX expressions do not
        pickle)."""
        return dataclasses.replace(self, x=None, u=None, w=None, ode=None, outputs={},
                                   events={})

    def index(self, name: str) -> int:
        """Position of the state ``name`` (``eta.z_n``, ``MBT3.tank_air_kg``) in x."""
        try:
            return self.state_names.index(name)
        except ValueError:
            raise KeyError(f"no state {name!r} in this model") from None

    def tank_slice(self, tank: str) -> slice:
        """The positions of one tank's states (``physics.tanks.STATE_NAMES``) in x."""
        i = self.index(f"{tank}.{tk.STATE_NAMES[0]}")
        return slice(i, i + len(tk.STATE_NAMES))

    def output_function(self) -> ca.Function:
        names = list(self.outputs)
        return ca.Function("outputs", [self.x, self.u, self.w],
                           [ca.vertcat(*[self.outputs[n] for n in names])], ["x", "u", "w"], ["y"])


def tank_state_expressions(sc: Scenario, x_tanks: ca.SX, quasi_static: tuple[str, ...],
                           x0_tanks: list, port_depths: list, air=None,
                           vertical=1.0) -> list[list]:
    """Each tank's (m_F, m_B, p_B), in the order of ``sc.tanks``: its three states, taken in
    turn from ``x_tanks``; or, for a tank named in ``quasi_static`` (its valves stay shut), its
    initial air masses and the pressure of equilibrium with the sea at its flood port
    (``tanks.quasi_static_pressure``). ``air``: the quasi-static tanks' air masses as inputs
    (``QUASI_STATIC_AIR``), in their order, instead of numbers; ``vertical``: the hull's
    cos(phi) cos(theta) (``tanks.head``)."""
    out, k, n, q = [], 0, len(tk.STATE_NAMES), 0
    for i, t in enumerate(sc.tanks):
        if t.name in quasi_static:
            m_f0, m_b0 = x0_tanks[n * i], x0_tanks[n * i + 1]
            if air is not None:
                m_b0, q = air[q], q + 1
            out.append([ca.SX(m_f0), ca.SX(m_b0),
                        tk.quasi_static_pressure(t, sc.environment, m_b0, port_depths[i],
                                                 vertical)])
        else:
            out.append([x_tanks[k + j] for j in range(n)])
            k += n
    return out


def add_tanks(sc: Scenario, x_tanks: list[list], u: ca.SX, port_depths: list, vent_depths: list,
              sm: tk.Smoothing, vertical=1.0):
    """Tank equations of every tank, from each tank's (m_F, m_B, p_B): returns (derivatives
    per tank, accounting rates, outputs, flows)."""
    ders, accounts, outputs, flows = [], [], {}, []
    for i, t in enumerate(sc.tanks):
        fl = tk.tank_flows(t, sc.environment, sm, x_tanks[i], u[2 * i:2 * i + 2],
                           port_depths[i], vent_depths[i], vertical)
        flows.append(fl)
        ders.append(fl.derivative)
        accounts += [getattr(fl, f) for f in TANK_ACCOUNTS.values()]
        for col, f in TANK_OUTPUTS.items():
            outputs[f"{t.name}.{col}"] = getattr(fl, f)
        outputs[f"{t.name}.port_depth_m"] = port_depths[i]
    # the air taken from all bottles: the objective's air term and the runs' metrics
    outputs["air_used_kg"] = (sum(t.bottle_initial_mass for t in sc.tanks)
                              - ca.sum1(ca.vertcat(*[xt[0] for xt in x_tanks])))
    return ders, accounts, outputs, flows


def _dynamic(sc: Scenario, quasi_static: tuple[str, ...], per_tank: list) -> list:
    """The entries of per-tank lists for the tanks that keep their states, flattened."""
    return [v for t, vals in zip(sc.tanks, per_tank) if t.name not in quasi_static for v in vals]


def _per_tank(flat: list, n: int) -> list[list]:
    return [flat[n * i:n * i + n] for i in range(len(flat) // n)]


def tank_names(sc: Scenario, quasi_static: tuple[str, ...] = ()) -> tuple[list, list, list]:
    """(state names of the tanks that keep their states, accounting names, control names)."""
    states = [f"{t.name}.{s}" for t in sc.tanks if t.name not in quasi_static
              for s in tk.STATE_NAMES]
    accounts = [f"{t.name}.{a}" for t in sc.tanks for a in TANK_ACCOUNTS]
    controls = [f"{t.name}.{c}" for t in sc.tanks for c in ("blow", "vent")]
    return states, accounts, controls


def tank_bounds(sc: Scenario, x0: list, scale: list) -> tuple[list, list]:
    """Where the tank equations are defined: air masses positive, pressures between a tenth
    of an atmosphere and the bottle's; the bottle never gains air. Per tank, from its
    (m_F, m_B, p_B) initial values and scales."""
    lo, hi = [], []
    for t, (m_f0, m_b0, _), s in zip(sc.tanks, _per_tank(x0, 3), _per_tank(scale, 3)):
        m_full = s[1]
        lo.append([0.0, 1e-6 * m_full, 1e4])
        hi.append([1.001 * m_f0, m_f0 + m_b0 + 10 * m_full, 1.01 * t.bottle_pressure])
    return lo, hi


def tank_initial_states(sc: Scenario, port_depths, vertical: float = 1.0) -> tuple[list, list, list]:
    """(x0, scale, accounting scale) of all tanks, each in equilibrium at its port depth (the
    hull's cos(phi) cos(theta): ``vertical``)."""
    x0, scale, acc = [], [], []
    for t, d in zip(sc.tanks, port_depths):
        x0 += tk.initial_state(t, sc.environment, float(d), vertical)
        s = tk.state_scale(t, sc.environment, float(d))
        scale += s
        acc += [s[1], s[1], t.volume]
    return x0, scale, acc


#: Per-compartment output columns (besides its state), with the FloodingFlows field of each.
FLOODING_OUTPUTS = {"air_pressure_pa": "air_pressure", "breach_dp_pa": "breach_dp",
                    "inflow_m3_s": "inflow"}


def flooding_names(sc: Scenario) -> tuple[list, list]:
    """(state names, input names) of the flooded compartments, in ``sc.floodings``' order."""
    return ([f"{c.name}.{fl.STATE_NAME}" for c in sc.floodings],
            [f"{c.name}.{fl.OPEN_INPUT}" for c in sc.floodings])


def flooding_schedules(sc: Scenario) -> list[Schedule]:
    """Each breach's open area: 0 before its time, its area from it (a step the integrator
    stops at)."""
    return [Schedule((0.0, c.at), (0.0, c.breach_area), "hold") if c.at > 0
            else Schedule.constant(c.breach_area) for c in sc.floodings]


def add_floodings(sc: Scenario, water: list, areas: list, breach_depths: list,
                  sm: tk.Smoothing, vertical=1.0) -> tuple[list, dict]:
    """The compartments' equations (``physics.flooding``): (derivatives, outputs)."""
    ders, outputs = [], {}
    for c, vw, a, d in zip(sc.floodings, water, areas, breach_depths):
        f = fl.flooding_flows(c, sc.environment, sm, vw, d, a, vertical)
        ders.append(f.derivative)
        for col, name in FLOODING_OUTPUTS.items():
            outputs[f"{c.name}.{col}"] = getattr(f, name)
        outputs[f"{c.name}.breach_depth_m"] = d
    return ders, outputs


def flooding_bounds(sc: Scenario) -> tuple[list, list, list]:
    """(lower, upper, scale) of the flood water [m^3]: the compartment's volume bounds it (its
    trapped air keeps it below), a little below zero where the smooth flow starts."""
    return ([-1e-3 * c.volume for c in sc.floodings],
            [(1.0 - 1e-6) * c.volume for c in sc.floodings], [c.volume for c in sc.floodings])


def _check_quasi_static(sc: Scenario, quasi_static) -> tuple[str, ...]:
    names = [t.name for t in sc.tanks]
    unknown = [q for q in quasi_static if q not in names]
    if unknown:
        raise ValueError(f"quasi-static tanks {unknown} are not tanks of the scenario ({names})")
    return tuple(quasi_static)


def build_captive_model(sc: Scenario, smoothing: tk.Smoothing | None = None,
                        quasi_static: tuple[str, ...] = ()) -> Model:
    """The hull held at a depth (a test rig): tank equations only, depth as an input.

    Flood ports and vents sit at the hull's depth plus their body z (no pitch or roll).
    """
    sm = smoothing if smoothing is not None else sc.smoothing
    qs = _check_quasi_static(sc, quasi_static)
    states, acc_names, controls = tank_names(sc, qs)
    flood_states, flood_inputs = flooding_names(sc)
    n, nt, nf = len(sc.tanks), len(states), len(flood_states)
    x = ca.SX.sym("x", nt + nf + len(acc_names))
    u = ca.SX.sym("u", 2 * n)
    w = ca.SX.sym("w", 1 + nf)
    depth = w[0]
    ports = [depth + t.port_position[2] for t in sc.tanks]
    vents = [depth + t.vent_outlet_position[2] for t in sc.tanks]
    d0 = sc.motion.depth(0.0)
    x0, scale, acc_scale = tank_initial_states(sc, [d0 + t.port_position[2] for t in sc.tanks])
    xt = tank_state_expressions(sc, x[:nt], qs, x0, ports)
    ders, accounts, outputs, _ = add_tanks(sc, xt, u, ports, vents, sm)
    f_ders, f_out = add_floodings(sc, [x[nt + i] for i in range(nf)],
                                  [w[1 + i] for i in range(nf)],
                                  [depth + c.breach_position[2] for c in sc.floodings], sm)
    outputs.update(f_out)
    outputs["depth_m"] = depth
    _, _, f_scale = flooding_bounds(sc)
    return Model(
        x=x, u=u, w=w, ode=ca.vertcat(*_dynamic(sc, qs, ders), *f_ders, *accounts),
        x0=np.array(_dynamic(sc, qs, _per_tank(x0, 3)) + [0.0] * (nf + len(acc_names))),
        x_scale=np.array(_dynamic(sc, qs, _per_tank(scale, 3)) + f_scale + acc_scale),
        state_names=states + flood_states + acc_names, control_names=controls,
        input_names=["depth_m"] + flood_inputs, inputs=[sc.motion.depth] + flooding_schedules(sc),
        outputs=outputs, n_dynamic=nt + nf, quasi_static=qs)


#: Vessel columns of trajectory.csv, ahead of the tank columns (a published format).
VESSEL_COLUMNS = ("x_m", "y_m", "depth_m", "roll_deg", "pitch_deg", "yaw_deg", "u_mps", "v_mps",
                  "w_mps", "p_degps", "q_degps", "r_degps", "mass_kg", "stern_planes_deg",
                  "bow_planes_deg", "rudder_deg", "propeller_rpm")

#: The published column of each hull state (trajectory.csv) and the factor from the state's SI
#: unit to the column's: users meet one set of names, in degrees where angles are shown.
_DEG = units.rad_to_deg(1.0)
STATE_COLUMNS = {
    "eta.x_n": ("x_m", 1.0), "eta.y_n": ("y_m", 1.0), "eta.z_n": ("depth_m", 1.0),
    "eta.phi": ("roll_deg", _DEG), "eta.theta": ("pitch_deg", _DEG), "eta.psi": ("yaw_deg", _DEG),
    "nu.u": ("u_mps", 1.0), "nu.v": ("v_mps", 1.0), "nu.w": ("w_mps", 1.0),
    "nu.p": ("p_degps", _DEG), "nu.q": ("q_degps", _DEG), "nu.r": ("r_degps", _DEG),
}


def column_of(state: str) -> tuple[str, float]:
    """(column name, factor from the state's SI unit to the column's): a hull state's
    published column, or a tank state itself (its name is its column: ``MBT3.tank_air_kg``)."""
    return STATE_COLUMNS.get(state, (state, 1.0))


#: Nominal magnitudes of eta (m, m, m, rad, rad, rad) and nu (m/s, rad/s), for scaling.
ETA_SCALE = (10.0, 10.0, 10.0, 0.1, 0.1, 0.1)
NU_SCALE = (1.0, 0.1, 0.1, 0.01, 0.01, 0.01)
#: Where the hull's equations are meant to be used: depth -200 to 2000 m, roll and pitch
#: within +-1.4 rad (the Euler angles' singularity is at pi/2), speeds a fast boat's.
ETA_BOUNDS = ((-np.inf, -np.inf, -200.0, -1.4, -1.4, -np.inf),
              (np.inf, np.inf, 2000.0, 1.4, 1.4, np.inf))
NU_BOUNDS = ((-10.0, -20.0, -20.0, -2.0, -2.0, -2.0), (40.0, 20.0, 20.0, 2.0, 2.0, 2.0))


#: The disturbance inputs of a plant's model (``build_free_model(disturbances=...)``): the
#: ``Disturbance`` field of each, and where it enters tau_ext = (X, Y, Z, K, M, N).
DISTURBANCE_INPUTS = {"heave_force_N": ("heave_force", 2), "roll_moment_Nm": ("roll_moment", 3),
                      "pitch_moment_Nm": ("pitch_moment", 4)}


def disturbance_schedules(disturbances) -> list[Schedule]:
    """One ``hold`` schedule per entry of DISTURBANCE_INPUTS: the sum of the disturbances
    acting at each time."""
    ts = sorted({0.0} | {b for d in disturbances for b in (d.start, d.end) if np.isfinite(b)})
    out = []
    for name, (attr, _) in DISTURBANCE_INPUTS.items():
        vals = [sum(getattr(d, attr) for d in disturbances if d.start <= t < d.end) for t in ts]
        out.append(Schedule(tuple(ts), tuple(vals), "hold") if len(ts) > 1
                   else Schedule.constant(vals[0]))
    return out


#: The force coefficients a model may take as inputs (``Scenario.model_parameters``).
FORCE_COEFFICIENTS = hydrodynamics.FORCE_COEFFICIENTS
#: The input name of a coefficient taken as an input (``Scenario.model_parameters``).
COEFFICIENT_INPUT = "coefficient."
#: In ``Scenario.model_parameters``: the quasi-static tanks' air masses [kg] as inputs, at
#: their initial values, so that the model does not depend on the initial depth.
QUASI_STATIC_AIR = "quasi_static_air"


def with_symbolic_coefficients(v, names: tuple[str, ...], symbols: ca.SX):
    """The vessel with the force coefficients ``names`` replaced by ``symbols``: the model's
    equations then hold them as inputs, whatever their values."""
    if not names:
        return v
    unknown = sorted(set(names) - hydrodynamics.FORCE_COEFFICIENTS)
    if unknown:
        raise ValueError(f"not force coefficients (added-mass terms stay numeric): {unknown}")
    coeffs = dict(v.hydro.coefficients)
    coeffs.update({c: symbols[i] for i, c in enumerate(names)})
    return dataclasses.replace(v, hydro=dataclasses.replace(v.hydro, coefficients=coeffs))


def build_free_model(sc: Scenario, smoothing: tk.Smoothing | None = None,
                     quasi_static: tuple[str, ...] = (), disturbances: tuple = ()) -> Model:
    """The 6-DOF hull coupled with its tanks (Font et al. 2011, eq. 14). Tanks named in
    ``quasi_static`` (their valves stay shut) have no states: they are in equilibrium with
    the sea at their flood ports (docs/model.md, *Quasi-static shut tanks*). ``disturbances``
    (a closed loop's plant): external force and moments, as inputs after the actuators."""
    sm = smoothing if smoothing is not None else sc.smoothing
    qs = _check_quasi_static(sc, quasi_static)
    v, tanks = sc.vessel, sc.tanks
    states, acc_names, controls = tank_names(sc, qs)
    flood_states, flood_inputs = flooding_names(sc)
    nf = len(flood_states)
    n_hull = len(vessel.ETA_NAMES) + len(vessel.NU_NAMES)
    x = ca.SX.sym("x", n_hull + len(states) + nf + len(acc_names))
    u = ca.SX.sym("u", 2 * len(tanks))
    n_dist = len(DISTURBANCE_INPUTS) if disturbances else 0
    n_act = len(vessel.ACTUATOR_NAMES)
    coefficients, air_in = _parameter_inputs(sc, qs)
    w = ca.SX.sym("w", n_act + n_dist + len(coefficients) + len(air_in) + nf)
    v = with_symbolic_coefficients(v, coefficients, w[n_act + n_dist:n_act + n_dist
                                                      + len(coefficients)])
    air = [w[n_act + n_dist + len(coefficients) + i] for i in range(len(air_in))]
    areas = [w[w.numel() - nf + i] for i in range(nf)]
    eta, nu = x[0:6], x[6:12]
    external = _external_forces(w, n_act) if n_dist else None
    ports, vents = vessel.port_and_vent_depths(tanks, eta)
    vertical = vessel.tank_verticality(eta)

    eta0, nu0, (x0, scale, acc_scale) = _initial(sc)
    xt = tank_state_expressions(sc, x[n_hull:n_hull + len(states)], qs, x0, ports,
                                air if air_in else None, vertical)
    ders, accounts, outputs, flows = add_tanks(sc, xt, u, ports, vents, sm, vertical)
    flood = [x[n_hull + len(states) + i] for i in range(nf)]
    breaches = [kinematics.point_depth(eta[2], eta[3], eta[4], c.breach_position)
                for c in sc.floodings]
    f_ders, f_out = add_floodings(sc, flood, areas, breaches, sm, vertical)
    outputs.update(f_out)
    water = [t.volume - f.air_volume for t, f in zip(tanks, flows)] + flood
    # the flood water weighs and moves the centre of gravity as a tank's does (physics.mass)
    eta_dot, nu_dot, m, r_g = vessel.equations_of_motion(v, sc.environment,
                                                         tanks + sc.floodings, eta, nu, w,
                                                         water, external=external)

    outputs.update(_hull_outputs(eta, nu, m, r_g, w))
    lo, hi = tank_bounds(sc, x0, scale)
    f_lo, f_hi, f_scale = flooding_bounds(sc)
    return Model(
        x_lower=np.array([*ETA_BOUNDS[0], *NU_BOUNDS[0], *_dynamic(sc, qs, lo), *f_lo]),
        x_upper=np.array([*ETA_BOUNDS[1], *NU_BOUNDS[1], *_dynamic(sc, qs, hi), *f_hi]),
        x=x, u=u, w=w,
        ode=ca.vertcat(*eta_dot, nu_dot, *_dynamic(sc, qs, ders), *f_ders, *accounts),
        x0=_initial_vector(sc, qs, eta0, nu0, x0, nf + len(acc_names)),
        x_scale=np.array([*ETA_SCALE, *NU_SCALE, *_dynamic(sc, qs, _per_tank(scale, 3)),
                          *f_scale, *acc_scale]),
        state_names=[f"eta.{s}" for s in vessel.ETA_NAMES] + [f"nu.{s}" for s in vessel.NU_NAMES]
        + states + flood_states + acc_names,
        control_names=controls,
        input_names=list(vessel.ACTUATOR_NAMES) + (list(DISTURBANCE_INPUTS) if n_dist else [])
        + [f"{COEFFICIENT_INPUT}{c}" for c in coefficients]
        + [f"{name}.tank_air_kg" for name in air_in] + flood_inputs,
        inputs=_input_schedules(sc, disturbances, coefficients, air_in, x0),
        outputs=outputs, n_dynamic=n_hull + len(states) + nf,
        events=_stop_events(sc, eta), vessel_columns=VESSEL_COLUMNS, quasi_static=qs)


def _external_forces(w: ca.SX, first: int) -> ca.SX:
    """tau_ext = (X, Y, Z, K, M, N) from the disturbance inputs, which start at ``first``."""
    parts = [ca.SX(0)] * 6
    for k, (_, j) in enumerate(DISTURBANCE_INPUTS.values()):
        parts[j] = w[first + k]
    return ca.vertcat(*parts)


def _hull_outputs(eta, nu, m, r_g, w) -> dict:
    """The hull's columns of trajectory.csv, in their units, and its mass properties."""
    deg = units.rad_to_deg
    return {
        "x_m": eta[0], "y_m": eta[1], "depth_m": eta[2], "roll_deg": deg(eta[3]),
        "pitch_deg": deg(eta[4]), "yaw_deg": deg(eta[5]), "u_mps": nu[0], "v_mps": nu[1],
        "w_mps": nu[2], "p_degps": deg(nu[3]), "q_degps": deg(nu[4]), "r_degps": deg(nu[5]),
        "mass_kg": m, "cg_x_m": r_g[0], "cg_y_m": r_g[1], "cg_z_m": r_g[2],
        "stern_planes_deg": deg(w[0]), "bow_planes_deg": deg(w[1]), "rudder_deg": deg(w[2]),
        "propeller_rpm": units.rev_per_s_to_rpm(w[3]),
    }


def _stop_events(sc: Scenario, eta) -> dict:
    """The stop depth's event, and a recovery's lost boat's (nothing after it means anything)."""
    events = {}
    if sc.stop.depth is not None:
        events["depth_reached"] = eta[2] - sc.stop.depth
    if sc.recovery is not None:
        events.update(lost_events(sc.recovery.depth_max, eta))
    return events


#: A recovery's run ends as lost this far past its collapse depth (beyond it the hull has
#: collapsed; below it a breach floods the compartment full and the integrator crawls) ...
LOST_DEPTH_FACTOR = 1.1
#: ... or at this pitch either way [rad] (80 deg: where the Euler angles' equations are meant to
#: be used, ETA_BOUNDS).
LOST_PITCH = 1.4


def lost_events(depth_max: float, eta) -> dict:
    """The stop events of a boat lost in a recovery: far past its collapse depth, or standing
    on its end."""
    return {"lost_below_collapse_depth": LOST_DEPTH_FACTOR * depth_max - eta[2],
            "lost_standing_on_end": LOST_PITCH - ca.fabs(eta[4])}


def _parameter_inputs(sc: Scenario, qs: tuple[str, ...]) -> tuple[tuple[str, ...], list[str]]:
    """The coefficients and the quasi-static tanks whose air the model takes as inputs."""
    coefficients = tuple(c for c in sc.model_parameters if c != QUASI_STATIC_AIR)
    air_in = [t.name for t in sc.tanks if t.name in qs] \
        if QUASI_STATIC_AIR in sc.model_parameters else []
    return coefficients, air_in


def _initial(sc: Scenario):
    """(eta0, nu0, (tank x0, scale, accounting scale)) of a free run: at rest in its tanks,
    at the initial depth, attitude and speed."""
    mo = sc.motion
    eta0 = [0.0, 0.0, mo.depth, mo.roll, mo.pitch, mo.heading]
    nu0 = [mo.speed, 0.0, 0.0, 0.0, 0.0, 0.0]
    port0, _ = vessel.port_and_vent_depths(sc.tanks, eta0)
    return eta0, nu0, tank_initial_states(sc, port0, float(vessel.tank_verticality(eta0)))


def _initial_vector(sc: Scenario, qs, eta0, nu0, x0_tanks, n_acc: int) -> np.ndarray:
    return np.array(eta0 + nu0 + _dynamic(sc, qs, _per_tank(x0_tanks, 3)) + [0.0] * n_acc)


def _input_schedules(sc: Scenario, disturbances, coefficients, air_in, x0_tanks) -> list:
    """The schedules of w: actuators, disturbances, coefficients and shut tanks' air."""
    return (sc.actuators.as_list() + (disturbance_schedules(disturbances) if disturbances else [])
            + [Schedule.constant(float(sc.vessel.hydro.coefficients.get(c, 0.0)))
               for c in coefficients]
            + [Schedule.constant(float(x0_tanks[3 * i + 1])) for i, t in enumerate(sc.tanks)
               if t.name in air_in] + flooding_schedules(sc))


def renumbered(model: Model, sc: Scenario, disturbances: tuple = ()) -> Model:
    """The free model of another scenario with the same equations (``same_equations``): its
    initial state and input schedules, the equations, scales and bounds ``model``'s. For a
    sweep's cases, that differ only in what the model takes as inputs, without building it."""
    qs = model.quasi_static
    coefficients, air_in = _parameter_inputs(sc, qs)
    eta0, nu0, (x0, _, _) = _initial(sc)
    n_zero = model.x.numel() - len(_initial_vector(sc, qs, eta0, nu0, x0, 0))
    return dataclasses.replace(   # the zeros: the flood water and the accounting states
        model, x0=_initial_vector(sc, qs, eta0, nu0, x0, n_zero),
        inputs=_input_schedules(sc, disturbances, coefficients, air_in, x0))


def same_equations(a: Scenario, b: Scenario) -> bool:
    """Whether two scenarios' free models are one set of equations: they differ at most in the
    initial state, the actuators' schedules, the coefficients the model takes as inputs
    (``model_parameters``, the same in both) and what the model does not read (the valve
    schedules, the optimisation, the closed loop, the run's settings), so that ``renumbered``
    gives one from the other's. Whether they pose one NLP: ``ocp.problem.same_problem``."""
    if a.model_parameters != b.model_parameters or not (a.is_free and b.is_free):
        return False
    if QUASI_STATIC_AIR not in a.model_parameters and a.motion != b.motion:
        return False   # the start sets the shut tanks' air, a number in the equations

    def norm(sc: Scenario) -> Scenario:
        coeffs = dict(sc.vessel.hydro.coefficients)
        for c in sc.model_parameters:
            coeffs.pop(c, None)
        hydro = dataclasses.replace(sc.vessel.hydro, coefficients=coeffs)
        # a breach's area and time are its input's schedule, not numbers in the equations; a
        # casualty of the actuators acts through their schedules
        casualties = tuple(dataclasses.replace(c, breach_area=0.0, at=0.0) for c in sc.floodings)
        return dataclasses.replace(sc, vessel=dataclasses.replace(sc.vessel, hydro=hydro),
                                   casualties=casualties, recovery=None,
                                   motion=None, actuators=None, valves=None, optimisation=None,
                                   plant=None, mpc=None, simulation=None, name="",
                                   description="", source="")
    return norm(a) == norm(b)


def build_model(sc: Scenario, smoothing: tk.Smoothing | None = None,
                quasi_static: tuple[str, ...] = (), disturbances: tuple = ()) -> Model:
    """The model the scenario's motion calls for; ``quasi_static``: tanks without states;
    ``disturbances``: external forces on a free hull (a closed loop's plant)."""
    if not sc.is_free:
        return build_captive_model(sc, smoothing, quasi_static)
    return build_free_model(sc, smoothing, quasi_static, disturbances)
