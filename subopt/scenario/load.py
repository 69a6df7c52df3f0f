"""Build a Scenario from its YAML file: every key read, typed, converted to SI and checked.

Each reader below takes one Section and documents its keys in docs/scenario.md. Units are in
the key names; conversions go through ``subopt.units``.
"""
from __future__ import annotations

import dataclasses
import re
import warnings
from pathlib import Path

from .. import units
from ..errors import ScenarioWarning
from ..physics import hydrodynamics, kinematics, propulsion
from ..physics.actuators import ActuatorLimits
from ..physics.flooding import Flooding
from ..physics.tanks import Environment, Smoothing, TankParams, VentDischarge
from ..physics.vessel import VesselParams
from . import casualties, consistency
from . import recovery as recovery_plan
from .declare import SectionReader, read_declared
from .settings import (FAILURES, INTERPOLATIONS, Actuators, CaptiveMotion, Disturbance, Fault,
                       FreeMotion, MpcSettings, Noise, ObjectiveWeights, Optimisation, Plant,
                       Recovery, Robust, RobustCase, Scenario, Schedule, SimulationSettings,
                       StopConditions, VENT_MODEL_KEYS, ValveSchedule, keys_of)
from .yamlio import REQUIRED, Document, Section, format_path, load_document, suggest

MOTIONS = ("captive", "free")
SMOOTHING_MODES = ("smooth", "exact")


#: A scenario's name is its default results folder (results/NAME): one folder name, so a
#: scenario file cannot send its results elsewhere ('../..') or hide them ('.x').
SCENARIO_NAME = re.compile(r"\w[\w .,+()-]*")
#: A tank's name is in column names (NAME.blow) and figure titles: letters,
#: digits, '_' and '-', no '.' (it separates the tank from the column).
TANK_NAME = re.compile(r"[A-Za-z0-9_-]+")


def name_like(sec: Section, key: str, pattern: re.Pattern, what: str,
              default=REQUIRED) -> str:
    """A name that goes into file or column names, checked against ``pattern``; a default
    (the scenario file's own name) is checked too."""
    given = sec.has(key)
    name = sec.string(key, default)
    if not pattern.fullmatch(name) or len(name) > 100:
        hint = "" if given else ": none is given, and the file's name is not one; give it a name"
        raise sec.error(key, f"expected {what}, at most 100 characters, got {name!r}{hint}")
    return name


#: The scenarios and vessels installed with subopt, reachable by name.
SHIPPED = Path(__file__).resolve().parents[1] / "shipped"


#: Folders of shipped scenarios reachable as ``FOLDER/NAME`` (``mpc/bottle_failure``).
SHIPPED_FOLDERS = ("mpc", "casualty")


def shipped(name: str, folder: Path = SHIPPED) -> Path | None:
    """A shipped file by its name (``emergency_rise``, ``generic_70m.yaml``, or in a folder of
    ``SHIPPED_FOLDERS``: ``mpc/bottle_failure``), or None: a plain name only, never a path."""
    sub, _, rest = name.partition("/")
    if folder == SHIPPED and sub in SHIPPED_FOLDERS and rest:
        return shipped(rest, folder / sub)
    if not name or "/" in name or "\\" in name or name.startswith("."):
        return None
    for candidate in (folder / name, folder / f"{name}.yaml"):
        if candidate.is_file():
            return candidate
    return None


