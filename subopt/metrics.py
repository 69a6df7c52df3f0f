"""The manoeuvre's numbers, computed once for every kind of run.

A simulation's summary, a solve's metrics (its re-simulation and the standard manoeuvre), the
comparison table and the terminal lines all read these dataclasses; their field names carry
their units. Roll and pitch are reported in degrees (the columns ``roll_deg``, ``pitch_deg`` of
trajectory.csv), everything else in SI.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import units
from .scenario.limits import MARGIN, limit_of
from .scenario.recovery import detection_time

#: The RMS roll is taken from this time on [s]: the first seconds are the propeller's heel,
#: which no valve can counter before the tanks have moved water (the paper's Figure 1).
RMS_ROLL_FROM_S = 5.0

@dataclass(frozen=True)
class Metrics:
    """A free run's manoeuvre: the paper's Figure 1 quantities."""

    final_time_s: float
    """Where the run ended [s]: the duration, or the stop event."""
    stop_depth_m: float | None
    """The scenario's stop depth [m], if it has one."""
    time_to_stop_depth_s: float | None
    """When the stop depth was reached [s]; None if it was not."""
    final_depth_m: float
    max_abs_roll_deg: float
    """Largest |roll| over the whole run [deg]."""
    max_pitch_deg: float
    """Largest pitch (bow up) over the whole run [deg]."""
    min_pitch_deg: float
    final_speed_mps: float
    """Surge speed u at the end [m/s]."""
    air_used_kg: float
    """Air taken from all bottles [kg]."""
    mass_lost_kg: float
    """Water the tanks expelled, net [kg]: the boat's mass at the start less at the end."""
    horizon_s: float | None = None
    """The control window the ``_window`` metrics are taken on [s] (None: no window)."""
    max_abs_roll_window_deg: float | None = None
    """Largest |roll| on [0, horizon] [deg]."""
    rms_roll_after_5s_window_deg: float | None = None
    """RMS roll on [5 s, horizon] [deg] (``RMS_ROLL_FROM_S``)."""
    max_pitch_window_deg: float | None = None
    """Largest pitch on [0, horizon] [deg]."""
    depth_at_horizon_m: float | None = None


def air_used_kg(result, tank) -> float:
    """Air one tank's bottle gave [kg]: its initial mass less what is left at the end."""
    return tank.bottle_initial_mass - float(result[f"{tank.name}.bottle_air_kg"][-1])


def manoeuvre(result, horizon: float | None = None) -> Metrics:
    """The metrics of a free run; with ``horizon`` [s], also those on the window [0, horizon]."""
    sc = result.scenario
    t, roll, pitch = result.t, result["roll_deg"], result["pitch_deg"]
    reached = result.reached_stop_depth
    window = {}
    if horizon is not None:
        w = t <= horizon + 1e-9
        late = (t >= RMS_ROLL_FROM_S) & w
        window = dict(
            horizon_s=float(horizon),
            max_abs_roll_window_deg=float(np.max(np.abs(roll[w]))),
            rms_roll_after_5s_window_deg=(float(np.sqrt(np.mean(roll[late] ** 2)))
                                          if late.any() else None),
            max_pitch_window_deg=float(np.max(pitch[w])),
            depth_at_horizon_m=float(np.interp(horizon, t, result["depth_m"])))
    return Metrics(
        final_time_s=float(t[-1]), stop_depth_m=sc.stop.depth,
        time_to_stop_depth_s=float(t[-1]) if reached else None,
        final_depth_m=float(result["depth_m"][-1]),
        max_abs_roll_deg=float(np.max(np.abs(roll))), max_pitch_deg=float(np.max(pitch)),
        min_pitch_deg=float(np.min(pitch)), final_speed_mps=float(result["u_mps"][-1]),
        air_used_kg=sum(air_used_kg(result, tk) for tk in sc.tanks),
        mass_lost_kg=float(result["mass_kg"][0] - result["mass_kg"][-1]), **window)


@dataclass(frozen=True)
class TankTotals:
    """One tank at the end of a run, with the air-mass balance that checks the integration."""

    bottle_pressure_bar: float
    bottle_air_kg: float
    tank_pressure_bar: float
    tank_air_kg: float
    water_expelled_kg: float
    water_expelled_fraction: float
    """Of the water blowing can expel (the tank volume less the initial pocket) [-]."""
    vented_air_kg: float
    blowthrough_air_kg: float
    air_used_kg: float
    air_mass_balance_error_kg: float
    """Air at the end (bottle, tank, vented, blown through) less air at the start [kg]."""


def tank_totals(result) -> dict[str, TankTotals]:
    """Final values per tank, by tank name."""
    out = {}
    rho = result.scenario.environment.sea_density
    for t in result.scenario.tanks:
        def last(column: str) -> float:
            return float(result[f"{t.name}.{column}"][-1])
        m0 = t.bottle_initial_mass + float(result[f"{t.name}.tank_air_kg"][0])
        total = (last("bottle_air_kg") + last("tank_air_kg") + last("vented_air_kg")
                 + last("blowthrough_air_kg"))
        out[t.name] = TankTotals(
            bottle_pressure_bar=units.pa_to_bar(last("bottle_pressure_pa")),
            bottle_air_kg=last("bottle_air_kg"),
            tank_pressure_bar=units.pa_to_bar(last("tank_pressure_pa")),
            tank_air_kg=last("tank_air_kg"), water_expelled_kg=last("water_expelled_kg"),
            water_expelled_fraction=last("water_expelled_kg") / (rho * t.max_water_expelled_volume),
            vented_air_kg=last("vented_air_kg"), blowthrough_air_kg=last("blowthrough_air_kg"),
            air_used_kg=air_used_kg(result, t), air_mass_balance_error_kg=total - m0)
    return out


