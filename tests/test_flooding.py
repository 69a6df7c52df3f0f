"""A breach flooding a compartment (``casualty: flooding``): the orifice law and Boyle's law by
hand, the flood water's weight where the tanks' water formula puts it, a zero breach that
changes nothing, and the refusals of breaches that cannot be."""
import math

import numpy as np
import pytest

from subopt.model import build_model
from subopt.physics import flooding, mass
from subopt.scenario import load_scenario
from subopt.simulate import simulate

from .conftest import SCENARIOS, assert_refused_in_one_line

RISE = SCENARIOS / "emergency_rise.yaml"
RIG = SCENARIOS / "blow_test.yaml"
#: An engine room aft, 300 m^3 and 4 m high, its floor at body z = 3 m, holed in its floor.
ENGINE_ROOM = ("  - flooding:\n"
               "      compartment: {{name: engine_room, centroid_m: [-20.0, 0.0, 1.0], "
               "volume_m3: 300.0, height_m: 4.0}}\n"
               "      breach: {{position_m: [-20.0, 0.0, 3.0], area_m2: {area}}}\n"
               "      at_s: {at}\n")


def flooded(tmp_path, base=RISE, area=0.05, at=0.0, text=None, replace=()):
    s = base.read_text()
    for a, b in replace:
        assert a in s
        s = s.replace(a, b)
    p = tmp_path / "flooded.yaml"
    p.write_text(s + "\ncasualty:\n" + (text or ENGINE_ROOM.format(area=area, at=at)))
    return p


@pytest.fixture(scope="module")
def rig_run(tmp_path_factory):
    """The compartment on the test rig, held at 100 m for 30 s: a 0.05 m^2 hole from 2 s."""
    sc = load_scenario(flooded(tmp_path_factory.mktemp("rig"), RIG, area=0.05, at=2.0))
    return sc, simulate(sc)


def test_a_breach_held_at_constant_depth_follows_the_orifice_law(rig_run):
    """Q = C_d A sqrt(2 dp / rho), dp the sea at the breach (100 m + 3 m) less the air and the
    water's head inside: the first inflow by hand, every later one against the state, to
    0.1 %; nothing flows before the breach opens."""
    sc, r = rig_run
    c, env = sc.floodings[0], sc.environment
    q, vw, t = r["engine_room.inflow_m3_s"], r["engine_room.flood_water_m3"], r.t
    assert np.all(np.abs(q[t < 2.0 - 1e-9]) == 0.0) and np.all(vw[t < 2.0 - 1e-9] == 0.0)
    first = np.argmax(t > 2.0 + 1e-9)   # 0.1 s after: its air 0.04 % compressed
    by_hand = 0.6 * 0.05 * math.sqrt(2.0 * env.sea_density * env.gravity * 103.0
                                     / env.sea_density)
    assert q[first] == pytest.approx(by_hand, rel=1e-3)
    later = np.flatnonzero(t > 2.5)
    exact = [flooding.orifice_inflow(c, env, 103.0, float(vw[i])) for i in later]
    assert np.max(np.abs(q[later] / exact - 1.0)) < 1e-3
    assert vw[-1] > 0.9 * by_hand * 28.0 * 0.9   # it keeps flowing: 28 s at nearly the first rate


def test_the_compartment_air_is_compressed_isothermally(rig_run):
    """Boyle's law: p_a (V - V_w) = p_a0 V at every sample, to 1e-6."""
    sc, r = rig_run
    c = sc.floodings[0]
    p0 = sc.environment.atmospheric_pressure
    pv = r["engine_room.air_pressure_pa"] * (c.volume - r["engine_room.flood_water_m3"])
    assert np.max(np.abs(pv / (p0 * c.volume) - 1.0)) < 1e-6


def test_the_flood_water_stops_where_its_air_balances_the_sea(tmp_path):
    """A large hole at 100 m floods until the trapped air balances the sea at the breach: the
    water then stands at V (1 - p_a0 / p_sea) less what its own head takes, within 1 %."""
    sc = load_scenario(flooded(tmp_path, RIG, area=0.5, at=0.0,
                               replace=(("duration_s: 30.0", "duration_s: 120.0"),)))
    r = simulate(sc)
    c = sc.floodings[0]
    vw = r["engine_room.flood_water_m3"]
    p_sea = sc.environment.sea_pressure(103.0)
    # at balance: p_a0 V / (V - V_w) + rho g H V_w / V = p_sea, solved by bisection
    rho_g = sc.environment.sea_density * sc.environment.gravity
    lo, hi = 0.0, c.volume * (1 - 1e-9)
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        inside = flooding.air_pressure(c, sc.environment, mid) + rho_g * c.height * mid / c.volume
        lo, hi = (mid, hi) if inside < p_sea else (lo, mid)
    assert vw[-1] == pytest.approx(lo, rel=1e-2)
    assert abs(r["engine_room.inflow_m3_s"][-1]) < 1e-3 * np.max(r["engine_room.inflow_m3_s"])
    assert vw[-1] < flooding.balance_volume(c, sc.environment, 103.0)


