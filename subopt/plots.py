"""Figures, drawn with matplotlib's headless Agg backend.

Data stay in the result objects; this module only draws them. Units for people: bar, degrees,
tonnes; the conversions go through ``subopt.units``. A run's figures are *drawings*: each file
name with a function of this module and its arguments (``functools.partial``), which makes the
figure when called (``solve_figures``, ...). Their arguments are data (simulated runs, tanks,
labels), never a solver, so that they can be sent to another process and drawn there
(``drawing.write``).
"""
from __future__ import annotations

import io
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from . import units
from .files import write_atomic
from .scenario.limits import limit_of

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def _figure(**options) -> Figure:
    """A new figure on the headless Agg backend; matplotlib is imported by the first (0.4 s
    that a command drawing nothing, or drawing in another process, does not pay)."""
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    return Figure(**options)


def ready(warm: bool = False) -> None:
    """matplotlib imported; ``warm``: and a small figure rendered (its fonts loaded)."""
    fig = _figure(figsize=(1, 1))
    if warm:
        fig.add_subplot().set_title("warm")
        render(fig)


#: zlib's level for the PNGs: 3 against PIL's default 6 renders a solve's nine figures in
#: 1.40 s against 1.64-2.08 s, for 12 % more bytes (docs/performance.md, *End to end*).
PNG_COMPRESSION = 3


def render(fig: Figure, fmt: str = "png") -> bytes:
    """The figure as bytes. Its margins are set where it is made (``_margins``): a 'tight'
    bounding box draws every figure twice (2.5 s against 1.4 s for a solve's nine)."""
    buf = io.BytesIO()
    extra = {"pil_kwargs": {"compress_level": PNG_COMPRESSION}} if fmt == "png" else {}
    fig.savefig(buf, format=fmt, dpi=120, **extra)
    return buf.getvalue()


def _margins(fig: Figure, left: float = 0.1, top: float = 0.9, hspace: float = 0.25) -> Figure:
    fig.subplots_adjust(left=left, right=0.97, top=top, bottom=0.08, hspace=hspace, wspace=0.3)
    return fig


def save(fig: Figure, path: Path, fmt: str = "png") -> Path:
    """Save atomically (render to memory, then write through a temporary file)."""
    out = Path(path).with_suffix("." + fmt)
    write_atomic(out, render(fig, fmt))
    return out


def status_title(title: str, status: str) -> str:
    """A title that says plainly when a run did not end normally."""
    return title if status in ("completed", "stopped", "converged") else f"{title}  [{status.upper()}]"


#: A tank's rows in the tanks figure: (column of trajectory.csv or "flows", label, scale).
TANK_ROWS = (("bottle_pressure_pa", "bottle pressure [bar]", 1e-5),
             ("tank_pressure_pa", "tank pressure [bar]", 1e-5),
             ("water_expelled_kg", "water expelled [t]", 1e-3),
             ("flows", "air mass flow [kg/s]", 1.0))
FLOWS = (("blow_flow_kg_s", "blow (bottle to tank)"), ("vent_flow_kg_s", "vent"),
         ("blowthrough_flow_kg_s", "blow-through (flood port)"))


def _flow_scale(result, tanks) -> float:
    """The flow row's top: the blow and vent flows whole, the blow-through to its 99th
    percentile, so that its brief spike when a tank runs dry (hundreds of kg/s for a moment)
    does not flatten every other curve; a spike above it is said on its panel."""
    top = 0.0
    for t in tanks:
        for key, _ in FLOWS:
            v = np.asarray(result[f"{t.name}.{key}"], dtype=float)
            top = max(top, float(np.nanpercentile(v, 99) if "blowthrough" in key else np.nanmax(v)))
    return 1.15 * top if top > 0 else 1.0


