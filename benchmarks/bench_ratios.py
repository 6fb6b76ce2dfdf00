"""Every ratio of :data:`workloads.RATIOS`, one pytest-benchmark test each (``make bench``).

The recorded "time" of a round is that round's ratio (ours / the floor), see
:mod:`interleave`; its median is the gated value.
"""

from __future__ import annotations

import pytest
import workloads


@pytest.mark.parametrize("name", list(workloads.RATIOS))
def test_ratio(ratio_benchmark, name: str) -> None:
    ratio_benchmark(name)
