"""Result files: trajectory.csv and summary.json, written atomically.

Every file is written to a temporary name in its own folder and renamed into place, so a
reader never sees half a file. A whole results folder is built in a temporary sibling folder
and swapped in at the end, so an existing folder is never left mixing two runs.
"""
from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import platform
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import numpy as np

from . import __version__
from .errors import OutputError

#: Per-tank columns of trajectory.csv (a published format: keep these names and this order).
TANK_COLUMNS = ("blow", "vent", "bottle_pressure_pa", "bottle_air_kg", "tank_pressure_pa",
                "tank_air_kg", "water_expelled_kg", "vented_air_kg", "blowthrough_air_kg")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: tempfile makes its files 0600 and folders 0700; results get the modes of any other file
#: the user writes (0666 and 0777 less the umask), so a shared results folder stays readable
_MASK = _umask()
FILE_MODE, DIR_MODE = 0o666 & ~_MASK, 0o777 & ~_MASK

#: What marks a folder as subopt's results: an existing target is replaced only if it holds
#: one of these at its top (or nothing at all).
RESULT_MARKERS = ("summary.json", "comparison.md")


def check_target(final: Path) -> None:
    """Refuse a results target whose replacement would destroy something that is not
    subopt's: a file, or a folder of other files (``-o .`` or ``-o ~/Documents``). Called
    before the work (so the user does not wait for a refusal) and again when the results are
    written (``results_dir``)."""
    final = Path(final)
    base = final.absolute().parent
    while not base.exists():   # the folders to be made: the nearest one there must take them
        base = base.parent
    if not base.is_dir() or not os.access(base, os.W_OK | os.X_OK):
        raise OutputError(f"{final}: cannot be written ({base} is not a folder this user can "
                          "write in); nothing was written")
    if final.exists() and not final.is_dir():
        raise OutputError(f"{final}: exists and is not a folder: expected a new folder or an "
                          "earlier results folder; nothing was written")
    if final.is_dir() and any(final.iterdir()) and not any(
            (final / m).is_file() for m in RESULT_MARKERS):
        raise OutputError(f"{final}: holds files that are not subopt's results (no "
                          f"{' or '.join(RESULT_MARKERS)}): expected a new folder, an empty one "
                          "or an earlier results folder, which is replaced; nothing was written")


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write a file through a temporary file in the same folder and an atomic rename."""
    path = Path(path)
    mode = "wb" if isinstance(data, bytes) else "w"
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, FILE_MODE)
        with os.fdopen(fd, mode, **({} if mode == "wb" else {"encoding": "utf-8", "newline": ""})) as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextmanager
def results_dir(final: Path) -> Iterator[Path]:
    """Yield a fresh temporary folder beside ``final``; on success swap it in for ``final``.

    On any exception (an interruption included) the temporary folder is removed and ``final``
    is left as it was. ``final`` must be new, empty or earlier results (``check_target``).
    """
    final = Path(final).resolve()   # '-o .' has no name to put the temporary folder beside
    check_target(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", suffix=".new", dir=final.parent))
    try:
        tmp.chmod(DIR_MODE)
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if final.exists():
        old = final.parent / f".{final.name}.{os.getpid()}.old"
        os.replace(final, old)
    os.replace(tmp, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def trajectory_columns(result) -> list[tuple[str, np.ndarray]]:
    """The columns of trajectory.csv: t_s, then per tank the published tank columns."""
    cols = [("t_s", result.t)]
    cols += [(name, result[name]) for name in extra_columns(result)]
    for t in result.scenario.tanks:
        cols += [(f"{t.name}.{c}", result[f"{t.name}.{c}"]) for c in TANK_COLUMNS]
    return cols


def extra_columns(result) -> list[str]:
    """Vessel columns ahead of the tank columns (the free-hull model adds its own)."""
    return list(result.model.vessel_columns)


def trajectory_csv(result) -> str:
    cols = trajectory_columns(result)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([c for c, _ in cols])
    data = np.column_stack([v for _, v in cols])
    for row in data:
        w.writerow([f"{v:.10g}" for v in row])
    return buf.getvalue()


def software_versions() -> dict[str, str]:
    import casadi
    import matplotlib
    import yaml
    out = {"subopt": __version__, "casadi": casadi.__version__, "numpy": np.__version__,
           "matplotlib": matplotlib.__version__, "pyyaml": yaml.__version__,
           "python": platform.python_version(),
           "omp_num_threads": os.environ.get("OMP_NUM_THREADS")}
    out.update(bundled_solver_versions())
    return out


def bundled_solver_versions() -> dict[str, str]:
    """IPOPT's, FATROP's and MUMPS's versions, read off the versioned library files CasADi's
    wheel ships (libipopt.so.3.14.19, ...): CasADi has no API for them."""
    import re

    import casadi
    folder = Path(casadi.__file__).parent
    out = {}
    for name, lib in (("ipopt", "libipopt"), ("fatrop", "libfatrop"),
                      ("coinmumps_library", "libcoinmumps")):
        versions = sorted((m.group(1) for f in folder.glob(f"{lib}.so.*")
                           if (m := re.fullmatch(rf"{lib}\.so\.(\d+\.\d+\.\d+)", f.name))),
                          key=lambda v: tuple(map(int, v.split("."))))
        out[name] = versions[-1] if versions else "unknown (not a versioned file in casadi's folder)"
    return out


def jsonable(obj):
    """Plain JSON data: numpy values converted, non-finite floats as null."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        x = float(obj)
        return x if math.isfinite(x) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    return obj


