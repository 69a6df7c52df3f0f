"""The scenario's dynamic model as CasADi SX: x' = f(x, u, w).

* x: the states (per tank m_F, m_B, p_B; for a free hull also position, attitude, velocities),
  followed by "accounting" states that only integrate flows for the records (cumulative vented
  and blown-through air, water volume out). They never feed back into the dynamics.
* u: the valve apertures, (blow, vent) of each tank in order: the optimiser's controls.
* w: exogenous inputs given by schedules (captive depth; later planes, rudder, shaft speed).

Everything here is symbolic and SI; ``simulate.py`` integrates it, the OCP transcribes it.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .physics import tanks as tk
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
    return ders, accounts, outputs, flows


def tank_names(sc: Scenario) -> tuple[list[str], list[str], list[str]]:
    states = [f"{t.name}.{s}" for t in sc.tanks for s in tk.STATE_NAMES]
    accounts = [f"{t.name}.{a}" for t in sc.tanks for a in TANK_ACCOUNTS]
    controls = [f"{t.name}.{c}" for t in sc.tanks for c in ("blow", "vent")]
    return states, accounts, controls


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
    x0, scale = [], []
    for t in sc.tanks:
        port0 = d0 + t.port_position[2]
        x0 += tk.initial_state(t, sc.environment, port0)
        scale += tk.state_scale(t, sc.environment, port0)
    acc_scale = []
    for t, s in zip(sc.tanks, np.reshape(scale, (n, 3))):
        acc_scale += [s[1], s[1], t.volume]
    states, acc_names, controls = tank_names(sc)
    outputs["depth_m"] = depth
    return Model(
        x=x, u=u, w=w, ode=ca.vertcat(*ders, *accounts),
        x0=np.array(x0 + [0.0] * len(acc_names)), x_scale=np.array(scale + acc_scale),
        state_names=states + acc_names, control_names=controls, input_names=["depth_m"],
        inputs=[sc.motion.depth], outputs=outputs, n_dynamic=3 * n)


def build_model(sc: Scenario, smoothing: tk.Smoothing | None = None) -> Model:
    """The model the scenario's motion calls for."""
    return build_captive_model(sc, smoothing)
