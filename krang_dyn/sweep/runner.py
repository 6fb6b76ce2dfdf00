"""Running a sweep: on Dask (a local cluster or any scheduler), or serially in this process.

:func:`run_sweep` sends one task per missing run to Dask workers and stores
each row as its result comes back (:class:`~krang_dyn.sweep.results.ResultStore`),
so an interrupted sweep, or one whose worker died, loses at most the runs in
flight; running it again into the same folder computes only what is missing.
Dask itself reruns the task of a worker that died (up to its
``distributed.scheduler.allowed-failures`` times).  A sweep never waits for
ever: with no worker left (``worker_timeout``) or no run finishing
(``stall_timeout``) it stops with :class:`~krang_dyn.errors.SweepIncompleteError`
naming the missing runs.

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
import queue
import sys
import time
import warnings
from collections.abc import Callable, Iterator, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from krang_dyn import checks, extras
from krang_dyn.errors import InvalidInputError, InvalidTypeError, SweepIncompleteError

extras.require("sweep", __name__)  # before pandas and Dask: a missing extra is a named error with its pip line
import pandas as pd  # noqa: E402

from krang_dyn.sweep.results import ResultStore  # noqa: E402
from krang_dyn.sweep.scenario import Metrics, Scenario, evaluate  # noqa: E402
from krang_dyn.sweep.space import Run, Space  # noqa: E402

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
    return {
        "scenario": scenario.name,
        "defaults": dict(scenario.defaults),
        "duration": scenario.duration,
        "dt": scenario.dt,
        "space": space.describe(),
    }


PROGRESS_RUNS = 4
"""More runs to compute than this show a progress bar by default (a run takes seconds)."""


def show_progress(progress: bool | None, todo: int) -> bool:
    """Whether :func:`run_sweep` shows its bar.

    ``progress`` if given; else for an interactive stderr or more than :data:`PROGRESS_RUNS`
    runs to compute (``todo``), never for none.
    """
    if progress is not None:
        return progress
    return todo > 0 and (todo > PROGRESS_RUNS or sys.stderr.isatty())


@contextlib.contextmanager
def _dask_client(client: Client | None, address: str | None, n_workers: int) -> Iterator[Client]:
    from distributed import Client, LocalCluster

    if client is not None:
        yield client
    elif address is not None:
        with Client(address) as own:
            yield own
    else:
        with (
            LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster,
            Client(cluster) as own,
        ):
            yield own


def run_sweep(
    scenario: Scenario,
    space: Space,
    results_dir: str | os.PathLike,
    *,
    client: Client | None = None,
    address: str | None = None,
    n_workers: int = 2,
    progress: bool | None = None,
    on_stored: Callable[[Row], None] | None = None,
    worker_timeout: float | None = 120.0,
    stall_timeout: float | None = 3600.0,
) -> pd.DataFrame:
    """Run every missing run of ``space`` on Dask, storing each as it finishes; return the table.

    The call ends: with every run stored; or with :class:`SweepIncompleteError`
    when runs failed, when the cluster has had no worker for ``worker_timeout``
    seconds (its workers died and none came back), or when no run has finished
    for ``stall_timeout`` seconds.  The finished runs stay stored either way.

    Args:
        scenario: what one run is.  space: the runs.
        results_dir: folder of the shards and the table (``results.parquet``);
            a folder of the same sweep is resumed (its damaged shards computed
            again, with a warning), one of another sweep refused, one another
            sweep is writing into refused (:meth:`ResultStore.lock`).
        client: a :class:`distributed.Client` to use (not closed).
        address: a scheduler's address, used if ``client`` is not given.
        n_workers: worker processes of the local cluster (neither given).
        progress: a tqdm bar of the runs (on stderr); ``None``: when stderr is a terminal, or when
            more than :data:`PROGRESS_RUNS` runs are to be computed.
        on_stored: called with each row right after it is stored.
        worker_timeout: seconds without any worker (from the start, or since the
            last one was lost) after which the sweep stops (> 0), or None to wait
            for workers for ever.
        stall_timeout: seconds without any run finishing after which the sweep
            stops (> 0; longer than one run takes), or None for no limit.

    Returns:
        One row per run, sorted by ``run`` (also in ``results_dir/results.parquet``).

    Raises:
        SweepIncompleteError: some runs are missing (``missing``; ``reason``
            says why); the others are stored, and a second call computes only the
            missing ones.
        InvalidInputError: a bad argument; ``argument="results_dir"``: the folder
            holds another sweep, a foreign file in ``shards/``, a damaged
            ``sweep.json``, or another sweep is writing into it.
    """
    if isinstance(n_workers, bool) or not isinstance(n_workers, int) or n_workers < 1:
        raise InvalidInputError("n_workers", "an integer >= 1", repr(n_workers))
    if progress is not None and not isinstance(progress, bool):
        raise InvalidTypeError("progress", "True, False or None", type(progress).__name__)
    timeouts = {
        name: None if value is None else checks.positive(value, name)
        for name, value in (("worker_timeout", worker_timeout), ("stall_timeout", stall_timeout))
    }
    store = ResultStore(results_dir, describe(scenario, space))
    runs = space.runs()
    with store.lock():
        done = store.done(runs)
        if store.damaged:
            warnings.warn(
                f"{results_dir}: computing again the runs whose shard is damaged: "
                + "; ".join(f"run {run}: {why}" for run, why in sorted(store.damaged.items())),
                RuntimeWarning,
                stacklevel=2,
            )
        todo = [run for run in runs if run.run not in done]
        bar = None
        if show_progress(progress, len(todo)):
            from tqdm import tqdm

            bar = tqdm(total=len(runs), initial=len(runs) - len(todo), unit="run", desc=scenario.name)
        failed: dict[int, BaseException] = {}
        stopped = ""
        try:
            if todo:
                with _dask_client(client, address, n_workers) as dask:
                    futures = {dask.submit(run_row, scenario, run, pure=False): run for run in todo}
                    try:
                        stopped = _collect(dask, futures, store, failed, bar, on_stored, **timeouts)
                    finally:
                        dask.cancel(list(futures))
        finally:
            if bar is not None:
                bar.close()
        table = store.table(runs)
    missing = sorted(set(range(len(runs))) - (set(table["run"]) if len(table) else set()))
    if not missing:
        return table
    stored = (
        f"the {len(runs) - len(missing)} others are stored in {results_dir}: run the sweep again to compute "
        "the missing ones"
    )
    if stopped or not failed:
        reason = stopped or "their shards, once written, did not read back whole (see ResultStore.damaged)"
        raise SweepIncompleteError(
            f"{len(missing)} of {len(runs)} runs missing ({_runs(missing)}): {reason}; {stored}",
            missing,
            str(results_dir),
            reason=reason,
        )
    first = failed[min(failed)]
    raise SweepIncompleteError(
        f"{len(failed)} of {len(runs)} runs failed (run {min(failed)}: {type(first).__name__}: {first}); {stored}",
        missing,
        str(results_dir),
        reason="runs failed",
    ) from first


_POLL = 1.0
"""Longest wait [s] between two looks at the cluster while no run finishes."""


def _collect(
    dask: Client,
    futures: dict,
    store: ResultStore,
    failed: dict[int, BaseException],
    bar: Any,
    on_stored: Callable[[Row], None] | None,
    worker_timeout: float | None,
    stall_timeout: float | None,
) -> str:
    """Store each result as it comes; return why it stopped early ("" when every task ended)."""
    finished: queue.SimpleQueue = queue.SimpleQueue()
    for future in futures:  # Dask calls back in its own thread; this thread stores
        future.add_done_callback(finished.put)
    limits = [t for t in (worker_timeout, stall_timeout) if t is not None]
    poll = min([_POLL, *(t / 4 for t in limits)])
    remaining = len(futures)
    last_progress = last_look = time.monotonic()
    no_worker_since: float | None = None
    while remaining:
        now = time.monotonic()
        if stall_timeout is not None and now - last_progress > stall_timeout:
            return f"no run finished for {stall_timeout:g} s (stall_timeout)"
        if worker_timeout is not None and now - last_look >= poll:
            last_look = now
            count = _worker_count(dask)
            if count is None:  # the scheduler did not answer in time (a loaded machine): no news of the workers
                pass
            elif count > 0:
                no_worker_since = None
            elif no_worker_since is None:
                no_worker_since = now
            elif now - no_worker_since > worker_timeout:
                return (
                    f"the cluster has had no worker for {worker_timeout:g} s (worker_timeout): its workers "
                    "died and none came back"
                )
        try:
            future = finished.get(timeout=poll)
        except queue.Empty:
            continue
        if future.status in ("error", "cancelled"):
            remaining -= 1
            last_progress = time.monotonic()
            failed[futures[future].run] = (
                future.exception() if future.status == "error" else RuntimeError("the task was cancelled")
            )
            continue
        try:
            row = future.result(timeout=poll)
        except TimeoutError:  # the worker holding the result died before it came: Dask computes it again
            future.add_done_callback(finished.put)
            continue
        except Exception as error:  # noqa: BLE001 - reported by the caller, not fatal to the other runs
            remaining -= 1
            failed[futures[future].run] = error
            continue
        remaining -= 1
        last_progress = time.monotonic()
        store.write(row)
        if bar is not None:
            bar.update(1)
        if on_stored is not None:
            on_stored(row)
    return ""


def _worker_count(dask: Client) -> int | None:
    """Workers the scheduler knows now; None if it does not answer within 5 s (the stall deadline covers that)."""
    try:
        return len(dask.nthreads(callback_timeout=5.0))
    except (OSError, TimeoutError):
        return None


def _runs(numbers: list[int]) -> str:
    shown = ", ".join(str(n) for n in numbers[:20])
    return f"runs {shown}" + (f" and {len(numbers) - 20} more" if len(numbers) > 20 else "")
