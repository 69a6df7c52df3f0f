"""The cases of a sweep on Dask.distributed: a local cluster of worker processes, or the
workers of a running scheduler (``--scheduler tcp://HOST:PORT``).

* One task per case, submitted at once; the scheduler hands them to the workers as they free
  up. Each worker keeps what it built (``jobs._BUILT``) across its cases.
* A case that fails is a row with its status, never an exception here. A case whose worker
  dies is run again on another worker once (the scheduler's ``allowed-failures``); if that
  worker dies too, its row says ``died``.
* Every finished case is in the folder at once (``store.py``): Ctrl-C cancels the rest, keeps
  what finished, and ``--resume`` runs the others.

Dask is imported here only, when a sweep runs.
"""
from __future__ import annotations

import logging
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

from .. import interrupt
from ..report import sweep_page
from ..errors import EXIT_FAILED, EXIT_INTERRUPTED, SuboptError
from ..files import read_controls_csv, write_atomic
from ..progress import QUIET, Reporter
from . import figures, summary
from .jobs import DIED, ERROR, Plan, row_of, run_case
from .spec import Case, Sweep, describe
from .store import Store, versions

#: A task is run again this many times when its worker dies (then its row says ``died``).
RETRIES_IF_WORKER_DIES = 1
#: What a local cluster's workers start with instead of Dask's default environment: without
#: its ``MALLOC_TRIM_THRESHOLD_``. Setting that turns off glibc's raising of the size above
#: which an allocation gets a mapping of its own, so every numpy temporary over 128 kB (a
#: robust case's condensed matrices are megabytes) is mapped, faulted in page by page and
#: unmapped again at every call; the memory it would return to the system is a worker's own
#: working set, allocated again at the next call.
WORKER_CONFIG = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}


class EngineError(SuboptError):
    """No Dask, or no scheduler at the address: one line, exit code 2 (the command line's)."""

    exit_code = 2


@dataclass
class SweepRun:
    """What a sweep did: its folder, its rows in case order, and whether it ran to the end."""

    sweep: Sweep
    folder: Path
    cases: list[Case]
    rows: list[dict]
    skipped: int
    """Cases already in the folder (``--resume``), not run again."""
    interrupted: bool = False
    wall_s: float = 0.0
    workers: int = 0
    files: list[str] = field(default_factory=list)

    @property
    def by_status(self) -> dict[str, int]:
        return summary.by_status(self.rows)

    @property
    def failed(self) -> int:
        return sum(r["status"] not in summary.MEASURED for r in self.rows)

    @property
    def exit_code(self) -> int:
        """130 if interrupted; 1 if a case did not end normally; else 0."""
        if self.interrupted:
            return EXIT_INTERRUPTED
        return EXIT_FAILED if self.failed else 0


def dask_modules():
    try:
        import dask
        from dask import distributed
    except ImportError:
        raise EngineError("subopt sweep and subopt envelope need Dask: pip install "
                          "'subopt[sweep]' (or 'dask[distributed]')") from None
    return dask, distributed


def _plan(sweep: Sweep) -> Plan | None:
    if sweep.plan == "nominal":
        return None
    t_grid, Z, names = read_controls_csv(Path(sweep.plan) / "controls.csv")
    return Plan(t_grid, Z, names)


def client_of(distributed, workers: int | None, scheduler: str | None):
    """A client of the given scheduler, or of a new local cluster: one single-threaded worker
    process per core (or ``workers``), on 127.0.0.1 only, without a dashboard."""
    if scheduler:
        try:
            return distributed.Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError) as exc:
            raise EngineError(f"--scheduler {scheduler}: no Dask scheduler answered ({exc}): "
                              "expected the address a running 'dask scheduler' prints, "
                              "tcp://HOST:PORT") from None
    import dask
    n = workers or os.cpu_count() or 1
    with dask.config.set(WORKER_CONFIG):   # read as each worker's nanny is made
        cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                           host="127.0.0.1", dashboard_address=None,
                                           silence_logs=logging.ERROR)
    return distributed.Client(cluster), cluster


