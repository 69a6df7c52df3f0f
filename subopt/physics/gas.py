"""Air as an ideal gas, and isentropic flow through a nozzle.

Reference: Font, Murillo & Garcia (2011), eqs. (1)-(7); restated in
docs/model.md. Any gas-dynamics text (e.g. Anderson, *Modern
Compressible Flow*, ch. 5) gives the same mass-flow function.
"""
from __future__ import annotations

import math

import casadi as ca

from . import smooth

#: Ratio of specific heats of air [-] (dry air near 288 K).
GAMMA = 1.4
#: Specific gas constant of dry air [J/(kg K)] (287.05, ISO 2533 standard atmosphere).
R_AIR = 287.05

#: Critical pressure ratio p_down/p_up at which the throat chokes: (2/(g+1))^(g/(g-1)) ~ 0.528.
CRITICAL_RATIO = (2.0 / (GAMMA + 1.0)) ** (GAMMA / (GAMMA - 1.0))
#: Choked flow function psi* = sqrt(g) (2/(g+1))^((g+1)/(2(g-1))) ~ 0.6847.
PSI_CHOKED = math.sqrt(GAMMA) * (2.0 / (GAMMA + 1.0)) ** ((GAMMA + 1.0) / (2.0 * (GAMMA - 1.0)))
#: |d f / d r| at r = 1 for f(r) = r^(2/g) - r^((g+1)/g); converts a ratio width to an f width.
_DF_AT_ONE = (GAMMA - 1.0) / GAMMA
_K_SUB = 2.0 * GAMMA / (GAMMA - 1.0)


def _f_subsonic(r):
    """r^(2/g) - r^((g+1)/g): zero at r = 0 and r = 1, maximal at the critical ratio."""
    return r ** (2.0 / GAMMA) - r ** ((GAMMA + 1.0) / GAMMA)


def flow_function(r, ratio_width: float):
    """Isentropic mass-flow function psi(r) of the pressure ratio r = p_down / p_up.

    The mass flow through a throat of area A is  m_dot = A p_up / sqrt(R T_up) * psi(r):

    * choked, r <= r*:   psi = PSI_CHOKED   (paper eq. 2)
    * subsonic, r* < r < 1: psi = sqrt(2g/(g-1) (r^(2/g) - r^((g+1)/g)))   (paper eq. 5)
    * r >= 1: psi = 0, no back-flow (the paper's third case; a check valve in the line).

    The subsonic formula equals PSI_CHOKED at r* with zero slope, so the switch is written as
    the subsonic formula of max(r, r*) (smooth max of width ``ratio_width``), and the zero-flow
    limit as a smooth sqrt of the positive part of f, of the same width expressed in r.
    Error of the smooth form, for the default width 1e-3: 2.3e-6 relative in the choked branch;
    at r = 1 it still passes psi = sqrt(2 ln2 width) (5.4 % of the choked value, the exact
    value at 1 - r = 0.7 width), decaying as exp(-(r - 1) / (2 width)) beyond. Never negative.
    """
    rc = smooth.smax(r, CRITICAL_RATIO, ratio_width)
    return math.sqrt(_K_SUB) * smooth.sqrt_pos(_f_subsonic(rc), _DF_AT_ONE * ratio_width)


def flow_function_exact(r: float) -> float:
    """The exact psi(r) in plain floating point, the hand formula the tests compare with."""
    if r <= CRITICAL_RATIO:
        return PSI_CHOKED
    if r >= 1.0:
        return 0.0
    return math.sqrt(_K_SUB * _f_subsonic(r))


def nozzle_mass_flow(area, p_up, T_up, p_down, ratio_width: float):
    """Mass flow [kg/s] through an isentropic nozzle of throat ``area`` [m^2] (paper eq. 7)."""
    return area * p_up / ca.sqrt(R_AIR * T_up) * flow_function(p_down / p_up, ratio_width)
