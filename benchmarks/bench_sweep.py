"""Sweep throughput on Dask: 2 worker processes against 1, and the per-task overhead.

Usage: ``python benchmarks/bench_sweep.py [--runs N] [--repeats R] [--duration S]``
(a script, not a pytest-benchmark file: it starts clusters and takes a minute).

Workload: ``N`` push-recovery runs of ``S`` simulated seconds that all recover
(a 100 N push, pitch noise drawn per run), so every run costs about the same.
Measured, ``R`` times with the 1- and 2-worker clusters alternating:

* ``run``: one run in this process (:func:`krang_dyn.sweep.scenario.evaluate`), median of 4,
  measured in every repeat next to that repeat's sweeps;
* ``sweep_1``, ``sweep_2``: wall time of :func:`run_sweep` of the ``N`` runs
  (shards written, table assembled) on an already started and warmed local
  cluster of 1 and 2 worker processes; throughput ``N / wall``;
* ``overhead``: ``sweep_1 / N - run`` per repeat, what a task costs beyond its run
  (scheduling, transfer, the shard's Parquet file);
* ``empty_task``: wall per task of ``N`` no-op tasks on the 1-worker cluster.

The machine's load average is recorded before and after, since other
processes share its cores.  Writes ``benchmarks/sweep_last.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import distributed

from krang.sweeps import push_recovery
from krang_dyn.sweep.runner import run_sweep
from krang_dyn.sweep.scenario import evaluate
from krang_dyn.sweep.space import RandomSpace, Uniform

OUT = Path(__file__).resolve().parent / "sweep_last.json"


def _space(n: int, seed: int) -> RandomSpace:
    return RandomSpace(
        {"push_force": 100.0, "push_start": 0.2, "drive_distance": 0.0, "pitch_noise": Uniform(0.0, 0.002)},
        n=n,
        seed=seed,
    )


def _noop(k: int) -> int:
    return k


def _timed_sweep(scenario, space, client) -> float:
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        run_sweep(scenario, space, folder, client=client)
        return time.perf_counter() - start


def _serial_run_time(scenario, space) -> float:
    """Median wall time of one run of ``space`` in this process [s]."""
    times = []
    for run in space.runs():
        start = time.perf_counter()
        evaluate(scenario, run.params, run.seed)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def measure(runs: int, repeats: int, duration: float) -> dict:
    scenario = push_recovery(duration=duration)
    load_before = os.getloadavg()
    clusters = {
        w: distributed.LocalCluster(n_workers=w, threads_per_worker=1, processes=True, dashboard_address=":0")
        for w in (1, 2)
    }
    clients = {w: distributed.Client(cluster) for w, cluster in clusters.items()}
    try:
        for w, client in clients.items():  # warm-up: imports and the first model load on every worker
            _timed_sweep(scenario, _space(2 * w, 20_000 + w), client)
        walls: dict[int, list[float]] = {1: [], 2: []}
        run_times = []
        for repeat in range(repeats):  # the three measurements of a repeat close together in time
            run_times.append(_serial_run_time(scenario, _space(4, 10_000 + repeat)))
            for w in (1, 2) if repeat % 2 == 0 else (2, 1):
                walls[w].append(_timed_sweep(scenario, _space(runs, repeat), clients[w]))
        start = time.perf_counter()
        client = clients[1]
        for future in distributed.as_completed([client.submit(_noop, k, pure=False) for k in range(runs)]):
            future.result()
        empty_task = (time.perf_counter() - start) / runs
    finally:
        for w, client in clients.items():
            client.close()
            clusters[w].close()
    load_after = os.getloadavg()
    speedups = [a / b for a, b in zip(walls[1], walls[2])]
    overheads = [a / runs - r for a, r in zip(walls[1], run_times)]
    return {
        "runs": runs,
        "repeats": repeats,
        "simulated_s_per_run": duration,
        "run_s_per_repeat": run_times,
        "run_s": statistics.median(run_times),
        "sweep_1_s": walls[1],
        "sweep_2_s": walls[2],
        "throughput_1_per_s": runs / statistics.median(walls[1]),
        "throughput_2_per_s": runs / statistics.median(walls[2]),
        "speedup_2_over_1_per_repeat": speedups,
        "speedup_2_over_1": statistics.median(speedups),
        "overhead_s_per_task_per_repeat": overheads,
        "overhead_s_per_task": statistics.median(overheads),
        "overhead_over_run": statistics.median(o / r for o, r in zip(overheads, run_times)),
        "empty_task_s": empty_task,
        "load_average_before": load_before,
        "load_average_after": load_after,
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "distributed": distributed.__version__,
        "when_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    # 48 runs: with 24, the last runs of a sweep leave one of the two workers idle for a
    # noticeable share of the wall time (1.46-1.68x measured), which a real sweep of
    # thousands of runs does not see.
    parser.add_argument("--runs", type=int, default=48)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=1.0)
    args = parser.parse_args()
    figures = measure(args.runs, args.repeats, args.duration)
    OUT.write_text(json.dumps(figures, indent=1) + "\n")
    print(
        f"one run {figures['run_s']:.3f} s (per repeat {', '.join(f'{r:.3f}' for r in figures['run_s_per_repeat'])}); {args.runs} runs: 1 worker {statistics.median(figures['sweep_1_s']):.2f} s, "
        f"2 workers {statistics.median(figures['sweep_2_s']):.2f} s; speedup {figures['speedup_2_over_1']:.2f}x "
        f"(per repeat {', '.join(f'{r:.2f}' for r in figures['speedup_2_over_1_per_repeat'])}); "
        f"overhead {1e3 * figures['overhead_s_per_task']:.1f} ms per task "
        f"({100 * figures['overhead_over_run']:.1f} % of a run), empty task {1e3 * figures['empty_task_s']:.1f} ms; "
        f"load average {figures['load_average_before'][0]:.2f} -> {figures['load_average_after'][0]:.2f}"
    )
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
