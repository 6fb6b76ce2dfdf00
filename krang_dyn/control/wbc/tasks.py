r"""Tasks of the whole-body QP: each asks for ``J udot = r``, row ``i`` with weight ``w_i``.

A task has a fixed number of rows ``size`` and fixed ``weights``; its :meth:`~Task.write` reads
the tick's :class:`~krang_dyn.control.wbc.state.TickState` and fills ``J`` and ``r``, shapes
``(size, n_speeds)`` and ``(size,)``, in place (the QP's preallocated blocks); :meth:`~Task.rows`
returns them as new arrays with the weights.  The QP minimizes
:math:`\sum_i w_i (J_i \dot u - r_i)^2` over all tasks.  A task on torques writes its rows
through ``tau = T udot + t0``; torque rows are divided by :data:`TORQUE_SCALE` so that their
weights compare with those of accelerations.

The weights are about 100 apart so that a lower task only uses what the higher ones leave:
balance (:data:`BALANCE`), heading and forward motion (:data:`HEADING`), end effectors
(:data:`END_EFFECTOR`, orientation :data:`ORIENTATION` times that), posture (:data:`POSTURE`).
"""

from __future__ import annotations

import math
from typing import NamedTuple, Protocol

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

    size: int
    """The number of its rows, fixed (the QP's blocks are allocated once per set of tasks)."""
    weights: np.ndarray
    """Its rows' weights ``w``, shape ``(size,)``, fixed."""

    def write(self, state: TickState, J: np.ndarray, r: np.ndarray) -> None:
        """Ask ``J udot = r``: fill every entry of ``J`` (shape ``(size, n_speeds)``) and ``r`` (``(size,)``)."""
        ...

    def rows(self, state: TickState) -> Rows:
        """``(J, r, w)`` of :meth:`write` as new arrays; shapes ``(size, n_speeds)``, ``(size,)``, ``(size,)``."""
        ...


class TaskRows:
    """:meth:`Task.rows` from :meth:`Task.write` (a task's rows as new arrays, for diagnosis and tests)."""

    size: int
    weights: np.ndarray

    def write(self, state: TickState, J: np.ndarray, r: np.ndarray) -> None:
        """Fill ``J`` and ``r`` (each task's own)."""
        raise NotImplementedError

    def rows(self, state: TickState) -> Rows:
        """``(J, r, w)``: new arrays of shapes ``(size, n_speeds)``, ``(size,)``, the task's ``(size,)`` weights."""
        J, r = np.empty((self.size, len(state.u))), np.empty(self.size)
        self.write(state, J, r)
        return J, r, self.weights


class RegularizationTask(TaskRows):
    """Small accelerations and torques: ``udot = 0`` and ``tau / TORQUE_SCALE = 0`` at :data:`REGULARIZATION`.

    It makes the cost strictly convex whatever the other tasks leave free.
    """

    def __init__(self, n_speeds: int, n_torques: int, weight: float = REGULARIZATION) -> None:
        self.size = n_speeds + n_torques
        self.weights = np.full(self.size, weight)
        self._identity = np.eye(n_speeds)
        self._n = n_speeds

    def write(self, state: TickState, J: np.ndarray, r: np.ndarray) -> None:
        """Rows ``[I; T / s]``, targets ``[0; -t0 / s]``."""
        n = self._n
        J[:n] = self._identity
        np.multiply(state.torque_matrix, 1.0 / TORQUE_SCALE, out=J[n:])
        r[:n] = 0.0
        np.multiply(state.torque_offset, -1.0 / TORQUE_SCALE, out=r[n:])


class CenterOfMassTask(TaskRows):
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
        self.size = 1
        self.weights = np.array([weight])
        self._row = np.zeros((1, n_torques))  # tau -> the combination / s
        self._row[0, list(layout.wheel_torques)] = combination / TORQUE_SCALE

    def write(self, state: TickState, J: np.ndarray, r: np.ndarray) -> None:
        """One row: the combination of the wheel rows of ``T``, over ``s``."""
        np.dot(self._row, state.torque_matrix, out=J)
        r[0] = self.combination.dot(self.law(state)) / TORQUE_SCALE - self._row[0].dot(state.torque_offset)


