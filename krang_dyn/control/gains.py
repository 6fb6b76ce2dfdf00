"""Gains of the balance controller: LQR on the wheel states, PD on the joints.

The Riccati solve itself is :func:`krang_dyn.control.lqr.lqr`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from krang_dyn import checks
from krang_dyn.analysis.equilibrium import actuated_tree_speeds
from krang_dyn.analysis.linearization import LinearModel
from krang_dyn.control.lqr import LQR, lqr
from krang_dyn.model.robot import WheeledRobot

DEFAULT_STATE_SCALES = (0.05, 0.05, 0.03, 0.3, 0.5, 0.3)
"""Bryson's rule: acceptable excursions of :data:`~krang_dyn.analysis.linearization.WHEEL_STATES`
(m, rad, rad, m/s, rad/s, rad/s)."""
DEFAULT_TORQUE_SCALE = 30.0
"""Acceptable wheel torque [N m] in the LQR cost."""


def wheel_lqr(model: LinearModel, state_scales: Sequence[float] = DEFAULT_STATE_SCALES,
              torque_scale: float = DEFAULT_TORQUE_SCALE) -> LQR:
    """LQR on a 6-state wheel model with Bryson-rule weights.

    Args:
        model: states :data:`~krang_dyn.analysis.linearization.WHEEL_STATES`, inputs the wheel torques.
        state_scales: acceptable excursion of each state, shape ``(6,)``.
        torque_scale: acceptable wheel torque [N m].
    """
    scales = np.asarray(state_scales, dtype=float)
    Q = np.diag(1.0 / scales**2)
    R = np.eye(model.B.shape[1]) / checks.positive(torque_scale, "torque_scale") ** 2
    return lqr(model.A, model.B, Q, R)


@dataclass(frozen=True)
class JointGains:
    """PD gains of the actuated tree joints, in torque order after the wheels.

    Attributes:
        kp: shape ``(n_torques - 2,)`` [N m / rad].  kd: same shape [N m s / rad].
    """

    kp: np.ndarray
    kd: np.ndarray


def joint_inertias(robot: WheeledRobot, q: np.ndarray) -> np.ndarray:
    """Each actuated tree joint's own inertia ``A_jj`` at ``q``, shape ``(n_torques - 2,)``
    [kg m^2], in torque order after the wheels."""
    return np.diag(robot.mass_matrix(q))[actuated_tree_speeds(robot)]


def joint_gains(robot: WheeledRobot, q: np.ndarray, frequency: float = 20.0, damping: float = 1.0) -> JointGains:
    """PD gains scaled by each joint's own inertia ``A_jj`` at ``q`` so that each
    joint alone would be a second-order system of ``frequency`` [rad/s] and
    damping ratio ``damping``: the light wrist gets gains it can follow at 1 kHz."""
    frequency = checks.positive(frequency, "frequency")
    damping = checks.positive(damping, "damping")
    inertia = joint_inertias(robot, q)
    return JointGains(kp=inertia * frequency**2, kd=inertia * 2 * damping * frequency)
