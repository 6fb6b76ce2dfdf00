"""The report's closed forms: wheel terms (eq. 28), torque terms (47, 48, 51), gravity (60)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import brentq

import krang
from tests.conftest import random_state

R, L = 0.2667, 0.715
M_W, YY_W, ZZ_W = 4.66, 0.102019, 0.0849
G = 9.81


def _massless_tree_robot():
    robot = krang.load()
    for name in krang.JOINT_COORDINATES:
        robot.model.inertias[robot.model.getJointId(name)] = pin.Inertia.Zero()
    robot.rebuild()
    return robot


def test_wheel_terms_of_A_equal_eq_28_when_the_tree_is_massless():
    robot = _massless_tree_robot()
    rng = np.random.default_rng(20)
    for _ in range(10):
        q, _ = random_state(robot, rng)
        A = robot.mass_matrix(q)
        assert A[0, 0] == pytest.approx(2 * M_W + 2 * YY_W / R**2, rel=1e-14)
        assert A[1, 1] == pytest.approx(M_W * L**2 / 2 + YY_W * L**2 / (2 * R**2) + 2 * ZZ_W, rel=1e-14)
        assert A[0, 1] == pytest.approx(0.0, abs=1e-14)
        np.testing.assert_allclose(A[2:], 0.0, atol=1e-14)  # nothing else has inertia
        np.testing.assert_allclose(robot.coriolis_matrix(q, rng.standard_normal(19)), 0.0, atol=1e-13)


def test_input_matrix_equals_eqs_47_48_and_51(robot):
    q, _ = random_state(robot, np.random.default_rng(21))
    B = robot.input_matrix(q)
    expected = np.zeros((19, 18))
    expected[0, :2] = 1 / R, 1 / R  # eq. 47, x row: (tau_L + tau_R) / R
    expected[1, :2] = -L / (2 * R), L / (2 * R)  # eq. 47, psi row: L (tau_R - tau_L) / (2R); table 61 flips it
    expected[2, :2] = -1, -1  # eq. 48: the base feels -(tau_L + tau_R)
    expected[3:, 2:] = np.eye(16)  # eq. 51: each joint row sees its own motor
    np.testing.assert_allclose(B, expected, rtol=1e-15, atol=1e-15)


def test_positive_tau_r_minus_tau_l_turns_left():
    # Physics behind the psi-row sign: drive the right wheel forward harder and the
    # robot turns towards +z (to its left), whatever the report's table says.
    robot = krang.load()
    q = robot.configuration(krang.POSES["home"])
    tau = np.zeros(18)
    tau[1] = 10.0
    assert robot.forward_dynamics(q, np.zeros(19), tau)[1] > 0


def _potential(robot, q) -> float:
    """V = sum m_k g z_Gk, from the bodies' placements: independent of the gravity routine."""
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    return sum(
        inertia.mass * G * data.oMi[j].act(inertia.lever)[2] for j, inertia in enumerate(robot.model.inertias) if j > 0
    )


def test_Q_is_the_gradient_of_the_potential_energy(robot):
    rng = np.random.default_rng(22)
    h = 1e-6
    for _ in range(10):
        q, _ = random_state(robot, rng)
        Q = robot.gravity(q)
        for i in range(19):
            e = np.zeros(19)
            e[i] = 1.0
            dV = (_potential(robot, robot.integrate(q, e, h)) - _potential(robot, robot.integrate(q, e, -h))) / (2 * h)
            assert Q[i] == pytest.approx(dV, rel=1e-6, abs=1e-6), robot.speed_names[i]
        # the report's right-hand side carries -Q (eq. 60)
        np.testing.assert_allclose(robot.rhs_terms(q, np.zeros(18))["gravity"], -Q)


def test_Q_pitch_entry_vanishes_with_the_centre_of_mass_above_the_axle(robot):
    for pose in krang.POSES.values():

        def com_ahead_of_axle(pitch):
            q = robot.configuration({**pose, "q_imu": pitch})
            return pin.centerOfMass(robot.model, robot.model.createData(), q)[0]  # heading 0: x0 = world x

        pitch = brentq(com_ahead_of_axle, -1.0, 1.0, xtol=1e-14)
        q = robot.configuration({**pose, "q_imu": pitch})
        assert robot.gravity(q)[2] == pytest.approx(0.0, abs=1e-9)
        assert abs(robot.gravity(robot.configuration({**pose, "q_imu": pitch + 0.05}))[2]) > 1.0
