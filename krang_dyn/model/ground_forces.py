r"""The ground's forces on the wheels that a rolling motion needs.

Every force is the one the ground exerts *on* a wheel at its contact point, in
that wheel's contact frame (:mod:`.contacts`: forward, lateral, normal) [N];
arrays of shape ``(n_wheels, 3)``.

**Any robot** (:func:`contact_force_map`).  The contact forces ``lambda`` (stacked,
``3 n_wheels``) enter the full model's equations and its momentum balance:

    G^T lambda = M vdot + h - B_full tau - J^T f            (nv rows)
    P W lambda = P (hdot_G - m g - w_ext)                    (planar root: 2 rows)

with ``W`` the wrench of the contact forces about the centre of mass in world
axes and ``hdot_G`` the rate of the centroidal momentum (Pinocchio's
``computeCentroidalMomentumTimeVariation``).  The second block is for a planar
root, whose joint carries the vertical loads that its velocity cannot show:
``P`` picks the vertical force and the roll moment about the root origin in
the root frame; the pitch moment stays with the chassis' other supports
(casters), as the axle formula below assumes too.  A free flyer's six root
rows are in the first block already.  The system is consistent for
a motion of the dynamics; where it leaves forces undetermined (two wheels on
one axle share their lateral force, a four-wheel table its normal loads) the
least-norm solution is taken, and so it is along the force patterns that the
dynamics leave without force (two wheels within
:data:`~krang_dyn.model.speed_choice.SET_ASIDE_TOLERANCE` of coaxial: their squeeze), so that
the forces are the dynamics' own.  Everything is linear in ``(vdot, tau)``, so the
forces are an affine map of ``(udot, tau)`` at a state, the form a QP takes.

**A two-wheeled base** (:func:`axle_forces`).  One RNEA pass: its force through
the planar root, ``data.f[1]`` (root frame on the ground under the axle
midpoint, axes ``x0, y0, z``), minus the external wrenches, is the contact
wrench ``(f; m)`` with, for contacts at ``+-L/2`` along ``y0``,

    f_x = F_L + F_R,   f_y = lambda_0,   f_z = N_L + N_R,
    m_x = L/2 (N_L - N_R),   m_z = L/2 (F_R - F_L).

The lateral total ``lambda_0`` is split in proportion to the normal loads (both
wheels then use the same share of their friction); equally when the load is
``<= 0``.  The same numbers as the general map, but for that split, at a
fraction of its cost: the simulator calls it every sample.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from krang_dyn.model.contacts import ContactGeometry, RimSet, contact_geometry, cross

DETERMINED = 1e-6
"""Relative singular value of the force equations below which forces are taken least-norm (round-off
of an exact redundancy: the near-redundant force patterns are given to :func:`force_solve`)."""


def axle_forces(
    model: pin.Model,
    data: pin.Data,
    v: np.ndarray,
    vdot: np.ndarray,
    q: np.ndarray,
    inverse_track: float,
    root_frame: int,
    external: Sequence[tuple[int, np.ndarray]] = (),
) -> tuple[float, float, float, float, float]:
    """``(N_L, N_R, F_L, F_R, lambda_0)`` [N] of a two-wheeled base, as plain floats.

    The normal and forward force on each wheel (left, right) and the total lateral force, for
    the full-model motion ``(q, v, vdot)`` (``v = S u``, ``vdot = S udot``) under ``external``
    ``(frame id, (6,) wrench)`` pairs (world-aligned at the frame origin).  Leaves ``data``
    with the body velocities of ``v`` (and, with ``external`` wrenches, the placements of ``q``).
    """
    # The simulator calls this every sample: floats, .dot, no small arrays (each numpy call on
    # arrays this small costs more than its arithmetic).
    pin.rnea(model, data, q, v, vdot)
    wrench = data.f[1].vector  # (linear; angular), root frame; a view into data, read only
    if external:
        pin.forwardKinematics(model, data, q)  # the placements of q: RNEA leaves data.oMi alone
        root = pin.updateFramePlacement(model, data, root_frame)
        origin, rotation = root.translation, root.rotation
        total_force, total_moment = np.zeros(3), np.zeros(3)
        for frame_id, applied in external:
            point = pin.updateFramePlacement(model, data, frame_id).translation
            total_force += applied[:3]
            total_moment += applied[3:] + cross(point - origin, applied[:3])
        wrench = np.concatenate((wrench[:3] - rotation.T.dot(total_force), wrench[3:] - rotation.T.dot(total_moment)))
    f_x, f_y, f_z, m_x, _, m_z = wrench.tolist()
    half_z, half_x = 0.5 * f_z, 0.5 * f_x
    roll, yaw = m_x * inverse_track, m_z * inverse_track
    return half_z + roll, half_z - roll, half_x - yaw, half_x + yaw, f_y


def split_axle_forces(forces: tuple[float, float, float, float, float]) -> np.ndarray:
    """:func:`axle_forces` as ``(2, 3)`` rows (forward, lateral, normal), the lateral split by load."""
    n_left, n_right, f_left, f_right, lateral = forces
    load = n_left + n_right
    share = n_left / load if load > 0 else 0.5
    return np.array([[f_left, lateral * share, n_left], [f_right, lateral * (1.0 - share), n_right]])


class ForceSolve(NamedTuple):
    """What the ground forces' affine map needs at one configuration (:func:`force_solve`).

    Attributes:
        solve: the least-norm solve of the force equations, shape ``(3 n_wheels, nv + n_root_rows)``.
        rows: ``P W``'s selection ``P`` of the momentum balance (planar root: shape ``(2, 6)``), or None.
        com: centre of mass [m] (planar root), or None.  mass: total mass [kg].
        D_udot: shape ``(3 n_wheels, n_speeds)``.  D_tau: shape ``(3 n_wheels, n_torques)``.
    """

    solve: np.ndarray
    rows: np.ndarray | None
    com: np.ndarray | None
    mass: float
    D_udot: np.ndarray
    D_tau: np.ndarray


def force_solve(
    model: pin.Model,
    data: pin.Data,
    geometry: ContactGeometry,
    q: np.ndarray,
    M: np.ndarray,
    S: np.ndarray,
    full_input_matrix: np.ndarray,
    free_patterns: np.ndarray | None = None,
) -> ForceSolve:
    """The part of :func:`contact_force_map` that depends on ``q`` alone.

    Args:
        geometry: the contacts at ``q`` (:func:`~krang_dyn.model.contacts.contact_geometry`).
        M: the full model's mass matrix at ``q``.  S: the speed map there, shape ``(nv, n_speeds)``.
        free_patterns: force patterns, shape ``(3 n_wheels, m)``, that the dynamics leave without
            force although ``G^T`` maps them to small generalized forces (wheels near coaxial):
            the equations of motion are made blind to them, so that only the other rows fix their
            part (a free flyer: none, so least-norm; a planar root's normal loads, whose ``G^T`` is
            zero already, stay fixed by its root rows).
    """
    nv, n_wheels = model.nv, len(geometry.points)
    G = geometry.G
    G_t = G.T
    if free_patterns is not None and free_patterns.size:
        basis = np.linalg.qr(free_patterns)[0]
        G_t = G_t - G_t.dot(basis).dot(basis.T)
    # The root rows of the equations of motion already hold the root's wrench in its motion directions
    # (all six of a free flyer's).  A planar root's joint also carries a vertical force and a roll and a
    # pitch moment: the vertical force and the roll moment (root frame, about its origin) are the wheels'
    # normal loads; the pitch moment stays with the chassis' other supports (casters), as on a real base.
    if model.joints[1].nv == 3:
        rows, com, mass = root_rows(model, data, q)
        root = data.oMi[1]
        R, o = root.rotation, root.translation
        x_axis, z_axis = R[:, 0], R[:, 2]
        # P W: a unit force along a contact axis f at p gives f_z = z.f and m_x = x.((p - o) x f) = f.(x x (p - o))
        axes = geometry.frames.reshape(3 * n_wheels, 3)
        levers = np.repeat(geometry.points - o, 3, axis=0)
        arms = np.column_stack(
            (
                x_axis[1] * levers[:, 2] - x_axis[2] * levers[:, 1],
                x_axis[2] * levers[:, 0] - x_axis[0] * levers[:, 2],
                x_axis[0] * levers[:, 1] - x_axis[1] * levers[:, 0],
            )
        )
        system = np.vstack((G_t, axes.dot(z_axis), (axes * arms).sum(axis=1)))
        centroidal = pin.computeCentroidalMap(model, data, q)  # A_g, shape (6, nv): h_G = A_g v
        rhs_vdot = np.vstack((M, rows.dot(centroidal)))  # d rhs / d vdot
    else:
        com, rows, mass = None, None, 0.0
        system, rhs_vdot = G_t, M
    # Least norm where the forces are undetermined: the exact redundancies (round-off below DETERMINED),
    # and on a free flyer the free patterns, now exact null directions of the system.
    solve = np.linalg.pinv(system, rcond=DETERMINED)
    return ForceSolve(solve, rows, com, mass, solve.dot(rhs_vdot.dot(S)), -solve[:, :nv].dot(full_input_matrix))


def root_rows(model: pin.Model, data: pin.Data, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """``(P, com, mass)`` of a planar root at ``q`` (runs ``centerOfMass``: also the placements).

    ``P``, shape ``(2, 6)``, picks ``(f_z, m_x)`` of the wrench about the root origin in the root
    frame from a wrench ``(f; m)`` about the centre of mass in world axes:
    ``f_z = z.f``, ``m_x = x.(m + (com - o) x f)``.
    """
    com = pin.centerOfMass(model, data, q, False).copy()
    return _root_rows(data), com, float(data.mass[0])


def constant_force_map(
    model: pin.Model,
    data: pin.Data,
    solve: np.ndarray,
    D_tau: np.ndarray,
    q: np.ndarray,
    v: np.ndarray,
    S: np.ndarray,
    external: Sequence[tuple[int, np.ndarray]] = (),
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`contact_force_map` of wheels hung rigidly from a planar root (force equations fixed in ``q``).

    In the contact frames and the root frame, ``G``, the normal loads' rows and the lever of each
    contact about the root origin are fixed, so the least-norm ``solve`` (and ``D_tau``) are
    constant: computed once (:func:`force_solve`), only the right-hand sides are evaluated here.
    """
    nv = model.nv
    M = pin.crba(model, data, q, pin.Convention.WORLD)
    centroidal = pin.computeCentroidalMap(model, data, q)  # also the centre of mass and the placements
    rows = _root_rows(data)
    D_udot = solve[:, :nv].dot(M.dot(S)) + solve[:, nv:].dot(rows.dot(centroidal).dot(S))
    vdot0 = np.zeros(nv)
    h = pin.rnea(model, data, q, v, vdot0)
    if external:
        forces = ForceSolve(solve, rows, data.com[0].copy(), float(data.mass[0]), D_udot, D_tau)
        return D_udot, D_tau.copy(), force_offset(model, data, forces, q, v, vdot0, h, external)
    # Without external wrenches the root rows of the momentum rate less gravity, (f_z, m_x) in the root
    # frame about its origin, are entries of the wrench RNEA transmits through the root joint (its frame's).
    root = data.f[1]
    return D_udot, D_tau.copy(), solve.dot(np.concatenate((h, (root.linear[2], root.angular[0]))))


