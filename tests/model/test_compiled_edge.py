"""The compiled edge (``krang_dyn.model._edge``): what it accepts, it evaluates as the core does;
everything else it refuses, and the Python path converts or raises the named error.

The edge is only a shortcut, so three things can go wrong with it, and each has a test here:
it accepts an argument the Python path would refuse or convert (the refusals below, and a
deliberately lax edge that they catch); its numbers differ from the core's (compared with the
core on arguments checked in Python); or it refuses good arguments, so that the shortcut is
dead and every other test passes through Python alone (the acceptance test).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import krang
from krang_dyn.checks import MAGNITUDE_LIMIT
from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.model import _edge
from krang_dyn.model.core import unit_norm_pairs
from krang_dyn.model.rolling_base import NORMALIZATION_TOLERANCE
from tests.conftest import random_state

WORLD = pin.LOCAL_WORLD_ALIGNED


@pytest.fixture(scope="module")
def state(robot):
    rng = np.random.default_rng(7)
    q, u = random_state(robot, rng)
    return q, u, rng.normal(size=robot.n_torques)


def edge_tests(robot, tolerance=NORMALIZATION_TOLERANCE):
    """The keywords of an edge with the tests of ``robot``'s model alone (no evaluation)."""
    return dict(
        nq=robot.model.nq,
        n_speeds=robot.n_speeds,
        n_torques=robot.n_torques,
        pairs=robot._angle_pairs.ravel(),
        tolerance=tolerance,
    )


def _calls(robot, edge, q, u, tau):
    """Each edge method at (q, u, tau) beside the core on the same arguments checked in Python."""
    core, frame = robot.core, robot.model.getFrameId(robot.end_effector_frames["left"])
    checked_q = robot.check_configuration(q)
    return {
        "forward_dynamics": (
            lambda: edge.forward_dynamics(q, u, tau),
            lambda: core.forward_dynamics(checked_q, u, robot.input_matrix(robot.configuration()) @ tau),
        ),
        "mass_matrix": (lambda: edge.mass_matrix(q), lambda: core.mass_matrix(checked_q)),
        "gravity": (lambda: edge.gravity(q), lambda: core.gravity(checked_q)),
        "nonlinear_effects": (lambda: edge.nonlinear_effects(q, u), lambda: core.nonlinear_effects(checked_q, u)),
        "frame_jacobian": (
            lambda: edge.frame_jacobian(q, frame, WORLD),
            lambda: core.frame_jacobian(checked_q, frame, WORLD),
        ),
    }


# -- accepted: the core's numbers -------------------------------------------------------


def test_krang_has_a_compiled_edge_that_accepts_good_arguments(robot, state):
    assert isinstance(robot._edge, _edge.Edge)
    q, u, tau = state
    assert robot._edge.is_configuration(q) and robot._edge.is_state(q, u)
    for name, (ours, _) in _calls(robot, robot._edge, q, u, tau).items():
        assert ours() is not None, name


def test_accepted_arguments_give_the_cores_numbers(robot):
    rng = np.random.default_rng(8)
    for _ in range(50):
        q, u = random_state(robot, rng, speed=2.0)
        tau = rng.normal(scale=5.0, size=robot.n_torques)
        for name, (ours, core) in _calls(robot, robot._edge, q, u, tau).items():
            # B tau is summed in another order than numpy's: round-off on forward dynamics only
            np.testing.assert_allclose(
                ours(), core(), rtol=0, atol=1e-12 if name == "forward_dynamics" else 0, err_msg=name
            )


def test_the_cores_forward_dynamics_gives_the_same_numbers_on_either_path(robot):
    """The core sets up its ABA in C for plain arrays and in Python for the rest (a strided view)."""
    core, rng = robot.core, np.random.default_rng(9)
    for _ in range(20):
        q, u = random_state(robot, rng, speed=2.0)
        forces = rng.normal(size=robot.n_speeds)
        assert core.edge.accelerations(q, u, forces) is not None
        strided = np.repeat(q, 2)[::2]
        assert core.edge.accelerations(strided, u, forces) is None
        np.testing.assert_array_equal(core.forward_dynamics(q, u, forces), core.forward_dynamics(strided, u, forces))


