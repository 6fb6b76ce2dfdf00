"""Scenario parts that fail the way a cluster fails, for tests/sweep/test_sweep.py (importable by Dask workers).

Each wraps a scenario's robot factory (``params -> WheeledRobot``) with
:func:`functools.partial`, and for the runs it picks (a parameter's value above a
threshold) ends the worker process from inside the run, or never returns.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping


def die_above(build: Callable, parameter: str, threshold: float, delay: float, params: Mapping[str, float]):
    """End this process after ``delay`` seconds, with no clean-up (as a crash or the OOM killer would), if
    ``params[parameter]`` exceeds ``threshold``; else build the robot.  The delay lets the client fetch the
    results the worker holds, which a worker dying at once would take with it (Dask then computes them again)."""
    if params[parameter] > threshold:
        time.sleep(delay)
        os._exit(13)
    return build(params)


def hang_above(build: Callable, parameter: str, threshold: float, params: Mapping[str, float]):
    """Never return (a run stuck for good) if ``params[parameter]`` exceeds ``threshold``; else build the robot."""
    if params[parameter] > threshold:
        while True:
            time.sleep(1.0)
    return build(params)
