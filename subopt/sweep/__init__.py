"""Sweeps: one job (simulate, solve, evaluate, compare, mpc) run on every case of a family of
scenarios, on Dask.distributed (``subopt sweep``, docs/sweeps.md).

* ``spec.py``: the sweep file, its cases (random samples crossed with grids and faults) and
  each case's scenario;
* ``jobs.py``: one case run on a worker, its row of results; what a worker builds once;
* ``store.py``: the results folder, written as cases finish (``cases.jsonl``, ``cases.csv``);
* ``engine.py``: the cases on a Dask cluster (a local one, or a scheduler's), with progress,
  retries and resume;
* ``summary.py``: counts, percentiles and the worst cases; ``figures.py`` draws them.

Dask is imported by ``engine.py`` alone, when a sweep runs: nothing else needs it.
"""