def run_sweep(sweep: Sweep, folder: Path, *, workers: int | None = None,
              scheduler: str | None = None, resume: bool = False, replace: bool = False,
              keep_trajectories: bool = False, report: Reporter = QUIET,
              runner=run_case) -> SweepRun:
    """Run every case not yet in ``folder``; write the table, the summary and the figures.
    ``runner``: what runs a case on a worker (``jobs.run_case``; a benchmark's other way)."""
    dask, distributed = dask_modules()
    t0 = time.perf_counter()
    cases = sweep.cases()
    store = Store(folder, sweep, cases, resume=resume, replace=replace)
    todo = [c for c in cases if c.key not in store.done]
    run = SweepRun(sweep, store.folder, cases, [], skipped=len(cases) - len(todo))
    plan = _plan(sweep)
    try:
        if todo:
            with dask.config.set({"distributed.scheduler.allowed-failures":
                                  RETRIES_IF_WORKER_DIES}):
                run.interrupted = _run(distributed, sweep, todo, plan, store, workers,
                                       scheduler, keep_trajectories, report, run, runner)
    except EngineError:
        store.close(finished=False)
        if not resume and not store.rows:   # nothing ran: the folder this call made goes
            shutil.rmtree(store.folder, ignore_errors=True)
        raise
    finally:
        store.close(finished=not run.interrupted)
        run.rows = store.ordered()
        run.wall_s = time.perf_counter() - t0
    _write_summary(run, store)
    return run


def _run(distributed, sweep, todo, plan, store, workers, scheduler, keep, report, run,
         runner) -> bool:
    """The cases on the cluster, each row stored as it comes; True if interrupted."""
    client, cluster = client_of(distributed, workers, scheduler)
    futures = {}
    try:
        run.workers = len(client.scheduler_info(n_workers=-1)["workers"])
        shared = client.scatter(sweep, broadcast=True)
        for c in todo:
            f = client.submit(runner, shared, c, plan, keep, key=f"case-{c.id}-{c.key}",
                              pure=False)
            futures[f] = c
        progress = Progress(report, len(todo), run.skipped, run.workers)
        try:
            with interrupt.handle_signals(raising=True):
                for f in distributed.as_completed(list(futures)):
                    row, trajectory = _outcome(f, futures[f])
                    row["finished_s"] = time.perf_counter() - progress.t0
                    store.add(row, trajectory)
                    progress.finished(row)
        except interrupt.Interrupted as exc:
            progress.stopped(str(exc))
            return True
        progress.end()
        return False
    finally:
        for f in futures:
            f.cancel()
        client.close()
        if cluster is not None:
            cluster.close()


def _outcome(future, case: Case) -> tuple[dict, dict | None]:
    """The case's row from its task: the job's own, or ``died`` / ``error``."""
    try:
        return future.result()
    except Exception as exc:   # noqa: BLE001 - the task's failure is the case's row
        killed = type(exc).__name__ == "KilledWorker"
        status = DIED if killed else ERROR
        message = (f"its worker died {RETRIES_IF_WORKER_DIES + 1} times while running it"
                   if killed else f"{type(exc).__name__}: {exc}")
        return row_of(case, status, message), None


