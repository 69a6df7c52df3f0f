"""Figures, written to files with matplotlib's headless Agg backend.

Data stay in the result objects; this module only draws them. Units for people: bar, degrees,
tonnes; the conversions go through ``subopt.units``.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
from matplotlib.figure import Figure  # noqa: E402

from . import units  # noqa: E402
from .results import write_atomic  # noqa: E402


def save(fig: Figure, path: Path, fmt: str = "png") -> Path:
    """Save atomically (render to memory, then write through a temporary file)."""
    import io
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=120, bbox_inches="tight")
    out = Path(path).with_suffix("." + fmt)
    write_atomic(out, buf.getvalue())
    return out


def status_title(title: str, status: str) -> str:
    """A title that says plainly when a run did not end normally."""
    return title if status in ("completed", "stopped", "converged") else f"{title}  [{status.upper()}]"


def tank_figure(result, tank: str) -> Figure:
    """Four panels for one tank: bottle pressure, tank pressure, water expelled, air flows."""
    t = result.t
    fig = Figure(figsize=(10, 7))
    ax = fig.subplots(2, 2, sharex=True)
    ax[0, 0].plot(t, units.pa_to_bar(result[f"{tank}.bottle_pressure_pa"]))
    ax[0, 0].set_ylabel("bottle pressure [bar]")
    ax[0, 1].plot(t, units.pa_to_bar(result[f"{tank}.tank_pressure_pa"]))
    ax[0, 1].set_ylabel("tank pressure [bar]")
    ax[1, 0].plot(t, result[f"{tank}.water_expelled_kg"] / 1000.0)
    ax[1, 0].set_ylabel("water expelled [t]")
    for key, label in (("blow_flow_kg_s", "blow (bottle to tank)"), ("vent_flow_kg_s", "vent"),
                       ("blowthrough_flow_kg_s", "blow-through (flood port)")):
        ax[1, 1].plot(t, result[f"{tank}.{key}"], label=label)
    ax[1, 1].set_ylabel("air mass flow [kg/s]")
    ax[1, 1].legend(fontsize=8)
    for a in ax[1]:
        a.set_xlabel("time [s]")
    for a in ax.flat:
        a.grid(True, alpha=0.3)
    fig.suptitle(status_title(f"{result.scenario.name}: tank {tank}", result.status))
    return fig


def write_tank_figures(result, out_dir: Path, fmt: str = "png") -> list[Path]:
    return [save(tank_figure(result, t.name), Path(out_dir) / f"tank_{t.name}", fmt)
            for t in result.scenario.tanks]


def motion_figure(runs, title: str, status: str = "completed") -> Figure:
    """The paper's Figure 1: depth, pitch and roll against time.

    ``runs`` is a list of (label, result, line style); e.g. the standard manoeuvre dashed and
    the optimal one solid, as in the paper.
    """
    fig = Figure(figsize=(8, 8))
    ax = fig.subplots(3, 1, sharex=True)
    for label, res, style in runs:
        ax[0].plot(res.t, res["depth_m"], style, label=label)
        ax[1].plot(res.t, res["pitch_deg"], style, label=label)
        ax[2].plot(res.t, res["roll_deg"], style, label=label)
    ax[0].invert_yaxis()
    ax[0].set_ylabel("depth [m]")
    ax[1].set_ylabel("pitch [deg]")
    ax[2].set_ylabel("roll [deg] (+ starboard down)")
    ax[2].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
    if len(runs) > 1:
        ax[0].legend()
    fig.suptitle(status_title(title, status))
    return fig
