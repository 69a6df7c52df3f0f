"""Rigid-body mass and Coriolis matrices with the centre of gravity off the origin.

Reference: Fossen (2011), section 3.3: M_RB eq. (3.44) and the velocity-independent
parametrisation of C_RB eq. (3.60):

    M_RB = [[m I3, -m S(r_g)], [m S(r_g), I_o]]
    C_RB = [[m S(w), -m S(w) S(r_g)], [m S(r_g) S(w), -S(I_o w)]]

where S(a) b = a x b, w = (p, q, r) and I_o is the inertia tensor about the origin. With the
translational part, m (v_dot + w x v + w_dot x r_g + w x (w x r_g)) = f, which is the X, Y, Z
rigid-body side of Gertler & Hagen / Feldman (physics.md section 1.2).

Variable mass (Font et al. 2011, section 2.2): m, r_g and I_o are functions of the water in
the tanks, taken at each instant ("time-dependent parameters"). The momentum carried away by
the water leaving through the flood ports is neglected, as in the paper.
"""
from __future__ import annotations

import casadi as ca


def skew(a):
    """S(a): the matrix with S(a) b = a x b."""
    return ca.vertcat(ca.horzcat(0, -a[2], a[1]), ca.horzcat(a[2], 0, -a[0]),
                      ca.horzcat(-a[1], a[0], 0))


def mass_matrix(m, r_g, I_o):
    """M_RB (6x6) for mass m, centre of gravity r_g (3) and inertia I_o (3x3) about the origin."""
    S = skew(r_g)
    return ca.vertcat(ca.horzcat(m * ca.SX.eye(3), -m * S), ca.horzcat(m * S, I_o))


def coriolis_forces(m, r_g, I_o, nu):
    """C_RB(nu) nu (6), Fossen eq. (3.60)."""
    v, w = nu[0:3], nu[3:6]
    Sw, Sg = skew(w), skew(r_g)
    top = m * ca.mtimes(Sw, v) - m * ca.mtimes(Sw, ca.mtimes(Sg, w))
    bottom = m * ca.mtimes(Sg, ca.mtimes(Sw, v)) - ca.mtimes(skew(ca.mtimes(I_o, w)), w)
    return ca.vertcat(top, bottom)