class DriveTask(TaskRows):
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
            self.size = 2
            self.weights = np.array([BALANCE, HEADING])
            self._rows = np.zeros((2, n_speeds))
            self._rows[0, layout.forward] = self._rows[1, layout.heading] = 1.0
        else:
            assert combination is not None  # given with a law
            self.size = 1
            self.weights = np.array([HEADING])
            self.combination = combination
            self._row = np.zeros((1, n_torques))  # tau -> the combination / s
            self._row[0, list(layout.wheel_torques)] = combination / TORQUE_SCALE

    def write(self, state: TickState, J: np.ndarray, r: np.ndarray) -> None:
        """One torque row (balancing) or the forward and heading acceleration rows (rigid chassis)."""
        if self.law is not None:
            np.dot(self._row, state.torque_matrix, out=J)
            r[0] = self.combination.dot(self.law(state)) / TORQUE_SCALE - self._row[0].dot(state.torque_offset)
            return
        along, heading, speed, heading_rate = self.reference.errors(state)
        kp, kd = BASE_BANDWIDTH**2, 2.0 * BASE_BANDWIDTH
        J[:] = self._rows
        r[0], r[1] = -kp * along - kd * speed, -kp * heading - kd * heading_rate


class FrameTask(TaskRows):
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
        self.free_direction = free_direction
        self.start_time: float | None = None
        self.start: np.ndarray | None = None
        # Rows of J kept: all, or the position rows projected across free_direction.
        self._select: np.ndarray | None = None
        if free_direction is not None:
            self._select = np.eye(6)
            self._select[:3, :3] -= np.outer(free_direction, free_direction)
        self.size = 6
        self.weights = np.array([END_EFFECTOR] * 3 + [END_EFFECTOR * ORIENTATION] * 3)
        self._acceleration = np.empty(6)

    def write(self, state: TickState, J: np.ndarray, r: np.ndarray) -> None:
        """Six rows: ``J`` (the position rows projected across ``free_direction``)."""
        frame = state.frame(self.frame_id)
        placement = frame.placement
        position = placement.translation
        if self.start_time is None:
            self.start_time, self.start = state.t, position.copy()
            if self.rotation is None:
                self.rotation = placement.rotation.copy()
            if self.target is not None and self.duration is None:
                self.duration = max(0.5, float(np.linalg.norm(self.target - position)) / self.reach_speed)
        assert self.start is not None and self.rotation is not None  # set above
        kp, kd = self.kp, self.kd
        # Plain floats on the 3-vectors: there each numpy call costs more than its arithmetic.
        px, py, pz = position.tolist()
        vx, vy, vz, wx, wy, wz = frame.velocity.tolist()
        dx, dy, dz, ex, ey, ez = frame.drift.tolist()
        ox, oy, oz = pin.log3(self.rotation.dot(placement.rotation.T)).tolist()
        sx, sy, sz = self.start.tolist()
        if self.target is None:
            ax, ay, az = kp * (sx - px) - kd * vx, kp * (sy - py) - kd * vy, kp * (sz - pz) - kd * vz
        else:
            assert self.duration is not None  # set above
            s, s_dot, s_ddot = minimum_jerk(state.t - self.start_time, self.duration)
            tx, ty, tz = self.target.tolist()
            hx, hy, hz = tx - sx, ty - sy, tz - sz
            ax = s_ddot * hx + kp * (sx + s * hx - px) + kd * (s_dot * hx - vx)
            ay = s_ddot * hy + kp * (sy + s * hy - py) + kd * (s_dot * hy - vy)
            az = s_ddot * hz + kp * (sz + s * hz - pz) + kd * (s_dot * hz - vz)
        acceleration = (
            ax - dx,
            ay - dy,
            az - dz,
            kp * ox - kd * wx - ex,
            kp * oy - kd * wy - ey,
            kp * oz - kd * wz - ez,
        )
        if self._select is None:
            J[:] = frame.jacobian
            r[:] = acceleration
            return
        self._acceleration[:] = acceleration
        np.dot(self._select, frame.jacobian, out=J)
        np.dot(self._select, self._acceleration, out=r)