def test_results_are_fresh_arrays_of_their_own(robot, state):
    q, u, tau = state
    first, second = robot._edge.forward_dynamics(q, u, tau), robot._edge.forward_dynamics(q, u, tau)
    assert first is not second and not np.shares_memory(first, second)
    assert not np.shares_memory(robot._edge.mass_matrix(q), robot._edge.mass_matrix(q))


def test_the_turning_term_is_written_for_every_call(robot, state):
    """Gravity after a turning call has no turning term: the edge writes g_y on each call."""
    q, u, tau = state
    turning = u.copy()
    turning[:2] = (1.5, -2.0)
    robot._edge.nonlinear_effects(q, turning)
    np.testing.assert_array_equal(robot._edge.gravity(q), robot.core.gravity(robot.check_configuration(q)))
    np.testing.assert_array_equal(robot._edge.nonlinear_effects(q, u), robot.core.nonlinear_effects(q, u))


# -- refused: the Python path decides ------------------------------------------------------


def _spoilt(robot, q):
    """Configurations the edge must refuse, each with what the Python path does with it."""
    n = robot.model.nq
    big_endian = q.astype(">f8")
    strided = np.repeat(q, 2)[::2]
    scaled = q.copy()
    scaled[2:4] *= 1.01  # the heading's (cos, sin): not unit norm
    return {
        "a list": (list(q), "same"),
        "float32": (q.astype(np.float32), "close"),
        "int": (np.zeros(n, dtype=int), InvalidInputError),  # (cos, sin) = (0, 0)
        "big-endian": (big_endian, "same"),
        "strided": (strided, "same"),
        "a subclass": (q.view(type("Sub", (np.ndarray,), {})), "same"),
        "one too many": (np.append(q, 0.0), InvalidInputError),
        "one too few": (q[:-1].copy(), InvalidInputError),
        "a row": (q[None, :].copy(), InvalidInputError),
        "not normalized": (scaled, InvalidInputError),
        "None": (None, InvalidTypeError),
    }


def test_what_the_edge_refuses_the_python_path_converts_or_raises(robot, state):
    q, u, tau = state
    expected = robot.mass_matrix(q)
    for label, (bad, outcome) in _spoilt(robot, q).items():
        assert robot._edge.mass_matrix(bad) is None, label
        assert not robot._edge.is_configuration(bad), label
        if isinstance(outcome, type):
            with pytest.raises(outcome):
                robot.mass_matrix(bad)
        else:
            np.testing.assert_allclose(
                robot.mass_matrix(bad),
                expected,
                rtol=1e-6 if outcome == "close" else 1e-15,
                atol=1e-6 if outcome == "close" else 0,
                err_msg=label,
            )


@pytest.mark.parametrize("argument", ["q", "u", "tau"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, np.nextafter(MAGNITUDE_LIMIT, np.inf), -1e300])
def test_a_non_finite_or_too_large_entry_anywhere_is_refused(robot, state, argument, bad):
    q, u, tau = state
    arguments = {"q": q, "u": u, "tau": tau}
    for index in range(len(arguments[argument])):
        spoilt = dict(arguments)
        spoilt[argument] = arguments[argument].copy()
        spoilt[argument][index] = bad
        assert robot._edge.forward_dynamics(spoilt["q"], spoilt["u"], spoilt["tau"]) is None, index
        if argument != "tau":
            assert not robot._edge.is_state(spoilt["q"], spoilt["u"]), index


def test_the_edge_holds_the_magnitude_limit_of_the_python_checks(robot, state):
    """At the limit the edge evaluates, as the core does; one step beyond it refuses, as the checks do."""
    q, u, tau = state
    at = np.where(np.arange(len(u)) == 4, MAGNITUDE_LIMIT, u)
    assert robot._edge.is_state(q, at) and robot._edge.is_input(q, u, np.full(len(tau), -MAGNITUDE_LIMIT))
    np.testing.assert_array_equal(robot._edge.nonlinear_effects(q, at), robot.core.nonlinear_effects(q, at))
    beyond = np.where(np.arange(len(u)) == 4, np.nextafter(MAGNITUDE_LIMIT, np.inf), u)
    assert not robot._edge.is_state(q, beyond) and robot._edge.nonlinear_effects(q, beyond) is None
    with pytest.raises(InvalidInputError) as caught:
        robot.nonlinear_effects(q, beyond)
    assert caught.value.argument == "u"


