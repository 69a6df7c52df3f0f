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
from .files import write_atomic  # noqa: E402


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


def tank_figure(result, tank: str, status: str | None = None) -> Figure:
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
    fig.suptitle(status_title(f"{result.scenario.name}: tank {tank}", status or result.status))
    return fig


def write_tank_figures(result, out_dir: Path, fmt: str = "png", status: str | None = None) -> list[Path]:
    return [save(tank_figure(result, t.name, status), Path(out_dir) / f"tank_{t.name}", fmt)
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


def valve_figure(runs, kind: str, tanks, title: str, status: str, horizon: float) -> Figure:
    """The paper's Figures 2 (blow) and 3 (vent): aperture of each tank against time."""
    fig = Figure(figsize=(9, 2.0 * len(tanks) + 1))
    ax = fig.subplots(len(tanks), 1, sharex=True, squeeze=False)[:, 0]
    for a, tank in zip(ax, tanks):
        for label, res, style in runs:
            a.step(res.t, res[f"{tank}.{kind}"], style, where="post", label=label)
        a.set_ylabel(f"{tank}")
        a.set_ylim(-0.05, 1.05)
        a.axvline(horizon, color="0.6", lw=0.8)
        a.grid(True, alpha=0.3)
    ax[0].legend(fontsize=8)
    ax[-1].set_xlabel("time [s]")
    fig.suptitle(status_title(f"{title}: {kind} valve apertures", status))
    return fig


def comparison_figure(c) -> Figure:
    """Figure 1 of a comparison: the standard run dashed, the two optima; a run that did not
    converge carries its status in its label, and the title says so."""
    def label(name, r):
        return name if r.ok else f"{name} [{r.status}]"
    styles = {"blow-only": "-.", "blow+vent": "-"}
    runs = [("standard", c.standard, "--")] + [(label(n, r), r.resim, styles[n])
                                              for n, r in c.optima]
    return motion_figure(runs, f"{c.scenario.name}: comparison",
                         "converged" if c.ok else "not all converged")


def write_solve_figures(r, out_dir: Path, fmt: str = "png") -> list[Path]:
    """Figure 1 (standard dashed, optimal solid), Figures 2-3, tank panels of the optimum."""
    label = "optimal" if r.status == "converged" else f"{r.status} (not optimal)"
    runs = [("standard", r.standard, "--"), (label, r.resim, "-")]
    name = r.scenario.name
    tanks = sorted({c.split(".")[0] for c in r.control_names}, key=[t.name for t in r.scenario.tanks].index)
    out = [save(motion_figure(runs, name, r.status), Path(out_dir) / "figure1_depth_pitch_roll", fmt)]
    out.append(save(valve_figure(runs, "blow", tanks, name, r.status, r.settings.horizon),
                    Path(out_dir) / "figure2_blow", fmt))
    out.append(save(valve_figure(runs, "vent", tanks, name, r.status, r.settings.horizon),
                    Path(out_dir) / "figure3_vent", fmt))
    out += write_tank_figures(r.resim, out_dir, fmt, status=r.status)
    return out
