"""Kinematics in the speeds u, held to finite differences of frame placements along motions.

A motion with constant speeds ``u`` is integrated exactly by ``robot.integrate``
(the base follows its circular arc), so along ``q(t) = integrate(q, u, t)``:
the frame's velocity is the central difference of its placements, and, since
``udot = 0``, its acceleration is the drift ``Jdot u`` alone.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from krang_dyn.errors import InvalidInputError
from tests.conftest import random_state

FRAMES = ("left_ee", "right_ee", "torso", "wheel_left")
H = 1e-4


def _placements(robot, q, u, frame, times):
    return [robot.frame_placement(robot.integrate(q, u, t), frame) for t in times]


def _fd_velocity(robot, q, u, frame, h=H):
    before, after = _placements(robot, q, u, frame, (-h, h))
    linear = (after.translation - before.translation) / (2 * h)
    angular = pin.log3(after.rotation @ before.rotation.T) / (2 * h)  # world axes
    return np.concatenate((linear, angular))


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("frame", FRAMES)
def test_frame_velocity_is_the_rate_of_the_placement(robot, frame, seed):
    q, u = random_state(robot, np.random.default_rng(seed))
    velocity = robot.frame_velocity(q, u, frame)
    np.testing.assert_allclose(velocity, _fd_velocity(robot, q, u, frame), atol=1e-6 * (1 + np.abs(velocity).max()))
    np.testing.assert_allclose(velocity, robot.frame_jacobian(q, frame) @ u, atol=1e-12)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("frame", FRAMES)
def test_drift_is_the_acceleration_at_constant_speeds(robot, frame, seed):
    q, u = random_state(robot, np.random.default_rng(100 + seed))
    drift = robot.frame_acceleration_drift(q, u, frame)
    h = 1e-3
    before, centre, after = _placements(robot, q, u, frame, (-h, 0.0, h))
    linear = (after.translation - 2 * centre.translation + before.translation) / h**2
    # Angular acceleration: the rate of the angular velocity, itself from placements.
    angular = (
        _fd_velocity(robot, robot.integrate(q, u, h), u, frame, 1e-5)[3:]
        - _fd_velocity(robot, robot.integrate(q, u, -h), u, frame, 1e-5)[3:]
    ) / (2 * h)
    scale = 1 + np.abs(drift).max()
    np.testing.assert_allclose(drift[:3], linear, atol=2e-5 * scale)
    np.testing.assert_allclose(drift[3:], angular, atol=2e-4 * scale)


def test_acceleration_with_udot_is_jacobian_plus_drift(robot):
    """With udot != 0: d/dt (J u) = J udot + Jdot u, the rate taken along q(t), u(t) = u + udot t."""
    rng = np.random.default_rng(7)
    q, u = random_state(robot, rng)
    udot = rng.standard_normal(robot.n_speeds)
    h = 1e-5

    def velocity(t):
        # Second-order accurate position along u(t): integrate with the mean speed over [0, t].
        return robot.frame_velocity(robot.integrate(q, u + 0.5 * udot * t, t), u + udot * t, "left_ee")

    rate = (velocity(h) - velocity(-h)) / (2 * h)
    expected = robot.frame_jacobian(q, "left_ee") @ udot + robot.frame_acceleration_drift(q, u, "left_ee")
    np.testing.assert_allclose(rate[:3], expected[:3], atol=1e-5 * (1 + np.abs(expected).max()))


def test_drift_of_the_full_model_not_of_the_speed_model(robot):
    """A check that can fail: the drift without the wheels' and the root's terms (u taken as a
    fixed-base velocity) differs from the finite difference while turning."""
    q, u = random_state(robot, np.random.default_rng(3))
    u[0], u[1] = 1.0, 1.0
    h = 1e-3
    p = [robot.frame_placement(robot.integrate(q, u, t), "left_ee").translation for t in (-h, 0.0, h)]
    linear = (p[2] - 2 * p[1] + p[0]) / h**2
    drift = robot.frame_acceleration_drift(q, u, "left_ee")[:3]
    u_frozen_base = u.copy()
    u_frozen_base[:2] = 0.0
    wrong = robot.frame_acceleration_drift(q, u_frozen_base, "left_ee")[:3]
    assert np.abs(drift - linear).max() < 1e-3
    assert np.abs(wrong - linear).max() > 1e-1


@pytest.mark.parametrize("seed", range(4))
def test_com_jacobian_is_the_rate_of_the_centre_of_mass(robot, seed):
    q, u = random_state(robot, np.random.default_rng(200 + seed))
    rate = (robot.center_of_mass(robot.integrate(q, u, H)) - robot.center_of_mass(robot.integrate(q, u, -H))) / (2 * H)
    np.testing.assert_allclose(robot.com_jacobian(q) @ u, rate, atol=1e-7)
    assert robot.com_jacobian(q).shape == (3, robot.n_speeds)


def test_centre_of_mass_is_the_mass_weighted_mean_of_the_bodies(robot):
    q, _ = random_state(robot, np.random.default_rng(9))
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    masses = np.array([inertia.mass for inertia in robot.model.inertias])
    points = np.array([data.oMi[j].act(robot.model.inertias[j].lever) for j in range(robot.model.njoints)])
    np.testing.assert_allclose(robot.center_of_mass(q), masses @ points / masses.sum(), atol=1e-12)


def test_frame_placement_of_an_end_effector_side_is_its_frame(robot):
    q, _ = random_state(robot, np.random.default_rng(11))
    assert robot.frame_placement(q, "left").isApprox(robot.frame_placement(q, "left_ee"))


def test_unknown_frame_is_a_named_error(robot):
    q = robot.configuration()
    with pytest.raises(InvalidInputError) as error:
        robot.frame_placement(q, "no_such_frame")
    assert error.value.argument == "frame"
