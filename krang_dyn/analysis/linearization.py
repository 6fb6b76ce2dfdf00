"""Linear models of a wheeled tree about an equilibrium (``u = 0``).

The whole-body models use the analytical derivatives of :mod:`krang_dyn.analysis.derivatives`:

* *wheel-state model* (:func:`wheel_state_model`): the tree joints locked,
  states :data:`WHEEL_STATES`, inputs the two wheel torques;
* *full-state model* (:func:`full_state_model`): states ``(s, psi, every tree
  coordinate, every speed)``, inputs every torque;
* *PD-held model* (:func:`pd_held_model`): the full-state model with the
  joints under the PD + gravity compensation law the balance controller uses,
  inputs the two wheel torques: what the wheel-state LQR really acts on.

For comparison, the *lumped pendulum* (:func:`lumped_pendulum`): the whole
tree carried by the mount joint collapsed into one rigid pendulum with the
same mass, centre of mass distance and pitch inertia about the axle, on two
wheels; heading decoupled.

``s`` is the distance travelled along the heading [m].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

from krang_dyn.analysis.derivatives import forward_dynamics_derivatives, inverse_dynamics_derivatives
from krang_dyn.analysis.equilibrium import Equilibrium, actuated_tree_speeds, axle_midpoint, mount_joint_id
from krang_dyn.model.robot import WheeledRobot


class JointPD(Protocol):
    """PD gains of the actuated tree joints, in torque order after the wheels.

    What :func:`pd_held_model` reads; :class:`krang_dyn.control.gains.JointGains` is one.
    (A protocol here, so that analysis does not import the control layer above it.)

    Attributes:
        kp: shape ``(n_torques - 2,)`` [N m / rad].
        kd: same shape [N m s / rad].
    """

    @property
    def kp(self) -> np.ndarray: ...  # noqa: D102 - documented above

    @property
    def kd(self) -> np.ndarray: ...  # noqa: D102


WHEEL_STATES = ("s", "psi", "pitch", "xdot", "psidot", "pitchdot")
"""States of the wheel-state model: distance along the heading [m], heading, pitch [rad], their rates."""


@dataclass(frozen=True)
class LinearModel:
    """``zdot = A z + B w`` about an equilibrium.

    Attributes:
        A: shape ``(n_states, n_states)``.  B: shape ``(n_states, n_inputs)``.
        state_names, input_names: what the entries of ``z`` and ``w`` are.
    """

    A: np.ndarray
    B: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]

    def eigenvalues(self) -> np.ndarray:
        """Open-loop eigenvalues, sorted by decreasing real part [1/s]."""
        values = np.linalg.eigvals(self.A)
        return values[np.argsort(-values.real)]


def _coordinate_columns(robot: WheeledRobot, speeds) -> np.ndarray:
    """Columns of the derivatives' ``d_dq`` (order ``coordinate_names``) of some speeds' coordinates.

    ``speeds`` are speed indices of ``psi`` or the tree joints (``x`` has no coordinate).
    """
    return np.array([robot.coordinate_names.index(robot.speed_names[k]) for k in speeds], dtype=int)


def _psi_and_tree_columns(robot: WheeledRobot) -> np.ndarray:
    """Columns of the derivatives' ``d_dq`` for ``psi`` then every tree coordinate, shape ``(n_speeds - 1,)``."""
    return _coordinate_columns(robot, range(1, robot.n_speeds))


def wheel_state_model(robot: WheeledRobot, equilibrium: Equilibrium) -> LinearModel:
    """Linear model with every tree joint locked: states :data:`WHEEL_STATES`, inputs the wheel torques."""
    p = robot.unactuated_speed
    free = np.array([0, 1, p])
    columns = _coordinate_columns(robot, (1, p))  # coordinates psi and pitch
    zero = np.zeros(robot.n_speeds)
    d = inverse_dynamics_derivatives(robot, equilibrium.q, zero, zero)
    mass = d.mass_matrix[np.ix_(free, free)]
    stiffness = np.zeros((3, 3))
    stiffness[:, 1:] = d.d_dq[np.ix_(free, columns)]
    damping = d.d_du[np.ix_(free, free)]
    inputs = robot.input_matrix(equilibrium.q)[np.ix_(free, np.array([0, 1]))]
    A = np.zeros((6, 6))
    A[:3, 3:] = np.eye(3)
    A[3:, :3] = -np.linalg.solve(mass, stiffness)
    A[3:, 3:] = -np.linalg.solve(mass, damping)
    B = np.zeros((6, 2))
    B[3:] = np.linalg.solve(mass, inputs)
    return LinearModel(A, B, WHEEL_STATES, robot.torque_names[:2])


def _full_state_names(robot: WheeledRobot) -> tuple[str, ...]:
    positions = ("s", "psi") + robot.speed_names[2:]
    return positions + tuple(name + "_dot" if name != "x" else "xdot" for name in robot.speed_names)


def full_state_model(robot: WheeledRobot, equilibrium: Equilibrium) -> LinearModel:
    r"""Linear model of the whole robot: states :math:`(s, \psi, \text{tree coordinates}, u)`, inputs every torque.

    The state has ``2 n_speeds`` entries, positions first; each position's rate
    is the speed at the same index.
    """
    n = robot.n_speeds
    d = forward_dynamics_derivatives(robot, equilibrium.q, np.zeros(n), equilibrium.torques)
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, 1:n] = d.d_dq[:, _psi_and_tree_columns(robot)]
    A[n:, n:] = d.d_du
    B = np.zeros((2 * n, robot.n_torques))
    B[n:] = d.d_dtau
    return LinearModel(A, B, _full_state_names(robot), robot.torque_names)


