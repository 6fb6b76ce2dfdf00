"""krang-dyn: whole-body dynamics of trees on two rolling wheels, from a URDF.

The data flow: URDF (:mod:`krang_dyn.model.urdf`) -> Pinocchio model with a
planar root -> rolling-base speed map (:mod:`krang_dyn.model.rolling_base`) ->
reduced terms A, C, Q, B, J (:mod:`krang_dyn.model.robot`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping

from krang_dyn import checks
from krang_dyn.model.rolling_base import BASE_COORDINATES, BASE_SPEEDS, WHEEL_TORQUES, NonholonomicBase
from krang_dyn.model.robot import InverseDynamics, WheeledRobot
from krang_dyn.model.urdf import build_model, wheel_geometry

__all__ = ["BASE_COORDINATES", "BASE_SPEEDS", "WHEEL_TORQUES", "InverseDynamics", "NonholonomicBase",
           "WheeledRobot", "load_robot"]


def load_robot(urdf_path: str | os.PathLike, wheel_joints: tuple[str, str],
               end_effector_frames: Mapping[str, str] | None = None,
               joint_coordinates: Mapping[str, str] | None = None,
               motor_mount_joint: str | None = None,
               wheel_radius: float | None = None, track_width: float | None = None) -> WheeledRobot:
    """Load a tree on two rolling wheels from a URDF.

    Args:
        urdf_path: the URDF; its root link lies on the ground under the axle midpoint.
        wheel_joints: (left, right) wheel joint names; the left wheel is on the root's +y side.
        end_effector_frames: ``{"left": frame, "right": frame}`` names of frames
            whose Jacobians and wrenches the API takes (any subset of sides).
        joint_coordinates: URDF joint name -> coordinate name (e.g.
            ``{"base_joint": "q_imu"}``); joints not listed keep their joint name.
        motor_mount_joint: the tree joint whose child body carries the wheel
            motors (unactuated); default: the only tree joint on the root.
        wheel_radius, track_width: R and L [m]; default read from the URDF.

    Raises:
        ValueError: bad file, missing or misplaced wheels, unknown names.
        TypeError: arguments of the wrong type.
    """
    model, urdf = build_model(urdf_path)
    if not (isinstance(wheel_joints, (tuple, list)) and len(wheel_joints) == 2):
        raise TypeError(f"wheel_joints must be a (left, right) pair of joint names, got {wheel_joints!r}")
    if wheel_radius is not None:
        wheel_radius = checks.positive(wheel_radius, "wheel_radius")
    if track_width is not None:
        track_width = checks.positive(track_width, "track_width")
    wheels = wheel_geometry(model, urdf, urdf_path, tuple(wheel_joints), wheel_radius, track_width)
    if motor_mount_joint is None:
        on_root = [model.names[j] for j in range(2, model.njoints)
                   if model.parents[j] == 1 and j not in (wheels.left_joint_id, wheels.right_joint_id)]
        if len(on_root) != 1:
            raise ValueError(f"{urdf_path}: cannot tell which joint carries the wheel motors (tree joints on "
                             f"the root: {on_root}); pass motor_mount_joint")
        motor_mount_joint = on_root[0]
    elif not model.existJointName(motor_mount_joint):
        raise ValueError(f"motor_mount_joint: {urdf_path} has no joint {motor_mount_joint!r}")
    return WheeledRobot(model, wheels, motor_mount_joint, dict(joint_coordinates or {}),
                        end_effector_frames=dict(end_effector_frames or {}))
