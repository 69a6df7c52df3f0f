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
    """A dynamic model ready to integrate or transcribe."""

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

    def output_function(self) -> ca.Function:
        names = list(self.outputs)
        return ca.Function("outputs", [self.x, self.u, self.w],
                           [ca.vertcat(*[self.outputs[n] for n in names])], ["x", "u", "w"], ["y"])


def add_tanks(sc: Scenario, x_tanks: ca.SX, u: ca.SX, port_depths: list, vent_depths: list,
              sm: tk.Smoothing):
    """Tank equations of every tank: returns (derivatives, accounting rates, outputs, flows)."""
    ders, accounts, outputs, flows = [], [], {}, []
    for i, t in enumerate(sc.tanks):
        fl = tk.tank_flows(t, sc.environment, sm, x_tanks[3 * i:3 * i + 3], u[2 * i:2 * i + 2],
                           port_depths[i], vent_depths[i])
        flows.append(fl)
        ders += fl.derivative
        accounts += [getattr(fl, f) for f in TANK_ACCOUNTS.values()]
        for col, f in TANK_OUTPUTS.items():
            outputs[f"{t.name}.{col}"] = getattr(fl, f)
        outputs[f"{t.name}.port_depth_m"] = port_depths[i]
    return ders, accounts, outputs, flows


def tank_names(sc: Scenario) -> tuple[list[str], list[str], list[str]]:
    states = [f"{t.name}.{s}" for t in sc.tanks for s in tk.STATE_NAMES]
    accounts = [f"{t.name}.{a}" for t in sc.tanks for a in TANK_ACCOUNTS]
    controls = [f"{t.name}.{c}" for t in sc.tanks for c in ("blow", "vent")]
    return states, accounts, controls


def tank_bounds(sc: Scenario, x0: list, scale: list) -> tuple[list, list]:
    """Where the tank equations are defined: air masses positive, pressures between a tenth
    of an atmosphere and the bottle's; the bottle never gains air."""
    lo, hi = [], []
    for i, t in enumerate(sc.tanks):
        m_f0, m_b0, _ = x0[3 * i:3 * i + 3]
        m_full = scale[3 * i + 1]
        lo += [0.0, 1e-6 * m_full, 1e4]
        hi += [1.001 * m_f0, m_f0 + m_b0 + 10 * m_full, 1.01 * t.bottle_pressure]
    return lo, hi


def tank_initial_states(sc: Scenario, port_depths) -> tuple[list, list, list]:
    """(x0, scale, accounting scale) of all tanks, each in equilibrium at its port depth."""
    x0, scale, acc = [], [], []
    for t, d in zip(sc.tanks, port_depths):
        x0 += tk.initial_state(t, sc.environment, float(d))
        s = tk.state_scale(t, sc.environment, float(d))
        scale += s
        acc += [s[1], s[1], t.volume]
    return x0, scale, acc


def build_captive_model(sc: Scenario, smoothing: tk.Smoothing | None = None) -> Model:
    """The hull held at a depth (a test rig): tank equations only, depth as an input.

    Flood ports and vents sit at the hull's depth plus their body z (no pitch or roll).
    """
    sm = smoothing if smoothing is not None else sc.smoothing
    n = len(sc.tanks)
    x = ca.SX.sym("x", 3 * n + len(TANK_ACCOUNTS) * n)
    u = ca.SX.sym("u", 2 * n)
    w = ca.SX.sym("w", 1)
    depth = w[0]
    ports = [depth + t.port_position[2] for t in sc.tanks]
    vents = [depth + t.vent_outlet_position[2] for t in sc.tanks]
    ders, accounts, outputs, _ = add_tanks(sc, x[:3 * n], u, ports, vents, sm)

    d0 = sc.motion.depth(0.0)
    x0, scale, acc_scale = tank_initial_states(sc, [d0 + t.port_position[2] for t in sc.tanks])
    states, acc_names, controls = tank_names(sc)
    outputs["depth_m"] = depth
    return Model(
        x=x, u=u, w=w, ode=ca.vertcat(*ders, *accounts),
        x0=np.array(x0 + [0.0] * len(acc_names)), x_scale=np.array(scale + acc_scale),
        state_names=states + acc_names, control_names=controls, input_names=["depth_m"],
        inputs=[sc.motion.depth], outputs=outputs, n_dynamic=3 * n)


