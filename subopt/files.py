"""File safety: atomic writes, the results-folder check, and the plain tables subopt reads back.

Every file is written to a temporary name in its own folder and renamed into place, so a
reader never sees half a file. A whole results folder is built in a temporary sibling folder
and swapped in at the end, so an existing folder is never left mixing two runs; a target that
holds anything but subopt's results is refused, never replaced.

This module knows nothing of scenarios, models or solvers: it writes text, bytes and arrays.
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import shutil
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import numpy as np

from . import units
from .errors import OutputError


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


def results_command(folder: Path) -> str | None:
    """The command whose results a folder holds (summary.json's ``command``; ``compare`` for
    comparison.md), or None."""
    folder = Path(folder)
    if (folder / "comparison.md").is_file():
        return "compare"
    try:
        command = json.loads((folder / "summary.json").read_text()).get("command")
    except (OSError, ValueError, AttributeError):
        return None
    return str(command) if command else None


def earlier_results(folder: Path) -> str | None:
    """What a results folder holds, for the line that says it was replaced: ``the results of
    subopt solve (converged) written 2026-12-21 12:00:31``; None where it holds none."""
    folder = Path(folder)
    command = results_command(folder) if folder.is_dir() else None
    if command is None:
        return None
    marker = next(folder / m for m in RESULT_MARKERS if (folder / m).is_file())
    try:
        status = json.loads((folder / "summary.json").read_text()).get("status")
    except (OSError, ValueError, AttributeError):
        status = None
    when = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(marker.stat().st_mtime))
    return (f"the results of subopt {command}" + (f" ({status})" if status else "")
            + f" written {when}")


def check_target(final: Path, command: str | None = None, replace: bool = False) -> None:
    """Refuse a results target whose replacement would destroy something that is not
    subopt's: a file, or a folder of other files (``-o .`` or ``-o ~/Documents``); and, for a
    ``command``, a folder of another command's results unless ``replace`` (a simulation must
    not silently take the place of a solve). Called before the work, so the user does not wait
    for a refusal, and again by ``results_dir``."""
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
    other = results_command(final) if final.is_dir() else None
    if command is not None and other is not None and other != command and not replace:
        raise OutputError(f"{final}: holds the results of 'subopt {other}', not of 'subopt "
                          f"{command}': expected another folder, or --replace to replace them; "
                          "nothing was written")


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
def results_dir(final: Path, command: str | None = None, replace: bool = False) -> Iterator[Path]:
    """Yield a fresh temporary folder beside ``final``; on success swap it in for ``final``.

    On any exception (an interruption included) the temporary folder is removed and ``final``
    is left as it was. ``final`` must be new, empty or earlier results (``check_target``).
    """
    final = Path(final).resolve()   # '-o .' has no name to put the temporary folder beside
    check_target(final, command, replace)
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


def write_json(path: Path, data: dict) -> None:
    write_atomic(path, json.dumps(jsonable(data), indent=2, allow_nan=False) + "\n")


def csv_text(header: list[str], rows) -> str:
    """CSV with ten significant digits, one line per row."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow([f"{v:.10g}" for v in row])
    return buf.getvalue()


def controls_csv(t_grid: np.ndarray, Z: np.ndarray, names: list[str]) -> str:
    """controls.csv: one row per control interval (start, end), the free controls' values."""
    return csv_text(["t_start_s", "t_end_s", *names],
                    ([t_grid[k], t_grid[k + 1], *Z[k]] for k in range(len(Z))))


def actuators_csv(t: np.ndarray, D: np.ndarray, names: list[str]) -> str:
    """actuators.csv: the free actuators' planned positions at the NLP's nodes, linear
    between (deg, rpm: ``units.ACTUATOR_COLUMNS``)."""
    cols = [units.ACTUATOR_COLUMNS[n] for n in names]
    return csv_text(["t_s", *[c for c, _ in cols]],
                    ([t[k], *[units.from_si(D[k, i], u) for i, (_, u) in enumerate(cols)]]
                     for k in range(len(t))))


def read_actuators_csv(path: Path) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """actuators.csv back in SI: (times, positions, actuator names)."""
    with Path(path).open(newline="") as f:
        rows = list(csv.reader(f))
    by_column = {c: (n, u) for n, (c, u) in units.ACTUATOR_COLUMNS.items()}
    named = [by_column[c] for c in rows[0][1:]]
    data = np.array(rows[1:], dtype=float)
    D = np.column_stack([units.to_si(data[:, 1 + i], u) for i, (_, u) in enumerate(named)])
    return data[:, 0], D, [n for n, _ in named]


def read_controls_csv(path: Path) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """The free controls of controls.csv: (interval starts and the last end, Z, names)."""
    with Path(path).open(newline="") as f:
        rows = list(csv.reader(f))
    names = rows[0][2:]
    data = np.array(rows[1:], dtype=float)
    return np.append(data[:, 0], data[-1, 1]), data[:, 2:], names
