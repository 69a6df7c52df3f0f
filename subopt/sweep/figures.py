"""A sweep's figures: the distribution of each metric per job, each varied value against each
metric, and the fan of the trajectories (``--keep-trajectories``). Drawn from the rows alone;
only cases their job measured (``summary.MEASURED``) are drawn, and the titles say how many
were left out."""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .. import drawing
from ..scenario.limits import limit_of
from .spec import Sweep
from .summary import MEASURED, SUMMARISED, measured

#: The metrics drawn against each varied value.
SCATTERED = ("rms_roll_after_5s_window_deg", "max_pitch_window_deg", "max_pitch_deg")
#: One colour per job, fixed so that the figures of two sweeps read alike.
COLOURS = {"simulate": "0.4", "evaluate": "tab:orange", "solve": "tab:blue",
           "compare": "tab:green", "mpc": "tab:purple"}


def _values(rows, job, key):
    return np.array([r[key] for r in measured(rows, job) if r.get(key) is not None],
                    dtype=float)


def _left_out(rows) -> str:
    n = sum(r["status"] not in MEASURED for r in rows)
    return f" ({n} case(s) that did not end normally left out)" if n else ""


def histograms(sweep: Sweep, rows: list[dict]) -> Figure:
    """The distribution of each summarised metric, one colour per job: the summary figure."""
    fig = Figure(figsize=(11, 7))
    keys = list(SUMMARISED)
    axes = fig.subplots(2, 3).ravel()
    for ax, key in zip(axes, keys):
        data = [(job, _values(rows, job, key)) for job in sweep.jobs]
        data = [(j, v) for j, v in data if v.size]
        if data:
            lo = min(v.min() for _, v in data)
            hi = max(v.max() for _, v in data)
            bins = np.linspace(lo, hi if hi > lo else lo + 1.0, 21)
            for job, v in data:
                ax.hist(v, bins=bins, histtype="step", lw=1.6, color=COLOURS[job],
                        label=f"{job} ({v.size})")
        pitch = limit_of(sweep.base.optimisation, "pitch")
        if key.startswith("max_pitch") and pitch is not None:
            limit = pitch.limit_shown
            ax.axvline(limit, color="red", ls="--", lw=1, label=f"limit on the horizon, {limit:g} deg")
        ax.set_xlabel(SUMMARISED[key], fontsize=8)
        ax.set_ylabel("cases")
        ax.legend(fontsize=7)
    fig.suptitle(f"Sweep {sweep.name}: {len(rows)} cases{_left_out(rows)}", fontsize=10)
    fig.subplots_adjust(left=0.07, right=0.98, top=0.92, bottom=0.09, hspace=0.35, wspace=0.3)
    return fig


def scatter(sweep: Sweep, rows: list[dict]) -> Figure | None:
    """Each varied value (rows of axes) against each metric (columns), one colour per job."""
    names = [v.name for v in sweep.variables   # the numbers that vary (not a list's values)
             if not isinstance(v.values[0], tuple)
             and len({r.get(v.name) for r in rows}) > 1]
    if not names:
        return None
    fig = Figure(figsize=(4 * len(SCATTERED), 3 * len(names)))
    axes = np.atleast_2d(fig.subplots(len(names), len(SCATTERED), squeeze=False))
    for i, name in enumerate(names):
        for j, key in enumerate(SCATTERED):
            ax = axes[i, j]
            for job in sweep.jobs:
                pts = [(r[name], r[key]) for r in measured(rows, job)
                       if r.get(key) is not None]
                if pts:
                    x, y = np.array(pts, dtype=float).T
                    ax.plot(x, y, "o", ms=3, alpha=0.7, color=COLOURS[job], label=job)
            ax.set_xlabel(name, fontsize=8)
            ax.set_ylabel(SUMMARISED[key], fontsize=8)
            if i == 0 and j == 0:
                ax.legend(fontsize=7)
    fig.suptitle(f"Sweep {sweep.name}: each varied value against each metric"
                 f"{_left_out(rows)}", fontsize=10)
    fig.subplots_adjust(left=0.08, right=0.98, top=0.93, bottom=0.08, hspace=0.4, wspace=0.3)
    return fig


def fan(sweep: Sweep, rows: list[dict], folder: Path) -> Figure | None:
    """Roll, pitch and depth of every kept trajectory, one colour per job."""
    have = [(r, folder / "trajectories" / f"case_{r['case']}.csv") for r in rows]
    have = [(r, p) for r, p in have if p.is_file()]
    if not have:
        return None
    fig = Figure(figsize=(10, 8))
    axes = fig.subplots(3, 1, sharex=True)
    for r, path in have:
        with path.open(newline="") as f:
            data = list(csv.reader(f))
        cols = {n: np.array([float(x[i]) for x in data[1:]]) for i, n in enumerate(data[0])}
        dashed = r["status"] not in MEASURED
        for ax, key in zip(axes, ("roll_deg", "pitch_deg", "depth_m")):
            ax.plot(cols["t_s"], cols[key], color=COLOURS[r["job"]], lw=0.6,
                    alpha=0.25 if not dashed else 0.8, ls="--" if dashed else "-")
    opt = sweep.base.optimisation
    for ax, label in zip(axes, ("roll [deg]", "pitch [deg]", "depth [m]")):
        ax.set_ylabel(label)
        if opt.valves:
            ax.axvline(opt.horizon, color="0.5", ls=":", lw=1)
    pitch = limit_of(opt, "pitch")
    if pitch is not None:
        axes[1].axhline(pitch.limit_shown, color="red", ls="--", lw=1)
    if sweep.base.stop.depth is not None:
        axes[2].axhline(sweep.base.stop.depth, color="0.5", ls="--", lw=1)
    axes[2].invert_yaxis()
    axes[2].set_xlabel("time [s]")
    fig.suptitle(f"Sweep {sweep.name}: {len(have)} trajectories ("
                 + ", ".join(f"{j}: {COLOURS[j]}" for j in sweep.jobs)
                 + "; dashed: did not end normally; dotted: the horizon)", fontsize=9)
    fig.subplots_adjust(left=0.08, right=0.98, top=0.93, bottom=0.07, hspace=0.15)
    return fig


def figures(sweep: Sweep, rows: list[dict], folder: Path) -> dict[str, Figure]:
    out = {"sweep_metrics": histograms(sweep, rows)}
    for name, fig in (("sweep_values", scatter(sweep, rows)),
                      ("sweep_trajectories", fan(sweep, rows, folder))):
        if fig is not None:
            out[name] = fig
    return out


def write(sweep: Sweep, rows: list[dict], folder: Path) -> list[str]:
    figs = figures(sweep, rows, folder)
    drawing.write(figs, folder)
    return [f"{n}.png" for n in figs]