def shipped_names(folder: Path = SHIPPED) -> list[str]:
    names = sorted(p.stem for p in folder.glob("*.yaml"))
    if folder == SHIPPED:
        names += [f"{sub}/{n}" for sub in SHIPPED_FOLDERS for n in shipped_names(folder / sub)]
    return names


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario file, by path or by the name of a shipped one
    (``emergency_rise``). Raises ScenarioError (one line) on any problem."""
    path = resolve(path)
    doc = load_document(path, hint=f"; or a shipped scenario: {', '.join(shipped_names())}")
    return scenario_of(doc, path)


def resolve(path: str | Path) -> str | Path:
    """The file a scenario argument names: the path as given, or the shipped scenario of that
    name."""
    if not Path(path).exists() and (found := shipped(str(path))) is not None:
        return found
    return path


def scenario_of(doc: Document, path: str | Path) -> Scenario:
    """The scenario of a parsed file (``doc``, possibly changed from the file's own data, as a
    sweep's case is); ``path``: the file, against which relative paths are resolved."""
    top = Section(doc, (), doc.data)
    name = name_like(top, "name", SCENARIO_NAME, "a name usable as a folder name: letters, "
                     "digits, spaces and _ . , + - ( ), beginning with a letter or digit",
                     Path(path).stem)
    description = top.string("description", "")
    environment = read_environment(top.section("environment", None))

    vessel, tanks_source = None, top
    if top.has("vessel"):
        vessel, tanks_source = read_vessel_ref(top, Path(path).parent, environment)
    if top.has("tanks"):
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
    if isinstance(motion, FreeMotion) and vessel is None:
        raise top.error("motion", "free motion needs a hull: give a 'vessel' (file or mapping)")
    actuators = read_actuators(top.section("actuators", None))
    stop = read_stop(top.section("stop", None), motion)
    valves = read_valves(top.section("valves", None), names)
    simulation = read_simulation(top.section("simulation", None))
    smoothing = read_smoothing(top.section("smoothing", None))
    opt_sec = top.section("optimisation", None)
    robust_sec = None if opt_sec is None else opt_sec.section("robust", None)
    optimisation = read_optimisation(opt_sec, names)
    if opt_sec is not None and opt_sec.has("actuators"):
        optimisation = dataclasses.replace(optimisation, actuators=read_free_actuators(
            opt_sec.section("actuators"), vessel, actuators))
    plant = read_plant(top.section("plant", None), Path(path).parent, environment, motion, tanks,
                       vessel)
    if robust_sec is not None:
        free = tuple(f"{tank}.{kind}" for tank, kinds in optimisation.valves.items()
                     for kind, bounds in kinds.items() if bounds is not None
                     and not (kind == "vent" and optimisation.controls == "blow"))
        robust = read_robust(robust_sec, Path(path).parent, environment, motion, tanks, vessel,
                             free)
        optimisation = dataclasses.replace(optimisation, robust=robust)
    mpc = read_mpc(top.section("mpc", None), optimisation)
    casualty_list = read_casualties(top, vessel, actuators, optimisation, tanks, motion,
                                    environment)
    recovery = read_recovery(top, motion, casualty_list, stop, optimisation)
    if recovery is not None:
        at = recovery_plan.detection_time(recovery, casualty_list)
        valves, actuators = recovery_plan.before_detection(valves, actuators, at, vessel,
                                                           environment, motion.speed)
        stop = StopConditions(depth=recovery.stop_depth if recovery.stop_depth is not None
                              else stop.depth)
        optimisation = dataclasses.replace(
            optimisation, free_from=at, depth_max=recovery.depth_max,
            pitch_max=recovery.pitch_max,
            soft=tuple(dict.fromkeys((*optimisation.soft, "pitch", "depth"))))
    if vessel is not None:
        actuators = casualties.applied(actuators, casualty_list, vessel.limits)
    top.finish()

    scenario = Scenario(name=name, description=description, source=doc.file,
                        environment=environment, tanks=tanks, motion=motion, valves=valves,
                        simulation=simulation, smoothing=smoothing, vessel=vessel,
                        actuators=actuators, stop=stop, optimisation=optimisation,
                        plant=plant, mpc=mpc, casualties=casualty_list, recovery=recovery)
    # the tanks' errors at their own file's lines (the vessel file's, when they come from it)
    found = consistency.check(scenario, doc, tanks_source.doc, tanks_source.path)
    for w in found:
        warnings.warn(w, ScenarioWarning, stacklevel=2)
    return dataclasses.replace(scenario, warnings=tuple(found),
                               key_lines={format_path(p): n for p, n in doc.lines.items()})


def read_vessel_ref(top: Section, base: Path, env: Environment,
                    own: VesselParams | None = None) -> tuple[VesselParams, Section]:
    """``vessel:`` is a path to a vessel file (relative to the scenario), a mapping
    ``{file: PATH, scaled_coefficients: {...}, propeller_handedness: ...}`` that changes a few
    values of that file, or an inline vessel mapping (with ``hull``). Where ``own`` (the
    scenario's vessel) is given, a mapping of changes alone changes it (a plant, a case)."""
    ref = top.raw("vessel")
    if own is not None and isinstance(ref, dict) and "file" not in ref and "hull" not in ref:
        changes = top.section("vessel")
        return changed_vessel(own, changes), changes
    changes: Section | None = None
    if isinstance(ref, dict) and "file" in ref:
        changes = top.section("vessel")
        ref = changes.string("file")
    if isinstance(ref, str):
        vpath = Path(ref) if Path(ref).is_absolute() else base / ref
        if not vpath.exists() and (found := shipped(ref, SHIPPED / "vessels")) is not None:
            vpath = found   # a shipped vessel by name: vessel: generic_70m
        if not vpath.exists():   # name the scenario and its key, not only the missing file
            where, key = (changes, "file") if changes is not None else (top, "vessel")
            names = ", ".join(shipped_names(SHIPPED / "vessels"))
            raise where.error(key, f"no such vessel file {vpath} (shipped vessels: {names})")
        vdoc = load_document(vpath, shown_as=str(vpath))
        sec = Section(vdoc, (), vdoc.data)
    else:
        sec = top.sub(("vessel",), ref, "a vessel file name or a mapping")
    vessel = read_vessel(sec, env)
    if changes is not None:
        vessel = changed_vessel(vessel, changes)
    return vessel, sec


def changed_vessel(vessel: VesselParams, changes: Section) -> VesselParams:
    """``vessel`` with the changes of a mapping: ``scaled_coefficients`` (some of them) and
    ``propeller_handedness``."""
    extra = changes.section("scaled_coefficients", None)
    coeffs = dict(vessel.hydro.coefficients)
    if extra is not None:
        coeffs.update(read_coefficients(extra))
    hand = changes.string("propeller_handedness", vessel.propeller.handedness,
                          propulsion.HANDEDNESS)
    changes.known.add("file")
    changes.finish()
    return dataclasses.replace(
        vessel, hydro=dataclasses.replace(vessel.hydro, coefficients=coeffs),
        propeller=dataclasses.replace(vessel.propeller, handedness=hand))


def read_coefficients(sec: Section, scale: float = 1.0) -> dict[str, float]:
    out = {}
    for key in sec.value:
        if key not in hydrodynamics.ALLOWED:
            raise sec.error(key, f"unknown coefficient{suggest(key, hydrodynamics.ALLOWED)}")
        out[key] = scale * sec.number(key)
    return out


def read_vessel(sec: Section, env: Environment) -> VesselParams:
    """A vessel: its declared keys (``settings.DECLARED``: hull, resistance, crossflow strips,
    propeller), its coefficients (``coefficient_scale`` times ``coefficients``, then
    ``scaled_coefficients`` as they are) and the checks across keys. Its ``tanks`` are read by
    the scenario's loader."""
    name = sec.string("name", "vessel")
    description = sec.string("description", "")
    reader = SectionReader(sec)
    reader.expect("hydrodynamics", "coefficient_scale", "coefficients", "scaled_coefficients")
    hull = reader.read(VesselParams, keys_of(VesselParams))
    hydro = reader.read(hydrodynamics.HydroParams, keys_of(hydrodynamics.HydroParams))
    cross = reader.read(hydrodynamics.CrossflowParams, keys_of(hydrodynamics.CrossflowParams))
    prop = propulsion.PropellerParams(**reader.read(propulsion.PropellerParams,
                                                    keys_of(propulsion.PropellerParams)))
    limits = ActuatorLimits(**reader.read(ActuatorLimits, keys_of(ActuatorLimits)))
    if any(k <= 0 for k in hull["radii_of_gyration"]):
        raise reader.sub("hull").error("radii_of_gyration_m", "expected three positive numbers, "
                                       f"got {list(hull['radii_of_gyration'])}")
    if hull["displacement"] is None:
        hull["displacement"] = hull["mass"] / env.sea_density
    length = hydro["length"]
    cross["x_aft"] = -0.5 * length if cross["x_aft"] is None else cross["x_aft"]
    cross["x_fwd"] = 0.5 * length if cross["x_fwd"] is None else cross["x_fwd"]
    if cross["x_fwd"] <= cross["x_aft"]:
        raise reader.sub("hydrodynamics.crossflow").error("x_fwd_m", "expected x_fwd_m > x_aft_m")
    hyd = reader.require("hydrodynamics")
    scale = hyd.number("coefficient_scale", 1.0, positive=True)
    coeffs = read_coefficients(hyd.section("coefficients"), scale)
    scaled = hyd.section("scaled_coefficients", None)
    if scaled is not None:
        coeffs.update(read_coefficients(scaled))
    sec.has("tanks")   # read by the scenario's loader, unless the scenario has its own
    reader.finish()
    vessel = VesselParams(
        name=name, description=description, **hull,
        hydro=hydrodynamics.HydroParams(length=length, coefficients=coeffs,
                                        resistance=scale * hydro["resistance"],
                                        crossflow=hydrodynamics.CrossflowParams(**cross)),
        propeller=prop, limits=limits)
    _check_hull(vessel, reader.sub("hull"))
    return vessel


def _check_hull(v: VesselParams, hull: Section) -> None:
    """What a naval architect would call impossible in a hull: a centre of gravity or of
    buoyancy outside it, a displacement its envelope cannot hold (``VesselParams.envelope``:
    the cylinder of its length and largest diameter)."""
    env = v.envelope
    shape = (f"the hull's envelope (x from {env.x_aft:g} to {env.x_fwd:g} m, radius "
             f"{env.radius:g} m)")
    for key, point in (("centre_of_gravity_m", v.centre_of_gravity),
                       ("centre_of_buoyancy_m", v.centre_of_buoyancy)):
        if not env.holds(point):
            raise hull.error(key, f"expected a point inside {shape}, got {list(point)}")
    kx, ky, kz = v.radii_of_gyration
    half = 0.5 * (env.x_fwd - env.x_aft)
    if kx > env.radius or max(ky, kz) > half:
        # no mass inside the envelope has a radius of gyration beyond its radius (about x) or
        # its half length (about y and z)
        raise hull.error("radii_of_gyration_m", f"expected k_x at most the hull's radius "
                         f"({env.radius:g} m) and k_y, k_z at most its half length ({half:g} m), "
                         f"got {list(v.radii_of_gyration)}")
    if v.displacement > env.volume:
        key = "displacement_m3" if hull.has("displacement_m3") else "mass_kg"
        raise hull.error(key, f"a displacement of {v.displacement:.0f} m^3 does not fit in "
                         f"{shape}, which holds {env.volume:.0f} m^3: expected a larger "
                         "diameter_m or length_m, or less displacement")


def read_environment(sec: Section | None) -> Environment:
    return read_declared(Environment, sec, keys_of(Environment))


def read_tank(sec: Section) -> TankParams:
    """One tank: its declared keys (``settings.DECLARED[TankParams]``), its name, its vent's
    discharge law and the checks across keys."""
    name = name_like(sec, "name", TANK_NAME, "a tank name of letters, digits, _ and -")
    reader = SectionReader(sec)
    values = reader.read(TankParams, keys_of(TankParams))
    reader.require("vent")
    discharge = read_discharge(reader.sub("vent.discharge"),
                               reader.read(VentDischarge, keys_of(VentDischarge)))
    reader.finish()
    air0, volume = values["initial_air_volume"], values["volume"]
    if values["minimum_air_volume"] is None:
        values["minimum_air_volume"] = min(0.1, 0.5 * air0)
    if air0 >= volume:
        raise sec.error("initial_air_volume_m3",
                        f"expected less than the tank volume ({volume:g} m^3), got {air0:g}")
    if values["minimum_air_volume"] >= air0:
        raise sec.error("minimum_air_volume_m3", f"expected less than initial_air_volume_m3 "
                        f"({air0:g}), got {values['minimum_air_volume']:g}")
    return TankParams(name=name, vent_discharge=discharge, **values)


def read_discharge(sec: Section | None, values: dict) -> VentDischarge:
    """The vent's discharge law from its declared keys (``values``), checked across them: only
    its model's keys, a polynomial's coefficients given, a table's ratios in [0, 1] and
    increasing with one μ >= 0 each."""
    model = values["model"]
    if sec is None:
        return VentDischarge(**values)
    keys = keys_of(VentDischarge)
    for name, k in keys.items():
        last = k.key.rsplit(".", 1)[-1]
        if name != "model" and sec.raw(last, None) is not None \
                and last not in VENT_MODEL_KEYS[model]:
            raise sec.error(last, f"a key of model {_model_of(last)!r}: expected one of "
                            f"{', '.join(VENT_MODEL_KEYS[model])} with model {model!r}")
    if model == "polynomial" and not values["polynomial"]:
        sec.raw("coefficients")   # missing: said as a missing required key
    if model == "table":
        ratio = sec.numbers("pressure_ratio", min_len=2, lo=0.0, hi=1.0)
        mu = sec.numbers("mu", min_len=2, nonnegative=True)
        if any(b <= a for a, b in zip(ratio, ratio[1:])):
            raise sec.error("pressure_ratio", "expected strictly increasing ratios")
        if len(mu) != len(ratio):
            raise sec.error("mu", f"expected {len(ratio)} values (one per pressure_ratio), got {len(mu)}")
    return VentDischarge(**values)


def _model_of(key: str) -> str:
    return next(m for m, keys in VENT_MODEL_KEYS.items() if key in keys)


def read_schedule(parent: Section, key: str, default: float | None, *, lo: float | None = None,
                  hi: float | None = None, nonnegative: bool = False) -> Schedule:
    """A constant number, or a table ``{t_s: [...], value: [...], interpolation: linear|hold}``.
    ``default=None`` means the key is required."""
    if default is None:
        default = REQUIRED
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


def read_motion(sec: Section) -> CaptiveMotion | FreeMotion:
    kind = sec.string("type", "captive", MOTIONS)
    if kind == "captive":
        depth = read_schedule(sec, "depth_m", None, nonnegative=True)
        sec.finish()
        return CaptiveMotion(depth=depth)
    reader = SectionReader(sec)
    motion = FreeMotion(**reader.read(FreeMotion))
    reader.finish()
    return motion


def read_actuators(sec: Section | None) -> Actuators:
    """Planes and rudder in degrees (limited to +-35), shaft speed in rpm (>= 0)."""
    if sec is None:
        return Actuators()
    def angle(key: str) -> Schedule:
        s = read_schedule(sec, key, 0.0, lo=-35.0, hi=35.0)
        return Schedule(s.times, tuple(units.deg_to_rad(v) for v in s.values), s.interpolation)
    out = Actuators(stern_planes=angle("stern_planes_deg"), bow_planes=angle("bow_planes_deg"),
                    rudder=angle("rudder_deg"))
    rpm = read_schedule(sec, "propeller_rpm", 0.0, lo=0.0, hi=600.0)
    out = dataclasses.replace(out, shaft_speed=Schedule(
        rpm.times, tuple(units.rpm_to_rev_per_s(v) for v in rpm.values), rpm.interpolation))
    sec.finish()
    return out


def read_casualties(top: Section, vessel, actuators: Actuators, opt, tanks, motion,
                    environment) -> tuple:
    """``casualty:``, a list of mappings of one kind each (``casualties.KINDS``): each read by
    its declared keys and refused where it cannot be: a jam beyond the planes' travel, a jam
    of planes the optimisation frees (a plan for a jammed plane is not posed yet), a shaft
    speed beyond the shaft's, a stepped schedule before the casualty's time; a breach out of
    the water, outside its compartment's height or the hull, a compartment named as a tank."""
    out = []
    for path, entry in top.items("casualty", []):
        sec = top.sub(path, entry, "a mapping of one casualty (plane_jam: {...}, "
                                   "propulsion_loss: {...} or flooding: {...})")
        keys = list(entry)
        if len(keys) != 1 or keys[0] not in casualties.KINDS:
            bad = next((k for k in keys if k not in casualties.KINDS), keys[-1] if keys else None)
            raise sec.error(bad, "expected one casualty of the kinds "
                                 f"{', '.join(casualties.KINDS)}{suggest(str(bad), casualties.KINDS)}")
        kind = keys[0]
        inner = sec.section(kind)
        if kind == "flooding":
            c = read_flooding(inner, vessel, tanks, motion, environment,
                              [o.name for o in out if isinstance(o, Flooding)])
        else:
            if vessel is None:
                raise sec.error(kind, "a casualty of the planes or the shaft acts on a hull: "
                                      "expected a vessel (free motion)")
            c = read_declared(casualties.KINDS[kind], inner, keys_of(casualties.KINDS[kind]))
            _check_casualty(c, inner, vessel, actuators, opt)
        out.append(c)
    return tuple(out)


def read_recovery(top: Section, motion, casualty_list: tuple, stop, opt) -> Recovery | None:
    """``recovery:``: its declared keys, refused without a casualty or a hull, with a collapse
    depth above the start, without a depth to reach, or (optimal) detected after the horizon."""
    sec = top.section("recovery", None)
    if sec is None:
        return None
    rec = read_declared(Recovery, sec)
    if not isinstance(motion, FreeMotion):
        raise top.error("recovery", "a recovery is a rise: expected free motion with a vessel")
    if not casualty_list:
        raise top.error("recovery", "expected a casualty to recover from (casualty: [...])")
    if rec.depth_max <= motion.depth:
        raise sec.error("depth_max_m", f"expected a depth below the start ({motion.depth:g} m), "
                                       f"got {rec.depth_max:g}")
    target = rec.stop_depth if rec.stop_depth is not None else stop.depth
    if target is None:
        raise sec.error("stop_depth_m", "expected the depth a recovered run reaches "
                                        "(recovery.stop_depth_m or stop.depth_m)")
    if target >= motion.depth:
        raise sec.error("stop_depth_m", f"expected a depth above the start ({motion.depth:g} m) "
                                        f"for a rise, got {target:g}")
    at = recovery_plan.detection_time(rec, casualty_list)
    if rec.procedure == "optimal" and at >= opt.horizon:
        raise sec.error("detection_delay_s", f"the detection at {at:g} s leaves the optimal "
                        f"procedure nothing to plan: expected it before optimisation.horizon_s "
                        f"({opt.horizon:g} s)")
    return rec


def read_flooding(sec: Section, vessel, tanks, motion, environment, taken: list) -> Flooding:
    """One breach: its declared keys (``settings.DECLARED[Flooding]``), the compartment's name,
    and the checks that need the hull, the tanks and the start."""
    reader = SectionReader(sec)
    values = reader.read(Flooding, keys_of(Flooding))
    comp = reader.require("compartment")
    name = name_like(comp, "name", TANK_NAME, "a compartment name of letters, digits, _ and -")
    reader.finish()
    if name in [t.name for t in tanks] or name in taken:
        raise comp.error("name", f"expected a name no tank or other compartment has, got {name!r}")
    c = Flooding(name=name, **values)
    z0, z1 = c.centroid[2] - 0.5 * c.height, c.centroid[2] + 0.5 * c.height
    if not z0 - 1e-9 <= c.breach_position[2] <= z1 + 1e-9:
        raise sec.error("breach.position_m", f"expected the breach within the compartment's "
                        f"height (body z {z0:g} to {z1:g} m), got z = {c.breach_position[2]:g}")
    if vessel is not None:
        env = vessel.envelope
        if not env.holds(c.centroid, 0.5 * c.height) or c.volume >= env.volume:
            raise sec.error("compartment.centroid_m", f"expected a compartment inside the hull "
                            f"(x {env.x_aft:g} to {env.x_fwd:g} m, within {env.radius:g} m of "
                            f"the axis, height included, smaller than the hull)")
        if not env.holds(c.breach_position):
            raise sec.error("breach.position_m", "expected the breach on the hull (within its "
                            "length and diameter)")
    depth = _breach_depth(c, motion)
    if depth <= 0.0:
        raise sec.error("breach.position_m", f"expected a breach under water: at the start it "
                        f"is {-depth:.2f} m above the surface")
    if c.air_pressure is not None and c.air_pressure >= environment.sea_pressure(depth):
        raise sec.error("compartment.air_pressure_bar", "expected less than the sea's pressure "
                        f"at the breach ({units.from_si(environment.sea_pressure(depth), 'bar'):.2f}"
                        " bar): no water would enter")
    return c


def _breach_depth(c: Flooding, motion) -> float:
    """The breach's depth [m] at the start (the hull's depth, pitch and roll)."""
    if isinstance(motion, FreeMotion):
        return float(kinematics.point_depth(motion.depth, motion.roll, motion.pitch,
                                            c.breach_position))
    return float(motion.depth(0.0) + c.breach_position[2])


def _check_casualty(c, sec: Section, vessel, actuators: Actuators, opt) -> None:
    lo, hi, _ = vessel.limits.of(c.actuator)
    value = casualties.target(c)
    key = "angle_deg" if isinstance(c, casualties.PlaneJam) else "rpm"
    if not lo - 1e-12 <= value <= hi + 1e-12:
        unit = "deg" if key == "angle_deg" else "rpm"
        raise sec.error(key, f"expected a value within the vessel's {c.actuator.replace('_', ' ')}"
                             f" limits ({units.from_si(lo, unit):g} to {units.from_si(hi, unit):g}"
                             f" {unit}), got {units.from_si(value, unit):g}")
    if c.actuator in opt.actuators:
        raise sec.error(None, f"the {c.actuator.replace('_', ' ')} are free in the optimisation "
                              "(optimisation.actuators): a plan for them once they fail is not "
                              "posed yet; expected them on their schedule")
    s = getattr(actuators, c.actuator)
    if s.interpolation == "hold" and any(0.0 < t < c.at for t in s.times):
        raise sec.error("at_s", f"the {c.actuator.replace('_', ' ')}' schedule steps before "
                                "the casualty: expected a constant or a linear table")


def read_stop(sec: Section | None, motion) -> StopConditions:
    stop = read_declared(StopConditions, sec)
    if stop.depth is not None:
        if not isinstance(motion, FreeMotion):
            raise sec.error("depth_m", "a stop depth needs free motion (motion.type: free)")
        if stop.depth >= motion.depth:
            raise sec.error("depth_m", f"expected a depth above the start ({motion.depth:g} m) "
                                       f"for a rise, got {stop.depth:g}")
    return stop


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
    out = read_declared(SimulationSettings, sec)
    if out.output_step > out.duration:
        raise sec.error("output_step_s", f"expected at most duration_s ({out.duration:g}), "
                                          f"got {out.output_step:g}")
    return out


def read_smoothing(sec: Section | None, defaults: Smoothing | None = None) -> Smoothing:
    """The smoothing widths, a key left out taking its width in ``defaults`` (the
    simulation's unless given: the NLP's for ``optimisation.smoothing``); ``mode: exact`` is
    the non-smooth model (all widths zero)."""
    defaults = defaults or Smoothing()
    if sec is None:
        return defaults
    mode = sec.string("mode", "smooth", SMOOTHING_MODES)
    reader = SectionReader(sec)
    out = Smoothing(**reader.read(Smoothing, keys_of(Smoothing), defaults))
    reader.finish()
    return Smoothing.exact() if mode == "exact" else out


def _number_if_numeric(v):
    """YAML 1.1 reads 1.0e10 (no exponent sign) as text; solver options want the number."""
    if isinstance(v, str):
        try:
            return float(v)
        except ValueError:
            return v
    return v


def read_free_valves(sec: Section | None, names: list[str]) -> dict:
    """``optimisation.valves``: TANK: {blow: [lo, hi] or fixed, vent: ...}."""
    valves = {}
    if sec is not None:
        for tank in sec.value:
            if tank not in names:
                raise sec.error(tank, f"no tank named {tank!r}{suggest(tank, names)}")
            t = sec.section(tank)
            entry = {}
            for kind in ("blow", "vent"):
                raw = t.raw(kind, None)
                if raw is None or raw == "fixed":
                    entry[kind] = None
                    continue
                lo_hi = t.numbers(kind, min_len=2, lo=0.0, hi=1.0)
                if len(lo_hi) != 2 or lo_hi[0] > lo_hi[1]:
                    raise t.error(kind, f"expected bounds [lower, upper] within [0, 1] or 'fixed', got {raw!r}")
                entry[kind] = lo_hi
            t.finish()
            valves[tank] = entry
    return valves


#: ``optimisation.actuators``' keys: the actuator, its unit and its rate's key.
FREE_ACTUATOR_KEYS = {col: (name, unit, f"rate_{unit}_s")
                      for name, (col, unit) in units.ACTUATOR_COLUMNS.items()}


def read_free_actuators(sec: Section, vessel: VesselParams | None, scheduled: Actuators) -> dict:
    """``optimisation.actuators``: KEY: {bounds: [lower, upper], rate_deg_s: r} (or
    ``rate_rpm_s``), each within the vessel's limits (``actuator_limits``) and holding the
    actuator's scheduled value at t = 0, where the plan starts."""
    if vessel is None:
        raise sec.error(None, "free actuators need a hull: give a 'vessel'")
    out = {}
    for key in sec.value:
        if key not in FREE_ACTUATOR_KEYS:
            raise sec.error(key, f"no actuator {key!r}{suggest(key, list(FREE_ACTUATOR_KEYS))}; "
                                 f"expected one of {', '.join(FREE_ACTUATOR_KEYS)}")
        name, unit, rate_key = FREE_ACTUATOR_KEYS[key]
        a = sec.section(key)
        lo_max, hi_max, rate_max = vessel.limits.of(name)
        shown = (units.from_si(lo_max, unit), units.from_si(hi_max, unit))
        lo, hi = a.numbers("bounds", min_len=2)
        if not (len((lo, hi)) == 2 and lo < hi):
            raise a.error("bounds", f"expected [lower, upper] with lower < upper, got {[lo, hi]}")
        if lo < shown[0] - 1e-9 or hi > shown[1] + 1e-9:
            raise a.error("bounds", f"expected bounds within the vessel's travel "
                                    f"[{shown[0]:g}, {shown[1]:g}] {unit} (actuator_limits), "
                                    f"got [{lo:g}, {hi:g}]")
        rate_unit = f"{unit}/s"
        rate_shown = units.from_si(rate_max, rate_unit)
        rate = a.number(rate_key, rate_shown, positive=True)
        if rate > rate_shown + 1e-9:
            raise a.error(rate_key, f"expected at most the vessel's rate limit {rate_shown:g} "
                                    f"{rate_unit} (actuator_limits), got {rate:g}")
        a.finish()
        start = units.from_si(getattr(scheduled, name)(0.0), unit)
        if not lo - 1e-9 <= start <= hi + 1e-9:
            raise a.error("bounds", f"the actuator starts at {start:g} {unit} (its schedule "
                                    f"in 'actuators'), outside the bounds: expected bounds "
                                    f"that hold it, got [{lo:g}, {hi:g}]")
        out[name] = (units.to_si(lo, unit), units.to_si(hi, unit), units.to_si(rate, rate_unit))
    if not out:
        raise sec.error(None, "expected at least one free actuator, e.g. stern_planes_deg: "
                            "{bounds: [-25, 25], rate_deg_s: 2.0}")
    return out


def read_optimisation(sec: Section | None, names: list[str]) -> Optimisation:
    """The optimal-control problem (docs/scenario.md, ``optimisation``): the declared keys
    (``settings.Optimisation``), the free valves, the NLP's smoothing and the solver's own
    options, and the checks across keys."""
    d = Optimisation()
    if sec is None:
        return d
    reader = SectionReader(sec)
    valves = read_free_valves(sec.section("valves", None), names)
    if not valves:
        raise sec.error("valves", "expected at least one tank with a free valve")
    if all(b is None for entry in valves.values() for b in entry.values()):
        raise sec.error("valves", "expected at least one free valve ([lower, upper]); "
                                  "every valve listed is 'fixed'")
    values = reader.read(Optimisation)
    weights = ObjectiveWeights(**reader.read(ObjectiveWeights))
    nlp_smoothing = read_smoothing(sec.section("smoothing", None), d.smoothing)
    if nlp_smoothing.is_exact:
        raise sec.error("smoothing", "the optimiser needs smooth functions: mode 'exact' is for simulation")
    extra = {}
    sol = reader.sub("solver")
    if sol is not None:
        raw_opts = sol.raw("options", {}) or {}
        if not isinstance(raw_opts, dict):
            raise sol.error("options", f"expected a mapping of solver options, got {raw_opts!r}")
        extra = {str(k): _number_if_numeric(v) for k, v in raw_opts.items()}
    sec.has("actuators")   # read with the vessel's limits (read_free_actuators)
    if values["coarse_intervals"] == 1:
        raise sec.error("coarse_intervals", "expected 0 (off) or a whole number >= 2, got 1")
    if values["free_from"] >= values["horizon"]:
        raise sec.error("free_from_s", f"expected a time within the horizon "
                                       f"({values['horizon']:g} s), got {values['free_from']:g}")
    reader.finish()
    out = Optimisation(**values, valves=valves, weights=weights, smoothing=nlp_smoothing,
                       solver_options=extra)
    check_controls(sec, out)
    return out


def check_controls(sec: Section, opt: Optimisation) -> None:
    """The control set; ``blow`` holds the vents shut, so it needs a free blow valve."""
    if opt.controls == "blow" and all(e["blow"] is None for e in opt.valves.values()):
        raise sec.error("controls", "'blow' holds the vents shut, and no blow valve is free in "
                                    "optimisation.valves: expected 'blow+vent', or a free blow valve")


def read_plant(sec: Section | None, base: Path, env: Environment, motion,
               scenario_tanks: tuple[TankParams, ...], own: VesselParams | None = None) -> Plant:
    """``plant``: the real boat of the closed loop (docs/scenario.md, ``plant``): its vessel
    (the forms of ``vessel``; its tanks, where they differ from the scenario's), its initial
    state (``initial``, over ``motion.initial``), its faults, disturbances and measurement
    noise."""
    if sec is None:
        return Plant()
    if not isinstance(motion, FreeMotion):
        raise sec.error(None, "a plant needs free motion (motion.type: free)")
    reader = SectionReader(sec)
    boat = read_boat(sec, reader, base, env, motion, scenario_tanks, own)
    disturbances = tuple(sec.each("disturbance", read_disturbance, ()))
    noise = read_declared(Noise, sec.section("noise", None))
    reader.expect("", "disturbance", "noise")
    reader.finish()
    return dataclasses.replace(boat, disturbances=disturbances, noise=noise)


def read_boat(sec: Section, reader: SectionReader, base: Path, env: Environment, motion,
              scenario_tanks: tuple[TankParams, ...], own: VesselParams | None) -> Plant:
    """What makes a boat other than the scenario's (a plant, a robust case): ``vessel`` (the
    forms of the scenario's ``vessel``; its tanks must be the scenario's by name),
    ``initial`` (over ``motion.initial``) and ``faults`` (one per valve)."""
    names = [t.name for t in scenario_tanks]
    vessel = tanks = None
    if sec.has("vessel"):
        vessel, source = read_vessel_ref(sec, base, env, own)
        if source.has("tanks"):
            tanks = tuple(source.each("tanks", read_tank))
            if sorted(t.name for t in tanks) != sorted(names):
                raise sec.error("vessel", f"expected the tanks to be the scenario's "
                                f"({', '.join(names)}), got {', '.join(t.name for t in tanks)}")
            tanks = tuple(sorted(tanks, key=lambda t: names.index(t.name)))
            if tanks == tuple(scenario_tanks):
                tanks = None
    initial = FreeMotion(**reader.read(FreeMotion, defaults=motion)) if sec.has("initial") else None
    faults = tuple(sec.each("faults", lambda f: read_fault(f, names), ()))
    seen = set()
    for i, f in enumerate(faults):
        if f.control in seen:
            raise sec.doc.error(sec.path + ("faults", i), f"a second fault of {f.control}: "
                                "expected one fault per valve")
        seen.add(f.control)
    reader.expect("", "vessel", "faults")
    return Plant(vessel=vessel, tanks=tanks, motion=initial, faults=faults)


def read_robust(sec: Section | None, base: Path, env: Environment, motion,
                scenario_tanks: tuple[TankParams, ...],
                own: VesselParams | None = None, free: tuple[str, ...] = ()) -> Robust | None:
    """``optimisation.robust``: the cases (``nominal``; ``single_faults``, every free valve of
    ``free`` failing each way, ``single_faults_cases``; or the keys of a boat: ``vessel``,
    ``initial``, ``faults``, and a ``name``), ``combine`` and the weights of ``mean``."""
    if sec is None:
        return None
    if not isinstance(motion, FreeMotion):
        raise sec.error(None, "a robust plan needs free motion (motion.type: free)")
    cases = []
    raw = sec.raw("cases", None)
    if not isinstance(raw, list) or not raw:
        raise sec.error("cases", f"expected a list of cases ('nominal', or a mapping of "
                                 f"faults, vessel, initial), got {raw!r}")

    def case(c: Section) -> RobustCase:
        reader = SectionReader(c)
        boat = read_boat(c, reader, base, env, motion, scenario_tanks, own)
        name = c.string("name", "") or case_name(c.value, boat)
        reader.expect("", "name")
        reader.finish()
        return RobustCase(name, boat)

    for i, entry in enumerate(raw):
        where = Section(sec.doc, sec.path + ("cases",), {i: entry})
        if entry == "nominal":
            cases.append(RobustCase("nominal"))
        elif entry == "single_faults" or (isinstance(entry, dict) and "single_faults" in entry):
            cases += single_faults_cases(where, i, free)
        elif isinstance(entry, dict):
            cases.append(case(Section(sec.doc, sec.path + ("cases", i), entry)))
        else:
            raise sec.doc.error(sec.path + ("cases", i), f"expected 'nominal', 'single_faults' "
                                f"or a mapping (faults, vessel, initial, name), got {entry!r}")
    names = [c.name for c in cases]
    for i, n in enumerate(names):
        if n in names[:i]:
            raise sec.doc.error(sec.path + ("cases", i), f"a second case named {n!r}: expected "
                                "distinct cases (give each a name)")
    reader = SectionReader(sec)
    values = reader.read(Robust)
    combine = values["combine"]
    weights = sec.numbers("weights", None)
    if weights is None:
        weights = [1.0] * len(cases)
    elif combine == "worst":
        raise sec.error("weights", "'worst' minimises the largest case objective: expected no "
                                   "weights (they are for combine: mean)")
    elif len(weights) != len(cases) or min(weights) < 0 or sum(weights) <= 0:
        raise sec.error("weights", f"expected {len(cases)} weights, one per case, not negative "
                                   f"and not all zero, got {list(weights)}")
    if values["regret_max"] is not None and not any(c.boat == Plant() for c in cases):
        raise sec.error("nominal_regret_max", "a bound on the nominal case's regret needs a "
                                              "'nominal' case in cases")
    reader.expect("", "cases", "weights")
    reader.finish()
    total = float(sum(weights))
    return Robust(tuple(cases), weights=tuple(float(w) / total for w in weights), **values)


def single_faults_cases(where: Section, i: int, free: tuple[str, ...]) -> list[RobustCase]:
    """``single_faults`` (from 0 s) or ``{single_faults: {at_s: T or [T, ...]}}``: a case for
    every free valve failing each way (``FAILURES``: shut, open, stuck) from each time, named
    by what it changes (``MBT3.blow shut at 0 s``): the set a safety case asks about."""
    times: tuple[float, ...] = (0.0,)
    entry = where.value[i]
    if isinstance(entry, dict):
        outer = where.sub(where.path + (i,), entry)
        spec = outer.raw("single_faults")
        if spec is not None:
            inner = outer.sub(outer.path + ("single_faults",), spec,
                              "a mapping ({at_s: a time or a list of times})")
            raw_t = inner.raw("at_s", 0.0)
            times = (inner.numbers("at_s", nonnegative=True) if isinstance(raw_t, list)
                     else (inner.number("at_s", 0.0, nonnegative=True),))
            inner.finish()
        outer.finish()
    if not free:
        raise where.error(i, "single_faults fails each free valve: expected free valves "
                             "(optimisation.valves)")
    out = []
    for at in times:
        for control in free:
            tank, valve = control.split(".")
            for fails in FAILURES:
                fault = Fault(tank=tank, valve=valve, fails=fails, at=float(at))
                out.append(RobustCase(f"{control} {fails} at {float(at):g} s",
                                      Plant(faults=(fault,))))
    return out


def case_name(data: dict, boat: Plant) -> str:
    """A case's name from what it changes: its faults (``MBT3.blow shut at 0 s``), then the
    other keys as ``path=value``."""
    parts = [f"{f.control} {f.fails} at {f.at:g} s" for f in boat.faults]

    def flat(d, prefix):
        for k, v in d.items():
            if isinstance(v, dict):
                yield from flat(v, f"{prefix}{k}.")
            else:
                yield f"{prefix}{k}={v}"
    parts += list(flat({k: v for k, v in data.items() if k not in ("faults", "name")}, ""))
    return ", ".join(parts) or "nominal"


def read_fault(sec: Section, names: list[str]) -> Fault:
    tank = sec.string("tank")
    if tank not in names:
        raise sec.error("tank", f"no tank named {tank!r}{suggest(tank, names)}; tanks are: "
                                f"{', '.join(names)}")
    reader = SectionReader(sec)
    values = reader.read(Fault)
    reader.finish()
    return Fault(**values)


def read_disturbance(sec: Section) -> Disturbance:
    d = read_declared(Disturbance, sec)
    if d.end <= d.start:
        raise sec.error("to_s", f"expected a time after from_s ({d.start:g} s), got {d.end:g}")
    return d


def read_mpc(sec: Section | None, opt: Optimisation) -> MpcSettings:
    """``mpc``: the closed loop's settings; the re-plan interval and a receding window are
    whole numbers of the optimisation's control intervals."""
    out = read_declared(MpcSettings, sec)
    h = opt.horizon / opt.intervals
    for key, value in (("interval_s", out.interval), ("window_s", out.window)):
        if value is None:
            continue
        n = value / h
        if abs(n - round(n)) > 1e-6 * max(n, 1.0) or round(n) < 1:
            raise sec.error(key, f"expected a whole number of control intervals "
                                 f"({h:g} s: horizon_s / intervals), got {value:g}")
        if key == "interval_s" and value > opt.horizon + 1e-9:
            raise sec.error(key, f"expected at most the horizon ({opt.horizon:g} s), got {value:g}")
    if out.window is not None and out.horizon != "receding":
        raise sec.error("window_s", "a window is the length of a receding plan: expected "
                                    "horizon: receding, or no window_s")
    return out
