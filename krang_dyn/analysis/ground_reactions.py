"""Ground forces on the two wheels that the rolling, non-skidding model needs.

Frames and signs: every force is the one the ground exerts *on* a wheel, at its
contact point (on the ground, under the wheel centre, ``+-L/2`` along the
axle), in the heading frame: ``x0`` forward (heading ``psi``), ``y0`` to the
left, ``z`` up.  Units N.

* Tangential forces are the Lagrange multipliers of the constraints ``G v = 0``
  (:attr:`~krang_dyn.model.rolling_base.NonholonomicBase.constraint_jacobian`).  Pinocchio's
  constrained dynamics reads ``M vdot + h = tau + G^T lambda``: ``G^T lambda``
  is the generalized force of the ground, and, row by row of ``G``,
  ``lambda = (lateral force at the axle midpoint along y0, longitudinal force
  at the left contact along x0, the same at the right contact)``.  Here
  ``lambda`` is recovered from the accelerations by
  ``lambda = (G G^T)^{-1} G (rnea(q, v, vdot) - tau_full - f_ext)``, which equals
  ``data.lambda_c`` of ``pin.forwardDynamics`` with ``G`` on the full model.
* Normal forces come from the whole robot's momentum balance, which the planar
  model enforces implicitly: vertical force ``N_L + N_R = m (a_z + g) - f_ext,z``
  and moment about the ``x0`` axis through the centre of mass, with Pinocchio's
  centroidal momentum rate ``dh_G/dt``.  The contacts lie ``L`` apart, so these
  two equations determine ``N_L, N_R``.
* The lateral force is statically indeterminate for a rigid axle: only the sum
  ``lambda_0`` enters any balance (both contacts are on the same line along
  ``y0``, at the same height).  It is split in proportion to the normal loads,
  i.e. both wheels use the same fraction of their friction (the split that a
  wheel pair slipping last would settle to); equally if the total load is <= 0.

Lift-off is flagged when a normal force is <= 0, slip when the tangential
force exceeds ``mu`` times the normal force.
"""

from __future__ import annotations

from collections.abc import Mapping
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


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # np.cross costs ~20 us on 3-vectors; this runs at every recorded sample.
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def full_wrench_forces(robot: WheeledRobot, q: np.ndarray, wrenches: Mapping[str, np.ndarray]) -> np.ndarray:
    """Generalized force on Pinocchio's full velocity, shape ``(model.nv,)``, of
    wrenches checked by :meth:`WheeledRobot.check_wrenches` (keys: frame names)."""
    total = np.zeros(robot.model.nv)
    for frame, wrench in wrenches.items():
        jacobian = pin.computeFrameJacobian(robot.model, robot.data, q, robot.model.getFrameId(frame),
                                            pin.LOCAL_WORLD_ALIGNED)
        total += jacobian.T @ wrench
    return total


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
        tau: actuator torques, shape ``(n_torques,)`` [N m].
        wrenches: external wrenches as in :meth:`WheeledRobot.check_wrenches`.
        mu: friction coefficient (> 0) for the slip flag.
    """
    q = robot.check_configuration(q)
    u = checks.vector(u, robot.n_speeds, "u")
    udot = checks.vector(udot, robot.n_speeds, "udot")
    tau = checks.vector(tau, robot.n_torques, "tau")
    mu = checks.positive(mu, "mu")
    wrenches = robot.check_wrenches(wrenches)
    model, data = robot.model, robot.data
    S, G = robot.speed_map, robot.constraint_jacobian
    v, a = S @ u, S @ udot

    # rnea runs the forward kinematics that the centroidal and frame terms below reuse.
    residual = pin.rnea(model, data, q, v, a) - robot.full_input_matrix @ tau
    if wrenches:
        residual -= full_wrench_forces(robot, q, wrenches)
    multipliers = np.linalg.solve(G @ G.T, G @ residual)

    pin.computeCentroidalMomentumTimeVariation(model, data, q, v, a)
    com = data.com[0].copy()
    momentum_rate_linear = data.dhg.linear.copy()
    momentum_rate_angular = data.dhg.angular.copy()  # about the centre of mass, world axes

    cos_psi, sin_psi = q[2], q[3]
    e_x = np.array([cos_psi, sin_psi, 0.0])
    e_y = np.array([-sin_psi, cos_psi, 0.0])
    root = data.oMi[1].translation
    half = 0.5 * robot.track_width
    contacts = np.array([root + half * e_y, root - half * e_y])

    external_force = np.zeros(3)
    external_moment = np.zeros(3)  # about the centre of mass
    if wrenches:
        pin.updateFramePlacements(model, data)
        for key, wrench in wrenches.items():
            point = data.oMf[model.getFrameId(key)].translation
            external_force += wrench[:3]
            external_moment += _cross(point - com, wrench[:3]) + wrench[3:]

    gravity = model.gravity.linear  # (0, 0, -g)
    mass = data.mass[0]
    lateral_total, longitudinal = multipliers[0], multipliers[1:3].copy()

    # Vertical force and roll moment (x0 axis through the CoM) balances, linear in N_L, N_R.
    # In heading axes an arm r = (r_x, r_y, r_z) gives (r x F) . e_x = r_y F_z - r_z F_y; the
    # longitudinal forces have no moment about x0, and the lateral force acts at ground height.
    vertical_need = momentum_rate_linear[2] - mass * gravity[2] - external_force[2]
    arm_y = (contacts - com) @ e_y
    height = root[2] - com[2]  # contact height relative to the centre of mass (negative)
    roll_need = (momentum_rate_angular - external_moment) @ e_x + height * lateral_total
    system = np.array([[1.0, 1.0], [arm_y[0], arm_y[1]]])
    normal = np.linalg.solve(system, np.array([vertical_need, roll_need]))

    load = normal.sum()
    share = normal / load if load > 0 else np.full(2, 0.5)
    lateral = lateral_total * share
    tangential = np.hypot(longitudinal, lateral)
    lift_off = normal <= 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(lift_off, np.inf, tangential / np.where(lift_off, 1.0, normal))
    return GroundReactions(normal=normal, longitudinal=longitudinal, lateral=lateral,
                           lateral_total=float(lateral_total), multipliers=multipliers,
                           friction_ratio=ratio, lift_off=lift_off, slip=lift_off | (ratio > mu),
                           contact_points=contacts, mu=mu)
