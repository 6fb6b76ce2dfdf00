"""``load_robot``: any two-wheeled robot from its own URDF.

The steps, each in its own module: read and check the file and lock what the
caller holds fixed (:mod:`.urdf`), find the wheels and the ground frame under
them (:mod:`.wheels`), the rolling base's speeds and constraints
(:mod:`.rolling_base`), then the robot's reduced terms (:mod:`.robot`).
Nothing is guessed: the caller names the wheels, the joints to lock and, for a
balancing robot, the passive joint that carries the wheel motors.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import overload

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.model.robot import WheeledRobot
from krang_dyn.model.rolling_base import RollingBase
from krang_dyn.model.rolling_contacts import RollingContactRobot, load_wheel_legged
from krang_dyn.model.urdf import load_description
from krang_dyn.model.wheels import locate_wheels


# The return type follows ``root``: the rigid two-wheeled base without it, the rolling contacts with it
# (and either, for a ``root`` only known at run time).
@overload
def load_robot(urdf_path: str | os.PathLike, wheel_joints: tuple[str, str], *,
               locked_joints: Mapping[str, float] | tuple[str, ...] | list[str] = (),
               motor_mount_joint: str | None = None,
               end_effector_frames: Mapping[str, str] | None = None,
               joint_coordinates: Mapping[str, str] | None = None,
               wheel_radius: float | None = None, track_width: float | None = None,
               name: str | None = None, root: None = None,
               stance: Mapping[str, float] | None = None) -> WheeledRobot: ...


@overload
def load_robot(urdf_path: str | os.PathLike, wheel_joints: tuple[str, str], *,
               locked_joints: Mapping[str, float] | tuple[str, ...] | list[str] = (),
               motor_mount_joint: str | None = None,
               end_effector_frames: Mapping[str, str] | None = None,
               joint_coordinates: Mapping[str, str] | None = None,
               wheel_radius: float | None = None, track_width: float | None = None,
               name: str | None = None, root: str,
               stance: Mapping[str, float] | None = None) -> RollingContactRobot: ...


@overload
def load_robot(urdf_path: str | os.PathLike, wheel_joints: tuple[str, str], *,
               locked_joints: Mapping[str, float] | tuple[str, ...] | list[str] = (),
               motor_mount_joint: str | None = None,
               end_effector_frames: Mapping[str, str] | None = None,
               joint_coordinates: Mapping[str, str] | None = None,
               wheel_radius: float | None = None, track_width: float | None = None,
               name: str | None = None, root: str | None = None,
               stance: Mapping[str, float] | None = None) -> WheeledRobot | RollingContactRobot: ...


def load_robot(urdf_path: str | os.PathLike, wheel_joints: tuple[str, str], *,
               locked_joints: Mapping[str, float] | tuple[str, ...] | list[str] = (),
               motor_mount_joint: str | None = None,
               end_effector_frames: Mapping[str, str] | None = None,
               joint_coordinates: Mapping[str, str] | None = None,
               wheel_radius: float | None = None, track_width: float | None = None,
               name: str | None = None, root: str | None = None,
               stance: Mapping[str, float] | None = None) -> WheeledRobot | RollingContactRobot:
    """Load a tree on two rolling wheels from a URDF.

    Args:
        urdf_path: the URDF.  Its root link is the chassis the wheels hang from
            (through fixed or locked joints); gravity acts along its -z axis.
        wheel_joints: ``(left, right)`` wheel joint names.
        locked_joints: joints held fixed, as names (held at 0, or mid-range when 0
            is outside their limits) or a mapping name -> value [rad or m]:
            casters, caster wheels, suspension, grippers.
        motor_mount_joint: ``None`` for a rigid chassis (the wheel motors act
            between the chassis and the wheels; every tree joint has its own
            motor), or the passive joint of a balancing robot whose child body
            carries the wheel motors (Krang: ``"base_joint"``).
        end_effector_frames: ``{"left": frame, "right": frame}`` frames whose
            Jacobians and wrenches the API takes (any subset of sides).
        joint_coordinates: URDF joint name -> coordinate name (e.g.
            ``{"base_joint": "q_imu"}``); joints not listed keep their joint name.
        wheel_radius: ``R`` [m], checked against the file's own sources.
        track_width: ``L`` [m], checked against the wheel centres.
        name: the robot's name (default: the URDF's ``<robot name>``).
        root: ``None`` for wheels that hang rigidly from the chassis (the constant
            speed map of :mod:`.rolling_base`, fast path), or ``"free_flyer"`` /
            ``"planar"`` for wheels anywhere in the tree, e.g. at the end of legs
            (:mod:`.rolling_contacts`: any number of wheels, a speed map ``S(q)``).
        stance: with ``root``: the reference stance (joint name -> value) at which
            redundant rolling conditions and the dependent speeds are chosen.

    Raises:
        URDFError: the file cannot be read, fails a physical check, or describes
            something the rolling model cannot hold (see :mod:`.urdf`, :mod:`.wheels`).
        InvalidInputError, InvalidTypeError: bad arguments, named.
    """
    if root is not None:
        for argument, value in (("motor_mount_joint", motor_mount_joint), ("end_effector_frames", end_effector_frames),
                                ("joint_coordinates", joint_coordinates), ("wheel_radius", wheel_radius),
                                ("track_width", track_width), ("name", name)):
            if value is not None:
                raise InvalidInputError(argument, "None with root (the wheel-legged loader takes no such argument)",
                                        repr(value))
        return load_wheel_legged(urdf_path, wheel_joints, root=root, locked_joints=locked_joints, stance=stance)
    if stance is not None:
        raise InvalidInputError("stance", "None without root", repr(stance))
    if wheel_radius is not None:
        wheel_radius = checks.positive(wheel_radius, "wheel_radius")
    if track_width is not None:
        track_width = checks.positive(track_width, "track_width")
    if name is not None and not isinstance(name, str):
        raise InvalidTypeError("name", "a str", type(name).__name__)
    description = load_description(urdf_path, locked_joints)
    model, wheels = locate_wheels(description, wheel_joints, wheel_radius, track_width)
    joint_coordinates = {} if joint_coordinates is None else checks.mapping(joint_coordinates, "joint_coordinates")
    base = RollingBase(model, wheels, motor_mount_joint, dict(joint_coordinates), str(description.path))
    frames = {} if end_effector_frames is None else checks.mapping(end_effector_frames, "end_effector_frames")
    return WheeledRobot(base, frames, name=name or description.urdf.robot.name or description.path.stem,
                        path=str(description.path), locked_joints=description.locked)

