r"""Whole-body control: one quadratic program per tick for the accelerations and the torques.

Each call ``controller(t, q, u)`` solves, with proxsuite's ProxQP (dense, warm
started from the previous tick: the QP object is kept and updated),

.. math::

    \min_{\dot u, \tau} \sum_k w_k \| T_k x - t_k \|^2 + \epsilon \|x\|^2, \quad x = (\dot u, \tau)

subject to

* the reduced dynamics, every row including the unactuated pitch row:
  ``A(q) udot + C(q, u) u + Q(q) = B tau + sum_k J_k^T w_k`` (``w_k``: the
  wrenches the controller expects on the robot: measured by its sensors, or,
  without a sensor, the reactions of the forces it commands);
* torque limits ``|tau| <= torque_limits``;
* joint position and velocity limits turned into acceleration bounds over a
  look-ahead ``limit_horizon``: ``q + qdot h + udot h^2 / 2`` stays inside the
  position limits, ``qdot + udot h`` inside the velocity limits, and after one
  period each joint can still stop before its limit braking at ``limit_braking``;
* the wheel contacts, with the ground forces of
  :mod:`krang_dyn.analysis.ground_reactions` written as affine functions of
  ``(udot, tau)``: each normal force ``>= normal_margin`` and the friction
  pyramid inscribed in the cone, ``|longitudinal_i| <= mu/sqrt 2 N_i`` and
  ``|lateral total| <= mu/sqrt 2 (N_L + N_R)`` (the lateral force is split in
  proportion to the normal loads, so each wheel stays inside its cone).

Tasks and their weights (each level ~100 times the next, so that a lower task
only uses what the higher ones leave; rows are scaled to comparable units):

1. balance (``BALANCE``): the wheel torques' sum follows a discrete-time LQR
   (zero-order hold at ``period``, ``scipy.signal.cont2discrete`` and
   ``scipy.linalg.solve_discrete_are``) of the wheel-state model at the
   posture's equilibrium.  Its pitch state is the *lean* of the centre of mass
   about the axle, so moving an arm moves the balance point; the target lean
   and a feed-forward wheel torque balance the expected external wrenches;
2. heading and forward motion (``HEADING``): the torques' difference from the
   same LQR (heading and its rate); the forward target (position and speed
   along the heading) is part of the balance error, moved by :meth:`drive`;
3. end effectors (``END_EFFECTOR``): position (``reach``, minimum-jerk path,
   PD about it) and orientation (held at its value when the task began,
   weight ``ORIENTATION``); ``push`` replaces the position rows along the
   force's direction by a force law (PI on the force error, damping on the
   speed along it);
4. posture (``POSTURE``): PD of every actuated tree joint to ``posture``.

A robot with a rigid chassis (casters, ``motor_mount_joint=None``: TIAGo,
Stretch) has no pitch to balance: there is no unactuated row, and tasks 1 and 2
become PD laws on the base accelerations ``udot_x`` and ``udot_psi`` towards the
drive reference (bandwidth ``BASE_BANDWIDTH``), with the same weights.

A QP without a solution raises :class:`~krang_dyn.errors.InfeasibleControlError`
(no fallback: a torque that the ground cannot give is never returned).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt
import pinocchio as pin
import proxsuite  # type: ignore[import-untyped]
import scipy.linalg
import scipy.signal

from krang_dyn import checks
from krang_dyn.analysis.equilibrium import Equilibrium, actuated_tree_speeds, find_equilibrium
from krang_dyn.analysis.ground_reactions import DEFAULT_FRICTION
from krang_dyn.analysis.linearization import wheel_state_model
from krang_dyn.control.gains import DEFAULT_STATE_SCALES, DEFAULT_TORQUE_SCALE
from krang_dyn.errors import InfeasibleControlError, InvalidInputError
from krang_dyn.model.kinematics import frame_id
from krang_dyn.model.planar import heading, wrap_angle
from krang_dyn.model.robot import WheeledRobot

BASE_BANDWIDTH = 2.0
"""Bandwidth [rad/s] of a rigid chassis's base drive (no balance to keep)."""
BALANCE, HEADING, END_EFFECTOR, ORIENTATION, POSTURE = 1e3, 1e1, 1.0, 0.03, 2e-4
"""Task weights (see the module docstring)."""
REGULARIZATION = 1e-6
DEFAULT_TORQUE_LIMIT = 150.0
"""Torque limit [N m] of an actuator whose URDF joint gives none (effort 0 or infinite)."""


