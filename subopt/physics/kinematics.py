"""Kinematics of a rigid body with Euler angles (zyx convention).

Reference: Fossen, *Handbook of Marine Craft Hydrodynamics and Motion Control* (2011),
section 2.2, eqs. (2.18) and (2.28)-(2.29). NED frame: x north, y east, z down (depth); body
axes x forward, y starboard, z down. phi > 0 starboard down, theta > 0 bow up, psi > 0 to
starboard (docs/model.md, *Axes and signs*).
"""
from __future__ import annotations

import casadi as ca


def rotation_body_to_ned(phi, theta, psi):
    """R_nb(phi, theta, psi): body-frame vectors to NED (Fossen eq. 2.18)."""
    cf, sf = ca.cos(phi), ca.sin(phi)
    ct, st = ca.cos(theta), ca.sin(theta)
    cp, sp = ca.cos(psi), ca.sin(psi)
    return ca.vertcat(
        ca.horzcat(cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st),
        ca.horzcat(sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf),
        ca.horzcat(-st, ct * sf, ct * cf),
    )


def euler_rates(phi, theta, p, q, r):
    """(phi_dot, theta_dot, psi_dot) from body rates (Fossen eq. 2.28-2.29); singular at
    theta = +-90 deg, far from any manoeuvre here."""
    cf, sf = ca.cos(phi), ca.sin(phi)
    ct, tt = ca.cos(theta), ca.tan(theta)
    return (p + (q * sf + r * cf) * tt, q * cf - r * sf, (q * sf + r * cf) / ct)


def point_depth(depth, phi, theta, r_body):
    """Depth [m] of a point fixed in the body at r_body = (x, y, z), the body origin being at
    ``depth``: the NED z of R_nb r_body (the third row of eq. 2.18, independent of psi)."""
    x, y, z = r_body
    return depth - ca.sin(theta) * x + ca.cos(theta) * ca.sin(phi) * y \
        + ca.cos(theta) * ca.cos(phi) * z


def gravity_direction(phi, theta):
    """The NED unit vector (0, 0, 1) in body axes: R_nb^T e_z = (-s_theta, c_theta s_phi,
    c_theta c_phi)."""
    return (-ca.sin(theta), ca.cos(theta) * ca.sin(phi), ca.cos(theta) * ca.cos(phi))
