"""A decomposed robust plan's cases on Dask workers (``subopt solve`` of a robust scenario).

The master (``ocp/decomposed.py``) keeps every case's iterate and calls its cases once per
round: linearise, check the rows a step breaks, try a step, finish. Here each call is a task
on the worker that holds the case (cases dealt round-robin to the workers); that worker keeps
the case's built NLP (``_BLOCKS``) between rounds, so an outer iteration moves iterates and
condensed matrices, never problems. Each task carries the case's iterate, so a case whose
worker died is rebuilt on another (each task carries its spec) and answers as the
lost one would: a killed worker costs the rebuild's time, not the answer.
"""
from __future__ import annotations

import dataclasses

from ..ocp.decomposed import CaseSpec, Shared, build_block
from ..ocp.robust import Finished
from .engine import RETRIES_IF_WORKER_DIES, EngineError, client_of, dask_modules

#: The blocks this worker process holds, by case (``CaseSpec.key``), and what the cases of
#: one robust problem share (by ``CaseSpec.key[0]``).
_BLOCKS: dict = {}
_SHARED: dict = {}


def _block(spec: CaseSpec):
    block = _BLOCKS.get(spec.key)
    if block is None:
        problem = spec.key[0]
        if problem not in _SHARED:
            _SHARED.clear()   # one robust problem at a time per worker
            _BLOCKS.clear()
            _SHARED[problem] = Shared(spec.scenario, spec.opt)
        block = _BLOCKS[spec.key] = build_block(spec, _SHARED[problem])
    return block


def call(spec: CaseSpec, op: str, *args):
    """A block's call on the worker (the block built there first if it is not yet); a
    finished case's runs travel without their models' expressions."""
    out = getattr(_block(spec), op)(*args)
    if isinstance(out, Finished):
        out = dataclasses.replace(out, robust_plan=_portable(out.robust_plan),
                                  nominal_plan=_portable(out.nominal_plan))
    return out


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
        # each task carries its case's spec (15 kB): data scattered once would be
        # lost with a killed worker that held it, the tasks on it with it
        self.specs = specs
        names = sorted(client.scheduler_info(n_workers=-1)["workers"])
        self.where = [names[i % len(names)] for i in range(len(specs))]

    def _map(self, op: str, per_case: list, *common):
        futures = [self.client.submit(call, spec, op, *args, *common, workers=[w],
                                      allow_other_workers=True, pure=False)
                   for spec, w, args in zip(self.specs, self.where, per_case)]
        try:
            return self.client.gather(futures)
        except Exception as exc:
            if type(exc).__name__ == "KilledWorker":
                raise EngineError(f"a robust case's worker died {RETRIES_IF_WORKER_DIES + 1} "
                                  "times while running it") from None
            raise

    def start(self) -> list:
        return self._map("start", [()] * len(self.where))

    def rate_hessian(self):
        return self._rate

    def linearise(self, ys: list) -> list:
        return self._map("linearise", [(y,) for y in ys])

    def broken(self, ys: list, dz, known: list) -> list:
        return self._map("broken", [(y, dz, k) for y, k in zip(ys, known)])

    def trial(self, ys: list, dz) -> list:
        return self._map("trial", [(y, dz) for y in ys])

    def finish(self, ys: list, t_grid, Z, scenario, boats) -> list:
        return self._map("finish", [(y, t_grid, Z, scenario, b) for y, b in zip(ys, boats)])

    def close(self) -> None:
        pass
