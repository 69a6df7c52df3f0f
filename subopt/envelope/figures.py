"""The envelope figure: one panel per procedure over the two axes (depth down, speed across),
the largest recoverable size as filled contours, the boundary for the base file's own casualty
size as a bold line with its recoverable side shaded, and the other procedures' boundaries
for that size dashed, for comparison. Drawn from the tasks alone."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .. import drawing
from .spec import Envelope
from .tables import found, grid

#: One colour per procedure, fixed so that two envelopes read alike.
COLOURS = {"standard": "0.2", "optimal": "tab:blue"}


def envelope_figure(env: Envelope, tasks: list[dict]) -> Figure:
    a, b = env.axes
    procs = list(env.procedures)
    fig = Figure(figsize=(5.2 * len(procs) + 1.0, 4.6))
    axes = np.atleast_1d(fig.subplots(1, len(procs), sharey=True))
    X, Y = np.meshgrid(b.values, a.values)
    lo, hi = env.size_range
    levels = np.linspace(lo, hi, 9)
    base = env.base_size
    grids = {p: np.where(np.isnan(grid(env, tasks, p)) & found(env, tasks, p), lo,
                         grid(env, tasks, p)) for p in procs}
    filled = None
    for ax, p in zip(axes, procs):
        g = grids[p]
        if np.isfinite(g).sum() >= 4:
            filled = ax.contourf(X, Y, g, levels=levels, cmap="viridis", extend="neither")
            if np.nanmin(g) <= base <= np.nanmax(g):
                ax.contourf(X, Y, g, levels=[base, hi + 1], colors="none", hatches=["//"])
                ax.contour(X, Y, g, levels=[base], colors=COLOURS.get(p, "k"), linewidths=2.5)
            for q in procs:
                if q != p and np.isfinite(grids[q]).sum() >= 4 and \
                        np.nanmin(grids[q]) <= base <= np.nanmax(grids[q]):
                    ax.contour(X, Y, grids[q], levels=[base], colors=COLOURS.get(q, "k"),
                               linewidths=1.2, linestyles="--")
        ax.plot(X.ravel(), Y.ravel(), ".", color="0.6", ms=3)
        ax.set_title(f"{p}: bold, the boundary at {env.size_name} = {base:g}\n(hatched: "
                     f"recovered; dashed: the other procedure's)", fontsize=9)
        ax.set_xlabel(b.name.replace("_", " "))
    axes[0].set_ylabel(a.name.replace("_", " "))
    if a.name.startswith("depth"):
        axes[0].invert_yaxis()
    if filled is not None:
        cb = fig.colorbar(filled, cax=fig.add_axes([0.88, 0.11, 0.015, 0.72]))
        cb.set_label(f"largest recoverable {env.size_name}")
    fig.suptitle(f"Envelope {env.name}: the largest recoverable {env.size_name} (to "
                 f"{env.tolerance:g})", fontsize=10)
    fig.subplots_adjust(left=0.07, right=0.86 if filled is not None else 0.98, top=0.83,
                        bottom=0.11, wspace=0.12)
    return fig


def write(env: Envelope, tasks: list[dict], folder: Path) -> dict[str, bytes]:
    """The figure written into the folder; its PNG, for the report."""
    return drawing.write({"envelope": envelope_figure(env, tasks)}, folder)
