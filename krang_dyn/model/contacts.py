r"""Rolling contacts of wheel rims on flat ground: the contact points, ``G(q)`` and its drift.

A wheel is a rim circle fixed to a revolute joint's body (:class:`Wheel`).  On
the ground ``z = 0`` (normal ``n = e_z``) it touches at the lowest point of its
rim: for a rim with centre ``c``, unit axle ``a`` and radius ``r`` (moving with
the joints)::

    d = (n - (n.a) a) / |n - (n.a) a|,        p = c - r d.

Rolling without slipping makes the velocity of the wheel's material point at
``p`` zero.  In the wheel's contact frame (forward ``t = a x n / |a x n|``,
lateral ``l = n x t``, normal ``n``) that is three rows of::

    G(q) v = 0,     G_k = [t; l; n]^T (J_lin - [p - o]x J_ang),

with ``J`` the wheel joint's Jacobian at its origin ``o``, world axes.  The
forward and lateral rows are non-holonomic; the normal row is the contact
height ``h_k(q) = n.p = 0`` at velocity level.  Along the motion::

    G vdot + Gdot v = 0,
    Gdot v = [t;l;n]^T (a_P + w x (pdot - v_P)) + [tdot;ldot;0]^T v_P,

with ``a_P`` the classical acceleration of the wheel's material point at ``p``
and ``pdot`` the velocity of the (geometric) contact point along the ground:
on a rolling rim the material point accelerates towards the centre
(``V^2 / r`` upwards) while the constraint's drift is zero.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from krang_dyn.errors import RollingContactError

ROW_KINDS = ("forward", "lateral", "normal")
"""The rows of ``G`` per wheel, in this order."""

NORMAL = np.array([0.0, 0.0, 1.0])
"""The ground's normal, world frame."""


@dataclass(frozen=True)
class Wheel:
    """One wheel: a rim circle fixed to a revolute joint's body.

    Attributes:
        name: the wheel joint's name.
        joint_id: its Pinocchio joint index.
        centre: rim centre in the joint frame [m], shape ``(3,)``.
        axis: unit normal of the rim's plane (the axle) in the joint frame, shape ``(3,)``.
        radius: rim radius r [m].
    """

    name: str
    joint_id: int
    centre: np.ndarray
    axis: np.ndarray
    radius: float


class RimContact(NamedTuple):
    """One wheel's contact at one configuration, world axes.

    Attributes:
        J: the wheel joint's Jacobian at its origin, shape ``(6, nv)``.
        origin: the joint origin ``o`` [m].  axle: ``a``.  centre: ``c`` [m].
        s: ``|n - (n.a) a|``.  up: ``d``.  point: ``p`` [m].  forward: ``t``.
        frame: rows ``t, l, n``, shape ``(3, 3)``.
        point_jacobian: ``J_lin - [p - o]x J_ang``, shape ``(3, nv)``.
        rows: this wheel's rows of ``G``, shape ``(3, nv)``.
    """

    J: np.ndarray
    origin: np.ndarray
    axle: np.ndarray
    centre: np.ndarray
    s: float
    up: np.ndarray
    point: np.ndarray
    forward: np.ndarray
    frame: np.ndarray
    point_jacobian: np.ndarray
    rows: np.ndarray


@dataclass(frozen=True)
class ContactKinematics:
    """Rolling-contact quantities at one state, all in world axes.

    Attributes:
        points: contact points ``p_k`` [m], shape ``(n_wheels, 3)``.
        jacobian: ``G``, shape ``(3 n_wheels, nv)``, rows (forward, lateral,
            normal) per wheel in wheel order [m/s per unit velocity].
        drift: ``Gdot v``, shape ``(3 n_wheels,)`` [m/s^2].
        jacobian_rate: ``Gdot``, shape ``(3 n_wheels, nv)``.
    """

    points: np.ndarray
    jacobian: np.ndarray
    drift: np.ndarray
    jacobian_rate: np.ndarray


