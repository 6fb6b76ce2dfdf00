r"""Tasks of the whole-body QP: each asks for ``J udot = r``, row ``i`` with weight ``w_i``.

A task's :meth:`~Task.rows` reads the tick's :class:`~krang_dyn.control.wbc.state.TickState`
and returns ``(J, r, w)``, shapes ``(k, n_speeds)``, ``(k,)``, ``(k,)``; the QP minimizes
:math:`\sum_i w_i (J_i \dot u - r_i)^2` over all tasks.  A task on torques writes its rows
through ``tau = T udot + t0``; torque rows are divided by :data:`TORQUE_SCALE` so that their
weights compare with those of accelerations.

The weights are about 100 apart so that a lower task only uses what the higher ones leave:
balance (:data:`BALANCE`), heading and forward motion (:data:`HEADING`), end effectors
(:data:`END_EFFECTOR`, orientation :data:`ORIENTATION` times that), posture (:data:`POSTURE`).
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
import pinocchio as pin

from krang_dyn.control.gains import DEFAULT_TORQUE_SCALE
from krang_dyn.control.wbc.laws import BalanceLaw, DriveReference, minimum_jerk
from krang_dyn.control.wbc.state import ControlLayout, TickState

BALANCE, HEADING, END_EFFECTOR, ORIENTATION, POSTURE = 1e3, 1e1, 1.0, 0.03, 2e-4
"""Task weights (see the module docstring)."""
REGULARIZATION = 1e-6
"""Weight of :class:`RegularizationTask`."""
TORQUE_SCALE = DEFAULT_TORQUE_SCALE
"""Torque [N m] that weighs as much as 1 m/s^2 or 1 rad/s^2 in the cost."""
BASE_BANDWIDTH = 2.0
"""Bandwidth [rad/s] of a rigid chassis's base drive (no balance to keep)."""

Rows = tuple[np.ndarray, np.ndarray, np.ndarray]


class Task(Protocol):
    """What the QP asks of a task."""

    def rows(self, state: TickState) -> Rows:
        """``(J, r, w)``: ask ``J udot = r`` with weights ``w``; shapes ``(k, n_speeds)``, ``(k,)``, ``(k,)``."""
        ...


class RegularizationTask:
    """Small accelerations and torques: ``udot = 0`` and ``tau / TORQUE_SCALE = 0`` at :data:`REGULARIZATION`.

    It makes the cost strictly convex whatever the other tasks leave free.
    """

    def __init__(self, n_speeds: int, n_torques: int, weight: float = REGULARIZATION) -> None:
        self._rows = np.vstack((np.eye(n_speeds), np.zeros((n_torques, n_speeds))))
        self._targets = np.zeros(n_speeds + n_torques)
        self._weights = np.full(n_speeds + n_torques, weight)
        self._n = n_speeds

    def rows(self, state: TickState) -> Rows:
        """Rows ``[I; T / s]``, targets ``[0; -t0 / s]`` (arrays of this task, rewritten each tick)."""
        n = self._n
        np.multiply(state.torque_matrix, 1.0 / TORQUE_SCALE, out=self._rows[n:])
        np.multiply(state.torque_offset, -1.0 / TORQUE_SCALE, out=self._targets[n:])
        return self._rows, self._targets, self._weights


class CenterOfMassTask:
    """Balance: the wheel torques' forward combination follows the :class:`~krang_dyn.control.wbc.laws.BalanceLaw`.

    The law's state is the centre of mass's lean about the axle and the base's distance and
    speed along the heading against the drive target: this task keeps the centre of mass
    over the wheels while the base follows :meth:`WholeBodyController.drive`.

    Args:
        law: the balance law.  layout: the controller's layout (its ``wheel_torques``).
        n_torques: number of torques.
        combination: the wheel torques' combination that drives the forward speed, shape
            ``(n_wheels,)``, largest entry magnitude 1 (Krang's: the sum, ``(1, 1)``).
    """

    def __init__(
        self, law: BalanceLaw, layout: ControlLayout, n_torques: int, combination: np.ndarray, weight: float = BALANCE
    ) -> None:
        self.law = law
        self.combination = combination
        self._row = np.zeros((1, n_torques))  # tau -> the combination / s
        self._row[0, list(layout.wheel_torques)] = combination / TORQUE_SCALE
        self._weights = np.array([weight])

    def rows(self, state: TickState) -> Rows:
        """One row: the combination of the wheel rows of ``T``, over ``s``."""
        target = self.combination.dot(self.law(state)) / TORQUE_SCALE - self._row.dot(state.torque_offset)
        return self._row.dot(state.torque_matrix), target, self._weights