NOT_FLOAT64 = [
    np.bool_,
    np.complex128,
    "timedelta64[s]",
    "datetime64[s]",
    object,
    np.int64,
    np.uint8,
    np.float16,
    np.float32,
    np.longdouble,
]


@pytest.mark.parametrize("dtype", NOT_FLOAT64, ids=str)
def test_the_edge_takes_float64_alone(robot, state, dtype):
    """Every other dtype goes to the Python path, which converts the real ones and names the rest."""
    q, u, tau = state
    for bad_q, bad_u, bad_tau in (
        (q.astype(dtype), u, tau),
        (q, (u * 10).astype(dtype), tau),
        (q, u, (tau * 10).astype(dtype)),
    ):
        assert robot._edge.forward_dynamics(bad_q, bad_u, bad_tau) is None
        assert not robot._edge.is_input(bad_q, bad_u, bad_tau)
    assert robot._edge.mass_matrix(q.astype(dtype)) is None and robot._edge.gravity(q.astype(dtype)) is None
    spoilt = (u * 10).astype(dtype)
    if np.dtype(dtype).kind in "iuf":
        np.testing.assert_allclose(
            robot.nonlinear_effects(q, spoilt), robot.nonlinear_effects(q, spoilt.astype(float)), rtol=1e-15, atol=0
        )
    else:
        with pytest.raises(InvalidTypeError) as caught:
            robot.nonlinear_effects(q, spoilt)
        assert caught.value.argument == "u"


def test_wrong_speed_and_torque_vectors_are_refused(robot, state):
    q, u, tau = state
    for bad in (u[:-1].copy(), np.append(u, 0.0), u.astype(np.float32), list(u), np.repeat(u, 2)[::2]):
        assert robot._edge.forward_dynamics(q, bad, tau) is None
        assert robot._edge.nonlinear_effects(q, bad) is None
        assert not robot._edge.is_state(q, bad)
    for bad in (tau[:-1].copy(), tau.astype(int), tau.reshape(1, -1)):
        assert robot._edge.forward_dynamics(q, u, bad) is None
        assert not robot._edge.is_input(q, u, bad)
    assert robot._edge.is_input(q, u, tau)
    with pytest.raises(InvalidInputError) as caught:
        robot.check_arguments(q, u, tau[:-1].copy())
    assert caught.value.argument == "tau"


def test_frames_the_edge_cannot_take_are_refused(robot, state):
    q = state[0]
    edge, model = robot._edge, robot.model
    wheel = model.getFrameId("wheel_left")
    for frame in (wheel, -1, len(model.frames), 2**70, np.int64(3), 3.0):
        assert edge.frame_jacobian(q, frame, WORLD) is None, frame
    # what it refuses, the Python path still evaluates: a wheel's frame is J S, not a take
    np.testing.assert_allclose(
        robot.frame_jacobian(q, "wheel_left"),
        pin.computeFrameJacobian(model, model.createData(), q, wheel, WORLD) @ robot.speed_map(robot.configuration()),
        atol=1e-14,
    )


def _at_the_tolerance(q, rng, count=20000):
    """Copies of ``q`` whose heading (cos, sin) has a norm within a few 1e-15 of 1 +- the tolerance."""
    for _ in range(count):
        angle = rng.uniform(-np.pi, np.pi)
        norm = 1.0 + rng.choice([-1.0, 1.0]) * NORMALIZATION_TOLERANCE * (1.0 + rng.uniform(-5e-9, 5e-9))
        spoilt = q.copy()
        spoilt[2:4] = norm * np.cos(angle), norm * np.sin(angle)
        yield spoilt


def test_at_the_tolerance_the_edge_accepts_only_what_pinocchio_accepts(robot, state):
    rng = np.random.default_rng(5)
    for q in _at_the_tolerance(state[0], rng):
        if robot._edge.is_configuration(q):
            assert pin.isNormalized(robot.model, q, NORMALIZATION_TOLERANCE), q[2:4]


def test_the_tolerance_test_can_fail():
    """A norm within the tolerance, as a rule, is not Pinocchio's to the last bit: at the boundary
    it accepts configurations Pinocchio refuses, which the test above would report."""
    robot = krang.load()
    q = robot.configuration()
    rng = np.random.default_rng(5)
    tolerance = NORMALIZATION_TOLERANCE
    assert any(
        abs(np.hypot(*spoilt[2:4]) - 1.0) < tolerance and not pin.isNormalized(robot.model, spoilt, tolerance)
        for spoilt in _at_the_tolerance(q, rng)
    )


