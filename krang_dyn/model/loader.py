"""``load_robot``: any robot on rolling wheels from its own URDF.

The steps, each in its own module: read and check the file and lock what the
caller holds fixed (:mod:`.urdf`); then either find the two wheels and the
ground frame under them (:mod:`.wheels`) and the rolling base's speeds
(:mod:`.rolling_base`), or, with a root joint, read each wheel's rim
(:func:`.wheels.rim_from_urdf`) and choose the speeds at a stance
(:mod:`.contact_base`); then the robot and its evaluator (:mod:`.robot`).
Nothing is guessed: the caller names the wheels, the joints to lock and, for a
balancing robot, the passive joint that carries the wheel motors.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import pinocchio as pin

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.model.contact_base import ContactBase
from krang_dyn.model.coordinates import ROOTS
from krang_dyn.model.robot import WheeledRobot
from krang_dyn.model.rolling_base import RollingBase
from krang_dyn.model.urdf import load_description
from krang_dyn.model.wheels import locate_wheels, rim_from_urdf


def load_robot(
    urdf_path: str | os.PathLike,
    wheel_joints: Sequence[str],
    *,
    locked_joints: Mapping[str, float] | Sequence[str] = (),
    motor_mount_joint: str | None = None,
    end_effector_frames: Mapping[str, str] | None = None,
    joint_coordinates: Mapping[str, str] | None = None,
    wheel_radius: float | None = None,
    track_width: float | None = None,
    name: str | None = None,
    root: str | pin.JointModelFreeFlyer | pin.JointModelPlanar | None = None,
    stance: Mapping[str, float] | None = None,
    evaluation: str | None = None,
) -> WheeledRobot:
    """Load a robot on rolling wheels from a URDF: always a :class:`WheeledRobot`.

    Args:
        urdf_path: the URDF.  Its root link is the chassis the wheels hang from
            (through fixed or locked joints); gravity acts along its -z axis.
        wheel_joints: ``(left, right)`` wheel joint names (without ``root``), or the names of
            any number of wheel joints (with ``root``).
        locked_joints: joints held fixed, as names (held at 0, or mid-range when 0
            is outside their limits) or a mapping name -> value [rad or m]:
            casters, caster wheels, suspension, grippers.
        motor_mount_joint: (without ``root``) ``None`` for a rigid chassis (the wheel motors act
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
        root: ``None`` for two wheels that hang rigidly from the chassis (a planar root
            on the ground under the axle, :mod:`.rolling_base`, a constant speed map),
            or ``"free_flyer"`` / ``"planar"`` (or Pinocchio's ``pin.JointModelFreeFlyer()`` /
            ``pin.JointModelPlanar()``, as ``pin.buildModelFromUrdf`` takes them) on the URDF's
            root link for wheels anywhere in the tree, e.g. at the end of legs (:mod:`.rolling_contacts`: any number of
            wheels, a speed map ``S(q)``).  ``motor_mount_joint``, ``end_effector_frames``
            (sides still allowed), ``joint_coordinates``, ``wheel_radius``, ``track_width``
            belong to the two-wheeled base; the rims are read from the wheels' cylinders.
        stance: with ``root``: the reference stance (coordinate name -> value) at which
            redundant rolling conditions and the dependent speeds are chosen; choose the
            nominal, e.g. mirror-symmetric, stance.
        evaluation: ``None`` (the loader chooses from the geometry: ``robot.evaluation``)
            or one of ``"quasi-velocity"``, ``"projection"``, ``"rolling-contacts"`` (any
            robot; on a two-wheeled base the general evaluator on the same model and
            speeds).

    Raises:
        URDFError: the file cannot be read, fails a physical check, or describes
            something the rolling model cannot hold (see :mod:`.urdf`, :mod:`.wheels`).
        InvalidInputError, InvalidTypeError: bad arguments, named.
    """
    if name is not None and not isinstance(name, str):
        raise InvalidTypeError("name", "a str", type(name).__name__)
    frames = {} if end_effector_frames is None else checks.mapping(end_effector_frames, "end_effector_frames")
    root = _root_name(root)
    if root is not None:
        for argument, value in (
            ("motor_mount_joint", motor_mount_joint),
            ("joint_coordinates", joint_coordinates),
            ("wheel_radius", wheel_radius),
            ("track_width", track_width),
        ):
            if value is not None:
                raise InvalidInputError(argument, "None with root (a two-wheeled base's argument)", repr(value))
        checks.choice(root, ROOTS, "root")
        if isinstance(wheel_joints, str) or not isinstance(wheel_joints, Sequence) or not wheel_joints:
            raise InvalidInputError("wheel_joints", "a non-empty sequence of joint names", repr(wheel_joints))
        for wheel in wheel_joints:
            if wheel in locked_joints:
                raise InvalidInputError("locked_joints", "no wheel joints", repr(wheel))
        description = load_description(urdf_path, locked_joints, root=root)
        model, path = description.model, description.path
        wheels = [rim_from_urdf(model, description.urdf, path, wheel) for wheel in wheel_joints]
        base: RollingBase | ContactBase = ContactBase(model, wheels, stance, str(path))
    else:
        if stance is not None:
            raise InvalidInputError("stance", "None without root", repr(stance))
        if wheel_radius is not None:
            wheel_radius = checks.positive(wheel_radius, "wheel_radius")
        if track_width is not None:
            track_width = checks.positive(track_width, "track_width")
        description = load_description(urdf_path, locked_joints)
        model, geometry = locate_wheels(description, wheel_joints, wheel_radius, track_width)
        joint_coordinates = {} if joint_coordinates is None else checks.mapping(joint_coordinates, "joint_coordinates")
        base = RollingBase(model, geometry, motor_mount_joint, dict(joint_coordinates), str(description.path))
    return WheeledRobot(
        base,
        frames,
        name=name or description.urdf.robot.name or description.path.stem,
        path=str(description.path),
        locked_joints=description.locked,
        evaluation=evaluation,
    )


_PIN_ROOTS = {"JointModelFreeFlyer": "free_flyer", "JointModelPlanar": "planar"}


def _root_name(root: Any) -> Any:
    """``root`` as its name in :data:`.coordinates.ROOTS` if it is Pinocchio's free-flyer or planar joint model.

    Anything else comes back as it was, for :func:`checks.choice` to take or refuse by name.
    """
    shortname = getattr(root, "shortname", None)
    if callable(shortname) and type(root).__module__.startswith("pinocchio"):
        name = shortname()
        if name not in _PIN_ROOTS:
            raise InvalidInputError(
                "root", "'free_flyer', 'planar', pin.JointModelFreeFlyer() or pin.JointModelPlanar()", f"pin.{name}()"
            )
        return _PIN_ROOTS[name]
    return root
