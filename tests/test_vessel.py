"""The 6-DOF hull coupled to its tanks: equilibria, signs, periods, symmetry, variable mass."""
import dataclasses
import math

import numpy as np
import pytest

from subopt.physics import propulsion
from subopt.simulate import simulate

from .conftest import free

G = 9.81


def sim(sc):
    res = simulate(sc)
    assert res.status in ("completed", "stopped"), res.message
    return res


def self_propulsion_rpm(v, u, rho=1025.0):
    """Shaft speed [rpm] at which (1 - t) T = R at speed u (hand solution of a quadratic)."""
    p, h = v.propeller, v.hydro
    R = 0.5 * rho * h.length ** 2 * h.resistance * u * u
    a0, a1, a2 = p.kt
    k = (1 - p.thrust_deduction) * rho * p.diameter ** 4
    # k (a0 n^2 + a1 n u/D + a2 u^2/D^2) = R
    A, B, C = k * a0, k * a1 * u / p.diameter, k * a2 * u * u / p.diameter ** 2 - R
    n = (-B + math.sqrt(B * B - 4 * A * C)) / (2 * A)
    T, _ = propulsion.thrust_and_torque(p, rho, u, n)
    assert (1 - p.thrust_deduction) * float(T) == pytest.approx(R, rel=1e-9)
    return 60.0 * n


def test_resistance_is_realistic(rise):
    """docs/vessel.md: ~61 kN at 10 kn once the NPS C_d0 is scaled."""
    h = rise.vessel.hydro
    u = 10 * 0.5144
    assert 0.5 * 1025 * h.length ** 2 * h.resistance * u * u == pytest.approx(61e3, rel=0.03)


def test_at_rest_neutral_and_trimmed_stays_put(rise):
    res = sim(free(rise, speed=0.0, stern=0.0, bow=0.0, rpm=0.0, blow={}, duration=60.0,
                   step=1.0, stop_depth=None))
    for c in ("u_mps", "v_mps", "w_mps", "p_degps", "q_degps", "r_degps", "roll_deg", "pitch_deg"):
        assert np.max(np.abs(res[c])) < 1e-8, c
    assert np.max(np.abs(res["depth_m"] - 100.0)) < 1e-8


def test_steady_speed_planes_at_trim_is_straight_and_level(rise):
    rpm = self_propulsion_rpm(rise.vessel, 3.0)
    res = sim(free(rise, speed=3.0, stern=0.0, bow=0.0, rpm=rpm, blow={}, handedness="none",
                   duration=60.0, step=1.0, stop_depth=None))
    # the smooth |u| of the resistance (width 0.01 m/s) shifts it by 6e-6 relative at 3 m/s
    assert np.max(np.abs(res["u_mps"] - 3.0)) < 1e-4
    assert np.max(np.abs(res["depth_m"] - 100.0)) < 1e-6
    assert np.max(np.abs(res["pitch_deg"])) < 1e-6 and np.max(np.abs(res["roll_deg"])) < 1e-6
    assert np.max(np.abs(res["yaw_deg"])) < 1e-6
    assert res["x_m"][-1] == pytest.approx(180.0, rel=1e-6)


def test_a_small_heel_decays_with_the_natural_roll_period(rise):
    """T = 2 pi sqrt(I_xx,total / (W BG)), I_xx,total = m k_x^2 + the roll added inertia.
    Coasting at 0.3 m/s the NPS roll damping K'p u p gives a damping ratio of ~0.2, which
    lengthens the period by ~2 %: the stated tolerance is 4 %."""
    v = rise.vessel
    m = v.mass
    I_total = m * v.radii_of_gyration[0] ** 2 \
        - v.hydro.coefficients["K_pdot"] * 0.5 * 1025 * v.hydro.length ** 5
    T = 2 * math.pi * math.sqrt(I_total / (m * G * v.bg))
    assert T == pytest.approx(12.2, abs=0.2)  # docs/vessel.md: 'a free roll period near 12 s'
    res = sim(free(rise, speed=0.3, roll=2.0, stern=0.0, bow=0.0, rpm=0.0, blow={},
                   handedness="none", duration=40.0, step=0.05, stop_depth=None))
    phi, t = res["roll_deg"], res.t
    up = np.where((phi[:-1] < 0) & (phi[1:] >= 0))[0]
    crossings = t[up] - phi[up] * (t[up + 1] - t[up]) / (phi[up + 1] - phi[up])
    assert len(crossings) >= 2
    period = np.mean(np.diff(crossings))
    assert period == pytest.approx(T, rel=0.04)
    peaks = [np.max(phi[(t >= a) & (t < a + T)]) for a in (0.0, T)]
    assert peaks[1] < 0.8 * peaks[0]  # it decays


def test_symmetric_blowing_without_propeller_torque_does_not_roll(rise):
    res = sim(free(rise, handedness="none"))
    assert np.max(np.abs(res["roll_deg"])) < 1e-9
    assert res["depth_m"][-1] == pytest.approx(10.0, abs=1e-3)