def test_a_lax_edge_is_caught(robot, state):
    """The refusal tests can fail: an edge with a tolerance of 0.5 accepts a q that Pinocchio refuses."""
    lax = _edge.Edge(**edge_tests(robot, tolerance=0.5))
    scaled, _ = _spoilt(robot, state[0])["not normalized"]
    assert lax.is_configuration(scaled) and not pin.isNormalized(robot.model, scaled, NORMALIZATION_TOLERANCE)


def test_the_pairs_are_what_pinocchio_normalizes():
    """On a planar root with an unbounded and a bounded revolute joint, the pairs' test is
    Pinocchio's; a quaternion (spherical joint) has no pairs, so no compiled edge."""
    model = pin.Model()
    root = model.addJoint(0, pin.JointModelPlanar(), pin.SE3.Identity(), "root")
    spin = model.addJoint(root, pin.JointModelRUBZ(), pin.SE3.Identity(), "spin")
    model.addJoint(spin, pin.JointModelRY(), pin.SE3.Identity(), "bend")
    pairs = unit_norm_pairs(model)
    np.testing.assert_array_equal(pairs, [[2, 3], [4, 5]])
    edge = _edge.Edge(nq=model.nq, n_speeds=3, n_torques=0, pairs=pairs.ravel(), tolerance=NORMALIZATION_TOLERANCE)
    rng = np.random.default_rng(2)
    for _ in range(2000):
        q = rng.normal(size=model.nq)
        for c, s in pairs:  # norms within a few tolerances of 1
            q[[c, s]] *= (1.0 + rng.uniform(-3, 3) * NORMALIZATION_TOLERANCE) / np.hypot(q[c], q[s])
        if edge.is_configuration(q):
            assert pin.isNormalized(model, q, NORMALIZATION_TOLERANCE)
    model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    assert unit_norm_pairs(model) is None


# -- robots without one ------------------------------------------------------------------


def test_a_projection_robot_tests_in_c_and_evaluates_in_python(state):
    """A robot on the projection path has an edge of tests alone: it refuses every evaluation."""
    robot = krang.load()
    robot.model.inertias[robot.wheel_joint_ids[0]].lever = np.array([0.0, 0.0, 0.01])  # wheel CoM off the axle
    robot.rebuild()
    assert robot.evaluation == "projection" and isinstance(robot._edge, _edge.Edge)
    q, u, tau = state
    assert robot._edge.is_configuration(q) and robot._edge.is_state(q, u)
    assert all(call() is None for call, _ in _calls(robot, robot._edge, q, u, tau).values())
    S = robot.speed_map(robot.configuration())
    np.testing.assert_allclose(
        robot.mass_matrix(q), S.T @ pin.crba(robot.model, robot.model.createData(), q) @ S, atol=1e-12
    )
    with pytest.raises(InvalidInputError):
        robot.forward_dynamics(q, u, tau[:-1])


def test_an_edge_that_is_not_initialized_refuses_everything(robot, state):
    q, u, tau = state
    blank = _edge.Edge.__new__(_edge.Edge)
    assert blank.forward_dynamics(q, u, tau) is None and blank.mass_matrix(np.empty(0)) is None
    assert not blank.is_configuration(np.empty(0)) and not blank.is_input(q, u, tau)


def test_a_failed_reinit_leaves_an_edge_that_refuses_everything(robot, state):
    q, u, tau = state
    edge = robot.core._build_edge()  # a new one: the robot keeps its own
    assert edge.mass_matrix(q) is not None
    with pytest.raises(ValueError, match="tree_q"):
        edge.__init__(
            **edge_tests(robot),
            local=robot.core._local,
            factory=lambda: None,
            model=robot.model,
            functions=(pin.aba,) * 6,
            convention=pin.Convention.WORLD,
            tree_q=np.array([10**6]),
            input_matrix=robot.input_matrix(robot.configuration()),
            speed_columns=np.arange(robot.n_speeds),
            on_wheels=np.zeros(robot.model.nframes, dtype=bool),
            gravity_y=0.0,
        )
    assert edge.mass_matrix(q) is None and not edge.is_configuration(q)