def _root_rows(data: pin.Data) -> np.ndarray:
    """:func:`root_rows`' ``P`` from ``data``'s centre of mass and root placement (already computed)."""
    root = data.oMi[1]
    R, o = root.rotation, root.translation
    x_axis = R[:, 0]
    rows = np.zeros((2, 6))
    rows[0, :3] = R[:, 2]
    rows[1, :3], rows[1, 3:] = cross(x_axis, data.com[0] - o), x_axis
    return rows


def force_offset(
    model: pin.Model,
    data: pin.Data,
    solve: ForceSolve,
    q: np.ndarray,
    v: np.ndarray,
    vdot0: np.ndarray,
    h: np.ndarray,
    external: Sequence[tuple[int, np.ndarray]] = (),
) -> np.ndarray:
    """The offset ``d`` of :func:`contact_force_map`, shape ``(3 n_wheels,)`` [N].

    Args:
        vdot0: ``Sdot u`` (the acceleration at ``udot = 0``), shape ``(nv,)``; h: ``rnea(q, v, vdot0)``.
    """
    planar = solve.rows is not None
    if not external and not planar:
        return solve.solve.dot(h)
    f_ext = np.zeros(model.nv)
    w_ext = np.zeros(6)
    for frame_id, wrench in external:
        J = pin.computeFrameJacobian(model, data, q, frame_id, pin.LOCAL_WORLD_ALIGNED)
        f_ext += J.T @ wrench
        if planar:
            point = data.oMf[frame_id].translation
            w_ext[:3] += wrench[:3]
            w_ext[3:] += wrench[3:] + cross(point - solve.com, wrench[:3])
    if not planar:
        return solve.solve.dot(h - f_ext)
    assert solve.rows is not None
    hdot_G = pin.computeCentroidalMomentumTimeVariation(model, data, q, v, vdot0)
    rates = np.concatenate((hdot_G.linear, hdot_G.angular))
    rates[:3] -= solve.mass * model.gravity.linear
    return solve.solve @ np.concatenate((h - f_ext, solve.rows @ (rates - w_ext)))


