"""A scenario checked as a whole: values each valid that together cannot give a sound run.

Each check is one line at the key to change, before any work: a refusal (``ScenarioError``,
exit 2) where the run would be wrong, a warning (``Scenario.warnings``, printed before the run)
where it would run but mislead. What needs a simulation (the standard run against the horizon
and the stop depth) is checked where that run is made (``ocp.problem.check_against_standard``).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from .. import units
from ..physics import kinematics
from ..physics.tanks import initial_state
from .limits import path_table
from .settings import Optimisation, Scenario, keys_of
from .yamlio import Document, Path_

#: A tank must hold at least this many widths of the tank-dry/full gate of water that it can
#: expel: the gates blend the tank's dry and full laws over their width, and a tank inside one
#: width is all blend (a 1-litre tank under the 0.02 m^3 gate went to -8.6 L of air).
GATE_WIDTHS = 2.0


def check(s: Scenario, doc: Document, tanks_doc: Document, tanks_path: Path_) -> list[str]:
    """Refuse what cannot be run soundly; return the warnings (one line each). ``tanks_doc``,
    ``tanks_path``: the file and the mapping that hold the tanks."""
    warnings: list[str] = []
    _check_tanks(s, tanks_doc, tanks_path, warnings)
    if s.is_free:
        _check_duration(s, doc, warnings)
    if s.is_free and s.optimisation.valves:
        _check_optimisation(s, doc, warnings)
    return warnings


def with_options(s: Scenario, changes: dict) -> Scenario:
    """The scenario with Optimisation fields replaced (those given, not None, in SI), checked
    as a file's are: each value in its declared range, then the optimisation's consistency
    (``ScenarioError`` at the changed key, or at the scenario's key that it contradicts)."""
    changes = {k: v for k, v in changes.items() if v is not None}
    keys = keys_of(Optimisation)
    for name, value in changes.items():
        k = keys.get(name)
        if k is not None and not isinstance(value, (str, bool)) and k.kind in ("number", "integer"):
            why = k.check(units.from_si(value, k.unit))
            if why:
                raise s.error(f"optimisation.{k.key}", f"expected {why}")
    out = dataclasses.replace(s, optimisation=dataclasses.replace(s.optimisation, **changes))
    if out.is_free and out.optimisation.valves:
        lines = {tuple(key.split(".")): line for key, line in s.key_lines.items()}
        _check_optimisation(out, Document(s.source, None, lines), [])
    return out


def _check_tanks(s: Scenario, doc: Document, tanks_path: Path_, warnings: list[str]) -> None:
    if s.is_free:
        depth0, phi, theta = s.motion.depth, s.motion.roll, s.motion.pitch
    else:
        depth0, phi, theta = s.motion.depth(0.0), 0.0, 0.0
    nlp_width = s.optimisation.smoothing.tank_volume if s.optimisation.valves else None
    for i, t in enumerate(s.tanks):
        where = tanks_path + ("tanks", i)
        port_depth = float(kinematics.point_depth(depth0, phi, theta, t.port_position))
        _, _, p_b0 = initial_state(t, s.environment, port_depth, math.cos(phi) * math.cos(theta))
        if port_depth - t.height < 0:
            raise doc.error(where + ("centroid_m",),
                            f"the tank is above the sea surface at {depth0:g} m")
        if t.bottle_pressure <= p_b0:
            raise doc.error(
                where + ("bottle", "pressure_bar"),
                f"the bottle ({units.pa_to_bar(t.bottle_pressure):g} bar) is below the tank "
                f"pressure at {depth0:g} m ({units.pa_to_bar(p_b0):.2f} bar): it cannot blow")
        water = t.volume - t.initial_air_volume
        width = s.smoothing.tank_volume
        if width > 0 and water < GATE_WIDTHS * width:
            raise doc.error(where + ("volume_m3",),
                            f"the tank holds {water:g} m^3 of water to expel, less than "
                            f"{GATE_WIDTHS:g} widths of the tank-dry gate (smoothing."
                            f"tank_volume_m3: {width:g} m^3): expected a larger tank or a "
                            "narrower gate")
        if nlp_width is not None and water < GATE_WIDTHS * nlp_width:
            warnings.append(str(doc.error(
                where + ("volume_m3",),
                f"the tank holds {water:g} m^3 of water to expel, less than "
                f"{GATE_WIDTHS:g} widths of the NLP's tank-dry gate (optimisation.smoothing."
                f"tank_volume_m3: {nlp_width:g} m^3): the optimiser sees it much smoothed; "
                "expect a large re-simulation gap")))
    if s.vessel is not None:
        _check_in_hull(s, doc, tanks_path)
        water = sum(s.environment.sea_density * (t.volume - t.initial_air_volume) for t in s.tanks)
        if water >= s.vessel.mass:
            raise doc.error(tanks_path + ("tanks",), f"the tanks' water ({water:.0f} kg) "
                            f"outweighs the boat ({s.vessel.mass:.0f} kg)")


def _check_in_hull(s: Scenario, doc: Document, tanks_path: Path_) -> None:
    """Every tank inside the hull's envelope (its centroid within the length, its full height
    within the radius), and the tanks with their bottles within the displacement: a vessel
    whose geometry does not fit is refused at the tank's line."""
    env = s.vessel.envelope
    for i, t in enumerate(s.tanks):
        if not env.holds(t.centroid, 0.5 * t.height):
            raise doc.error(tanks_path + ("tanks", i, "centroid_m"), (
                f"the tank (centroid {list(t.centroid)}, {t.height:g} m high) reaches "
                f"{env.reach(t.centroid, 0.5 * t.height):.3g} m from the hull's axis at x = "
                f"{t.centroid[0]:g} m: expected it inside the hull's envelope (x from "
                f"{env.x_aft:g} to {env.x_fwd:g} m, radius {env.radius:g} m; "
                "vessel hull.diameter_m)"))
    room = sum(t.volume + t.bottle_volume for t in s.tanks)
    if room >= s.vessel.displacement:
        raise doc.error(tanks_path + ("tanks",), f"the tanks and their bottles take "
                        f"{room:.0f} m^3: expected less than the hull's displacement "
                        f"({s.vessel.displacement:.0f} m^3)")


def _check_limits(opt, mo, doc: Document) -> None:
    """Each path constraint of the table (``limits.path_table``): its back-off inside its
    limit, and the initial state within it (a plan must start inside what it is held to)."""
    start = {"pitch": (mo.pitch, "pitch_deg"), "roll": (mo.roll, "roll_deg"),
             "depth": (mo.depth, "depth_m")}
    for pl in path_table(opt):
        where = tuple(pl.key.split("."))
        limit = pl.upper if np.isfinite(pl.upper) else pl.lower
        if pl.back_off and pl.back_off >= limit:
            raise doc.error(("optimisation", "constraints", "back_off_deg"),
                            f"expected less than {where[-1]} ({pl.limit_shown:g}), got "
                            f"{units.from_si(pl.back_off, 'deg'):g}")
        v, key = start[pl.name]
        if not pl.lower <= v <= pl.upper:
            side = pl.text(upper=v > pl.upper)
            raise doc.error(where, f"the boat starts at {float(pl.shown(v)):g} {pl.unit} of "
                            f"{pl.name}, outside {side}: expected a limit that "
                            f"motion.initial.{key} is within, got {pl.limit_shown:g}")


#: How much faster than its initial speed a blown boat may rise, for the duration's
#: plausibility: the default rise averages 2.4 m/s of depth from a 2 m/s start (its speed
#: grows as the tanks empty); four times the initial speed is beyond any rise.
RISE_SPEED_GAIN = 4.0


def _check_plausible(s: Scenario, doc: Document, warnings: list[str]) -> None:
    """Values valid but implausible for their unit (declared with their key: ``Key.plausible``):
    warnings, before any run, so that a unit slip is named as one (``_check_duration`` too)."""
    for name, k in keys_of(Optimisation).items():
        v = getattr(s.optimisation, name)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            why = k.implausibility(units.from_si(v, k.unit))
            if why:
                warnings.append(str(doc.error(("optimisation",) + tuple(k.key.split(".")), why)))



def _check_duration(s: Scenario, doc: Document, warnings: list[str]) -> None:
    mo, stop = s.motion, s.stop.depth
    if stop is not None and abs(mo.speed) > 0 and mo.depth > stop:
        straight_up = (mo.depth - stop) / abs(mo.speed)
        if s.simulation.duration < straight_up / RISE_SPEED_GAIN:
            warnings.append(str(doc.error(("simulation", "duration_s"), (
                f"duration_s {s.simulation.duration:g}: rising straight up at "
                f"{RISE_SPEED_GAIN:g} times its initial {abs(mo.speed):g} m/s the boat would "
                f"still need {straight_up / RISE_SPEED_GAIN:.3g} s from {mo.depth:g} m to the "
                f"stop depth {stop:g} m: seconds, not minutes?"))))


def _check_optimisation(s: Scenario, doc: Document, warnings: list[str]) -> None:
    opt, mo = s.optimisation, s.motion
    _check_plausible(s, doc, warnings)
    if opt.horizon > s.simulation.duration:
        raise doc.error(("optimisation", "horizon_s"),
                        f"expected at most simulation.duration_s ({s.simulation.duration:g} s): "
                        "the re-simulation of the answer would end before the horizon, got "
                        f"{opt.horizon:g}")
    if opt.after_horizon == "constrain" and s.stop.depth is None:
        raise doc.error(("optimisation", "after_horizon"),
                        "'constrain' puts the run to the stop depth in the NLP: expected a "
                        "stop depth (stop.depth_m)")
    if opt.weights.time > 0 and opt.after_horizon != "constrain":
        raise doc.error(("optimisation", "objective", "time"),
                        "the time to the stop depth is in the NLP only with after_horizon: "
                        f"constrain: expected 0 with after_horizon {opt.after_horizon}, got "
                        f"{opt.weights.time:g}")
    if opt.soft and opt.solver == "fatrop":
        raise doc.error(("optimisation", "constraints", "soft"), "a soft constraint's slack "
                        "is a variable of no stage, which FATROP's stage structure has no "
                        "place for: expected solver ipopt, or no soft constraints")
    if opt.actuators and opt.robust is not None:
        raise doc.error(("optimisation", "actuators"), "a robust plan shares the valves' "
                        "plan only: expected no free actuators with optimisation.robust")
    _check_limits(opt, mo, doc)
    if opt.weights.pitch_tracking > 0 and opt.pitch_tracking_from >= opt.horizon:
        warnings.append(str(doc.error(
            ("optimisation", "objective", "pitch_tracking_from_s"),
            f"pitch tracking counts from {opt.pitch_tracking_from:g} s, not before the "
            f"end of the horizon ({opt.horizon:g} s): its term is zero")))
