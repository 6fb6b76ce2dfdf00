"""Analytical derivatives of the reduced forward dynamics against central finite
differences and against the projection of the full model's RNEA derivatives."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg

from krang_dyn.analysis.derivatives import (
    ForwardDerivatives,
    forward_dynamics_derivatives,
    inverse_dynamics_derivatives,
)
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


def projected_forward_derivatives(robot, q, u, tau) -> ForwardDerivatives:
    """The reference: ``computeRNEADerivatives`` on the full model, projected with
    ``S`` and solved with ``A = S^T M S`` (the implementation before the speed
    model's ABA derivatives; it knows nothing of the turning term's trick)."""
    udot = robot.forward_dynamics(q, u, tau)
    inverse = inverse_dynamics_derivatives(robot, q, u, udot)
    factor = scipy.linalg.cho_factor(inverse.mass_matrix)
    return ForwardDerivatives(udot=udot, d_dq=-scipy.linalg.cho_solve(factor, inverse.d_dq),
                              d_du=-scipy.linalg.cho_solve(factor, inverse.d_du),
                              d_dtau=scipy.linalg.cho_solve(factor, robot.input_matrix(robot.configuration())))


@pytest.mark.parametrize("speed", [0.0, 1.0, 5.0])
def test_forward_derivatives_match_the_projection_of_the_full_model(robot, state, speed):
    coordinates, u, tau = state
    q, u = robot.configuration(coordinates), speed * u
    ours, reference = forward_dynamics_derivatives(robot, q, u, tau), projected_forward_derivatives(robot, q, u, tau)
    for name in ("udot", "d_dq", "d_du", "d_dtau"):
        expected = getattr(reference, name)
        scale = np.abs(expected).max() or np.abs(reference.d_dtau).max()  # d_du is zero at rest
        np.testing.assert_allclose(getattr(ours, name), expected, rtol=0, atol=1e-11 * scale, err_msg=name)


def test_turning_term_correction_is_needed(robot, state, monkeypatch):
    """Without the correction for the turning term the speed columns are wrong
    (so the comparison above can fail)."""
    coordinates, u, tau = state
    q = robot.configuration(coordinates)
    core = robot.core
    original = core.forward_dynamics_derivatives

    def uncorrected(q, u, forces, base_columns):
        udot, d_dq, d_du, a_inverse = original(q, u, forces, base_columns)
        response = a_inverse @ _unit_lateral_gravity(robot, q)
        d_du[:, 0] -= response * u[1]
        d_du[:, 1] -= response * u[0]
        return udot, d_dq, d_du, a_inverse

    monkeypatch.setattr(core, "forward_dynamics_derivatives", uncorrected)
    broken = forward_dynamics_derivatives(robot, q, u, tau)
    monkeypatch.undo()
    assert _relative_error(broken.d_du, projected_forward_derivatives(robot, q, u, tau).d_du) > 1e-6


def _unit_lateral_gravity(robot, q) -> np.ndarray:
    """Generalized gravity of a unit gravity along the heading frame's y axis (full model, projected)."""
    model = pin.Model(robot.model)
    cos_psi, sin_psi = q[2], q[3]
    model.gravity.linear = np.array([-sin_psi, cos_psi, 0.0])  # the heading frame's y axis, in world axes
    return robot.speed_map(robot.configuration()).T @ pin.computeGeneralizedGravity(model, model.createData(), q)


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