def test_a_reinit_with_unparsable_arguments_refuses_everything(robot, state):
    q = state[0]
    edge = robot.core._build_edge()
    with pytest.raises(TypeError):
        edge.__init__("not a size")
    assert edge.mass_matrix(q) is None and not edge.is_configuration(q)


def test_the_frames_the_edge_may_take_are_the_models(robot):
    """on_wheels must have one entry per frame: it bounds the frame ids given to Pinocchio."""
    core = robot.core
    with pytest.raises(ValueError, match="nframes"):
        _edge.Edge(
            **edge_tests(robot),
            local=core._local,
            factory=lambda: None,
            model=robot.model,
            functions=(pin.aba,) * 6,
            convention=pin.Convention.WORLD,
            tree_q=np.arange(robot.model.nq)[core._tree_q],
            input_matrix=robot.input_matrix(robot.configuration()),
            speed_columns=core._speed_columns,
            on_wheels=np.zeros(robot.model.nframes + 5, dtype=bool),
            gravity_y=0.0,
        )


def test_a_dropped_robot_is_freed_without_the_cycle_collector():
    """The edge holds no reference back to its core: reference counting alone frees a robot."""
    import gc
    import weakref

    robot = krang.load()
    robot.mass_matrix(robot.configuration())  # a workspace made through the edge's factory
    core = weakref.ref(robot.core)
    gc.disable()
    try:
        del robot
        assert core() is None
    finally:
        gc.enable()


def test_a_factory_of_the_wrong_objects_is_an_error_not_a_write_out_of_bounds(robot, state):
    import threading

    q = state[0]
    core = robot.core
    edge = _edge.Edge(
        **edge_tests(robot),
        local=threading.local(),
        factory=lambda: (None, None, np.zeros(1), np.zeros(3), None),
        model=robot.model,
        functions=(
            pin.aba,
            pin.crba,
            pin.nonLinearEffects,
            pin.computeGeneralizedGravity,
            pin.computeFrameJacobian,
            pin.computeABADerivatives,
        ),
        convention=pin.Convention.WORLD,
        tree_q=np.arange(robot.model.nq)[core._tree_q],
        input_matrix=robot.input_matrix(robot.configuration()),
        speed_columns=core._speed_columns,
        on_wheels=np.zeros(len(robot.model.frames), dtype=bool),
        gravity_y=0.0,
    )
    with pytest.raises(RuntimeError, match="factory"):
        edge.mass_matrix(q)


def test_an_edge_without_a_factory_needs_nothing_else_and_refuses_evaluation(robot, state):
    q, u, tau = state
    tests_only = _edge.Edge(
        **edge_tests(robot),
    )
    assert tests_only.is_state(q, u) and tests_only.forward_dynamics(q, u, tau) is None
    with pytest.raises(ValueError):  # half an evaluation is a programming error
        _edge.Edge(
            **edge_tests(robot),
            factory=lambda: (),
        )


ORDER_CASES = [  # (call, the argument the error names): the first bad one in each method's order
    (lambda robot, q: robot.frame_jacobian(None, "no such frame"), "q"),
    (lambda robot, q: robot.frame_jacobian(q, "no such frame", reference="sideways"), "reference"),
    (lambda robot, q: robot.frame_jacobian(q, "no such frame"), "frame"),
    (lambda robot, q: robot.ee_jacobian(None, "middle"), "side"),
    (lambda robot, q: robot.ee_jacobian(None, "left", reference="sideways"), "q"),
    (lambda robot, q: robot.ee_jacobian(q, "left", reference="sideways"), "reference"),
]


@pytest.mark.parametrize("call, argument", ORDER_CASES)
def test_the_jacobians_check_in_their_order_when_the_edge_refuses(robot, state, call, argument):
    """ee_jacobian: side, then q, then reference; frame_jacobian: q, then reference, then frame."""
    with pytest.raises((InvalidInputError, InvalidTypeError)) as caught:
        call(robot, state[0])
    assert caught.value.argument == argument


def test_frame_jacobian_through_the_edge_is_the_cores(robot, state):
    q = state[0]
    np.testing.assert_array_equal(
        robot.frame_jacobian(q, "torso"), robot.core.frame_jacobian(q, robot.frame_id("torso"))
    )