class HeightTask(TaskRows):
    """A frame's height above the ground (world z) along a minimum-jerk path to a target, then held.

    PD about the path (``kp`` 100 1/s^2, ``kd`` 20 1/s), weight :data:`END_EFFECTOR`; one row,
    the frame Jacobian's vertical row.  What :meth:`WholeBodyController.base_height` puts on
    the root link.

    Args:
        frame_id: the frame's Pinocchio id.  height: the target [m].
        duration: of the path [s], from the frame's height at the first tick.
    """

    kp, kd = 100.0, 20.0

    def __init__(self, frame_id: int, height: float, duration: float) -> None:
        self.frame_id, self.height, self.duration = frame_id, height, duration
        self.start_time: float | None = None
        self.start = math.nan
        self.size = 1
        self.weights = np.array([END_EFFECTOR])

    def write(self, state: TickState, J: np.ndarray, r: np.ndarray) -> None:
        """One row: the vertical row of the frame's ``J``."""
        frame = state.frame(self.frame_id)
        height, rate = float(frame.placement.translation[2]), float(frame.velocity[2])
        if self.start_time is None:
            self.start_time, self.start = state.t, height
        s, s_dot, s_ddot = minimum_jerk(state.t - self.start_time, self.duration)
        span = self.height - self.start
        J[0] = frame.jacobian[2]
        r[0] = (
            s_ddot * span
            + self.kp * (self.start + s * span - height)
            + self.kd * (s_dot * span - rate)
            - float(frame.drift[2])
        )


class WrenchTask(TaskRows):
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
        self.size = 1
        self.weights = np.array([END_EFFECTOR])

    def reaction(self) -> np.ndarray:
        """The wrench on the robot if the environment gives the force back, shape ``(6,)``."""
        return np.concatenate((-self.force, np.zeros(3)))

    def write(self, state: TickState, J: np.ndarray, r: np.ndarray) -> None:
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
        np.dot(n, frame.jacobian[:3], out=J[0])
        r[0] = along - float(n @ frame.drift[:3])


class PosturePath(NamedTuple):
    """A posture's minimum-jerk move.

    Joint targets ``start`` to ``end`` (shape ``(n_joints,)``) over ``duration`` [s] from
    ``start_time`` [s] (None until the first tick after the command).
    """

    start: np.ndarray
    end: np.ndarray
    start_time: float | None
    duration: float


class PostureTask(TaskRows):
    """PD of every actuated joint to a posture (``kp`` 100 1/s^2, ``kd`` 20 1/s), weight :data:`POSTURE`.

    The posture may move (:meth:`move_to`) along a minimum-jerk path, with its rate and
    acceleration fed forward, so that it follows another task's target rather than fighting it.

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
        self.size = len(self.joints)
        self.weights = np.full(self.size, POSTURE)
        self._rows = np.zeros((self.size, n_speeds))
        self._rows[np.arange(self.size), self.joints] = 1.0
        self._rate = np.empty(self.size)
        self.path: PosturePath | None = None
        """The posture's move under way (:meth:`move_to`), None once it has arrived."""

    def move_to(self, target: np.ndarray, duration: float) -> None:
        """Move the posture from where it is to ``target`` over ``duration`` [s] from the next tick."""
        self.path = PosturePath(self.target.copy(), target.copy(), None, duration)

    def write(self, state: TickState, J: np.ndarray, r: np.ndarray) -> None:
        """One row per joint: its acceleration."""
        J[:] = self._rows
        feedforward = rate = None
        path = self.path
        if path is not None:
            start_time = path.start_time
            if start_time is None:
                start_time = state.t
                self.path = path._replace(start_time=start_time)
            s, s_dot, s_ddot = minimum_jerk(state.t - start_time, path.duration)
            span = path.end - path.start
            self.target = path.start + s * span
            feedforward, rate = s_ddot * span, s_dot * span
            if s >= 1.0:
                self.path = None
        np.subtract(self.target, state.q.take(self.q_index), out=r)
        r *= self.kp
        np.multiply(state.u.take(self.joints), self.kd, out=self._rate)
        r -= self._rate
        if feedforward is not None and rate is not None:
            r += feedforward + self.kd * rate
