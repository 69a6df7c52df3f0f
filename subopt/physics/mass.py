"""Mass, centre of gravity and inertia of the boat from the water left in each tank.

Reference: Font et al. (2011) eqs. (12)-(13), m(t) = m_0 - sum Delta m_i, and "the rest of
parameters are calculated using an analogous reasoning"; the reasoning is written out here.

The boat with its tanks at their initial state (flooded but for the air pockets) has mass m_0,
centre of gravity r_G0 and radii of gyration k about r_G0 (vessel file). Removing that water
leaves the "dry" boat, whose properties are constant. The water of tank i is a prismatic
column at the bottom of the tank, of height h_wc and footprint A = V_tk / H_tk, so as air
pushes it out it shrinks from the top (its centroid sinks towards the flood port). Its own
inertia is that of a uniform box with a square footprint of side sqrt(A). Free-surface effects
(the water moving inside a heeled tank) are neglected.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from .tanks import TankParams


def water_block(t: TankParams, rho: float, water_volume):
    """(mass, centroid, inertia about its own centroid) of tank t's water column."""
    h = t.height * water_volume / t.volume
    m = rho * water_volume
    x, y, z = t.centroid
    c = (x, y, z + 0.5 * t.height - 0.5 * h)
    side2 = t.volume / t.height  # footprint area = side^2
    Ixx = m * (side2 + h * h) / 12.0
    Izz = m * (side2 + side2) / 12.0
    return m, c, (Ixx, Ixx, Izz)


def _parallel_axis(m, c, own):
    """Inertia tensor about the origin of a body of mass m, centroid c, own principal inertia."""
    x, y, z = c
    return ca.vertcat(
        ca.horzcat(own[0] + m * (y * y + z * z), -m * x * y, -m * x * z),
        ca.horzcat(-m * x * y, own[1] + m * (x * x + z * z), -m * y * z),
        ca.horzcat(-m * x * z, -m * y * z, own[2] + m * (x * x + y * y)),
    )


@dataclass(frozen=True)
class DryBoat:
    """The boat without the water of its main ballast tanks (constant)."""

    mass: float
    moment: tuple[float, float, float]   # m r_G of the dry boat [kg m]
    inertia: ca.DM                       # about the origin [kg m^2]


def dry_boat(mass0: float, cg0, radii, tanks: tuple[TankParams, ...], rho: float) -> DryBoat:
    I0 = _parallel_axis(mass0, cg0, tuple(mass0 * k * k for k in radii))
    m, mom, I = mass0, [mass0 * c for c in cg0], ca.DM(I0)
    for t in tanks:
        mw, c, own = water_block(t, rho, t.volume - t.initial_air_volume)
        m -= mw
        mom = [a - mw * b for a, b in zip(mom, c)]
        I = I - ca.DM(_parallel_axis(mw, c, own))
    if m <= 0:
        raise ValueError("the main ballast water outweighs the boat")
    return DryBoat(m, tuple(float(a) for a in mom), I)


def mass_properties(dry: DryBoat, tanks: tuple[TankParams, ...], rho: float, water_volumes):
    """(m, r_G, I_o) of the boat with water_volumes[i] [m^3] of water in tank i."""
    m, mom, I = dry.mass, list(dry.moment), dry.inertia
    for t, vw in zip(tanks, water_volumes):
        mw, c, own = water_block(t, rho, vw)
        m = m + mw
        mom = [a + mw * b for a, b in zip(mom, c)]
        I = I + _parallel_axis(mw, c, own)
    r_g = ca.vertcat(*[a / m for a in mom])
    return m, r_g, I


def roll_period(I_xx_total: float, weight: float, bg: float) -> float:
    """Natural roll period 2 pi sqrt(I / (W BG)) [s] of the linearised roll equation."""
    return 2 * math.pi * math.sqrt(I_xx_total / (weight * bg))
