"""Constraints of the whole-body QP: ``low <= C udot <= high``, a fixed number of rows each.

The ground forces are the tick state's ``F udot + f`` (the model's ground-force map through
``tau = T udot + t0``), and the contact conditions on them the rows of
:mod:`krang_dyn.analysis.ground_reactions` (:func:`~krang_dyn.analysis.ground_reactions.normal_rows`,
:func:`~krang_dyn.analysis.ground_reactions.friction_pyramid`); the torques are ``T udot + t0``.
:data:`UNBOUNDED` stands for no bound (ProxQP's infinity).
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
import pinocchio as pin

from krang_dyn.analysis.ground_reactions import friction_pyramid, normal_rows
from krang_dyn.control.wbc.state import ControlLayout, TickState
from krang_dyn.errors import InvalidInputError

UNBOUNDED = 1e20
"""A bound that never binds."""

Bounds = tuple[np.ndarray, np.ndarray, np.ndarray]


class Constraint(Protocol):
    """What the QP asks of a constraint."""

    size: int
    """The number of its rows, fixed, as the QP's dimensions are set once."""

    def write(self, state: TickState, C: np.ndarray, low: np.ndarray, high: np.ndarray) -> None:
        """``low <= C udot <= high``: fill every entry of ``C`` (shape ``(size, n_speeds)``), ``low``, ``high``."""
        ...

    def rows(self, state: TickState) -> Bounds:
        """``(C, low, high)`` of :meth:`write` as new arrays; shapes ``(size, n_speeds)``, ``(size,)``, ``(size,)``."""
        ...


class ConstraintRows:
    """:meth:`Constraint.rows` from :meth:`Constraint.write` (new arrays, for diagnosis and tests)."""

    size: int

    def write(self, state: TickState, C: np.ndarray, low: np.ndarray, high: np.ndarray) -> None:
        """Fill ``C``, ``low``, ``high`` (each constraint's own)."""
        raise NotImplementedError

    def rows(self, state: TickState) -> Bounds:
        """``(C, low, high)``: new arrays of shapes ``(size, n_speeds)``, ``(size,)``, ``(size,)``."""
        C, low, high = np.empty((self.size, len(state.u))), np.empty(self.size), np.empty(self.size)
        self.write(state, C, low, high)
        return C, low, high


class TorqueLimits(ConstraintRows):
    """``|tau_j| <= limits_j``, through ``tau = T udot + t0``.

    Args:
        limits: shape ``(n_torques,)`` [N m], > 0.
    """

    def __init__(self, limits: np.ndarray) -> None:
        self.limits = limits
        self.size = len(limits)

    def write(self, state: TickState, C: np.ndarray, low: np.ndarray, high: np.ndarray) -> None:
        """``-limits - t0 <= T udot <= limits - t0``."""
        t0 = state.torque_offset
        C[:] = state.torque_matrix
        np.add(self.limits, t0, out=low)
        np.negative(low, out=low)  # from the limits as they are now: the controller's array may be changed in place
        np.subtract(self.limits, t0, out=high)


class NoLiftOff(ConstraintRows):
    """Each wheel's normal force stays at least ``margin`` [N].

    Args:
        margin: [N].  n_wheels: number of wheels.
    """

    def __init__(self, margin: float, n_wheels: int) -> None:
        self.margin = margin
        self.size = n_wheels
        self._normal = normal_rows(n_wheels)
        self._high = np.full(n_wheels, UNBOUNDED)

    def write(self, state: TickState, C: np.ndarray, low: np.ndarray, high: np.ndarray) -> None:
        """The normal rows of the ground forces, ``>= margin``."""
        state.force_matrix.take(self._normal, axis=0, out=C)
        state.force_offset.take(self._normal, out=low)
        np.subtract(self.margin, low, out=low)
        high[:] = self._high