def test_flood_water_moves_the_centre_of_gravity_as_tank_water_does(tmp_path):
    """50 m^3 in the engine room (floor at z = 3 m, 75 m^2 footprint: 0.667 m deep, its centroid
    at z = 3 - 0.333 m, x = -20 m): m = m_0 + rho 50, r_G = (m_0 r_G0 + rho 50 c) / m, by hand;
    the free model's own mass and centre of gravity are those."""
    sc = load_scenario(flooded(tmp_path, RISE, area=0.05))
    c, v, rho = sc.floodings[0], sc.vessel, sc.environment.sea_density
    tanks = sc.tanks
    dry = mass.dry_boat(v.mass, v.centre_of_gravity, v.radii_of_gyration, tanks + (c,), rho)
    water = [t.volume - t.initial_air_volume for t in tanks] + [50.0]
    m, r_g, _ = mass.mass_properties(dry, tanks + (c,), rho, water)
    mw = rho * 50.0
    centroid = np.array([-20.0, 0.0, 3.0 - 0.5 * 4.0 * 50.0 / 300.0])
    expected = (v.mass * np.array(v.centre_of_gravity) + mw * centroid) / (v.mass + mw)
    assert float(m) == pytest.approx(v.mass + mw, rel=1e-12)
    assert np.allclose(np.array(r_g).ravel(), expected, atol=1e-9)
    # the model: a state with 50 m^3 in the compartment, the tanks as at the start
    model = build_model(sc)
    x = model.x0.copy()
    x[model.index("engine_room.flood_water_m3")] = 50.0
    y = model.output_function()(x, np.zeros(model.u.numel()), [s(0.0) for s in model.inputs])
    names = list(model.outputs)
    cg = [float(y[names.index(k)]) for k in ("cg_x_m", "cg_y_m", "cg_z_m")]
    assert float(y[names.index("mass_kg")]) == pytest.approx(v.mass + mw, rel=1e-9)
    assert np.allclose(cg, expected, atol=1e-6)


def test_a_zero_breach_changes_nothing(tmp_path):
    """The standard rise with a breach of zero area flies as it does without one (to the
    integrator's tolerance: the compartment's state takes part in its error norm)."""
    base = simulate(load_scenario(RISE))
    r = simulate(load_scenario(flooded(tmp_path, RISE, area=0.0)))
    assert r.status == base.status and r.t[-1] == pytest.approx(base.t[-1], abs=1e-6)
    for col in ("depth_m", "roll_deg", "pitch_deg", "mass_kg"):
        b = np.interp(r.t, base.t, base[col])
        assert np.max(np.abs(r[col] - b)) <= 1e-6 * max(1.0, np.max(np.abs(b))), col
    assert np.all(r["engine_room.flood_water_m3"] == 0.0)


def test_flooding_aft_makes_the_boat_heavier_and_trims_it_by_the_stern(tmp_path):
    """The standard rise from 100 m with a 0.2 m^2 hole in the engine room, 20 m aft: the
    150 t it takes weigh on the boat and, 20 m abaft the centre, pitch its bow up beyond the
    intact boat's: their 29 MN m are more than the 12 MN m its BG of 0.4 m can right at most
    (docs/casualties.md)."""
    base = simulate(load_scenario(RISE))
    r = simulate(load_scenario(flooded(tmp_path, RISE, area=0.2)))
    assert r["mass_kg"][-1] > base["mass_kg"][-1] + 1e5
    assert np.max(r["pitch_deg"]) > np.max(base["pitch_deg"]) + 5.0


@pytest.mark.parametrize("text, key, message", [
    (ENGINE_ROOM.format(area=0.05, at=0.0).replace("[-20.0, 0.0, 3.0]", "[-20.0, 0.0, 3.5]"),
     "casualty[0].flooding.breach.position_m", "within the compartment's height"),
    (ENGINE_ROOM.format(area=0.05, at=0.0).replace("[-20.0, 0.0, 1.0]", "[-60.0, 0.0, 1.0]"),
     "casualty[0].flooding.compartment.centroid_m", "inside the hull"),
    (ENGINE_ROOM.format(area=0.05, at=0.0).replace("name: engine_room", "name: MBT3"),
     "casualty[0].flooding.compartment.name", "no tank or other compartment has"),
    (ENGINE_ROOM.format(area=0.05, at=0.0).replace("volume_m3: 300.0", "volume_m3: -1"),
     "casualty[0].flooding.compartment.volume_m3", "expected"),
    (ENGINE_ROOM.format(area=0.05, at=0.0).replace("area_m2", "aera_m2"),
     "casualty[0].flooding.breach.aera_m2", "did you mean"),
])
def test_a_breach_that_cannot_be_is_refused_in_one_line(tmp_path, text, key, message):
    assert_refused_in_one_line(flooded(tmp_path, text=text), key, message)


def test_a_breach_above_the_surface_is_refused(tmp_path):
    p = flooded(tmp_path, RISE, replace=(("depth_m: 100.0          # paper section 4",
                                          "depth_m: 1.0"), ("depth_m: 10.0 ", "depth_m: 0.5 ")),
                text=ENGINE_ROOM.format(area=0.05, at=0.0).replace(
                    "centroid_m: [-20.0, 0.0, 1.0]", "centroid_m: [-20.0, 0.0, -1.0]").replace(
                    "[-20.0, 0.0, 3.0]", "[-20.0, 0.0, -3.0]"))
    assert_refused_in_one_line(p, "casualty[0].flooding.breach.position_m", "under water")
