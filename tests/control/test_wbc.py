"""The whole-body QP controller: its model of the world checked against the simulator's, and
its goals checked on simulated states (Pinocchio forward kinematics on the plant)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import scipy.signal

import krang
from krang_dyn.analysis.ground_reactions import ground_reactions
from krang_dyn.analysis.linearization import wheel_state_model
from krang_dyn.errors import InfeasibleControlError, InvalidInputError
from krang_dyn.sim.simulate import simulate
from krang_dyn.control.wbc.controller import WholeBodyController

HOME = krang.POSES["home"]


@pytest.fixture(scope="module")
def wbc(robot):
    return WholeBodyController(robot, posture=HOME)


def _hand(robot, q, frame="left_ee"):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.model.getFrameId(frame)].translation.copy()


def test_qp_prediction_is_what_the_dynamics_and_the_ground_do(robot):
    """The QP's udot and normal forces, from its own affine model, equal the simulator's
    forward dynamics and ground reactions under the torques it returns (moving, reaching)."""
    controller = WholeBodyController(robot, posture=HOME)
    rng = np.random.default_rng(0)
    q = controller.equilibrium.q
    u = 0.3 * rng.standard_normal(robot.n_speeds)
    controller.reach("left_ee", _hand(robot, q) + [0.2, 0.0, 0.1])
    for k in range(3):
        tau = controller(k * 1e-3, q, u)
        udot = robot.forward_dynamics(q, u, tau)
        np.testing.assert_allclose(controller.last.udot, udot, atol=1e-6 * (1 + np.abs(udot).max()))
        reactions = ground_reactions(robot, q, u, udot, tau)
        np.testing.assert_allclose(controller.last.normal, reactions.normal, rtol=1e-6, atol=1e-6)


def test_discrete_balance_gain_stabilizes_the_sampled_wheel_model(robot, wbc):
    model = wheel_state_model(robot, wbc.equilibrium)
    Ad, Bd, *_ = scipy.signal.cont2discrete((model.A, model.B, np.eye(6), np.zeros((6, 2))), wbc.period, "zoh")
    assert np.abs(np.linalg.eigvals(Ad)).max() > 1.0  # the open loop falls
    assert np.abs(np.linalg.eigvals(Ad - Bd @ wbc.gain)).max() < 1.0


def test_balances_and_recovers_from_a_push(robot):
    controller = WholeBodyController(robot, posture=HOME)
    push = {"torso": lambda t: np.array([40.0, 0, 0, 0, 0, 0]) if 0.1 <= t < 0.3 else np.zeros(6)}
    result = simulate(
        robot, controller.equilibrium.q, duration=1.5, controller=controller, wrenches=push, progress=False
    )
    pitch = result.coordinate("q_imu")
    assert np.abs(pitch - pitch[0]).max() > 0.01  # the push did something
    assert abs(pitch[-1] - pitch[0]) < 0.01 and abs(result.speed("q_imu")[-1]) < 0.05
    assert result.normal.min() > 0


def test_torques_stay_inside_their_limits(robot):
    limits = np.full(robot.n_torques, 40.0)
    controller = WholeBodyController(robot, posture=HOME, torque_limits=limits)
    q = controller.equilibrium.q
    controller.reach("left_ee", _hand(robot, q) + [0.3, 0.0, 0.3], duration=0.5)
    result = simulate(robot, q, duration=0.3, controller=controller, progress=False)
    assert np.abs(result.tau).max() <= 40.0 + 1e-6
    assert np.isclose(np.abs(result.tau).max(), 40.0, atol=1e-3)  # the limit was reached, so it bound


def test_a_force_the_ground_cannot_react_is_a_named_error(robot):
    controller = WholeBodyController(robot, posture=HOME)
    q, u = controller.equilibrium.q, np.zeros(robot.n_speeds)
    # The torso pushing 3000 N sideways: the wheels cannot roll sideways, friction gives at most
    # mu m g ~ 1270 N, and the arms cannot move the centre of mass fast enough to make up the rest.
    controller.push("torso", [0.0, 3000.0, 0.0])
    with pytest.raises(InfeasibleControlError) as error:
        controller(0.0, q, u)
    assert error.value.t == 0.0 and error.value.status and error.value.primal_residual > 1.0
    controller.push("torso", [0.0, 300.0, 0.0])  # and a force the ground can react is fine again
    tau = controller(1e-3, q, u)
    assert np.isfinite(tau).all() and (controller.last.normal >= controller.normal_margin - 1e-3).all()


def test_joint_limits_hold_when_the_posture_asks_past_them(robot):
    model = robot.model
    joint = model.joints[model.getJointId("left_arm_4_joint")]
    upper = model.upperPositionLimit[joint.idx_q]
    controller = WholeBodyController(robot, posture={**HOME, "q_4l": upper + 0.5})
    start = robot.configuration({**robot.coordinates(controller.equilibrium.q), "q_4l": upper - 0.3})
    result = simulate(robot, start, duration=1.0, controller=controller, progress=False)
    assert result.coordinate("q_4l").max() > upper - 0.05  # it went to the limit
    assert result.coordinate("q_4l").max() < upper + 2e-3


def test_drive_turns_the_heading(robot):
    controller = WholeBodyController(robot, posture=HOME)
    controller.drive(0.0, 0.5)
    result = simulate(robot, controller.equilibrium.q, duration=1.0, controller=controller, progress=False)
    assert result.coordinate("psi")[-1] > 0.15
    assert result.normal.min() > 0


def test_bad_commands_are_named_errors(robot, wbc):
    with pytest.raises(InvalidInputError) as error:
        wbc.reach("no_such_frame", [0.0, 0.0, 1.0])
    assert error.value.argument == "frame"
    with pytest.raises(InvalidInputError) as error:
        wbc.push("right_ee", [0.0, 0.0])
    assert error.value.argument == "force"
    with pytest.raises(InvalidInputError) as error:
        wbc.push("right_ee", [0.0, 0.0, 0.0])
    assert error.value.argument == "force"
    with pytest.raises(InvalidInputError) as error:
        WholeBodyController(robot, HOME, torque_limits=np.zeros(robot.n_torques))
    assert error.value.argument == "torque_limits"


TIAGO_POSTURE = {
    "torso_lift_joint": 0.15,
    "arm_1_joint": 0.2,
    "arm_2_joint": -0.3,
    "arm_3_joint": -1.0,
    "arm_4_joint": 1.5,
    "arm_6_joint": 0.5,
}


@pytest.fixture(scope="module")
def tiago():
    from tests.third_party import ROBOTS, robot_path
    from krang_dyn import load_robot

    return load_robot(robot_path("tiago_no_hand"), ROBOTS["tiago_no_hand"].wheel_joints)


def _frame_position(robot, q, frame):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.model.getFrameId(frame)].translation.copy()


def test_a_rigid_chassis_reaches_without_a_balance_task(tiago):
    """TIAGo (casters, no passive pitch): the same controller drives its base directly; the
    hand reaches a target 15 cm away within 1 cm in 3 s and the base holds its place (judged
    with Pinocchio's forward kinematics on the simulated state)."""
    controller = WholeBodyController(tiago, posture=TIAGO_POSTURE)
    assert not controller.balancing
    q0 = tiago.configuration(TIAGO_POSTURE)
    target = _frame_position(tiago, q0, "arm_tool_link") + np.array([0.10, 0.05, 0.10])
    controller.reach("arm_tool_link", target)
    result = simulate(tiago, q0, duration=3.0, dt=1e-3, controller=controller, control_period=1e-3, progress=False)
    assert result.ok, result.events
    assert np.linalg.norm(_frame_position(tiago, result.q[-1], "arm_tool_link") - target) <= 0.01
    assert np.linalg.norm(result.q[-1][:2] - q0[:2]) <= 0.01


def test_a_rigid_chassis_drives_while_the_hand_holds_a_world_target(tiago):
    controller = WholeBodyController(tiago, posture=TIAGO_POSTURE)
    q0 = tiago.configuration(TIAGO_POSTURE)
    target = _frame_position(tiago, q0, "arm_tool_link")
    controller.reach("arm_tool_link", target)
    controller.drive(0.2, 0.0)
    result = simulate(tiago, q0, duration=2.0, dt=1e-3, controller=controller, control_period=1e-3, progress=False)
    assert result.ok, result.events
    assert result.q[-1][0] > 0.25, "the base drove forward"
    assert np.linalg.norm(_frame_position(tiago, result.q[-1], "arm_tool_link") - target) <= 0.02


@pytest.mark.parametrize("name", ["krang", "tiago"])
def test_the_layout_finds_each_joints_motor_by_name(robot, tiago, name):
    """Read from the input matrix; checked against the names the loader gives the torques."""
    from krang_dyn.control.wbc.state import control_layout

    model = {"krang": robot, "tiago": tiago}[name]
    layout = control_layout(model)
    assert [model.torque_names[j] for j in layout.wheel_torques] == list(model.torque_names[:2])
    assert len(layout.joints) == len(layout.joint_torques) == model.n_torques - 2
    for k, j, joint_id in zip(layout.joints, layout.joint_torques, layout.joint_ids):
        speed = model.speed_names[k]
        assert model.torque_names[j] == "tau_" + (speed[2:] if speed.startswith("q_") else speed)
        assert model.model.joints[joint_id].idx_v == np.flatnonzero(model.speed_map(model.configuration())[:, k])[0]
    assert (layout.pitch is None) == (name == "tiago")


def test_the_qp_is_the_weighted_least_squares_of_its_tasks(robot):
    """Many task rows, a non-binding box and one equality: ProxQP's answer is the KKT solution
    of the stacked weighted least squares (numpy, independently)."""
    from types import SimpleNamespace
    from krang_dyn.control.wbc.qp import WholeBodyQP

    rng = np.random.default_rng(5)
    n = robot.n_speeds

    class Rows:
        def __init__(self, rows):
            self._rows, self.size, self.weights = rows, len(rows[1]), rows[2]

        def write(self, state, *blocks):
            for block, value in zip(blocks, self._rows):
                block[:] = value

    tasks = [Rows((rng.standard_normal((9, n)), rng.standard_normal(9), rng.uniform(0.5, 2.0, 9))) for _ in range(12)]
    box = Rows((np.eye(3, n), np.full(3, -1e6), np.full(3, 1e6)))
    state = SimpleNamespace(t=0.0, equality_matrix=rng.standard_normal((1, n)), equality_vector=rng.standard_normal(1))
    x = WholeBodyQP(n, 1, 3).solve(state, tasks, [box])
    J = np.vstack([t._rows[0] for t in tasks])
    r = np.concatenate([t._rows[1] for t in tasks])
    w = np.concatenate([t._rows[2] for t in tasks])
    E, e = state.equality_matrix, state.equality_vector
    kkt = np.block([[J.T @ (w[:, None] * J), E.T], [E, np.zeros((1, 1))]])
    expected = np.linalg.solve(kkt, np.concatenate((J.T @ (w * r), e)))[:n]
    np.testing.assert_allclose(x, expected, rtol=0, atol=1e-5 * np.abs(expected).max())


def test_joint_limit_bounds_stop_the_joint_at_its_limit(robot, wbc):
    """At the upper bound, a joint inside its limits ends the horizon on its limit, or one period later
    runs at the speed from which braking at limit_braking stops it there (whichever binds), and never
    beyond either; the same below.  Past a limit the box is not empty."""
    from types import SimpleNamespace
    from krang_dyn.control.wbc.constraints import JointLimits

    h, brake, dt = 0.05, 20.0, 1e-3
    limits = JointLimits(wbc.layout, robot.model, h, brake, dt, robot.n_speeds)
    rng = np.random.default_rng(9)
    for _ in range(20):
        q = robot.configuration()
        position = rng.uniform(limits.low - 0.05, limits.high + 0.05)
        q[limits.q_index] = position
        u = np.zeros(robot.n_speeds)
        u[limits.joints] = rng.normal(0.0, 0.5, limits.size)
        rate = u[limits.joints]
        matrix, low, high = limits.rows(SimpleNamespace(q=q, u=u))
        assert (matrix @ u == rate).all() and (low <= high).all()
        inside = (position > limits.low) & (position < limits.high)
        for bound, room, sign in ((high, limits.high - position, 1.0), (low, position - limits.low, -1.0)):
            reach = sign * (rate * h + 0.5 * bound * h**2) - room  # past the limit at the horizon [rad]
            speed = sign * (rate + bound * dt) - np.sqrt(2 * brake * np.maximum(room, 0))  # too fast to stop
            feasible = inside & (low < high)
            scale = 1e-9 * (1 + np.abs(bound))
            assert (reach[feasible] <= scale[feasible] * h**2).all() and (speed[feasible] <= scale[feasible] * dt).all()
            binding = np.minimum(np.abs(reach) / h**2, np.abs(speed) / dt)
            assert (binding[feasible] <= scale[feasible]).all()


# -- Upkie: a free-flying root, a passive pitch, wheels at the end of legs ---------------------


@pytest.fixture(scope="module")
def upkie():
    from tests.third_party import load_upkie

    return load_upkie()


@pytest.fixture(scope="module")
def upkie_wbc(upkie):
    from tests.third_party import UPKIE_CROUCH

    return WholeBodyController(upkie, posture=UPKIE_CROUCH, period=5e-3)


def _upkie_states(upkie, controller):
    """(name, q, u): moving at the mirror-symmetric crouch (the set-aside lateral row idle), and at a
    stance with one knee bent more (the second wheel ahead of the first: that row locks the heading)."""
    q = controller.equilibrium.q
    symmetric = np.array([0.3, 0.2, 0.0, 0.3, -0.5, -0.3, 0.5])
    rng = np.random.default_rng(2)
    bent = upkie.on_ground(upkie.configuration({**upkie.coordinates(q), "left_knee": -1.0, "left_hip": 0.5}))
    return [("symmetric", q, symmetric), ("bent", bent, upkie.admissible_speeds(bent, 0.3 * rng.standard_normal(7)))]


def _momentum_residual(robot, q, u, udot, forces):
    """|sum of the ground forces + weight - m a_com| [N], the forces in each wheel's contact frame."""
    model, data = robot.model, robot.model.createData()
    v = robot.velocity(q, u)
    a = robot.speed_map(q) @ udot + robot.core.velocity_drift(q, u)
    pin.centerOfMass(model, data, q, v, a)
    mass = sum(inertia.mass for inertia in model.inertias)
    frames = _contact_frames(robot, q)
    total = sum(frame.T @ force for frame, force in zip(frames, forces, strict=True))
    return float(np.abs(total + mass * model.gravity.linear - mass * data.acom[0]).max())


def _contact_frames(robot, q):
    """Each wheel's contact frame (rows forward, lateral, normal in world axes): forward = axle x up,
    the axle the wheel joint's axis (Pinocchio's joint model) in world axes."""
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    up = np.array([0.0, 0.0, 1.0])
    frames = []
    for joint_id in robot.wheel_joint_ids:
        axle = data.oMi[joint_id].rotation @ robot.model.joints[joint_id].extract().axis
        forward = np.cross(axle, up)
        forward /= np.linalg.norm(forward)
        frames.append(np.vstack((forward, np.cross(up, forward), up)))
    return frames


def test_upkie_qp_prediction_is_what_the_dynamics_and_the_ground_do(upkie, upkie_wbc):
    """Upkie's QP: its udot and ground forces, from its own affine model, are the robot's forward
    dynamics and contact forces under the torques it returns, at the crouch and at a stance where a
    set-aside rolling row acts; the predicted forces and the predicted motion also satisfy the
    whole robot's momentum balance (Pinocchio's centre-of-mass acceleration)."""
    for name, q, u in _upkie_states(upkie, upkie_wbc):
        controller = WholeBodyController(upkie, posture=upkie_wbc.posture, period=5e-3)
        controller.drive(0.3, 0.0)
        controller.base_height(0.45)
        for k in range(2):
            tau = controller(k * 5e-3, q, u)
            udot = upkie.forward_dynamics(q, u, tau)
            np.testing.assert_allclose(
                controller.last.udot, udot, rtol=0, atol=1e-6 * (1 + np.abs(udot).max()), err_msg=name
            )
            forces = upkie.contact_forces(q, u, tau)
            np.testing.assert_allclose(controller.last.normal, forces[:, 2], rtol=0, atol=1e-6, err_msg=name)
            predicted = controller._state.ground_forces(controller.last.udot)
            assert _momentum_residual(upkie, q, u, controller.last.udot, predicted) < 1e-6, name
        assert np.abs(tau).max() > 0.1 and (np.abs(tau) <= controller.torque_limits + 1e-9).all()


def test_upkie_qp_prediction_fails_without_the_set_aside_row(upkie, upkie_wbc):
    """Negative control: the tick state made blind to the set-aside rolling row predicts a motion the
    dynamics do not make where that row acts (and the same where it does not)."""
    (_, q_sym, u_sym), (_, q_bent, u_bent) = _upkie_states(upkie, upkie_wbc)
    errors = {}
    for name, q, u in (("symmetric", q_sym, u_sym), ("bent", q_bent, u_bent)):
        controller = WholeBodyController(upkie, posture=upkie_wbc.posture, period=5e-3)
        controller._state._n_set_aside = 0  # the tick state reads no set-aside row
        tau = controller(0.0, q, u)
        errors[name] = np.abs(controller.last.udot - upkie.forward_dynamics(q, u, tau)).max()
    assert errors["symmetric"] < 1e-5
    assert errors["bent"] > 1e-2


def test_upkie_torque_limits_are_the_urdf_efforts(upkie, upkie_wbc):
    """Read from the URDF's <limit effort> with xml.etree, by joint name (wheels 1.7 N m, legs 16 N m)."""
    import xml.etree.ElementTree as ET

    efforts = {
        joint.get("name"): float(joint.find("limit").get("effort"))
        for joint in ET.parse(upkie.urdf_path).getroot().iter("joint")
        if joint.find("limit") is not None
    }
    expected = [efforts[name.removeprefix("tau_")] for name in upkie.torque_names]
    np.testing.assert_array_equal(upkie_wbc.torque_limits, expected)
    assert sorted(set(expected)) == [1.7, 16.0]


def _root_height(robot, q):
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    return float(data.oMi[1].translation[2])


def test_upkie_base_height_is_reached_on_the_simulated_plant(upkie):
    """3 cm down over 0.6 s, standing: the root link's height (Pinocchio's forward kinematics on the
    simulated states) ends within 3 mm of the target, the pitch settles, no event."""
    from tests.third_party import UPKIE_CROUCH

    controller = WholeBodyController(upkie, posture=UPKIE_CROUCH, period=5e-3)
    q0 = controller.start_configuration
    start = _root_height(upkie, q0)
    controller.base_height(start - 0.03, duration=0.6)
    assert controller.base_height_target == pytest.approx(start - 0.03)
    result = simulate(upkie, q0, duration=1.2, dt=5e-3, controller=controller, progress=False)
    assert result.ok, result.events
    heights = np.array([_root_height(upkie, q) for q in result.q])
    assert abs(heights[-1] - (start - 0.03)) <= 3e-3
    assert abs(heights[round(0.3 / 5e-3)] - start) > 0.01  # halfway down at mid-path: it moved along the path
    assert np.abs(result.speed("pitch")[-20:]).max() < 0.1
    assert np.abs(result.tau[:, list(upkie.layout.wheel_torques)]).max() <= 1.7 + 1e-9


def test_the_posture_at_a_height_reaches_it_or_the_closest_height_there_is(upkie, upkie_wbc):
    """Upkie: the posture for 5 cm down puts the root there (forward kinematics of the posture put
    on the ground); for a height out of reach (0.5 m up) the posture reaches the closest height of a
    scan of mirror-symmetric leg postures within the joint limits (straight legs), to 1 mm."""
    q0 = upkie_wbc.start_configuration
    start = _root_height(upkie, q0)
    names = [upkie.speed_names[k] for k in upkie_wbc.layout.joints]

    def reached(values):
        coordinates = {**upkie.coordinates(q0), **dict(zip(names, values, strict=True))}
        return _root_height(upkie, upkie.on_ground(upkie.configuration(coordinates)))

    assert reached(upkie_wbc.posture_at_height(q0, start - 0.05)) == pytest.approx(start - 0.05, abs=1e-6)
    model = upkie.model
    limits = [
        (
            model.lowerPositionLimit[model.joints[model.getJointId(n)].idx_q],
            model.upperPositionLimit[model.joints[model.getJointId(n)].idx_q],
        )
        for n in ("left_hip", "left_knee")
    ]
    scan = [
        reached([hip, knee, -hip, -knee]) for hip in np.linspace(*limits[0], 25) for knee in np.linspace(*limits[1], 25)
    ]
    wanted = start + 0.5
    closest = min(scan, key=lambda h: abs(h - wanted))
    assert abs(reached(upkie_wbc.posture_at_height(q0, wanted)) - wanted) <= abs(closest - wanted) + 1e-3
    with pytest.raises(InvalidInputError) as error:
        upkie_wbc.posture_at_height(q0, float("nan"))
    assert error.value.argument == "height"
    with pytest.raises(InvalidInputError) as error:
        upkie_wbc.posture_at_height(q0, 0.4, iterations=0)
    assert error.value.argument == "iterations"


def test_base_height_needs_a_root_that_moves_vertically(robot, wbc, upkie_wbc):
    with pytest.raises(InvalidInputError) as error:
        wbc.base_height(0.5)
    assert error.value.argument == "robot"
    with pytest.raises(InvalidInputError) as error:
        upkie_wbc.base_height(-0.1)
    assert error.value.argument == "height"
    with pytest.raises(InvalidInputError) as error:
        upkie_wbc.base_height(0.4, duration=0.0)
    assert error.value.argument == "duration"


def test_krang_on_the_general_evaluator_gets_the_same_torques(robot):
    """The controller built on Krang's rolling-contacts evaluator (S(q), set-aside rows that never act,
    the same ground-force map) returns the fast path's torques at a moving state, reaching."""
    general = krang.load("rolling-contacts")
    torques = []
    for model in (robot, general):
        controller = WholeBodyController(model, posture=HOME)
        q = controller.equilibrium.q
        controller.reach("left_ee", _hand(model, q) + [0.2, 0.0, 0.1])
        u = 0.3 * np.random.default_rng(4).standard_normal(model.n_speeds)
        torques.append([controller(k * 1e-3, q, u) for k in range(2)])
    assert general.evaluation == "rolling-contacts"
    np.testing.assert_allclose(torques[1], torques[0], rtol=0, atol=1e-6)
