"""The whole-body QP's lean assembly (preallocated blocks filled in place) against a plain one.

The reference is written out here: each task's and constraint's rows by the formulas of their
definitions, in NumPy on new arrays (``reference_task_rows``, ``reference_constraint_rows``),
stacked, and ``H = sum_k J_k^T diag(w_k) J_k``, ``g = -sum_k J_k^T diag(w_k) r_k`` summed task by
task.  At random states of Krang (a reach, a push), TIAGo (a rigid chassis) and Upkie (a height
change, the set-aside rolling rows) the QP's ``(H, g, E, e, C, low, high)`` equal it to 1e-12 of
each term's size; a deliberately wrong block is caught (negative control).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import krang
from krang_dyn.control.wbc import constraints as wbc_constraints
from krang_dyn.control.wbc import tasks as wbc_tasks
from krang_dyn.control.wbc.controller import WholeBodyController
from krang_dyn.control.wbc.laws import minimum_jerk
from tests.conftest import random_state

TOLERANCE = 1e-12
NAMES = ("H", "g", "E", "e", "C", "low", "high")


def reference_task_rows(task, state):
    """``(J, r, w)`` of one task at ``state``, from its definition (see the module)."""
    s = wbc_tasks.TORQUE_SCALE
    T, t0 = state.torque_matrix, state.torque_offset
    n = len(state.u)
    if isinstance(task, wbc_tasks.RegularizationTask):
        return np.vstack((np.eye(n), T / s)), np.concatenate((np.zeros(n), -t0 / s)), task.weights
    if isinstance(task, (wbc_tasks.CenterOfMassTask, wbc_tasks.DriveTask)) and task.law is not None:
        row = np.zeros(T.shape[0])
        row[list(state.layout.wheel_torques)] = task.combination / s
        target = task.combination @ task.law(state) / s - row @ t0
        return (row @ T)[None, :], np.array([target]), task.weights
    if isinstance(task, wbc_tasks.DriveTask):
        along, heading, speed, heading_rate = task.reference.errors(state)
        kp, kd = wbc_tasks.BASE_BANDWIDTH**2, 2.0 * wbc_tasks.BASE_BANDWIDTH
        J = np.zeros((2, n))
        J[0, state.layout.forward] = J[1, state.layout.heading] = 1.0
        return J, np.array([-kp * along - kd * speed, -kp * heading - kd * heading_rate]), task.weights
    if isinstance(task, wbc_tasks.FrameTask):
        frame = state.frame(task.frame_id)
        position, velocity = frame.placement.translation, frame.velocity
        acceleration = np.empty(6)
        acceleration[3:] = task.kp * pin.log3(task.rotation @ frame.placement.rotation.T) - task.kd * velocity[3:]
        if task.target is None:
            acceleration[:3] = task.kp * (task.start - position) - task.kd * velocity[:3]
        else:
            p, p_dot, p_ddot = minimum_jerk(state.t - task.start_time, task.duration)
            span = task.target - task.start
            acceleration[:3] = (
                p_ddot * span + task.kp * (task.start + p * span - position) + task.kd * (p_dot * span - velocity[:3])
            )
        acceleration -= frame.drift
        select = np.eye(6)
        if task.free_direction is not None:  # the position rows across the push's direction
            select[:3, :3] -= np.outer(task.free_direction, task.free_direction)
        return select @ frame.jacobian, select @ acceleration, task.weights
    if isinstance(task, wbc_tasks.HeightTask):
        frame = state.frame(task.frame_id)
        p, p_dot, p_ddot = minimum_jerk(state.t - task.start_time, task.duration)
        span = task.height - task.start
        height, rate = frame.placement.translation[2], frame.velocity[2]
        target = p_ddot * span + task.kp * (task.start + p * span - height) + task.kd * (p_dot * span - rate)
        return frame.jacobian[2:3], np.array([target - frame.drift[2]]), task.weights
    if isinstance(task, wbc_tasks.WrenchTask):
        frame = state.frame(task.frame_id)
        d = task.direction
        applied = task.magnitude  # feed-forward (no sensor in these controllers)
        along = 0.02 * (task.magnitude - applied) + 0.05 * task.integral - 15.0 * d @ frame.velocity[:3]
        return (d @ frame.jacobian[:3])[None, :], np.array([along - d @ frame.drift[:3]]), task.weights
    if isinstance(task, wbc_tasks.PostureTask):
        J = np.zeros((len(task.joints), n))
        J[np.arange(len(task.joints)), task.joints] = 1.0
        target, rate, acceleration = task.target, 0.0, 0.0
        if task.path is not None:  # moving along a minimum-jerk path
            start, end, start_time, duration = task.path
            p, p_dot, p_ddot = minimum_jerk(state.t - start_time, duration)
            target, rate, acceleration = start + p * (end - start), p_dot * (end - start), p_ddot * (end - start)
        q, u = state.q[task.q_index], state.u[task.joints]
        return J, acceleration + task.kp * (target - q) + task.kd * (rate - u), task.weights
    raise AssertionError(f"no reference for {type(task).__name__}")


def reference_constraint_rows(constraint, state):
    """``(C, low, high)`` of one constraint at ``state``, from its definition."""
    F, f = state.force_matrix, state.force_offset
    if isinstance(constraint, wbc_constraints.TorqueLimits):
        t0 = state.torque_offset
        return state.torque_matrix, -constraint.limits - t0, constraint.limits - t0
    if isinstance(constraint, wbc_constraints.NoLiftOff):
        normal = np.arange(2, len(f), 3)
        high = np.full(len(normal), wbc_constraints.UNBOUNDED)
        return F[normal], constraint.margin - f[normal], high
    if isinstance(constraint, wbc_constraints.Friction):
        P = constraint.pyramid
        return P @ F, -(P @ f), np.full(len(P), wbc_constraints.UNBOUNDED)
    if isinstance(constraint, wbc_constraints.JointLimits):
        c = constraint
        n = len(state.u)
        q, u = state.q[c.q_index], state.u[c.joints]
        low, high = np.empty(c.size), np.empty(c.size)
        for i in range(c.size):  # joint by joint, in plain floats
            below, above = max(q[i] - c.low[i], 0.0), max(c.high[i] - q[i], 0.0)
            low[i] = max(
                -2.0 * below / c.horizon**2 - 2.0 * u[i] / c.horizon,
                -np.sqrt(2.0 * c.braking) * np.sqrt(below) / c.period - u[i] / c.period,
            )
            high[i] = min(
                2.0 * above / c.horizon**2 - 2.0 * u[i] / c.horizon,
                np.sqrt(2.0 * c.braking) * np.sqrt(above) / c.period - u[i] / c.period,
            )
            if np.isfinite(c.vmax[i]):
                low[i] = max(low[i], (-c.vmax[i] - u[i]) / c.horizon)
                high[i] = min(high[i], (c.vmax[i] - u[i]) / c.horizon)
            low[i] = min(low[i], high[i])
            low[i] = max(low[i], -wbc_constraints.UNBOUNDED)
            high[i] = min(high[i], wbc_constraints.UNBOUNDED)
        C = np.zeros((c.size, n))
        C[np.arange(c.size), c.joints] = 1.0
        return C, low, high
    raise AssertionError(f"no reference for {type(constraint).__name__}")


def reference_qp(state, tasks, constraints):
    """``(H, g, E, e, C, low, high)`` assembled plainly: a new sum of new products, task by task."""
    n = len(state.u)
    H, g = np.zeros((n, n)), np.zeros(n)
    for task in tasks:
        J, r, w = reference_task_rows(task, state)
        H += J.T @ np.diag(w) @ J
        g -= J.T @ np.diag(w) @ r
    rows = [reference_constraint_rows(constraint, state) for constraint in constraints]
    C = np.vstack([row[0] for row in rows])
    low, high = np.concatenate([row[1] for row in rows]), np.concatenate([row[2] for row in rows])
    return H, g, state.equality_matrix, state.equality_vector, C, low, high


def worst(lean, reference) -> dict[str, float]:
    """Each term's largest difference over the term's size (its largest entry, at least 1)."""
    return {
        name: float(np.abs(a - b).max(initial=0.0) / max(1.0, np.abs(b).max(initial=0.0)))
        for name, a, b in zip(NAMES, lean, reference, strict=True)
    }


def lean_and_reference(controller, t, q, u):
    """The controller's QP at ``(t, q, u)`` by its assembly (copied) and by the reference."""
    state = controller._state
    state.update(t, q, u, controller._expected_wrenches(t, q, u))
    controller._reference.advance(state)
    tasks = controller._tasks
    lean = [np.array(term, copy=True) for term in controller._qp.assemble(state, tasks, controller._constraints)]
    return lean, reference_qp(state, tasks, controller._constraints)


