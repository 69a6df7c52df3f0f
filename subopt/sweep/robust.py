"""A decomposed robust plan's cases on Dask workers (``subopt solve`` of a robust scenario).

The master (``ocp/decomposed.py``) keeps every case's iterate and calls its cases once per
round: linearise, check the rows a step breaks, try a step, finish. Here each round is one task
per worker, holding the calls of the cases it holds (cases dealt round-robin); that worker keeps
the case's built NLP (``_BLOCKS``) between rounds, so an outer iteration moves iterates and
condensed matrices, never problems. Each task carries the case's iterate, so a case whose
worker died is rebuilt on another (the worker that has no block for it says so, and the
case's spec is sent again) and answers as the lost one would: a killed worker costs the
rebuild's time, not the answer.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ..ocp.decomposed import CaseSpec, Shared, build_block, trials
from ..ocp.robust import Finished
from .engine import RETRIES_IF_WORKER_DIES, EngineError, client_of, dask_modules

#: The blocks this worker process holds, by case (``CaseSpec.key``), and what the cases of
#: one robust problem share (by ``CaseSpec.key[0]``).
_BLOCKS: dict = {}
_SHARED: dict = {}


def _block(key: tuple, spec: CaseSpec | None):
    block = _BLOCKS.get(key)
    if block is None:
        problem = key[0]
        if problem not in _SHARED:
            _SHARED.clear()   # one robust problem at a time per worker
            _BLOCKS.clear()
            _SHARED[problem] = Shared(spec.scenario, spec.opt)
        block = _BLOCKS[key] = build_block(spec, _SHARED[problem])
    return block


def _answer(out):
    """A block's answer as it travels: a finished case's runs without their models'
    expressions."""
    if isinstance(out, Finished):
        out = dataclasses.replace(out, robust_plan=_portable(out.robust_plan),
                                  nominal_plan=_portable(out.nominal_plan))
    return out


@dataclass(frozen=True)
class Missing:
    """A worker's answer where it holds no block for some of its cases and was sent no
    spec to build them (a worker that replaced a killed one): their places in the task."""

    at: tuple


def call_each(items: list, op: str, *common):
    """Each (key, spec or None, args) of one worker's cases called in turn, one task for
    them all (a task per case costs the scheduler's round trip per case, and a spec's
    serialisation as much again: a spec travels only until its block is built). A trial
    stops at the first case that cannot follow the step, as ``decomposed.trials`` does in
    one process. ``Missing`` where a block is neither held nor buildable here."""
    lost = tuple(i for i, (key, spec, _) in enumerate(items)
                 if spec is None and key not in _BLOCKS)
    if lost:
        return Missing(lost)
    blocks = [_block(key, spec) for key, spec, _ in items]
    if op == "trial":
        return trials(((b, args[0]) for b, (_, _, args) in zip(blocks, items)), *common)
    return [_answer(getattr(b, op)(*args, *common)) for b, (_, _, args) in zip(blocks, items)]


def _portable(run):
    return dataclasses.replace(run, model=run.model.without_equations())


class DaskEngine:
    """A decomposed robust plan's cases on a local cluster (``workers`` processes, one per
    core by default) or on the workers of a running scheduler."""

    def __init__(self, workers: int | None = None, scheduler: str | None = None):
        self.dask, distributed = dask_modules()
        # no work stealing: a case's task run on another worker than its own finds no block
        # linearised at its iterate there, and linearises again
        self._config = self.dask.config.set({"distributed.scheduler.allowed-failures":
                                             RETRIES_IF_WORKER_DIES,
                                             "distributed.scheduler.work-stealing": False})
        self.client, self.cluster = client_of(distributed, workers, scheduler)
        self.workers = len(self.client.scheduler_info(n_workers=-1)["workers"])

    def cases(self, specs: list[CaseSpec], shared: Shared, nominal_runs: list, report):
        return DaskCases(self.client, specs, shared, nominal_runs)

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        self._config.__exit__(None, None, None)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class DaskCases:
    """``decomposed.LocalCases``' calls, each case's on its worker. The first case is also
    built here: its NLP is the result's."""

    def __init__(self, client, specs: list[CaseSpec], shared: Shared, nominal_runs: list):
        self.client = client
        first = build_block(specs[0], shared, nominal_runs[0])
        self.nlp0, self.controls_at = first.nlp, (first.U, first.sx)
        self._rate = first.rate_hessian()
        # a case's spec (18 kB) travels with its calls until its block is built, never
        # scattered: data scattered once would be lost with a killed worker that held it
        self.specs = specs
        names = sorted(client.scheduler_info(n_workers=-1)["workers"])
        # each worker's cases, dealt round-robin
        self.held = {w: list(range(k, len(specs), len(names)))
                     for k, w in enumerate(names[:len(specs)])}

    def _map(self, op: str, per_case: list, *common):
        """One task per worker holding its cases' calls (``call_each``); a case's spec sent
        with its first call, and again where a worker answers ``Missing`` (one that replaced
        a killed worker); the answers in the cases' order."""
        pending = self.held
        send = set(range(len(self.specs))) if op == "start" else set()
        out = [None] * len(self.specs)
        for _ in range(RETRIES_IF_WORKER_DIES + 2):
            done = self._gather({w: self._submit(w, idx, send, op, per_case, common)
                                 for w, idx in pending.items()})
            again = {}
            for w, answers in done.items():
                if isinstance(answers, Missing):
                    again[w] = pending[w]
                    send |= {pending[w][k] for k in answers.at}
                else:
                    for i, answer in zip(pending[w], answers):
                        out[i] = answer
            if not again:
                return out
            pending = again
        raise EngineError("a robust case's block could not be rebuilt on any worker")

    def _submit(self, w, idx, send, op, per_case, common):
        items = [(self.specs[i].key, self.specs[i] if i in send else None, per_case[i])
                 for i in idx]
        return self.client.submit(call_each, items, op, *common, workers=[w],
                                  allow_other_workers=True, pure=False)

    def _gather(self, futures: dict) -> dict:
        try:
            return self.client.gather(futures)
        except Exception as exc:
            if type(exc).__name__ == "KilledWorker":
                raise EngineError(f"a robust case's worker died {RETRIES_IF_WORKER_DIES + 1} "
                                  "times while running it") from None
            raise

    def start(self) -> list:
        return self._map("start", [()] * len(self.specs))

    def rate_hessian(self):
        return self._rate

    def linearise(self, ys: list) -> list:
        return self._map("linearise", [(y,) for y in ys])

    def broken(self, ys: list, dz, known: list) -> list:
        return self._map("broken", [(y, dz, k) for y, k in zip(ys, known)])

    def trial(self, ys: list, dz) -> list:
        return self._map("trial", [(y,) for y in ys], dz)

    def finish(self, ys: list, t_grid, Z, scenario, boats) -> list:
        return self._map("finish", [(y, t_grid, Z, scenario, b) for y, b in zip(ys, boats)])

    def close(self) -> None:
        pass
