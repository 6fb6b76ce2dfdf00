r"""Balanced configurations of a robot on wheels.

Vocabulary.  The *pitch* is the passive rotation about the wheels' axle, the coordinate
``robot.pitch_coordinate``: a joint of the tree (Krang's motor mount ``q_imu``) or the
free flyer's pitch (Upkie).  An *equilibrium* at a pose of the other joints is the pitch
at which the robot rests, ``u = 0, udot = 0``, held by its motors alone.  At rest the
reduced equations are :math:`Q(q) = B(q)\,\tau`, so :math:`Q` must lie in the range of
:math:`B`.  A balancing robot has one direction :math:`w` no motor pushes
(:math:`w^T B = 0`: rolling the whole robot about the ground with every joint still), and
the condition is :math:`w^T Q = 0`: the gravity moment about the pitch axis that no motor
can hold vanishes, the centre of mass lies over the axle (Krang) or the contact line
(Upkie).  Per unit weight, that moment is a length, the *unbalance*
:math:`w^T Q / (w_{\text{pitch}}\, m g)` [m]; for a robot whose wheels carry their centre
of mass on the axle it is the centre of mass's offset from the axle along the heading.

On a free flyer each trial configuration goes through ``robot.on_ground``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError, InvalidTypeError, NoEquilibriumError
from krang_dyn.model.planar import wrap_angle
from krang_dyn.model.robot import WheeledRobot


@dataclass(frozen=True)
class Equilibrium:
    """A balanced configuration.

    Attributes:
        q: configuration (on the ground), shape ``(model.nq,)``.
        coordinates: its named coordinates.
        pitch: the pitch coordinate's value [rad].
        com_offset: the residual unbalance [m] (see the module): the centre of mass's offset
            from the axle along the heading, for wheels with their centre of mass on the axle.
        com_height: height of the centre of mass above the axle (the wheel centres' midpoint) [m].
        torques: holding torques, shape ``(n_torques,)`` [N m]: gravity on the
            joints; zero on the wheels (up to a wheel's own centre-of-mass offset from its axle).
    """

    q: np.ndarray
    coordinates: dict[str, float]
    pitch: float
    com_offset: float
    com_height: float
    torques: np.ndarray


def pitch_name(robot: WheeledRobot) -> str:
    """Name of the pitch coordinate (``robot.pitch_coordinate``).

    Raises:
        InvalidInputError: ``robot`` has a rigid chassis: it does not balance.
    """
    if robot.pitch_coordinate is None:
        raise InvalidInputError(
            "robot",
            "a balancing robot (a passive pitch: motor_mount_joint, or a free flyer on two wheels)",
            f"{robot.name!r}, a rigid chassis",
        )
    return robot.pitch_coordinate


def mount_joint_id(robot: WheeledRobot) -> int:
    """Pinocchio joint id of the pitch joint (the motor mount).

    Raises:
        InvalidInputError: the robot does not balance, or its pitch is the free flyer's, not a joint.
    """
    name = pitch_name(robot)
    if name not in robot.joint_coordinate_ids:
        raise InvalidInputError(
            "robot", "a pitch joint of the tree (a motor mount)", f"{robot.name!r}, whose pitch {name!r} is the root's"
        )
    return robot.joint_coordinate_ids[name]


def actuated_tree_speeds(robot: WheeledRobot) -> np.ndarray:
    """Speed indices of the actuated joints other than the wheels (``robot.layout.joints``).

    Returns:
        Shape ``(len(layout.joints),)``, in the order of their torques ``layout.joint_torques``.
    """
    return np.array(robot.layout.joints, dtype=int)


def axle_midpoint(robot: WheeledRobot, q: np.ndarray) -> np.ndarray:
    """World position of the axle midpoint, shape ``(3,)`` [m]: the contact points' mean, a wheel radius up."""
    return robot.contact_points(q).mean(axis=0) + np.array([0.0, 0.0, robot.wheel_radius])


def _com_offset(robot: WheeledRobot, q: np.ndarray) -> tuple[float, float]:
    """The unbalance (see the module) and the centre of mass's height above the axle midpoint [m].

    Raises:
        InvalidInputError: the robot has not exactly one direction no motor pushes, or the pitch
            is not in it.
    """
    B = robot.input_matrix(q)
    free = scipy.linalg.null_space(B.T)
    if free.shape[1] != 1:
        raise InvalidInputError(
            "robot", "one direction no motor pushes (the passive pitch)", f"{free.shape[1]} at {robot.coordinates(q)}"
        )
    w = free[:, 0]
    pitch = robot.layout.pitch
    if pitch is None or abs(w[pitch]) < 1e-9 * np.abs(w).max():
        raise InvalidInputError("robot", "a passive pitch that no motor turns", f"{robot.name!r}")
    weight = sum(inertia.mass for inertia in robot.model.inertias) * -robot.model.gravity.linear[2]
    com = robot.center_of_mass(q)
    return -float(w @ robot.gravity(q)) / (w[pitch] * weight), float(com[2] - axle_midpoint(robot, q)[2])


_SAMPLES = (-0.25 * math.pi, 0.0, 0.25 * math.pi)
"""Pitches [rad] at which :func:`find_equilibrium` samples the unbalance and the height."""


def find_equilibrium(
    robot: WheeledRobot, pose: Mapping[str, float] | None = None, tolerance: float = 1e-12
) -> Equilibrium:
    """The upright pitch that balances ``pose``.

    When the part above the pitch turns rigidly about the axle with it, the
    unbalance is ``a cos p + b sin p + c`` exactly, and so is the centre of mass's
    height; three evaluations (pitches :data:`_SAMPLES`, near upright, where a free
    flyer reaches the ground) give ``a, b, c``, the root of the upright branch
    (centre of mass above the axle) is taken, then polished by Newton steps on the
    model itself (which also absorbs what the form leaves out: the wheels' own
    centres of mass as they roll).

    Args:
        pose: coordinates of the other joints (and optionally the position,
            heading, wheel angles), as for ``robot.configuration``; a value given
            for the pitch coordinate is ignored.
        tolerance: required ``|com_offset|`` [m].

    Raises:
        InvalidInputError: the robot does not balance (a rigid chassis).
        NoEquilibriumError: the rotating part's centre of mass lies on the axle
            (every pitch balances, none is upright), or the fixed part's offset
            cannot be cancelled, or the root lies outside the pitch joint's limits.
    """
    if not isinstance(robot, WheeledRobot):
        raise InvalidTypeError("robot", "a WheeledRobot", type(robot).__name__)
    pose = dict(checks.mapping(pose, "pose") if pose is not None else {})
    tolerance = checks.real(tolerance, "tolerance")
    if tolerance < 0:
        raise InvalidInputError("tolerance", "a length >= 0 [m]", tolerance)
    name = pitch_name(robot)

    def configuration(pitch: float) -> np.ndarray:
        return robot.on_ground(robot.configuration({**pose, name: pitch}))

    def offset(pitch: float) -> tuple[float, float]:
        return _com_offset(robot, configuration(pitch))

    samples = np.array(_SAMPLES)
    fit = np.linalg.solve(
        np.column_stack((np.cos(samples), np.sin(samples), np.ones(3))), np.array([offset(p) for p in samples])
    )
    (a, b, c), rise = fit[:, 0], fit[:, 1]  # each column: its (cos, sin, 1) coefficients
    radius = math.hypot(a, b)
    if radius < 1e-9:
        raise NoEquilibriumError(
            f"pose {pose}: the part carried by {name!r} has its centre of mass on the "
            "axle; no pitch is an isolated upright equilibrium"
        )
    if abs(c) > radius:
        raise NoEquilibriumError(
            f"pose {pose}: the centre of mass cannot be brought over the axle "
            f"(fixed offset {c:.4g} m exceeds the rotating part's reach {radius:.4g} m)"
        )
    phase, spread = math.atan2(b, a), math.acos(-c / radius)
    candidates = [wrap_angle(phase + sign * spread) for sign in (1.0, -1.0)]
    # the upright one, by the height's own fit: the other may hang the robot upside down
    pitch = max(candidates, key=lambda p: rise @ (math.cos(p), math.sin(p), 1.0))
    for _ in range(8):
        value = offset(pitch)[0]
        if abs(value) <= tolerance:
            break
        slope = (offset(pitch + 1e-7)[0] - offset(pitch - 1e-7)[0]) / 2e-7
        pitch -= value / slope
    q = configuration(pitch)
    value, height = _com_offset(robot, q)
    if abs(value) > max(tolerance, 1e-10):
        raise NoEquilibriumError(f"pose {pose}: Newton did not converge (offset {value:.3g} m)")
    joint_id = robot.joint_coordinate_ids.get(name)
    if joint_id is not None and robot.model.joints[joint_id].nq == 1:
        joint = robot.model.joints[joint_id]
        low, high = robot.model.lowerPositionLimit[joint.idx_q], robot.model.upperPositionLimit[joint.idx_q]
        if not low <= pitch <= high:
            raise NoEquilibriumError(
                f"pose {pose}: balancing pitch {pitch:.4f} rad is outside {name!r}'s limits [{low}, {high}]"
            )
    torques = holding_torques(robot, q)
    return Equilibrium(q, robot.coordinates(q), float(pitch), value, height, torques)


def holding_torques(robot: WheeledRobot, q: np.ndarray) -> np.ndarray:
    """Torques, shape ``(n_torques,)`` [N m], that hold ``q`` still where that is possible.

    Gravity on the joint rows, from the wheel rows (zero on level ground); where ``B``
    is not square on the actuated rows, the least-squares torques.
    """
    return robot.inverse_dynamics(q, np.zeros(robot.n_speeds), np.zeros(robot.n_speeds)).torques
