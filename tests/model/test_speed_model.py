"""The speed model (wheels locked, spin inertia folded in, turning term as gravity)
gives exactly the projection of the full model's terms with the speed map S."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import krang
from krang_dyn import load_robot
from tests.conftest import random_state


def test_reduced_terms_equal_the_projection_of_the_full_model(robot):
    model, data, S = robot.model, robot.model.createData(), robot.speed_map(robot.configuration())
    rng = np.random.default_rng(40)
    for _ in range(30):
        q, u = random_state(robot, rng)
        v = S @ u
        scale = np.abs(S.T @ pin.crba(model, data, q) @ S).max()
        np.testing.assert_allclose(robot.mass_matrix(q), S.T @ pin.crba(model, data, q) @ S, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(
            robot.coriolis_matrix(q, u),
            S.T @ pin.computeCoriolisMatrix(model, data, q, v) @ S,
            rtol=0,
            atol=1e-11 * scale,
        )
        np.testing.assert_allclose(
            robot.nonlinear_effects(q, u), S.T @ pin.nonLinearEffects(model, data, q, v), rtol=0, atol=1e-10 * scale
        )
        np.testing.assert_allclose(
            robot.gravity(q), S.T @ pin.computeGeneralizedGravity(model, data, q), rtol=0, atol=1e-10 * scale
        )
        np.testing.assert_allclose(robot.input_matrix(q), S.T @ robot.full_input_matrix, rtol=0, atol=1e-15)
        for side in ("left", "right"):
            frame = model.getFrameId(f"{side}_ee")
            full = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED) @ S
            np.testing.assert_allclose(robot.ee_jacobian(q, side), full, rtol=0, atol=1e-13)


def test_forward_dynamics_equals_the_full_model_with_all_three_rolling_constraints(robot):
    model, data, S, G = (
        robot.model,
        robot.model.createData(),
        robot.speed_map(robot.configuration()),
        robot.base.constraint_jacobian,
    )
    rng = np.random.default_rng(41)
    for _ in range(10):
        q, u = random_state(robot, rng)
        tau = 10 * rng.standard_normal(18)
        vdot = pin.forwardDynamics(model, data, q, S @ u, robot.full_input_matrix @ tau, G, np.zeros(3))
        np.testing.assert_allclose(S @ robot.forward_dynamics(q, u, tau), vdot, rtol=1e-9, atol=1e-9)


def test_an_edited_model_needs_rebuild_and_then_shows_the_edit():
    robot = krang.load()
    q = robot.configuration(krang.POSES["home"])
    before = robot.mass_matrix(q)
    robot.model.inertias[robot.model.getJointId("base_joint")].mass *= 1.01
    robot.rebuild()
    assert robot.mass_matrix(q)[0, 0] == pytest.approx(before[0, 0] + 0.01 * 75.767, rel=1e-12)


@pytest.mark.parametrize("edit", [('ixy="0"', 'ixy="0.003"'), ('ixy="0"', 'ixy="1e-8"')])
def test_wheels_that_are_not_symmetric_about_the_axle_are_computed_exactly(tmp_path, edit):
    """A lopsided wheel (or a CAD wheel with 1e-8 products of inertia) is neither refused nor
    rounded: the robot takes the projection path, which equals S^T (.) S of the full model."""
    text = krang.URDF_PATH.read_text()
    start = text.index('<link name="wheel_left">')
    end = text.index("</link>", start)
    block = text[start:end].replace(*edit, 1)
    path = tmp_path / "lopsided.urdf"
    path.write_text(text[:start] + block + text[end:])
    robot = load_robot(path, krang.WHEEL_JOINTS, motor_mount_joint="base_joint")
    assert robot.evaluation == "projection" and "wheel_left_joint" in robot.evaluation_reason
    model, data, S = robot.model, robot.model.createData(), robot.speed_map(robot.configuration())
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = robot.configuration({"theta_l": rng.uniform(-3, 3), "base_joint": rng.uniform(-1, 1)})
        u, tau = rng.standard_normal(robot.n_speeds), rng.standard_normal(robot.n_torques)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        A = S.T @ M @ S
        h = S.T @ pin.nonLinearEffects(model, data, q, S @ u)
        np.testing.assert_allclose(robot.mass_matrix(q), A, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(robot.nonlinear_effects(q, u), h, rtol=1e-12, atol=1e-10)
        np.testing.assert_allclose(
            robot.forward_dynamics(q, u, tau),
            np.linalg.solve(A, robot.input_matrix(robot.configuration()) @ tau - h),
            rtol=1e-9,
            atol=1e-9,
        )
    # the wheel's angle now matters, as it physically does for a lopsided wheel
    if edit[1] == 'ixy="0.003"':
        assert not np.allclose(
            robot.mass_matrix(robot.configuration({"theta_l": 0.0})),
            robot.mass_matrix(robot.configuration({"theta_l": 1.0})),
        )


def test_results_are_fresh_arrays_not_shared_buffers(robot):
    rng = np.random.default_rng(42)
    (q1, u1), (q2, u2) = random_state(robot, rng), random_state(robot, rng)
    tau = np.zeros(18)
    first = [
        robot.mass_matrix(q1),
        robot.nonlinear_effects(q1, u1),
        robot.gravity(q1),
        robot.forward_dynamics(q1, u1, tau),
        robot.ee_jacobian(q1, "left"),
    ]
    kept = [array.copy() for array in first]
    robot.mass_matrix(q2), robot.nonlinear_effects(q2, u2), robot.gravity(q2)
    robot.forward_dynamics(q2, u2, tau), robot.ee_jacobian(q2, "left")
    for array, copy in zip(first, kept):
        np.testing.assert_array_equal(array, copy)


def test_gravity_is_plain_after_a_turning_call(robot):
    # nonlinear_effects sets the turning term into the speed model's gravity;
    # gravity() must not see it.
    q, _ = random_state(robot, np.random.default_rng(43))
    u = np.zeros(19)
    u[0], u[1] = 2.0, 1.5
    expected = robot.speed_map(robot.configuration()).T @ pin.computeGeneralizedGravity(
        robot.model, robot.model.createData(), q
    )
    robot.nonlinear_effects(q, u)
    np.testing.assert_allclose(robot.gravity(q), expected, rtol=1e-12, atol=1e-10)
