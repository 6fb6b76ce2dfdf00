"""The rolling base: coordinates, the speed map S and the constraint equations 5-11."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import krang
from krang_dyn.errors import InvalidInputError
from tests.conftest import random_coordinates, random_state

R, L = 0.2667, 0.715


def test_attributes_and_names(robot):
    assert isinstance(robot.model, pin.Model)
    assert robot.wheel_radius == pytest.approx(R)
    assert robot.track_width == pytest.approx(L)
    assert robot.speed_names == krang.SPEED_NAMES
    assert robot.torque_names == krang.TORQUE_NAMES
    assert robot.coordinate_names[:5] == ("x0", "y0", "psi", "theta_l", "theta_r")
    # The report's 21 coordinates (X0, Y0, theta_L, theta_R and 17 joints) plus psi, which
    # eq. 5 ties to the wheel angles but which Pinocchio's planar root carries on its own.
    assert len(robot.coordinate_names) == 22 and robot.n_speeds == 19 and robot.n_torques == 18


def test_configuration_and_coordinates_round_trip(robot):
    rng = np.random.default_rng(1)
    for _ in range(20):
        coordinates = random_coordinates(robot, rng)
        back = robot.coordinates(robot.configuration(coordinates))
        assert back.keys() == set(robot.coordinate_names)
        for name, value in coordinates.items():
            assert np.angle(np.exp(1j * (back[name] - value))) == pytest.approx(0.0, abs=1e-12), name


def test_missing_coordinates_are_zero(robot):
    values = robot.coordinates(robot.configuration({"q_w": 0.4}))
    assert values["q_w"] == pytest.approx(0.4)
    assert all(value == 0.0 for name, value in values.items() if name != "q_w")


def _contact_velocities(robot, q, v):
    """Velocities (world) of the wheel centres and the wheels' material contact points,
    from Pinocchio's frame velocities: nothing of the speed map is used."""
    model, data = robot.model, robot.model.createData()
    pin.forwardKinematics(model, data, q, v)
    pin.updateFramePlacements(model, data)
    result = {}
    for side in ("left", "right"):
        frame = model.getFrameId(f"wheel_{side}")
        centre = pin.getFrameVelocity(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        contact = centre.linear + np.cross(centre.angular, [0.0, 0.0, -R])
        result[side] = (centre.linear, contact)
    return result


def test_constraint_equations_5_to_7_hold_for_v_equal_S_u(robot):
    rng = np.random.default_rng(2)
    for _ in range(20):
        q, u = random_state(robot, rng)
        v = robot.velocity(q, u)
        coordinates = robot.coordinates(q)
        psi = coordinates["psi"]
        data = robot.model.createData()
        pin.forwardKinematics(robot.model, data, q, v)
        X0dot = pin.getVelocity(robot.model, data, 1, pin.LOCAL_WORLD_ALIGNED).linear
        theta_l_dot, theta_r_dot = v[robot.wheel_velocity_indices[0]], v[robot.wheel_velocity_indices[1]]
        psidot = pin.getVelocity(robot.model, data, 1, pin.LOCAL_WORLD_ALIGNED).angular[2]
        # eq. 5, 6, 7
        assert psidot == pytest.approx(R / L * (theta_r_dot - theta_l_dot), abs=1e-12)
        assert X0dot[0] * np.cos(psi) + X0dot[1] * np.sin(psi) == pytest.approx(
            R / 2 * (theta_l_dot + theta_r_dot), abs=1e-12
        )
        assert X0dot[0] * np.sin(psi) - X0dot[1] * np.cos(psi) == pytest.approx(0.0, abs=1e-12)
        # eqs. 8-9: the base moves along its heading at xdot
        np.testing.assert_allclose(X0dot[:2], u[0] * np.array([np.cos(psi), np.sin(psi)]), atol=1e-12)
        # eqs. 1-2: the wheels' contact points do not move (no slipping, no skidding)
        for centre, contact in _contact_velocities(robot, q, v).values():
            np.testing.assert_allclose(contact, 0.0, atol=1e-12)


def test_constraint_jacobian_annihilates_the_speed_map(robot):
    np.testing.assert_allclose(robot.base.constraint_jacobian @ robot.speed_map(robot.configuration()), 0.0, atol=1e-15)
    assert np.linalg.matrix_rank(robot.speed_map(robot.configuration())) == 19
    assert np.linalg.matrix_rank(robot.base.constraint_jacobian) == 3


def test_speeds_inverts_velocity_and_rejects_slipping_velocities(robot):
    u = np.random.default_rng(3).standard_normal(19)
    q = robot.configuration()
    np.testing.assert_allclose(robot.base.speeds(robot.velocity(q, u)), u)
    v = robot.velocity(q, u)
    v[1] += 0.1  # sideways skid
    with pytest.raises(InvalidInputError) as error:
        robot.base.speeds(v)
    assert error.value.argument == "v"


def test_integrate_follows_eqs_8_to_11_along_an_arc(robot):
    # Closed form for constant xdot, psidot: a circular arc of radius xdot / psidot.
    q0 = robot.configuration({"x0": 0.3, "y0": -0.2, "psi": 0.5, "q_imu": 0.1})
    u = np.zeros(19)
    u[0], u[1], u[2] = 0.8, 0.6, 0.25
    t = 1.7
    end = robot.coordinates(robot.integrate(q0, u, t))
    psi = 0.5 + 0.6 * t
    radius = 0.8 / 0.6
    assert end["psi"] == pytest.approx(np.angle(np.exp(1j * psi)), abs=1e-12)
    assert end["x0"] == pytest.approx(0.3 + radius * (np.sin(psi) - np.sin(0.5)), abs=1e-12)
    assert end["y0"] == pytest.approx(-0.2 - radius * (np.cos(psi) - np.cos(0.5)), abs=1e-12)
    assert end["theta_l"] == pytest.approx(np.angle(np.exp(1j * t * (0.8 / R - L * 0.6 / (2 * R)))), abs=1e-12)
    assert end["theta_r"] == pytest.approx(np.angle(np.exp(1j * t * (0.8 / R + L * 0.6 / (2 * R)))), abs=1e-12)
    assert end["q_imu"] == pytest.approx(0.1 + 0.25 * t, abs=1e-12)


def test_integrate_matches_many_small_steps_of_eqs_8_to_11(robot):
    # Euler-integrate the report's eqs. 8-11 themselves with a tiny step.
    q = robot.configuration({})
    u = np.zeros(19)
    u[0], u[1] = 1.2, -0.9
    x0 = y0 = psi = 0.0
    steps, dt = 20000, 1e-4
    for _ in range(steps):
        x0 += dt * u[0] * np.cos(psi + 0.5 * dt * u[1])
        y0 += dt * u[0] * np.sin(psi + 0.5 * dt * u[1])
        psi += dt * u[1]
    end = robot.coordinates(robot.integrate(q, u, steps * dt))
    assert (end["x0"], end["y0"], end["psi"]) == pytest.approx((x0, y0, psi), abs=1e-8)