def cross(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``x x y`` of two 3-vectors (``np.cross`` costs about 20 times more on them)."""
    return np.array([x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]])


def skew(x: np.ndarray) -> np.ndarray:
    """Cross-product matrix of ``x`` (shape ``(3,)``), shape ``(3, 3)``: ``skew(x) @ y == cross(x, y)``."""
    return np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])


def rim_contacts(model: pin.Model, data: pin.Data, wheels: Sequence[Wheel], q: np.ndarray) -> list[RimContact]:
    """Every wheel's :class:`RimContact` at ``q`` (runs ``computeJointJacobians`` in ``data``).

    Raises:
        RollingContactError: a wheel lies flat (its axle vertical): no lowest rim point.
    """
    pin.computeJointJacobians(model, data, q)  # also the placements
    n = NORMAL
    contacts = []
    for k, wheel in enumerate(wheels):
        placement = data.oMi[wheel.joint_id]
        o, R = placement.translation.copy(), placement.rotation
        J = pin.getJointJacobian(model, data, wheel.joint_id, pin.LOCAL_WORLD_ALIGNED)
        a = R @ wheel.axis
        c = o + R @ wheel.centre
        n_perp = n - a[2] * a
        s = math.sqrt(n_perp @ n_perp)
        if s < 1e-6:
            raise RollingContactError(
                f"wheel {wheel.name!r} lies flat (its axle is vertical): no lowest rim point",
                rows=(3 * k + 2,),
                value=float(s),
            )
        d = n_perp / s
        p = c - wheel.radius * d
        t = cross(a, n) / s
        frame = np.vstack((t, cross(n, t), n))
        Jp = J[:3] - skew(p - o) @ J[3:]
        contacts.append(RimContact(J, o, a, c, s, d, p, t, frame, Jp, frame @ Jp))
    return contacts


def contact_jacobian(contacts: Sequence[RimContact]) -> np.ndarray:
    """``G``, shape ``(3 n_wheels, nv)``, of :func:`rim_contacts`."""
    return np.vstack([c.rows for c in contacts])


def contact_rates(
    model: pin.Model,
    data: pin.Data,
    wheels: Sequence[Wheel],
    contacts: Sequence[RimContact],
    q: np.ndarray,
    v: np.ndarray,
) -> ContactKinematics:
    """``G``, ``Gdot`` and ``Gdot v`` at ``q`` and the velocity ``v`` (any, not necessarily rolling)."""
    pin.computeJointJacobiansTimeVariation(model, data, q, v)
    n = NORMAL
    n_wheels = len(wheels)
    G = np.empty((3 * n_wheels, model.nv))
    G_dot = np.empty_like(G)
    points = np.empty((n_wheels, 3))
    for k, (wheel, g) in enumerate(zip(wheels, contacts, strict=True)):
        J, o, a, c, s, d, p, t = g.J, g.origin, g.axle, g.centre, g.s, g.up, g.point, g.forward
        dJ = pin.getJointJacobianTimeVariation(model, data, wheel.joint_id, pin.LOCAL_WORLD_ALIGNED)
        v_o, omega = J[:3] @ v, J[3:] @ v
        # rates of the axle, of the rim's "up" direction d and of the geometric points c and p
        a_dot = cross(omega, a)
        n_perp_dot = -a_dot[2] * a - a[2] * a_dot
        s_dot = d @ n_perp_dot
        d_dot = (n_perp_dot - d * s_dot) / s
        p_dot = v_o + cross(omega, c - o) - wheel.radius * d_dot
        t_dot = (cross(a_dot, n) - t * s_dot) / s
        frame_dot = np.vstack((t_dot, cross(n, t_dot), np.zeros(3)))
        Jp_dot = dJ[:3] - skew(p_dot - v_o) @ J[3:] - skew(p - o) @ dJ[3:]
        G[3 * k : 3 * k + 3] = g.rows
        G_dot[3 * k : 3 * k + 3] = frame_dot @ g.point_jacobian + g.frame @ Jp_dot
        points[k] = p
    return ContactKinematics(points, G, G_dot @ v, G_dot)