class Friction(ConstraintRows):
    """The ground forces inside the friction pyramid inscribed in the cone of coefficient ``mu``.

    The rows of :func:`~krang_dyn.analysis.ground_reactions.friction_pyramid`: each wheel's
    forward force, and the lateral force in total.

    Args:
        mu: friction coefficient, > 0.  n_wheels: number of wheels.
    """

    def __init__(self, mu: float, n_wheels: int) -> None:
        self.pyramid = friction_pyramid(mu, n_wheels)
        self.size = len(self.pyramid)
        self._high = np.full(self.size, UNBOUNDED)

    def write(self, state: TickState, C: np.ndarray, low: np.ndarray, high: np.ndarray) -> None:
        """``mu' N_i -+ F_i >= 0`` for each wheel, then ``mu' sum N -+ sum lambda >= 0``."""
        np.dot(self.pyramid, state.force_matrix, out=C)
        np.dot(self.pyramid, state.force_offset, out=low)
        np.negative(low, out=low)
        high[:] = self._high


class JointLimits(ConstraintRows):
    """Joint position and velocity limits as bounds on the joints' accelerations.

    Over a look-ahead ``horizon`` [s], ``q + qdot h + qddot h^2 / 2`` stays inside the position
    limits and ``qdot + qddot h`` inside the velocity limits; and after one ``period`` each
    joint can still stop before its limit, braking at ``braking`` [rad/s^2].  Past a limit the
    bound that brings the joint back wins: the box is never empty.

    Args:
        layout: the controller's layout (``joints``, ``joint_ids``).  model: the Pinocchio model.
        horizon, period: [s].  braking: [rad/s^2 or m/s^2].  n_speeds: number of speeds.

    Raises:
        InvalidInputError: a joint has more than one configuration coordinate.
    """

    def __init__(
        self, layout: ControlLayout, model: pin.Model, horizon: float, braking: float, period: float, n_speeds: int
    ) -> None:
        self.horizon, self.braking, self.period = horizon, braking, period
        self.joints = np.array(layout.joints, dtype=int)
        self.size = len(self.joints)
        index, low, high, vmax = [], [], [], []
        for joint_id in layout.joint_ids:
            joint = model.joints[joint_id]
            if joint.nq != 1:
                raise InvalidInputError("robot", "one-coordinate tree joints", f"joint {joint} with nq = {joint.nq}")
            index.append(joint.idx_q)
            lo, hi = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
            finite = np.isfinite(lo) and np.isfinite(hi) and abs(lo) < 1e300 and abs(hi) < 1e300 and hi > lo
            low.append(lo if finite else -np.inf)
            high.append(hi if finite else np.inf)
            limit = model.velocityLimit[joint.idx_v]
            vmax.append(limit if 0 < limit < 1e300 else np.inf)
        self.q_index = np.array(index, dtype=int)
        self.low, self.high, self.vmax = np.array(low), np.array(high), np.array(vmax)
        self._matrix = np.zeros((self.size, n_speeds))
        self._matrix[np.arange(self.size), self.joints] = 1.0
        # Row 0 the lower bound, row 1 the upper one: room = max(sign q + edge, 0) to the limit,
        # then each bound = slope * f(room) - rate / time.  Few numpy calls: on arrays this small
        # each costs more than its arithmetic.
        self._sign = np.array([[1.0], [-1.0]])
        self._edge = np.vstack((-self.low, self.high))
        self._position_slope = np.array([[-2.0 / horizon**2], [2.0 / horizon**2]])
        self._braking_slope = np.array([[-math.sqrt(2.0 * braking) / period], [math.sqrt(2.0 * braking) / period]])
        self._velocity_limited = bool(np.isfinite(self.vmax).any())
        self._unlimited = not np.isfinite(self._edge).all()

    def write(self, state: TickState, C: np.ndarray, low: np.ndarray, high: np.ndarray) -> None:
        """One row per joint: its acceleration, between the tightest of the three bounds."""
        position, rate = state.q.take(self.q_index), state.u.take(self.joints)
        room = np.maximum(self._sign * position + self._edge, 0.0)  # inf without limits: no bound there
        by_position = self._position_slope * room - (2.0 / self.horizon) * rate
        by_braking = self._braking_slope * np.sqrt(room) - rate / self.period
        np.maximum(by_position[0], by_braking[0], out=low)
        np.minimum(by_position[1], by_braking[1], out=high)
        if self._velocity_limited:
            np.maximum(low, (-self.vmax - rate) / self.horizon, out=low)
            np.minimum(high, (self.vmax - rate) / self.horizon, out=high)
        np.minimum(low, high, out=low)
        if self._unlimited:
            np.maximum(low, -UNBOUNDED, out=low)
            np.minimum(high, UNBOUNDED, out=high)
        C[:] = self._matrix
