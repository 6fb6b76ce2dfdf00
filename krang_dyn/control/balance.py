r"""Balance controllers of a wheeled tree, and the reference they track.

Two controllers, callables :math:`(t, q, u) \mapsto \tau` for :func:`krang_dyn.sim.simulate.simulate`:

* :class:`BalanceController`: LQR on the wheel states
  (:data:`~krang_dyn.analysis.linearization.WHEEL_STATES`), the tree joints held by PD
  and gravity compensation;
* :class:`FullStateController`: one LQR gain on the full state about one equilibrium.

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
from krang_dyn.analysis.linearization import full_state_model
from krang_dyn.control.gains import BalanceGains, balance_gains, joint_inertias
from krang_dyn.control.lqr import lqr
from krang_dyn.control.sampling import sampled_spectral_radius
from krang_dyn.errors import InvalidTypeError, UnstableControllerError
from krang_dyn.model.planar import heading_rotation, wrap_angle
from krang_dyn.model.robot import WheeledRobot


@dataclass(frozen=True)
class Reference:
    """What the balance controller tracks at one instant.

    Attributes:
        position: target ground point of the axle midpoint, world ``(X0, Y0)`` [m].
        heading: target ``psi`` [rad].
        speed, heading_rate: feed-forward ``xdot`` [m/s] and ``psidot`` [rad/s].
        pose: target coordinates of the actuated tree joints (names -> rad);
            missing joints keep the controller's pose.
    """

    position: tuple[float, float] = (0.0, 0.0)
    heading: float = 0.0
    speed: float = 0.0
    heading_rate: float = 0.0
    pose: Mapping[str, float] = field(default_factory=dict)


def _ground_error(coordinates: Mapping[str, float], ref: Reference) -> tuple[float, float]:
    r"""Position and heading error of the rolling base.

    Returns:
        ``(s, heading error)``: the distance [m] from the target point to the
        axle midpoint along the current heading, and the heading error wrapped
        into :math:`[-\pi, \pi)` [rad].
    """
    heading = coordinates["psi"]
    offset = np.array([coordinates["x0"] - ref.position[0], coordinates["y0"] - ref.position[1], 0.0])
    along = float(offset @ heading_rotation(heading)[:, 0])
    return along, wrap_angle(heading - ref.heading)


DEFAULT_PERIOD = 2e-3
"""Control period of :class:`BalanceController` [s] (500 Hz)."""


class BalanceController:
    r"""LQR on the wheel states, the tree joints held by PD and gravity compensation, for one period.

    Wheel torques :math:`(\tau_l, \tau_r) = -K e` with :math:`e` the wheel-state error:
    distance to the target point along the current heading, heading error,
    pitch minus the equilibrium pitch of the *target* pose (recomputed when the
    target pose changes, so that moving an arm shifts the balance point instead
    of pushing the robot away), and the rate errors.  Joint torques
    :math:`\tau_j = Q_j(q) + k_{p,j} (q_{\mathrm{ref},j} - q_j) - k_{d,j} \dot q_j`.
    The torques are held for ``period`` seconds: :math:`K` is the discrete-time LQR of
    the wheel-state model sampled with a zero-order hold at ``period``, and the whole
    sampled loop (wheels and joints, :mod:`krang_dyn.control.sampling`) is checked to be
    stable before use.

    Args:
        robot: the robot.
        pose: joint coordinates to balance at (pitch found by :func:`find_equilibrium`).
        reference: ``t -> Reference``; default: stay at the origin, heading 0.
        gains: the wheel LQR gain and the joint PD gains; default
            :func:`~krang_dyn.control.gains.balance_gains` at the equilibrium, sampled at
            ``period`` (to change one kind only, ``dataclasses.replace`` the default).
        period: control period [s]; :func:`~krang_dyn.sim.simulate.simulate` holds the
            torques that long unless told otherwise.

    Attributes:
        spectral_radius: of the sampled closed loop at ``period`` (< 1).

    Raises:
        InvalidTypeError: ``gains`` is not a :class:`~krang_dyn.control.gains.BalanceGains`.
        UnstableControllerError: the sampled closed loop is unstable at ``period``;
            ``stable_period`` names the longest of ``period / 2, period / 4, ...`` (down
            to ``period / 64``) at which the same design is stable, or ``None``.
    """

    def __init__(self, robot: WheeledRobot, pose: Mapping[str, float] | None = None,
                 reference: Callable[[float], Reference] | None = None,
                 gains: BalanceGains | None = None, period: float = DEFAULT_PERIOD) -> None:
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
        self.spectral_radius = sampled_spectral_radius(robot, self.equilibrium, self.gains.wheel,
                                                       self.gains.joints, self.period)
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
                f"{self.spectral_radius:.4g}); " + (f"it is stable at period={stable}" if stable else
                                                    "no period down to 1/64 of it is stable"),
                period=self.period, spectral_radius=self.spectral_radius, stable_period=stable)
        self.reference = reference if reference is not None else (lambda t: _STILL)
        self._joints = actuated_tree_speeds(robot)
        self._joint_names = [robot.speed_names[k] for k in self._joints]
        self._joint_index = _as_slice(self._joints)
        self._pitch = robot.unactuated_speed
        self._pitch_name = pitch_name(robot)
        mount = robot.model.joints[robot.tree_joint_ids[self._pitch - 2]]
        self._pitch_q, self._pitch_pair = mount.idx_q, mount.nq == 2
        self._cached_pose: tuple | None = None
        self._cached_pitch = self.equilibrium.pitch
        self.last_error = np.zeros(6)
        self._reader = _AngleReader(robot, self._joints)
        self._default_targets = np.array([self.pose.get(name, 0.0) for name in self._joint_names])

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
        else:
            target_pose, targets = self.pose, self._default_targets
        # The coordinates it needs, read from q directly (robot.coordinates builds every one), as
        # Python floats: this runs every control period, and numpy scalars cost several times more.
        x, y, cos_psi, sin_psi = q[:4].tolist()
        heading = math.atan2(sin_psi, cos_psi)
        along = (x - ref.position[0]) * math.cos(heading) + (y - ref.position[1]) * math.sin(heading)
        k = self._pitch_q
        pitch = math.atan2(q[k + 1], q[k]) if self._pitch_pair else float(q[k])
        error = np.array([along, wrap_angle(heading - ref.heading),
                          wrap_angle(pitch - self.equilibrium_pitch(target_pose)),
                          u[0] - ref.speed, u[1] - ref.heading_rate, u[self._pitch]])
        self.last_error = error
        tau = np.empty(robot.n_torques)
        tau[:2] = -self.gains.wheel.dot(error)  # .dot: @ costs twice as much on arrays this small
        gravity = robot.core.gravity(q)  # q is checked upstream
        joints, index = self.gains.joints, self._joint_index
        tau[2:] = gravity[index] + joints.kp * (targets - self._reader(q)) - joints.kd * u[index]
        return tau


_STILL = Reference()


class _AngleReader:
    """The coordinates of some tree speeds from a configuration ``q``, vectorised.

    Continuous joints store ``(cos, sin)``; their angle comes back in ``(-pi, pi]``.
    """

    def __init__(self, robot: WheeledRobot, speeds: np.ndarray) -> None:
        joints = [robot.model.joints[robot.tree_joint_ids[k - 2]] for k in speeds]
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

    :math:`\tau = \tau_{eq} - K (z - z_{ref})` with :math:`z = (s, \psi, \text{tree coordinates}, u)`,
    :math:`s` the distance from the target point along the heading.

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

    def __init__(self, robot: WheeledRobot, pose: Mapping[str, float] | None = None,
                 reference: Callable[[float], Reference] | None = None, position_scale: float = 0.1,
                 angle_scale: float = 0.05, rate_scale: float = 2.0, torque_scale: float = 30.0,
                 joint_bandwidth: float = 10.0) -> None:
        self.robot = robot
        self.equilibrium = find_equilibrium(robot, pose)
        self.model = full_state_model(robot, self.equilibrium)
        n = robot.n_speeds
        scales = np.concatenate(([position_scale], np.full(n - 1, angle_scale), np.full(n, rate_scale)))
        Q = np.diag(1.0 / scales**2)
        inertia = joint_inertias(robot, self.equilibrium.q)
        torque_scales = np.concatenate(([torque_scale] * 2, inertia * joint_bandwidth**2 * angle_scale))
        R = np.diag(1.0 / torque_scales**2)
        self.lqr = lqr(self.model.A, self.model.B, Q, R)
        self.gain = self.lqr.gain
        self.reference = reference if reference is not None else (lambda t: Reference())
        self._names = self.model.state_names[2:n]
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
        z[0], z[1] = _ground_error(c, ref)
        z[2:n] = wrap_angle(np.array([c[name] for name in self._names]) - self._target)
        z[n:] = u
        z[n] -= ref.speed
        z[n + 1] -= ref.heading_rate
        return self.equilibrium.torques - self.gain @ z