def tanks_figure(result, status: str | None = None, run: str | None = None,
                 horizon: float | None = None) -> Figure:
    """Every tank as small multiples: a column per tank, a row per quantity (bottle pressure,
    tank pressure, water expelled, air flows), each row on one scale, so that the tanks read
    side by side; the end of the horizon marked where given."""
    tanks = list(result.scenario.tanks)
    n = len(tanks)
    t = result.t
    fig = _margins(_figure(figsize=(max(6.0, 2.6 * n + 1.5), 8.5)), left=0.07 if n > 2 else 0.12,
                   top=0.9, hspace=0.15)
    ax = np.atleast_2d(fig.subplots(len(TANK_ROWS), n, sharex=True, sharey="row",
                                    squeeze=False))
    top = _flow_scale(result, tanks)
    for j, tank in enumerate(tanks):
        for i, (key, label, k) in enumerate(TANK_ROWS):
            a = ax[i, j]
            if key == "flows":
                for fkey, flabel in FLOWS:
                    v = np.asarray(result[f"{tank.name}.{fkey}"], dtype=float)
                    a.plot(t, v, label=flabel, lw=1.0)
                    if np.nanmax(v) > top:
                        m = int(np.nanargmax(v))
                        a.annotate(f"{flabel.split(' ')[0]} peaks at {v[m]:.0f} kg/s\n"
                                   f"at {t[m]:.1f} s (off scale)", (0.98, 0.95),
                                   xycoords="axes fraction", ha="right", va="top", fontsize=7,
                                   color="0.3")
                a.set_ylim(bottom=min(0.0, a.get_ylim()[0]), top=top)
            else:
                a.plot(t, np.asarray(result[f"{tank.name}.{key}"]) * k)
            if horizon is not None:
                a.axvline(horizon, color="0.6", lw=0.8)
            if j == 0:
                a.set_ylabel(label, fontsize=8)
            a.grid(True, alpha=0.3)
            a.tick_params(labelsize=7)
        ax[0, j].set_title(f"{tank.name} ({tank_place(tank)})", fontsize=9)
        ax[-1, j].set_xlabel("time [s]", fontsize=8)
    ax[-1, 0].legend(fontsize=7, loc="upper left")
    line = "; grey line: end of the horizon" if horizon is not None else ""
    fig.suptitle(status_title(f"{result.scenario.name}{': ' + run if run else ''}: the tanks"
                              f"{line}", status or result.status), fontsize=10)
    return fig


#: A run's figures: each file name with the function that makes its figure.
Drawings = dict[str, Callable[[], "Figure"]]


def tank_figures(result, status: str | None = None, run: str | None = None,
                 horizon: float | None = None) -> Drawings:
    """The tanks' figure (``tanks_figure``): one picture of small multiples."""
    return {"tanks": partial(tanks_figure, result, status, run, horizon)}


def made(drawings: Drawings) -> dict[str, Figure]:
    """The figures themselves (``result.plot()``)."""
    return {name: make() for name, make in drawings.items()}


def draw(items, out_dir: Path, fmt: str) -> dict[str, bytes]:
    """Make, render and write each (name, drawing or figure) to ``out_dir/NAME.fmt``; returns
    each one's PNG (the same bytes when the format is png), for the report."""
    out = {}
    for name, make in items:
        fig = make() if callable(make) else make
        data = render(fig, fmt)
        write_atomic(Path(out_dir) / f"{name}.{fmt}", data)
        out[name] = data if fmt == "png" else render(fig, "png")
    return out


def simulation_figures(res) -> Drawings:
    """A simulation's figures: the tank panels and, for a free hull, Figure 1."""
    out = tank_figures(res)
    if res.scenario.is_free:
        sc = res.scenario
        out["motion"] = partial(motion_figure, [(sc.name, res, "-")], sc.name, res.status,
                                stop_depth=sc.stop.depth)
    return out


def motion_figure(runs, title: str, status: str = "completed", *, horizon: float | None = None,
                  pitch_limit_deg: float | None = None,
                  stop_depth: float | None = None, whole_rise: bool = False) -> Figure:
    """The paper's Figure 1: depth, pitch and roll against time, with the optimisation
    horizon, the pitch limit and the stop depth marked where given.

    ``runs`` is a list of (label, result, line style); e.g. the standard manoeuvre dashed and
    the optimal one solid, as in the paper. ``whole_rise``: the pitch limit holds to the stop
    depth (``after_horizon: constrain``), not on the horizon only.
    """
    fig = _margins(_figure(figsize=(8, 8)), left=0.11, top=0.93)
    ax = fig.subplots(3, 1, sharex=True)
    for label, res, style in runs:
        ax[0].plot(res.t, res["depth_m"], style, label=label)
        ax[1].plot(res.t, res["pitch_deg"], style, label=label)
        ax[2].plot(res.t, res["roll_deg"], style, label=label)
    if stop_depth is not None:
        ax[0].axhline(stop_depth, color="0.4", ls=":", lw=1.0, label=f"stop depth {stop_depth:g} m")
    if pitch_limit_deg is not None:
        ax[1].axhline(pitch_limit_deg, color="tab:red", ls=":", lw=1.0,
                      label=f"pitch limit {pitch_limit_deg:g} deg "
                      f"({'to the stop depth' if whole_rise else 'on the horizon'})")
    if horizon is not None:
        for a in ax:
            a.axvline(horizon, color="0.6", lw=0.8)
        # at the foot of the depth panel: by the horizon the boat has left its start depth,
        # so the label meets no curve (on the roll panel it sat on the roll)
        ax[0].annotate(f"horizon {horizon:g} s", (horizon, 0.0), xytext=(3, 3),
                       textcoords="offset points", xycoords=("data", "axes fraction"),
                       va="bottom", fontsize=8, color="0.4")
    ax[0].invert_yaxis()
    ax[0].set_ylabel("depth [m]")
    ax[1].set_ylabel("pitch [deg] (+ bow up)")
    ax[2].set_ylabel("roll [deg] (+ starboard down)")
    ax[2].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
    if len(runs) > 1 or stop_depth is not None:
        ax[0].legend(fontsize=8)
    if pitch_limit_deg is not None:
        ax[1].legend(fontsize=8)
    fig.suptitle(status_title(title, status))
    return fig


