r"""Linear models of a balancing robot about an equilibrium (``u = 0``), for every robot.

The states are the chart displacement ``delta`` of :mod:`krang_dyn.analysis.derivatives`
(one entry per speed, ``d delta / dt = u``) and the speeds; where the controller reads
coordinates instead, :func:`position_map` says how they move per displacement.  Where
things are comes from ``robot.layout``: the forward speed, the heading rate, the pitch,
the joints and the motors driving them (``joint_torques``), the wheel motors
(``wheel_torques``).

* *wheel-state model* (:func:`wheel_state_model`): the joints locked, states
  :data:`WHEEL_STATES` (distance along the heading, heading, pitch, their rates: what the
  balance controller measures), inputs the wheel torques;
* *full-state model* (:func:`full_state_model`): states ``(delta, u)``, inputs every torque;
* *PD-held model* (:func:`pd_held_model`): the full-state model with the joints under the
  PD + gravity compensation law the balance controller uses, inputs the wheel motors'
  commands (:func:`wheel_inputs`): what the wheel-state LQR really acts on.

For comparison, the *lumped pendulum* (:func:`lumped_pendulum`): the whole tree carried by
a pitch joint collapsed into one rigid pendulum with the same mass, centre of mass distance
and pitch inertia about the axle, on two wheels; heading decoupled.

``s`` is the distance travelled along the heading [m] by ``robot.position_coordinates``
(the root origin); a position state of the forward speed is named ``"s"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

from krang_dyn.analysis.derivatives import forward_dynamics_derivatives, inverse_dynamics_derivatives
from krang_dyn.analysis.equilibrium import Equilibrium, axle_midpoint, mount_joint_id, pitch_name
from krang_dyn.errors import InvalidInputError
from krang_dyn.model.robot import WheeledRobot


class JointPD(Protocol):
    """PD gains of the actuated joints (``robot.layout.joints``), in their torques' order.

    What :func:`pd_held_model` reads; :class:`krang_dyn.control.gains.JointGains` is one.
    (A protocol here, so that analysis does not import the control layer above it.)

    Attributes:
        kp: shape ``(len(layout.joints),)`` [N m / rad].
        kd: same shape [N m s / rad].
    """

    @property
    def kp(self) -> np.ndarray: ...  # noqa: D102 - documented above

    @property
    def kd(self) -> np.ndarray: ...  # noqa: D102


WHEEL_STATES = ("s", "psi", "pitch", "xdot", "psidot", "pitchdot")
"""States of the wheel-state model: distance along the heading [m], heading, pitch [rad], their rates
(the heading is ``robot.heading_coordinate``, the pitch ``robot.pitch_coordinate``)."""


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


def wheel_speeds(robot: WheeledRobot) -> np.ndarray:
    """Speed indices of the wheel states: ``(layout.forward, layout.heading, layout.pitch)``, shape ``(3,)``.

    Raises:
        InvalidInputError: the robot does not balance, or has no free heading.
    """
    layout = robot.layout
    pitch_name(robot)
    if layout.heading is None or layout.pitch is None:
        raise InvalidInputError("robot", "a balancing robot with a free heading and pitch", f"{robot.name!r}")
    return np.array([layout.forward, layout.heading, layout.pitch], dtype=int)


def position_map(robot: WheeledRobot, q: np.ndarray) -> np.ndarray:
    r"""How the measured positions move per chart displacement at ``q``: shape ``(n_speeds, n_speeds)``.

    Row ``k`` is the rate of the position measured for speed ``k`` per unit of each speed:
    for the forward speed the distance ``s`` along the heading of ``robot.position_coordinates``,
    for the heading rate ``robot.heading_coordinate``, for a free flyer's pitch its pitch
    coordinate, for a joint its coordinate (its speed: the row of the identity).  The first
    three come from the root frame's world Jacobian :math:`J = (J_v; J_\omega)` and its
    Z-Y-X angles (roll :math:`\phi`, pitch :math:`\theta`, yaw :math:`\psi`):
    :math:`\dot s = h^T J_v`, with :math:`h` the heading's ground direction,
    :math:`\dot\psi = J_{\omega z} + \tan\theta\,(\cos\psi\,J_{\omega x} + \sin\psi\,J_{\omega y})` and
    :math:`\dot\theta = -\sin\psi\,J_{\omega x} + \cos\psi\,J_{\omega y}`.  On a planar root
    (Krang) the root does not tilt, and the map is the identity.

    Raises:
        InvalidInputError: a speed of the root other than the forward one, the heading and the pitch.
    """
    q = robot.check_configuration(q)
    layout, names = robot.layout, robot.speed_names
    root_frame = robot.model.names[1]  # Pinocchio names the root joint's frame after it
    J = robot.frame_jacobian(q, root_frame, "world")
    roll, pitch, yaw = pin.rpy.matrixToRpy(robot.frame_placement(q, root_frame).rotation)
    cos_yaw, sin_yaw = math.cos(yaw), math.sin(yaw)
    heading = robot.coordinate(q, robot.heading_coordinate)
    rows = np.eye(robot.n_speeds)
    rows[layout.forward] = math.cos(heading) * J[0] + math.sin(heading) * J[1]
    if layout.heading is not None:
        rows[layout.heading] = J[5] + math.tan(pitch) * (cos_yaw * J[3] + sin_yaw * J[4])
    for k, name in enumerate(names):
        if k in (layout.forward, layout.heading) or name in robot.joint_coordinate_ids:
            continue
        if name != robot.pitch_coordinate:
            raise InvalidInputError(
                "robot", "root speeds that are the forward speed, the heading rate or the pitch", f"the speed {name!r}"
            )
        rows[k] = -sin_yaw * J[3] + cos_yaw * J[4]
    return rows


def wheel_state_map(robot: WheeledRobot, equilibrium: Equilibrium) -> np.ndarray:
    """``d (wheel states) / d (full state)`` at ``equilibrium``, shape ``(6, 2 n_speeds)``.

    The wheel states (:data:`WHEEL_STATES`) as the controller measures them, per full state
    ``(delta, u)``: the rows of :func:`position_map` of the forward speed, the heading and
    the pitch, on the positions and again on the speeds.
    """
    rows = position_map(robot, equilibrium.q)[wheel_speeds(robot)]
    n = robot.n_speeds
    result = np.zeros((6, 2 * n))
    result[:3, :n] = rows
    result[3:, n:] = rows
    return result


def wheel_states_of_full(robot: WheeledRobot) -> np.ndarray:
    """Indices of the wheel-state speeds' positions and rates within the full state, shape ``(6,)``.

    Where :func:`position_map` is the identity there (a planar root: Krang), the wheel states
    are these entries of the full state; in general they are :func:`wheel_state_map` of it.
    """
    free = wheel_speeds(robot)
    return np.concatenate((free, robot.n_speeds + free))


def _measured(model_A: np.ndarray, model_B: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(T A T^-1, T B)`` with ``T = diag(rows, rows)``: a model whose positions and rates are ``rows`` of its own."""
    n = rows.shape[0]
    T = np.zeros((2 * n, 2 * n))
    T[:n, :n], T[n:, n:] = rows, rows
    return np.linalg.solve(T.T, (T @ model_A).T).T, T @ model_B


