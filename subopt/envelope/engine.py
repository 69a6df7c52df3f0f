"""The envelope's tasks on the sweep's Dask engine (``sweep.engine``): a local cluster of worker
processes, or the workers of a running scheduler.

One task per procedure and row (``trials.run_task``); a row's optimal task waits for its
standard one, whose boundaries start its searches.
A finished task is in the folder at once (``tasks.jsonl``, appended and flushed; the tables
rewritten): Ctrl-C cancels the rest and keeps what finished, ``--resume`` runs the others, a
task whose worker dies is run again on another once, then its row says ``died``.
"""
from __future__ import annotations

import json
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

from .. import interrupt
from ..errors import EXIT_FAILED, EXIT_INTERRUPTED
from ..files import jsonable, write_atomic, write_json
from ..progress import QUIET, Reporter
from ..sweep.engine import (RETRIES_IF_WORKER_DIES, EngineError, client_of, dask_modules,
                            duration_text)
from ..sweep.jobs import DIED, ERROR
from ..sweep.store import check, versions
from . import tables
from .spec import Envelope
from .trials import run_task


@dataclass
class EnvelopeRun:
    """What an envelope did: its folder, its finished tasks, and whether it ran to the end."""

    envelope: Envelope
    folder: Path
    tasks: list[dict]
    skipped: int
    interrupted: bool = False
    wall_s: float = 0.0
    workers: int = 0
    files: list[str] = field(default_factory=list)

    @property
    def failed(self) -> int:
        return sum(t["status"] != "done" for t in self.tasks)

    @property
    def exit_code(self) -> int:
        """130 if interrupted; 1 if a task or a run did not end normally; else 0."""
        if self.interrupted:
            return EXIT_INTERRUPTED
        return EXIT_FAILED if self.failed or any(t["exit_code"] for t in self.tasks) else 0


class Store:
    """The envelope's folder: the tasks already in it, and the tasks as they come."""

    def __init__(self, folder: Path, env: Envelope, *, resume: bool, replace: bool):
        self.folder, self.env = Path(folder), env
        self.keys = {env.task_key(p, r): (p, r) for p, r in env.tasks()}
        check(self.folder, resume, replace, "envelope", "tasks")
        self.folder.mkdir(parents=True, exist_ok=True)
        self.done: dict[str, dict] = self._read() if resume else {}
        self.started = time.time()
        write_json(self.folder / "envelope.json", self._manifest(False))
        self._log = open(self.folder / "tasks.jsonl", "a" if resume else "w", encoding="utf-8")

    def _read(self) -> dict[str, dict]:
        out = {}
        path = self.folder / "tasks.jsonl"
        if path.is_file():
            for line in path.read_text(encoding="utf-8").splitlines():
                try:
                    task = json.loads(line)
                except ValueError:
                    continue   # a line cut by a crash: its task runs again
                if task.get("key") in self.keys and task.get("status") != DIED:
                    out[task["key"]] = task
        return out

    def add(self, task: dict) -> None:
        self.done[task["key"]] = task
        self._log.write(json.dumps(jsonable(task), allow_nan=False) + "\n")
        self._log.flush()
        os.fsync(self._log.fileno())
        self.write_tables()

    def ordered(self) -> list[dict]:
        order = {k: i for i, k in enumerate(self.keys)}
        return sorted(self.done.values(), key=lambda t: order[t["key"]])

    def write_tables(self) -> None:
        tasks = self.ordered()
        write_atomic(self.folder / "envelope.csv", tables.trials_csv(self.env, tasks))
        write_atomic(self.folder / "boundary.csv", tables.boundary_csv(self.env, tasks))

    def close(self, finished: bool) -> None:
        if not self._log.closed:
            self._log.close()
            self.write_tables()
            write_json(self.folder / "envelope.json", self._manifest(finished))

    def _manifest(self, finished: bool) -> dict:
        return {"command": "envelope", "envelope": self.env.resolved(), "tasks": len(self.keys),
                "finished_tasks": len(self.done),
                "complete": finished and len(self.done) == len(self.keys),
                "started": self.started, "versions": versions()}


