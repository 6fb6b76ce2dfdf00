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


# -- every wheel at once -----------------------------------------------------------------
#
# The same quantities as :func:`rim_contacts` and :func:`contact_rates` for all wheels
# together, from the full model's world-frame Jacobian ``data.J`` (spatial velocity at the
# world origin: the material point of a body at the world point ``x`` moves at
# ``V_lin + w x x``) and its rate ``data.dJ``.  A wheel's rows of ``G`` are a 3 x 6 map of
# that spatial velocity, ``[f, p x f]`` for each contact axis ``f``, so all rows of ``G`` are
# one product ``W @ data.J`` restricted to each wheel's support.  Only ``Gdot v`` is formed,
# never ``Gdot``.  The per-wheel geometry is in plain floats: on 3-vectors each NumPy call
# costs more than its arithmetic.


class RimSet:
    """The wheels of one model, laid out for :func:`contact_geometry` and :func:`contact_drift`.

    Attributes:
        wheels: the rims, in wheel order.  joint_ids: their joints.  n_wheels: how many.
        local: per wheel, the axle and the rim centre as homogeneous columns in the joint frame,
            shape ``(4, 2)`` each.
        radius: per wheel [m].
        support: shape ``(3 n_wheels, nv)``: 1 where a velocity entry moves that row's wheel.
        support_columns: shape ``(nv, n_wheels)``: 1 where a velocity entry moves that wheel.
    """

    def __init__(self, model: pin.Model, wheels: Sequence[Wheel]) -> None:
        self.wheels = tuple(wheels)
        self.n_wheels = len(self.wheels)
        self.nv = model.nv
        self.joint_ids = tuple(int(w.joint_id) for w in self.wheels)
        self.local = tuple(np.array([[*w.axis, 0.0], [*w.centre, 1.0]], dtype=float).T.copy() for w in self.wheels)
        self.radius = tuple(float(w.radius) for w in self.wheels)
        columns = np.zeros((model.nv, self.n_wheels))
        for k, j in enumerate(self.joint_ids):
            for i in model.supports[j][1:]:
                joint = model.joints[i]
                columns[joint.idx_v : joint.idx_v + joint.nv, k] = 1.0
        self.support_columns = columns
        self.support = np.repeat(columns.T, 3, axis=0)


class ContactGeometry(NamedTuple):
    """Every wheel's contact at one configuration, world axes (:func:`contact_geometry`).

    Attributes:
        points: contact points ``p`` [m], shape ``(n_wheels, 3)``.
        frames: rows ``t, l, n`` per wheel, shape ``(n_wheels, 3, 3)``.
        G: the rows of all wheels, shape ``(3 n_wheels, nv)``.
        J: the world-frame Jacobian ``data.J`` at ``q`` (a copy), shape ``(6, nv)``.
        wheels: per wheel the floats ``(a, c, p, d, s, a_hat)`` that :func:`contact_drift` needs.
    """

    points: np.ndarray
    frames: np.ndarray
    G: np.ndarray
    J: np.ndarray
    wheels: tuple


def contact_geometry(model: pin.Model, data: pin.Data, rims: RimSet, q: np.ndarray) -> ContactGeometry:
    """:class:`ContactGeometry` at ``q`` (runs ``computeJointJacobians`` in ``data``).

    Raises:
        RollingContactError: a wheel lies flat (its axle vertical): no lowest rim point.
    """
    pin.computeJointJacobians(model, data, q)  # also the placements
    J = data.J.copy()
    sqrt = math.sqrt
    rows: list[tuple[float, ...]] = []
    points: list[tuple[float, float, float]] = []
    frames: list[tuple[tuple[float, float, float], ...]] = []
    wheels: list[tuple] = []
    for k, j in enumerate(rims.joint_ids):
        (a0, c0), (a1, c1), (a2, c2), _ = data.oMi[j].homogeneous.dot(rims.local[k]).tolist()
        # n_perp = n - (n.a) a with n = e_z
        n0, n1, n2 = -a2 * a0, -a2 * a1, 1.0 - a2 * a2
        s = sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        if s < 1e-6:
            raise RollingContactError(
                f"wheel {rims.wheels[k].name!r} lies flat (its axle is vertical): no lowest rim point",
                rows=(3 * k + 2,),
                value=float(s),
            )
        d0, d1, d2 = n0 / s, n1 / s, n2 / s
        r = rims.radius[k]
        p0, p1, p2 = c0 - r * d0, c1 - r * d1, c2 - r * d2
        h0, h1 = a0 / s, a1 / s  # t = (h1, -h0, 0), l = (h0, h1, 0)
        # rows [f, p x f] of the spatial velocity at the world origin, f = t, l, n
        rows += (
            (h1, -h0, 0.0, p2 * h0, p2 * h1, -p0 * h0 - p1 * h1),
            (h0, h1, 0.0, -p2 * h1, p2 * h0, p0 * h1 - p1 * h0),
            (0.0, 0.0, 1.0, p1, -p0, 0.0),
        )
        points.append((p0, p1, p2))
        frames.append(((h1, -h0, 0.0), (h0, h1, 0.0), (0.0, 0.0, 1.0)))
        wheels.append(((a0, a1, a2), (c0, c1, c2), (p0, p1, p2), (d0, d1, d2), s, (h0, h1)))
    G = np.array(rows).dot(J)
    G *= rims.support
    return ContactGeometry(np.array(points), np.array(frames), G, J, tuple(wheels))


