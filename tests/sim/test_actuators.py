"""Saturating actuators: the URDF's effort limits, and ``simulate(..., torque_limits=...)``."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ElementTree

import numpy as np
import pytest

import krang
from krang_dyn import BalanceController, InvalidInputError, InvalidTypeError, effort_limits, simulate
from krang_dyn.sweep.disturbances import Push
from tests.third_party import load_upkie, upkie_urdf

WHEEL_LIMIT = 25.0
"""[N m]: well below what the balance controller asks for under the push below (some 80 N m)."""


def _urdf_efforts(path) -> dict[str, float]:
    """Joint name -> the ``effort`` of its ``<limit>``, read from the URDF's XML."""
    efforts = {}
    for joint in ElementTree.parse(path).getroot().iter("joint"):
        limit = joint.find("limit")
        if limit is not None and "effort" in limit.attrib:
            efforts[joint.attrib["name"]] = float(limit.attrib["effort"])
    return efforts


def test_effort_limits_are_the_urdf_efforts_of_each_motors_joint():
    robot = load_upkie()
    efforts = _urdf_efforts(upkie_urdf())
    limits = effort_limits(robot)
    for name, limit in zip(robot.torque_names, limits, strict=True):
        joint = name.removeprefix("tau_")  # Upkie's motors are named after their joints
        assert limit == efforts[joint], (name, limit, efforts[joint])
    assert len(set(limits)) > 1  # the wheels' limits are not the legs': a shuffled order would show


def test_a_urdf_effort_of_zero_is_no_limit():
    robot = krang.load()
    assert set(_urdf_efforts(robot.urdf_path).values()) == {0.0}  # Krang's placeholders
    assert np.all(np.isinf(effort_limits(robot)))
    assert np.all(effort_limits(robot, unknown=40.0) == 40.0)
    with pytest.raises(InvalidInputError, match="unknown"):
        effort_limits(robot, unknown=-1.0)


def _wheel_limits(robot) -> np.ndarray:
    limits = np.full(robot.n_torques, math.inf)
    limits[list(robot.layout.wheel_torques)] = WHEEL_LIMIT
    return limits


def _run(robot, controller, **options):
    return simulate(
        robot,
        controller.equilibrium.q if hasattr(controller, "equilibrium") else options.pop("q0"),
        duration=0.5,
        dt=1e-3,
        controller=controller,
        control_period=2e-3,
        wrenches={"torso": Push(200.0, 0.0, 0.05, 0.2)},
        progress=False,
        **options,
    )


class _Asking:
    """The balance controller, keeping what it asked for at each call."""

    def __init__(self, robot) -> None:
        self.balance = BalanceController(robot, krang.POSES["home"])
        self.equilibrium = self.balance.equilibrium
        self.asked: list[np.ndarray] = []

    def __call__(self, t, q, u):
        tau = self.balance(t, q, u)
        self.asked.append(tau)
        return tau


def test_the_plant_gets_the_clipped_torque_and_moves_as_under_a_clipped_controller():
    robot = krang.load()
    limits = _wheel_limits(robot)
    asking = _Asking(robot)
    saturated = _run(robot, asking, torque_limits=limits)
    asked = np.array(asking.asked)
    wheels = list(robot.layout.wheel_torques)
    beyond = np.abs(asked[:, wheels]) > WHEEL_LIMIT
    assert beyond.sum() > 20  # the controller does ask beyond the limit
    held = saturated.tau[: 2 * len(asked) : 2]  # the samples where the controller was called
    assert np.array_equal(np.abs(held[:, wheels][beyond]), np.full(beyond.sum(), WHEEL_LIMIT))
    assert np.array_equal(held[:, wheels][~beyond], asked[:, wheels][~beyond])
    others = [k for k in range(robot.n_torques) if k not in wheels]
    assert np.array_equal(held[:, others], asked[:, others])  # unlimited motors pass through

    balance = BalanceController(robot, krang.POSES["home"])

    def clipped(t, q, u):
        return np.clip(balance(t, q, u), -limits, limits)

    by_hand = _run(robot, clipped, q0=balance.equilibrium.q)
    assert saturated.ok and by_hand.ok
    np.testing.assert_allclose(saturated.q, by_hand.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(saturated.u, by_hand.u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(saturated.tau, by_hand.tau, rtol=0, atol=1e-12)

    # negative control: the same push without the limits is another motion
    free = _run(robot, BalanceController(robot, krang.POSES["home"]))
    assert np.abs(free.u - saturated.u).max() > 1e-2


@pytest.mark.parametrize(
    ("limits", "error"),
    [
        (np.full(3, 10.0), InvalidInputError),
        (np.full(18, -1.0), InvalidInputError),
        (np.zeros(18), InvalidInputError),
        (np.full(18, np.nan), InvalidInputError),
        ("urdf", InvalidTypeError),
    ],
)
def test_bad_torque_limits_are_named(limits, error):
    robot = krang.load()
    with pytest.raises(error, match="torque_limits"):
        simulate(robot, robot.configuration(krang.POSES["home"]), duration=0.002, torque_limits=limits)
