"""Analytical derivatives of the reduced (rolling-constrained) dynamics.

The reduced equations are ``F(q, u, udot) = S^T rnea(q, S u, S udot) = B tau``
(gravity and velocity products inside ``rnea``), so with ``A = S^T M S``

    udot = A^{-1} (B tau - S^T h(q, S u)),
    d udot / d q   = -A^{-1} S^T  d rnea/d q (q, S u, S udot)   (mapped to coordinates),
    d udot / d u   = -A^{-1} S^T  d rnea/d v (q, S u, S udot)  S,
    d udot / d tau =  A^{-1} B.

Pinocchio's ``computeRNEADerivatives`` differentiates along its tangent space:
for the planar root that is a displacement in the root's own (moving) axes,
``(dx_local, dy_local, dpsi)``.  The coordinates of the report are world
``X0, Y0`` and ``psi``; to first order ``(dX0, dY0) = R(psi) (dx_local, dy_local)``,
so a coordinate derivative is the tangent derivative times ``R(psi)^T`` on the
root block.  The remaining coordinates (wheel and joint angles) are tangent
entries already, only in a different order.

``S`` is constant, so there is no ``Sdot u`` term: these derivatives are exact
for the constrained system, unlike ``computeABADerivatives`` on the full model,
which knows nothing about the rolling constraints.

External wrenches are not included: ``d udot/d q`` is that of the robot under
gravity, its own velocity and actuator torques only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.linalg.lapack

from krang_dyn import checks
from krang_dyn.model.core import ProjectionCore, SpeedModelCore
from krang_dyn.model.robot import WheeledRobot
from krang_dyn.model.rolling_base import BASE_COORDINATES


@dataclass(frozen=True)
class ForwardDerivatives:
    """Reduced forward dynamics and its Jacobians at one state.

    Attributes:
        udot: accelerations, shape ``(n_speeds,)``.
        d_dq: ``d udot / d coordinates``, shape ``(n_speeds, n_coordinates)``,
            columns in ``robot.coordinate_names`` order (per metre for ``x0, y0``,
            per radian otherwise).
        d_du: ``d udot / d u``, shape ``(n_speeds, n_speeds)``.
        d_dtau: ``d udot / d tau``, shape ``(n_speeds, n_torques)`` [1 / (kg m) etc.].
    """

    udot: np.ndarray
    d_dq: np.ndarray
    d_du: np.ndarray
    d_dtau: np.ndarray


@dataclass(frozen=True)
class InverseDerivatives:
    """Jacobians of the reduced generalized forces ``F = A udot + C u + Q``.

    Attributes:
        d_dq: ``dF / d coordinates``, shape ``(n_speeds, n_coordinates)``.
        d_du: ``dF / d u``, shape ``(n_speeds, n_speeds)``.
        mass_matrix: ``A = dF / d udot``, shape ``(n_speeds, n_speeds)``.
    """

    d_dq: np.ndarray
    d_du: np.ndarray
    mass_matrix: np.ndarray


def tangent_to_coordinates(robot: WheeledRobot, q: np.ndarray) -> np.ndarray:
    """Matrix ``T``, shape ``(model.nv, n_coordinates)``, from coordinate to tangent changes.

    ``dv = T dc`` is the tangent displacement of a small change ``dc`` of the coordinates
    (first order).

    A row-vector derivative along Pinocchio's tangent, ``D`` (``(..., nv)``),
    becomes the derivative along the coordinates as ``D @ T``.
    """
    q = robot.check_configuration(q)
    model = robot.model
    n_coordinates = len(robot.coordinate_names)
    T = np.zeros((model.nv, n_coordinates))
    cos_psi, sin_psi = q[2], q[3]
    # Root block: local displacement = R(psi)^T world displacement.
    T[0, 0], T[0, 1] = cos_psi, sin_psi
    T[1, 0], T[1, 1] = -sin_psi, cos_psi
    T[2, 2] = 1.0
    left_v, right_v = robot.wheel_velocity_indices
    T[left_v, 3] = 1.0
    T[right_v, 4] = 1.0
    T[robot.tree_velocity_indices, np.arange(5, n_coordinates)] = 1.0
    return T


def inverse_dynamics_derivatives(robot: WheeledRobot, q: np.ndarray, u: np.ndarray,
                                 udot: np.ndarray) -> InverseDerivatives:
    """Jacobians of ``F(q, u, udot) = S^T rnea(q, S u, S udot)``; see :class:`InverseDerivatives`.

    Args:
        q: configuration, shape ``(model.nq,)``.  u, udot: shape ``(n_speeds,)``.
    """
    q = robot.check_configuration(q)
    u = checks.vector(u, robot.n_speeds, "u")
    udot = checks.vector(udot, robot.n_speeds, "udot")
    S = robot.speed_map(q)
    dq, dv, da = pin.computeRNEADerivatives(robot.model, robot.core.data, q, S @ u, S @ udot)
    # Pinocchio fills only the upper triangle of the mass matrix here.
    M = np.triu(da) + np.triu(da, 1).T
    St = S.T
    return InverseDerivatives(d_dq=St @ dq @ tangent_to_coordinates(robot, q),
                              d_du=St @ dv @ S,
                              mass_matrix=St @ M @ S)


def forward_dynamics_derivatives(robot: WheeledRobot, q: np.ndarray, u: np.ndarray,
                                 tau: np.ndarray) -> ForwardDerivatives:
    """Accelerations and their Jacobians at ``(q, u, tau)``; see :class:`ForwardDerivatives`.

    On the quasi-velocity path, Pinocchio's ``computeABADerivatives`` on the
    speed model (:meth:`SpeedModelCore.forward_dynamics_derivatives
    <krang_dyn.model.core.SpeedModelCore.forward_dynamics_derivatives>`, which
    adds the turning term's share of ``d udot / d u``): ``A^{-1}`` comes from
    Pinocchio and no linear system is solved, so no threaded LAPACK call can
    stall.  The dynamics do not depend on ``x0, y0, psi`` (level ground) nor on
    the wheel angles (axisymmetric wheels): those columns of ``d_dq`` are zero.
    On the projection path, the full model's RNEA derivatives projected with
    ``S`` (:func:`inverse_dynamics_derivatives`) and one Cholesky factorization
    of ``A`` (LAPACK directly, without scipy's per-call finiteness scans).

    Args:
        q: configuration, shape ``(model.nq,)``.  u: speeds, shape ``(n_speeds,)``.
        tau: actuator torques, shape ``(n_torques,)`` [N m].
    """
    q, u, tau = robot.check_arguments(q, u, tau)
    core = robot.core
    if not isinstance(core, SpeedModelCore):
        return _projected_forward_derivatives(robot, q, u, tau)
    B = core.input_matrix(q)
    udot, d_dq, d_du, a_inverse = core.forward_dynamics_derivatives(q, u, B.dot(tau), len(BASE_COORDINATES))
    return ForwardDerivatives(udot=udot, d_dq=d_dq, d_du=d_du, d_dtau=a_inverse.dot(B))


def _projected_forward_derivatives(robot: WheeledRobot, q: np.ndarray, u: np.ndarray,
                                   tau: np.ndarray) -> ForwardDerivatives:
    """The projection path of :func:`forward_dynamics_derivatives` (checked arguments)."""
    core = robot.core
    assert isinstance(core, ProjectionCore)
    udot = core.forward_dynamics(q, u, core.input_matrix(q) @ tau)
    inverse = inverse_dynamics_derivatives(robot, q, u, udot)
    factor, info = scipy.linalg.lapack.dpotrf(inverse.mass_matrix, lower=False, clean=False)
    if info != 0:
        raise np.linalg.LinAlgError(f"the mass matrix is not positive definite (LAPACK dpotrf info {info})")

    def solve(rhs: np.ndarray) -> np.ndarray:
        return scipy.linalg.lapack.dpotrs(factor, rhs, lower=False)[0]

    return ForwardDerivatives(udot=udot, d_dq=-solve(inverse.d_dq), d_du=-solve(inverse.d_du),
                              d_dtau=solve(core.input_matrix(q)))
