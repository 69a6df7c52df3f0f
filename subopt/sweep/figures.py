"""A sweep's figures: a grid of two numbers (depth x speed) as a map of each metric over its two
axes, anything else (a Monte Carlo) as the distribution of each metric per job; each varied
value against each metric; the fan of the trajectories (``--keep-trajectories``). Drawn from
the rows alone; only cases their job measured (``summary.MEASURED``) are drawn, and the titles
say how many were left out."""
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
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.suptitle(f"Sweep {sweep.name}: {len(rows)} cases{_left_out(rows)}", fontsize=10)
    fig.subplots_adjust(left=0.07, right=0.98, top=0.92, bottom=0.09, hspace=0.35, wspace=0.3)
    return fig


def grid_axes(sweep: Sweep):
    """The two varied numbers of a grid sweep (both ``grid``, with numbers, two values or
    more; one fault entry at most), or None: a map of each metric over them reads better than
    its distribution."""
    v = sweep.variables
    if (len(v) != 2 or any(x.random for x in v) or len(sweep.faults) > 1
            or any(isinstance(x.values[0], tuple) or len(x.values) < 2 for x in v)):
        return None
    return v[0], v[1]


def maps(sweep: Sweep, rows: list[dict]) -> Figure | None:
    """Each metric of ``SCATTERED`` (columns) for each job (rows) as a map over the grid's two
    axes, every cell labelled with its value; a cell whose case did not end normally is
    blank."""
    axes2 = grid_axes(sweep)
    if axes2 is None:
        return None
    a, b = axes2
    xs, ys = sorted(set(a.values)), sorted(set(b.values))
    jobs = list(sweep.jobs)
    fig = Figure(figsize=(4.2 * len(SCATTERED), 3.4 * len(jobs)))
    grid = np.atleast_2d(fig.subplots(len(jobs), len(SCATTERED), squeeze=False))
    for i, job in enumerate(jobs):
        cells = {(r[a.name], r[b.name]): r for r in measured(rows, job)}
        for j, key in enumerate(SCATTERED):
            ax = grid[i, j]
            Z = np.full((len(ys), len(xs)), np.nan)
            for (x, y), r in cells.items():
                if r.get(key) is not None and x in xs and y in ys:
                    Z[ys.index(y), xs.index(x)] = float(r[key])
            img = ax.imshow(Z, origin="lower", aspect="auto", cmap="viridis")
            for (yi, xi), v in np.ndenumerate(Z):
                if np.isfinite(v):
                    ax.text(xi, yi, f"{v:.3g}", ha="center", va="center", fontsize=8,
                            color="white" if v < np.nanmean(Z) else "black")
            ax.set_xticks(range(len(xs)), [f"{x:g}" for x in xs], fontsize=8)
            ax.set_yticks(range(len(ys)), [f"{y:g}" for y in ys], fontsize=8)
            ax.set_xlabel(a.name, fontsize=8)
            ax.set_ylabel(b.name, fontsize=8)
            ax.set_title(f"{job}: {SUMMARISED[key]}", fontsize=8)
            fig.colorbar(img, ax=ax, shrink=0.8)
    fig.suptitle(f"Sweep {sweep.name}: each metric over the grid{_left_out(rows)}", fontsize=10)
    fig.subplots_adjust(left=0.07, right=0.97, top=0.9, bottom=0.1, hspace=0.45, wspace=0.35)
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
    grid = maps(sweep, rows)
    out = {"sweep_maps": grid} if grid is not None else {"sweep_metrics": histograms(sweep, rows)}
    for name, fig in (("sweep_values", scatter(sweep, rows)),
                      ("sweep_trajectories", fan(sweep, rows, folder))):
        if fig is not None:
            out[name] = fig
    return out


def write(sweep: Sweep, rows: list[dict], folder: Path) -> dict[str, bytes]:
    """The figures written into the folder; their PNGs, for the report."""
    return drawing.write(figures(sweep, rows, folder), folder)
