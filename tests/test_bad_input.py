"""Bad input raises ValueError or TypeError naming the argument, what was expected and what came."""

from __future__ import annotations

import numpy as np
import pytest

import krang
from krang_dyn.errors import InvalidInputError, InvalidTypeError


@pytest.fixture(scope="module")
def state(robot):
    return robot.configuration(krang.POSES["home"]), np.zeros(19), np.zeros(18)


def _raises(error_class, argument, call):
    """``call()`` raises ``error_class`` whose ``argument`` attribute names the argument."""
    with pytest.raises(error_class) as caught:
        call()
    assert caught.value.argument == argument
    return caught.value


def test_wrong_shapes_are_refused(robot, state):
    q, u, tau = state
    assert _raises(InvalidInputError, "q", lambda: robot.mass_matrix(q[:-1])).got == "shape (25,)"
    assert _raises(InvalidInputError, "u", lambda: robot.nonlinear_effects(q, u[None, :])).got == "shape (1, 19)"
    assert _raises(InvalidInputError, "tau", lambda: robot.forward_dynamics(q, u, np.zeros(19))).expected \
        == "shape (18,)"
    assert _raises(InvalidInputError, "udot", lambda: robot.inverse_dynamics(q, u, 0.0)).got == "shape ()"
    _raises(InvalidInputError, "wrenches['left']", lambda: robot.wrench_forces(q, {"left": np.zeros(3)}))
    # also the built-in class a caller would catch
    _raises(ValueError, "q", lambda: robot.mass_matrix(q[:-1]))


def test_no_silent_broadcast_of_a_scalar_speed(robot, state):
    q, _, tau = state
    _raises(InvalidInputError, "u", lambda: robot.forward_dynamics(q, 1.0, tau))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_values_are_refused(robot, state, bad):
    q, u, tau = state
    for name, call in (("q", lambda: robot.mass_matrix(np.where(np.arange(26) == 7, bad, q))),
                       ("u", lambda: robot.coriolis_matrix(q, np.where(np.arange(19) == 3, bad, u))),
                       ("tau", lambda: robot.forward_dynamics(q, u, np.where(np.arange(18) == 0, bad, tau))),
                       ("coordinates['q_w']", lambda: robot.configuration({"q_w": bad})),
                       ("dt", lambda: robot.integrate(q, u, bad))):
        error = _raises(InvalidInputError, name, call)
        assert "finite" in error.expected


def test_wrong_types_are_refused(robot, state):
    q, u, tau = state
    _raises(InvalidTypeError, "q", lambda: robot.gravity("home"))
    assert _raises(InvalidTypeError, "u", lambda: robot.nonlinear_effects(q, np.array(["a"] * 19))).got \
        .startswith("dtype")
    _raises(InvalidTypeError, "coordinates", lambda: robot.configuration([0.1, 0.2]))
    _raises(InvalidTypeError, "coordinates['q_w']", lambda: robot.configuration({"q_w": "0.3"}))
    _raises(InvalidTypeError, "wrenches", lambda: robot.wrench_forces(q, np.zeros(6)))
    _raises(TypeError, "q", lambda: robot.gravity("home"))


def test_an_invalid_configuration_is_refused(robot, state):
    q = state[0].copy()
    q[2:4] = 2.0, 0.0  # cos psi, sin psi of norm 2
    _raises(InvalidInputError, "q", lambda: robot.mass_matrix(q))


def test_unknown_names_are_refused(robot, state):
    q, u, _ = state
    assert "q_elbow" in _raises(InvalidInputError, "coordinates", lambda: robot.configuration({"q_elbow": 1.0})).got
    _raises(InvalidInputError, "side", lambda: robot.ee_jacobian(q, "middle"))
    _raises(InvalidInputError, "reference", lambda: robot.ee_jacobian(q, "left", reference="base"))
    _raises(InvalidInputError, "wrenches", lambda: robot.wrench_forces(q, {"elbow": np.zeros(6)}))
    _raises(InvalidInputError, "frame", lambda: robot.frame_jacobian(q, "elbow"))


def test_none_masked_complex_and_object_inputs_get_the_named_error(robot, state):
    """Why: mass_matrix(None) raised AttributeError; a masked array's mask was ignored."""
    q, u, tau = state
    masked = np.ma.masked_array(u, mask=np.arange(19) == 4)
    for argument, call in (("q", lambda: robot.mass_matrix(None)),
                           ("u", lambda: robot.nonlinear_effects(q, None)),
                           ("q", lambda: robot.gravity(np.ma.masked_array(q))),
                           ("u", lambda: robot.forward_dynamics(q, masked, tau)),
                           ("tau", lambda: robot.forward_dynamics(q, u, tau.astype(complex))),
                           ("q", lambda: robot.mass_matrix(q.astype(object))),
                           ("u", lambda: robot.coriolis_matrix(q, [str(x) for x in u]))):
        _raises(InvalidTypeError, argument, call)
    _raises(InvalidInputError, "coordinates['q_w']", lambda: robot.configuration({"q_w": 10**400}))
