"""A Pinocchio model whose generalized velocity is the speed vector ``u`` itself.

The full model (planar root, two wheel joints) has 3 more velocity entries than
there are speeds, so each reduced term would cost a projection ``S^T (.) S``
on every call.  For the report's wheels (axisymmetric, centre of mass on the
axle, section 5.2.1) the projection can be built into a model instead:

- the wheels are locked to the root, so they move with it as rigid bodies, and
  their spin, which enters the kinetic energy as ``YY_w thetadot^2 / 2`` with
  ``thetadot = xdot / R -+ L psidot / (2 R)`` (eq. 28), is replaced by a mass
  ``(YY_L + YY_R) / R^2`` that moves with ``xdot`` and a yaw inertia
  ``(YY_L + YY_R) L^2 / (4 R^2)``;
- the planar root becomes a prismatic joint along x0 followed by a revolute
  joint about z0, evaluated where both are at zero: the world frame is
  re-anchored at the robot's ground point and heading on every call (the
  dynamics do not depend on X0, Y0, psi).  Its velocity is ``(xdot, psidot)``:
  no sideways speed, which is the no-skid condition;
- at that instant the chain's joint-bias acceleration differs from the rolling
  base's by ``-xdot psidot`` along y0 (the prismatic axis does not turn with the
  heading), so the difference is added back as a uniform acceleration of the
  world, i.e. gravity becomes ``g - xdot psidot y0``.

Pinocchio's CRBA, RNEA and ABA on this model then give ``A``, ``C u + Q`` and
``udot`` directly.  The tests hold every term to ``S^T (.) S`` of the full model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from krang_dyn.model.wheels import WheelGeometry


@dataclass
class SpeedModel:
    """The model of this module and what it takes to evaluate it.

    Attributes:
        model: Pinocchio model, ``nv`` equal to the number of speeds, velocity
            order that of ``u``; joints ``x`` (prismatic along x0) and ``psi``
            (revolute about z0) then the tree joints with the full model's names.
        data: its ``pinocchio.Data``.
        tree_q: indices in the full configuration of the tree joints' entries,
            in this model's order (it has ``q = (0, 0, full_q[tree_q])``).
        gravity: gravity of the full model, world frame [m/s^2], shape ``(3,)``.
        q: buffer for this model's configuration; ``q[:2]`` stays 0.
        q_tree: the view ``q[2:]``, where the tree joints' entries go.
        gravity_linear: writable view of ``model.gravity.linear``, where the
            turning term goes (``g - xdot psidot y0``).
    """

    model: pin.Model
    data: pin.Data
    tree_q: np.ndarray
    gravity: np.ndarray
    q: np.ndarray
    q_tree: np.ndarray
    gravity_linear: np.ndarray


EXACTNESS_TOLERANCE = 1e-10
"""Relative tolerance within which a wheel counts as axisymmetric with its centre of mass on the axle."""


def why_not_exact(full: pin.Model, wheels: WheelGeometry) -> str | None:
    """Why the speed model would not be exact for these wheels, or ``None`` if it is.

    It is exact when each wheel's centre of mass lies on its axle, its inertia is
    symmetric about the axle, and both wheels have the same spin inertia (else
    ``xdot`` and ``psidot`` couple through the spin energy), all to
    :data:`EXACTNESS_TOLERANCE` relative to the wheel's own inertia and radius.
    """
    for sign, name in ((wheels.left_axis_sign, wheels.left_joint_id), (wheels.right_axis_sign, wheels.right_joint_id)):
        # A spin axis tilted out of the horizontal couples the spin with the heading rate.
        tilt = math.sqrt(max(0.0, 1.0 - sign * sign))
        if tilt > EXACTNESS_TOLERANCE:
            return f"wheel {full.names[name]!r}: spin axis {tilt:.3g} rad out of the horizontal"
    spins = []
    for joint_id, axis in ((wheels.left_joint_id, wheels.left_axis), (wheels.right_joint_id, wheels.right_axis)):
        inertia = full.inertias[joint_id]
        rotational = inertia.inertia
        scale = max(float(np.trace(rotational)), 1e-300)
        about_axis = float(axis @ rotational @ axis)
        across = np.eye(3) - np.outer(axis, axis)
        radial = np.linalg.eigvalsh(across @ rotational @ across)[1:]
        name = full.names[joint_id]
        if np.linalg.norm(np.cross(inertia.lever, axis)) > EXACTNESS_TOLERANCE * wheels.radius:
            return f"wheel {name!r}: centre of mass {inertia.lever.tolist()} m off the axle"
        if (
            np.linalg.norm(rotational @ axis - about_axis * axis) > EXACTNESS_TOLERANCE * scale
            or abs(radial[0] - radial[1]) > EXACTNESS_TOLERANCE * scale
        ):
            return f"wheel {name!r}: inertia not symmetric about the axle ({np.round(rotational, 12).tolist()})"
        spins.append(about_axis)
    if abs(spins[0] - spins[1]) > EXACTNESS_TOLERANCE * max(spins):
        return f"the wheels' spin inertias differ ({spins} kg m^2)"
    return None


def build_speed_model(full: pin.Model, wheels: WheelGeometry, tree_joint_ids: list[int]) -> SpeedModel:
    """Build the speed model of a full model (planar root, wheels, tree).

    Raises:
        ValueError: the model would not be exact for these wheels (:func:`why_not_exact`).
    """
    reason = why_not_exact(full, wheels)
    if reason is not None:
        raise ValueError(f"the quasi-velocity model is not exact here: {reason}")
    spin = float(wheels.left_axis @ full.inertias[wheels.left_joint_id].inertia @ wheels.left_axis)
    R, L = wheels.radius, wheels.track_width

    # Locking the planar root and the wheels at the neutral configuration leaves a
    # fixed-base tree whose universe carries the root link and the wheels.
    tree = pin.buildReducedModel(full, [1, wheels.left_joint_id, wheels.right_joint_id], pin.neutral(full))
    base = pin.Model()
    x_joint = base.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "x")
    psi_joint = base.addJoint(x_joint, pin.JointModelRZ(), pin.SE3.Identity(), "psi")
    heading = base.addFrame(pin.Frame("heading", psi_joint, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    model = pin.appendModel(base, tree, heading, pin.SE3.Identity())  # tree's universe bodies go onto psi
    model.gravity = full.gravity
    model.inertias[x_joint] = pin.Inertia(2 * spin / R**2, np.zeros(3), np.zeros((3, 3)))
    model.inertias[psi_joint] = model.inertias[psi_joint] + pin.Inertia(
        0.0, np.zeros(3), np.diag([0.0, 0.0, 2 * spin * L**2 / (4 * R**2)])
    )

    names = [full.names[j] for j in tree_joint_ids]
    if list(model.names)[3:] != names:  # Pinocchio keeps the joint order; the speed order relies on it
        raise RuntimeError(f"speed model joint order {list(model.names)[3:]} differs from {names}")
    tree_q = np.concatenate(
        [np.arange(full.joints[j].idx_q, full.joints[j].idx_q + full.joints[j].nq) for j in tree_joint_ids]
        + [np.zeros(0, dtype=int)]
    )
    q = np.zeros(model.nq)
    gravity_linear = model.gravity.linear  # a view: writing it sets the model's gravity
    return SpeedModel(model, model.createData(), tree_q, full.gravity.linear.copy(), q, q[2:], gravity_linear)
