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

What a controller constrains is the model's ground-force map for any robot
(:func:`contact_force_map`: the robot core's, the forces as an affine function
of ``(udot, tau)`` at a state), with the contact conditions as rows on those
forces: each normal force (:func:`normal_rows`) above a margin, the tangential
ones inside the friction pyramid (:func:`friction_pyramid`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from krang_dyn import checks
from krang_dyn.model.ground_forces import axle_forces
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
        jacobian = pin.computeFrameJacobian(
            robot.model, robot.core.data, q, robot.model.getFrameId(frame), pin.LOCAL_WORLD_ALIGNED
        )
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

    def __call__(
        self, q: np.ndarray, u: np.ndarray, udot: np.ndarray, external: Sequence[tuple[int, np.ndarray]] = ()
    ) -> tuple[float, float, float, float, float]:
        """``(N_L, N_R, F_L, F_R, lambda_0)`` [N] of a motion, as plain floats.

        The normal and the longitudinal force on each wheel (left, right), and the total lateral force.

        Args:
            q: configuration, shape ``(model.nq,)``.  u, udot: shape ``(n_speeds,)``, ``udot``
                the dynamics' answer under the same inputs.
            external: ``(frame id, (6,) wrench)`` pairs, world-aligned at the frame origin.
        """
        S = self.speed_map
        forces = axle_forces(
            self.model, self.data, S.dot(u), S.dot(udot), q, self.inverse_track, self.root_frame, external
        )
        # the placements of q and the centre of mass; RNEA's body velocities stay in data
        self.com = pin.centerOfMass(self.model, self.data, q, False)
        return forces


def contact_force_map(
    robot: WheeledRobot, q: np.ndarray, u: np.ndarray, wrenches: Mapping[str, np.ndarray] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ground forces at ``(q, u)`` as an affine map of ``(udot, tau)``: the model's, checked.

    ``forces.ravel() = D_udot @ udot + D_tau @ tau + d``, the robot core's
    ``contact_force_map`` (:func:`krang_dyn.model.ground_forces.contact_force_map`, any robot):
    wherever ``udot`` is the dynamics' answer under ``tau`` (and ``wrenches``) the rows are
    the forces the ground exerts.

    Args:
        q: configuration, shape ``(model.nq,)``.  u: speeds, shape ``(n_speeds,)``.
        wrenches: external wrenches as in :meth:`WheeledRobot.check_wrenches`.

    Returns:
        ``(D_udot, D_tau, d)``, shapes ``(3 n_wheels, n_speeds)``, ``(3 n_wheels, n_torques)``,
        ``(3 n_wheels,)``: rows wheel-major, (forward, lateral, normal) of each wheel in its
        contact frame [N]; a two-wheeled base's lateral total split equally.

    Raises:
        InvalidInputError, InvalidTypeError: an argument of the wrong shape, type or value.
    """
    q = robot.check_configuration(q)
    u = checks.vector(u, robot.n_speeds, "u")
    return robot.core.contact_force_map(q, u, robot.frame_wrenches(wrenches))


# -- the contact conditions, as rows on the wheel-major forces ---------------------------


def normal_rows(n_wheels: int) -> np.ndarray:
    """Indices of the normal forces among the ``3 n_wheels`` wheel-major force rows, shape ``(n_wheels,)``."""
    return np.arange(2, 3 * n_wheels, 3)


def friction_pyramid(mu: float, n_wheels: int) -> np.ndarray:
    r"""Rows ``P`` with ``P @ forces >= 0`` inside the friction pyramid inscribed in the cone of ``mu``.

    Shape ``(2 n_wheels + 2, 3 n_wheels)`` on the wheel-major force rows (forward, lateral,
    normal).  Each wheel's forward force :math:`|F_i| \le \mu/\sqrt 2 \, N_i` (rows ``i`` and
    ``n_wheels + i``); the lateral force in total, :math:`|\sum_i \lambda_i| \le \mu/\sqrt 2
    \sum_i N_i` (the last two rows): on wheels whose contacts lie on one line along the axle
    only the total enters any balance, and shared in proportion to the normal loads it keeps
    each wheel inside its own pyramid.

    Raises:
        InvalidInputError: ``mu`` is not a positive number.
    """
    slope = checks.positive(mu, "mu") / math.sqrt(2.0)
    pyramid = np.zeros((2 * n_wheels + 2, 3 * n_wheels))
    for i in range(n_wheels):
        pyramid[i, 3 * i : 3 * i + 3] = -1.0, 0.0, slope
        pyramid[n_wheels + i, 3 * i : 3 * i + 3] = 1.0, 0.0, slope
    pyramid[-2, 1::3], pyramid[-2, 2::3] = -1.0, slope
    pyramid[-1, 1::3], pyramid[-1, 2::3] = 1.0, slope
    return pyramid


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


def ground_reactions(
    robot: WheeledRobot,
    q: np.ndarray,
    u: np.ndarray,
    udot: np.ndarray,
    tau: np.ndarray,
    wrenches: Mapping[str, np.ndarray] | None = None,
    mu: float = DEFAULT_FRICTION,
) -> GroundReactions:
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
    return GroundReactions(
        normal=normal,
        longitudinal=longitudinal,
        lateral=lateral,
        lateral_total=lateral_total,
        multipliers=np.array([lateral_total, *longitudinal]),
        friction_ratio=ratio,
        lift_off=lift_off,
        slip=lift_off | (ratio > mu),
        contact_points=contacts,
        mu=mu,
    )
