"""Excitation trajectories: derivatives against differences, the limits kept, a better condition than a plain design."""

import dataclasses

import numpy as np
import pytest

import krang
from krang_dyn.errors import InvalidInputError
from krang_dyn.identification import ExcitationController, base_parameters, excitation_trajectory
from krang_dyn.identification.excitation import condition_number, joint_limits


@pytest.fixture(scope="module")
def design():
    robot = krang.load()
    base = base_parameters(robot, count=20)
    trajectory = excitation_trajectory(robot, krang.POSES["home"], base=base, harmonics=2, restarts=4, amplitude=0.3)
    return robot, base, trajectory


def test_derivatives_are_the_differences(design):
    _, _, trajectory = design
    for t in (0.3, 0.99, 2.0, 5.5):  # inside the ramp, at its end, after it
        q, qd, qdd = trajectory(t)
        h = 1e-5
        assert np.abs((trajectory(t + h)[0] - trajectory(t - h)[0]) / (2 * h) - qd).max() < 1e-7
        assert np.abs((trajectory(t + h)[1] - trajectory(t - h)[1]) / (2 * h) - qdd).max() < 1e-6
    assert np.abs(trajectory(0.0)[0] - trajectory.center).max() == 0.0 and not trajectory(0.0)[1].any()


def test_limits_and_conditioning(design):
    robot, base, trajectory = design
    low, high, _ = joint_limits(robot, 0.1)
    times = np.linspace(0.0, trajectory.period, 200)
    q = np.array([trajectory(t)[0] for t in times])
    qd = np.array([trajectory(t)[1] for t in times])
    assert (q >= low - 1e-9).all() and (q <= high + 1e-9).all()
    assert (np.abs(q - trajectory.center) <= 0.3 + 1e-9).all() and (np.abs(qd) <= 1.0 + 1e-9).all()
    sample = np.linspace(0.0, trajectory.period, 40, endpoint=False)
    chosen = condition_number(robot, trajectory, sample, base, krang.POSES["home"])
    # negative control: one joint alone, the others still, is far worse conditioned
    still = dataclasses.replace(trajectory, a=trajectory.a * 0, b=trajectory.b * 0)
    still.a[0], still.b[0] = trajectory.a[0], trajectory.b[0]
    assert condition_number(robot, still, sample, base, krang.POSES["home"]) > 10 * chosen


def test_controller_refuses_other_joints(design):
    robot, _, trajectory = design
    with pytest.raises(InvalidInputError, match="trajectory"):
        ExcitationController(robot, dataclasses.replace(trajectory, joints=trajectory.joints[:-1]))
