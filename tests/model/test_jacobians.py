"""End-effector Jacobians (eqs. 55-56): velocities, structure and the power of wrenches."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from tests.conftest import random_state

SIDES = ("left", "right")


def _placement(robot, q, side):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.model.getFrameId(f"{side}_ee")].copy()


def _finite_difference_twist(robot, q, u, side, h=1e-6):
    """World-aligned (linear; angular) velocity of the frame, by central differences of its placement."""
    after, before = (
        _placement(robot, robot.integrate(q, u, h), side),
        _placement(robot, robot.integrate(q, u, -h), side),
    )
    linear = (after.translation - before.translation) / (2 * h)
    angular = pin.log3(after.rotation @ before.rotation.T) / (2 * h)
    return np.concatenate([linear, angular])


@pytest.mark.parametrize("side", SIDES)
def test_jacobian_reproduces_the_end_effector_velocity(robot, side):
    rng = np.random.default_rng(30)
    for _ in range(10):
        q, u = random_state(robot, rng)
        twist = _finite_difference_twist(robot, q, u, side)
        np.testing.assert_allclose(robot.ee_jacobian(q, side) @ u, twist, rtol=1e-6, atol=1e-7)
        rotation = _placement(robot, q, side).rotation
        local = robot.ee_jacobian(q, side, reference="local") @ u
        np.testing.assert_allclose(
            local, np.concatenate([rotation.T @ twist[:3], rotation.T @ twist[3:]]), rtol=1e-6, atol=1e-7
        )


@pytest.mark.parametrize("side", SIDES)
def test_jacobian_structure_of_eqs_55_56(robot, side):
    q, _ = random_state(robot, np.random.default_rng(31))
    J = robot.ee_jacobian(q, side)
    psi = robot.coordinates(q)["psi"]
    heading, lateral = np.array([np.cos(psi), np.sin(psi), 0.0]), np.array([-np.sin(psi), np.cos(psi), 0.0])
    np.testing.assert_allclose(J[:, 0], np.concatenate([heading, np.zeros(3)]), atol=1e-14)  # [i0; 0]
    np.testing.assert_allclose(J[3:, 1], [0, 0, 1], atol=1e-14)  # e0 = k0
    np.testing.assert_allclose(J[3:, 2], lateral, atol=1e-14)  # e1 = j0: the base pitches about the axle
    other = slice(12, 19) if side == "left" else slice(5, 12)
    np.testing.assert_array_equal(J[:, other], 0.0)  # the other arm's O_{3x7} blocks
    for column in range(1, 19):  # linear part = e_j x r_{E/O_j}
        np.testing.assert_allclose(J[:3, column] @ J[3:, column], 0.0, atol=1e-12)


@pytest.mark.parametrize("side", SIDES)
def test_generalized_force_of_a_wrench_matches_its_power(robot, side):
    rng = np.random.default_rng(32)
    for _ in range(10):
        q, u = random_state(robot, rng)
        wrench = rng.standard_normal(6) * 10
        power = wrench @ _finite_difference_twist(robot, q, u, side)
        assert robot.wrench_forces(q, {side: wrench}) @ u == pytest.approx(power, rel=1e-6, abs=1e-6)
        terms = robot.rhs_terms(q, np.zeros(18), {side: wrench})
        np.testing.assert_allclose(
            terms[f"{side}_force"] + terms[f"{side}_torque"],
            robot.wrench_forces(q, {side: wrench}),
            rtol=1e-12,
            atol=1e-12,
        )
        other = "right" if side == "left" else "left"
        np.testing.assert_array_equal(terms[f"{other}_force"], 0.0)


def test_any_frame_takes_wrenches_like_the_end_effectors(robot):
    # A push on the torso: its generalized force has the power of the push along any motion.
    rng = np.random.default_rng(33)
    data = robot.model.createData()
    frame = robot.model.getFrameId("torso")

    def origin(q):
        pin.framesForwardKinematics(robot.model, data, q)
        return data.oMf[frame].translation.copy()

    for _ in range(5):
        q, u = random_state(robot, rng)
        push = np.concatenate([rng.standard_normal(3) * 50, np.zeros(3)])
        velocity = (origin(robot.integrate(q, u, 1e-6)) - origin(robot.integrate(q, u, -1e-6))) / 2e-6
        assert robot.wrench_forces(q, {"torso": push}) @ u == pytest.approx(push[:3] @ velocity, rel=1e-6, abs=1e-6)
        terms = robot.rhs_terms(q, np.zeros(18), {"torso": push})
        np.testing.assert_allclose(terms["other_wrenches"], robot.wrench_forces(q, {"torso": push}))
