"""pytest set-up of the benchmarks: the ``ratio_benchmark`` fixture.

Run through ``make bench`` (``benchmarks/run.py``), which passes
``--benchmark-timer=interleave.clock``; see :mod:`interleave`.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import interleave
import workloads

TIMER = "interleave.clock"


@pytest.fixture
def ratio_benchmark(benchmark, request):
    """``ratio_benchmark(name)``: time ratio ``workloads.RATIOS[name]`` in interleaved rounds;
    pytest-benchmark records the per-round ratios (see :mod:`interleave`)."""
    timer = request.config.getoption("benchmark_timer")
    if str(timer) != TIMER:
        pytest.fail(
            f"run the benchmarks with --benchmark-timer={TIMER} (make bench): pytest-benchmark "
            f"must record the interleaved ratios, not wall time (got {timer})"
        )

    def run(name: str) -> float:
        ratio = workloads.RATIOS[name]
        missing = workloads.extra_missing(ratio)
        if missing:
            pytest.skip(f"{name} {missing}")
        numerator, denominator = ratio.build()
        runner = interleave.Runner(numerator, denominator, ratio.per_call)
        benchmark.group = "size" if ratio.robot else "ratios"
        benchmark.pedantic(runner.round, rounds=ratio.rounds, warmup_rounds=2, iterations=1)
        # warm-up rounds are timed too; keep the recorded rounds only
        times = {key: values[2:] for key, values in runner.times.items()}
        runner.times = times
        benchmark.extra_info.update(
            description=ratio.description,
            goal=ratio.goal,
            robot=ratio.robot,
            per_call=list(ratio.per_call),
            numerator=list(numerator),
            denominator=list(denominator),
            median_us=runner.median_times_us(),
            load_average=os.getloadavg()[0],
        )
        if ratio.robot:
            import models

            robot = models.robots()[ratio.robot]
            benchmark.extra_info.update(bodies=models.bodies(robot), n_speeds=robot.n_speeds)
        return benchmark.stats.stats.median

    return run


def pytest_collection_modifyitems(items):
    """A plain ``benchmark(...)`` test would calibrate against :func:`interleave.clock`, which only
    ratio rounds move: skip it, saying so; it belongs in ``workloads.RATIOS`` as a ratio."""
    for item in items:
        fixtures = getattr(item, "fixturenames", ())
        if "benchmark" in fixtures and "ratio_benchmark" not in fixtures:
            item.add_marker(
                pytest.mark.skip(
                    reason="plain pytest-benchmark test: make it a Ratio in "
                    "benchmarks/workloads.py (make bench times ratios only)"
                )
            )
