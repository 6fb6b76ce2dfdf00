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
    assert (
        _raises(InvalidInputError, "tau", lambda: robot.forward_dynamics(q, u, np.zeros(19))).expected == "shape (18,)"
    )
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
    for name, call in (
        ("q", lambda: robot.mass_matrix(np.where(np.arange(26) == 7, bad, q))),
        ("u", lambda: robot.coriolis_matrix(q, np.where(np.arange(19) == 3, bad, u))),
        ("tau", lambda: robot.forward_dynamics(q, u, np.where(np.arange(18) == 0, bad, tau))),
        ("coordinates['q_w']", lambda: robot.configuration({"q_w": bad})),
        ("dt", lambda: robot.integrate(q, u, bad)),
    ):
        error = _raises(InvalidInputError, name, call)
        assert "finite" in error.expected


def test_wrong_types_are_refused(robot, state):
    q, u, tau = state
    _raises(InvalidTypeError, "q", lambda: robot.gravity("home"))
    assert _raises(InvalidTypeError, "u", lambda: robot.nonlinear_effects(q, np.array(["a"] * 19))).got.startswith(
        "dtype"
    )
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
    for argument, call in (
        ("q", lambda: robot.mass_matrix(None)),
        ("u", lambda: robot.nonlinear_effects(q, None)),
        ("q", lambda: robot.gravity(np.ma.masked_array(q))),
        ("u", lambda: robot.forward_dynamics(q, masked, tau)),
        ("tau", lambda: robot.forward_dynamics(q, u, tau.astype(complex))),
        ("q", lambda: robot.mass_matrix(q.astype(object))),
        ("u", lambda: robot.coriolis_matrix(q, [str(x) for x in u])),
    ):
        _raises(InvalidTypeError, argument, call)
    _raises(InvalidInputError, "coordinates['q_w']", lambda: robot.configuration({"q_w": 10**400}))


# Arrays of what numpy counts as numbers but that are none (numpy files timedelta64 under its
# integers, so a dtype test on np.integer let durations through as counts of seconds).
NOT_REAL = {
    "bool": np.bool_,
    "complex": np.complex128,
    "timedelta": "timedelta64[s]",
    "datetime": "datetime64[s]",
    "object": object,
    "text": "U3",
    "bytes": "S3",
    "record": [("a", float)],
}


@pytest.mark.parametrize("dtype", list(NOT_REAL))
def test_arrays_that_are_not_real_numbers_are_refused_by_name(robot, state, dtype):
    q, u, tau = state
    spoilt = np.arange(19).astype(NOT_REAL[dtype]) if dtype != "record" else np.zeros(19, dtype=NOT_REAL[dtype])
    for argument, call in (
        ("u", lambda: robot.forward_dynamics(q, spoilt, tau)),
        ("u", lambda: robot.nonlinear_effects(q, spoilt)),
        ("udot", lambda: robot.inverse_dynamics(q, u, spoilt)),
        ("u", lambda: robot.integrate(q, spoilt, 1e-3)),
        ("u", lambda: robot.forward_dynamics_batch(q[None], spoilt[None], tau[None])),
    ):
        error = _raises(InvalidTypeError, argument, call)
        assert str(np.dtype(NOT_REAL[dtype])) in str(error.got)


@pytest.mark.parametrize("dtype", [np.int8, np.int64, np.uint8, np.uint64, np.float16, np.float32, np.longdouble])
def test_arrays_of_real_numbers_of_any_width_are_taken_as_their_values(robot, state, dtype):
    """Negative control of the refusal above: a real dtype is converted, the same numbers out."""
    q, u, tau = state
    u = np.arange(19) % 3
    assert np.array_equal(robot.forward_dynamics(q, u.astype(dtype), tau), robot.forward_dynamics(q, u * 1.0, tau))


def test_scalars_that_are_not_real_numbers_are_refused_by_name(robot, state):
    q, u, _ = state
    for bad in (np.timedelta64(1, "s"), np.datetime64(1, "s"), True, np.bool_(False), 1j, np.complex64(1)):
        _raises(InvalidTypeError, "dt", lambda: robot.integrate(q, u, bad))
        _raises(InvalidTypeError, "coordinates['q_w']", lambda: robot.configuration({"q_w": bad}))


# checks.vector's one-dot fast test overflows for entries beyond 1.3e154 (numpy warns), then names the entry
@pytest.mark.filterwarnings("ignore:overflow encountered in dot:RuntimeWarning")
def test_magnitudes_whose_dynamics_would_overflow_are_refused_by_name(robot, state):
    """At 1e154 the velocity products (C u) overflow to inf, then NaN; the limit, 1e100, leaves
    a margin of 1e108 for the masses and lengths.  At the limit every output is finite, beyond it
    every argument is refused by name."""
    from krang_dyn.checks import MAGNITUDE_LIMIT

    q, u, tau = state
    beyond = np.nextafter(MAGNITUDE_LIMIT, np.inf)
    for sign in (1.0, -1.0):
        at = np.full(19, sign * MAGNITUDE_LIMIT)  # every entry at the limit: the largest products there are
        outputs = [
            robot.forward_dynamics(q, at, np.full(18, sign * MAGNITUDE_LIMIT)),
            robot.nonlinear_effects(q, at),
            robot.coriolis_matrix(q, at),
            robot.inverse_dynamics(q, at, at).generalized_forces,
            robot.integrate(q, at, 1e-3),
        ]
        assert all(np.isfinite(out).all() for out in outputs)
        far = np.where(np.arange(19) == 5, sign * beyond, u)
        for argument, call in (
            ("u", lambda: robot.forward_dynamics(q, far, tau)),
            ("tau", lambda: robot.forward_dynamics(q, u, np.where(np.arange(18) == 2, sign * 1e150, tau))),
            ("q", lambda: robot.mass_matrix(np.where(np.arange(26) == 0, sign * 1e200, q))),
            ("udot", lambda: robot.inverse_dynamics(q, u, far)),
            ("u", lambda: robot.forward_dynamics_batch(q[None], far[None], tau[None])),
            ("wrenches['left']", lambda: robot.wrench_forces(q, {"left": np.full(6, sign * 1e101)})),
            ("dt", lambda: robot.integrate(q, u, sign * 1e300)),
            ("coordinates['x0']", lambda: robot.configuration({"x0": sign * 1e150})),
        ):
            error = _raises(InvalidInputError, argument, call)
            assert "magnitude" in error.expected
    # negative control: the same overflow reached without the check gives inf or NaN
    with np.errstate(all="ignore"):
        unchecked = robot.core.nonlinear_effects(q, np.full(19, 1e155))
    assert not np.isfinite(unchecked).all()
