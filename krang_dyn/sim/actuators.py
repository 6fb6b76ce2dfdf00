"""Saturating actuators: the torque each motor of the plant can give.

:func:`effort_limits` reads the URDF's effort limits (``robot.model.effortLimit``, one per
Pinocchio velocity) in the order of ``robot.torque_names``: the wheel motors
(``layout.wheel_torques``) from the wheel joints, every other motor (``layout.joint_torques``)
from the joint it drives (``layout.joints``).  A URDF effort of 0 (Krang's placeholders) or
an infinite one gives no limit.

:func:`torque_limits` checks a user's limits, and :func:`saturate` applies them:
``clip(tau, -limits, limits)``, the plant's actuators, as
``simulate(..., torque_limits=...)`` does at every control sample.
"""

from __future__ import annotations

import math

import numpy as np

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.model.robot import WheeledRobot

NO_LIMIT_ABOVE = 1e300
"""URDF efforts at or above this [N m] are Pinocchio's "none given" (``numpy.finfo(float).max``)."""


def effort_limits(robot: WheeledRobot, unknown: float = math.inf) -> np.ndarray:
    """The URDF's effort limit of each motor [N m or N], shape ``(n_torques,)``, order ``robot.torque_names``.

    Args:
        robot: the robot.
        unknown: the limit of a motor whose joint gives none (effort 0 or infinite) [N m], > 0
            (default: no limit).
    """
    unknown = math.inf if unknown == math.inf else checks.positive(unknown, "unknown")
    model, layout = robot.model, robot.layout
    joints = np.full(robot.n_torques, -1, dtype=int)
    joints[list(layout.wheel_torques)] = robot.wheel_joint_ids
    joints[list(layout.joint_torques)] = [robot.joint_coordinate_ids[robot.speed_names[k]] for k in layout.joints]
    limits = np.full(robot.n_torques, unknown)
    for i, joint in enumerate(joints):
        if joint < 0:  # a motor that drives no single joint: the URDF says nothing about it
            continue
        effort = float(model.effortLimit[model.joints[int(joint)].idx_v])
        if 0 < effort < NO_LIMIT_ABOVE:
            limits[i] = effort
    return limits


def torque_limits(robot: WheeledRobot, limits, name: str = "torque_limits") -> np.ndarray:
    """``limits`` checked: shape ``(n_torques,)``, every entry > 0 (``inf``: that motor unlimited) [N m]."""
    raw = np.asarray(limits) if not isinstance(limits, (str, bytes)) else np.asarray(None)
    if raw.dtype.kind not in "iuf":
        raise InvalidTypeError(
            name, "an array of real numbers [N m] (e.g. effort_limits(robot))", type(limits).__name__
        )
    raw = raw.astype(float)
    unlimited = np.isposinf(raw)
    array = checks.vector(np.where(unlimited, 1.0, raw), robot.n_torques, name).copy()
    array[unlimited] = math.inf
    if not (array > 0).all():
        raise InvalidInputError(name, "limits > 0 (inf: no limit) [N m]", array.tolist())
    return array


def saturate(tau: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """``tau`` clipped to ``[-limits, limits]`` (a new array), shapes ``(n_torques,)``."""
    return np.clip(tau, -limits, limits)