def _controllers(name):
    """A controller with its tasks set (one tick run, so that every task has started) and its robot."""
    if name == "krang":
        robot = krang.load()
        controller = WholeBodyController(robot, posture=krang.POSES["home"])
        q0 = controller.start_configuration
        hand = robot.frame_placement(q0, "left_ee").translation
        controller.reach("left_ee", hand + np.array([0.3, 0.0, 0.2]), duration=2.0)
        controller.push("right_ee", [10.0, 0.0, -5.0])
        controller.drive(0.2, 0.1)
    elif name == "tiago":
        from tests.third_party import ROBOTS, robot_path
        from krang_dyn import load_robot

        robot = load_robot(robot_path("tiago_no_hand"), ROBOTS["tiago_no_hand"].wheel_joints)
        controller = WholeBodyController(robot)
        q0 = controller.start_configuration
        controller.reach("arm_tool_link", robot.frame_placement(q0, "arm_tool_link").translation + [0.1, 0.0, 0.05])
    else:
        from tests.third_party import UPKIE_CROUCH, load_upkie

        robot = load_upkie()
        controller = WholeBodyController(robot, posture=UPKIE_CROUCH, period=5e-3)
        q0 = controller.start_configuration
        controller.base_height(robot.frame_placement(q0, robot.model.names[1]).translation[2] - 0.05, duration=1.0)
    controller(0.0, q0, np.zeros(robot.n_speeds))
    return robot, controller