def contact_force_map(
    model: pin.Model,
    data: pin.Data,
    rims: RimSet,
    q: np.ndarray,
    v: np.ndarray,
    S: np.ndarray,
    S_dot_u: np.ndarray,
    full_input_matrix: np.ndarray,
    external: Sequence[tuple[int, np.ndarray]] = (),
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ground forces as an affine map of ``(udot, tau)`` at ``(q, v = S u)``.

    ``forces.ravel() = D_udot @ udot + D_tau @ tau + d``, rows wheel-major (forward, lateral,
    normal); shapes ``(3 n_wheels, n_speeds)``, ``(3 n_wheels, n_torques)``, ``(3 n_wheels,)``.

    Args:
        rims: the wheels (:class:`~krang_dyn.model.contacts.RimSet`).
        S: the speed map at ``q``, shape ``(nv, n_speeds)``; ``S_dot_u``: ``Sdot u``, shape ``(nv,)``
            (zero for a constant map), so that ``vdot = S udot + Sdot u``.
        full_input_matrix: ``B_full``, shape ``(nv, n_torques)``.
        external: ``(frame id, (6,) wrench)`` pairs, world-aligned at the frame origin.
    """
    geometry = contact_geometry(model, data, rims, q)
    M = pin.crba(model, data, q, pin.Convention.WORLD)
    solve = force_solve(model, data, geometry, q, M, S, full_input_matrix)
    h = pin.rnea(model, data, q, v, S_dot_u)  # M vdot0 + C v + g
    return solve.D_udot, solve.D_tau, force_offset(model, data, solve, q, v, S_dot_u, h, external)