def mirrored(tanks):
    """Port <-> starboard: every tank's y (and its port and vent positions) change sign."""
    flip = lambda p: None if p is None else (p[0], -p[1], p[2])  # noqa: E731
    return tuple(dataclasses.replace(t, centroid=flip(t.centroid),
                                     flood_port_position=flip(t.flood_port_position),
                                     vent_position=flip(t.vent_position)) for t in tanks)


def test_mirror_port_starboard_and_the_roll_changes_sign(rise):
    blow = {"MBT2": 0.8, "MBT3": 0.3, "MBT4": 0.5, "MBT5": 0.2}   # deliberately asymmetric
    a = sim(free(rise, blow=blow, handedness="left"))
    b = sim(free(rise, blow=blow, handedness="right", tanks=mirrored(rise.tanks)))
    assert np.max(np.abs(a["roll_deg"])) > 1.0
    assert len(a.t) == len(b.t)
    np.testing.assert_allclose(b["roll_deg"], -a["roll_deg"], atol=1e-6)
    np.testing.assert_allclose(b["yaw_deg"], -a["yaw_deg"], atol=1e-6)
    np.testing.assert_allclose(b["depth_m"], a["depth_m"], atol=1e-6)


def test_propeller_hand_sets_the_side_of_the_heel(rise):
    left = sim(free(rise, handedness="left", duration=10.0, stop_depth=None))
    right = sim(free(rise, handedness="right", duration=10.0, stop_depth=None))
    assert left["roll_deg"][-1] > 1.0 and right["roll_deg"][-1] < -1.0  # + is starboard down


@pytest.mark.parametrize("stern,bow,sign", [(10.0, 0.0, -1), (-10.0, 0.0, 1), (0.0, 10.0, 1)])
def test_plane_sign_conventions(rise, stern, bow, sign):
    """Positive stern plane (trailing edge down) pitches bow-down; docs/model.md"""
    rpm = self_propulsion_rpm(rise.vessel, 3.0)
    res = sim(free(rise, speed=3.0, stern=stern, bow=bow, rpm=rpm, blow={}, handedness="none",
                   duration=10.0, step=0.5, stop_depth=None))
    assert sign * res["pitch_deg"][-1] > (0.5 if stern else 0.1)   # bow planes are weaker


def test_mass_falls_by_exactly_the_water_expelled(rise):
    res = sim(free(rise, duration=30.0, stop_depth=None))
    expelled = sum(res[f"{t.name}.water_expelled_kg"] for t in rise.tanks)
    np.testing.assert_allclose(rise.vessel.mass - res["mass_kg"], expelled, rtol=0, atol=1e-6 * 3e6)
    assert expelled[-1] > 1e5


def test_flood_ports_follow_depth_pitch_and_roll(rise):
    res = sim(free(rise))
    k = -1
    theta, phi = np.radians(res["pitch_deg"][k]), np.radians(res["roll_deg"][k])
    fwd, aft = rise.tank("MBT2"), rise.tank("MBT4")
    d = res["MBT4.port_depth_m"][k] - res["MBT2.port_depth_m"][k]
    hand = (fwd.centroid[0] - aft.centroid[0]) * math.sin(theta)
    assert d == pytest.approx(hand, rel=1e-9) and d > 10.0   # the pitched boat's aft ports are deeper
    port, stbd = res["MBT2.port_depth_m"][k], res["MBT3.port_depth_m"][k]
    assert stbd - port == pytest.approx(4.0 * math.cos(theta) * math.sin(phi), rel=1e-9)


def test_the_standard_rise_climbs_pitches_up_and_rolls_a_few_degrees(rise):
    """The paper's Figure 1 (scenario 1): it rolls 3-4 deg for most of the rise."""
    res = sim(rise)
    assert res.status == "stopped" and res["depth_m"][-1] == pytest.approx(10.0, abs=1e-3)
    assert 20.0 < res.t[-1] < 80.0
    assert res["pitch_deg"][-1] > 15.0
    late = res["roll_deg"][res.t > 10.0]
    assert np.all((late > 2.0) & (late < 5.0))   # starboard down, a few degrees
    assert res["mass_kg"][-1] < rise.vessel.mass - 150e3


def test_sail_like_kvw_makes_the_rise_roll_unstable(rise):
    from subopt.scenario import load_scenario

    from .conftest import SCENARIOS
    sc = load_scenario(SCENARIOS / "roll_instability.yaml")
    assert sc.vessel.hydro.coefficients["K_vw"] == 0.2
    res = sim(sc)
    base = sim(rise)
    assert np.max(np.abs(res["roll_deg"])) > 5 * np.max(np.abs(base["roll_deg"]))