class WrenchSource(Protocol):
    """What the controller reads its contact wrenches from.

    An environment element of :mod:`krang_dyn.sim.environment` stands for a force sensor.
    """

    def wrenches(self, robot: WheeledRobot, t: float, q: np.ndarray, u: np.ndarray) -> Mapping[str, np.ndarray]:
        """Frame name -> (6,) wrench on the robot (force [N]; torque [N m]), world-aligned."""
        ...


@dataclass
class _FrameTask:
    """Targets of one frame: a path to a position, a held orientation, maybe a force."""

    frame: str
    frame_id: int
    target: np.ndarray | None = None  # final position [m], world
    duration: float | None = None
    force: np.ndarray | None = None  # force the frame applies on the environment [N], world
    start_time: float | None = None  # set at the first tick after the command
    start: np.ndarray | None = None
    rotation: np.ndarray | None = None
    force_integral: float = 0.0


@dataclass(frozen=True)
class Tick:
    """What the last QP gave (for logging; tests judge the plant, not this).

    Attributes:
        t: [s].  udot: shape ``(n_speeds,)``.  tau: shape ``(n_torques,)`` [N m].
        normal: predicted normal forces (left, right) [N].  iterations: ProxQP iterations.
        lean, lean_target: centre-of-mass lean about the axle and its target [rad].
    """

    t: float
    udot: np.ndarray
    tau: np.ndarray
    normal: np.ndarray
    iterations: int
    lean: float
    lean_target: float