def contact_drift(
    model: pin.Model, data: pin.Data, rims: RimSet, geometry: ContactGeometry, q: np.ndarray, v: np.ndarray
) -> np.ndarray:
    """``Gdot v``, shape ``(3 n_wheels,)`` [m/s^2], at ``geometry``'s ``q`` and any velocity ``v``.

    Runs ``computeJointJacobiansTimeVariation`` in ``data``.  Per wheel (module docstring)
    ``Gdot v = [tdot; ldot; 0] v_P + [t; l; n] (A_lin + alpha x p + w x pdot)``, with
    ``(A_lin, alpha) = Jdot v`` (world frame, at the world origin), ``v_P`` the material
    velocity at ``p`` and ``pdot`` the geometric contact point's.
    """
    pin.computeJointJacobiansTimeVariation(model, data, q, v)
    masked = rims.support_columns * v[:, None]  # (nv, n_wheels): v restricted to each wheel's support
    twists = geometry.J.dot(masked).T.tolist()  # per wheel (V_lin, w) at the world origin
    rates = data.dJ.dot(masked).T.tolist()  # per wheel (A_lin, alpha)
    drift: list[float] = []
    for k, ((a0, a1, a2), (c0, c1, c2), (p0, p1, p2), (d0, d1, d2), s, (h0, h1)) in enumerate(geometry.wheels):
        V0, V1, V2, w0, w1, w2 = twists[k]
        A0, A1, A2, b0, b1, b2 = rates[k]
        r = rims.radius[k]
        # a_dot = w x a; v_P = V + w x p
        e0, e1, e2 = w1 * a2 - w2 * a1, w2 * a0 - w0 * a2, w0 * a1 - w1 * a0
        vp0, vp1 = V0 + w1 * p2 - w2 * p1, V1 + w2 * p0 - w0 * p2
        # n_perp_dot = -a_dot_z a - a_z a_dot; s_dot = d . n_perp_dot; d_dot = (n_perp_dot - d s_dot) / s
        m0, m1, m2 = -e2 * a0 - a2 * e0, -e2 * a1 - a2 * e1, -2.0 * e2 * a2
        s_dot = d0 * m0 + d1 * m1 + d2 * m2
        f0, f1, f2 = (m0 - d0 * s_dot) / s, (m1 - d1 * s_dot) / s, (m2 - d2 * s_dot) / s
        # p_dot = V + w x c - r d_dot
        pd0 = V0 + w1 * c2 - w2 * c1 - r * f0
        pd1 = V1 + w2 * c0 - w0 * c2 - r * f1
        pd2 = V2 + w0 * c1 - w1 * c0 - r * f2
        # the material part A + alpha x p + w x p_dot
        x0 = A0 + b1 * p2 - b2 * p1 + w1 * pd2 - w2 * pd1
        x1 = A1 + b2 * p0 - b0 * p2 + w2 * pd0 - w0 * pd2
        x2 = A2 + b0 * p1 - b1 * p0 + w0 * pd1 - w1 * pd0
        # a_hat_dot = (a_dot_xy - a_hat s_dot) / s
        g0, g1 = (e0 - h0 * s_dot) / s, (e1 - h1 * s_dot) / s
        drift += (
            g1 * vp0 - g0 * vp1 + h1 * x0 - h0 * x1,
            g0 * vp0 + g1 * vp1 + h0 * x0 + h1 * x1,
            x2,
        )
    return np.array(drift)