class Progress:
    """One live line: done, failed, running, cases per minute, time left. The time left comes
    from the cases' own times (each row's ``wall_s`` less its worker's setup, the nominal
    solve and the template), not from the wall clock since the start, which holds the
    cluster's start and every worker's setup: the first estimate would be several times too
    long."""

    def __init__(self, report: Reporter, total: int, skipped: int, workers: int):
        self.report, self.total, self.skipped, self.workers = report, total, skipped, workers
        self.done = self.failed = self._tenth = 0
        self.case_s: list[float] = []
        self.t0 = time.perf_counter()
        report.start(f"sweep on {workers} worker(s)")
        self._show()

    def finished(self, row: dict) -> None:
        self.done += 1
        self.failed += row["status"] not in summary.MEASURED
        own = (row.get("wall_s") or 0.0) - (row.get("setup_s") or 0.0)
        if own > 0:
            self.case_s.append(own)
        self._show()

    def left(self) -> float | None:
        """The time left [s]: the cases to run, at the median case's time, on the workers."""
        if not self.case_s:
            return None
        median = sorted(self.case_s)[len(self.case_s) // 2]
        return (self.total - self.done) * median / max(self.workers, 1)

    def _show(self) -> None:
        dt = time.perf_counter() - self.t0
        rate = self.done / dt * 60 if self.done and dt > 0 else 0.0
        left = self.left()
        running = min(self.workers, self.total - self.done)
        text = (f"{self.done}/{self.total} done, {self.failed} failed, {running} running"
                + (f", {rate:.1f} cases/min" if rate else "")
                + (f", about {duration_text(left)} left" if left is not None else "")
                + (f" ({self.skipped} already in the folder)" if self.skipped else ""))
        self.report.update(text, force=self.done == self.total)
        # not on a terminal (a log file, a batch job): a line at every tenth of the cases
        tenth = 10 * self.done // max(self.total, 1)
        if tenth > self._tenth and not _on_terminal(self.report):
            self._tenth = tenth
            self.report.notice(f"  sweep: {text}")

    def end(self) -> None:
        self.report.end(f"{self.done} cases, {self.failed} failed, in "
                        f"{duration_text(time.perf_counter() - self.t0)}")

    def stopped(self, why: str) -> None:
        self.report.end(f"{why} after {self.done} of {self.total} cases: they are kept; "
                        "--resume runs the others")


def _on_terminal(report: Reporter) -> bool:
    return bool(getattr(report.stream, "isatty", lambda: False)())


def duration_text(s: float) -> str:
    return f"{s:.0f} s" if s < 120 else f"{s / 60:.1f} min"


def _write_summary(run: SweepRun, store: Store) -> None:
    sweep, rows, folder = run.sweep, run.rows, run.folder
    write_atomic(folder / "summary.md", summary.markdown(sweep, rows, run.cases))
    run.files = ["sweep.json", "cases.jsonl", "cases.csv", "summary.md"]
    if store.write_parquet():
        run.files.append("cases.parquet")
    pngs = figures.write(sweep, rows, folder) if rows else {}
    run.files += [f"{n}.png" for n in pngs]
    status = ("interrupted" if run.interrupted else "completed" if not run.failed
              and len(rows) == len(run.cases) else "some cases did not end normally")
    provenance = {"command": "sweep", "scenario": sweep.name, "versions": versions(),
                  "source": sweep.source, "resolved_scenario": sweep.resolved()}
    write_atomic(folder / "report.html", sweep_page(
        sweep.name, status, summary.summarise(sweep, rows, len(run.cases)), summary.SUMMARISED,
        {c.id: describe(c) for c in run.cases}, pngs, provenance))
    run.files.append("report.html")


def terminal_lines(run: SweepRun) -> list[str]:
    """What ``subopt sweep`` prints at the end."""
    s = run.sweep
    counts = ", ".join(f"{n} {st}" for st, n in sorted(run.by_status.items()))
    head = (f"sweep {s.name}: {len(run.rows)} of {len(run.cases)} cases in {run.folder} "
            f"({counts or 'none run'}"
            + (f"; {run.skipped} were already there" if run.skipped else "") + ")")
    out = [head]
    if run.interrupted:
        out.append("interrupted: every finished case is kept; --resume runs the others")
    failed = [r for r in run.rows if r["status"] not in summary.MEASURED]
    text = {c.id: describe(c) for c in run.cases}
    for r in failed[:5]:
        out.append(f"  case {r['case']} ({r['job']}, {text[r['case']]}): {r['status']}"
                   + (f": {r['message']}" if r.get("message") else ""))
    if len(failed) > 5:
        out.append(f"  ... and {len(failed) - 5} more: {run.folder / 'summary.md'}")
    return out
