"""Running a sweep: on Dask (a local cluster or any scheduler), or serially in this process.

:func:`run_sweep` sends one task per missing run to Dask workers and stores
each row as its result comes back (:class:`~krang_dyn.sweep.results.ResultStore`),
so an interrupted sweep, or one whose worker died, loses at most the runs in
flight; running it again into the same folder computes only what is missing.
Dask itself reruns the task of a worker that died (up to its
``distributed.scheduler.allowed-failures`` times).

Where it runs:

* default: a :class:`distributed.LocalCluster` of ``n_workers`` worker
  processes with one thread each (a simulation holds the GIL, so processes,
  not threads, run in parallel), started and closed by the call;
* ``address="tcp://host:8786"``: any running scheduler (``dask scheduler`` and
  ``dask worker`` on the machines; the workers need krang-dyn and the
  scenario's module installed).  Results travel back to this process, which
  writes them: no shared file system is needed;
* ``client=``: an existing :class:`distributed.Client` (left open).

Rows are the run number and seed, every parameter of the scenario (its
defaults filled in) and the verdict; :func:`rerun` repeats one row alone.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator, Mapping
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from krang_dyn.errors import InvalidInputError, SweepIncompleteError
from krang_dyn.sweep.results import ResultStore
from krang_dyn.sweep.scenario import Metrics, Scenario, evaluate
from krang_dyn.sweep.space import Run, Space

if TYPE_CHECKING:
    from distributed import Client

Row = dict[str, object]


def run_row(scenario: Scenario, run: Run) -> Row:
    """One run's table row: ``run``, ``seed``, every parameter, then the verdict."""
    params = scenario.parameters(run.params)
    metrics = evaluate(scenario, params, run.seed)
    clash = sorted(set(metrics) & (set(params) | {"run", "seed"}))
    if clash:
        raise InvalidInputError("verdict", "metric names other than the parameters, 'run' and 'seed'", clash)
    return {"run": run.run, "seed": run.seed, **params, **metrics}


def row_params(scenario: Scenario, row: Mapping[str, object]) -> dict[str, float | int]:
    """The parameters stored in a table row, typed as the scenario's defaults (ints stay ints)."""
    missing = sorted(set(scenario.defaults) - set(row))
    if missing:
        raise InvalidInputError("row", f"a value for every parameter of {scenario.name!r}", f"none for {missing}")
    params: dict[str, float | int] = {}
    for name, default in scenario.defaults.items():
        value = row[name]
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise InvalidInputError(f"row[{name!r}]", "a number", type(value).__name__)
        if isinstance(default, int) and value != int(value):
            raise InvalidInputError(f"row[{name!r}]", "a whole number", value)
        params[name] = int(value) if isinstance(default, int) else float(value)
    return params


def rerun(scenario: Scenario, row: Mapping[str, object]) -> Metrics:
    """Run one table row again, alone, from its parameters and seed: the same verdict."""
    return evaluate(scenario, row_params(scenario, row), int(row["seed"]))  # type: ignore[call-overload]


def run_serial(scenario: Scenario, space: Space) -> pd.DataFrame:
    """Every run of ``space`` in this process, in order, nothing stored: the reference of :func:`run_sweep`."""
    return pd.DataFrame([run_row(scenario, run) for run in space.runs()])


def describe(scenario: Scenario, space: Space) -> dict:
    """What identifies a sweep: the scenario's name, defaults, duration, step, and the space."""
    return {"scenario": scenario.name, "defaults": dict(scenario.defaults), "duration": scenario.duration,
            "dt": scenario.dt, "space": space.describe()}


@contextlib.contextmanager
def _dask_client(client: Client | None, address: str | None, n_workers: int) -> Iterator[Client]:
    from distributed import Client, LocalCluster

    if client is not None:
        yield client
    elif address is not None:
        with Client(address) as own:
            yield own
    else:
        with LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                          dashboard_address=":0") as cluster, Client(cluster) as own:
            yield own


def run_sweep(scenario: Scenario, space: Space, results_dir: str | os.PathLike, *, client: Client | None = None,
              address: str | None = None, n_workers: int = 2, progress: bool = False,
              on_stored: Callable[[Row], None] | None = None) -> pd.DataFrame:
    """Run every missing run of ``space`` on Dask, storing each as it finishes; return the table.

    Args:
        scenario: what one run is.  space: the runs.
        results_dir: folder of the shards and the table (``results.parquet``);
            a folder of the same sweep is resumed, one of another sweep refused.
        client: a :class:`distributed.Client` to use (not closed).
        address: a scheduler's address, used if ``client`` is not given.
        n_workers: worker processes of the local cluster (neither given).
        progress: show a tqdm bar.
        on_stored: called with each row right after it is stored.

    Returns:
        One row per run, sorted by ``run`` (also in ``results_dir/results.parquet``).

    Raises:
        SweepIncompleteError: some tasks failed (e.g. their workers kept dying);
            the rest are stored and a second call computes only the missing ones.
    """
    if isinstance(n_workers, bool) or not isinstance(n_workers, int) or n_workers < 1:
        raise InvalidInputError("n_workers", "an integer >= 1", repr(n_workers))
    store = ResultStore(results_dir, describe(scenario, space))
    runs = space.runs()
    done = store.done()
    todo = [run for run in runs if run.run not in done]
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(runs), initial=len(runs) - len(todo), unit="run", desc=scenario.name)
    failed: dict[int, BaseException] = {}
    try:
        if todo:
            from distributed import as_completed

            with _dask_client(client, address, n_workers) as dask:
                futures = {dask.submit(run_row, scenario, run, pure=False): run for run in todo}
                try:
                    for future in as_completed(futures):
                        try:
                            row = future.result()
                        except Exception as error:  # noqa: BLE001 - reported below, not fatal to the other runs
                            failed[futures[future].run] = error
                            continue
                        store.write(row)
                        if bar is not None:
                            bar.update(1)
                        if on_stored is not None:
                            on_stored(row)
                finally:
                    dask.cancel(list(futures))
    finally:
        if bar is not None:
            bar.close()
    table = store.table()
    if failed:
        first = failed[min(failed)]
        raise SweepIncompleteError(f"{len(failed)} of {len(runs)} runs failed (run {min(failed)}: "
                                   f"{type(first).__name__}: {first}); the others are stored in {results_dir}: "
                                   "run the sweep again to compute the missing ones",
                                   sorted(failed), str(results_dir)) from first
    return table
