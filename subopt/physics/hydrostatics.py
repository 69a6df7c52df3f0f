"""Weight and buoyancy in body axes.

Reference: docs/model.md (Fossen 2011, eq. 4.6 with the signs of an applied force):
with k = R_nb^T e_z = (-s_theta, c_theta s_phi, c_theta c_phi),
    F = (W - B) k,   M = (W r_G - B r_B) x k.
"""
from __future__ import annotations

import casadi as ca

from .kinematics import gravity_direction


def forces(weight, buoyancy, r_g, r_b, phi, theta):
    k = ca.vertcat(*gravity_direction(phi, theta))
    F = (weight - buoyancy) * k
    M = ca.cross(weight * r_g - buoyancy * ca.DM(r_b), k)
    return ca.vertcat(F, M)