# -- a knot's state derivatives written in place ----------------------------------------


def _python_state_derivatives(robot, q, u, forces):
    """The core's Python path: ``(f_x, f_tau)`` of :meth:`forward_dynamics_state_derivatives` and ``A^{-1} B``."""
    f_x, a_inverse = robot.core.forward_dynamics_state_derivatives(q, u, forces)
    return f_x, a_inverse @ robot.core.B


def test_state_derivatives_into_writes_the_cores_numbers_and_leaves_the_base_columns(robot):
    """Against the core's Python path, at states with a turning term; the first two columns keep what they held."""
    rng = np.random.default_rng(21)
    n, m = robot.n_speeds, robot.n_torques
    previous = None
    for _ in range(4):
        q, u = random_state(robot, rng)
        forces = rng.normal(size=n)
        assert u[0] * u[1] != 0.0  # the turning term's columns are exercised
        f_x = np.full((n, 2 * n), 7.0, order="F")  # Fortran order, as Crocoddyl's data hands them out
        f_tau = np.full((n, m), 7.0, order="F")
        assert robot._edge.state_derivatives_into(q, u, forces, f_x, f_tau) is True
        expected_x, expected_tau = _python_state_derivatives(robot, q, u, forces)
        np.testing.assert_array_equal(f_x[:, :2], 7.0)
        scale = np.abs(expected_x).max()
        np.testing.assert_allclose(f_x[:, 2:], expected_x[:, 2:], rtol=1e-12, atol=1e-12 * scale)
        np.testing.assert_allclose(f_tau, expected_tau, rtol=1e-12, atol=1e-12 * np.abs(expected_tau).max())
        if previous is not None:  # negative control: another state's numbers are not these
            assert np.abs(previous - f_x[:, 2:]).max() > 1e-6 * scale
        previous = f_x[:, 2:].copy()


def test_the_core_writes_the_same_numbers_when_the_edge_refuses(robot):
    """A strided q is refused by the edge: the core's Python path writes the knot's arrays instead."""
    rng = np.random.default_rng(22)
    n, m = robot.n_speeds, robot.n_torques
    q, u = random_state(robot, rng)
    forces = rng.normal(size=n)
    strided = np.repeat(q, 2)[::2]
    assert robot._edge.state_derivatives_into(strided, u, forces, np.zeros((n, 2 * n)), np.zeros((n, m))) is None
    outputs = {}
    for label, q_ in (("edge", q), ("python", strided)):
        f_x, f_tau = np.zeros((n, 2 * n)), np.zeros((n, m))
        robot.core.forward_dynamics_state_derivatives_into(q_, u, forces, f_x, f_tau)
        outputs[label] = f_x, f_tau
    expected_x, expected_tau = _python_state_derivatives(robot, q, u, forces)
    for f_x, f_tau in outputs.values():
        np.testing.assert_allclose(f_x, expected_x, rtol=1e-12, atol=1e-12 * np.abs(expected_x).max())
        np.testing.assert_allclose(f_tau, expected_tau, rtol=1e-12, atol=1e-12 * np.abs(expected_tau).max())


@pytest.mark.parametrize(
    "bad",
    ["f_x read-only", "f_x float32", "f_x wrong shape", "f_tau wrong shape", "forces wrong size", "u strided"],
)
def test_state_derivatives_into_refuses_what_it_cannot_write_and_writes_nothing(robot, bad):
    rng = np.random.default_rng(23)
    n, m = robot.n_speeds, robot.n_torques
    q, u = random_state(robot, rng)
    forces = rng.normal(size=n)
    f_x, f_tau = np.zeros((n, 2 * n)), np.zeros((n, m))
    if bad == "f_x read-only":
        f_x.flags.writeable = False
    elif bad == "f_x float32":
        f_x = f_x.astype(np.float32)
    elif bad == "f_x wrong shape":
        f_x = np.zeros((n, 2 * n + 1))
    elif bad == "f_tau wrong shape":
        f_tau = np.zeros((n, m + 1))
    elif bad == "forces wrong size":
        forces = rng.normal(size=n + 1)
    else:
        u = np.repeat(u, 2)[::2]
    assert robot._edge.state_derivatives_into(q, u, forces, f_x, f_tau) is None
    assert not f_x.any() and not f_tau.any()
    # negative control: the same call with good arguments writes
    good_x, good_tau = np.zeros((n, 2 * n)), np.zeros((n, m))
    q_good, u_good = random_state(robot, rng)
    assert robot._edge.state_derivatives_into(q_good, u_good, rng.normal(size=n), good_x, good_tau) is True
    assert good_x.any() and good_tau.any()


