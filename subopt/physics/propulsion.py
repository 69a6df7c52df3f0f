"""Propeller thrust and torque from open-water K_T(J) and K_Q(J).

Reference: docs/model.md (open-water form), with the BB2 full-scale polynomials of the
U. Iowa model (Kim 2021). T = rho n^2 D^4 K_T(J), Q = rho n^2 D^5 K_Q(J), J = V_a / (n D),
V_a = u (1 - w_t); the hull gets (1 - t) T forward and the torque reaction in roll.

With K(J) = sum_k a_k J^k a polynomial, n^2 K(J) = sum_k a_k n^(2-k) (V_a/D)^k for k <= 2 has no
division by n, so it stays defined (and smooth) at n = 0.

Handedness (docs/model.md): a right-handed screw turns clockwise seen from astern, i.e.
positive about +x; the shaft reaction on the hull is K = -Q, rolling it port side down (phi < 0).
A left-handed screw gives K = +Q (starboard down). ``none`` (e.g. contra-rotating) gives no
roll moment.
"""
from __future__ import annotations

from dataclasses import dataclass

HANDEDNESS = ("left", "right", "none")


@dataclass(frozen=True)
class PropellerParams:
    diameter: float
    """D [m]."""
    kt: tuple[float, ...]
    """K_T(J) polynomial coefficients a_0, a_1, a_2 (ascending powers of J)."""
    kq: tuple[float, ...]
    """K_Q(J) polynomial coefficients."""
    thrust_deduction: float = 0.1
    """t [-]: the hull receives (1 - t) T."""
    wake_fraction: float = 0.0
    """w_t [-]: V_a = u (1 - w_t)."""
    handedness: str = "left"
    """``left`` (K = +Q), ``right`` (K = -Q) or ``none``."""


def _n2_poly(coeffs, n, va_over_d):
    out = 0
    for k, a in enumerate(coeffs):
        out = out + a * n ** (2 - k) * va_over_d ** k
    return out


def thrust_and_torque(p: PropellerParams, rho: float, u, n):
    """(T [N], Q [N m]) at surge speed u [m/s] and shaft speed n [rev/s] (n >= 0)."""
    va_d = u * (1.0 - p.wake_fraction) / p.diameter
    T = rho * p.diameter ** 4 * _n2_poly(p.kt, n, va_d)
    Q = rho * p.diameter ** 5 * _n2_poly(p.kq, n, va_d)
    return T, Q


def hull_forces(p: PropellerParams, rho: float, u, n):
    """(X [N], K [N m]) on the hull."""
    T, Q = thrust_and_torque(p, rho, u, n)
    sign = {"left": 1.0, "right": -1.0, "none": 0.0}[p.handedness]
    return (1.0 - p.thrust_deduction) * T, sign * Q
