"""Analytical derivatives of the reduced forward dynamics against central finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from krang_dyn.analysis.derivatives import forward_dynamics_derivatives, inverse_dynamics_derivatives
from tests.conftest import random_coordinates

STEP = 1e-5
TOLERANCE = 1e-6  # relative to the largest entry of the finite-difference matrix


def _relative_error(analytic: np.ndarray, numeric: np.ndarray) -> float:
    return float(np.abs(analytic - numeric).max() / np.abs(numeric).max())


@pytest.fixture(scope="module", params=[0, 1, 2])
def state(request, robot):
    rng = np.random.default_rng(100 + request.param)
    coordinates = random_coordinates(robot, rng)
    u = rng.standard_normal(robot.n_speeds)
    tau = 20.0 * rng.standard_normal(robot.n_torques)
    return coordinates, u, tau


def test_position_derivative_matches_finite_differences(robot, state):
    coordinates, u, tau = state
    analytic = forward_dynamics_derivatives(robot, robot.configuration(coordinates), u, tau).d_dq
    numeric = np.zeros_like(analytic)
    for i, name in enumerate(robot.coordinate_names):
        plus, minus = dict(coordinates), dict(coordinates)
        plus[name] += STEP
        minus[name] -= STEP
        numeric[:, i] = (robot.forward_dynamics(robot.configuration(plus), u, tau)
                         - robot.forward_dynamics(robot.configuration(minus), u, tau)) / (2 * STEP)
    assert analytic.shape == (robot.n_speeds, len(robot.coordinate_names))
    assert _relative_error(analytic, numeric) <= TOLERANCE
    # Level ground, gravity along z: nothing depends on where the robot is or where it heads.
    assert np.abs(analytic[:, :3]).max() <= 1e-9 * np.abs(analytic).max()


def test_speed_and_torque_derivatives_match_finite_differences(robot, state):
    coordinates, u, tau = state
    q = robot.configuration(coordinates)
    d = forward_dynamics_derivatives(robot, q, u, tau)
    numeric_u = np.zeros((robot.n_speeds, robot.n_speeds))
    for i in range(robot.n_speeds):
        e = np.zeros(robot.n_speeds)
        e[i] = STEP
        numeric_u[:, i] = (robot.forward_dynamics(q, u + e, tau) - robot.forward_dynamics(q, u - e, tau)) / (2 * STEP)
    numeric_tau = np.zeros((robot.n_speeds, robot.n_torques))
    for i in range(robot.n_torques):
        e = np.zeros(robot.n_torques)
        e[i] = STEP
        numeric_tau[:, i] = (robot.forward_dynamics(q, u, tau + e) - robot.forward_dynamics(q, u, tau - e)) / (2 * STEP)
    assert _relative_error(d.d_du, numeric_u) <= TOLERANCE
    assert _relative_error(d.d_dtau, numeric_tau) <= TOLERANCE
    np.testing.assert_allclose(d.udot, robot.forward_dynamics(q, u, tau), rtol=0, atol=1e-12 * np.abs(d.udot).max())


def test_inverse_derivatives_mass_matrix_is_the_robots(robot, state):
    coordinates, u, _ = state
    q = robot.configuration(coordinates)
    d = inverse_dynamics_derivatives(robot, q, u, np.zeros(robot.n_speeds))
    A = robot.mass_matrix(q)
    np.testing.assert_allclose(d.mass_matrix, A, rtol=0, atol=1e-12 * np.abs(A).max())


def test_bad_input_names_the_argument(robot):
    q = robot.configuration({})
    with pytest.raises(ValueError, match="tau"):
        forward_dynamics_derivatives(robot, q, np.zeros(robot.n_speeds), np.zeros(3))
    with pytest.raises(ValueError, match="udot"):
        inverse_dynamics_derivatives(robot, q, np.zeros(robot.n_speeds), np.zeros(2))
    with pytest.raises(TypeError, match="u"):
        forward_dynamics_derivatives(robot, q, "fast", np.zeros(robot.n_torques))