def tank_place(tank) -> str:
    """Where a tank sits, from its centroid: fwd or aft, port, starboard or centreline."""
    x, y, _ = tank.centroid
    side = "port" if y < -0.1 else "starboard" if y > 0.1 else "centreline"
    return f"{'fwd' if x >= 0 else 'aft'} {side}"


def valve_figure(runs, kind: str, tanks, title: str, status: str, horizon: float,
                 free: tuple[str, ...] = ()) -> Figure:
    """The paper's Figures 2 (blow) and 3 (vent): aperture of each tank against time. A
    valve not in ``free`` followed its schedule: its curve says so, not the run's label."""
    fig = _margins(_figure(figsize=(9, 2.0 * len(tanks) + 1)), left=0.12,
                   top=1.0 - 0.6 / (2.0 * len(tanks) + 1))
    ax = fig.subplots(len(tanks), 1, sharex=True, squeeze=False)[:, 0]
    for a, tank in zip(ax, tanks):
        name = f"{tank.name}.{kind}"
        for label, res, style in runs:
            shown = label if label == "standard" or name in free else f"{label}: not free (schedule)"
            a.step(res.t, res[name], style, where="post", label=shown)
        a.set_ylabel(f"{tank.name} ({tank_place(tank)})\naperture [-]", fontsize=8)
        a.set_ylim(-0.05, 1.05)
        a.axvline(horizon, color="0.6", lw=0.8)
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7, loc="upper right")
    ax[-1].set_xlabel("time [s] (grey line: end of the horizon)")
    fig.suptitle(status_title(f"{title}: {kind} valve apertures", status))
    return fig


def _pitch_limit_deg(st) -> float | None:
    """The settings' pitch limit in degrees (the constraint table's), None without one."""
    pl = limit_of(st, "pitch")
    return None if pl is None else pl.limit_shown


def _marks(r) -> dict:
    st = r.settings
    return {"horizon": st.horizon, "stop_depth": r.scenario.stop.depth,
            "pitch_limit_deg": _pitch_limit_deg(st),
            "whole_rise": st.after_horizon == "constrain"}


def actuator_figure(runs, names: list[str], title: str, status: str, horizon: float) -> Figure:
    """The free actuators against time (``runs`` as ``motion_figure``'s): the planned angles
    as flown in the re-simulation, beside the standard's schedule."""
    fig = _margins(_figure(figsize=(8, 2.2 * len(names) + 1)), left=0.11,
                   top=1.0 - 0.6 / (2.2 * len(names) + 1))
    ax = fig.subplots(len(names), 1, sharex=True, squeeze=False)[:, 0]
    for a, name in zip(ax, names):
        col, unit = units.ACTUATOR_COLUMNS[name]
        for label, res, style in runs:
            a.plot(res.t, res[col], style, label=label)
        a.set_ylabel(f"{name.replace('_', ' ')} [{unit}]")
        a.axvline(horizon, color="0.6", lw=0.8)
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7, loc="best")
    ax[-1].set_xlabel("time [s] (grey line: end of the horizon)")
    fig.suptitle(status_title(f"{title}: free actuators", status))
    return fig


#: How each control set names its run.
RUN_NAMES = {"blow": "blow-only", "blow+vent": "blow+vent"}


