"""URDF -> Pinocchio model of a tree on two wheels, with the wheel geometry checked.

The model has a planar root joint (X0, Y0, psi) whose frame is the URDF's root
link, which must lie on the ground under the midpoint of the axle (Krang's
``base_footprint``).  The two wheel joints must hang from that root (through
fixed joints only), share one axle and turn about it.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import yourdfpy

# Geometric tolerance for "on a common axle" and "centred under the root" [m, rad].
_TOLERANCE = 1e-9


@dataclass(frozen=True)
class WheelGeometry:
    """Where the wheels sit, read from the URDF.

    Attributes:
        left_joint_id, right_joint_id: Pinocchio joint indices of the wheels.
        left_axis, right_axis: unit spin axes in the wheel frames, shape ``(3,)``.
        left_axis_sign, right_axis_sign: +1 if the wheel joint turns about the
            root's +y axis, -1 if about -y.
        radius: wheel radius R [m].
        track_width: distance L between the wheel centres [m].
    """

    left_joint_id: int
    right_joint_id: int
    left_axis: np.ndarray
    right_axis: np.ndarray
    left_axis_sign: float
    right_axis_sign: float
    radius: float
    track_width: float


def build_model(urdf_path: str | os.PathLike) -> tuple[pin.Model, yourdfpy.URDF]:
    """Load ``urdf_path`` into a Pinocchio model with a planar root joint.

    Returns the Pinocchio model and the parsed URDF (for geometry look-ups).

    Raises:
        ValueError: the file is missing or is not a valid URDF.
    """
    path = Path(urdf_path)
    if not path.is_file():
        raise ValueError(f"urdf_path: no URDF file at {str(path)!r}")
    try:
        urdf = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False,
                                  load_collision_meshes=False)
    except Exception as error:  # yourdfpy raises lxml and its own errors
        raise ValueError(f"{path}: not a valid URDF ({error})") from None
    try:
        model = pin.buildModelFromUrdf(str(path), pin.JointModelPlanar())
    except (ValueError, RuntimeError) as error:
        raise ValueError(f"{path}: Pinocchio cannot load it ({error})") from None
    return model, urdf


def wheel_geometry(model: pin.Model, urdf: yourdfpy.URDF, urdf_path: str | os.PathLike,
                   wheel_joints: tuple[str, str], wheel_radius: float | None = None,
                   track_width: float | None = None) -> WheelGeometry:
    """Check the two wheel joints and read the radius and track from the URDF.

    Args:
        wheel_joints: names of the (left, right) wheel joints; the left wheel
            is the one on the root's +y side.
        wheel_radius: R [m]; if None, the radius of a cylinder in the left
            wheel link's collision or visual geometry.
        track_width: L [m]; if None, the distance between the wheel centres.

    Raises:
        ValueError: a wheel joint is missing or not continuous/revolute, the
            wheels do not hang from the root link, are not on one axle along the
            root's y axis centred over the root origin, or the radius and the
            axle height disagree.
    """
    ids = []
    for name in wheel_joints:
        if not isinstance(name, str):
            raise TypeError(f"wheel_joints must be two joint names, got {wheel_joints!r}")
        if not model.existJointName(name):
            raise ValueError(f"{urdf_path}: has no wheel joint {name!r} (wheel_joints={wheel_joints!r})")
        joint_id = model.getJointId(name)
        if urdf.joint_map[name].type not in ("continuous", "revolute"):
            raise ValueError(f"{urdf_path}: wheel joint {name!r} must be continuous or revolute, "
                             f"it is {urdf.joint_map[name].type}")
        if model.parents[joint_id] != 1:
            raise ValueError(f"{urdf_path}: wheel joint {name!r} must hang from the root link "
                             f"through fixed joints only, but its parent is joint {model.names[model.parents[joint_id]]!r}")
        ids.append(joint_id)

    centres, signs, axes = [], [], []
    for name, joint_id in zip(wheel_joints, ids):
        placement = model.jointPlacements[joint_id]
        axes.append(_joint_axis(urdf, name))
        axis = placement.rotation @ axes[-1]
        if abs(abs(axis[1]) - 1.0) > 1e-9:
            raise ValueError(f"{urdf_path}: wheel joint {name!r} must turn about the root link's y axis "
                             f"(the axle), but its axis in the root frame is {np.round(axis, 9).tolist()}")
        centres.append(placement.translation.copy())
        signs.append(math.copysign(1.0, axis[1]))
    left, right = centres
    if abs(left[0]) > _TOLERANCE or abs(right[0]) > _TOLERANCE or abs(left[2] - right[2]) > _TOLERANCE \
            or abs(left[1] + right[1]) > _TOLERANCE:
        raise ValueError(f"{urdf_path}: wheels must share one axle along the root's y axis, centred above the "
                         f"root origin; wheel centres in the root frame are {left.tolist()} and {right.tolist()}")
    if left[1] <= 0.0:
        raise ValueError(f"{urdf_path}: the left wheel {wheel_joints[0]!r} must be on the root's +y side, "
                         f"its centre is at y = {left[1]}")
    height = float(left[2])
    if wheel_radius is None:
        wheel_radius = _cylinder_radius(urdf, model.names[ids[0]], urdf_path)
    if abs(wheel_radius - height) > 1e-6:
        raise ValueError(f"{urdf_path}: wheel radius {wheel_radius} m does not match the axle height "
                         f"{height} m above the root link (which must lie on the ground)")
    if track_width is None:
        track_width = float(left[1] - right[1])
    return WheelGeometry(ids[0], ids[1], axes[0], axes[1], signs[0], signs[1], float(wheel_radius),
                         float(track_width))


def _joint_axis(urdf: yourdfpy.URDF, joint_name: str) -> np.ndarray:
    axis = urdf.joint_map[joint_name].axis
    axis = np.array([1.0, 0.0, 0.0]) if axis is None else np.asarray(axis, dtype=float)
    return axis / np.linalg.norm(axis)


def _cylinder_radius(urdf: yourdfpy.URDF, joint_name: str, urdf_path) -> float:
    link = urdf.link_map[urdf.joint_map[joint_name].child]
    for shape in list(link.collisions) + list(link.visuals):
        if shape.geometry is not None and shape.geometry.cylinder is not None:
            return float(shape.geometry.cylinder.radius)
    raise ValueError(f"{urdf_path}: wheel link {link.name!r} has no cylinder geometry to read the radius "
                     "from; pass wheel_radius")
