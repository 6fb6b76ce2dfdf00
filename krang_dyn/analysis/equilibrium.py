"""Balanced configurations of a wheeled tree.

Vocabulary.  The *pitch* is the coordinate of the unactuated motor mount joint
(``robot.speed_names[robot.unactuated_speed]``), a rotation about the axle.
An *equilibrium* at a pose of the other joints is the pitch that puts the total
centre of mass over the axle (no horizontal offset along the heading ``x0``),
with the joints held by their gravity torques and wheel torques zero: then
``u = 0, udot = 0`` is a solution of the dynamics.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError, NoEquilibriumError
from krang_dyn.model.planar import wrap_angle
from krang_dyn.model.robot import WheeledRobot


@dataclass(frozen=True)
class Equilibrium:
    """A balanced configuration.

    Attributes:
        q: configuration, shape ``(model.nq,)``.
        coordinates: its named coordinates.
        pitch: the pitch coordinate's value [rad].
        com_offset: residual centre-of-mass offset from the axle along ``x0`` [m].
        com_height: height of the centre of mass above the axle [m].
        torques: holding torques, shape ``(n_torques,)`` [N m]: gravity on the
            joints, zero on the wheels.
    """

    q: np.ndarray
    coordinates: dict[str, float]
    pitch: float
    com_offset: float
    com_height: float
    torques: np.ndarray


def pitch_name(robot: WheeledRobot) -> str:
    """Name of the pitch coordinate (the unactuated motor mount joint).

    Raises:
        InvalidInputError: ``robot`` has a rigid chassis: it does not balance.
    """
    if robot.unactuated_speed is None:
        raise InvalidInputError("robot", "a balancing robot (loaded with motor_mount_joint)",
                                f"{robot.name!r}, a rigid chassis")
    return robot.speed_names[robot.unactuated_speed]


def mount_joint_id(robot: WheeledRobot) -> int:
    """Pinocchio joint id of the pitch (motor mount) joint."""
    return robot.tree_joint_ids[robot.speed_names.index(pitch_name(robot)) - 2]


def actuated_tree_speeds(robot: WheeledRobot) -> np.ndarray:
    """Speed indices of the actuated tree joints (every tree joint but the pitch).

    Returns:
        Shape ``(n_torques - 2,)``, in the order of the torques after the two wheels.
    """
    return np.array([k for k in range(2, robot.n_speeds) if k != robot.unactuated_speed])


def axle_midpoint(robot: WheeledRobot, data: pin.Data) -> np.ndarray:
    """World position of the axle midpoint, shape ``(3,)`` [m].

    Read from the root placement in ``data`` (forward kinematics must have been run on it).
    """
    return data.oMi[1].translation + np.array([0.0, 0.0, robot.wheel_radius])


def _com_offset(robot: WheeledRobot, q: np.ndarray) -> tuple[float, float]:
    """Centre of mass relative to the axle midpoint: (along x0, along z) [m]."""
    data = robot.core.data
    com = pin.centerOfMass(robot.model, data, q)
    d = com - axle_midpoint(robot, data)
    return float(q[2] * d[0] + q[3] * d[1]), float(d[2])


def find_equilibrium(robot: WheeledRobot, pose: Mapping[str, float] | None = None,
                     tolerance: float = 1e-12) -> Equilibrium:
    """The upright pitch that balances ``pose``.

    The tree above the mount joint rotates rigidly about the axle with the
    pitch, so the centre of mass offset is ``a cos p + b sin p + c`` exactly;
    three evaluations give ``a, b, c``, the root of the upright branch (centre
    of mass above the axle) is taken, then polished by Newton steps on the
    model itself.

    Args:
        pose: coordinates of the other joints (and optionally ``x0, y0, psi``,
            wheel angles), as for ``robot.configuration``; a value given for the
            pitch coordinate is ignored.
        tolerance: required ``|com_offset|`` [m].

    Raises:
        NoEquilibriumError: the rotating part's centre of mass lies on the axle
            (every pitch balances, none is upright), or the fixed part's offset
            cannot be cancelled, or the root lies outside the pitch joint's limits.
    """
    pose = dict(checks.mapping(pose, "pose") if pose is not None else {})
    name = pitch_name(robot)

    def offset(pitch: float) -> tuple[float, float]:
        return _com_offset(robot, robot.configuration({**pose, name: pitch}))

    f0, fpi, fhalf = offset(0.0)[0], offset(math.pi)[0], offset(0.5 * math.pi)[0]
    c = 0.5 * (f0 + fpi)
    a, b = 0.5 * (f0 - fpi), fhalf - c
    radius = math.hypot(a, b)
    if radius < 1e-9:
        raise NoEquilibriumError(f"pose {pose}: the part carried by {name!r} has its centre of mass on the "
                                 "axle; no pitch is an isolated upright equilibrium")
    if abs(c) > radius:
        raise NoEquilibriumError(f"pose {pose}: the centre of mass cannot be brought over the axle "
                                 f"(fixed offset {c:.4g} m exceeds the rotating part's reach {radius:.4g} m)")
    phase, spread = math.atan2(b, a), math.acos(-c / radius)
    candidates = [wrap_angle(phase + sign * spread) for sign in (1.0, -1.0)]
    pitch = max(candidates, key=lambda p: offset(p)[1])
    for _ in range(8):
        value = offset(pitch)[0]
        if abs(value) <= tolerance:
            break
        slope = (offset(pitch + 1e-7)[0] - offset(pitch - 1e-7)[0]) / 2e-7
        pitch -= value / slope
    q = robot.configuration({**pose, name: pitch})
    value, height = _com_offset(robot, q)
    if abs(value) > max(tolerance, 1e-10):
        raise NoEquilibriumError(f"pose {pose}: Newton did not converge (offset {value:.3g} m)")
    joint = robot.model.joints[mount_joint_id(robot)]
    if joint.nq == 1:
        low, high = robot.model.lowerPositionLimit[joint.idx_q], robot.model.upperPositionLimit[joint.idx_q]
        if not low <= pitch <= high:
            raise NoEquilibriumError(f"pose {pose}: balancing pitch {pitch:.4f} rad is outside {name!r}'s "
                                     f"limits [{low}, {high}]")
    torques = holding_torques(robot, q)
    return Equilibrium(q, robot.coordinates(q), float(pitch), value, height, torques)


def holding_torques(robot: WheeledRobot, q: np.ndarray) -> np.ndarray:
    """Torques, shape ``(n_torques,)`` [N m], that hold ``q`` still where that is possible.

    Gravity on the joint rows, from the wheel rows (zero on level ground).
    """
    return robot.inverse_dynamics(q, np.zeros(robot.n_speeds), np.zeros(robot.n_speeds)).torques
