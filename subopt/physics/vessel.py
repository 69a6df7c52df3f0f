"""The submarine: hull, propeller and tanks assembled into A(x) nu_dot = f(t, x, u).

Reference: Font et al. (2011), eq. (14): the tank equations (7), (9), (11) coupled with the
six kinematic equations and the six Gertler-Hagen / Feldman equations of motion, whose mass,
centre of gravity and inertia follow the water in the tanks (``mass.py``).

State order: eta = (x_n, y_n, z_n, phi, theta, psi) (NED position of the body origin, z_n =
depth, and Euler angles), nu = (u, v, w, p, q, r) (body velocities), then (m_F, m_B, p_B) per
tank. Actuators: stern planes delta_s, bow planes delta_b, rudder delta_r [rad] and shaft
speed n [rev/s]. Sign conventions: docs/model.md (positive stern plane: trailing edge down,
bow-down moment; positive rudder: port turning moment).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca

from . import hydrodynamics, hydrostatics, kinematics, mass, propulsion, rigid_body
from .actuators import ActuatorLimits
from .tanks import Environment, TankParams

ETA_NAMES = ("x_n", "y_n", "z_n", "phi", "theta", "psi")
NU_NAMES = ("u", "v", "w", "p", "q", "r")
ACTUATOR_NAMES = ("stern_planes", "bow_planes", "rudder", "shaft_speed")


@dataclass(frozen=True)
class VesselParams:
    """A submarine's hull and propeller: every number with its unit; sources are in the vessel
    file. Its tanks are the scenario's (``Scenario.tanks``), passed to the functions below."""

    name: str
    description: str
    mass: float
    """m_0 [kg]: the boat with its main ballast tanks at their initial state (flooded)."""
    centre_of_gravity: tuple[float, float, float]
    """r_G0 [m] in body axes at m_0."""
    centre_of_buoyancy: tuple[float, float, float]
    """r_B [m] in body axes (the hull envelope's; constant while submerged)."""
    radii_of_gyration: tuple[float, float, float]
    """(k_x, k_y, k_z) [m] about r_G0 at m_0: I = m_0 k^2 (principal axes)."""
    displacement: float
    """Submerged volume nabla [m^3]: buoyancy B = rho g nabla (constant while submerged)."""
    hydro: hydrodynamics.HydroParams
    propeller: propulsion.PropellerParams
    limits: ActuatorLimits = field(default_factory=ActuatorLimits)
    """Travel and rate of the planes, rudder and shaft (``actuators.py``), which bound what
    the optimiser may ask of them."""
    diameter: float | None = None
    """The hull's largest diameter [m]; None: the crossflow strips' larger section side."""

    @property
    def bg(self) -> float:
        return self.centre_of_gravity[2] - self.centre_of_buoyancy[2]

    @property
    def envelope(self) -> "HullEnvelope":
        """The cylinder every tank, bottle and centre must lie in (``HullEnvelope``)."""
        cf = self.hydro.crossflow
        d = self.diameter if self.diameter is not None else max(cf.height, cf.breadth)
        return HullEnvelope(cf.x_aft, cf.x_fwd, 0.5 * d)


@dataclass(frozen=True)
class HullEnvelope:
    """A cylinder about the body x axis, from ``x_aft`` to ``x_fwd`` [m], of ``radius`` [m]:
    the room a hull of that length and largest diameter has (its ends taper, so a point
    inside may still be outside the real hull; one outside is outside it)."""

    x_aft: float
    x_fwd: float
    radius: float

    @property
    def volume(self) -> float:
        """[m^3]: no hull inside it displaces more."""
        return math.pi * self.radius ** 2 * (self.x_fwd - self.x_aft)

    def reach(self, point, half_height: float = 0.0) -> float:
        """How far from the axis a body at ``point`` (body axes) reaches with ``half_height``
        above and below it [m]."""
        _, y, z = point
        return math.hypot(y, abs(z) + half_height)

    def holds(self, point, half_height: float = 0.0) -> bool:
        x = point[0]
        return (self.x_aft <= x <= self.x_fwd
                and self.reach(point, half_height) <= self.radius + 1e-9)


