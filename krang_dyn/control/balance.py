"""Balance controllers of a wheeled tree, and the reference they track.

Two controllers, callables ``(t, q, u) -> tau`` for :func:`krang_dyn.sim.simulation.simulate`:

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
from krang_dyn.control.gains import JointGains, joint_gains, joint_inertias, wheel_lqr
from krang_dyn.analysis.linearization import full_state_model, wheel_state_model
from krang_dyn.control.lqr import lqr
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
    """Distance [m] from the target point to the axle midpoint along the current
    heading, and heading error wrapped to ``[-pi, pi]`` [rad]."""
    heading = coordinates["psi"]
    along = ((coordinates["x0"] - ref.position[0]) * math.cos(heading)
             + (coordinates["y0"] - ref.position[1]) * math.sin(heading))
    return along, math.remainder(heading - ref.heading, 2 * math.pi)


class BalanceController:
    """LQR on the wheel states with the tree joints held by PD and gravity compensation.

    Wheel torques ``(tau_l, tau_r) = -K e`` with ``e`` the wheel-state error:
    distance to the target point along the current heading, heading error,
    pitch minus the equilibrium pitch of the *target* pose (recomputed when the
    target pose changes, so that moving an arm shifts the balance point instead
    of pushing the robot away), and the rate errors.  Joint torques
    ``Q_j(q) + kp (q_ref - q) - kd qdot``.

    Args:
        robot: the robot.
        pose: joint coordinates to balance at (pitch found by :func:`find_equilibrium`).
        reference: ``t -> Reference``; default: stay at the origin, heading 0.
        gain: ``K``, shape ``(2, 6)``; default :func:`wheel_lqr` of
            :func:`wheel_state_model` at the equilibrium.
        gains: joint PD gains; default :func:`joint_gains` at the equilibrium.
    """

    def __init__(self, robot: WheeledRobot, pose: Mapping[str, float] | None = None,
                 reference: Callable[[float], Reference] | None = None,
                 gain: np.ndarray | None = None, gains: JointGains | None = None) -> None:
        self.robot = robot
        self.pose = dict(pose or {})
        self.equilibrium = find_equilibrium(robot, self.pose)
        self.gain = (wheel_lqr(wheel_state_model(robot, self.equilibrium)).gain if gain is None
                     else checks.matrix(gain, (2, 6), "gain"))
        self.gains = gains if gains is not None else joint_gains(robot, self.equilibrium.q)
        self.reference = reference if reference is not None else (lambda t: Reference())
        self._joints = actuated_tree_speeds(robot)
        self._joint_names = [robot.speed_names[k] for k in self._joints]
        self._pitch = robot.unactuated_speed
        self._pitch_name = pitch_name(robot)
        self._cached_pose: tuple | None = None
        self._cached_pitch = self.equilibrium.pitch
        self.last_error = np.zeros(6)

    def equilibrium_pitch(self, pose: Mapping[str, float]) -> float:
        """Balancing pitch of ``pose`` (cached for a repeated pose)."""
        key = tuple(sorted(pose.items()))
        if key != self._cached_pose:
            self._cached_pitch = find_equilibrium(self.robot, pose, tolerance=1e-10).pitch
            self._cached_pose = key
        return self._cached_pitch

    def __call__(self, t: float, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        robot = self.robot
        ref = self.reference(t)
        target_pose = {**self.pose, **ref.pose}
        c = robot.coordinates(q)
        along, heading_error = _ground_error(c, ref)
        error = np.array([along, heading_error,
                          math.remainder(c[self._pitch_name] - self.equilibrium_pitch(target_pose), 2 * math.pi),
                          u[0] - ref.speed, u[1] - ref.heading_rate, u[self._pitch]])
        self.last_error = error
        tau = np.empty(robot.n_torques)
        tau[:2] = -self.gain @ error
        gravity = robot.gravity(q)
        targets = np.array([target_pose.get(name, 0.0) for name in self._joint_names])
        actual = np.array([c[name] for name in self._joint_names])
        tau[2:] = gravity[self._joints] + self.gains.kp * (targets - actual) - self.gains.kd * u[self._joints]
        return tau


class FullStateController:
    """LQR on the full state about one equilibrium (no PD loops; every torque from one gain).

    ``tau = tau_eq - K (z - z_ref)`` with ``z = (s, psi, tree coordinates, u)``,
    ``s`` the distance from the target point along the heading.

    Args:
        robot: the robot.  pose: joint coordinates to balance at.
        reference: ``t -> Reference`` for the position, heading and rates
            (its ``pose`` is ignored: the gain belongs to one pose).
        position_scale, angle_scale, rate_scale, torque_scale: Bryson-rule
            scales [m, rad, rad/s (m/s for xdot), N m (wheels)].
        joint_bandwidth: [rad/s]; a joint's torque scale is ``A_jj joint_bandwidth^2
            angle_scale``, so that light joints are not given gains whose closed
            loop is faster than a 1 kHz simulation (or a real servo loop) can follow.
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
        ref = self.reference(t)
        c = self.robot.coordinates(q)
        n = self.robot.n_speeds
        z = np.empty(2 * n)
        z[0], z[1] = _ground_error(c, ref)
        z[2:n] = np.remainder(np.array([c[name] for name in self._names]) - self._target + math.pi,
                              2 * math.pi) - math.pi
        z[n:] = u
        z[n] -= ref.speed
        z[n + 1] -= ref.heading_rate
        return self.equilibrium.torques - self.gain @ z
