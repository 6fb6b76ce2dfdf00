"""Gains of the balance controller: LQR on the wheel states, PD on the joints.

The Riccati solve itself is :func:`krang_dyn.control.lqr.lqr`; :class:`BalanceGains`
holds both kinds for :class:`krang_dyn.control.balance.BalanceController`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from krang_dyn import checks
from krang_dyn.analysis.equilibrium import Equilibrium, actuated_tree_speeds
from krang_dyn.analysis.linearization import LinearModel, wheel_state_model
from krang_dyn.control.lqr import LQR, DiscreteLQR, discrete_lqr, lqr
from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.model.robot import WheeledRobot

DEFAULT_STATE_SCALES = (0.05, 0.05, 0.03, 0.3, 0.5, 0.3)
"""Bryson's rule: acceptable excursions of :data:`~krang_dyn.analysis.linearization.WHEEL_STATES`
(m, rad, rad, m/s, rad/s, rad/s)."""
DEFAULT_TORQUE_SCALE = 30.0
"""Acceptable wheel torque [N m] in the LQR cost (lowered to the wheel motors' effort limit where
that is less: :func:`wheel_torque_scale`)."""


def wheel_lqr(
    model: LinearModel,
    state_scales: Sequence[float] = DEFAULT_STATE_SCALES,
    torque_scale: float = DEFAULT_TORQUE_SCALE,
    period: float | None = None,
) -> LQR | DiscreteLQR:
    """LQR on a 6-state wheel model with Bryson-rule weights.

    Args:
        model: states :data:`~krang_dyn.analysis.linearization.WHEEL_STATES`, inputs the wheel torques.
        state_scales: acceptable excursion of each state, shape ``(6,)``.
        torque_scale: acceptable wheel torque [N m].
        period: control period [s]: the gain is designed for the system sampled with a
            zero-order hold at it (:func:`~krang_dyn.control.lqr.discrete_lqr`); ``None``:
            continuous time.

    Raises:
        InvalidInputError: a scale is not a finite number > 0, or no stabilizing gain exists.
        InvalidTypeError: ``model`` is not a :class:`~krang_dyn.analysis.linearization.LinearModel`.
    """
    if not isinstance(model, LinearModel):
        raise InvalidTypeError("model", "a LinearModel", type(model).__name__)
    scales = checks.vector(state_scales, 6, "state_scales")
    if not (scales > 0).all():
        raise InvalidInputError("state_scales", "entries > 0 (acceptable excursions)", scales.tolist())
    Q = np.diag(1.0 / scales**2)
    R = np.eye(model.B.shape[1]) / checks.positive(torque_scale, "torque_scale") ** 2
    if period is None:
        return lqr(model.A, model.B, Q, R)
    return discrete_lqr(model.A, model.B, Q, R, period)


@dataclass(frozen=True)
class JointGains:
    """PD gains of the actuated joints other than the wheels (``robot.layout.joints``), in that order.

    Attributes:
        kp: shape ``(len(layout.joints),)`` [N m / rad].  kd: same shape [N m s / rad].
    """

    kp: np.ndarray
    kd: np.ndarray


def joint_inertias(robot: WheeledRobot, q: np.ndarray) -> np.ndarray:
    r"""Each actuated joint's own inertia :math:`A_{jj}` at ``q`` [kg m²].

    Returns:
        Shape ``(len(layout.joints),)``, in ``layout.joints`` order.
    """
    return np.diag(robot.mass_matrix(q))[actuated_tree_speeds(robot)]


def effective_joint_inertias(robot: WheeledRobot, q: np.ndarray) -> np.ndarray:
    r"""The inertia each actuated joint's motor feels with every other speed free.

    That is :math:`1 / (A^{-1})_{jj}` at ``q`` [kg m²], never more than :math:`A_{jj}` (:func:`joint_inertias`).

    Returns:
        Shape ``(len(layout.joints),)``, in ``layout.joints`` order.
    """
    return 1.0 / np.diag(np.linalg.inv(robot.mass_matrix(q)))[actuated_tree_speeds(robot)]


def joint_gains(robot: WheeledRobot, q: np.ndarray, frequency: float = 20.0, damping: float = 1.0) -> JointGains:
    r"""PD gains scaled by each joint's effective inertia :math:`m_j` at ``q`` (:func:`effective_joint_inertias`).

    Each joint becomes a second-order system of natural frequency
    :math:`\omega` = ``frequency`` [rad/s] and damping ratio :math:`\zeta` = ``damping``:
    :math:`k_p = m_j \omega^2`, :math:`k_d = 2 \zeta \omega m_j`.  The effective inertia,
    not the joint's own :math:`A_{jj}`: when the neighbours move, a shoulder or wrist motor
    moves far less than :math:`A_{jj}` (up to 19 times less for Krang with its arms out
    sideways), so gains scaled by :math:`A_{jj}` make that loop up to 4 times faster than
    asked, which sampled at 2 ms is unstable.
    """
    frequency = checks.positive(frequency, "frequency")
    damping = checks.positive(damping, "damping")
    inertia = effective_joint_inertias(robot, q)
    return JointGains(kp=inertia * frequency**2, kd=inertia * 2 * damping * frequency)


@dataclass(frozen=True)
class BalanceGains:
    """Every gain of :class:`krang_dyn.control.balance.BalanceController`.

    Attributes:
        wheel: LQR gain :math:`K` on the wheel-state error, shape ``(n_wheel_torques, 6)``
            (rows: the wheel motors ``layout.wheel_torques``, left then right [N m]; columns
            :data:`~krang_dyn.analysis.linearization.WHEEL_STATES`).
        joints: PD gains of the actuated joints other than the wheels.

    Raises:
        InvalidInputError: ``wheel`` is not a finite ``(2, 6)`` matrix (two wheel motors).
        InvalidTypeError: ``joints`` is not a :class:`JointGains`.
    """

    wheel: np.ndarray
    joints: JointGains

    def __post_init__(self) -> None:
        object.__setattr__(self, "wheel", checks.matrix(self.wheel, (2, 6), "gains.wheel"))
        if not isinstance(self.joints, JointGains):
            raise InvalidTypeError("joints", "a JointGains", type(self.joints).__name__)


def wheel_torque_scale(robot: WheeledRobot) -> float:
    """:data:`DEFAULT_TORQUE_SCALE`, or the wheel motors' least effort limit (the URDF's) where that is lower [N m].

    Krang's URDF gives its wheels no limit (30 N m); Upkie's give 1.7 N m.
    """
    model = robot.model
    limits = [float(model.effortLimit[model.joints[j].idx_v]) for j in robot.wheel_joint_ids]
    return min([DEFAULT_TORQUE_SCALE] + [limit for limit in limits if np.isfinite(limit) and limit > 0])


def balance_gains(robot: WheeledRobot, equilibrium: Equilibrium, period: float | None = None) -> BalanceGains:
    """The default gains at ``equilibrium``.

    :func:`wheel_lqr` of :func:`~krang_dyn.analysis.linearization.wheel_state_model`
    (sampled at ``period`` [s] with a zero-order hold, or continuous if ``None``; torque
    scale :func:`wheel_torque_scale`) and :func:`joint_gains` at ``equilibrium.q``.
    """
    model = wheel_state_model(robot, equilibrium)
    return BalanceGains(
        wheel=wheel_lqr(model, torque_scale=wheel_torque_scale(robot), period=period).gain,
        joints=joint_gains(robot, equilibrium.q),
    )
