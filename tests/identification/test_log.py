"""Accelerations from a log: the plant's own equations at the differentiated samples (reference: the plant).

The simulator holds each torque from one sample to the next (here a 500 Hz controller logged at
1 kHz), so the accelerations jump where the torques change.
"""

import numpy as np
import pytest

import krang
from krang_dyn import simulate
from krang_dyn.control.balance import BalanceController
from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.identification import Filter, Log, ZeroOrderHold, accelerations, compare_torques


@pytest.fixture(scope="module")
def recovery():
    """Krang recovering from a 0.05 rad tilt with its arms driven to another pose: torques that vary, held."""
    robot = krang.load()
    pose = dict(krang.POSES["home"])
    start = robot.configuration({**pose, "q_imu": pose.get("q_imu", 0.0) + 0.05})
    target = {**pose, "q_2l": pose.get("q_2l", 0.0) + 0.3, "q_4r": pose.get("q_4r", 0.0) - 0.3}
    result = simulate(robot, start, duration=1.0, controller=BalanceController(robot, target), progress=False)
    assert result.ok, result.explain()
    assert (np.abs(np.diff(result.tau, axis=0)).max(axis=1) > 0).sum() < len(result.t) * 0.6  # held over 2 samples
    return robot, Log(result.t, result.q, result.u, result.tau)


def test_zero_order_hold_midpoints_satisfy_the_plants_equations(recovery):
    robot, log = recovery
    scale = np.sqrt(np.mean(log.tau**2, axis=0))
    held = compare_torques(robot, log, ZeroOrderHold())
    assert len(held.t) == len(log) - 1 and np.allclose(held.t, 0.5 * (log.t[1:] + log.t[:-1]))
    assert (held.residual_rms < 1e-5 * scale.max()).all(), held.residual_rms / scale.max()
    # negative control: a Savitzky-Golay filter across the torques' jumps
    smoothed = compare_torques(robot, log, Filter())
    assert smoothed.residual_rms.max() > 1e-3 * scale.max()


def test_bad_differentiation(recovery):
    robot, log = recovery
    with pytest.raises(InvalidInputError, match="robot"):
        accelerations(log, ZeroOrderHold())
    with pytest.raises(InvalidTypeError, match="filter"):
        accelerations(log, "savgol", robot)
    uneven = Log(log.t * (1 + 0.1 * np.linspace(0, 1, len(log))), log.q, log.u, log.tau)
    with pytest.raises(InvalidInputError, match="uniform"):
        accelerations(uneven, Filter(), robot)
    # each interval its own step: the hold's slopes divide by it
    held = accelerations(uneven, ZeroOrderHold(), robot)
    np.testing.assert_allclose(held.udot, np.diff(log.u, axis=0) / np.diff(uneven.t)[:, None], rtol=1e-12)
    for differentiation in (Filter(), ZeroOrderHold()):
        with pytest.raises(InvalidInputError, match="at least 2 samples"):
            accelerations(log.select(slice(0, 1)), differentiation, robot)
