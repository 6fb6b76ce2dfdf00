r"""Balance controllers of any balancing robot on two wheels, and the reference they track.

A balancing robot has a passive pitch (``robot.pitch_coordinate``): a joint of the tree
(Krang's motor mount ``q_imu``) or the free flyer's pitch (Upkie).  Two controllers,
callables :math:`(t, q, u) \mapsto \tau` for :func:`krang_dyn.sim.simulate.simulate`:

* :class:`BalanceController`: LQR on the wheel states
  (:data:`~krang_dyn.analysis.linearization.WHEEL_STATES`) driving the wheel motors
  (``robot.layout.wheel_torques``), every other joint (``layout.joints``) held by PD
  and gravity compensation;
* :class:`FullStateController`: one LQR gain on the full state about one equilibrium.

Where things are in ``u`` and ``tau`` comes from ``robot.layout``; positions from
``robot.position_coordinates`` and ``robot.heading_coordinate``.

The pieces they are built from: :mod:`krang_dyn.analysis.equilibrium` (the balancing
pitch), :mod:`krang_dyn.analysis.linearization` (linear models, the lumped pendulum),
:mod:`krang_dyn.control.gains` (wheel LQR and joint PD gains), :mod:`krang_dyn.control.lqr`
(the Riccati solve).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from krang_dyn import checks
from krang_dyn.analysis.equilibrium import actuated_tree_speeds, find_equilibrium, pitch_name
from krang_dyn.analysis.linearization import (
    LinearModel,
    full_state_model,
    leg_speeds,
    position_map,
    wheel_inputs,
    wheel_speeds,
)
from krang_dyn.control.gains import BalanceGains, balance_gains, joint_inertias
from krang_dyn.control.lqr import lqr
from krang_dyn.control.sampling import sampled_spectral_radius
from krang_dyn.errors import InvalidTypeError, UnstableControllerError
from krang_dyn.model.planar import wrap_angle
from krang_dyn.model.robot import WheeledRobot


@dataclass(frozen=True)
class Reference:
    """What the balance controller tracks at one instant.

    Attributes:
        position: target world position of ``robot.position_coordinates`` [m] (Krang: the
            ground point under the axle midpoint ``(x0, y0)``; a free flyer: its root origin ``(x, y)``).
        heading: target ``robot.heading_coordinate`` [rad].
        speed, heading_rate: feed-forward rates of the distance along the heading [m/s]
            and of the heading [rad/s].
        pose: target coordinates of the actuated joints (names -> rad);
            missing joints keep the controller's pose.
    """

    position: tuple[float, float] = (0.0, 0.0)
    heading: float = 0.0
    speed: float = 0.0
    heading_rate: float = 0.0
    pose: Mapping[str, float] = field(default_factory=dict)


class _Ground:
    """Reads the position and heading coordinates of ``q``: the robot's distance and heading error."""

    def __init__(self, robot: WheeledRobot) -> None:
        self._robot = robot
        self._x, self._y = robot.position_coordinates
        self._heading = robot.heading_coordinate

    def __call__(self, q: np.ndarray, ref: Reference) -> tuple[float, float]:
        r"""``(s, heading error)`` of ``q`` from ``ref``.

        The distance [m] from the target point to the robot's position along its current
        heading, and the heading error wrapped into :math:`[-\pi, \pi)` [rad].
        """
        robot = self._robot
        heading = robot.coordinate(q, self._heading)
        along = (robot.coordinate(q, self._x) - ref.position[0]) * math.cos(heading) + (
            robot.coordinate(q, self._y) - ref.position[1]
        ) * math.sin(heading)
        return along, wrap_angle(heading - ref.heading)


DEFAULT_PERIOD = 2e-3
"""Control period of :class:`BalanceController` [s] (500 Hz)."""


