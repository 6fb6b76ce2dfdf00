"""Bad input to the controllers and their helpers is a named error naming the argument.

Each case of bad input above the model reproduced, with the valid neighbour as the negative control: the same
call with the bad entry mended is accepted and its result checked against an independent
computation (the Riccati equation's residual, the model's own gravity torques).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

import krang
from krang_dyn.analysis.equilibrium import find_equilibrium
from krang_dyn.analysis.linearization import wheel_state_model
from krang_dyn.control.balance import BalanceController, FullStateController, Reference
from krang_dyn.control.gains import BalanceGains, wheel_lqr
from krang_dyn.control.lqr import discrete_lqr, lqr
from krang_dyn.errors import InvalidInputError, InvalidTypeError, KrangDynError

A = np.array([[0.0, 1.0], [9.81, 0.0]])  # an inverted pendulum
B = np.array([[0.0], [1.0]])
Q, R = np.eye(2), np.eye(1)


def _named(error_type, argument, call):
    with pytest.raises(error_type) as caught:
        call()
    assert caught.value.argument.startswith(argument), caught.value.argument
    return caught.value


def test_lqr_accepts_a_valid_system_and_its_gain_solves_the_riccati_equation():
    solution = lqr(A, B, Q, R)
    P = solution.cost
    residual = A.T @ P + P @ A - P @ B @ np.linalg.solve(R, B.T @ P) + Q
    assert np.abs(residual).max() < 1e-9
    sampled = discrete_lqr(A, B, Q, R, 0.01)
    Ad = scipy.linalg.expm(A * 0.01)
    assert np.abs(np.linalg.eigvals(Ad)).max() > 1.0  # the open loop is unstable, the closed one not
    assert np.abs(sampled.closed_loop_eigenvalues).max() < 1.0


@pytest.mark.parametrize("helper", ["lqr", "discrete_lqr"])
@pytest.mark.parametrize(
    ("error_type", "argument", "args"),
    [
        (InvalidTypeError, "A", (A + 0j, B, Q, R)),  # complex
        (InvalidTypeError, "B", (A, B.astype(object), Q, R)),
        (InvalidTypeError, "A", ("A", B, Q, R)),
        (InvalidTypeError, "A", (None, B, Q, R)),
        (InvalidInputError, "A", (np.zeros(2), B, Q, R)),
        (InvalidInputError, "A", (np.zeros((2, 3)), B, Q, R)),
        (InvalidInputError, "B", (A, np.zeros((3, 1)), Q, R)),
        (InvalidInputError, "A", (np.where(A > 1, np.nan, A), B, Q, R)),
        (InvalidInputError, "R", (A, B, Q, np.zeros((1, 1)))),  # singular R
        (InvalidInputError, "R", (A, B, Q, -np.eye(1))),  # a negative weight
        (InvalidInputError, "Q", (A, B, -np.eye(2), R)),
        (InvalidInputError, "Q", (A, B, np.array([[1.0, 1.0], [0.0, 1.0]]), R)),  # not symmetric
        (InvalidInputError, "Q", (A, B, np.eye(3), R)),
        (InvalidInputError, "R", (A, B, Q, [[math.inf]])),
        (InvalidInputError, "A, B", (A, np.zeros((2, 1)), Q, R)),  # unstable and not controllable
    ],
)
def test_lqr_refuses_by_name(helper, error_type, argument, args):
    call = (lambda: lqr(*args)) if helper == "lqr" else (lambda: discrete_lqr(*args, 0.01))
    _named(error_type, argument, call)


@pytest.mark.parametrize("period", [0.0, -1.0, math.nan, math.inf, "0.01", None])
def test_discrete_lqr_refuses_a_period(period):
    _named(KrangDynError, "period", lambda: discrete_lqr(A, B, Q, R, period))


@pytest.fixture(scope="module")
def krang_robot():
    return krang.load()


@pytest.fixture(scope="module")
def balance(krang_robot):
    return BalanceController(krang_robot, krang.POSES["home"])


@pytest.mark.parametrize(
    ("error_type", "argument", "kwargs"),
    [
        (InvalidInputError, "Reference.speed", {"speed": math.nan}),
        (InvalidInputError, "Reference.heading", {"heading": math.inf}),
        (InvalidInputError, "Reference.heading_rate", {"heading_rate": 1e300}),
        (InvalidInputError, "Reference.position", {"position": (1.0, 2.0, 3.0)}),
        (InvalidInputError, "Reference.position", {"position": (math.nan, 0.0)}),
        (InvalidTypeError, "Reference.position", {"position": None}),
        (InvalidTypeError, "Reference.speed", {"speed": "fast"}),
        (InvalidTypeError, "Reference.pose", {"pose": [("q_w", 0.1)]}),
        (InvalidTypeError, "Reference.pose['q_w']", {"pose": {"q_w": "up"}}),
        (InvalidInputError, "Reference.pose['q_w']", {"pose": {"q_w": math.nan}}),
    ],
)
def test_a_reference_refuses_by_name(error_type, argument, kwargs):
    _named(error_type, argument, lambda: Reference(**kwargs))


def test_a_valid_reference_keeps_its_values():
    ref = Reference(position=np.array([1.0, 2.0]), heading=1, pose={"q_w": 0.2})
    assert ref.position == (1.0, 2.0) and ref.heading == 1.0 and ref.pose == {"q_w": 0.2}


def test_the_balance_controller_refuses_its_inputs_by_name(krang_robot, balance):
    robot = krang_robot
    q, u = balance.equilibrium.q.copy(), np.zeros(robot.n_speeds)
    tau = balance(0.0, q, u)
    # negative control: at the equilibrium the joints hold the model's own gravity torques
    joints = list(robot.layout.joint_torques)
    gravity = robot.gravity(q)[list(robot.layout.joints)]
    assert np.allclose(tau[joints], gravity, atol=1e-6)
    bad_u = u.copy()
    bad_u[3] = math.nan
    _named(InvalidInputError, "u", lambda: balance(0.0, q, bad_u))
    _named(InvalidInputError, "q", lambda: balance(0.0, q[:5], u))
    _named(InvalidInputError, "pose", lambda: BalanceController(robot, {**krang.POSES["home"], "q_imu": 0.1}))
    _named(InvalidTypeError, "robot", lambda: BalanceController("krang"))
    _named(InvalidInputError, "period", lambda: BalanceController(robot, period=math.nan))
    _named(InvalidTypeError, "reference", lambda: BalanceController(robot, reference=3))


def test_the_balance_controller_names_what_its_reference_returns(krang_robot):
    robot = krang_robot
    controller = BalanceController(robot, krang.POSES["home"], reference=lambda t: 3)
    q, u = controller.equilibrium.q, np.zeros(robot.n_speeds)
    _named(InvalidTypeError, "reference(t)", lambda: controller(0.0, q, u))
    controller.reference = lambda t: Reference(pose={"q_imu": 0.1})  # the pitch is not a target
    _named(InvalidInputError, "reference(t).pose", lambda: controller(0.0, q, u))
    controller.reference = lambda t: Reference(pose={"q_w": 0.1})
    assert np.isfinite(controller(0.0, q, u)).all()


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
def test_a_non_finite_balance_output_is_named_with_its_cause(krang_robot, balance):
    robot = krang_robot
    huge = BalanceGains(np.full((2, 6), 1e99), balance.gains.joints)
    controller = BalanceController.__new__(BalanceController)
    controller.__dict__.update(balance.__dict__)
    controller.gains = huge
    controller.reference = lambda t: Reference(position=(1e99, 0.0))
    error = _named(
        InvalidInputError,
        "BalanceController output",
        lambda: controller(0.25, balance.equilibrium.q, np.zeros(robot.n_speeds)),
    )
    assert "t = 0.25" in str(error) and "wheel-state error" in str(error)


@pytest.mark.parametrize(
    ("argument", "kwargs"),
    [
        ("position_scale", {"position_scale": 0.0}),
        ("angle_scale", {"angle_scale": -0.05}),
        ("joint_bandwidth", {"joint_bandwidth": math.nan}),
        ("torque_scale", {"torque_scale": math.inf}),
        ("rate_scale", {"rate_scale": "2"}),
        ("reference", {"reference": "still"}),
    ],
)
def test_the_full_state_controller_refuses_by_name(krang_robot, argument, kwargs):
    _named(KrangDynError, argument, lambda: FullStateController(krang_robot, krang.POSES["home"], **kwargs))


@pytest.mark.parametrize("scales", [(0.0, 0.05, 0.03, 0.3, 0.5, 0.3), (0.05, -1.0, 0.03, 0.3, 0.5, 0.3), (1.0,) * 5])
def test_wheel_lqr_refuses_state_scales(krang_robot, balance, scales):
    model = wheel_state_model(krang_robot, balance.equilibrium)
    _named(InvalidInputError, "state_scales", lambda: wheel_lqr(model, state_scales=scales))
    assert wheel_lqr(model).gain.shape == (2, 6)  # negative control: the defaults design a gain


def test_find_equilibrium_refuses_by_name(krang_robot):
    _named(InvalidTypeError, "robot", lambda: find_equilibrium("krang"))
    _named(InvalidInputError, "tolerance", lambda: find_equilibrium(krang_robot, tolerance=math.nan))
    _named(InvalidInputError, "tolerance", lambda: find_equilibrium(krang_robot, tolerance=-1.0))
    _named(InvalidInputError, "coordinates['q_w']", lambda: find_equilibrium(krang_robot, {"q_w": math.nan}))


# -- the whole-body controller ---------------------------------------------------------------


class _Sensor:
    def __init__(self, reading):
        self.reading = reading

    def wrenches(self, robot, t, q, u):
        return self.reading


@pytest.fixture(scope="module")
def wbc_class():
    pytest.importorskip("proxsuite")
    from krang_dyn.control.wbc.controller import WholeBodyController

    return WholeBodyController


@pytest.mark.parametrize(
    ("error_type", "argument", "kwargs"),
    [
        (InvalidInputError, "normal_margin", {"normal_margin": -1e9}),
        (InvalidInputError, "normal_margin", {"normal_margin": math.nan}),
        (InvalidTypeError, "sensors", {"sensors": 3}),
        (InvalidTypeError, "sensors[0]", {"sensors": [object()]}),
        (InvalidInputError, "period", {"period": 0.0}),
        (InvalidInputError, "torque_limits", {"torque_limits": np.zeros(3)}),
    ],
)
def test_the_whole_body_controller_refuses_its_arguments(krang_robot, wbc_class, error_type, argument, kwargs):
    _named(error_type, argument, lambda: wbc_class(krang_robot, krang.POSES["home"], **kwargs))


@pytest.mark.parametrize(
    ("error_type", "argument", "reading"),
    [
        (InvalidInputError, "sensors[0].wrenches(...)['left_ee']", {"left_ee": np.zeros(3)}),
        (InvalidInputError, "sensors[0].wrenches(...)", {"nose": np.zeros(6)}),
        (InvalidInputError, "sensors[0].wrenches(...)['left_ee']", {"left_ee": np.full(6, math.nan)}),
        (InvalidTypeError, "sensors[0].wrenches(...)['left_ee']", {"left_ee": np.zeros(6, dtype=complex)}),
        (InvalidTypeError, "sensors[0].wrenches(...)", [("left_ee", np.zeros(6))]),
    ],
)
def test_the_whole_body_controller_names_a_bad_sensor_reading(krang_robot, wbc_class, error_type, argument, reading):
    controller = wbc_class(krang_robot, krang.POSES["home"], sensors=[_Sensor(reading)])
    q, u = controller.equilibrium.q, np.zeros(krang_robot.n_speeds)
    _named(error_type, argument, lambda: controller(0.0, q, u))


def test_a_good_sensor_reading_is_used(krang_robot, wbc_class):
    """Negative control: a sensed wrench changes the torques, a zero one gives those without sensors."""
    u = np.zeros(krang_robot.n_speeds)
    plain = wbc_class(krang_robot, krang.POSES["home"])
    q = plain.equilibrium.q
    zero = wbc_class(krang_robot, krang.POSES["home"], sensors=[_Sensor({"left_ee": np.zeros(6)})])
    pushed = wbc_class(
        krang_robot, krang.POSES["home"], sensors=[_Sensor({"left_ee": np.array([20.0, 0, 0, 0, 0, 0])})]
    )
    tau = plain(0.0, q, u)
    assert np.allclose(zero(0.0, q, u), tau, atol=1e-6)
    assert not np.allclose(pushed(0.0, q, u), tau, atol=1e-3)


def test_an_answer_that_does_not_solve_the_riccati_equation_is_refused():
    """The residual check behind lqr and discrete_lqr: round-off passes, a residual of 3 % of P does not."""
    import numpy as np

    from krang_dyn.control.lqr import _check_riccati
    from krang_dyn.errors import InvalidInputError

    P, Q = np.eye(2), np.eye(2)
    _check_riccati(np.full((2, 2), 1e-12), P, Q)
    with pytest.raises(InvalidInputError, match="Riccati residual"):
        _check_riccati(np.full((2, 2), 0.03), P, Q)