def pd_held_model(robot: WheeledRobot, equilibrium: Equilibrium, gains: JointPD) -> LinearModel:
    r"""The full-state model with the joints held by PD and gravity compensation; inputs the wheel torques.

    Each actuated tree joint :math:`j` gets
    :math:`\tau_j = Q_j(q) + k_{p,j} (q_{\mathrm{ref},j} - q_j) - k_{d,j} \dot q_j`.
    """
    full = full_state_model(robot, equilibrium)
    n = robot.n_speeds
    joints = actuated_tree_speeds(robot)
    zero = np.zeros(n)
    # Gravity compensation with the measured q makes the joint torques depend on every coordinate.
    stiffness = inverse_dynamics_derivatives(robot, equilibrium.q, zero, zero).d_dq
    feedback = np.zeros((robot.n_torques, 2 * n))
    feedback[2:, 1:n] = stiffness[np.ix_(joints, _psi_and_tree_columns(robot))]
    feedback[2:, joints] -= np.diag(gains.kp)
    feedback[2:, n + joints] -= np.diag(gains.kd)
    A = full.A + full.B @ feedback
    return LinearModel(A, full.B[:, :2], full.state_names, robot.torque_names[:2])


def wheel_states_of_full(robot: WheeledRobot) -> np.ndarray:
    """Indices of :data:`WHEEL_STATES` within the full state, shape ``(6,)``."""
    n, p = robot.n_speeds, robot.unactuated_speed
    return np.array([0, 1, p, n, n + 1, n + p])


@dataclass(frozen=True)
class LumpedPendulum:
    """Wheeled inverted pendulum with the robot's lumped parameters at a pose.

    Attributes:
        body_mass: mass carried by the mount joint [kg].
        com_distance: its centre of mass above the axle [m].
        pitch_inertia: its inertia about the axle [kg m^2].
        rolling_mass: the rest (wheels, axle) [kg].
        wheel_inertia: spin inertia of both wheels together [kg m^2].
        yaw_inertia: whole robot about the vertical through the axle midpoint [kg m^2].
        wheel_radius, track_width: R, L [m].
        gravity: g [m/s^2].
    """

    body_mass: float
    com_distance: float
    pitch_inertia: float
    rolling_mass: float
    wheel_inertia: float
    yaw_inertia: float
    wheel_radius: float
    track_width: float
    gravity: float

    def linear_model(self) -> LinearModel:
        r"""States :data:`WHEEL_STATES`, inputs :math:`(\tau_l, \tau_r)`.

        .. math::

            \begin{bmatrix} M + m + I_w / R^2 & M l \\ M l & I \end{bmatrix}
            \begin{bmatrix} \ddot x \\ \ddot\theta \end{bmatrix}
            = \begin{bmatrix} 0 \\ M g l \theta \end{bmatrix}
            + \begin{bmatrix} 1/R & 1/R \\ -1 & -1 \end{bmatrix}
              \begin{bmatrix} \tau_l \\ \tau_r \end{bmatrix},
            \qquad I_z \ddot\psi = \frac{L}{2R} (\tau_r - \tau_l),

        with :math:`M` the body mass, :math:`m` the rolling mass, :math:`I_w` both
        wheels' spin inertia, :math:`l` the body's centre of mass height above
        the axle, :math:`I` its pitch inertia about the axle and :math:`\theta` the pitch.
        """
        M, l, I = self.body_mass, self.com_distance, self.pitch_inertia
        R, L = self.wheel_radius, self.track_width
        mass = np.array([[M + self.rolling_mass + self.wheel_inertia / R**2, M * l], [M * l, I]])
        inverse = np.linalg.inv(mass)
        A = np.zeros((6, 6))
        A[:3, 3:] = np.eye(3)
        A[[3, 5], 2] = inverse @ np.array([0.0, M * self.gravity * l])
        B = np.zeros((6, 2))
        B[[3, 5]] = inverse @ np.array([[1 / R, 1 / R], [-1.0, -1.0]])
        B[4] = np.array([-1.0, 1.0]) * L / (2 * R * self.yaw_inertia)
        return LinearModel(A, B, WHEEL_STATES, ("tau_l", "tau_r"))


def lumped_pendulum(robot: WheeledRobot, equilibrium: Equilibrium) -> LumpedPendulum:
    """Lumped parameters of the robot at ``equilibrium``; see :class:`LumpedPendulum`."""
    model, data, q = robot.model, robot.core.data, equilibrium.q
    mount = mount_joint_id(robot)
    pin.centerOfMass(model, data, q, True)  # subtree centres of mass too
    total, body = float(data.mass[0]), float(data.mass[mount])
    axle = axle_midpoint(robot, data)
    body_com = data.oMi[mount].act(data.com[mount])  # Pinocchio keeps subtree centres in the joint's frame
    A = robot.mass_matrix(q)
    p = robot.unactuated_speed
    return LumpedPendulum(body_mass=body, com_distance=float(body_com[2] - axle[2]),
                          pitch_inertia=float(A[p, p]), rolling_mass=total - body,
                          wheel_inertia=float((A[0, 0] - total) * robot.wheel_radius**2),
                          yaw_inertia=float(A[1, 1]), wheel_radius=robot.wheel_radius,
                          track_width=robot.track_width, gravity=float(-model.gravity.linear[2]))
