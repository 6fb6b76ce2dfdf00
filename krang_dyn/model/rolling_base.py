r"""The rolling, non-skidding two-wheeled base: coordinates, speeds, the speed map and its constraints.

Pinocchio describes the robot with a planar root joint (frame: the ground frame
``G`` of :mod:`krang_dyn.model.wheels`) and two wheel joints, so its velocity
``v`` (``model.nv`` entries) has three more entries than there are independent
speeds.  The report (eqs. 5–11) removes them: Pinocchio's planar velocity is
expressed in the moving frame ``G``, and the no-slip, no-skid conditions are

.. math::

    v_x = \dot x,\quad v_y = 0,\quad \omega = \dot\psi,\quad
    \dot\theta_L = s_L\,\frac{\dot x - L\dot\psi/2}{R},\quad
    \dot\theta_R = s_R\,\frac{\dot x + L\dot\psi/2}{R}

(``s = ±1``: the wheel joint's axis along ``±y`` of ``G``).  That is a constant
matrix ``S`` with ``v = S u`` and ``v̇ = S u̇`` for the speeds
``u = (ẋ, ψ̇, q̇ of every tree joint)``.  The same conditions written as
``G v = 0`` (``G S = 0``) give, as Lagrange multipliers, the ground's tangential
forces on the wheels.

Two kinds of base (:attr:`RollingBase.motor_mount_joint`):

- ``None``, a **rigid chassis** (robots with casters): the wheel motors act
  between the chassis and each wheel; the chassis only moves in the plane, so
  their reaction does no work and every tree joint keeps its own motor.
- a joint name, a **balancing** robot (Krang: ``base_joint``): that joint is
  passive and its child body carries the motor stators, so ``τ_L`` acts on the
  left wheel and ``−τ_L`` on that body (eqs. 45–48).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError, InvalidTypeError, URDFError
from krang_dyn.model.contacts import Wheel
from krang_dyn.model.coordinates import Coordinates
from krang_dyn.model.wheels import GEOMETRY_TOLERANCE, WheelGeometry

NORMALIZATION_TOLERANCE = 1e-6
"""Tolerance on ``|norm(cos, sin) - 1|`` of a configuration's angle pairs (``pinocchio.isNormalized``)."""

BASE_COORDINATES = ("x0", "y0", "psi", "theta_l", "theta_r")
"""Coordinates of the base: ground-frame position X0, Y0 [m], heading psi [rad]
from the world x axis, and the wheel angles theta_L, theta_R [rad]."""

BASE_SPEEDS = ("x", "psi")
"""Base speeds: forward quasi-velocity ẋ [m/s] along x of ``G`` and heading rate ψ̇ [rad/s]."""

WHEEL_TORQUES = ("tau_l", "tau_r")

RESERVED_NAMES = frozenset(BASE_COORDINATES + BASE_SPEEDS + WHEEL_TORQUES)
"""Names a tree joint's coordinate may not take."""


class SpeedLayout(NamedTuple):
    """Where things are in the speed vector ``u`` (shape ``(n_speeds,)``) and the torques ``tau``.

    The same fields for every robot, so that controllers need not know which kind of base it has.

    Attributes:
        forward: index of the forward speed ``x`` [m/s].
        heading: index of the heading rate (``psi``, a free flyer's ``yaw``), or ``None``
            where the contacts leave it no freedom (a four-wheeled cart on locked legs).
        pitch: index of the passive pitch (Krang's ``q_imu``, Upkie's root ``pitch``), or
            ``None`` for a robot that does not balance (a rigid chassis).
        joints: indices of the actuated joints' speeds other than the wheels.
        joint_torques: indices in ``tau`` of their motors, in the same order.
        wheel_torques: indices in ``tau`` of the wheel motors, in wheel order.
    """

    forward: int
    heading: int | None
    pitch: int | None
    joints: tuple[int, ...]
    joint_torques: tuple[int, ...]
    wheel_torques: tuple[int, ...]