#: Vessel columns of trajectory.csv, ahead of the tank columns (a published format).
VESSEL_COLUMNS = ("x_m", "y_m", "depth_m", "roll_deg", "pitch_deg", "yaw_deg", "u_mps", "v_mps",
                  "w_mps", "p_degps", "q_degps", "r_degps", "mass_kg", "stern_planes_deg",
                  "bow_planes_deg", "rudder_deg", "propeller_rpm")


def build_free_model(sc: Scenario, smoothing: tk.Smoothing | None = None) -> Model:
    """The 6-DOF hull coupled with its tanks (Font et al. 2011, eq. 14)."""
    sm = smoothing if smoothing is not None else sc.smoothing
    v = sc.vessel
    v = dataclasses.replace(v, tanks=sc.tanks)
    n = len(sc.tanks)
    x = ca.SX.sym("x", 12 + 3 * n + len(TANK_ACCOUNTS) * n)
    u = ca.SX.sym("u", 2 * n)
    w = ca.SX.sym("w", 4)
    eta, nu, xt = x[0:6], x[6:12], x[12:12 + 3 * n]
    ports, vents = vessel.port_and_vent_depths(v, eta)
    ders, accounts, outputs, flows = add_tanks(sc, xt, u, ports, vents, sm)
    water = [t.volume - fl.air_volume for t, fl in zip(sc.tanks, flows)]
    eta_dot, nu_dot, m, r_g = vessel.equations_of_motion(v, sc.environment, eta, nu, w, water)

    mo = sc.motion
    eta0 = [0.0, 0.0, mo.depth, mo.roll, mo.pitch, mo.heading]
    nu0 = [mo.speed, 0.0, 0.0, 0.0, 0.0, 0.0]
    port0, _ = vessel.port_and_vent_depths(v, eta0)
    x0, scale, acc_scale = tank_initial_states(sc, port0)
    eta_scale = [10.0, 10.0, 10.0, 0.1, 0.1, 0.1]
    nu_scale = [1.0, 0.1, 0.1, 0.01, 0.01, 0.01]

    deg = units.rad_to_deg
    outputs.update({
        "x_m": eta[0], "y_m": eta[1], "depth_m": eta[2], "roll_deg": deg(eta[3]),
        "pitch_deg": deg(eta[4]), "yaw_deg": deg(eta[5]), "u_mps": nu[0], "v_mps": nu[1],
        "w_mps": nu[2], "p_degps": deg(nu[3]), "q_degps": deg(nu[4]), "r_degps": deg(nu[5]),
        "mass_kg": m, "cg_x_m": r_g[0], "cg_y_m": r_g[1], "cg_z_m": r_g[2],
        "stern_planes_deg": deg(w[0]), "bow_planes_deg": deg(w[1]), "rudder_deg": deg(w[2]),
        "propeller_rpm": units.rev_per_s_to_rpm(w[3]),
    })
    events = {}
    if sc.stop.depth is not None:
        events["depth_reached"] = eta[2] - sc.stop.depth
    states, acc_names, controls = tank_names(sc)
    lo, hi = tank_bounds(sc, x0, scale)
    inf = np.inf
    eta_lo, eta_hi = [-inf, -inf, -200.0, -1.4, -1.4, -inf], [inf, inf, 2000.0, 1.4, 1.4, inf]
    nu_lo, nu_hi = [-10.0, -20.0, -20.0, -2.0, -2.0, -2.0], [40.0, 20.0, 20.0, 2.0, 2.0, 2.0]
    return Model(
        x_lower=np.array(eta_lo + nu_lo + lo), x_upper=np.array(eta_hi + nu_hi + hi),
        x=x, u=u, w=w, ode=ca.vertcat(*eta_dot, nu_dot, *ders, *accounts),
        x0=np.array(eta0 + nu0 + x0 + [0.0] * len(acc_names)),
        x_scale=np.array(eta_scale + nu_scale + scale + acc_scale),
        state_names=[f"eta.{s}" for s in vessel.ETA_NAMES] + [f"nu.{s}" for s in vessel.NU_NAMES]
        + states + acc_names,
        control_names=controls, input_names=list(vessel.ACTUATOR_NAMES),
        inputs=sc.actuators.as_list(), outputs=outputs, n_dynamic=12 + 3 * n, events=events,
        vessel_columns=VESSEL_COLUMNS)


def build_model(sc: Scenario, smoothing: tk.Smoothing | None = None) -> Model:
    """The model the scenario's motion calls for."""
    return build_free_model(sc, smoothing) if sc.is_free else build_captive_model(sc, smoothing)
