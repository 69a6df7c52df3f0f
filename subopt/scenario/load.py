"""Build a Scenario from its YAML file: every key read, typed, converted to SI and checked.

Each reader below takes one Section and documents its keys in docs/scenario.md. Units are in
the key names; conversions go through ``subopt.units``.
"""
from __future__ import annotations

from pathlib import Path

from .. import units
from ..physics.tanks import Environment, Smoothing, TankParams, VentDischarge, initial_state
from .settings import (INTERPOLATIONS, CaptiveMotion, Scenario, Schedule, SimulationSettings,
                       ValveSchedule)
from .yamlio import Document, Section, load_document, suggest

MOTIONS = ("captive",)
VENT_TARGETS = ("sea", "atmosphere")
VENT_MODELS = ("isentropic", "polynomial", "table")
SMOOTHING_MODES = ("smooth", "exact")


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario file. Raises ScenarioError (one line) on any problem."""
    doc = load_document(path)
    top = Section(doc, (), doc.data)
    name = top.string("name", Path(path).stem)
    description = top.string("description", "")
    environment = read_environment(top.section("environment", None))

    tanks_source: Section = top
    if top.has("vessel"):
        tanks_source = read_vessel_ref(top, Path(path).parent)
    if top.has("tanks") or tanks_source is top:
        tanks_source = top
    tanks = tuple(tanks_source.each("tanks", read_tank))
    if not tanks:
        raise tanks_source.error("tanks", "expected at least one tank")
    names = [t.name for t in tanks]
    for i, n in enumerate(names):
        if n in names[:i]:
            raise tanks_source.doc.error(tanks_source.path + ("tanks", i, "name"),
                                         f"duplicate tank name {n!r}")

    motion = read_motion(top.section("motion"))
    valves = read_valves(top.section("valves", None), names)
    simulation = read_simulation(top.section("simulation", None))
    smoothing = read_smoothing(top.section("smoothing", None))
    top.finish()

    scenario = Scenario(name=name, description=description, source=doc.file,
                        environment=environment, tanks=tanks, motion=motion, valves=valves,
                        simulation=simulation, smoothing=smoothing)
    check_physics(scenario, doc, tanks_source)
    return scenario


def read_vessel_ref(top: Section, base: Path) -> Section:
    """``vessel:`` is a path to a vessel file (relative to the scenario) or an inline mapping."""
    ref = top.raw("vessel")
    if isinstance(ref, str):
        vpath = Path(ref) if Path(ref).is_absolute() else base / ref
        vdoc = load_document(vpath, shown_as=str(vpath))
        vessel = Section(vdoc, (), vdoc.data)
    else:
        vessel = top.sub(("vessel",), ref, "a vessel file name or a mapping")
    vessel.string("name", "vessel")
    vessel.string("description", "")
    vessel.raw("tanks", None)
    vessel.finish()
    return vessel


def read_environment(sec: Section | None) -> Environment:
    if sec is None:
        return Environment()
    d = Environment()
    env = Environment(
        sea_density=sec.number("sea_density_kg_m3", d.sea_density, lo=900.0, hi=1100.0),
        gravity=sec.number("gravity_m_s2", d.gravity, lo=9.7, hi=9.9),
        atmospheric_pressure=units.bar_to_pa(sec.number(
            "atmospheric_pressure_bar", units.pa_to_bar(d.atmospheric_pressure), lo=0.5, hi=1.5)),
        water_temperature=sec.number("water_temperature_K", d.water_temperature, lo=268.0, hi=313.0),
    )
    sec.finish()
    return env


def read_tank(sec: Section) -> TankParams:
    name = sec.string("name")
    centroid = sec.vector("centroid_m", 3)
    volume = sec.number("volume_m3", positive=True)
    height = sec.number("height_m", positive=True)
    air0 = sec.number("initial_air_volume_m3", positive=True)
    air_min = sec.number("minimum_air_volume_m3", min(0.1, 0.5 * air0), positive=True)

    port = sec.section("flood_port")
    port_area = port.number("area_m2", positive=True)
    port_ch = port.number("effective_area_coefficient", 1.0, positive=True, hi=1.0)
    port_loss = port.number("loss_coefficient", 0.0, nonnegative=True)
    port_pos = port.vector("position_m", 3, None)
    port.finish()

    vent = sec.section("vent")
    vent_area = vent.number("area_m2", positive=True)
    vent_to = vent.string("discharges_to", "sea", VENT_TARGETS)
    vent_pos = vent.vector("position_m", 3, None)
    dis = vent.section("discharge", None)
    discharge = read_discharge(dis) if dis is not None else VentDischarge()
    vent.finish()

    bottle = sec.section("bottle")
    b_vol = bottle.number("volume_m3", positive=True)
    b_p = units.bar_to_pa(bottle.number("pressure_bar", positive=True))
    b_t = bottle.number("temperature_K", positive=True, lo=200.0, hi=400.0)
    bottle.finish()

    blow = sec.section("blow_valve")
    throat = blow.number("throat_area_m2", positive=True)
    blow_cd = blow.number("discharge_coefficient", 1.0, positive=True, hi=1.0)
    blow.finish()
    sec.finish()

    if air0 >= volume:
        raise sec.error("initial_air_volume_m3",
                        f"expected less than the tank volume ({volume:g} m^3), got {air0:g}")
    if air_min >= air0:
        raise sec.error("minimum_air_volume_m3",
                        f"expected less than initial_air_volume_m3 ({air0:g}), got {air_min:g}")
    return TankParams(
        name=name, centroid=centroid, volume=volume, height=height, initial_air_volume=air0,
        minimum_air_volume=air_min, flood_port_area=port_area, flood_port_effective_area=port_ch,
        flood_port_loss=port_loss, vent_area=vent_area, vent_discharge=discharge, vent_to=vent_to,
        bottle_volume=b_vol, bottle_pressure=b_p, bottle_temperature=b_t,
        blow_throat_area=throat, blow_discharge_coefficient=blow_cd,
        flood_port_position=port_pos, vent_position=vent_pos)


def read_discharge(sec: Section) -> VentDischarge:
    model = sec.string("model", "isentropic", VENT_MODELS)
    if model == "isentropic":
        out = VentDischarge(model, coefficient=sec.number("coefficient", 0.6, positive=True, hi=1.0))
    elif model == "polynomial":
        out = VentDischarge(model, polynomial=sec.numbers("coefficients"))
    else:
        ratio = sec.numbers("pressure_ratio", min_len=2, lo=0.0, hi=1.0)
        mu = sec.numbers("mu", min_len=2, nonnegative=True)
        if any(b <= a for a, b in zip(ratio, ratio[1:])):
            raise sec.error("pressure_ratio", "expected strictly increasing ratios")
        if len(mu) != len(ratio):
            raise sec.error("mu", f"expected {len(ratio)} values (one per pressure_ratio), got {len(mu)}")
        out = VentDischarge(model, table_ratio=ratio, table_mu=mu)
    sec.finish()
    return out


def read_schedule(parent: Section, key: str, default: float | None, *, lo: float | None = None,
                  hi: float | None = None, nonnegative: bool = False) -> Schedule:
    """A constant number, or a table ``{t_s: [...], value: [...], interpolation: linear|hold}``."""
    raw = parent.raw(key, default)
    if not isinstance(raw, dict):
        return Schedule.constant(parent.number(key, default, lo=lo, hi=hi, nonnegative=nonnegative))
    sec = parent.section(key)
    ts = sec.numbers("t_s", nonnegative=True)
    vs = sec.numbers("value", lo=lo, hi=hi, nonnegative=nonnegative)
    interp = sec.string("interpolation", "linear", INTERPOLATIONS)
    sec.finish()
    if any(b <= a for a, b in zip(ts, ts[1:])):
        raise sec.error("t_s", "expected strictly increasing times")
    if len(vs) != len(ts):
        raise sec.error("value", f"expected {len(ts)} values (one per time in t_s), got {len(vs)}")
    return Schedule(ts, vs, interp)


def read_motion(sec: Section) -> CaptiveMotion:
    sec.string("type", "captive", MOTIONS)
    depth = read_schedule(sec, "depth_m", None, nonnegative=True)
    sec.finish()
    return CaptiveMotion(depth=depth)


def read_valves(sec: Section | None, names: list[str]) -> dict[str, ValveSchedule]:
    out = {n: ValveSchedule() for n in names}
    if sec is None:
        return out
    for tank in sec.value:
        if tank not in names:
            raise sec.error(tank, f"no tank named {tank!r}{suggest(tank, names)}; "
                                  f"tanks are: {', '.join(names)}")
        v = sec.section(tank)
        out[tank] = ValveSchedule(blow=read_schedule(v, "blow", 0.0, lo=0.0, hi=1.0),
                                  vent=read_schedule(v, "vent", 0.0, lo=0.0, hi=1.0))
        v.finish()
    return out


def read_simulation(sec: Section | None) -> SimulationSettings:
    if sec is None:
        return SimulationSettings()
    d = SimulationSettings()
    out = SimulationSettings(
        duration=sec.number("duration_s", d.duration, positive=True),
        output_step=sec.number("output_step_s", d.output_step, positive=True),
        relative_tolerance=sec.number("relative_tolerance", d.relative_tolerance, positive=True, hi=1e-2),
        absolute_tolerance=sec.number("absolute_tolerance", d.absolute_tolerance, positive=True, hi=1e-2),
    )
    sec.finish()
    if out.output_step > out.duration:
        raise sec.error("output_step_s", f"expected at most duration_s ({out.duration:g}), "
                                          f"got {out.output_step:g}")
    return out


def read_smoothing(sec: Section | None) -> Smoothing:
    if sec is None:
        return Smoothing()
    mode = sec.string("mode", "smooth", SMOOTHING_MODES)
    d = Smoothing()
    out = Smoothing(
        flood_port_dp=sec.number("flood_port_dp_pa", d.flood_port_dp, positive=True),
        nozzle_ratio=sec.number("nozzle_ratio", d.nozzle_ratio, positive=True, hi=0.1),
        tank_volume=sec.number("tank_volume_m3", d.tank_volume, positive=True),
        bottle_mass=sec.number("bottle_mass_kg", d.bottle_mass, positive=True),
    )
    sec.finish()
    return Smoothing.exact() if mode == "exact" else out


def check_physics(s: Scenario, doc: Document, tanks_source: Section) -> None:
    """Values that are each valid but together physically impossible."""
    depth0 = s.motion.depth(0.0)
    for i, t in enumerate(s.tanks):
        port_depth = depth0 + t.port_position[2]
        _, _, p_b0 = initial_state(t, s.environment, port_depth)
        if t.bottle_pressure <= p_b0:
            raise tanks_source.doc.error(
                tanks_source.path + ("tanks", i, "bottle", "pressure_bar"),
                f"the bottle ({units.pa_to_bar(t.bottle_pressure):g} bar) is below the tank "
                f"pressure at {depth0:g} m ({units.pa_to_bar(p_b0):.2f} bar): it cannot blow")