class RollingBase:
    """Coordinates and speeds of a tree on a two-wheeled rolling base.

    Attributes:
        model: the Pinocchio model (planar root on ``G``, wheel joints, tree),
            ``nq`` configuration entries and ``nv`` velocity entries.
        wheels: the wheel geometry (:class:`~krang_dyn.model.wheels.WheelGeometry`).
        wheel_radius: R [m].  track_width: L, distance between the wheels [m].
        motor_mount_joint: the passive joint carrying the wheel motors, or ``None``.
        coordinate_names: ``x0, y0, psi, theta_l, theta_r`` then the tree joints.
        speed_names: ``x, psi`` then the tree joints, in Pinocchio's joint order.
        torque_names: ``tau_l, tau_r`` then one per actuated tree joint.
        layout: :class:`SpeedLayout`.
        tree_joint_ids: Pinocchio joint ids of the tree joints, in speed order.
        tree_velocity_indices: their indices in Pinocchio's velocity, shape ``(n_speeds - 2,)``.
        wheel_joint_ids, wheel_velocity_indices: the (left, right) wheels' joint ids
            and velocity indices.
        speed_map: ``S``, shape ``(nv, n_speeds)``, ``v = S u``; read-only.
        constraint_jacobian: ``G``, shape ``(3, nv)``, ``G v`` = (lateral velocity of
            the axle midpoint along y of ``G``, slip velocity of the left contact point
            along x of ``G``, slip of the right one) [m/s]; ``G S = 0``; read-only.
        full_input_matrix: ``B_full``, shape ``(nv, n_torques)``: generalized forces on
            Pinocchio's velocity of unit actuator torques; read-only.
    """

    def __init__(
        self,
        model: pin.Model,
        wheels: WheelGeometry,
        motor_mount_joint: str | None,
        joint_coordinates: Mapping[str, str],
        path: str = "",
    ) -> None:
        self.model = model
        self.wheels = wheels
        self.wheel_radius = wheels.radius
        self.track_width = wheels.track_width
        self.motor_mount_joint = motor_mount_joint

        wheel_ids = (wheels.left_joint_id, wheels.right_joint_id)
        tree_ids = [j for j in range(2, model.njoints) if j not in wheel_ids]
        for j in tree_ids:
            if model.joints[j].nv != 1:
                raise URDFError(
                    path,
                    "only one-degree-of-freedom tree joints are supported",
                    f"joint {model.names[j]!r}",
                    model.joints[j].shortname(),
                )
        tree_names = _coordinate_names(model, tree_ids, joint_coordinates)
        self.tree_joint_ids = tree_ids
        self.coordinate_names: tuple[str, ...] = BASE_COORDINATES + tuple(tree_names)
        self.speed_names: tuple[str, ...] = BASE_SPEEDS + tuple(tree_names)
        mount_id = None if motor_mount_joint is None else self._check_mount(motor_mount_joint, path)
        unactuated = None if mount_id is None else 2 + tree_ids.index(mount_id)
        actuated = [name for j, name in zip(tree_ids, tree_names, strict=True) if j != mount_id]
        joint_speeds = tuple(2 + k for k, j in enumerate(tree_ids) if j != mount_id)
        self.layout = SpeedLayout(
            forward=0,
            heading=1,
            pitch=unactuated,
            joints=joint_speeds,
            joint_torques=tuple(range(2, 2 + len(joint_speeds))),
            wheel_torques=(0, 1),
        )
        self.root = "planar"
        self.pitch_coordinate = None if unactuated is None else tree_names[unactuated - 2]
        self.heading_coordinate = "psi"
        self.position_coordinates = ("x0", "y0")
        self.coordinates = Coordinates(
            model,
            BASE_COORDINATES[:3],
            [(wheel_ids[0], "theta_l"), (wheel_ids[1], "theta_r"), *zip(tree_ids, tree_names, strict=True)],
        )
        self.torque_names: tuple[str, ...] = WHEEL_TORQUES + tuple(
            "tau_" + (name[2:] if name.startswith("q_") else name) for name in actuated
        )
        self.n_speeds = len(self.speed_names)
        self.n_torques = len(self.torque_names)

        self.tree_velocity_indices = np.array([model.joints[j].idx_v for j in tree_ids], dtype=int)
        self.wheel_joint_ids = wheel_ids
        left_v, right_v = model.joints[wheel_ids[0]].idx_v, model.joints[wheel_ids[1]].idx_v
        self.wheel_velocity_indices = (left_v, right_v)
        self.speed_velocity_indices = np.concatenate(([0, 2], self.tree_velocity_indices))
        """Pinocchio velocity index of each speed: ``u = v[speed_velocity_indices]`` whenever ``v = S u``."""

        R, L = self.wheel_radius, self.track_width
        sl, sr = wheels.left_axis_sign, wheels.right_axis_sign
        S = np.zeros((model.nv, self.n_speeds))
        S[0, 0] = 1.0  # v_x = xdot
        S[2, 1] = 1.0  # omega = psidot
        S[left_v, 0], S[left_v, 1] = 1 / (sl * R), -L / (2 * R * sl)
        S[right_v, 0], S[right_v, 1] = 1 / (sr * R), L / (2 * R * sr)
        S[self.tree_velocity_indices, np.arange(2, self.n_speeds)] = 1.0
        self.speed_map = _read_only(S)

        G = np.zeros((3, model.nv))
        G[0, 1] = 1.0
        G[1, 0], G[1, 2], G[1, left_v] = 1.0, -L / 2, -sl * R
        G[2, 0], G[2, 2], G[2, right_v] = 1.0, L / 2, -sr * R
        self.constraint_jacobian = _read_only(G)

        B = np.zeros((model.nv, self.n_torques))
        if mount_id is not None:
            self._mount_axis_sign(mount_id, path)
        # Each wheel motor applies tau a on its wheel and -tau a on the body holding its stator (the
        # chassis, or the mount body, eqs. 45-48): generalized force (J_wheel - J_stator)^T a, constant
        # in the ground frame.
        data = model.createData()
        pin.computeJointJacobians(model, data, pin.neutral(model))
        stator = 1 if mount_id is None else mount_id
        J_stator = pin.getJointJacobian(model, data, stator, pin.LOCAL_WORLD_ALIGNED)[3:]
        for column, (joint_id, axis) in enumerate(zip(wheel_ids, (wheels.left_axis, wheels.right_axis), strict=True)):
            axis_world = data.oMi[joint_id].rotation @ axis
            J_wheel = pin.getJointJacobian(model, data, joint_id, pin.LOCAL_WORLD_ALIGNED)[3:]
            B[:, column] = (J_wheel - J_stator).T @ axis_world
        B[np.abs(B) < 1e-15] = 0.0  # round-off of the cancelling chassis terms
        actuated_v = [model.joints[j].idx_v for j in tree_ids if j != mount_id]
        B[actuated_v, np.arange(2, self.n_torques)] = 1.0
        self.full_input_matrix = _read_only(B)
        # The rims as the general evaluator (krang_dyn.model.rolling_contacts) takes wheels: centred on
        # the axle at +-L/2, radius R, turning about the axle (y of G), in each wheel joint's frame (G is
        # the world at the neutral q): the geometry this base's speed map assumes.
        axle = np.array([0.0, 1.0, 0.0])
        self.rims = tuple(
            Wheel(
                model.names[j],
                j,
                data.oMi[j].actInv(np.array([0.0, side * L / 2, R])),
                data.oMi[j].rotation.T @ axle,
                R,
            )
            for j, side in zip(wheel_ids, (1.0, -1.0), strict=True)
        )

    def _check_mount(self, name: str, path: str) -> int:
        if not isinstance(name, str):
            raise InvalidTypeError("motor_mount_joint", "a joint name or None", type(name).__name__)
        if not self.model.existJointName(name):
            raise InvalidInputError("motor_mount_joint", f"a joint of {path}", repr(name))
        joint_id = self.model.getJointId(name)
        if joint_id not in self.tree_joint_ids:
            raise InvalidInputError("motor_mount_joint", "a tree joint (not a wheel, not the root)", repr(name))
        if self.model.parents[joint_id] != 1:
            parent = self.model.names[self.model.parents[joint_id]]
            raise InvalidInputError(
                "motor_mount_joint",
                "a joint on the chassis (the body the wheels hang from)",
                f"{name!r}, whose parent is {parent!r}",
            )
        return joint_id

    def _mount_axis_sign(self, mount_id: int, path: str) -> float:
        """+1 or -1: the mount joint turns about ``+y`` or ``-y`` of ``G`` (the axle), or raise.

        A balancing robot's mount joint is its pitch: it turns about the axle.
        """
        data = self.model.createData()
        v = np.zeros(self.model.nv)
        v[self.model.joints[mount_id].idx_v] = 1.0
        pin.forwardKinematics(self.model, data, pin.neutral(self.model), v)
        omega = data.oMi[mount_id].rotation @ data.v[mount_id].angular  # G = world at neutral
        if abs(abs(omega[1]) - 1.0) > GEOMETRY_TOLERANCE or abs(omega[0]) + abs(omega[2]) > GEOMETRY_TOLERANCE:
            raise InvalidInputError(
                "motor_mount_joint",
                "a revolute joint about the axle",
                f"{self.model.names[mount_id]!r}, turning about {np.round(omega, 9).tolist()}",
            )
        return math.copysign(1.0, omega[1])

    def speeds(self, v: np.ndarray) -> np.ndarray:
        """Speeds ``u`` (shape ``(n_speeds,)``) of a Pinocchio velocity ``v`` (shape ``(model.nv,)``).

        Raises InvalidInputError if ``v`` violates the rolling constraints.
        """
        v = checks.vector(v, self.model.nv, "v")
        violation = self.constraint_jacobian @ v
        if np.abs(violation).max() > 1e-9 * max(1.0, np.abs(v).max()):
            raise InvalidInputError(
                "v", "a velocity with G v = 0 (rolling without slipping)", f"G v = {violation.tolist()}"
            )
        return v[self.speed_velocity_indices]

    def check_configuration(self, q: np.ndarray, name: str = "q") -> np.ndarray:
        """Return ``q`` if it is a valid configuration, shape ``(model.nq,)``, or raise."""
        q = checks.vector(q, self.model.nq, name)
        if not pin.isNormalized(self.model, q, NORMALIZATION_TOLERANCE):
            raise InvalidInputError(
                name,
                "a configuration whose (cos, sin) pairs have unit norm (build it with configuration() or integrate())",
                "pairs of other norms",
            )
        return q