class DriveTask:
    """The base's heading (and, on a rigid chassis, forward motion) towards the drive target.

    With a balance law (a balancing robot): the wheel torques' heading combination (Krang's:
    right minus left) follows the law's (its heading and heading-rate feedback), weight
    :data:`HEADING`.  Without one (a rigid chassis: no balance to keep): PD laws on the base
    accelerations, forward (weight :data:`BALANCE`) and heading (:data:`HEADING`), critically
    damped at :data:`BASE_BANDWIDTH`.

    Args:
        reference: the drive target.  layout: the controller's layout.
        n_speeds, n_torques: numbers of speeds and torques.
        law: the balance law, or None (a rigid chassis).
        combination: with a law, the wheel torques' combination that drives the heading rate,
            shape ``(n_wheels,)``, largest entry magnitude 1.
    """

    def __init__(
        self,
        reference: DriveReference,
        layout: ControlLayout,
        n_speeds: int,
        n_torques: int,
        law: BalanceLaw | None = None,
        combination: np.ndarray | None = None,
    ) -> None:
        self.reference = reference
        self.law = law
        if law is None:
            self._rows = np.zeros((2, n_speeds))
            self._rows[0, layout.forward] = self._rows[1, layout.heading] = 1.0
            self._weights = np.array([BALANCE, HEADING])
        else:
            assert combination is not None  # given with a law
            self.combination = combination
            self._row = np.zeros((1, n_torques))  # tau -> the combination / s
            self._row[0, list(layout.wheel_torques)] = combination / TORQUE_SCALE
            self._weights = np.array([HEADING])

    def rows(self, state: TickState) -> Rows:
        """One torque row (balancing) or the forward and heading acceleration rows (rigid chassis)."""
        if self.law is not None:
            target = self.combination.dot(self.law(state)) / TORQUE_SCALE - self._row.dot(state.torque_offset)
            return self._row.dot(state.torque_matrix), target, self._weights
        along, heading, speed, heading_rate = self.reference.errors(state)
        kp, kd = BASE_BANDWIDTH**2, 2.0 * BASE_BANDWIDTH
        return self._rows, np.array([-kp * along - kd * speed, -kp * heading - kd * heading_rate]), self._weights


class FrameTask:
    """A frame's origin along a minimum-jerk path to a world position (or held), its orientation held.

    Position: PD about the path (``kp`` 100 1/s^2, ``kd`` 20 1/s), weight :data:`END_EFFECTOR`;
    orientation: PD to ``rotation``, weight :data:`END_EFFECTOR` times :data:`ORIENTATION`.

    Args:
        frame: the frame's name.  frame_id: its Pinocchio id.
        target: world position [m], shape ``(3,)``; None holds the position of the first tick.
        duration: of the path [s]; None: distance / ``reach_speed``, at least 0.5 s.
        reach_speed: [m/s].
        rotation: orientation to hold (frame axes in world axes, shape ``(3, 3)``); None: that
            of the first tick.
        free_direction: a unit vector (world, shape ``(3,)``) along which the position is left to
            another task (a :class:`WrenchTask`'s), or None.
    """

    kp, kd = 100.0, 20.0

    def __init__(
        self,
        frame: str,
        frame_id: int,
        target: np.ndarray | None = None,
        duration: float | None = None,
        reach_speed: float = 0.25,
        rotation: np.ndarray | None = None,
        free_direction: np.ndarray | None = None,
    ) -> None:
        self.frame, self.frame_id = frame, frame_id
        self.target, self.duration, self.reach_speed = target, duration, reach_speed
        self.rotation = rotation
        self.start_time: float | None = None
        self.start: np.ndarray | None = None
        # Rows of J kept: all, or the position rows projected across free_direction.
        self._select: np.ndarray | None = None
        if free_direction is not None:
            self._select = np.eye(6)
            self._select[:3, :3] -= np.outer(free_direction, free_direction)
        self._weights = np.array([END_EFFECTOR] * 3 + [END_EFFECTOR * ORIENTATION] * 3)

    def rows(self, state: TickState) -> Rows:
        """Six rows: ``J`` (the position rows projected across ``free_direction``)."""
        frame = state.frame(self.frame_id)
        placement, velocity = frame.placement, frame.velocity
        position = placement.translation
        if self.start_time is None:
            self.start_time, self.start = state.t, position.copy()
            if self.rotation is None:
                self.rotation = placement.rotation.copy()
            if self.target is not None and self.duration is None:
                self.duration = max(0.5, float(np.linalg.norm(self.target - position)) / self.reach_speed)
        assert self.start is not None and self.rotation is not None  # set above
        kp, kd = self.kp, self.kd
        acceleration = np.empty(6)
        acceleration[3:] = kp * pin.log3(self.rotation.dot(placement.rotation.T)) - kd * velocity[3:]
        if self.target is None:
            acceleration[:3] = kp * (self.start - position) - kd * velocity[:3]
        else:
            assert self.duration is not None  # set above
            s, s_dot, s_ddot = minimum_jerk(state.t - self.start_time, self.duration)
            span = self.target - self.start
            acceleration[:3] = (
                s_ddot * span + kp * (self.start + s * span - position) + kd * (s_dot * span - velocity[:3])
            )
        acceleration -= frame.drift
        if self._select is None:
            return frame.jacobian, acceleration, self._weights
        return self._select.dot(frame.jacobian), self._select.dot(acceleration), self._weights


