"""pytest-benchmark: derivatives of our forward dynamics vs Pinocchio's
``computeABADerivatives`` (skipped until ``krang_dyn/derivatives.py`` exists)."""

from __future__ import annotations

import pytest

import workloads

WORKLOADS = workloads.derivative_workloads(workloads.state())


@pytest.mark.skipif(not WORKLOADS, reason="krang_dyn.analysis.derivatives is not available yet")
@pytest.mark.parametrize("name", sorted(WORKLOADS) or ["none"])
def test_derivatives(benchmark, name: str) -> None:
    benchmark.group = "forward dynamics derivatives"
    benchmark(WORKLOADS[name])
