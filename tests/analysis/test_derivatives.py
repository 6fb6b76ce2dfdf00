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
    chart,
    inverse_dynamics_derivatives,
    tangent_to_coordinates,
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
        numeric[:, i] = (
            robot.forward_dynamics(robot.configuration(plus), u, tau)
            - robot.forward_dynamics(robot.configuration(minus), u, tau)
        ) / (2 * STEP)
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
    return ForwardDerivatives(
        udot=udot,
        d_dq=-scipy.linalg.cho_solve(factor, inverse.d_dq),
        d_du=-scipy.linalg.cho_solve(factor, inverse.d_du),
        d_dtau=scipy.linalg.cho_solve(factor, robot.input_matrix(robot.configuration())),
        d_ddelta=-scipy.linalg.cho_solve(factor, inverse.d_ddelta),
    )


@pytest.mark.parametrize("speed", [0.0, 1.0, 5.0])
def test_forward_derivatives_match_the_projection_of_the_full_model(robot, state, speed):
    coordinates, u, tau = state
    q, u = robot.configuration(coordinates), speed * u
    ours, reference = forward_dynamics_derivatives(robot, q, u, tau), projected_forward_derivatives(robot, q, u, tau)
    for name in ("udot", "d_dq", "d_du", "d_dtau", "d_ddelta"):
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


# -- the chart, and the general path (rolling contacts, S(q)) ------------------------------------


def _along_chart(robot, q, u, tau, step=1e-5):
    """Central differences of ``udot`` along ``q (+) S delta`` (Pinocchio's integrate, no ground
    correction: with a constant ``S`` the wheels stay on the ground)."""
    S = robot.speed_map(q)
    columns = []
    for k in range(robot.n_speeds):
        e = np.zeros(robot.n_speeds)
        e[k] = step
        columns.append(
            (
                robot.forward_dynamics(pin.integrate(robot.model, q, S @ e), u, tau)
                - robot.forward_dynamics(pin.integrate(robot.model, q, -S @ e), u, tau)
            )
            / (2 * step)
        )
    return np.column_stack(columns)


def test_chart_columns_match_differences_along_the_speeds(robot, state):
    """d_ddelta (from d_dq through the coordinates' change per displacement) against differences
    along S itself; on Krang the x and psi columns vanish (level ground, axisymmetric wheels)."""
    coordinates, u, tau = state
    q = robot.configuration(coordinates)
    d = forward_dynamics_derivatives(robot, q, u, tau)
    assert _relative_error(d.d_ddelta, _along_chart(robot, q, u, tau)) <= TOLERANCE
    assert np.abs(d.d_ddelta[:, :2]).max() == 0.0
    inverse = inverse_dynamics_derivatives(robot, q, u, d.udot)
    np.testing.assert_allclose(
        inverse.d_ddelta,
        inverse.d_dq @ tangent_to_coordinates(robot, q).T @ robot.speed_map(q),
        rtol=0,
        atol=1e-12 * np.abs(inverse.d_ddelta).max(),
    )


@pytest.fixture(scope="module")
def krang_general():
    """Krang's very model on the general evaluator (rolling contacts with S(q), here constant)."""
    import krang

    return krang.load("rolling-contacts")


@pytest.mark.parametrize("speed", [0.0, 1.0])
def test_the_general_path_differences_give_the_analytic_derivatives(robot, krang_general, state, speed):
    """Same model, same speeds: the central differences of the general evaluator against the
    analytic derivatives of the quasi-velocity one, every field."""
    assert krang_general.evaluation == "rolling-contacts" and not krang_general.core.analytic_derivatives
    coordinates, u, tau = state
    q, u = robot.configuration(coordinates), speed * u
    analytic = forward_dynamics_derivatives(robot, q, u, tau)
    differenced = forward_dynamics_derivatives(krang_general, q, u, tau)
    for name in ("udot", "d_dq", "d_du", "d_dtau", "d_ddelta"):
        expected = getattr(analytic, name)
        scale = np.abs(expected).max() or np.abs(analytic.d_dtau).max()
        np.testing.assert_allclose(getattr(differenced, name), expected, rtol=0, atol=1e-7 * scale, err_msg=name)
    inverse = inverse_dynamics_derivatives(robot, q, u, analytic.udot)
    general = inverse_dynamics_derivatives(krang_general, q, u, analytic.udot)
    for name in ("d_dq", "d_du", "mass_matrix", "d_ddelta"):
        expected = getattr(inverse, name)
        scale = np.abs(expected).max() or np.abs(inverse.mass_matrix).max()
        np.testing.assert_allclose(getattr(general, name), expected, rtol=0, atol=1e-7 * scale, err_msg=name)


