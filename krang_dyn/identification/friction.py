r"""Joint friction and wheel rolling resistance as columns of the identification's regressor.

Each actuated joint ``j`` (``robot.layout.joints``) loses, to viscous and Coulomb friction,

    f_j = b_j u_j + c_j sgn_eps(u_j),

and each wheel ``k`` to rolling resistance a torque about its axle against its spin relative
to the ground, ``omega_k = a_k u`` (``a_k = axis_k^T J_omega,k S``, the wheel's angular-velocity
row along its own axle):

    r_k = b_k omega_k + c_k sgn_eps(omega_k),   generalized force a_k^T r_k.

``sgn_eps(x) = tanh(x / eps)`` (``eps`` = :data:`SMOOTHING` rad/s by default) is the sign
smoothed so that a joint at rest is not a discontinuity.  All of it is linear in the
coefficients ``phi = (b, c)``: the equations of motion with friction are
``Y pi + Phi(q, u) phi = B tau`` (the motors overcome the friction).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from krang_dyn.model.robot import WheeledRobot

SMOOTHING = 1e-2
"""``eps`` of the smoothed sign [rad/s]."""


@dataclass(frozen=True)
class FrictionModel:
    """Which friction terms the identification fits.

    Attributes:
        joints: viscous and Coulomb friction on every actuated joint other than the wheels.
        wheels: rolling resistance (viscous and Coulomb) on every wheel.
        smoothing: ``eps`` of the smoothed sign [rad/s].
    """

    joints: bool = True
    wheels: bool = True
    smoothing: float = SMOOTHING

    def names(self, robot: WheeledRobot) -> tuple[str, ...]:
        """A name per coefficient, in :meth:`regressor`'s column order."""
        names: list[str] = []
        if self.joints:
            for k in robot.layout.joints:
                names += [f"{robot.speed_names[k]}.viscous", f"{robot.speed_names[k]}.coulomb"]
        if self.wheels:
            for wheel in robot.wheel_names:
                names += [f"{wheel}.rolling_viscous", f"{wheel}.rolling_coulomb"]
        return tuple(names)

    def regressor(self, robot: WheeledRobot, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``Phi(q, u)``, shape ``(n_speeds, len(names))``: the friction's generalized forces per unit coefficient."""
        columns: list[np.ndarray] = []
        if self.joints:
            for k in robot.layout.joints:
                e = np.zeros(robot.n_speeds)
                e[k] = 1.0
                columns += [e * u[k], e * np.tanh(u[k] / self.smoothing)]
        if self.wheels:
            for a in wheel_spin_rows(robot, q):
                omega = float(a @ u)
                columns += [a * omega, a * np.tanh(omega / self.smoothing)]
        return np.column_stack(columns) if columns else np.zeros((robot.n_speeds, 0))


def wheel_spin_rows(robot: WheeledRobot, q: np.ndarray) -> list[np.ndarray]:
    """``a_k``, shape ``(n_speeds,)`` each: wheel ``k`` spins at ``a_k u`` about its axle (relative to the ground)."""
    model, data = robot.model, robot.core.data
    S = robot.core.speed_map(q)
    rows = []
    for joint_id in robot.wheel_joint_ids:
        J = pin.computeJointJacobian(model, data, q, joint_id)  # local axes of the wheel joint
        axis = J[3:, model.joints[joint_id].idx_v]  # the joint's own motion: its axle
        rows.append((axis / np.linalg.norm(axis)) @ J[3:] @ S)
    return rows
