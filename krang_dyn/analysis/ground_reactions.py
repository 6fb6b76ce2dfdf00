"""Ground forces on the two wheels that the rolling, non-skidding model needs.

Frames and signs: every force is the one the ground exerts *on* a wheel, at its
contact point (on the ground, under the wheel centre, ``+-L/2`` along the
axle), in the heading frame: ``x0`` forward (heading ``psi``), ``y0`` to the
left, ``z`` up.  Units N.

All of them come from one pass of Pinocchio's RNEA on the full model with
``v = S u`` and ``vdot = S udot``.  Its force through the planar root joint,
``data.f[1]`` (root frame: origin on the ground under the axle midpoint, axes
``x0, y0, z``), is what the world must exert on the whole robot for that
motion: the ground's contact forces plus the external wrenches.  With the
external wrenches' resultant about the root origin taken away, the contact
wrench ``(f; m)`` in the root frame is, for contacts at ``+-L/2`` along ``y0``
on the ground,

    f_x = F_L + F_R,   f_y = lambda_0,   f_z = N_L + N_R,
    m_x = L/2 (N_L - N_R),   m_y = 0,   m_z = L/2 (F_R - F_L),

with ``F`` the longitudinal forces, ``N`` the normal ones and ``lambda_0`` the
lateral one.  ``(lambda_0, F_L, F_R)`` are the Lagrange multipliers of the
rolling constraints ``G v = 0``
(:attr:`~krang_dyn.model.rolling_base.NonholonomicBase.constraint_jacobian`,
rows in that order): the tests compare them with ``data.lambda_c`` of
``pin.forwardDynamics`` and the normal forces with the centroidal momentum
balance, both computed independently of this module.

The lateral force is statically indeterminate for a rigid axle: only the sum
``lambda_0`` enters any balance (both contacts are on the same line along
``y0``, at the same height).  It is split in proportion to the normal loads,
i.e. both wheels use the same fraction of their friction (the split that a
wheel pair slipping last would settle to); equally if the total load is <= 0.

Lift-off is flagged when a normal force is <= 0, slip when the tangential
force exceeds ``mu`` times the normal force.

The same forces as an affine map of the motion and the torques at one state,
``forces.ravel() = D_udot udot + D_tau tau + d`` (:class:`ContactForceMap`,
:func:`contact_force_map`), is what a controller constrains: the root wrench of
the RNEA pass is the whole robot's momentum rate plus its weight, linear in
``udot`` through the centroidal momentum matrix, so ``D_tau`` is zero here (the
torques are internal; they enter through the motion they cause).  In that map
the indeterminate lateral force is split equally (a linear split).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from krang_dyn import checks
from krang_dyn.model.robot import WheeledRobot

DEFAULT_FRICTION = 0.8
"""Default Coulomb friction coefficient (rubber on concrete, roughly)."""


@dataclass(frozen=True)
class GroundReactions:
    """Ground forces on the wheels at one instant (index 0 left, 1 right).

    Attributes:
        normal: normal forces along world z, shape ``(2,)`` [N].
        longitudinal: forces along x0 (forward), shape ``(2,)`` [N].
        lateral: forces along y0 (left), shape ``(2,)`` [N]; split of
            ``lateral_total`` in proportion to ``normal``.
        lateral_total: total lateral force [N] (the constraint multiplier).
        multipliers: the three constraint multipliers, shape ``(3,)``, rows of ``G``.
        friction_ratio: ``|tangential| / normal``, shape ``(2,)``; ``inf`` on lift-off.
        lift_off: ``normal <= 0``, shape ``(2,)`` bool.
        slip: ``friction_ratio > mu`` (lift-off included), shape ``(2,)`` bool.
        contact_points: world positions of the contacts, shape ``(2, 3)`` [m].
        mu: friction coefficient used for ``slip``.
    """

    normal: np.ndarray
    longitudinal: np.ndarray
    lateral: np.ndarray
    lateral_total: float
    multipliers: np.ndarray
    friction_ratio: np.ndarray
    lift_off: np.ndarray
    slip: np.ndarray
    contact_points: np.ndarray
    mu: float


def full_wrench_forces(robot: WheeledRobot, q: np.ndarray, wrenches: Mapping[str, np.ndarray]) -> np.ndarray:
    """Generalized force on Pinocchio's full velocity of wrenches, shape ``(model.nv,)``.

    The wrenches are checked by :meth:`WheeledRobot.check_wrenches` (keys: frame names).
    """
    total = np.zeros(robot.model.nv)
    for frame, wrench in wrenches.items():
        jacobian = pin.computeFrameJacobian(robot.model, robot.core.data, q, robot.model.getFrameId(frame),
                                            pin.LOCAL_WORLD_ALIGNED)
        total += jacobian.T @ wrench
    return total


class ContactForces:
    """The RNEA pass of this module for one robot, without input checks (the simulator's step).

    Args:
        robot: the robot.
        data: a ``pinocchio.Data`` of ``robot.model`` to run in (default: a new one); after
            :meth:`__call__` it holds what callers reuse: the body velocities of ``v = S u``
            (``pin.computeKineticEnergy(model, data)``) and the placements ``data.oMi`` of ``q``;
            the robot's centre of mass is :attr:`com`.
    """

    def __init__(self, robot: WheeledRobot, data: pin.Data | None = None) -> None:
        self.model = robot.model
        self.data = data if data is not None else robot.model.createData()
        self.speed_map = robot.speed_map(robot.configuration())
        self.inverse_track = 1.0 / robot.track_width
        self.root_frame = robot.model.getFrameId(robot.model.names[1], pin.FrameType.JOINT)
        self.com = np.zeros(3)

    def __call__(self, q: np.ndarray, u: np.ndarray, udot: np.ndarray,
                 external: Sequence[tuple[int, np.ndarray]] = ()) -> tuple[float, float, float, float, float]:
        """``(N_L, N_R, F_L, F_R, lambda_0)`` [N] of a motion, as plain floats.

        The normal and the longitudinal force on each wheel (left, right), and the total lateral force.

        Args:
            q: configuration, shape ``(model.nq,)``.  u, udot: shape ``(n_speeds,)``, ``udot``
                the dynamics' answer under the same inputs.
            external: ``(frame id, (6,) wrench)`` pairs, world-aligned at the frame origin.
        """
        # The simulator calls this every sample and stores the five numbers as one row: hence
        # floats, .dot (not @), no small arrays; on arrays this small each numpy call costs more
        # than its arithmetic.
        model, data, S = self.model, self.data, self.speed_map
        pin.rnea(model, data, q, S.dot(u), S.dot(udot))
        wrench = data.f[1].vector  # (linear; angular), root frame; a view into data, read only
        # RNEA leaves data.oMi alone; this pass sets it, and the centre of mass.
        self.com = pin.centerOfMass(model, data, q, False)
        if external:
            root = pin.updateFramePlacement(model, data, self.root_frame)
            origin, rotation = root.translation, root.rotation
            total_force, total_moment = np.zeros(3), np.zeros(3)
            for frame_id, applied in external:
                point = pin.updateFramePlacement(model, data, frame_id).translation
                total_force += applied[:3]
                total_moment += applied[3:] + _cross(point - origin, applied[:3])
            wrench = np.concatenate((wrench[:3] - rotation.T.dot(total_force),
                                     wrench[3:] - rotation.T.dot(total_moment)))
        f_x, f_y, f_z, m_x, _, m_z = wrench.tolist()
        half_z, half_x = 0.5 * f_z, 0.5 * f_x
        roll, yaw = m_x * self.inverse_track, m_z * self.inverse_track
        return half_z + roll, half_z - roll, half_x - yaw, half_x + yaw, f_y


class ContactForceMap:
    """The ground forces of :class:`ContactForces` as an affine map, without input checks.

    ``forces.ravel() = D_udot @ udot + D_tau @ tau + d`` at a state ``(q, u)``: rows
    wheel-major, ``(forward, lateral, normal)`` of each wheel (left, then right) in its
    contact frame (``x0``, ``y0``, world ``z``) [N]; the lateral force split equally
    between the wheels.  Wherever ``udot`` is the dynamics' answer under ``tau`` the
    rows are those of :func:`ground_reactions` (the lateral ones summing to its
    ``lateral_total``); for any other ``udot`` they are still :class:`ContactForces`'s.

    Args:
        robot: the robot.
        data: a ``pinocchio.Data`` of ``robot.model`` to run in (default: a new one); after
            :meth:`__call__` it holds ``pin.dccrba``'s results at ``(q, S u)`` (placements ``data.oMi``,
            the centroidal momentum matrix ``data.Ag`` and its rate ``data.dAg``).
    """

    def __init__(self, robot: WheeledRobot, data: pin.Data | None = None) -> None:
        self.model = robot.model
        self.data = data if data is not None else robot.model.createData()
        self.speed_map = robot.speed_map(robot.configuration())
        self.n_torques = robot.n_torques
        self.weight = -sum(inertia.mass for inertia in robot.model.inertias) * robot.model.gravity.linear
        self.root_frame = robot.model.getFrameId(robot.model.names[1], pin.FrameType.JOINT)
        # The contact wrench (f; m) in the root frame, about its origin, onto the six rows:
        # f_x = F_L + F_R, m_z = L/2 (F_R - F_L), f_y = the lateral total, f_z = N_L + N_R,
        # m_x = L/2 (N_L - N_R) (the module docstring); m_y = 0 holds on the dynamics alone.
        inverse_track = 1.0 / robot.track_width
        self.split = np.zeros((6, 6))
        self.split[[0, 3], 0] = 0.5
        self.split[[0, 3], 5] = -inverse_track, inverse_track
        self.split[[1, 4], 1] = 0.5
        self.split[[2, 5], 2] = 0.5
        self.split[[2, 5], 3] = inverse_track, -inverse_track

    def __call__(self, q: np.ndarray, u: np.ndarray, external: Sequence[tuple[int, np.ndarray]] = ()
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(D_udot, D_tau, d)``, shapes ``(6, n_speeds)``, ``(6, n_torques)``, ``(6,)``.

        Args:
            q: configuration, shape ``(model.nq,)``.  u: speeds, shape ``(n_speeds,)``.
            external: ``(frame id, (6,) wrench)`` pairs on the robot, world-aligned at the frame origin.
        """
        model, data, S = self.model, self.data, self.speed_map
        pin.dccrba(model, data, q, S.dot(u))  # h_G rate = Ag vdot + dAg v, at the CoM, world axes
        momentum = data.Ag.dot(S)
        rate = data.dAg.dot(S.dot(u))
        rate[:3] += self.weight
        root = pin.updateFramePlacement(model, data, self.root_frame)
        origin, rotation_t = root.translation, root.rotation.T
        # About the root origin (on the ground), in root axes: what the world exerts on the robot.
        x, y, z = (pin.centerOfMass(model, data, pin.KinematicLevel.POSITION, False) - origin).tolist()
        to_root = np.zeros((6, 6))
        to_root[:3, :3] = to_root[3:, 3:] = rotation_t
        to_root[3:, :3] = rotation_t.dot(np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]]))  # [c - o]_x
        rows = self.split.dot(to_root)
        offset = rows.dot(rate)
        if external:
            force, moment = np.zeros(3), np.zeros(3)
            for frame_id, applied in external:
                point = pin.updateFramePlacement(model, data, frame_id).translation
                force += applied[:3]
                moment += applied[3:] + _cross(point - origin, applied[:3])
            offset -= self.split.dot(np.concatenate((rotation_t.dot(force), rotation_t.dot(moment))))
        return rows.dot(momentum), np.zeros((6, self.n_torques)), offset