@pytest.fixture(scope="module")
def upkie():
    from tests.third_party import load_upkie

    return load_upkie()


def _upkie_states(upkie, count=2, seed=7):
    """Stances off the mirror-symmetric crouch (each leg joint up to 0.2 rad off), on the ground,
    with admissible speeds and torques of Upkie's sizes."""
    rng = np.random.default_rng(seed)
    rest = upkie.coordinates(upkie.reference_configuration)
    states = []
    for _ in range(count):
        coordinates = {**rest, "pitch": rng.uniform(-0.2, 0.2)}
        for name in ("left_hip", "left_knee", "right_hip", "right_knee"):
            coordinates[name] += rng.uniform(-0.2, 0.2)
        q = upkie.on_ground(upkie.configuration(coordinates))
        u = upkie.admissible_speeds(q, 0.3 * rng.standard_normal(upkie.n_speeds))
        states.append((q, u, rng.uniform(-2.0, 2.0, upkie.n_torques)))
    return states


def _chart_error(robot, q, d_ddelta, d_dq, step=1e-5):
    """How far the chart columns ``d_ddelta`` are from the coordinate columns ``d_dq`` (each a
    coordinate moved, then the robot put back on the ground) times the coordinates' change per
    chart displacement, by the chain rule (relative to the largest entry)."""
    names = robot.coordinate_names
    per_displacement = []
    for k in range(robot.n_speeds):
        e = np.zeros(robot.n_speeds)
        e[k] = step
        ends = [robot.coordinates(chart(robot, q, sign * e)) for sign in (1.0, -1.0)]
        per_displacement.append([(ends[0][n] - ends[1][n]) / (2 * step) for n in names])
    chained = d_dq @ np.array(per_displacement).T
    return float(np.abs(d_ddelta - chained).max() / np.abs(chained).max())


def test_upkie_derivatives_hold_to_independent_checks(upkie):
    """Upkie (S(q)): the chart columns against the coordinate columns by the chain rule (two
    routes: along S(q), and each coordinate moved then put on the ground); the torque columns
    against the dynamics being affine in tau (any torque); the speed columns against it being
    quadratic in u (central differences of any size are exact)."""
    rng = np.random.default_rng(11)
    for q, u, tau in _upkie_states(upkie):
        d = forward_dynamics_derivatives(upkie, q, u, tau)
        assert d.d_ddelta.shape == (upkie.n_speeds, upkie.n_speeds)
        assert d.d_dq.shape == (upkie.n_speeds, len(upkie.coordinate_names))
        assert _chart_error(upkie, q, d.d_ddelta, d.d_dq) < 1e-6
        torques = rng.uniform(-5.0, 5.0, upkie.n_torques)
        affine = upkie.forward_dynamics(q, u, tau + torques) - upkie.forward_dynamics(q, u, tau)
        assert np.abs(affine - d.d_dtau @ torques).max() < 1e-9 * np.abs(affine).max()
        w = 0.05 * rng.standard_normal(upkie.n_speeds)
        quadratic = upkie.forward_dynamics(q, u + w, tau) - upkie.forward_dynamics(q, u - w, tau)
        assert np.abs(quadratic - 2 * d.d_du @ w).max() < 1e-6 * np.abs(quadratic).max()
        # the coordinate columns: x, y and yaw move nothing (level ground); pitch and the legs do
        names = upkie.coordinate_names
        for free in ("x", "y", "yaw"):
            assert np.abs(d.d_dq[:, names.index(free)]).max() < 1e-6 * np.abs(d.d_dq).max()
        assert np.abs(d.d_dq[:, names.index("pitch")]).max() > 1e-2 * np.abs(d.d_dq).max()