def equations_of_motion(v: VesselParams, env: Environment, tanks: tuple[TankParams, ...], eta,
                        nu, actuators, water_volumes, speed_width: float = 1e-2,
                        external=None) -> tuple[list, ca.SX, object, ca.SX]:
    """(eta_dot, nu_dot, m, r_G): kinematics and the solved A(x) nu_dot = f(x, u), with the
    water volumes [m^3] of ``tanks`` in their order. ``external``: a generalised force
    tau_ext = (X, Y, Z, K, M, N) [N, N m] in body axes added to f, as environmental forces
    enter beside tau (Fossen 2011, ch. 8): a disturbance of the closed loop; or None."""
    rho, g = env.sea_density, env.gravity
    phi, theta, psi = eta[3], eta[4], eta[5]
    u, vv, w, p, q, r = (nu[i] for i in range(6))
    ds, db, dr, n = (actuators[i] for i in range(4))

    dry = mass.dry_boat(v.mass, v.centre_of_gravity, v.radii_of_gyration, tanks, rho)
    m, r_g, I_o = mass.mass_properties(dry, tanks, rho, water_volumes)

    A = rigid_body.mass_matrix(m, r_g, I_o) + hydrodynamics.added_mass_matrix(v.hydro, rho)
    motion = hydrodynamics.Motion(u, vv, w, p, q, r, ds, db, dr)
    tau_h = ca.vertcat(*hydrodynamics.forces(v.hydro, rho, motion, speed_width))
    tau_s = hydrostatics.forces(m * g, rho * g * v.displacement, r_g, v.centre_of_buoyancy, phi, theta)
    X_p, K_p = propulsion.hull_forces(v.propeller, rho, u, n)
    tau_p = ca.vertcat(X_p, 0, 0, K_p, 0, 0)
    f = tau_h + tau_s + tau_p - rigid_body.coriolis_forces(m, r_g, I_o, nu)
    if external is not None:
        f = f + external
    nu_dot = rigid_body.solve_mass_matrix(A, f)

    R = kinematics.rotation_body_to_ned(phi, theta, psi)
    pos_dot = ca.mtimes(R, nu[0:3])
    eta_dot = [pos_dot[0], pos_dot[1], pos_dot[2], *kinematics.euler_rates(phi, theta, p, q, r)]
    return eta_dot, nu_dot, m, r_g


def tank_verticality(eta):
    """cos(phi) cos(theta): the downward component of the body z axis, along which every tank's
    water column stands (``tanks.head``)."""
    return ca.cos(eta[3]) * ca.cos(eta[4]) if isinstance(eta[3], (ca.SX, ca.MX)) \
        else math.cos(eta[3]) * math.cos(eta[4])


def port_and_vent_depths(tanks: tuple[TankParams, ...], eta) -> tuple[list, list]:
    """Depths of each tank's flood port and vent outlet: hull depth, pitch and roll."""
    depth, phi, theta = eta[2], eta[3], eta[4]
    ports = [kinematics.point_depth(depth, phi, theta, t.port_position) for t in tanks]
    vents = [kinematics.point_depth(depth, phi, theta, t.vent_outlet_position) for t in tanks]
    return ports, vents


def holding_shaft_speed(v: VesselParams, env: Environment, speed: float) -> float:
    """The shaft speed [rev/s] whose thrust holds the boat at ``speed`` [m/s] straight and
    level (planes and rudder at 0): the surge force X_h(u) + (1 - t) T(u, n) = 0 solved for n
    by bisection on [0, the shaft's largest speed] (thrust grows with n); the largest where even
    that cannot hold it."""
    rho = env.sea_density
    motion = hydrodynamics.Motion(speed, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    drag = float(hydrodynamics.forces(v.hydro, rho, motion)[0])

    def surge(n: float) -> float:
        return drag + float(propulsion.hull_forces(v.propeller, rho, speed, n)[0])
    lo, hi = 0.0, v.limits.shaft_speed
    if speed <= 0.0 or surge(lo) >= 0.0:
        return 0.0
    if surge(hi) <= 0.0:
        return hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if surge(mid) < 0.0 else (lo, mid)
    return 0.5 * (lo + hi)