def wheel_state_model(robot: WheeledRobot, equilibrium: Equilibrium) -> LinearModel:
    """Linear model with every joint locked: states :data:`WHEEL_STATES`, inputs the wheel torques.

    The free rows of the reduced equations (forward, heading, pitch) with the joints still,
    from :func:`~krang_dyn.analysis.derivatives.inverse_dynamics_derivatives` along the chart,
    then read as the controller measures them (:func:`position_map`).
    """
    free = wheel_speeds(robot)
    zero = np.zeros(robot.n_speeds)
    d = inverse_dynamics_derivatives(robot, equilibrium.q, zero, zero)
    mass = d.mass_matrix[np.ix_(free, free)]
    stiffness = d.d_ddelta[np.ix_(free, free)]
    damping = d.d_du[np.ix_(free, free)]
    inputs = robot.input_matrix(equilibrium.q)[np.ix_(free, np.array(robot.layout.wheel_torques))]
    A = np.zeros((6, 6))
    A[:3, 3:] = np.eye(3)
    A[3:, :3] = -np.linalg.solve(mass, stiffness)
    A[3:, 3:] = -np.linalg.solve(mass, damping)
    B = np.zeros((6, len(robot.layout.wheel_torques)))
    B[3:] = np.linalg.solve(mass, inputs)
    A, B = _measured(A, B, position_map(robot, equilibrium.q)[np.ix_(free, free)])
    return LinearModel(A, B, WHEEL_STATES, tuple(robot.torque_names[k] for k in robot.layout.wheel_torques))


def _full_state_names(robot: WheeledRobot) -> tuple[str, ...]:
    forward = robot.layout.forward
    positions = tuple("s" if k == forward else name for k, name in enumerate(robot.speed_names))
    return positions + tuple("xdot" if k == forward else name + "_dot" for k, name in enumerate(robot.speed_names))


def full_state_model(robot: WheeledRobot, equilibrium: Equilibrium) -> LinearModel:
    r"""Linear model of the whole robot: states :math:`(\delta, u)`, inputs every torque.

    The state has ``2 n_speeds`` entries, the chart displacements first; each one's rate is
    the speed at the same index.  On Krang ``delta`` is ``(s, psi, the tree coordinates)``.
    """
    n = robot.n_speeds
    d = forward_dynamics_derivatives(robot, equilibrium.q, np.zeros(n), equilibrium.torques)
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :n] = d.d_ddelta
    A[n:, n:] = d.d_du
    B = np.zeros((2 * n, robot.n_torques))
    B[n:] = d.d_dtau
    return LinearModel(A, B, _full_state_names(robot), robot.torque_names)


