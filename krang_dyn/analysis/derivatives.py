r"""Derivatives of the reduced (rolling-constrained) dynamics, for every robot.

Two kinds of position column.  ``d_dq``: along each named coordinate
(``robot.coordinate_names``), the configuration put back on the ground.  ``d_ddelta``:
along the speeds' *chart*, the displacement ``delta`` (one entry per speed) of

    q(delta) = on_ground(q (+) S(q) delta)

(:func:`chart`; ``(+)`` is ``pin.integrate``): moving speed ``k``'s way for unit time.
Since the independent rows of ``S`` are the identity, ``delta`` is, to first order, the
independent entries of ``pin.difference(q, q(delta))``, and ``d delta / dt = u``: the
linear models of :mod:`krang_dyn.analysis.linearization` take ``(delta, u)`` as their state.

How they are computed depends on the evaluator, which the core says
(``robot.core.analytic_derivatives``):

* **constant speed map** (two wheels hanging from a planar root: Krang, TIAGo): analytical.
  The reduced equations are ``F(q, u, udot) = S^T rnea(q, S u, S udot) = B tau``, so with
  ``A = S^T M S``

      udot = A^{-1} (B tau - S^T h(q, S u)),
      d udot / d q   = -A^{-1} S^T  d rnea/d q (q, S u, S udot)   (mapped to coordinates),
      d udot / d u   = -A^{-1} S^T  d rnea/d v (q, S u, S udot)  S,
      d udot / d tau =  A^{-1} B.

  Pinocchio's ``computeRNEADerivatives`` differentiates along its tangent space: for the
  planar root that is a displacement in the root's own (moving) axes; the core maps it to
  the coordinates (:meth:`~krang_dyn.model.core.DynamicsCore.coordinate_tangent`).  ``S`` is
  constant, so there is no ``Sdot u`` term: these derivatives are exact for the constrained
  system, unlike ``computeABADerivatives`` on the full model, which knows nothing about the
  rolling constraints.  On the quasi-velocity path the forward derivatives are Pinocchio's
  ABA derivatives on the speed model.  The chart columns follow from the coordinate ones:
  ``d_ddelta = d_dq T^T S``
  (:meth:`~krang_dyn.model.core.DynamicsCore.chart_columns`).
* **rolling contacts** (``S(q)``: Upkie, Centauro, or any robot loaded with
  ``evaluation="rolling-contacts"``): ``d udot / d tau = X B`` and ``d udot / d u`` exactly
  (:meth:`~krang_dyn.model.rolling_contacts.RollingContactsCore.speed_derivatives`: the
  constrained solve's matrices, Pinocchio's RNEA derivative in ``v`` and the rolling drift's
  derivative, exact because it is quadratic in ``v``); the position columns from one central
  difference of the core's dynamics along each of Pinocchio's tangent directions (step
  :data:`POSITION_STEP`), carried to the chart by ``S`` and to the coordinates through the
  first-order effect of putting the robot back on the ground.

External wrenches are not included: the derivatives are those of the robot under gravity,
its own velocity and actuator torques only.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import cast

import numpy as np
import pinocchio as pin

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError
from krang_dyn.model.core import DynamicsCore
from krang_dyn.model.robot import WheeledRobot
from krang_dyn.model.rolling_contacts import RollingContactsCore

POSITION_STEP = 1e-5
"""Central-difference step of the general path along each tangent direction and coordinate [m or rad]."""
BASE_COORDINATE_COUNT = 5
"""Coordinates of a two-wheeled base before the tree's: ``x0, y0, psi, theta_l, theta_r``."""


@dataclass(frozen=True)
class ForwardDerivatives:
    """Reduced forward dynamics and its Jacobians at one state.

    Attributes:
        udot: accelerations, shape ``(n_speeds,)``.
        d_dq: ``d udot / d coordinates``, shape ``(n_speeds, n_coordinates)``,
            columns in ``robot.coordinate_names`` order (per metre for positions,
            per radian otherwise); on a free flyer a coordinate the ground fixes
            (the height, the roll) comes back with the ground: its column is ~0.
        d_du: ``d udot / d u``, shape ``(n_speeds, n_speeds)``.
        d_dtau: ``d udot / d tau``, shape ``(n_speeds, n_torques)`` [1 / (kg m) etc.].
        d_ddelta: ``d udot / d delta`` along the chart (see the module), shape
            ``(n_speeds, n_speeds)``, one column per speed.
    """

    udot: np.ndarray
    d_dq: np.ndarray
    d_du: np.ndarray
    d_dtau: np.ndarray
    d_ddelta: np.ndarray


@dataclass(frozen=True)
class InverseDerivatives:
    """Jacobians of the reduced generalized forces ``F = A udot + C u + Q``.

    Attributes:
        d_dq: ``dF / d coordinates``, shape ``(n_speeds, n_coordinates)``.
        d_du: ``dF / d u``, shape ``(n_speeds, n_speeds)``.
        mass_matrix: ``A = dF / d udot``, shape ``(n_speeds, n_speeds)``.
        d_ddelta: ``dF / d delta`` along the chart, shape ``(n_speeds, n_speeds)``.
    """

    d_dq: np.ndarray
    d_du: np.ndarray
    mass_matrix: np.ndarray
    d_ddelta: np.ndarray