class BalanceController:
    r"""LQR on the wheel states, the other joints held by PD and gravity compensation, for one period.

    Wheel torques (``layout.wheel_torques``) :math:`(\tau_l, \tau_r) = -K e` with :math:`e` the
    wheel-state error: distance to the target point along the current heading, heading error,
    pitch minus the equilibrium pitch of the *target* pose (recomputed when the
    target pose changes, so that moving an arm or a leg shifts the balance point instead
    of pushing the robot away), and the rate errors (the rates of those coordinates,
    :func:`~krang_dyn.analysis.linearization.position_map` of the speeds at the equilibrium).
    Joint torques (``layout.joint_torques``)
    :math:`\tau_j = Q_j(q) + k_{p,j} (q_{\mathrm{ref},j} - q_j) - k_{d,j} \dot q_j`; on a joint that
    carries a wheel (a leg) plus its share of the wheel command, which holds it against the wheel
    motor's reaction (:func:`~krang_dyn.analysis.linearization.wheel_inputs`: without it Upkie's
    PD-held legs make the sampled loop unstable at every period).
    The torques are held for ``period`` seconds: :math:`K` is the discrete-time LQR of
    the wheel-state model sampled with a zero-order hold at ``period``, and the whole
    sampled loop (wheels and joints, :mod:`krang_dyn.control.sampling`) is checked to be
    stable before use.

    Args:
        robot: the robot.
        pose: joint coordinates to balance at (pitch found by :func:`find_equilibrium`).
        reference: ``t -> Reference``; default: stay at the equilibrium's position and heading
            (``pose``'s, 0 if it gives none; on a free flyer where ``on_ground`` put it).
        gains: the wheel LQR gain and the joint PD gains; default
            :func:`~krang_dyn.control.gains.balance_gains` at the equilibrium, sampled at
            ``period`` (to change one kind only, ``dataclasses.replace`` the default).
        period: control period [s]; :func:`~krang_dyn.sim.simulate.simulate` holds the
            torques that long unless told otherwise.

    Attributes:
        spectral_radius: of the sampled closed loop at ``period`` (< 1).

    Raises:
        InvalidInputError: the robot does not balance (no passive pitch, no free heading).
        InvalidTypeError: ``gains`` is not a :class:`~krang_dyn.control.gains.BalanceGains`.
        UnstableControllerError: the sampled closed loop is unstable at ``period``;
            ``stable_period`` names the longest of ``period / 2, period / 4, ...`` (down
            to ``period / 64``) at which the same design is stable, or ``None``.
    """

    def __init__(
        self,
        robot: WheeledRobot,
        pose: Mapping[str, float] | None = None,
        reference: Callable[[float], Reference] | None = None,
        gains: BalanceGains | None = None,
        period: float = DEFAULT_PERIOD,
    ) -> None:
        self.robot = robot
        self.period = checks.positive(period, "period")
        self.pose = dict(checks.mapping(pose, "pose") if pose is not None else {})
        self.equilibrium = find_equilibrium(robot, self.pose)
        if gains is not None and not isinstance(gains, BalanceGains):
            raise InvalidTypeError("gains", "a BalanceGains", type(gains).__name__)
        if reference is not None and not callable(reference):
            raise InvalidTypeError("reference", "a callable t -> Reference", type(reference).__name__)

        def design(at: float) -> BalanceGains:
            return balance_gains(robot, self.equilibrium, period=at) if gains is None else gains

        self.gains = design(self.period)
        self.spectral_radius = sampled_spectral_radius(
            robot, self.equilibrium, self.gains.wheel, self.gains.joints, self.period
        )
        if self.spectral_radius >= 1.0:
            stable = None
            for halvings in range(1, 7):
                candidate = self.period / 2**halvings
                trial = design(candidate)
                if sampled_spectral_radius(robot, self.equilibrium, trial.wheel, trial.joints, candidate) < 1.0:
                    stable = candidate
                    break
            raise UnstableControllerError(
                f"the balance loop sampled every {self.period} s is unstable (spectral radius "
                f"{self.spectral_radius:.4g}); "
                + (f"it is stable at period={stable}" if stable else "no period down to 1/64 of it is stable"),
                period=self.period,
                spectral_radius=self.spectral_radius,
                stable_period=stable,
            )
        if reference is None:
            x, y = (self.equilibrium.coordinates[name] for name in robot.position_coordinates)
            still = Reference(position=(x, y), heading=self.equilibrium.coordinates[robot.heading_coordinate])
            reference = lambda t: still  # noqa: E731
        self.reference = reference
        layout = robot.layout
        self._joints = actuated_tree_speeds(robot)
        self._joint_names = [robot.speed_names[k] for k in self._joints]
        self._joint_index = _as_slice(self._joints)
        self._joint_torques = _as_slice(np.array(layout.joint_torques, dtype=int))
        self._wheel_torques = _as_slice(np.array(layout.wheel_torques, dtype=int))
        self._pitch_name = pitch_name(robot)
        self._ground = _Ground(robot)
        # the rates of (s, heading, pitch) per speed, at the equilibrium (the identity rows on Krang)
        self._rates = np.ascontiguousarray(position_map(robot, self.equilibrium.q)[wheel_speeds(robot)])
        # the legs' share of a wheel command (none on Krang: its wheels hang from the root)
        legs = np.array(layout.joint_torques, dtype=int)[leg_speeds(robot)]
        self._legs = (legs, wheel_inputs(robot, self.equilibrium)[legs]) if len(legs) else None
        self._cached_pose: tuple | None = None
        self._cached_pitch = self.equilibrium.pitch
        self.last_error = np.zeros(6)
        self._reader = _AngleReader(robot, self._joints)
        self._default_targets = np.array([self.pose.get(name, 0.0) for name in self._joint_names])
        # The hot path reads its four coordinates from q.tolist() as floats: a numpy scalar per read
        # costs more than the arithmetic.
        self._read_x, self._read_y = (_float_reader(robot, name) for name in robot.position_coordinates)
        self._read_heading = _float_reader(robot, robot.heading_coordinate)
        self._read_pitch = _float_reader(robot, self._pitch_name)
        self._own_pitch: float | None = None

    def equilibrium_pitch(self, pose: Mapping[str, float]) -> float:
        """Balancing pitch of ``pose`` (cached for a repeated pose)."""
        key = tuple(sorted(pose.items()))
        if key != self._cached_pose:
            self._cached_pitch = find_equilibrium(self.robot, pose, tolerance=1e-10).pitch
            self._cached_pose = key
        return self._cached_pitch

    def __call__(self, t: float, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Torques at time ``t`` [s], configuration ``q`` ``(nq,)`` and speeds ``u`` ``(n_speeds,)``.

        Returns:
            Shape ``(n_torques,)`` [N m], order ``robot.torque_names``.
        """
        robot = self.robot
        ref = self.reference(t)
        if ref.pose:
            target_pose = {**self.pose, **ref.pose}
            targets = np.array([target_pose.get(name, 0.0) for name in self._joint_names])
            balance_pitch = self.equilibrium_pitch(target_pose)
        else:
            targets = self._default_targets
            if self._own_pitch is None:  # once: the pose's pitch to the tolerance of a changed pose's
                self._own_pitch = self.equilibrium_pitch(self.pose)
            balance_pitch = self._own_pitch
        values = q.tolist()
        heading = self._read_heading(values, q)
        along = (self._read_x(values, q) - ref.position[0]) * math.cos(heading) + (
            self._read_y(values, q) - ref.position[1]
        ) * math.sin(heading)
        rate_s, rate_heading, rate_pitch = self._rates.dot(u).tolist()
        error = [
            along,
            wrap_angle(heading - ref.heading),
            wrap_angle(self._read_pitch(values, q) - balance_pitch),
            rate_s - ref.speed,
            rate_heading - ref.heading_rate,
            rate_pitch,
        ]
        self.last_error = error_array = np.array(error)
        tau = np.empty(robot.n_torques)
        command = -self.gains.wheel.dot(error_array)  # .dot: @ costs twice as much on arrays this small
        tau[self._wheel_torques] = command
        gravity = robot.gravity(q)  # the compiled edge's call where q passes its test
        joints, index = self.gains.joints, self._joint_index
        tau[self._joint_torques] = gravity[index] + joints.kp * (targets - self._reader(q)) - joints.kd * u[index]
        if self._legs is not None:  # the legs hold against the wheel motors' reaction
            legs, inputs = self._legs
            tau[legs] += inputs.dot(command)
        return tau


def _float_reader(robot: WheeledRobot, name: str) -> Callable[[list, np.ndarray], float]:
    """``(q.tolist(), q) -> float``: the coordinate ``name``.

    A joint's entry or (cos, sin) pair, a root's position entries or planar heading, else (a free
    flyer's angles) :meth:`~krang_dyn.model.robot.WheeledRobot.coordinate`.
    """
    joint_id = robot.joint_coordinate_ids.get(name)
    if joint_id is not None:
        joint = robot.model.joints[joint_id]
        k = joint.idx_q
        if joint.nq == 2:
            return lambda values, q: math.atan2(values[k + 1], values[k])
        return lambda values, q: values[k]
    if robot.root == "planar":
        if name == robot.heading_coordinate:
            return lambda values, q: math.atan2(values[3], values[2])
        k = robot.position_coordinates.index(name)
        return lambda values, q: values[k]
    if name in robot.position_coordinates:
        k = robot.position_coordinates.index(name)
        return lambda values, q: values[k]
    return lambda values, q: robot.coordinate(q, name)


class _AngleReader:
    """The coordinates of some joints' speeds from a configuration ``q``, vectorised.

    Continuous joints store ``(cos, sin)``; their angle comes back in ``(-pi, pi]``.
    """

    def __init__(self, robot: WheeledRobot, speeds: np.ndarray) -> None:
        joints = [robot.model.joints[robot.joint_coordinate_ids[robot.speed_names[k]]] for k in speeds]
        pair = np.array([joint.nq == 2 for joint in joints], dtype=bool)
        index = np.array([joint.idx_q for joint in joints], dtype=int)
        self._pair, self._single = np.flatnonzero(pair), np.flatnonzero(~pair)
        self._cos, self._value = index[pair], index[~pair]
        self._sin = self._cos + 1
        self._out = len(joints)
        # Without continuous joints (Krang's arms, waist and torso), the angles are q's entries.
        self._only_values = _as_slice(self._value) if not len(self._cos) else None

    def __call__(self, q: np.ndarray) -> np.ndarray:
        if self._only_values is not None:
            return q[self._only_values].copy()
        angles = np.empty(self._out)
        angles[self._pair] = np.arctan2(q[self._sin], q[self._cos])
        angles[self._single] = q[self._value]
        return angles


def _as_slice(indices: np.ndarray) -> slice | np.ndarray:
    """A slice for consecutive indices (indexing with it is a view, a third of the cost), else the indices."""
    if len(indices) and (np.diff(indices) == 1).all():
        return slice(int(indices[0]), int(indices[-1]) + 1)
    return indices


class FullStateController:
    r"""LQR on the full state about one equilibrium (no PD loops; every torque from one gain).

    :math:`\tau = \tau_{eq} - K (z - z_{ref})` with :math:`z` every position the robot measures
    (:math:`s`, the distance from the target point along the heading; the heading; the other
    speeds' coordinates) and their rates (:func:`~krang_dyn.analysis.linearization.position_map`
    of the speeds at the equilibrium; on Krang ``z = (s, psi, tree coordinates, u)``).

    Args:
        robot: the robot.  pose: joint coordinates to balance at.
        reference: ``t -> Reference`` for the position, heading and rates
            (its ``pose`` is ignored: the gain belongs to one pose).
        position_scale, angle_scale, rate_scale, torque_scale: Bryson-rule
            scales [m, rad, rad/s (m/s for xdot), N m (wheels)].
        joint_bandwidth: :math:`\omega_j` [rad/s]; a joint's torque scale is
            :math:`A_{jj} \omega_j^2` times ``angle_scale``, so that light joints are
            not given gains whose closed loop is faster than a 1 kHz simulation
            (or a real servo loop) can follow.
    """

    def __init__(
        self,
        robot: WheeledRobot,
        pose: Mapping[str, float] | None = None,
        reference: Callable[[float], Reference] | None = None,
        position_scale: float = 0.1,
        angle_scale: float = 0.05,
        rate_scale: float = 2.0,
        torque_scale: float = 30.0,
        joint_bandwidth: float = 10.0,
    ) -> None:
        self.robot = robot
        self.equilibrium = find_equilibrium(robot, pose)
        layout, n = robot.layout, robot.n_speeds
        chart = full_state_model(robot, self.equilibrium)
        self._positions = position_map(robot, self.equilibrium.q)
        T = np.zeros((2 * n, 2 * n))  # from the chart's states to the measured ones
        T[:n, :n], T[n:, n:] = self._positions, self._positions
        self.model = LinearModel(
            np.linalg.solve(T.T, (T @ chart.A).T).T, T @ chart.B, chart.state_names, chart.input_names
        )
        positions = np.full(n, angle_scale)
        positions[layout.forward] = position_scale
        scales = np.concatenate((positions, np.full(n, rate_scale)))
        Q = np.diag(1.0 / scales**2)
        inertia = joint_inertias(robot, self.equilibrium.q)
        torque_scales = np.full(robot.n_torques, float(torque_scale))
        torque_scales[list(layout.joint_torques)] = inertia * joint_bandwidth**2 * angle_scale
        R = np.diag(1.0 / torque_scales**2)
        self.lqr = lqr(self.model.A, self.model.B, Q, R)
        self.gain = self.lqr.gain
        self.reference = reference if reference is not None else (lambda t: Reference())
        self._ground = _Ground(robot)
        self._forward, self._heading = layout.forward, layout.heading
        self._others = [k for k in range(n) if k not in (layout.forward, layout.heading)]
        self._names = [robot.speed_names[k] for k in self._others]
        self._target = np.array([self.equilibrium.coordinates[name] for name in self._names])

    def __call__(self, t: float, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Torques at time ``t`` [s], configuration ``q`` ``(nq,)`` and speeds ``u`` ``(n_speeds,)``.

        Returns:
            Shape ``(n_torques,)`` [N m], order ``robot.torque_names``.
        """
        ref = self.reference(t)
        c = self.robot.coordinates(q)
        n = self.robot.n_speeds
        z = np.empty(2 * n)
        z[self._forward], heading_error = self._ground(q, ref)
        if self._heading is not None:
            z[self._heading] = heading_error
        z[self._others] = wrap_angle(np.array([c[name] for name in self._names]) - self._target)
        z[n:] = self._positions.dot(u)
        z[n + self._forward] -= ref.speed
        if self._heading is not None:
            z[n + self._heading] -= ref.heading_rate
        return self.equilibrium.torques - self.gain @ z
