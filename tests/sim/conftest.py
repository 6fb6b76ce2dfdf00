"""The sim layer's shared pieces: a result rich enough to test files and tables with."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import krang
from krang_dyn.sim.events import Event
from krang_dyn.sim.simulate import simulate

LONG = "the left wheel slipped: " + "tangential force beyond mu times the normal force, " * 10 + "é ✓ 車輪"


@pytest.fixture(scope="module")
def result(robot):
    """A 10 ms Krang run with environment wrenches and events whose texts exceed any fixed width."""
    run = simulate(robot, robot.configuration(krang.POSES["home"]), duration=0.01, progress=False)
    n = len(run.t)
    rng = np.random.default_rng(3)
    # Frames in an order that is not sorted, texts longer than any fixed width.
    return dataclasses.replace(
        run,
        environment_wrenches={"torso": rng.normal(size=(n, 6)), "base": rng.normal(size=(n, 6))},
        events=[
            Event("slip", 0.004, LONG, "left", 0.7),
            Event("lift_off", 0.006, "", "right" * 30),
            Event("diverged", 0.009, "speed", "state", math.inf),
            Event("fall", 0.01, "x", "pitch"),
        ],
    )


def assert_results_equal(loaded, original) -> None:
    """Every field of ``loaded`` equals ``original``'s exactly (arrays as float64 of the same shape)."""
    for field in dataclasses.fields(original):
        a, b = getattr(loaded, field.name), getattr(original, field.name)
        if isinstance(b, np.ndarray):
            assert a.dtype == np.float64 and a.shape == b.shape, field.name
            np.testing.assert_array_equal(a, b, err_msg=field.name)
        elif isinstance(b, dict):
            assert list(a) == list(b), field.name
            for key in b:
                np.testing.assert_array_equal(a[key], b[key], err_msg=f"{field.name}[{key}]")
        elif isinstance(b, float) and math.isnan(b):
            assert math.isnan(a), field.name
        elif field.name == "events":
            assert len(a) == len(b)
            for x, y in zip(a, b, strict=True):
                assert (x.kind, x.t, x.detail, x.subject) == (y.kind, y.t, y.detail, y.subject)
                assert x.value == y.value or (math.isnan(x.value) and math.isnan(y.value))
        else:
            assert a == b, field.name