class HeightTask:
    """A frame's height above the ground (world z) along a minimum-jerk path to a target, then held.

    PD about the path (``kp`` 100 1/s^2, ``kd`` 20 1/s), weight :data:`END_EFFECTOR`; one row,
    the frame Jacobian's vertical row.  What :meth:`WholeBodyController.base_height` puts on
    the root link.

    Args:
        frame_id: the frame's Pinocchio id.  height: the target [m].
        duration: of the path [s]; None: the height change / ``speed``, at least 0.5 s.
        speed: [m/s].
    """

    kp, kd = 100.0, 20.0

    def __init__(self, frame_id: int, height: float, duration: float | None = None, speed: float = 0.1) -> None:
        self.frame_id, self.height, self.duration, self.speed = frame_id, height, duration, speed
        self.start_time: float | None = None
        self.start = math.nan
        self._weights = np.array([END_EFFECTOR])

    def rows(self, state: TickState) -> Rows:
        """One row: the vertical row of the frame's ``J``."""
        frame = state.frame(self.frame_id)
        height, rate = float(frame.placement.translation[2]), float(frame.velocity[2])
        if self.start_time is None:
            self.start_time, self.start = state.t, height
            if self.duration is None:
                self.duration = max(0.5, abs(self.height - height) / self.speed)
        assert self.duration is not None  # set above
        s, s_dot, s_ddot = minimum_jerk(state.t - self.start_time, self.duration)
        span = self.height - self.start
        acceleration = (
            s_ddot * span
            + self.kp * (self.start + s * span - height)
            + self.kd * (s_dot * span - rate)
            - float(frame.drift[2])
        )
        return frame.jacobian[2:3], np.array([acceleration]), self._weights


class WrenchTask:
    """A frame applies a force on the environment: along the force, a PI law on the force error.

    The acceleration along the force's direction ``n`` is
    ``0.02 e + 0.05 int e dt - 15 n . v`` with ``e`` the force error [N] (commanded minus
    applied) and ``v`` the frame's velocity; weight :data:`END_EFFECTOR`.  The motion across
    ``n`` and the orientation are a :class:`FrameTask`'s (``free_direction=n``).

    Args:
        frame: the frame's name.  frame_id: its Pinocchio id.
        force: on the environment [N], world axes, shape ``(3,)``, nonzero.
        period: control period [s] (the integral's step).
        measured: the applied force is read from the expected wrenches (a sensor's); False: it is
            assumed to be there (feed-forward, no error to integrate).
    """

    def __init__(self, frame: str, frame_id: int, force: np.ndarray, period: float, measured: bool) -> None:
        self.frame, self.frame_id = frame, frame_id
        self.force = force
        self.magnitude = float(np.linalg.norm(force))
        self.direction = force / self.magnitude
        self.period, self.measured = period, measured
        self.integral = 0.0
        self._weights = np.array([END_EFFECTOR])

    def reaction(self) -> np.ndarray:
        """The wrench on the robot if the environment gives the force back, shape ``(6,)``."""
        return np.concatenate((-self.force, np.zeros(3)))

    def rows(self, state: TickState) -> Rows:
        """One row: ``n . J_linear``."""
        frame = state.frame(self.frame_id)
        n = self.direction
        if self.measured:  # a frame the sensors do not report applies nothing
            wrench = state.wrenches.get(self.frame)
            applied = 0.0 if wrench is None else -float(n @ wrench[:3])
        else:
            applied = self.magnitude
        error = self.magnitude - applied
        self.integral += error * self.period
        along = 0.02 * error + 0.05 * self.integral - 15.0 * float(n @ frame.velocity[:3])
        return (n @ frame.jacobian[:3])[None, :], np.array([along - float(n @ frame.drift[:3])]), self._weights


class PostureTask:
    """PD of every actuated joint to a posture (``kp`` 100 1/s^2, ``kd`` 20 1/s), weight :data:`POSTURE`.

    Args:
        layout: the controller's layout (its ``joints`` and ``joint_ids``).
        model: the Pinocchio model (the joints' configuration indices).
        target: joint positions [rad or m], shape ``(len(layout.joints),)``.
        n_speeds: number of speeds.
    """

    kp, kd = 100.0, 20.0

    def __init__(self, layout: ControlLayout, model: pin.Model, target: np.ndarray, n_speeds: int) -> None:
        self.joints = np.array(layout.joints)
        self.q_index = np.array([model.joints[j].idx_q for j in layout.joint_ids], dtype=int)
        self.target = target
        self._rows = np.zeros((len(self.joints), n_speeds))
        self._rows[np.arange(len(self.joints)), self.joints] = 1.0
        self._weights = np.full(len(self.joints), POSTURE)

    def rows(self, state: TickState) -> Rows:
        """One row per joint: its acceleration."""
        accelerations = self.kp * (self.target - state.q[self.q_index]) - self.kd * state.u[self.joints]
        return self._rows, accelerations, self._weights
