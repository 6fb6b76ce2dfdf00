"""Krang's push comparison scenario (krang.push_comparison): the plant's limits per run, the largest recovered push."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from krang.push_comparison import BALANCE, MPC, largest_recovered, push_comparison, push_grid, torque_limits
from krang_dyn import InvalidInputError, evaluate


def test_the_runs_motor_limits_reach_the_plant():
    """A push the balance controller recovers on strong wheels is a fall on weak ones (the limit is applied)."""
    scenario = push_comparison(duration=2.0)
    strong = evaluate(scenario, {"controller": BALANCE, "push_force": 100.0, "wheel_torque_limit": 1e4}, 0)
    weak = evaluate(scenario, {"controller": BALANCE, "push_force": 100.0, "wheel_torque_limit": 10.0}, 0)
    assert strong["recovered"], strong
    assert not weak["recovered"] and weak["fallen"], weak


def test_torque_limits_are_the_wheels_and_the_others():
    scenario = push_comparison()
    plant = scenario.robot(scenario.defaults)
    limits = torque_limits(plant, {**scenario.defaults, "wheel_torque_limit": 30.0, "joint_torque_limit": 90.0})
    wheels = list(plant.layout.wheel_torques)
    assert np.all(limits[wheels] == 30.0)
    assert np.all(np.delete(limits, wheels) == 90.0)


def test_an_unknown_controller_is_named():
    scenario = push_comparison()
    with pytest.raises(InvalidInputError, match="controller"):
        scenario.controller(scenario.robot(scenario.defaults), {**scenario.defaults, "controller": 7}, None)


def test_largest_recovered_is_below_the_first_failure():
    table = pd.DataFrame(
        {
            "controller": [BALANCE] * 4 + [MPC] * 3,
            "push_force": [100.0, 110.0, 120.0, 130.0, 100.0, 110.0, 120.0],
            "recovered": [True, False, True, False, False, False, False],
        }
    )
    largest = largest_recovered(table)
    assert largest[BALANCE] == 100.0  # 120 N recovered again, but 110 N did not
    assert math.isnan(largest[MPC])


def test_push_grid_crosses_controllers_and_forces():
    grid = push_grid([100.0, 200.0], push_duration=0.1)
    runs = grid.runs()
    assert len(runs) == 4
    assert {(r.params["controller"], r.params["push_force"]) for r in runs} == {
        (c, f) for c in (BALANCE, MPC) for f in (100.0, 200.0)
    }
    assert all(r.params["push_duration"] == 0.1 for r in runs)