def test_the_block_solve_of_the_mass_matrix_is_the_linear_solve(rise):
    """A nu_dot = f solved by 3x3 blocks (``solve_mass_matrix``) equals a dense solve: for
    the default boat's A = M_RB + M_A at empty, half and full tanks, and for random
    well-conditioned matrices with the centre of gravity off every axis."""
    import casadi as ca

    from subopt.physics import hydrodynamics, mass, rigid_body

    v, rho = rise.vessel, rise.environment.sea_density
    dry = mass.dry_boat(v.mass, v.centre_of_gravity, v.radii_of_gyration, rise.tanks, rho)
    M_A = np.array(hydrodynamics.added_mass_matrix(v.hydro, rho))
    rng = np.random.default_rng(3)
    cases = []
    for fill in (0.0, 0.5, 1.0):
        m, r_g, I_o = mass.mass_properties(dry, rise.tanks, rho, [fill * t.volume for t in rise.tanks])
        cases.append(np.array(ca.evalf(rigid_body.mass_matrix(m, r_g, I_o))) + M_A)
    for _ in range(5):
        B = rng.normal(size=(6, 6))
        cases.append(B @ B.T + 6 * np.eye(6))   # symmetric positive definite, as A is
    for A in cases:
        f = rng.normal(size=6) * np.array([1e5, 1e5, 1e5, 1e7, 1e7, 1e7])
        x = np.array(ca.evalf(rigid_body.solve_mass_matrix(ca.DM(A), ca.DM(f)))).ravel()
        np.testing.assert_allclose(x, np.linalg.solve(A, f), rtol=1e-10,
                                   atol=1e-12 * np.max(np.abs(x)))
        np.testing.assert_allclose(np.array(ca.evalf(rigid_body.inverse3(ca.DM(A[3:, 3:])))),
                                   np.linalg.inv(A[3:, 3:]), rtol=1e-10, atol=1e-14)


def test_chunked_integration_is_the_segment_by_segment_one(rise, monkeypatch):
    """Ten output samples a call (``simulate.CHUNK``) where the controls stay linear gives the
    rise of one call a sample, within the integrator's global error (measured: 1.4e-4 m of
    depth, 2e-6 deg of roll, 1.9e-5 s in the time to 10 m)."""
    import importlib
    S = importlib.import_module("subopt.simulate")   # the module, not subopt.simulate()
    chunked = S.simulate(rise)
    monkeypatch.setattr(S, "CHUNK", 1)
    single = S.simulate(rise)
    assert chunked.status == single.status == "stopped"
    assert chunked.t[-1] == pytest.approx(single.t[-1], abs=1e-4)
    t = np.linspace(0.0, min(chunked.t[-1], single.t[-1]), 300)
    for col, tol in (("depth_m", 1e-3), ("roll_deg", 1e-4), ("pitch_deg", 1e-4),
                     ("MBT3.tank_air_kg", 1e-2)):
        np.testing.assert_allclose(np.interp(t, chunked.t, chunked[col]),
                                   np.interp(t, single.t, single[col]), atol=tol, err_msg=col)


@pytest.mark.parametrize("old, new, key, words", [
    ("    centroid_m: [22.0, -2.0, 0.0]", "    centroid_m: [22.0, -3.5, 0.0]",
     "tanks[1].centroid_m", "reaches 4.3 m from the hull's axis"),
    ("    centroid_m: [29.0, 0.0, 0.0]", "    centroid_m: [36.0, 0.0, 0.0]",
     "tanks[0].centroid_m", "inside the hull's envelope (x from -35 to 35 m, radius 3.9 m"),
    ("  centre_of_gravity_m: [0.0, 0.0, 0.4]", "  centre_of_gravity_m: [0.0, 0.0, 4.4]",
     "hull.centre_of_gravity_m", "expected a point inside the hull's envelope"),
    ("  radii_of_gyration_m: [3.43, 17.5, 17.5]", "  radii_of_gyration_m: [3.43, 40.0, 17.5]",
     "hull.radii_of_gyration_m", "k_y, k_z at most its half length (35 m)"),
    ("  # displacement_m3 defaults", "  displacement_m3: 3500.0\n  # displacement_m3 defaults",
     "hull.displacement_m3", "does not fit in the hull's envelope"),
    ("    volume_m3: 40.0\n    height_m: 5.0\n    initial_air_volume_m3: 0.40",
     "    volume_m3: 2900.0\n    height_m: 5.0\n    initial_air_volume_m3: 0.40",
     "tanks", "expected less than the hull's displacement"),
])
def test_a_vessel_whose_geometry_does_not_fit_its_hull_is_refused(tmp_path, old, new, key, words):
    """Tanks, their bottles and the centres must lie in the hull's envelope (its length and
    hull.diameter_m), which must hold the displacement: one line at the vessel file's line,
    exit 2."""
    import subprocess
    import sys
    from .conftest import SCENARIOS
    text = (SCENARIOS / "vessels" / "generic_70m.yaml").read_text()
    assert old in text, old
    vessel = tmp_path / "boat.yaml"
    vessel.write_text(text.replace(old, new, 1))
    rise = (SCENARIOS / "emergency_rise.yaml").read_text().replace(
        "vessel: generic_70m", f"vessel: {vessel}")
    (tmp_path / "rise.yaml").write_text(rise)
    r = subprocess.run([sys.executable, "-m", "subopt", "check", str(tmp_path / "rise.yaml")],
                       capture_output=True, text=True)
    assert r.returncode == 2, r.stdout + r.stderr
    line = r.stderr.strip()
    assert len(line.splitlines()) == 1 and line.startswith(f"error: {vessel}:"), line
    assert f": {key}: " in line and words in line, line
