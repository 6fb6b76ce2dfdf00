"""The unchecked core against plain Pinocchio on the full model, projected with ``S``."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from tests.conftest import random_state


@pytest.fixture(scope="module")
def states(robot):
    rng = np.random.default_rng(7)
    return [random_state(robot, rng, speed=2.0) for _ in range(3)]


def test_every_frame_jacobian_is_the_projected_full_jacobian(robot, states):
    model, data, S = robot.model, robot.model.createData(), robot.speed_map(robot.configuration())
    for q, _ in states:
        for frame_id in range(model.nframes):
            for reference in (pin.LOCAL_WORLD_ALIGNED, pin.LOCAL):
                expected = pin.computeFrameJacobian(model, data, q, frame_id, reference) @ S
                np.testing.assert_allclose(
                    robot.core.frame_jacobian(q, frame_id, reference),
                    expected,
                    rtol=0,
                    atol=1e-14,
                    err_msg=model.frames[frame_id].name,
                )


def test_wheel_frames_take_the_full_product(robot):
    """A wheel's Jacobian has wheel columns: the column shortcut must not apply to it."""
    wheel_frames = [i for i, frame in enumerate(robot.model.frames) if frame.parentJoint in robot.wheel_joint_ids]
    assert wheel_frames and all(i in robot.core._on_wheels for i in wheel_frames)


def test_terms_are_the_projected_full_terms(robot, states):
    model, data, S = robot.model, robot.model.createData(), robot.speed_map(robot.configuration())
    core = robot.core
    for q, u in states:
        v = S @ u
        A = S.T @ pin.crba(model, data, q) @ S
        np.testing.assert_allclose(core.mass_matrix(q), A, rtol=0, atol=1e-12 * np.abs(A).max())
        h = S.T @ pin.nonLinearEffects(model, data, q, v)
        np.testing.assert_allclose(core.nonlinear_effects(q, u), h, rtol=0, atol=1e-12 * np.abs(h).max())
        g = S.T @ pin.computeGeneralizedGravity(model, data, q)
        np.testing.assert_allclose(core.gravity(q), g, rtol=0, atol=1e-12 * np.abs(g).max())
        udot = core.forward_dynamics(q, u, np.zeros(robot.n_speeds))
        # S^T (M S udot + h_full) = 0 for the unforced motion
        residual = S.T @ pin.rnea(model, data, q, v, S @ udot)
        assert np.abs(residual).max() <= 1e-10 * np.abs(h).max()
        np.testing.assert_allclose(
            core.inverse_dynamics(q, u, udot), np.zeros(robot.n_speeds), atol=1e-10 * np.abs(h).max()
        )