def solve_figures(r) -> Drawings:
    """Figure 1 (standard dashed, optimal solid), Figures 2-3, tank panels of the optimum;
    every title names the run (its control set) and its status."""
    run = RUN_NAMES.get(r.settings.controls, r.settings.controls)
    label = f"{run} optimum" if r.ok else f"{run}: {r.status} (not optimal)"
    runs = [("standard", r.standard, "--"), (label, r.resim, "-")]
    title = f"{r.scenario.name}: {run} optimum"
    names = [t.name for t in r.scenario.tanks]
    tanks = [r.scenario.tanks[i] for i in sorted({names.index(c.split(".")[0])
                                                  for c in r.control_names})]
    free = tuple(r.control_names)
    out = {"figure1_depth_pitch_roll": partial(motion_figure, runs, title, r.status,
                                               **_marks(r))}
    for n, kind in ((2, "blow"), (3, "vent")):
        out[f"figure{n}_{kind}"] = partial(valve_figure, runs, kind, tanks, title, r.status,
                                           r.settings.horizon, free)
    if r.actuator_plan is not None:
        out["figure4_actuators"] = partial(actuator_figure, runs, r.actuator_plan[2], title,
                                           r.status, r.settings.horizon)
    out.update(tank_figures(r.resim, status=r.status, run=f"{run} optimum, re-simulated",
                            horizon=r.settings.horizon))
    if r.robust is not None:
        st = r.settings
        ranked = r.robust.ranked()
        out["robust_ranking"] = partial(
            robust_ranking_figure,
            [(c.name, c.robust_metrics.rms_roll_after_5s_window_deg,
              c.nominal_metrics.rms_roll_after_5s_window_deg,
              c.robust_metrics.max_pitch_window_deg, c.nominal_metrics.max_pitch_window_deg)
             for c in ranked],
            f"{r.scenario.name}: robust plan ({r.robust.combine}) against the nominal optimum",
            r.status, _pitch_limit_deg(st))
        if len(ranked) <= OVERLAID_CASES:
            out["robust_cases"] = partial(
                robust_figure, [(c.name, c.robust_plan, c.nominal_plan) for c in r.robust.cases],
                f"{r.scenario.name}: robust plan ({r.robust.combine}) on each case, solid; "
                "nominal optimum, dashed", r.status, st.horizon,
                _pitch_limit_deg(st))
    return out


#: Up to how many cases a robust plan's runs are overlaid (beyond, the ranking alone reads).
OVERLAID_CASES = 6


def robust_ranking_figure(rows, title: str, status: str,
                          pitch_limit_deg: float | None) -> Figure:
    """A robust plan's cases ranked worst first (rows: name, RMS roll after 5 s under the
    robust plan and the nominal optimum, max pitch on the horizon under each): a bar per
    case and plan, readable at the 25 cases of every single valve failure."""
    n = len(rows)
    fig = _margins(_figure(figsize=(10, max(3.0, 1.2 + 0.28 * n))), left=0.28, top=0.9,
                   hspace=0.2)
    ax = fig.subplots(1, 2, sharey=True)
    y = np.arange(n)[::-1]   # the worst at the top
    names = [r[0] for r in rows]

    def bars(a, robust, nominal, label):
        a.barh(y + 0.2, [v or 0.0 for v in robust], height=0.4, color="tab:blue",
               label="robust plan")
        a.barh(y - 0.2, [v or 0.0 for v in nominal], height=0.4, color="0.7",
               label="nominal optimum")
        a.set_xlabel(label, fontsize=8)
        a.grid(True, axis="x", alpha=0.3)
        a.tick_params(labelsize=7)
    bars(ax[0], [r[1] for r in rows], [r[2] for r in rows], "RMS roll after 5 s [deg]")
    bars(ax[1], [r[3] for r in rows], [r[4] for r in rows], "max pitch on the horizon [deg]")
    if pitch_limit_deg is not None:
        ax[1].axvline(pitch_limit_deg, color="tab:red", ls=":", lw=1.0, label="pitch limit")
    ax[0].set_yticks(y, names)
    ax[0].legend(fontsize=7, loc="lower right")
    fig.suptitle(status_title(f"{title}: {n} cases, worst first", status), fontsize=10)
    return fig