def chart(robot: WheeledRobot, q: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """``q(delta) = on_ground(q (+) S(q) delta)``: ``q`` moved along the speeds, shape ``(model.nq,)``.

    Args:
        q: configuration on the ground, shape ``(model.nq,)``.
        delta: displacement, one entry per speed, shape ``(n_speeds,)`` [m or rad].
    """
    q = robot.check_configuration(q)
    delta = checks.vector(delta, robot.n_speeds, "delta")
    return robot.on_ground(pin.integrate(robot.model, q, robot.speed_map(q) @ delta))


def tangent_to_coordinates(robot: WheeledRobot, q: np.ndarray) -> np.ndarray:
    """Matrix ``T``, shape ``(model.nv, n_coordinates)``, from coordinate to tangent changes (constant ``S``).

    ``dv = T dc`` is the tangent displacement of a small change ``dc`` of the coordinates
    (first order).  A row-vector derivative along Pinocchio's tangent, ``D`` (``(..., nv)``),
    becomes the derivative along the coordinates as ``D @ T``.

    Raises:
        InvalidInputError: the robot's speed map is not constant (no analytic derivatives).
    """
    q = robot.check_configuration(q)
    return _analytic_core(robot).coordinate_tangent(q)


def inverse_dynamics_derivatives(
    robot: WheeledRobot, q: np.ndarray, u: np.ndarray, udot: np.ndarray
) -> InverseDerivatives:
    """Jacobians of ``F(q, u, udot) = A udot + C u + Q``; see :class:`InverseDerivatives`.

    Analytical on a constant speed map (``S^T rnea(q, S u, S udot)``); on the general path the
    speed columns exactly and the position columns by differences along the tangent (see the
    module; the set-aside rolling rows' forces not included).

    Args:
        q: configuration, shape ``(model.nq,)``.  u, udot: shape ``(n_speeds,)``.
    """
    q = robot.check_configuration(q)
    u = checks.vector(u, robot.n_speeds, "u")
    udot = checks.vector(udot, robot.n_speeds, "udot")
    if robot.core.analytic_derivatives:
        core = _analytic_core(robot)
        d_dq, d_du, mass = core.inverse_dynamics_derivatives(q, u, udot)
        return InverseDerivatives(d_dq=d_dq, d_du=d_du, mass_matrix=mass, d_ddelta=core.chart_columns(q, d_dq))

    general = cast(RollingContactsCore, robot.core)
    d_dq, d_ddelta = _position_columns(robot, q, lambda q_: general.inverse_dynamics(q_, u, udot))
    return InverseDerivatives(
        d_dq=d_dq,
        d_du=general.bias_speed_derivatives(q, u)[0],
        mass_matrix=general.mass_matrix(q),
        d_ddelta=d_ddelta,
    )


def forward_dynamics_derivatives(
    robot: WheeledRobot, q: np.ndarray, u: np.ndarray, tau: np.ndarray
) -> ForwardDerivatives:
    """Accelerations and their Jacobians at ``(q, u, tau)``; see :class:`ForwardDerivatives`.

    On the quasi-velocity path, Pinocchio's ``computeABADerivatives`` on the
    speed model (:meth:`SpeedModelCore.forward_dynamics_derivatives
    <krang_dyn.model.core.SpeedModelCore.forward_dynamics_derivatives>`, which
    adds the turning term's share of ``d udot / d u``): ``A^{-1}`` comes from
    Pinocchio and no linear system is solved, so no threaded LAPACK call can
    stall.  The dynamics do not depend on ``x0, y0, psi`` (level ground) nor on
    the wheel angles (axisymmetric wheels): those columns of ``d_dq`` are zero.
    On the projection path, the full model's RNEA derivatives projected with
    ``S`` and one Cholesky factorization of ``A``
    (:meth:`~krang_dyn.model.core.DynamicsCore.forward_dynamics_derivatives`).
    On the general path (rolling contacts), the torque and speed columns exactly and the
    position columns by differences along the tangent (see the module).

    Args:
        q: configuration, shape ``(model.nq,)``.  u: speeds, shape ``(n_speeds,)``.
        tau: actuator torques, shape ``(n_torques,)`` [N m].

    Raises:
        RollingContactError: (general path) a differenced state where a wheel has no contact
            point (its axle vertical).
    """
    q, u, tau = robot.check_arguments(q, u, tau)
    if robot.core.analytic_derivatives:
        core = _analytic_core(robot)
        B = core.input_matrix(q)
        udot, d_dq, d_du, a_inverse = core.forward_dynamics_derivatives(q, u, B.dot(tau), BASE_COORDINATE_COUNT)
        return ForwardDerivatives(
            udot=udot, d_dq=d_dq, d_du=d_du, d_dtau=a_inverse.dot(B), d_ddelta=core.chart_columns(q, d_dq)
        )
    general = cast(RollingContactsCore, robot.core)
    B = general.input_matrix(q)
    udot, d_du, d_dF = general.speed_derivatives(q, u, B.dot(tau))

    def accelerations(q_: np.ndarray) -> np.ndarray:
        return general.forward_dynamics(q_, u, general.input_matrix(q_).dot(tau))

    d_dq, d_ddelta = _position_columns(robot, q, accelerations)
    return ForwardDerivatives(udot=udot, d_dq=d_dq, d_du=d_du, d_dtau=d_dF.dot(B), d_ddelta=d_ddelta)


def _analytic_core(robot: WheeledRobot) -> DynamicsCore:
    """The robot's core, where it has analytic derivatives (``core.analytic_derivatives``), or raise."""
    if not robot.core.analytic_derivatives:
        raise InvalidInputError(
            "robot",
            "a robot with a constant speed map (analytic derivatives)",
            f"{robot.name!r}, whose speed map moves with its configuration",
        )
    return cast(DynamicsCore, robot.core)


def _position_columns(
    robot: WheeledRobot, q: np.ndarray, function: Callable[[np.ndarray], np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """``(d_dq, d_ddelta)`` of ``function(q)`` on the general path (``S(q)``).

    ``D = d function / d tangent`` (shape ``(n, nv)``) by central differences (step
    :data:`POSITION_STEP`) along the tangent directions that can change it: on level ground
    under vertical gravity the dynamics do not change when the robot is moved along the world's
    x and y or turned about its z axis (:func:`_level_ground_moves`), so ``D`` is zero there and
    only the others are differenced.  Then the chain rule: along the chart ``D S`` (the chart's
    correction back onto the ground is second order, ``G_normal S = 0``), along the coordinates
    ``D P T`` with ``T`` the coordinates' tangent (:func:`_coordinate_tangent`) and ``P`` the
    first-order effect of putting the robot back on the ground (``core.ground_projection``).
    """
    model = robot.model
    moves, others = _level_ground_moves(robot, q)
    basis = np.column_stack((moves, others))
    columns = []
    for direction in others.T:
        e = POSITION_STEP * direction
        columns.append(
            (function(pin.integrate(model, q, e)) - function(pin.integrate(model, q, -e))) / (2 * POSITION_STEP)
        )
    differenced = np.column_stack(columns)
    # D basis = [0, differenced]  =>  D = [0, differenced] basis^-1
    D = np.hstack((np.zeros((len(differenced), moves.shape[1])), differenced)).dot(np.linalg.inv(basis))
    general = cast(RollingContactsCore, robot.core)
    return D.dot(general.ground_projection(q)).dot(_coordinate_tangent(robot, q)), D.dot(general.speed_map(q))


def _level_ground_moves(robot: WheeledRobot, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(moves, others)``: the tangent directions of the moves that leave the dynamics alone, and the rest.

    ``moves`` (columns): along the world's x, y and a turn about its z axis; ``others``: unit
    directions that complete them to a basis of the tangent space.

    Planar root: its own three entries.  Free flyer: ``(R^T e_x, 0)``, ``(R^T e_y, 0)``,
    ``(R^T (e_z x o), R^T e_z)`` (root frame velocity, origin ``o``), completed by the root's z,
    roll and pitch entries and every joint's (invertible unless the root lies on its side).
    """
    nv = robot.model.nv
    identity = np.eye(nv)
    if robot.root != "free_flyer":
        return identity[:, :3], identity[:, 3:]
    R = pin.Quaternion(q[3:7]).toRotationMatrix()
    moves = np.zeros((nv, 3))
    moves[:3, 0], moves[:3, 1] = R[0], R[1]  # R^T e_x, R^T e_y
    moves[:3, 2] = R.T.dot((-q[1], q[0], 0.0))  # e_z x o
    moves[3:6, 2] = R[2]
    return moves, identity[:, [2, 3, 4, *range(6, nv)]]


def _coordinate_tangent(robot: WheeledRobot, q: np.ndarray) -> np.ndarray:
    """``T``, shape ``(nv, n_coordinates)``: tangent displacement per unit change of each coordinate.

    The root's position in its own axes (``R^T``; Pinocchio's root velocity is in the root
    frame) and its angles through the Z-Y-X Euler angles' Jacobian in the root frame (free
    flyer) or the heading itself (planar); every joint below the root: its velocity entry.
    """
    model = robot.model
    T = np.zeros((model.nv, len(robot.coordinate_names)))
    if robot.root == "free_flyer":
        R = pin.Quaternion(q[3:7]).toRotationMatrix()
        T[:3, :3] = R.T
        T[3:6, 3:6] = pin.rpy.computeRpyJacobian(pin.rpy.matrixToRpy(R), pin.LOCAL)
        first = 6
    else:
        c, s_ = q[2], q[3]
        T[:2, :2] = ((c, s_), (-s_, c))
        T[2, 2] = 1.0
        first = 3
    for column, name in enumerate(robot.coordinate_names[first:], start=first):
        T[model.joints[robot.joint_coordinate_ids[name]].idx_v, column] = 1.0
    return T
