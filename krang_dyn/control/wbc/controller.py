"""The whole-body controller: commands become tasks, and each tick one QP gives the torques."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from krang_dyn import checks
from krang_dyn.analysis.equilibrium import Equilibrium, find_equilibrium
from krang_dyn.analysis.ground_reactions import DEFAULT_FRICTION
from krang_dyn.analysis.linearization import position_map, wheel_speeds, wheel_state_model
from krang_dyn.control.gains import wheel_lqr, wheel_torque_scale
from krang_dyn.control.wbc.constraints import Constraint, Friction, JointLimits, NoLiftOff, TorqueLimits
from krang_dyn.control.wbc.laws import BalanceLaw, DriveReference, measured_gain, measured_rates
from krang_dyn.control.wbc.qp import WholeBodyQP
from krang_dyn.control.wbc.state import WORLD, TickState, control_layout
from krang_dyn.control.wbc.tasks import (
    CenterOfMassTask,
    DriveTask,
    FrameTask,
    HeightTask,
    PostureTask,
    RegularizationTask,
    Task,
    WrenchTask,
)
from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.model.kinematics import frame_id
from krang_dyn.model.robot import WheeledRobot

DEFAULT_TORQUE_LIMIT = 150.0
"""Torque limit [N m] of an actuator whose URDF joint gives none (effort 0 or infinite)."""
DEFAULT_NORMAL_MARGIN = 30.0
"""Least normal force per wheel [N] by default (but at most :data:`NORMAL_MARGIN_SHARE` of a wheel's load)."""
NORMAL_MARGIN_SHARE = 0.2
"""Largest default normal margin as a share of each wheel's part of the robot's weight (a light robot's)."""
HEIGHT_SPEED = 0.1
"""Mean speed [m/s] of a :meth:`WholeBodyController.base_height` change whose duration is not given."""


class WrenchSource(Protocol):
    """What the controller reads its contact wrenches from.

    An environment element of :mod:`krang_dyn.sim.environment` stands for a force sensor.
    """

    def wrenches(self, robot: WheeledRobot, t: float, q: np.ndarray, u: np.ndarray) -> Mapping[str, np.ndarray]:
        """Frame name -> (6,) wrench on the robot (force [N]; torque [N m]), world-aligned."""
        ...


@dataclass(frozen=True)
class Tick:
    """What the last QP gave (for logging; tests judge the plant, not this).

    Attributes:
        t: [s].  udot: shape ``(n_speeds,)``.  tau: shape ``(n_torques,)`` [N m].
        normal: predicted normal forces, one per wheel (wheel order) [N].  iterations: ProxQP iterations.
        lean, lean_target: centre-of-mass lean about the axle and its target [rad] (NaN on a rigid chassis).
    """

    t: float
    udot: np.ndarray
    tau: np.ndarray
    normal: np.ndarray
    iterations: int
    lean: float
    lean_target: float


class WholeBodyController:
    """Balance, drive, reach, push and set the root's height with one QP per tick; a ``controller(t, q, u) -> tau``.

    Any robot on wheels: a balancing one (a passive pitch: Krang's motor mount, Upkie's
    free-flying root), a rigid chassis (TIAGo); the wheels' number and mounting are the
    model's (its speed map, input matrix and ground-force map).

    Args:
        robot: the controller's model (may differ from the simulated plant).
        posture: joint coordinates to hold (names as ``robot.coordinate_names``;
            missing ones 0); its equilibrium is where the balance gains are designed.
        period: the control period [s] the gains are designed for (pass the
            same ``control_period`` to ``simulate``).
        torque_limits: shape ``(n_torques,)`` [N m]; default from the URDF's
            effort limits, :data:`DEFAULT_TORQUE_LIMIT` where it gives none.
        mu: friction coefficient of the wheel contacts.  normal_margin: least
            normal force per wheel [N]; default :data:`DEFAULT_NORMAL_MARGIN`, or a fifth of
            each wheel's share of the weight if that is less (Upkie's 5.2 N).
        limit_horizon: look-ahead of the joint-limit bounds [s].  limit_braking: the
            deceleration [rad/s^2] a joint is kept able to stop with before its limit.
        sensors: wrench sources read as measured contact wrenches on the robot
            (e.g. the :class:`~krang_dyn.sim.environment.Wall` the hand pushes).
        reach_speed: mean hand speed of a reach whose duration is not given [m/s].
        drive_acceleration: rate [m/s^2, rad/s^2] at which the base target's speed and
            heading rate follow :meth:`drive`.

    Frames are named as in the model (``"left_ee"``) or by end-effector side (``"left"``).

    Raises:
        InvalidInputError: bad arguments.
        NoEquilibriumError: the posture has no balancing pitch.
    """

    def __init__(
        self,
        robot: WheeledRobot,
        posture: Mapping[str, float] | None = None,
        *,
        period: float = 1e-3,
        torque_limits: npt.ArrayLike | None = None,
        mu: float = DEFAULT_FRICTION,
        normal_margin: float | None = None,
        limit_horizon: float = 0.05,
        limit_braking: float = 20.0,
        sensors: Sequence[WrenchSource] = (),
        reach_speed: float = 0.25,
        drive_acceleration: float = 0.4,
    ) -> None:
        if not isinstance(robot, WheeledRobot):
            raise InvalidTypeError("robot", "a WheeledRobot", type(robot).__name__)
        self.robot = robot
        self.balancing = robot.unactuated_speed is not None
        """True for a robot balancing on its wheels (a passive pitch); False for a rigid
        chassis, whose base speeds are then driven directly (no balance task, no pitch row)."""
        self.posture = dict(checks.mapping(posture, "posture") if posture is not None else {})
        self.period = checks.positive(period, "period")
        self.mu = checks.positive(mu, "mu")
        mass = sum(inertia.mass for inertia in robot.model.inertias)
        gravity = -robot.model.gravity.linear[2]
        self.normal_margin = (
            min(DEFAULT_NORMAL_MARGIN, NORMAL_MARGIN_SHARE * mass * gravity / robot.n_wheels)
            if normal_margin is None
            else checks.real(normal_margin, "normal_margin")
        )
        if self.normal_margin < 0:
            raise InvalidInputError(
                "normal_margin", "a force >= 0 [N] (the least normal force per wheel)", normal_margin
            )
        self.limit_horizon = checks.positive(limit_horizon, "limit_horizon")
        self.limit_braking = checks.positive(limit_braking, "limit_braking")
        self.reach_speed = checks.positive(reach_speed, "reach_speed")
        self.drive_acceleration = checks.positive(drive_acceleration, "drive_acceleration")
        if isinstance(sensors, (str, bytes, Mapping)) or not isinstance(sensors, Sequence):
            raise InvalidTypeError("sensors", "a sequence of wrench sources", type(sensors).__name__)
        for k, sensor in enumerate(sensors):
            if not callable(getattr(sensor, "wrenches", None)):
                raise InvalidTypeError(
                    f"sensors[{k}]", "an object with wrenches(robot, t, q, u)", type(sensor).__name__
                )
        self.sensors = tuple(sensors)
        self.layout = control_layout(robot)
        """Where the controller finds the base speeds, joints and motors (a :class:`ControlLayout`)."""
        n, m = robot.n_speeds, robot.n_torques
        self.torque_limits = (
            self._default_torque_limits() if torque_limits is None else checks.vector(torque_limits, m, "torque_limits")
        )
        if (self.torque_limits <= 0).any():
            raise InvalidInputError("torque_limits", "entries > 0", self.torque_limits.tolist())

        if robot.layout.heading is None:
            raise InvalidInputError(
                "robot",
                "a robot with a heading speed (turning on its wheels)",
                f"{robot.name!r} with speeds {robot.speed_names}",
            )
        self._state = TickState(robot, self.layout)
        self.equilibrium: Equilibrium | None = None
        """The posture's balancing configuration (None on a rigid chassis)."""
        self._reference = DriveReference(self.drive_acceleration)
        self._law: BalanceLaw | None = None
        motion: list[Task] = [RegularizationTask(n, m)]
        if self.balancing:
            self.equilibrium = find_equilibrium(robot, self.posture)
            q = self.equilibrium.q
            model_gain = wheel_lqr(
                wheel_state_model(robot, self.equilibrium), period=self.period, torque_scale=wheel_torque_scale(robot)
            ).gain
            # The model's wheel states are position_map's of the chart displacement, the law's its
            # own measures (the lean for the pitch): P R^-1 carries the one onto the other.
            free = wheel_speeds(robot)
            model_rates = position_map(robot, q)[np.ix_(free, free)]
            self.gain = measured_gain(model_gain, self._measured_rates(q).dot(np.linalg.inv(model_rates)))
            """The balance LQR's gain on the measured wheel states, shape ``(n_wheels, 6)``."""
            wheel_inputs = robot.input_matrix(q)[:, list(self.layout.wheel_torques)]
            forward, heading = wheel_inputs[self.layout.forward], wheel_inputs[self.layout.heading]
            self._law = BalanceLaw(self.gain, self._reference, mass, gravity, forward)
            motion.append(CenterOfMassTask(self._law, self.layout, m, forward / np.abs(forward).max()))
            motion.append(DriveTask(self._reference, self.layout, n, m, self._law, heading / np.abs(heading).max()))
            posture_coordinates = self.equilibrium.coordinates
        else:
            self.gain = np.zeros((robot.n_wheels, 6))
            motion.append(DriveTask(self._reference, self.layout, n, m))
            posture_coordinates = robot.coordinates(robot.configuration(self.posture))
        target = np.array([posture_coordinates[robot.speed_names[k]] for k in self.layout.joints])

        self._motion_tasks = tuple(motion)
        self._posture_task = PostureTask(self.layout, robot.model, target, n)
        self._frames: dict[str, FrameTask] = {}
        self._pushes: dict[str, WrenchTask] = {}
        self._height: HeightTask | None = None
        self._tasks: tuple[Task, ...] | None = None  # of the tick, in order; None after a command changes them
        n_wheels = self._state.n_wheels
        self._joint_limits = JointLimits(
            self.layout, robot.model, self.limit_horizon, self.limit_braking, self.period, n
        )
        self._constraints: tuple[Constraint, ...] = (
            NoLiftOff(self.normal_margin, n_wheels),
            Friction(self.mu, n_wheels),
            TorqueLimits(self.torque_limits),
            self._joint_limits,
        )
        self._qp = WholeBodyQP(n, self._state.n_equalities, sum(constraint.size for constraint in self._constraints))
        self.last: Tick | None = None

    def _measured_rates(self, q: np.ndarray) -> np.ndarray:
        """``P`` of :func:`~krang_dyn.control.wbc.laws.measured_gain` at ``q``, shape ``(3, 3)``."""
        state, layout = TickState(self.robot, self.layout), self.layout
        columns = []
        for k in (layout.forward, layout.heading, layout.pitch):
            u = np.zeros(self.robot.n_speeds)
            u[k] = 1.0
            state.update(0.0, q, u, {})
            columns.append(measured_rates(state))
        return np.column_stack(columns)

    @property
    def start_configuration(self) -> np.ndarray:
        """Where to start a run, shape ``(model.nq,)``.

        The posture's equilibrium (balancing robot) or the posture itself (rigid chassis).
        """
        if self.equilibrium is not None:
            return self.equilibrium.q.copy()
        return self.robot.configuration(self.posture)

    # -- commands -----------------------------------------------------------------------------

    def reach(self, frame: str, position: npt.ArrayLike, duration: float | None = None) -> None:
        """Bring ``frame``'s origin to the world ``position`` (shape ``(3,)`` [m]).

        It follows a minimum-jerk path of ``duration`` [s] (default: distance / ``reach_speed``,
        at least 0.5 s), then hold it; its orientation is held at its value at the first
        tick after the call (kept from an earlier reach of the same frame).  A push of the
        frame ends.
        """
        index, name = self._frame(frame)
        target = checks.vector(position, 3, "position").copy()
        if duration is not None:
            duration = checks.positive(duration, "duration")
        earlier = self._frames.get(name)
        self._pushes.pop(name, None)
        self._frames[name] = FrameTask(
            name,
            index,
            target=target,
            duration=duration,
            reach_speed=self.reach_speed,
            rotation=None if earlier is None else earlier.rotation,
        )
        self._tasks = None

    def push(self, frame: str, force: npt.ArrayLike) -> None:
        """Make ``frame`` apply ``force`` (shape ``(3,)`` [N], world axes) on the environment.

        The frame's motion across the force and its orientation are held.
        """
        index, name = self._frame(frame)
        vector = checks.vector(force, 3, "force").copy()
        if not vector.any():
            raise InvalidInputError("force", "a nonzero force", vector.tolist())
        push = WrenchTask(name, index, vector, self.period, measured=bool(self.sensors))
        self._pushes[name] = push
        self._frames[name] = FrameTask(name, index, free_direction=push.direction)
        self._tasks = None

    def release(self, frame: str) -> None:
        """Drop every task of ``frame`` (it returns to the posture)."""
        _, name = self._frame(frame)
        self._frames.pop(name, None)
        self._pushes.pop(name, None)
        self._tasks = None

    def drive(self, speed: float, heading_rate: float) -> None:
        """Move the base's target forward at ``speed`` [m/s], turning at ``heading_rate`` [rad/s].

        The rates ramp at ``drive_acceleration``.
        """
        self._reference.commanded = (checks.real(speed, "speed"), checks.real(heading_rate, "heading_rate"))

    def base_height(self, height: float, duration: float | None = None) -> None:
        """Bring the root link's height above the ground to ``height`` [m], then hold it.

        The root joint frame's origin, world z (the ground is the plane z = 0), follows a
        minimum-jerk path of ``duration`` [s] (default: the change from its height at the call /
        :data:`HEIGHT_SPEED`, at least 0.5 s) from its height at the first tick after the call; a
        later call starts a new path from where the root is then.  For a wheel-legged robot
        (Upkie: a crouch).

        The posture's joints follow along the same path to the least change of them that puts
        the root at ``height`` (:meth:`posture_at_height`): a posture left where it was would pull
        against the height, and two legs can ease that pull by parting (on Upkie the legs' asymmetry
        grew e-fold every 0.3 s after a 5 cm crouch).

        Raises:
            InvalidInputError: ``height`` is not a positive number, or the robot's root cannot
                move vertically (a two-wheeled base's planar root, a rigid chassis on wheels).
        """
        height = checks.positive(height, "height")
        if duration is not None:
            duration = checks.positive(duration, "duration")
        q = self.start_configuration if self._state.tick == 0 else self._state.q
        vertical = self.robot.core.frame_jacobian(q, self._state.root_frame, WORLD)[2]
        if np.abs(vertical).max() <= 1e-9:
            raise InvalidInputError(
                "robot",
                "a robot whose root link can move vertically (a wheel-legged robot)",
                f"{self.robot.name!r}, whose {self.robot.root} root stays at its height",
            )
        now = float(self.robot.frame_placement(q, self.robot.model.frames[self._state.root_frame].name).translation[2])
        if duration is None:
            duration = max(0.5, abs(height - now) / HEIGHT_SPEED)
        self._height = HeightTask(self._state.root_frame, height, duration)
        self._posture_task.move_to(self.posture_at_height(q, height), duration)
        self._tasks = None

    def posture_at_height(self, q: np.ndarray, height: float, iterations: int = 20) -> np.ndarray:
        """The posture's joint targets moved least (in norm) so that the root is at ``height`` [m].

        Gauss-Newton on the root's height above the ground of the posture (the root's pose and the
        other coordinates those of ``q``, the wheels put on the ground), with central differences,
        each step halved until the height error shrinks and kept within the joint limits.  Returns
        the targets, shape ``(len(layout.joints),)``, in the order of the posture task's; where the
        descent cannot reach the height within the limits, the posture where it stops (never one
        further from the height than the posture it started from).

        Raises:
            InvalidInputError: ``height`` not a positive number, ``iterations`` not a positive int.
        """
        height = checks.positive(height, "height")
        if not isinstance(iterations, int) or isinstance(iterations, bool) or iterations < 1:
            raise InvalidInputError("iterations", "a positive int", repr(iterations))
        q = self.robot.check_configuration(q)
        robot, frame = self.robot, self.robot.model.frames[self._state.root_frame].name
        names = [robot.speed_names[k] for k in self.layout.joints]
        coordinates = robot.coordinates(q)
        low, high = self._joint_limits.low, self._joint_limits.high

        def error_of(values: np.ndarray) -> float:
            grounded = robot.on_ground(robot.configuration({**coordinates, **dict(zip(names, values, strict=True))}))
            return height - float(robot.frame_placement(grounded, frame).translation[2])

        target = self._posture_task.target.copy()
        error = error_of(target)
        step = 1e-6
        for _ in range(iterations):
            if abs(error) < 1e-7:
                break
            gradient = np.array(
                [(error_of(target - step * e) - error_of(target + step * e)) / (2 * step) for e in np.eye(len(target))]
            )
            norm = gradient.dot(gradient)
            if norm == 0.0:
                break
            change = gradient * (error / norm)
            for _ in range(30):  # halve the step until the error shrinks: the closest height within the limits
                trial = np.clip(target + change, low, high)
                trial_error = error_of(trial)
                if abs(trial_error) < abs(error):
                    break
                change *= 0.5
            else:
                break
            target, error = trial, trial_error
        return target

    @property
    def base_height_target(self) -> float:
        """The root link's target height above the ground [m] of :meth:`base_height`, NaN if none."""
        return math.nan if self._height is None else self._height.height

    @property
    def base_target(self) -> np.ndarray:
        """Where the base is told to be now: world ``(X0, Y0)`` [m] of the moving target.

        NaN before the first tick (the target starts where the robot is then).
        """
        position = self._reference.position
        return np.full(2, np.nan) if position is None else position.copy()

    # -- the tick -----------------------------------------------------------------------------

    def __call__(self, t: float, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Torques ``tau`` (shape ``(n_torques,)`` [N m]) of one QP at time ``t`` [s] and state ``(q, u)``.

        Raises:
            InfeasibleControlError: the QP has no solution.
        """
        robot, state = self.robot, self._state
        q = robot.check_configuration(q)
        u = checks.vector(u, robot.n_speeds, "u")
        t = checks.real(t, "t")
        state.update(t, q, u, self._expected_wrenches(t, q, u))
        self._reference.advance(state)
        tasks = self._tasks
        if tasks is None:  # the commands changed the set of tasks: the QP allocates its rows anew
            tasks = self._tasks = (
                *self._motion_tasks,
                *self._frames.values(),
                *self._pushes.values(),
                *(() if self._height is None else (self._height,)),
                self._posture_task,
            )
        udot = self._qp.solve(state, tasks, self._constraints)
        tau = state.torques(udot)
        if not math.isfinite(tau.dot(tau)):  # checked inputs, yet no finite torques: say which task
            raise InvalidInputError(
                "WholeBodyController output",
                f"finite torques of magnitude at most {checks.MAGNITUDE_LIMIT:g}",
                tau.tolist(),
                f"at t = {t:.6g} s: {self._non_finite(state, tasks)}",
            )
        law = self._law
        self.last = Tick(
            t,
            udot,
            tau.copy(),
            state.ground_forces(udot)[:, 2],
            self._qp.iterations,
            math.nan if law is None else law.lean,
            math.nan if law is None else law.lean_target,
        )
        return tau

    def _expected_wrenches(self, t: float, q: np.ndarray, u: np.ndarray) -> dict[str, np.ndarray]:
        """Wrenches on the robot (frame -> (6,), world axes) the controller expects.

        From the sensors or, without sensors, the reactions of the commanded forces.
        """
        expected: dict[str, np.ndarray] = {}
        for k, sensor in enumerate(self.sensors):
            source = f"sensors[{k}].wrenches(...)"
            readings = checks.mapping(sensor.wrenches(self.robot, t, q, u), source)
            for name, wrench in readings.items():
                if not isinstance(name, str) or not self.robot.model.existFrame(name):
                    raise InvalidInputError(source, "frame names of the model as keys", repr(name), f"at t = {t:.6g} s")
                value = checks.vector(wrench, 6, f"{source}[{name!r}]")
                expected[name] = expected.get(name, np.zeros(6)) + value
        if not self.sensors:
            for name, push in self._pushes.items():
                expected[name] = expected.get(name, np.zeros(6)) + push.reaction()
        return expected

    @staticmethod
    def _non_finite(state: TickState, tasks: Sequence[Task]) -> str:
        """Which task's rows are not finite (the cause of a non-finite output), in words."""
        bad = []
        for task in tasks:
            try:
                rows = task.rows(state)
            except Exception as error:  # noqa: BLE001 -- a diagnosis: report the task's failure as its cause
                bad.append(f"{type(task).__name__} raised {type(error).__name__}: {error}")
                continue
            if not all(np.isfinite(np.asarray(part, dtype=float)).all() for part in rows if part is not None):
                bad.append(type(task).__name__)
        return f"non-finite rows in {bad}" if bad else "the QP returned non-finite accelerations from finite rows"

    def _frame(self, frame: str) -> tuple[int, str]:
        """Pinocchio id and model name of a frame (a model frame name or an end-effector side)."""
        index = frame_id(self.robot, frame)
        return index, self.robot.model.frames[index].name

    def _default_torque_limits(self) -> np.ndarray:
        robot, model, layout = self.robot, self.robot.model, self.layout
        joints = np.zeros(robot.n_torques, dtype=int)
        joints[list(layout.wheel_torques)] = robot.wheel_joint_ids
        joints[list(layout.joint_torques)] = layout.joint_ids
        limits = np.array([model.effortLimit[model.joints[int(j)].idx_v] for j in joints])
        return np.where((limits > 0) & (limits < 1e300), limits, DEFAULT_TORQUE_LIMIT)