def robust_figure(cases, title: str, status: str, horizon: float,
                  pitch_limit_deg: float | None) -> Figure:
    """A robust plan's cases overlaid: pitch and roll of each case (name, run under the robust
    plan, run under the nominal optimum) under the robust plan (solid) and the nominal
    optimum (dashed), one colour per case."""
    fig = _margins(_figure(figsize=(8, 6.5)), left=0.11, top=0.92)
    ax = fig.subplots(2, 1, sharex=True)
    for i, (name, robust, nominal) in enumerate(cases):
        colour = f"C{i % 10}"
        for res, style, plan in ((robust, "-", "robust plan"), (nominal, "--", "nominal optimum")):
            ax[0].plot(res.t, res["pitch_deg"], style, color=colour, lw=1.2)
            ax[1].plot(res.t, res["roll_deg"], style, color=colour, lw=1.2,
                       label=f"{name}: {plan}")
    if pitch_limit_deg is not None:
        ax[0].axhline(pitch_limit_deg, color="tab:red", ls=":", lw=1.0)
    for a in ax:
        a.axvline(horizon, color="0.6", lw=0.8)
        a.grid(True, alpha=0.3)
    ax[0].set_ylabel("pitch [deg] (+ bow up)")
    ax[1].set_ylabel("roll [deg] (+ starboard down)")
    ax[1].set_xlabel("time [s]")
    ax[1].legend(fontsize=7, ncol=2)
    fig.suptitle(status_title(title, status))
    return fig


def comparison_figures(c) -> Drawings:
    """Figure 1 of a comparison: the standard run dashed, the optima; a run that did not
    converge carries its status in its label, and the title says so."""
    def label(name, r):
        return name if r.ok else f"{name} [{r.status}]"
    styles = {"blow-only": "-.", "blow+vent": "-", "whole rise": ":"}
    runs = [("standard", c.standard, "--")] + [(label(n, r), r.resim, styles[n])
                                              for n, r in c.optima]
    names = ", ".join(n for n, _ in c.optima)
    return {"figure1_comparison": partial(
        motion_figure, runs, f"{c.scenario.name}: standard, {names}",
        "converged" if c.ok else "not all converged", **_marks(c.blow))}


#: How each closed-loop run is drawn: its label and line style.
CLOSED_LOOP_RUNS = {"closed_loop": ("closed loop", "-"), "open_loop": ("open-loop plan", "-."),
                    "standard": ("standard", "--")}


def closed_loop_figures(c) -> Drawings:
    """A closed loop (``closedloop.ClosedLoopResult``): Figure 1 of the three runs on the same
    plant, the apertures the valves delivered (faults included) in closed loop against the
    open-loop plan, and each re-plan's latency against the interval."""
    sc, st = c.scenario, c.scenario.optimisation
    runs = [(CLOSED_LOOP_RUNS[n][0], r, CLOSED_LOOP_RUNS[n][1]) for n, r in
            (("closed_loop", c.closed), ("open_loop", c.open_loop), ("standard", c.standard))]
    title = f"{sc.name}: closed loop ({c.scheme}) on the plant"
    marks = {"horizon": st.horizon, "stop_depth": sc.stop.depth,
             "pitch_limit_deg": _pitch_limit_deg(st)}
    out = {"figure1_closed_loop": partial(motion_figure, runs, title, c.status, **marks)}
    names = [t.name for t in sc.tanks]
    free = tuple(c.plan.control_names)
    tanks = [sc.tanks[i] for i in sorted({names.index(n.split(".")[0]) for n in free})]
    for kind in ("blow", "vent"):
        out[f"applied_{kind}"] = partial(valve_figure, runs[:2], kind, tanks,
                                         f"{sc.name}: delivered in closed loop", c.status,
                                         st.horizon, free)
    out["latency"] = partial(latency_figure, c.steps, c.interval_s,
                             f"{sc.name}: re-plan latency ({c.scheme})", c.status)
    return out


def latency_figure(steps, interval_s: float, title: str, status: str) -> Figure:
    """Each re-plan's latency (and, for RTI, its preparation) against the interval."""
    fig = _margins(_figure(figsize=(8, 4)), left=0.11, top=0.88)
    ax = fig.subplots()
    t = [s.t_s for s in steps]
    ax.plot(t, [s.wall_s for s in steps], "o-", ms=3, label="latency (measurement to controls)")
    if any(s.prepare_s for s in steps):
        ax.plot(t, [s.prepare_s for s in steps], "s:", ms=3, label="preparation (before it)")
    bad = [s for s in steps if s.fallback]
    if bad:
        ax.plot([s.t_s for s in bad], [s.wall_s for s in bad], "rx", label="fallback")
    ax.axhline(interval_s, color="tab:red", ls=":", lw=1.0, label=f"interval {interval_s:g} s")
    ax.set_yscale("log")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("wall time [s]")
    ax.grid(True, alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.suptitle(status_title(title, status))
    return fig
