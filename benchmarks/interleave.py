"""Interleaved rounds for pytest-benchmark: the value of a round is a ratio of two costs.

pytest-benchmark times its target with a timer that ``--benchmark-timer``
names.  ``make bench`` names :func:`clock`, a virtual clock that only
:func:`Runner.round` moves: each round times a batch of every workload of a
ratio (numerator and denominator, in a shuffled order, one right after the
other) with ``time.perf_counter`` and moves the clock by the round's
``numerator / denominator``.  pytest-benchmark therefore records, stores and
compares (``--benchmark-compare``) the per-round *ratios*: its "seconds" are
ratios, its median the median of the per-round ratios.  Load on a shared
machine changes slowly next to one round (about a millisecond), so it cancels
in the per-round ratio, and the median drops the rounds that a burst hit.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable, Sequence

import numpy as np

BATCH_SECONDS = 2e-4
"""Length of one timed batch [s]: long next to perf_counter's ~100 ns, short enough to interleave finely."""

_now = 0.0


def clock() -> float:
    """The virtual time: the sum of every round's ratio so far (the ``--benchmark-timer``)."""
    return _now


def _advance(value: float) -> None:
    global _now
    _now += value


def calibrate(function: Callable[[], object], seconds: float = BATCH_SECONDS) -> int:
    """Number of calls of ``function`` that take about ``seconds`` [s] (at least 1)."""
    function()  # warm-up: first-call allocations and caches
    count = 1
    while True:
        start = time.perf_counter()
        for _ in range(count):
            function()
        elapsed = time.perf_counter() - start
        if elapsed >= seconds or count >= 1 << 20:
            return max(1, int(count * seconds / max(elapsed, 1e-9)))
        count *= 2


def _one_call(function: Callable[[], object]) -> float:
    """Time of one call [s] after a warm-up call."""
    function()
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


class Runner:
    """Times ``numerator`` and ``denominator`` workloads interleaved, one round per :meth:`round`.

    Args:
        numerator, denominator: ``{name: zero-argument callable}``; each call
            evaluates one new state.  A side's cost is the sum of its workloads'
            times per call, divided by ``per_call`` (items per call of that side,
            e.g. 1000 for a batch of 1000 states).
        seed: of the shuffled order.
    """

    def __init__(
        self,
        numerator: dict[str, Callable[[], object]],
        denominator: dict[str, Callable[[], object]],
        per_call: tuple[int, int] = (1, 1),
        seed: int = 0,
    ) -> None:
        overlap = set(numerator) & set(denominator)
        if overlap:
            raise ValueError(f"a workload cannot be on both sides: {sorted(overlap)}")
        self.sides = (numerator, denominator)
        self.per_call = per_call
        self.functions = {**numerator, **denominator}
        # Every workload's batch lasts about as long as the slowest single call (at least
        # BATCH_SECONDS), so that a long call (a batch of states, a simulation) and its floor
        # meet the same load within a round.
        single = {name: _one_call(function) for name, function in self.functions.items()}
        seconds = max(BATCH_SECONDS, *single.values())
        self.counts = {name: calibrate(function, seconds) for name, function in self.functions.items()}
        self.times: dict[str, list[float]] = {name: [] for name in self.functions}
        self._order = np.random.default_rng(seed)

    def round(self) -> float:
        """Time one batch of every workload (shuffled) and advance :func:`clock` by the round's ratio."""
        names = list(self.functions)
        per_call = {}
        enabled = gc.isenabled()
        gc.disable()  # a collection inside one batch would be charged to whichever workload runs then
        try:
            for index in self._order.permutation(len(names)):
                name = names[index]
                function, count = self.functions[name], self.counts[name]
                start = time.perf_counter()
                for _ in range(count):
                    function()
                per_call[name] = (time.perf_counter() - start) / count
        finally:
            if enabled:
                gc.enable()
        for name, value in per_call.items():
            self.times[name].append(value)
        costs = [sum(per_call[name] for name in side) / items for side, items in zip(self.sides, self.per_call)]
        ratio = costs[0] / costs[1]
        _advance(ratio)
        return ratio

    def median_times_us(self) -> dict[str, float]:
        """Median time per call of every workload over the rounds so far [us]."""
        return {name: float(np.median(values) * 1e6) for name, values in self.times.items() if values}


def cycle(items: Sequence) -> Callable[[], object]:
    """A callable returning the items in turn, forever (every call at a new state)."""
    position = [len(items) - 1]
    count = len(items)

    def following():
        position[0] = (position[0] + 1) % count
        return items[position[0]]

    return following