def joint_feedback(robot: WheeledRobot, equilibrium: Equilibrium, gains: JointPD) -> np.ndarray:
    r"""The joints' PD and gravity compensation, linearized: shape ``(n_torques, 2 n_speeds)``.

    Each actuated joint :math:`j` (``layout.joints``, torques ``layout.joint_torques``) gets
    :math:`\tau_j = Q_j(q) + k_{p,j} (q_{\mathrm{ref},j} - q_j) - k_{d,j} \dot q_j`; this is its
    change per full state ``(delta, u)`` (rows of the other torques zero).  Gravity
    compensation at the measured ``q`` makes the joint torques depend on every displacement.
    """
    n = robot.n_speeds
    joints, torques = np.array(robot.layout.joints, dtype=int), np.array(robot.layout.joint_torques, dtype=int)
    zero = np.zeros(n)
    stiffness = inverse_dynamics_derivatives(robot, equilibrium.q, zero, zero).d_ddelta
    feedback = np.zeros((robot.n_torques, 2 * n))
    feedback[torques, :n] = stiffness[joints]
    feedback[torques, joints] -= gains.kp
    feedback[torques, n + joints] -= gains.kd
    return feedback


def leg_speeds(robot: WheeledRobot) -> np.ndarray:
    """Indices in ``layout.joints`` of the joints that carry a wheel (a leg's: Upkie's hips and knees), shape ``(k,)``.

    None on a robot whose wheels hang from the root (Krang): its wheel motors' stators sit on
    the chassis or the pitch body, not at the end of a chain of joints.
    """
    model = robot.model
    carrying = {int(j) for w in robot.wheel_joint_ids for j in model.supports[w]}
    return np.array(
        [i for i, k in enumerate(robot.layout.joints) if robot.joint_coordinate_ids[robot.speed_names[k]] in carrying],
        dtype=int,
    )


def wheel_inputs(robot: WheeledRobot, equilibrium: Equilibrium) -> np.ndarray:
    r"""The torques of a unit command of each wheel motor: shape ``(n_torques, n_wheel_torques)``.

    The wheel motor itself (``layout.wheel_torques``), and on the joints that carry a wheel
    (:func:`leg_speeds`) the torques that keep them from accelerating under it at the
    equilibrium: with :math:`D = \partial \dot u / \partial \tau` there, the legs' torques
    :math:`\tau_l = -D_{ll}^{-1} D_{lw} \tau_w`.  A wheel motor at the end of a leg reacts on
    the leg; the wheel-state model assumes the joints locked, and this is what holds them
    (to first order) while their PD acts on the rest.  On a robot without legs (Krang) the
    columns of the identity.
    """
    layout = robot.layout
    wheels = np.array(layout.wheel_torques, dtype=int)
    inputs = np.zeros((robot.n_torques, len(wheels)))
    inputs[wheels, np.arange(len(wheels))] = 1.0
    legs = leg_speeds(robot)
    if len(legs):
        n = robot.n_speeds
        D = forward_dynamics_derivatives(robot, equilibrium.q, np.zeros(n), equilibrium.torques).d_dtau
        rows = np.array(layout.joints, dtype=int)[legs]
        torques = np.array(layout.joint_torques, dtype=int)[legs]
        inputs[torques] = -np.linalg.solve(D[np.ix_(rows, torques)], D[np.ix_(rows, wheels)])
    return inputs


def pd_held_model(robot: WheeledRobot, equilibrium: Equilibrium, gains: JointPD) -> LinearModel:
    r"""The full-state model with the joints held by PD and gravity compensation; inputs the wheel commands.

    Each actuated joint :math:`j` gets
    :math:`\tau_j = Q_j(q) + k_{p,j} (q_{\mathrm{ref},j} - q_j) - k_{d,j} \dot q_j` (:func:`joint_feedback`);
    a wheel command acts through :func:`wheel_inputs`.
    """
    full = full_state_model(robot, equilibrium)
    A = full.A + full.B @ joint_feedback(robot, equilibrium, gains)
    names = tuple(robot.torque_names[k] for k in robot.layout.wheel_torques)
    return LinearModel(A, full.B @ wheel_inputs(robot, equilibrium), full.state_names, names)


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
    """Lumped parameters of the robot at ``equilibrium``; see :class:`LumpedPendulum`.

    For a pitch joint carrying the body on a two-wheeled base (Krang): raises
    :class:`~krang_dyn.errors.InvalidInputError` where the pitch is a free flyer's.
    """
    model, data, q = robot.model, robot.core.data, equilibrium.q
    mount = mount_joint_id(robot)
    axle = axle_midpoint(robot, q)
    pin.centerOfMass(model, data, q, True)  # subtree centres of mass too
    total, body = float(data.mass[0]), float(data.mass[mount])
    body_com = data.oMi[mount].act(data.com[mount])  # Pinocchio keeps subtree centres in the joint's frame
    A = robot.mass_matrix(q)
    p, forward, heading = robot.layout.pitch, robot.layout.forward, robot.layout.heading
    return LumpedPendulum(
        body_mass=body,
        com_distance=float(body_com[2] - axle[2]),
        pitch_inertia=float(A[p, p]),
        rolling_mass=total - body,
        wheel_inertia=float((A[forward, forward] - total) * robot.wheel_radius**2),
        yaw_inertia=float(A[heading, heading]),
        wheel_radius=robot.wheel_radius,
        track_width=robot.track_width,
        gravity=float(-model.gravity.linear[2]),
    )