# -- the simulator's RK4 step ----------------------------------------------------------------


def _rk4_dynamics(robot, rng):
    """A plain simulation's dynamics at a random state under random held torques, and its first stage."""
    from krang_dyn.sim.integrators import Dynamics

    dynamics = Dynamics(robot)
    q, u = random_state(robot, rng, 0.5)
    dynamics.set_torques(rng.uniform(-5, 5, robot.n_torques))
    return dynamics, q, u, dynamics(0.0, q, u)


def test_the_rk4_step_in_c_is_the_python_steps(robot):
    """At random states the compiled step gives the Python step's q, u and work to 1e-12 (round-off:
    its sums run in their own order); the Python step is what the stepping tests hold to a plain loop."""
    from krang_dyn.sim.integrators import plain_rk4_step

    rng = np.random.default_rng(41)
    for dt in (1e-3, 2e-3):
        dynamics, q, u, first = _rk4_dynamics(robot, rng)
        compiled = dynamics.core.edge.rk4_step(
            q, u, dynamics.input_forces, dt, first.udot, first.velocity, dynamics.rk4_context
        )
        assert compiled is not None
        context, dynamics.rk4_context = dynamics.rk4_context, ()  # refused: the Python step
        python = plain_rk4_step(dynamics, q, u, dt, first)
        dynamics.rk4_context = context
        np.testing.assert_allclose(compiled[0], python[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(compiled[1], python[1], rtol=0, atol=1e-12 * max(1.0, np.abs(python[1]).max()))
        assert compiled[2] == pytest.approx(python[2], rel=1e-12, abs=1e-15)
        # negative control: a chart factor left out (second order on the manifold) is told apart
        flat = (*context[:3], lambda root, a, b, arg: np.eye(root.nv), *context[4:])
        spoilt = dynamics.core.edge.rk4_step(q, u, dynamics.input_forces, dt, first.udot, first.velocity, flat)
        assert np.abs(spoilt[0] - python[0]).max() > 1e-12


def test_the_rk4_step_refuses_what_it_cannot_read(robot):
    """A context of the wrong size or a strided array: None (the Python step runs), nothing raised."""
    rng = np.random.default_rng(42)
    dynamics, q, u, first = _rk4_dynamics(robot, rng)
    edge, forces, context = dynamics.core.edge, dynamics.input_forces, dynamics.rk4_context
    assert edge.rk4_step(q, u, forces, 1e-3, first.udot, first.velocity, context[:-1]) is None
    strided = np.repeat(q, 2)[::2]
    assert edge.rk4_step(strided, u, forces, 1e-3, first.udot, first.velocity, context) is None
    S_strided = np.asfortranarray(context[5])
    bad = (*context[:5], S_strided, *context[6:])
    assert edge.rk4_step(q, u, forces, 1e-3, first.udot, first.velocity, bad) is None
    assert edge.rk4_step(q, u[:-1], forces, 1e-3, first.udot, first.velocity, context) is None


def test_an_rk4_step_whose_edge_is_re_initialized_midway_returns_none(robot):
    """The context's functions may run Python: one that re-initializes the edge (an edge of tests
    alone, no speed model) during the second stage makes the step return None, not read freed fields."""
    rng = np.random.default_rng(43)
    dynamics, q, u, first = _rk4_dynamics(robot, rng)
    edge = robot.core._build_edge()  # a new one: the robot keeps its own
    calls = []

    def integrate(model, q, dq):
        calls.append(1)
        if len(calls) == 2:
            edge.__init__(
                **edge_tests(robot),
            )
        return pin.integrate(model, q, dq)

    context = (dynamics.rk4_context[0], dynamics.rk4_context[1], integrate, *dynamics.rk4_context[3:])
    assert edge.rk4_step(q, u, dynamics.input_forces, 1e-3, first.udot, first.velocity, context) is None
    assert len(calls) == 2
    assert edge.rk4_step(q, u, dynamics.input_forces, 1e-3, first.udot, first.velocity, dynamics.rk4_context) is None