@dataclass(frozen=True)
class Recovered:
    """The verdict on a recovery (``recovery:``): whether the run reached the stop depth
    within the collapse depth and the pitch limit, and if not, which limit ended it."""

    recovered: bool
    limit: str | None
    """The limit first passed: ``depth`` (below depth_max_m), ``pitch`` (beyond pitch_max_deg
    either way) or ``stop_depth`` (the run ended without reaching it); None if recovered."""
    time_s: float | None
    """When it was first passed [s] (``stop_depth``: when the run ended)."""
    by: float | None
    """How far: the deepest point below the collapse depth [m], the largest |pitch| beyond the
    limit [deg], or how far below the stop depth the run ended [m]."""
    unit: str | None
    deepest_m: float
    """The run's deepest point [m]."""
    max_abs_pitch_deg: float
    detection_s: float
    """When the crew acted [s]."""


def recovery_verdict(result) -> Recovered | None:
    """The recovery's verdict on a free run, or None for a scenario without ``recovery:``.
    A limit counts as passed beyond ``limits.MARGIN`` of its unit, as the solve's do."""
    sc = result.scenario
    rec = sc.recovery
    if rec is None:
        return None
    t, depth, pitch = result.t, result["depth_m"], np.abs(result["pitch_deg"])
    passed = []   # (time, limit, by, unit)
    deep = np.flatnonzero(depth > rec.depth_max + MARGIN["m"])
    if deep.size:
        passed.append((float(t[deep[0]]), "depth", float(depth.max() - rec.depth_max), "m"))
    if rec.pitch_max is not None:
        limit = units.from_si(rec.pitch_max, "deg")
        over = np.flatnonzero(pitch > limit + MARGIN["deg"])
        if over.size:
            passed.append((float(t[over[0]]), "pitch", float(pitch.max() - limit), "deg"))
    if not result.reached_stop_depth:
        passed.append((float(t[-1]), "stop_depth", float(depth[-1] - sc.stop.depth), "m"))
    first = min(passed) if passed else (None, None, None, None)
    return Recovered(recovered=not passed, limit=first[1], time_s=first[0], by=first[2],
                     unit=first[3], deepest_m=float(depth.max()),
                     max_abs_pitch_deg=float(pitch.max()),
                     detection_s=detection_time(rec, sc.casualties))


@dataclass(frozen=True)
class FloodingTotals:
    """What one breach let in over a run."""

    water_m3: float
    """Flood water in the compartment at the end [m^3]."""
    water_t: float
    """Its mass [t]."""
    filled_fraction: float
    """Of the compartment's volume [-]."""
    peak_inflow_m3_s: float
    """The largest inflow [m^3/s]."""
    air_pressure_bar: float
    """The compartment's air at the end [bar]."""


def flooding_totals(result) -> dict[str, FloodingTotals]:
    """Final values per flooded compartment, by its name."""
    rho = result.scenario.environment.sea_density
    out = {}
    for c in result.scenario.floodings:
        water = float(result[f"{c.name}.flood_water_m3"][-1])
        out[c.name] = FloodingTotals(
            water_m3=water, water_t=rho * water / 1000.0, filled_fraction=water / c.volume,
            peak_inflow_m3_s=float(np.max(result[f"{c.name}.inflow_m3_s"])),
            air_pressure_bar=units.pa_to_bar(float(result[f"{c.name}.air_pressure_pa"][-1])))
    return out


@dataclass(frozen=True)
class SolveMetrics:
    """A solve's re-simulated optimum beside the standard manoeuvre, and the pitch limit."""

    optimal: Metrics
    standard: Metrics
    pitch_limit_deg: float | None
    pitch_limit_met_in_window: bool
    """The re-simulated pitch within the limit on the horizon (within ``limits.MARGIN``)."""
    pitch_limit_met_whole_run: bool
    """... and over the whole run, after the horizon too."""


def solve_metrics(resim, standard, settings) -> SolveMetrics:
    """The metrics of a solve with ``settings`` (``Optimisation``): its horizon, and its pitch
    limit from the constraint table (``scenario.limits``), met or not by its one verdict."""
    opt = manoeuvre(resim, settings.horizon)
    std = manoeuvre(standard, settings.horizon)
    pl = limit_of(settings, "pitch")

    def met(value: float) -> bool:
        return pl is None or pl.met(highest=value)
    return SolveMetrics(optimal=opt, standard=std,
                        pitch_limit_deg=None if pl is None else pl.limit_shown,
                        pitch_limit_met_in_window=met(opt.max_pitch_window_deg),
                        pitch_limit_met_whole_run=met(opt.max_pitch_deg))


def pitch_limit_met(m: Metrics, settings) -> bool | None:
    """Whether a run's pitch on the horizon met the settings' limit (None: no limit, or no
    pitch measured): the verdict of ``solve_metrics``, for a sweep's row."""
    pl = limit_of(settings, "pitch")
    if pl is None or m.max_pitch_window_deg is None:
        return None
    return pl.met(highest=m.max_pitch_window_deg)


#: The metrics a robust plan's cases are compared by (robust_cases.csv, the report's table):
#: ``Metrics`` field -> header.
CASE_METRICS = {"max_abs_roll_window_deg": "max |roll| on the horizon [deg]",
                "rms_roll_after_5s_window_deg": "RMS roll after 5 s [deg]",
                "max_pitch_window_deg": "max pitch on the horizon [deg]",
                "max_pitch_deg": "max pitch, whole run [deg]",
                "time_to_stop_depth_s": "time to stop depth [s]"}