def scenario_hash(resolved: dict) -> str:
    text = json.dumps(jsonable(resolved), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def tank_summary(result) -> dict:
    """Final values per tank, with the air-mass balance that checks the integration."""
    out = {}
    for t in result.scenario.tanks:
        c = lambda k: float(result[f"{t.name}.{k}"][-1])  # noqa: E731
        m0 = t.bottle_initial_mass + float(result[f"{t.name}.tank_air_kg"][0])
        total = c("bottle_air_kg") + c("tank_air_kg") + c("vented_air_kg") + c("blowthrough_air_kg")
        out[t.name] = {
            "bottle_pressure_bar": c("bottle_pressure_pa") / 1e5,
            "bottle_air_kg": c("bottle_air_kg"),
            "tank_pressure_bar": c("tank_pressure_pa") / 1e5,
            "tank_air_kg": c("tank_air_kg"),
            "water_expelled_kg": c("water_expelled_kg"),
            "water_expelled_fraction": c("water_expelled_kg") / (
                result.scenario.environment.sea_density * t.max_water_expelled_volume),
            "vented_air_kg": c("vented_air_kg"),
            "blowthrough_air_kg": c("blowthrough_air_kg"),
            "air_used_kg": t.bottle_initial_mass - c("bottle_air_kg"),
            "air_mass_balance_error_kg": total - m0,
        }
    return out


def motion_summary(result) -> dict:
    """Manoeuvre metrics of a free run (the paper's Figure 1 quantities)."""
    sc = result.scenario
    air = sum(t.bottle_initial_mass - float(result[f"{t.name}.bottle_air_kg"][-1]) for t in sc.tanks)
    reached = result.status == "stopped" and sc.stop.depth is not None
    return {
        "stop_depth_m": sc.stop.depth,
        "time_to_stop_depth_s": float(result.t[-1]) if reached else None,
        "final_depth_m": float(result["depth_m"][-1]),
        "max_abs_roll_deg": float(np.max(np.abs(result["roll_deg"]))),
        "max_pitch_deg": float(np.max(result["pitch_deg"])),
        "min_pitch_deg": float(np.min(result["pitch_deg"])),
        "final_speed_mps": float(result["u_mps"][-1]),
        "air_used_kg": air,
        "mass_lost_kg": float(result["mass_kg"][0] - result["mass_kg"][-1]),
    }


def summary(result, extra: dict | None = None) -> dict:
    resolved = result.scenario.to_dict()
    out = {
        "scenario": result.scenario.name,
        "source": result.scenario.source,
        "command": "simulate",
        "status": result.status,
        "message": result.message,
        "duration_s": float(result.t[-1]),
        "motion": motion_summary(result) if result.scenario.is_free else None,
        "tanks": tank_summary(result),
        "integrator": result.stats,
        "versions": software_versions(),
        "scenario_sha256": scenario_hash(resolved),
        "resolved_scenario": resolved,
    }
    if extra:
        out.update(extra)
    return jsonable(out)


def write_json(path: Path, data: dict) -> None:
    write_atomic(path, json.dumps(jsonable(data), indent=2, allow_nan=False) + "\n")


def controls_csv(opt_result) -> str:
    """controls.csv: one row per control interval, the free valves' apertures."""
    r = opt_result
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["t_start_s", "t_end_s", *r.control_names])
    for k in range(len(r.Z)):
        w.writerow([f"{r.t_grid[k]:.10g}", f"{r.t_grid[k + 1]:.10g}", *[f"{v:.10g}" for v in r.Z[k]]])
    return buf.getvalue()


def read_controls_csv(path: Path) -> dict:
    """The free controls of an earlier solve: {"t": interval starts + end, "Z", "names"}."""
    rows = list(csv.reader(Path(path).open()))
    names = rows[0][2:]
    data = np.array(rows[1:], dtype=float)
    return {"t": np.append(data[:, 0], data[-1, 1]), "Z": data[:, 2:], "names": names}


def solve_summary(r, command: str = "solve") -> dict:
    """summary.json of a solve: status first, then what was solved and what came out."""
    resolved = r.scenario.to_dict()
    st = r.settings
    return jsonable({
        "scenario": r.scenario.name,
        "source": r.scenario.source,
        "command": command,
        "status": r.status,
        "optimal": r.status == "converged",
        "exit_code": r.exit_code,
        "diagnosis": r.diagnosis or None,
        "solver": {"name": st.solver, "status": r.solver_status, "iterations": r.iterations,
                   "derivatives": st.derivatives, "compiled_library": r.compile_info or None,
                   "passes": r.passes, "build_time_s": r.build_time, "solve_time_s": r.solve_time},
        "problem": {"transcription": st.transcription, "scheme": st.scheme, "degree": st.degree,
                    "intervals": st.intervals, "horizon_s": st.horizon, "controls": st.controls,
                    "free_controls": r.control_names, "after_horizon": st.after_horizon,
                    "pitch_max_deg": None if st.pitch_max is None else math.degrees(st.pitch_max)},
        "objective": r.objective,
        "objective_terms": r.terms,
        "metrics": r.metrics,
        "after_horizon_phase": r.phase2 or None,
        "resimulation": {"status": r.resim.status, "message": r.resim.message,
                         "gap": r.gap, "integrator": r.resim.stats},
        "convergence_history": r.history,
        "versions": software_versions(),
        "scenario_sha256": scenario_hash(resolved),
        "resolved_scenario": resolved,
    })


def write_solve(r, out_dir: Path, fmt: str = "png", plots: bool = True, command: str = "solve") -> None:
    """All files of a solve into out_dir (which the caller swaps in atomically)."""
    from . import plots as pl
    write_atomic(out_dir / "trajectory.csv", trajectory_csv(r.resim))
    write_atomic(out_dir / "controls.csv", controls_csv(r))
    write_json(out_dir / "summary.json", solve_summary(r, command))
    if plots:
        pl.write_solve_figures(r, out_dir, fmt)