def _coordinate_names(model: pin.Model, tree_ids: list[int], joint_coordinates: Mapping[str, str]) -> list[str]:
    """Each tree joint's coordinate name, after checking ``joint_coordinates``."""
    joint_coordinates = checks.mapping(joint_coordinates, "joint_coordinates")
    tree_joints = {model.names[j] for j in tree_ids}
    for joint, name in joint_coordinates.items():
        if joint not in tree_joints:
            raise InvalidInputError("joint_coordinates", f"tree joint names from {sorted(tree_joints)}", repr(joint))
        if not isinstance(name, str) or not name:
            raise InvalidTypeError(f"joint_coordinates[{joint!r}]", "a non-empty str", repr(name))
    names = [joint_coordinates.get(model.names[j], model.names[j]) for j in tree_ids]
    seen: set[str] = set()
    for j, name in zip(tree_ids, names, strict=True):
        if name in RESERVED_NAMES:
            raise InvalidInputError(
                "joint_coordinates",
                f"names other than the base's {sorted(RESERVED_NAMES)}",
                f"{model.names[j]!r} -> {name!r}",
            )
        if name in seen:
            raise InvalidInputError(
                "joint_coordinates", "a different name for every joint", f"{name!r} twice (joint {model.names[j]!r})"
            )
        seen.add(name)
    return names


def _read_only(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array
