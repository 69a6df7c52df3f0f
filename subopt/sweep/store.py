"""A sweep's results folder, written as its cases finish.

* ``cases.jsonl``: one line per finished case, appended and flushed to disk as it finishes, so
  that Ctrl-C, a crash or a dead machine keep every case finished before it. It is what
  ``--resume`` reads: a case whose key is in it is not run again (unless its worker died).
* ``cases.csv`` (and ``cases.parquet`` with pyarrow): the table of every finished case in case
  order, rewritten atomically as cases finish and at the end.
* ``sweep.json``: the resolved sweep, the versions, and the counts; it marks the folder as a
  sweep's.
* ``trajectories/case_N.csv`` with ``--keep-trajectories``; ``summary.md`` and the figures at
  the end (``summary.py``, ``figures.py``).
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import shutil
import sys
import time
from pathlib import Path

from ..version import __version__
from ..errors import OutputError
from ..files import check_target, csv_text, jsonable, write_atomic, write_json
from .jobs import DIED, METRICS
from .spec import Case, Sweep
from .summary import by_status

#: The columns of cases.csv before the varied values, and after them.
HEAD = ("case", "key", "job")
TAIL = ("fault", "status", "exit_code", *METRICS, "pitch_limit_met", "objective", "iterations", "tries",
        "reused_build", "gap_roll_deg", "gap_depth_m", "setup_s", "build_s", "solve_s", "wall_s",
        "finished_s", "worker",
        "message")
#: Columns that differ from run to run of the same sweep (timings, the worker): left out when
#: two runs are compared (``deterministic``).
VOLATILE = ("setup_s", "build_s", "solve_s", "wall_s", "finished_s", "worker")
#: cases.csv is rewritten at most this often while cases finish [s] (and always at the end).
REWRITE_S = 5.0


class Store:
    """The results folder of one sweep: what is already in it, and the rows as they come."""

    def __init__(self, folder: Path, sweep: Sweep, cases: list[Case], *, resume: bool = False,
                 replace: bool = False):
        self.folder, self.sweep, self.cases = Path(folder), sweep, cases
        self.by_key = {c.key: c for c in cases}
        check(self.folder, resume, replace)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.rows: dict[str, dict] = self._read() if resume else {}
        self._written = 0.0
        self.started = time.time()
        write_json(self.folder / "sweep.json", self._manifest(finished=False))
        self._log = open(self.folder / "cases.jsonl", "a" if resume else "w", encoding="utf-8")

    def _read(self) -> dict[str, dict]:
        """The rows already in cases.jsonl, by key; a line cut by a crash is skipped (its case
        runs again), and so is a case whose worker died."""
        out = {}
        path = self.folder / "cases.jsonl"
        if not path.is_file():
            return out
        for line in path.read_text(encoding="utf-8").splitlines():
            try:
                row = json.loads(line)
            except ValueError:
                continue
            if row.get("key") in self.by_key and row.get("status") != DIED:
                out[row["key"]] = row
        return out

    @property
    def done(self) -> set[str]:
        return set(self.rows)

    def add(self, row: dict, trajectory: dict | None = None) -> None:
        """A finished case: appended to cases.jsonl at once; cases.csv rewritten now and
        then."""
        self.rows[row["key"]] = row
        self._log.write(json.dumps(jsonable(row), allow_nan=False) + "\n")
        self._log.flush()
        os.fsync(self._log.fileno())
        if trajectory is not None:
            t = self.folder / "trajectories"
            t.mkdir(exist_ok=True)
            names = list(trajectory)
            write_atomic(t / f"case_{row['case']}.csv",
                         csv_text(names, zip(*[trajectory[n] for n in names])))
        if time.monotonic() - self._written > REWRITE_S:
            self.write_table()

    def columns(self) -> list[str]:
        varied = [v.name for v in self.sweep.variables]
        extra = sorted({k for r in self.rows.values() for k in r}
                       - set(HEAD) - set(TAIL) - set(varied))
        return [*HEAD, *varied, *TAIL[:-1], *extra, TAIL[-1]]

    def ordered(self) -> list[dict]:
        """The finished rows in case order."""
        return sorted(self.rows.values(), key=lambda r: r["case"])

    def write_table(self) -> None:
        cols = self.columns()
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(cols)
        for r in self.ordered():
            w.writerow([cell(r.get(c)) for c in cols])
        write_atomic(self.folder / "cases.csv", buf.getvalue())
        self._written = time.monotonic()

    def write_parquet(self) -> bool:
        """cases.parquet when pyarrow is installed (a large sweep's table, typed)."""
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            return False
        cols, rows = self.columns(), self.ordered()
        table = pa.table({c: [r.get(c) for r in rows] for c in cols})
        tmp = self.folder / ".cases.parquet.tmp"
        pq.write_table(table, tmp)
        os.replace(tmp, self.folder / "cases.parquet")
        return True

    def close(self, finished: bool) -> None:
        if self._log.closed:
            return
        self._log.close()
        self.write_table()
        write_json(self.folder / "sweep.json", self._manifest(finished))

    def _manifest(self, finished: bool) -> dict:
        counts = by_status(self.rows.values())
        return {"command": "sweep", "sweep": self.sweep.resolved(), "cases": len(self.cases),
                "finished_cases": sum(counts.values()), "by_status": counts,
                "complete": finished and sum(counts.values()) == len(self.cases),
                "started": self.started, "versions": versions()}


def check(f: Path, resume: bool, replace: bool, command: str = "sweep",
          items: str = "cases") -> None:
    """Refuse a folder a sweep (or an envelope: ``command``, whose ``<command>.json`` marks its
    folder) cannot write (``files.check_target``'s rules, and its earlier results without
    --resume or --replace), before any work; with --replace, remove what it replaces."""
    if f.is_dir() and (f / f"{command}.json").is_file():
        if resume or replace:
            if replace and not resume:
                shutil.rmtree(f)
            return
        raise OutputError(f"{f}: holds an earlier {command}'s results: expected --resume to "
                          f"run only the {items} not yet in it, --replace to start again, or "
                          "another folder (-o); nothing was written")
    if resume:
        raise OutputError(f"{f}: no {command}'s results to resume (no {command}.json): expected "
                          f"the folder of an interrupted {command}")
    check_target(f, command, replace)   # refuses what is not subopt's
    if replace and f.is_dir() and any(f.iterdir()):
        shutil.rmtree(f)   # another command's results, replaced as asked


def cell(v) -> str:
    """A CSV cell: ten significant digits for a number, empty for none."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "" if not math.isfinite(v) else f"{v:.10g}"
    if isinstance(v, (list, tuple)):   # a list-valued key's value (a valve's bounds)
        return "[" + ", ".join(cell(x) for x in v) + "]"
    return str(v)


def versions() -> dict:
    import casadi
    import numpy
    out = {"subopt": __version__, "casadi": casadi.__version__, "numpy": numpy.__version__,
           "python": sys.version.split()[0]}
    try:
        import dask
        import distributed
        out.update(dask=dask.__version__, distributed=distributed.__version__)
    except ImportError:
        pass
    return out


def deterministic(path: Path) -> list[list[str]]:
    """cases.csv without its volatile columns (timings, the worker): what two runs of one sweep
    must agree on."""
    with Path(path).open(newline="") as f:
        rows = list(csv.reader(f))
    keep = [i for i, c in enumerate(rows[0]) if c not in VOLATILE]
    return [[r[i] for i in keep] for r in rows]
