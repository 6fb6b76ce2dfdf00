"""What the symbolic reference is told about a robot: its URDF and the role of each joint.

The reference knows the rolling base (frame ``0`` on the axle, wheels ``wl``/``wr``,
coordinates ``x0, y0, psi, theta_l, theta_r``, speeds ``x, psi``, torques
``tau_l, tau_r``) and nothing else: which URDF joint is which frame of the tree,
its coordinate's name, which body carries the wheel motors and which frames are
end effectors come from a :class:`TreeDescription` (Krang's: :mod:`krang.symbolic`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from krang_dyn.errors import InvalidInputError

from .variables import BASE_COORDINATES, BASE_SPEEDS, WHEEL_TORQUES, torque_name

BASE_FRAMES = ("0", "wl", "wr")
"""Frame keys of the rolling base: the axle (R0) and the left and right wheels."""


@dataclass(frozen=True)
class TreeDescription:
    """A robot on two wheels, as the symbolic reference reads it.

    Attributes:
        name: a short name (the disk cache's file prefix), e.g. ``"krang"``.
        urdf_path: the URDF file.
        wheel_joints: (left, right) URDF wheel joint names; both hang from the
            axle link, the left one on its +y side.
        joints: URDF joint name -> (frame key, coordinate name) for every joint
            of the tree above the axle; coordinate ``None`` is a fixed, massless
            frame (an end effector).  The order of the coordinates is the order
            of the speeds and torques.
        motor_mount_joint: the passive joint (in ``joints``) whose body carries
            the wheel motors' stators: the wheel torques' reaction acts on that
            body, and the joint itself gets no torque (a balancing robot).
        end_effectors: side (``"left"``, ``"right"``) -> frame key of a fixed frame
            in ``joints``.

    Raises:
        InvalidInputError: a frame key or coordinate used twice or one the base
            owns, a motor mount that is not a moving joint, an end effector that
            is not a fixed frame.
    """

    name: str
    urdf_path: Path
    wheel_joints: tuple[str, str]
    joints: Mapping[str, tuple[str, str | None]]
    motor_mount_joint: str
    end_effectors: Mapping[str, str]

    def __post_init__(self) -> None:
        object.__setattr__(self, "urdf_path", Path(os.fspath(self.urdf_path)))
        keys = [key for key, _ in self.joints.values()]
        coordinates = [c for _, c in self.joints.values() if c is not None]
        for argument, names, reserved in (
            ("joints (frame keys)", keys, BASE_FRAMES),
            ("joints (coordinates)", coordinates, BASE_COORDINATES + BASE_SPEEDS),
        ):
            clash = sorted({n for n in names if names.count(n) > 1 or n in reserved})
            if clash:
                raise InvalidInputError(argument, f"names used once and none of {reserved}", clash)
        if len(self.wheel_joints) != 2 or set(self.wheel_joints) & set(self.joints):
            raise InvalidInputError("wheel_joints", "(left, right) joint names not in joints", self.wheel_joints)
        if self.joints.get(self.motor_mount_joint, (None, None))[1] is None:
            raise InvalidInputError("motor_mount_joint", "a moving joint of joints", self.motor_mount_joint)
        fixed = {key for key, c in self.joints.values() if c is None}
        wrong = {side: key for side, key in self.end_effectors.items() if key not in fixed}
        if wrong:
            raise InvalidInputError("end_effectors", f"frame keys of fixed frames ({sorted(fixed)})", wrong)

    @property
    def joint_coordinates(self) -> tuple[str, ...]:
        """The tree's joint coordinates, in order."""
        return tuple(c for _, c in self.joints.values() if c is not None)

    @property
    def mount_coordinate(self) -> str:
        """The motor mount joint's coordinate (passive: no torque)."""
        coordinate = self.joints[self.motor_mount_joint][1]
        assert coordinate is not None  # __post_init__ refuses a fixed motor mount
        return coordinate

    @property
    def coordinates(self) -> tuple[str, ...]:
        """All coordinates: the base's ``x0, y0, psi, theta_l, theta_r``, then the joints'."""
        return BASE_COORDINATES + self.joint_coordinates

    @property
    def speeds(self) -> tuple[str, ...]:
        """All speeds u: ``x, psi``, then the joints' (the full model's equation order)."""
        return BASE_SPEEDS + self.joint_coordinates

    @property
    def torques(self) -> tuple[str, ...]:
        """All torques τ, the columns of the full model's B."""
        return self.torques_of(self.speeds)

    def actuated(self, speeds: Sequence[str]) -> tuple[str, ...]:
        """The joint coordinates among ``speeds`` that have a motor (all but the motor mount)."""
        return tuple(c for c in speeds if c in self.joint_coordinates and c != self.mount_coordinate)

    def torques_of(self, speeds: Sequence[str]) -> tuple[str, ...]:
        """Torques of a (sub-)model with these speeds: the wheels', then one per actuated joint."""
        return WHEEL_TORQUES + tuple(torque_name(c) for c in self.actuated(speeds))