def run_envelope(env: Envelope, folder: Path, *, workers: int | None = None,
                 scheduler: str | None = None, resume: bool = False, replace: bool = False,
                 report: Reporter = QUIET, runner=run_task) -> EnvelopeRun:
    """Run every task not yet in ``folder``; write the tables, the summary, the figure and the
    report. ``runner``: what runs a task on a worker (``trials.run_task``; tests' other ways)."""
    dask, distributed = dask_modules()
    t0 = time.perf_counter()
    store = Store(folder, env, resume=resume, replace=replace)
    todo = [(k, p, r) for k, (p, r) in store.keys.items() if k not in store.done]
    run = EnvelopeRun(env, store.folder, [], skipped=len(store.keys) - len(todo))
    try:
        if todo:
            with dask.config.set({"distributed.scheduler.allowed-failures":
                                  RETRIES_IF_WORKER_DIES}):
                run.interrupted = _run(distributed, env, todo, store, workers, scheduler,
                                       report, run, runner)
    except EngineError:
        store.close(finished=False)
        if not resume and not store.done:
            shutil.rmtree(store.folder, ignore_errors=True)
        raise
    finally:
        store.close(finished=not run.interrupted)
        run.tasks = store.ordered()
        run.wall_s = time.perf_counter() - t0
    run.files = write_results(run)
    return run


def _run(distributed, env, todo, store, workers, scheduler, report, run, runner) -> bool:
    """The tasks on the cluster, each stored as it comes; True if interrupted."""
    client, cluster = client_of(distributed, workers, scheduler)
    futures = {}
    try:
        run.workers = len(client.scheduler_info(n_workers=-1)["workers"])
        shared = client.scatter(env, broadcast=True)
        # the standard tasks first: each optimal task starts from its row's standard boundary
        # (a finished one from the folder, or the task's future, which Dask hands over)
        standard = {r: t for t in store.done.values() if t["procedure"] == "standard"
                    for r in [t["row"]]}
        order = sorted(todo, key=lambda t: t[1] != "standard")
        for n, (key, procedure, row) in enumerate(order):
            guesses = standard.get(row) if procedure == "optimal" else None
            f = client.submit(runner, shared, procedure, row, guesses, key=f"envelope-{key}",
                              pure=False, priority=len(order) - n)
            futures[f] = (key, procedure, row)
            if procedure == "standard":
                standard[row] = f
        report.start(f"envelope on {run.workers} worker(s)")
        done, t_start = 0, time.perf_counter()
        try:
            with interrupt.handle_signals(raising=True):
                for f in distributed.as_completed(list(futures)):
                    store.add(_outcome(f, env, *futures[f]))
                    done += 1
                    runs = sum(len(t["trials"]) for t in store.done.values())
                    dt = time.perf_counter() - t_start
                    report.update(f"{done}/{len(todo)} tasks, {runs} runs, "
                                  f"{runs / dt * 60:.1f} runs/min", force=done == len(todo))
        except interrupt.Interrupted as exc:
            report.end(f"{exc} after {done} of {len(todo)} tasks: they are kept; --resume "
                       "runs the others")
            return True
        report.end(f"{done} tasks in {duration_text(time.perf_counter() - t_start)}")
        return False
    finally:
        for f in futures:
            f.cancel()
        client.close()
        if cluster is not None:
            cluster.close()


def _outcome(future, env: Envelope, key: str, procedure: str, row: int) -> dict:
    """The task's result, or a task of no runs that says ``died`` or ``error``."""
    try:
        return future.result()
    except Exception as exc:   # noqa: BLE001 - the task's failure is its row
        killed = type(exc).__name__ == "KilledWorker"
        return {"procedure": procedure, "row": row, "key": key, "trials": [], "boundaries": [],
                "status": DIED if killed else ERROR, "exit_code": EXIT_FAILED,
                "message": (f"its worker died {RETRIES_IF_WORKER_DIES + 1} times while "
                            "running it" if killed else f"{type(exc).__name__}: {exc}")}


def write_results(run) -> list[str]:
    """summary.json, the figures and report.html, after the tables; the figures' module
    (matplotlib) imported only here, where they are drawn."""
    from . import figures
    folder = run.folder
    s = tables.summary(run)
    write_json(folder / "summary.json", s)
    files = ["envelope.json", "tasks.jsonl", "envelope.csv", "boundary.csv", "summary.json"]
    pngs = figures.write(run.envelope, run.tasks, folder) if run.tasks else {}
    files += [f"{n}.png" for n in pngs]
    write_atomic(folder / "report.html", tables.page(run, s, pngs))
    return files + ["report.html"]