def contact_force_map(robot: WheeledRobot, q: np.ndarray, u: np.ndarray,
                      wrenches: Mapping[str, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ground forces at ``(q, u)`` as an affine map of ``(udot, tau)``: :class:`ContactForceMap`.

    Args:
        q: configuration, shape ``(model.nq,)``.  u: speeds, shape ``(n_speeds,)``.
        wrenches: external wrenches as in :meth:`WheeledRobot.check_wrenches`.

    Returns:
        ``(D_udot, D_tau, d)``, shapes ``(6, n_speeds)``, ``(6, n_torques)``, ``(6,)``: the forces
        ``D_udot @ udot + D_tau @ tau + d``, rows (forward, lateral, normal) of the left wheel, then
        the right one [N].

    Raises:
        InvalidInputError, InvalidTypeError: an argument of the wrong shape, type or value.
    """
    q = robot.check_configuration(q)
    u = checks.vector(u, robot.n_speeds, "u")
    return ContactForceMap(robot)(q, u, robot.frame_wrenches(wrenches))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # np.cross costs ~20 us on 3-vectors.
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def lateral_split(normal: np.ndarray, lateral_total: float | np.ndarray) -> np.ndarray:
    """The lateral force on each wheel, in proportion to the normal loads.

    Equal shares if the total load is <= 0; ``normal`` shape ``(..., 2)``, result the same shape.
    """
    load = normal.sum(axis=-1, keepdims=True)
    share = np.where(load > 0, normal / np.where(load > 0, load, 1.0), 0.5)
    return np.asarray(lateral_total)[..., None] * share


def friction_ratio(normal: np.ndarray, tangential: np.ndarray) -> np.ndarray:
    """``|tangential| / normal`` elementwise, ``inf`` where ``normal <= 0``."""
    lift_off = normal <= 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(lift_off, np.inf, tangential / np.where(lift_off, 1.0, normal))


# -- the reactions -----------------------------------------------------------------------

def ground_reactions(robot: WheeledRobot, q: np.ndarray, u: np.ndarray, udot: np.ndarray,
                     tau: np.ndarray, wrenches: Mapping[str, np.ndarray] | None = None,
                     mu: float = DEFAULT_FRICTION) -> GroundReactions:
    """Ground forces on the wheels for a motion ``(q, u, udot)`` under ``tau`` and ``wrenches``.

    Args:
        q: configuration, shape ``(model.nq,)``.
        u, udot: speeds and their rates, shape ``(n_speeds,)``; ``udot`` must be
            the dynamics' answer (``robot.forward_dynamics``) for the
            multipliers to mean forces.
        tau: actuator torques, shape ``(n_torques,)`` [N m] (the forces follow from the
            motion; ``tau`` is checked for the signature's sake).
        wrenches: external wrenches as in :meth:`WheeledRobot.check_wrenches`.
        mu: friction coefficient (> 0) for the slip flag.

    Raises:
        InvalidInputError, InvalidTypeError: an argument of the wrong shape, type or value.
    """
    q = robot.check_configuration(q)
    u = checks.vector(u, robot.n_speeds, "u")
    udot = checks.vector(udot, robot.n_speeds, "udot")
    checks.vector(tau, robot.n_torques, "tau")
    mu = checks.positive(mu, "mu")
    wrenches = robot.check_wrenches(wrenches)
    model = robot.model
    forces = ContactForces(robot)
    external = [(model.getFrameId(frame), wrench) for frame, wrench in wrenches.items()]
    normal_left, normal_right, longitudinal_left, longitudinal_right, lateral_total = forces(q, u, udot, external)
    normal, longitudinal = np.array([normal_left, normal_right]), np.array([longitudinal_left, longitudinal_right])

    e_y = np.array([-q[3], q[2], 0.0])
    root = pin.updateFramePlacement(model, forces.data, forces.root_frame).translation
    half = 0.5 * robot.track_width
    contacts = np.array([root + half * e_y, root - half * e_y])
    lateral = lateral_split(normal, lateral_total)
    ratio = friction_ratio(normal, np.hypot(longitudinal, lateral))
    lift_off = normal <= 0.0
    return GroundReactions(normal=normal, longitudinal=longitudinal, lateral=lateral,
                           lateral_total=lateral_total,
                           multipliers=np.array([lateral_total, *longitudinal]),
                           friction_ratio=ratio, lift_off=lift_off, slip=lift_off | (ratio > mu),
                           contact_points=contacts, mu=mu)