def test_the_chart_check_rejects_a_chart_that_leaves_the_ground(upkie):
    """Negative control: differences along each speed's own velocity entry (no S(q), no
    on_ground: the wheels leave the ground at first order) fail the chain-rule check above."""
    q, u, tau = _upkie_states(upkie, count=1)[0]
    columns = []
    for k in upkie.speed_velocity_indices:
        v = np.zeros(upkie.model.nv)
        v[k] = 1e-5
        columns.append(
            (
                upkie.forward_dynamics(pin.integrate(upkie.model, q, v), u, tau)
                - upkie.forward_dynamics(pin.integrate(upkie.model, q, -v), u, tau)
            )
            / 2e-5
        )
    d_dq = forward_dynamics_derivatives(upkie, q, u, tau).d_dq
    assert _chart_error(upkie, q, np.column_stack(columns), d_dq) > 1e-3  # 2e-2 here; the true chart: 3e-9


def test_tangent_to_coordinates_needs_a_constant_speed_map(upkie):
    from krang_dyn.errors import InvalidInputError

    with pytest.raises(InvalidInputError) as caught:
        tangent_to_coordinates(upkie, upkie.reference_configuration)
    assert caught.value.argument == "robot"


def test_upkie_speed_columns_need_the_rolling_drifts_derivative(upkie):
    """Negative control of the quadratic check above: the speed columns without the rolling
    drift's share (``Sdot u`` and ``e`` held at their values, only RNEA's ``v`` derivative) fail it."""
    rng = np.random.default_rng(12)
    q, u, tau = _upkie_states(upkie, count=1)[0]
    u = u + 0.5 * rng.standard_normal(upkie.n_speeds)  # speeds of a size where the drift matters
    u = upkie.admissible_speeds(q, u)
    core, model = upkie.core, upkie.model
    S = upkie.speed_map(q)
    _, rnea_v, _ = pin.computeRNEADerivatives(model, model.createData(), q, S @ u, upkie.core.velocity_drift(q, u))
    X = core.speed_derivatives(q, u, upkie.input_matrix(q) @ tau)[2]
    wrong = -X @ (S.T @ rnea_v @ S)
    right = forward_dynamics_derivatives(upkie, q, u, tau).d_du
    w = 0.05 * rng.standard_normal(upkie.n_speeds)
    quadratic = upkie.forward_dynamics(q, u + w, tau) - upkie.forward_dynamics(q, u - w, tau)
    assert np.abs(quadratic - 2 * right @ w).max() < 1e-6 * np.abs(quadratic).max()
    assert np.abs(quadratic - 2 * wrong @ w).max() > 1e-3 * np.abs(quadratic).max()


def test_upkie_dynamics_do_not_change_along_the_level_ground_moves(upkie):
    """What the position columns leave undifferenced: moving Upkie along the world's x, y or
    turning it about z changes no acceleration (level ground, vertical gravity), by finite
    differences of the public forward dynamics; a move that is not one of them (pitching the
    root) does (negative control)."""
    from krang_dyn.analysis.derivatives import _level_ground_moves

    q, u, tau = _upkie_states(upkie, count=1)[0]
    moves, others = _level_ground_moves(upkie, q)
    assert np.linalg.matrix_rank(np.column_stack((moves, others))) == upkie.model.nv

    def change(direction, step=1e-3):
        ends = [
            upkie.forward_dynamics(pin.integrate(upkie.model, q, sign * step * direction), u, tau) for sign in (1, -1)
        ]
        return np.abs(ends[0] - ends[1]).max() / (2 * step)

    scale = np.abs(upkie.forward_dynamics(q, u, tau)).max()
    assert max(change(moves[:, k]) for k in range(3)) < 1e-9 * scale
    pitch = np.zeros(upkie.model.nv)
    pitch[4] = 1.0
    assert change(pitch) > 1e-2 * scale