@pytest.mark.parametrize("name", ["krang", "tiago", "upkie"])
def test_the_lean_assembly_is_the_plain_one(name):
    """At random states (Krang: inside the joint limits; TIAGo and Upkie: random speeds at the
    start configuration) every term of the QP equals the plain assembly's to 1e-12 of its size."""
    robot, controller = _controllers(name)
    rng = np.random.default_rng(11)
    kinds = {type(task).__name__ for task in controller._tasks}
    expected = {"krang": {"FrameTask", "WrenchTask", "CenterOfMassTask"}, "tiago": {"FrameTask"}}
    assert {"RegularizationTask", "DriveTask", "PostureTask", *expected.get(name, {"HeightTask"})} <= kinds
    for k in range(12):
        if name == "krang":
            q, u = random_state(robot, rng, 0.5)
        else:
            q = controller.start_configuration
            u = robot.admissible_speeds(q, 0.3 * rng.standard_normal(robot.n_speeds))
        lean, reference = lean_and_reference(controller, 0.01 * (k + 1), q, u)
        errors = worst(lean, reference)
        assert max(errors.values()) <= TOLERANCE, errors


def test_a_wrong_block_is_caught(monkeypatch):
    """Negative control: a task that writes one entry of its rows off by 1e-6, or a constraint
    whose rows land one row late, makes the comparison fail."""
    robot, controller = _controllers("krang")
    rng = np.random.default_rng(12)
    q, u = random_state(robot, rng, 0.5)
    hand = controller._frames["left_ee"]
    write = hand.write

    def off(state, J, r):
        write(state, J, r)
        J[1, 5] += 1e-6

    monkeypatch.setattr(hand, "write", off)
    lean, reference = lean_and_reference(controller, 0.5, q, u)
    errors = worst(lean, reference)
    assert errors["H"] > TOLERANCE and errors["C"] <= TOLERANCE
    monkeypatch.undo()

    limits = controller._constraints[-1]
    right = limits.write

    def write_late(state, C, low, high):
        right(state, C, low, high)
        for out in (C, low, high):
            out[:] = np.roll(out, 1, axis=0)

    monkeypatch.setattr(limits, "write", write_late)
    lean, reference = lean_and_reference(controller, 0.6, q, u)
    errors = worst(lean, reference)
    assert errors["C"] > TOLERANCE and errors["low"] > TOLERANCE


def test_torque_box_follows_limits_changed_in_place():
    """The controller's limits are a public array: both bounds come from it as it is at the tick."""
    from types import SimpleNamespace

    limits = np.array([10.0, 20.0])
    box = wbc_constraints.TorqueLimits(limits)
    state = SimpleNamespace(torque_offset=np.array([1.0, -2.0]), torque_matrix=np.eye(2))
    C, low, high = np.empty((2, 2)), np.empty(2), np.empty(2)
    limits[:] = (1.0, 2.0)
    box.write(state, C, low, high)
    np.testing.assert_array_equal(low, [-2.0, 0.0])
    np.testing.assert_array_equal(high, [0.0, 4.0])
