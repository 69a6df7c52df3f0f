"""Hydrodynamic forces and moments: coefficient-based Gertler-Hagen / Feldman model.

References: Gertler & Hagen (1967), Feldman (1979), in the form of the NPS AUV II model of
Healey & Lienard (1993) as implemented in Fossen's MSS ``npsauv.m`` (docs/model.md, *The hull*;
the coefficients of the default boat: docs/vessel.md). Coefficients are primes (nondimensional): a coefficient of a force
multiplying a product of k velocities/rates and accelerations is made dimensional by
(rho/2) L^n with n = 4, 3 or 2 for rates^2, velocity*rate and velocity^2 (docs/model.md);
moments take one more power of L. Control-surface terms multiply u^2 delta.

Added-mass terms (X_udot ... N_rdot) go into the mass matrix (``added_mass_matrix``); all
other terms are forces here. The rigid-body Coriolis terms are not in the coefficients: they
come from ``rigid_body.py``. The propeller-loading ("eta") corrections of NPS are left out:
they belong to NPS's own propulsion model, replaced here by open-water K_T/K_Q
(``propulsion.py``).

Crossflow drag is the strip integral of docs/model.md (Feldman-type), over a hull of
constant section, as in NPS (10 strips of average height and breadth).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import casadi as ca

from . import smooth

ROWS = "XYZKMN"

# Products multiplied by each coefficient: name -> (function of the motion m, force power of L).
# m has fields u v w p q r ds db dr (velocities m/s, rates rad/s, angles rad).
_P: dict[str, tuple[Callable, int]] = {
    "pp": (lambda m: m.p * m.p, 4), "qq": (lambda m: m.q * m.q, 4), "rr": (lambda m: m.r * m.r, 4),
    "pr": (lambda m: m.p * m.r, 4), "pq": (lambda m: m.p * m.q, 4), "qr": (lambda m: m.q * m.r, 4),
    "p": (lambda m: m.u * m.p, 3), "q": (lambda m: m.u * m.q, 3), "r": (lambda m: m.u * m.r, 3),
    "wq": (lambda m: m.w * m.q, 3), "vp": (lambda m: m.v * m.p, 3), "vr": (lambda m: m.v * m.r, 3),
    "vq": (lambda m: m.v * m.q, 3), "wp": (lambda m: m.w * m.p, 3), "wr": (lambda m: m.w * m.r, 3),
    "qds": (lambda m: m.u * m.q * m.ds, 3), "qdb": (lambda m: m.u * m.q * m.db, 3),
    "rdr": (lambda m: m.u * m.r * m.dr, 3),
    "v": (lambda m: m.u * m.v, 2), "w": (lambda m: m.u * m.w, 2),
    "vv": (lambda m: m.v * m.v, 2), "ww": (lambda m: m.w * m.w, 2), "vw": (lambda m: m.v * m.w, 2),
    "vdr": (lambda m: m.u * m.v * m.dr, 2), "wds": (lambda m: m.u * m.w * m.ds, 2),
    "wdb": (lambda m: m.u * m.w * m.db, 2),
    "ds": (lambda m: m.u * m.u * m.ds, 2), "db": (lambda m: m.u * m.u * m.db, 2),
    "dr": (lambda m: m.u * m.u * m.dr, 2),
    "dsds": (lambda m: m.u * m.u * m.ds * m.ds, 2), "dbdb": (lambda m: m.u * m.u * m.db * m.db, 2),
    "drdr": (lambda m: m.u * m.u * m.dr * m.dr, 2),
}
#: Acceleration (added-mass) terms: name -> (column of nu_dot, force power of L).
_ACC = {"udot": (0, 3), "vdot": (1, 3), "wdot": (2, 3), "pdot": (3, 4), "qdot": (4, 4), "rdot": (5, 4)}

#: The coefficient names a vessel file may give: X_pp, ..., N_rdot.
ALLOWED = {f"{row}_{t}" for row in ROWS for t in list(_P) + list(_ACC)}
#: The coefficients of ``forces`` (not of the added-mass matrix, which is numeric): those a
#: model may take as symbolic inputs (``Scenario.model_parameters``).
FORCE_COEFFICIENTS = frozenset(f"{row}_{t}" for row in ROWS for t in _P)


def _absent(c) -> bool:
    """A coefficient that adds no term: a numeric zero (a symbolic one always adds its term)."""
    return isinstance(c, (int, float)) and c == 0.0


@dataclass(frozen=True)
class CrossflowParams:
    """Crossflow drag strips (docs/model.md; NPS: C_Dy 0.5, C_Dz 0.6, 10 strips)."""

    drag_coefficient_y: float = 0.5
    drag_coefficient_z: float = 0.6
    height: float = 7.0
    """Section height h [m] of every strip."""
    breadth: float = 7.0
    """Section breadth b [m] of every strip."""
    x_aft: float = -35.0
    """Body x [m] of the aft end of the strips."""
    x_fwd: float = 35.0
    """Body x [m] of the forward end."""
    strips: int = 10


@dataclass(frozen=True)
class HydroParams:
    """Dimensionless coefficients (already scaled) and the lengths that make them dimensional."""

    length: float
    """Reference length L [m] of the prime system."""
    coefficients: dict[str, float] = field(default_factory=dict)
    """Primes by name (``X_udot``, ``Z_w``, ``K_vw``, ...); missing ones are zero."""
    resistance: float = 0.0
    """C_d0 [-]: axial resistance X = -(rho/2) L^2 C_d0 u |u| (NPS's C_d0 of its propulsion
    model, docs/model.md, here the resistance alone)."""
    crossflow: CrossflowParams = field(default_factory=CrossflowParams)


@dataclass
class Motion:
    u: object
    v: object
    w: object
    p: object
    q: object
    r: object
    ds: object
    db: object
    dr: object


def _dim(rho: float, L: float, row: str, power: int) -> float:
    return 0.5 * rho * L ** (power + (1 if row in "KMN" else 0))


def added_mass_matrix(h: HydroParams, rho: float) -> ca.DM:
    """M_A = -[X_udot ... N_rdot] dimensional (6x6); symmetric for the NPS set."""
    M = ca.DM.zeros(6, 6)
    for i, row in enumerate(ROWS):
        for name, (col, power) in _ACC.items():
            c = h.coefficients.get(f"{row}_{name}", 0.0)
            if not _absent(c):
                M[i, col] = -c * _dim(rho, h.length, row, power)
    return M


def forces(h: HydroParams, rho: float, m: Motion, speed_width: float = 1e-2) -> list:
    """Hydrodynamic X, Y, Z, K, M, N [N, N m] besides added mass and propulsion."""
    out = [0, 0, 0, 0, 0, 0]
    for i, row in enumerate(ROWS):
        for term, (fn, power) in _P.items():
            c = h.coefficients.get(f"{row}_{term}", 0.0)
            if not _absent(c):
                out[i] = out[i] + c * _dim(rho, h.length, row, power) * fn(m)
    # axial resistance, u |u| with a smooth |u|
    out[0] = out[0] - 0.5 * rho * h.length ** 2 * h.resistance * m.u * smooth.smooth_abs(m.u, speed_width)
    # crossflow drag strips
    cf = h.crossflow
    dx = (cf.x_fwd - cf.x_aft) / cf.strips
    for k in range(cf.strips):
        x = cf.x_aft + (k + 0.5) * dx
        vy, vz = m.v + x * m.r, m.w - x * m.q
        U = smooth.smooth_norm(vy, vz, speed_width)
        bracket = cf.drag_coefficient_y * cf.height * vy * vy + cf.drag_coefficient_z * cf.breadth * vz * vz
        dY = -0.5 * rho * bracket * vy / U * dx
        dZ = -0.5 * rho * bracket * vz / U * dx
        out[1] = out[1] + dY
        out[2] = out[2] + dZ
        out[4] = out[4] - x * dZ
        out[5] = out[5] + x * dY
    return out
