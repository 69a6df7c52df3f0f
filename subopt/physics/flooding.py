"""A breach in the pressure hull flooding one compartment.

The compartment is a prismatic box, as a main ballast tank is (``tanks.py``): water enters at
its bottom and stands in a column of height H V_w / V, so its mass and moments enter the boat's
as a tank's water does (``mass.water_block``). It differs from a tank in three ways: it starts
dry, its air is the boat's own atmosphere (not the sea's pressure), and nothing blows or vents
it: the air it holds is trapped and compressed as the water rises.

* Inflow through the breach, an orifice: Q = C_d A sqrt(2 dp / rho) (the orifice law, e.g.
  White, *Fluid Mechanics*, §6.12; C_d about 0.6 for a sharp-edged hole), dp the sea
  pressure at the breach's depth less the pressure inside at the breach: the compartment's
  air plus the head of the flood water above the breach. The same signed square root as the
  flood ports' (Font et al. 2011, eq. 10, without its losses), so water flows back out when
  the air's pressure exceeds the sea's, while water stands above the breach.
* The air, isothermal at its starting temperature: p_a = p_a0 V / (V - V_w), its mass
  constant (the tanks' assumption, Font et al. 2011, §2.1.4). The flow stops when the
  pressures balance; a compartment cannot fill entirely while its air is trapped.

The single state is the flood water's volume V_w [m^3]. Left out: the free surface of the flood
water, the air's heating as it is compressed, the breach's growth, air escaping through the
breach once the water stands below it (docs/casualties.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from . import smooth
from .tanks import Environment, Smoothing, head

#: Name of the compartment's state (its flood water), after the compartment's name.
STATE_NAME = "flood_water_m3"
#: Name of the input that opens the breach: its open area [m^2], 0 before ``at``, the breach's
#: area from it. As an input, not a number, the area leaves the equations alone: breaches of
#: every size share one model, one compiled library and one built NLP.
OPEN_INPUT = "breach_area_m2"


@dataclass(frozen=True)
class Flooding:
    """A breach of ``breach_area`` at ``breach_position`` into a compartment, from ``at``."""

    name: str
    """The compartment's name (its columns are ``<name>.flood_water_m3``, ...)."""
    centroid: tuple[float, float, float]
    """Centroid of the compartment in body axes [m] (x fwd, y stbd, z down)."""
    volume: float
    """The compartment's floodable volume V [m^3]."""
    height: float
    """Its height H [m]: the flood water stands H V_w / V deep."""
    breach_position: tuple[float, float, float]
    """Where the breach opens, body axes [m]: on the hull, within the compartment's height."""
    breach_area: float
    """Area A of the breach [m^2]; 0 is no breach."""
    at: float = 0.0
    """When the breach opens [s]."""
    discharge_coefficient: float = 0.6
    """C_d [-] of the breach as an orifice (a sharp-edged hole: about 0.6)."""
    air_pressure: float | None = None
    """The compartment's air at the start [Pa]; None: the environment's atmospheric pressure
    (the boat's atmosphere is kept near one atmosphere)."""

    @property
    def initial_air_volume(self) -> float:
        """[m^3]: the compartment starts dry (``mass.dry_boat`` removes no water for it)."""
        return self.volume

    @property
    def breach_height(self) -> float:
        """Height of the breach above the compartment's bottom [m] (body z, up positive)."""
        return self.centroid[2] + 0.5 * self.height - self.breach_position[2]

    def start_pressure(self, env: Environment) -> float:
        return env.atmospheric_pressure if self.air_pressure is None else self.air_pressure


@dataclass
class FloodingFlows:
    """Algebraic quantities of one compartment at one instant (CasADi expressions)."""

    air_pressure: object     # p_a [Pa]
    breach_dp: object        # sea less inside at the breach [Pa], + pushes water in
    inflow: object           # Q [m^3/s], + = in
    derivative: object       # d V_w / dt


def air_pressure(c: Flooding, env: Environment, water_volume):
    """p_a = p_a0 V / (V - V_w) [Pa]: the trapped air, isothermal (Boyle's law)."""
    return c.start_pressure(env) * c.volume / (c.volume - water_volume)


def flooding_flows(c: Flooding, env: Environment, sm: Smoothing, water_volume, breach_depth,
                   area, vertical=1.0) -> FloodingFlows:
    """Flow through the breach and the state's derivative. ``breach_depth`` [m] positive down;
    ``area``: the breach's open area [m^2] (0 before it opens); ``vertical``: the hull's
    cos(phi) cos(theta), which tilts the water column (``tanks.head``)."""
    rho, g = env.sea_density, env.gravity
    p_a = air_pressure(c, env, water_volume)
    # the flood water above the breach's level, and the head it stands over the breach
    footprint = c.volume / c.height
    above = water_volume - footprint * c.breach_height
    h = head(smooth.pos(above, sm.tank_volume) / footprint, vertical)
    dp = env.sea_pressure(breach_depth) - (p_a + rho * g * h)
    k = c.discharge_coefficient * math.sqrt(2.0 / rho)   # per m^2 of breach
    q = k * smooth.signed_sqrt(dp, sm.flood_port_dp)
    # water leaves only while it stands above the breach (air escaping is left out); the
    # split's width is 1 % of the flow at dp = the square root's width, as the tanks' dry port
    tiny = 0.01 * k * math.sqrt(sm.flood_port_dp)
    q = area * (smooth.smax(q, 0.0, tiny)
                + smooth.gate(above, sm.tank_volume) * smooth.smin(q, 0.0, tiny))
    return FloodingFlows(air_pressure=p_a, breach_dp=dp, inflow=q, derivative=q)


def orifice_inflow(c: Flooding, env: Environment, breach_depth: float, water_volume: float = 0.0,
                   vertical: float = 1.0) -> float:
    """The exact orifice law at one state [m^3/s], for checks: C_d A sqrt(2 dp / rho)."""
    p_in = air_pressure(c, env, water_volume) + env.sea_density * env.gravity * vertical * max(
        0.0, water_volume * c.height / c.volume - c.breach_height)
    dp = env.sea_pressure(breach_depth) - p_in
    return math.copysign(c.discharge_coefficient * c.breach_area
                         * math.sqrt(2.0 * abs(dp) / env.sea_density), dp)


def balance_volume(c: Flooding, env: Environment, breach_depth: float) -> float:
    """The flood water [m^3] at which the trapped air balances the sea at a breach in the
    compartment's bottom, head of the water neglected: V (1 - p_a0 / p_sea)."""
    return c.volume * (1.0 - c.start_pressure(env) / env.sea_pressure(breach_depth))