class WholeBodyController:
    """Balance, drive, reach and push with one QP per tick; a ``controller(t, q, u) -> tau``.

    Args:
        robot: the controller's model (may differ from the simulated plant).
        posture: joint coordinates to hold (names as ``robot.coordinate_names``;
            missing ones 0); its equilibrium is where the balance gains are designed.
        period: the control period [s] the gains are designed for (pass the
            same ``control_period`` to ``simulate``).
        torque_limits: shape ``(n_torques,)`` [N m]; default from the URDF's
            effort limits, :data:`DEFAULT_TORQUE_LIMIT` where it gives none.
        mu: friction coefficient of the wheel contacts.  normal_margin: least
            normal force per wheel [N].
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

    def __init__(self, robot: WheeledRobot, posture: Mapping[str, float] | None = None, *, period: float = 1e-3,
                 torque_limits: npt.ArrayLike | None = None, mu: float = DEFAULT_FRICTION,
                 normal_margin: float = 30.0, limit_horizon: float = 0.05, limit_braking: float = 20.0,
                 sensors: Sequence[WrenchSource] = (), reach_speed: float = 0.25,
                 drive_acceleration: float = 0.4) -> None:
        self.robot = robot
        self.balancing = robot.unactuated_speed is not None
        """True for a robot balancing on its wheels (a passive pitch joint); False for a rigid
        chassis, whose base speeds are then driven directly (no balance task, no pitch row)."""
        self.posture = dict(checks.mapping(posture, "posture") if posture is not None else {})
        self.period = checks.positive(period, "period")
        self.mu = checks.positive(mu, "mu")
        self.normal_margin = checks.real(normal_margin, "normal_margin")
        self.limit_horizon = checks.positive(limit_horizon, "limit_horizon")
        self.limit_braking = checks.positive(limit_braking, "limit_braking")
        self.reach_speed = checks.positive(reach_speed, "reach_speed")
        self.drive_acceleration = checks.positive(drive_acceleration, "drive_acceleration")
        self.sensors = tuple(sensors)
        n, m = robot.n_speeds, robot.n_torques
        self.torque_limits = self._default_torque_limits() if torque_limits is None else \
            checks.vector(torque_limits, m, "torque_limits")
        if (self.torque_limits <= 0).any():
            raise InvalidInputError("torque_limits", "entries > 0", self.torque_limits.tolist())

        self.equilibrium: Equilibrium | None = None
        """The posture's balancing configuration (None on a rigid chassis)."""
        if self.balancing:
            self.equilibrium = find_equilibrium(robot, self.posture)
            self.gain = _discrete_lqr_gain(robot, self.equilibrium, self.period)
            posture_coordinates = self.equilibrium.coordinates
        else:
            self.gain = np.zeros((2, 6))
            posture_coordinates = robot.coordinates(robot.configuration(self.posture))
        self._joints = actuated_tree_speeds(robot)
        self._posture_target = np.array([posture_coordinates[robot.speed_names[k]] for k in self._joints])
        self._posture_kp, self._posture_kd = 100.0, 20.0
        self._joint_q_index, self._joint_low, self._joint_high, self._joint_vmax = self._joint_limits()

        model = robot.model
        self._mass = sum(inertia.mass for inertia in model.inertias)
        self._g = -model.gravity.linear[2]
        G = robot.base.constraint_jacobian  # type: ignore[union-attr]
        self._actuated_rows = np.array([k for k in range(n) if k != robot.unactuated_speed])
        self._actuated_inverse = np.linalg.inv(robot.input_matrix(robot.configuration())[self._actuated_rows])
        self._multiplier_map = np.linalg.solve(G @ G.T, G)  # lambda = W (rnea - tau_full - f_ext)
        self._data = model.createData()
        self._multiplier_torques = self._multiplier_map @ robot.full_input_matrix
        self._speed_map_t = np.ascontiguousarray(robot.speed_map(robot.configuration()).T)
        self._zero_nv = np.zeros(model.nv)
        self._eye = np.eye(n)
        self._unbounded = np.full(8, 1e20)
        self._joint_rows = np.zeros((len(self._joints), n))
        self._joint_rows[np.arange(len(self._joints)), self._joints] = 1.0

        self._frames: dict[str, _FrameTask] = {}
        self._speed, self._heading_rate = 0.0, 0.0  # commanded
        self._speed_ref, self._heading_rate_ref = 0.0, 0.0  # ramped
        self._position_ref: np.ndarray | None = None
        self._heading_ref = 0.0
        self._last_t: float | None = None
        self._qp = self._new_qp()
        self._initialized = False
        self.last: Tick | None = None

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
        tick after the call (kept from an earlier reach of the same frame).
        """
        index = frame_id(self.robot, frame)
        frame = self.robot.model.frames[index].name
        target = checks.vector(position, 3, "position").copy()
        if duration is not None:
            duration = checks.positive(duration, "duration")
        task = self._frames.get(frame)
        self._frames[frame] = _FrameTask(frame, index, target=target, duration=duration,
                                         rotation=None if task is None else task.rotation)

    def push(self, frame: str, force: npt.ArrayLike) -> None:
        """Make ``frame`` apply ``force`` (shape ``(3,)`` [N], world axes) on the environment.

        The frame's motion across the force and its orientation are held.
        """
        index = frame_id(self.robot, frame)
        frame = self.robot.model.frames[index].name
        vector = checks.vector(force, 3, "force").copy()
        if not vector.any():
            raise InvalidInputError("force", "a nonzero force", vector.tolist())
        self._frames[frame] = _FrameTask(frame, index, force=vector)

    def release(self, frame: str) -> None:
        """Drop every task of ``frame`` (it returns to the posture)."""
        self._frames.pop(self.robot.model.frames[frame_id(self.robot, frame)].name, None)

    def drive(self, speed: float, heading_rate: float) -> None:
        """Move the base's target forward at ``speed`` [m/s], turning at ``heading_rate`` [rad/s].

        The rates ramp at ``drive_acceleration``.
        """
        self._speed = checks.real(speed, "speed")
        self._heading_rate = checks.real(heading_rate, "heading_rate")

    @property
    def base_target(self) -> np.ndarray:
        """Where the base is told to be now: world ``(X0, Y0)`` [m] of the moving target.

        NaN before the first tick (the target starts where the robot is then).
        """
        return np.full(2, np.nan) if self._position_ref is None else self._position_ref.copy()

    # -- the tick -----------------------------------------------------------------------------

    def __call__(self, t: float, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Torques ``tau`` (shape ``(n_torques,)`` [N m]) of one QP at time ``t`` [s] and state ``(q, u)``.

        Raises:
            InfeasibleControlError: the QP has no solution.
        """
        robot, model, data = self.robot, self.robot.model, self._data
        q = robot.check_configuration(q)
        u = checks.vector(u, robot.n_speeds, "u")
        t = checks.real(t, "t")
        S, St = self._speed_map_t.T, self._speed_map_t
        v = S @ u
        self._advance_reference(t, q)

        # Full-model terms at (q, v) with vdot = 0; the reduced ones are their projections
        # (S is constant): A = S^T M S, C u + Q = S^T nle(q, S u).
        pin.forwardKinematics(model, data, q, v, self._zero_nv)
        pin.updateFramePlacements(model, data)
        pin.computeJointJacobians(model, data, q)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        h_full = pin.nonLinearEffects(model, data, q, v)
        pin.dccrba(model, data, q, v)  # centroidal map Ag and its rate: dh_G/dt = Ag vdot + dAg v
        AgS = data.Ag @ S
        dhg0 = data.dAg @ v
        com = pin.centerOfMass(model, data, q, False)
        MS = M @ S
        A = St @ MS
        h = St @ h_full

        expected = self._expected_wrenches(t, q, u)
        external_full = np.zeros(model.nv)
        for name, wrench in expected.items():
            J_full = pin.getFrameJacobian(model, data, model.getFrameId(name), pin.LOCAL_WORLD_ALIGNED)
            external_full += J_full.T @ wrench
        external = St @ external_full

        # The actuated rows of the dynamics give the torques, tau = T udot + t0; only the
        # unactuated (pitch) row stays an equality, on udot alone.
        rows = self._actuated_rows
        T = self._actuated_inverse @ A[rows]
        t0 = self._actuated_inverse @ (h - external)[rows]
        B = robot.input_matrix(q)
        p = robot.unactuated_speed
        if self.balancing:
            eq_matrix = (A[p] - B[p] @ T)[None, :]
            eq_vector = np.array([external[p] - h[p] + B[p] @ t0])
        else:
            eq_matrix, eq_vector = np.zeros((0, robot.n_speeds)), np.zeros(0)

        # Ground forces, affine in udot (krang_dyn.analysis.ground_reactions, term by term).
        e_x, e_y = np.array([q[2], q[3], 0.0]), np.array([-q[3], q[2], 0.0])
        root = data.oMi[1].translation
        W = self._multiplier_map
        lam_u = W @ MS - self._multiplier_torques @ T  # lambda = W (M S udot + h - B_full tau - f_ext)
        lam_0 = W @ (h_full - external_full) - self._multiplier_torques @ t0
        force_ext, moment_ext = np.zeros(3), np.zeros(3)
        for name, wrench in expected.items():
            point = data.oMf[model.getFrameId(name)].translation
            force_ext += wrench[:3]
            moment_ext += np.cross(point - com, wrench[:3]) + wrench[3:]
        half = 0.5 * robot.track_width
        arm_y = np.array([half, -half]) + (root - com) @ e_y
        height = root[2] - com[2]
        inverse = np.array([[arm_y[1], -1.0], [-arm_y[0], 1.0]]) / (arm_y[1] - arm_y[0])  # of [[1, 1], arm_y]
        normal_u = inverse @ np.vstack((AgS[2], e_x @ AgS[3:] + height * lam_u[0]))
        normal_0 = inverse @ np.array([dhg0[2] + self._mass * self._g - force_ext[2],
                                       e_x @ (dhg0[3:] - moment_ext) + height * lam_0[0]])
        mu = self.mu / math.sqrt(2.0)
        total_u, total_0 = normal_u.sum(0), normal_0.sum()
        contact_u = np.vstack((normal_u, mu * normal_u - lam_u[1:3], mu * normal_u + lam_u[1:3],
                               mu * total_u - lam_u[0], mu * total_u + lam_u[0]))
        contact_0 = np.concatenate((normal_0 - self.normal_margin, mu * normal_0 - lam_0[1:3],
                                    mu * normal_0 + lam_0[1:3], [mu * total_0 - lam_0[0], mu * total_0 + lam_0[0]]))
        accel_low, accel_high = self._acceleration_bounds(q, u)
        in_matrix = np.vstack((contact_u, T, self._joint_rows))
        in_low = np.concatenate((-contact_0, -self.torque_limits - t0, accel_low))
        in_high = np.concatenate((self._unbounded, self.torque_limits - t0, accel_high))

        # Cost: sum of w ||rows udot - target||^2, the torque rows through tau = T udot + t0.
        scale = DEFAULT_TORQUE_SCALE
        H = REGULARIZATION * (self._eye + T.T @ T / scale**2)
        g = REGULARIZATION * T.T @ t0 / scale**2

        def add(rows_: np.ndarray, target: np.ndarray, weight: float) -> None:
            nonlocal H, g
            H = H + weight * rows_.T @ rows_
            g = g - weight * rows_.T @ target

        if self.balancing:
            wheel_torques, lean, lean_target = self._wheel_law(q, u, com, AgS[:3] @ u / self._mass, root, e_x,
                                                              expected)
            add(((T[0] + T[1]) / scale)[None, :], np.array([(wheel_torques.sum() - t0[0] - t0[1]) / scale]),
                BALANCE)
            add(((T[1] - T[0]) / scale)[None, :],
                np.array([(wheel_torques[1] - wheel_torques[0] - t0[1] + t0[0]) / scale]), HEADING)
        else:
            lean = lean_target = math.nan
            forward, turning = self._base_law(q, u, root, e_x)
            add(self._eye[:1], np.array([forward]), BALANCE)
            add(self._eye[1:2], np.array([turning]), HEADING)
        for task in self._frames.values():
            J = pin.getFrameJacobian(model, data, task.frame_id, pin.LOCAL_WORLD_ALIGNED) @ S
            drift = pin.getFrameClassicalAcceleration(model, data, task.frame_id, pin.LOCAL_WORLD_ALIGNED).vector
            linear, angular = self._frame_accelerations(t, task, data.oMf[task.frame_id], J @ u, expected)
            add(J[:3], linear - drift[:3], END_EFFECTOR)
            add(J[3:], angular - drift[3:], END_EFFECTOR * ORIENTATION)
        posture_accel = self._posture_kp * (self._posture_target - q[self._joint_q_index]) \
            - self._posture_kd * u[self._joints]
        H[self._joints, self._joints] += POSTURE
        g[self._joints] -= POSTURE * posture_accel

        udot = self._solve(t, H, g, eq_matrix, eq_vector, in_matrix, in_low, in_high)
        tau = T @ udot + t0
        self.last = Tick(t, udot, tau.copy(), normal_u @ udot + normal_0, int(self._qp.results.info.iter),
                         lean, lean_target)
        return tau

    # -- pieces of the tick -------------------------------------------------------------------

    def _solve(self, t, H, g, A, b, C, low, high) -> np.ndarray:
        qp = self._qp
        if not self._initialized:
            qp.init(H, g, A, b, C, low, high)
            self._initialized = True
        else:
            qp.update(H, g, A, b, C, low, high)
        qp.solve()
        info = qp.results.info
        x = qp.results.x
        residual = float(info.pri_res)
        if info.status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED or not np.isfinite(x).all() \
                or residual > 1e-4:
            status = str(info.status).split(".")[-1]
            self._qp, self._initialized = self._new_qp(), False  # a later tick starts cold, on a fresh solver
            raise InfeasibleControlError("the whole-body QP has no solution within the constraints "
                                         "(dynamics, torque and joint limits, wheel contacts)", t, status, residual)
        return x.copy()

    def _new_qp(self):
        """ProxQP (dense) for udot: one equality (the pitch row), contact, torque and joint-limit rows."""
        qp = proxsuite.proxqp.dense.QP(self.robot.n_speeds, 1 if self.balancing else 0,
                                       8 + self.robot.n_torques + len(self._joints))
        qp.settings.eps_abs = 1e-6
        qp.settings.max_iter = 500  # a few tens suffice when a solution exists; more only delays the error
        qp.settings.max_iter_in = 100
        qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        qp.settings.verbose = False
        return qp

    def _expected_wrenches(self, t: float, q: np.ndarray, u: np.ndarray) -> dict[str, np.ndarray]:
        """Wrenches on the robot (frame -> (6,), world axes) the controller expects.

        From the sensors or, without sensors, the reactions of the commanded forces.
        """
        measured: dict[str, np.ndarray] = {}
        for sensor in self.sensors:
            for name, wrench in sensor.wrenches(self.robot, t, q, u).items():
                measured[name] = measured.get(name, np.zeros(6)) + np.asarray(wrench, dtype=float)
        if not self.sensors:
            for task in self._frames.values():
                if task.force is not None:
                    reaction = np.concatenate((-task.force, np.zeros(3)))
                    measured[task.frame] = measured.get(task.frame, np.zeros(6)) + reaction
        return measured

    def _frame_accelerations(self, t: float, task: _FrameTask, placement: pin.SE3, velocity: np.ndarray,
                             expected: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Desired (linear, angular) accelerations of a frame [m/s^2, rad/s^2], world axes."""
        kp, kd = 100.0, 20.0
        position = placement.translation
        if task.start_time is None:
            task.start_time, task.start = t, position.copy()
            if task.rotation is None:
                task.rotation = placement.rotation.copy()
            if task.target is not None and task.duration is None:
                task.duration = max(0.5, float(np.linalg.norm(task.target - position)) / self.reach_speed)
        angular = kp * pin.log3(task.rotation @ placement.rotation.T) - kd * velocity[3:]
        start = task.start
        if task.force is None:
            target, duration = task.target, task.duration
            assert target is not None and duration is not None  # a reach task has both (set above)
            s, s_dot, s_ddot = _minimum_jerk(t - task.start_time, duration)
            path = start + s * (target - start)
            return (s_ddot * (target - start) + kp * (path - position)
                    + kd * (s_dot * (target - start) - velocity[:3])), angular
        # Across the force: hold the position where the push began; along it: a force law.
        magnitude = float(np.linalg.norm(task.force))
        n = task.force / magnitude
        across = np.eye(3) - np.outer(n, n)
        linear = across @ (kp * (start - position) - kd * velocity[:3])
        if self.sensors:  # measured; a frame the sensors do not report applies nothing
            wrench = expected.get(task.frame)
            applied = 0.0 if wrench is None else -float(n @ wrench[:3])
        else:  # feed-forward: the commanded force is assumed to be there
            applied = magnitude
        error = magnitude - applied
        task.force_integral += error * self.period
        along = 0.02 * error + 0.05 * task.force_integral - 15.0 * float(n @ velocity[:3])
        return linear + along * n, angular

    def _wheel_law(self, q, u, com, com_velocity, root, e_x, expected):
        """Wheel torques (left, right) of the discrete LQR, the lean and its target [rad]."""
        robot = self.robot
        axle = root + np.array([0.0, 0.0, robot.wheel_radius])
        d = com - axle
        dx, dz = float(d @ e_x), float(d[2])
        ddx, ddz = float(com_velocity @ e_x) - u[0], float(com_velocity[2])
        lean = math.atan2(dx, dz)
        lean_rate = (dz * ddx - dx * ddz) / (dx * dx + dz * dz)
        # Static balance of the expected wrenches about the contact line: m g x_c + sum (r x F)_y + tau_y = 0.
        e_y = np.array([-e_x[1], e_x[0], 0.0])
        moment = 0.0
        for name, wrench in expected.items():
            r = self._data.oMf[robot.model.getFrameId(name)].translation - root
            moment += float(np.cross(r, wrench[:3]) @ e_y + wrench[3:] @ e_y)
        lean_target = math.atan2(-moment / (self._mass * self._g), dz)
        along = float((root[:2] - self._position_ref) @ e_x[:2])
        error = np.array([along, wrap_angle(heading(q) - self._heading_ref), lean - lean_target,
                          u[0] - self._speed_ref, u[1] - self._heading_rate_ref, lean_rate])
        # Static x row: (tau_l + tau_r) / R + F_x = 0, split evenly.
        force_along = sum(float(wrench[:3] @ e_x) for wrench in expected.values())
        feed_forward = -0.5 * robot.wheel_radius * force_along
        return feed_forward - self.gain @ error, lean, lean_target

    def _base_law(self, q, u, root, e_x) -> tuple[float, float]:
        """A rigid chassis's base accelerations (forward [m/s^2], heading [rad/s^2]).

        PD on the drive reference, critically damped at :data:`BASE_BANDWIDTH`.
        """
        along = float((root[:2] - self._position_ref) @ e_x[:2])
        heading_error = wrap_angle(heading(q) - self._heading_ref)
        kp, kd = BASE_BANDWIDTH**2, 2.0 * BASE_BANDWIDTH
        return (-kp * along - kd * (u[0] - self._speed_ref),
                -kp * heading_error - kd * (u[1] - self._heading_rate_ref))

    def _advance_reference(self, t: float, q: np.ndarray) -> None:
        if self._position_ref is None:
            self._position_ref = q[:2].copy()
            self._heading_ref = heading(q)
        else:
            dt = max(0.0, t - (t if self._last_t is None else self._last_t))
            step = self.drive_acceleration * dt
            self._speed_ref += float(np.clip(self._speed - self._speed_ref, -step, step))
            self._heading_rate_ref += float(np.clip(self._heading_rate - self._heading_rate_ref, -step, step))
            self._heading_ref += self._heading_rate_ref * dt
            self._position_ref = self._position_ref + self._speed_ref * dt * np.array(
                [math.cos(self._heading_ref), math.sin(self._heading_ref)])
        self._last_t = t

    def _acceleration_bounds(self, q: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        h = self.limit_horizon
        position, rate = q[self._joint_q_index], u[self._joints]
        low = np.full(len(self._joints), -1e20)
        high = np.full(len(self._joints), 1e20)
        finite = np.isfinite(self._joint_low)
        room_low = np.maximum(position[finite] - self._joint_low[finite], 0.0)
        room_high = np.maximum(self._joint_high[finite] - position[finite], 0.0)
        low[finite] = -2 * (room_low + rate[finite] * h) / h**2
        high[finite] = 2 * (room_high - rate[finite] * h) / h**2
        # Viability: after one period the joint must still be able to stop, braking at
        # limit_braking, before its limit: |qdot_next| <= sqrt(2 b room).
        brake, dt = self.limit_braking, self.period
        low[finite] = np.maximum(low[finite], (-np.sqrt(2 * brake * room_low) - rate[finite]) / dt)
        high[finite] = np.minimum(high[finite], (np.sqrt(2 * brake * room_high) - rate[finite]) / dt)
        limited = np.isfinite(self._joint_vmax)
        low[limited] = np.maximum(low[limited], (-self._joint_vmax[limited] - rate[limited]) / h)
        high[limited] = np.minimum(high[limited], (self._joint_vmax[limited] - rate[limited]) / h)
        low = np.minimum(low, high)  # past a limit: the bound that brings it back wins, never an empty box
        return low, high

    def _joint_limits(self):
        model = self.robot.model
        index, low, high, vmax = [], [], [], []
        for k in self._joints:
            joint = model.joints[self.robot.tree_joint_ids[k - 2]]
            if joint.nq != 1:
                raise InvalidInputError("robot", "one-coordinate tree joints", f"joint {joint} with nq = {joint.nq}")
            index.append(joint.idx_q)
            lo, hi = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
            finite = np.isfinite(lo) and np.isfinite(hi) and abs(lo) < 1e300 and abs(hi) < 1e300 and hi > lo
            low.append(lo if finite else np.inf)
            high.append(hi if finite else np.inf)
            limit = model.velocityLimit[joint.idx_v]
            vmax.append(limit if 0 < limit < 1e300 else np.inf)
        low_, high_ = np.array(low), np.array(high)
        low_[~np.isfinite(high_)] = np.inf
        return np.array(index), np.where(np.isfinite(low_), low_, -np.inf), high_, np.array(vmax)

    def _default_torque_limits(self) -> np.ndarray:
        robot, model = self.robot, self.robot.model
        joints = [robot.wheel_joint_ids[0], robot.wheel_joint_ids[1]] + [
            robot.tree_joint_ids[k - 2] for k in actuated_tree_speeds(robot)]
        limits = np.array([model.effortLimit[model.joints[j].idx_v] for j in joints])
        return np.where((limits > 0) & (limits < 1e300), limits, DEFAULT_TORQUE_LIMIT)


def _minimum_jerk(time: float, duration: float) -> tuple[float, float, float]:
    """Path parameter, its rate and its acceleration of the minimum-jerk blend 0 -> 1."""
    if time >= duration:
        return 1.0, 0.0, 0.0
    s = max(time, 0.0) / duration
    return (s**3 * (10 - 15 * s + 6 * s**2), 30 * s**2 * (1 - s) ** 2 / duration,
            60 * s * (1 - s) * (1 - 2 * s) / duration**2)


def _discrete_lqr_gain(robot: WheeledRobot, equilibrium, period: float) -> np.ndarray:
    """``K`` (shape ``(2, 6)``) of the wheel-state model sampled with a zero-order hold at ``period``."""
    model = wheel_state_model(robot, equilibrium)
    Ad, Bd, *_ = scipy.signal.cont2discrete((model.A, model.B, np.eye(6), np.zeros((6, 2))), period, "zoh")
    Q = np.diag(1.0 / np.asarray(DEFAULT_STATE_SCALES) ** 2) * period
    R = np.eye(2) / DEFAULT_TORQUE_SCALE**2 * period
    P = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
    return np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
