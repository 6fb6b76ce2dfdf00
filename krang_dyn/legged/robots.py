"""Upkie and Centauro, loaded from their installed description packages.

Nothing is copied: the URDFs come from ``upkie-description`` (PyPI) and
``example-robot-data`` (its share folder in the cmeel prefix); this module
only names the wheel joints, the locked joints and the postures.
"""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

from krang_dyn.errors import URDFError
from krang_dyn.model.loader import load_robot
from krang_dyn.model.robot import WheeledRobot

UPKIE_WHEELS = ("left_wheel", "right_wheel")
UPKIE_CROUCH = {"left_hip": 0.6, "left_knee": -1.2, "right_hip": -0.6, "right_knee": 1.2}
"""A mirror-symmetric crouch [rad]: the right leg's joint axes are mirrored, so its angles flip sign."""

CENTAURO_WHEELS = tuple(f"j_wheel_{k}" for k in range(1, 5))
CENTAURO_HOME = {
    # example-robot-data's SRDF state "homing_nominal" for the legs; ankle yaw = -hip yaw: wheels straight.
    **{f"hip_yaw_{k}": s * 0.746874 for k, s in zip(range(1, 5), (-1, 1, 1, -1), strict=True)},
    **{f"hip_pitch_{k}": s * 1.25409 for k, s in zip(range(1, 5), (-1, 1, 1, -1), strict=True)},
    **{f"knee_pitch_{k}": s * 1.55576 for k, s in zip(range(1, 5), (-1, 1, 1, -1), strict=True)},
    **{f"ankle_pitch_{k}": s * 0.301666 for k, s in zip(range(1, 5), (-1, 1, 1, -1), strict=True)},
    **{f"ankle_yaw_{k}": -s * 0.746874 for k, s in zip(range(1, 5), (-1, 1, 1, -1), strict=True)},
    # arms folded as in the same state
    "j_arm1_1": 0.520149, "j_arm1_2": 0.320865, "j_arm1_3": 0.274669, "j_arm1_4": -2.23604,
    "j_arm1_5": 0.0500815, "j_arm1_6": -0.781461,
    "j_arm2_1": 0.520149, "j_arm2_2": -0.320865, "j_arm2_3": -0.274669, "j_arm2_4": -2.23604,
    "j_arm2_5": -0.0500815, "j_arm2_6": -0.781461,
}
CENTAURO_UPPER_BODY = ("torso_yaw", "velodyne_joint", "d435_head_joint",
                       *(f"j_arm{a}_{k}" for a in (1, 2) for k in range(1, 7)))


def upkie_urdf() -> Path:
    """Path of Upkie's URDF in the installed ``upkie_description`` package."""
    import upkie_description

    return Path(upkie_description.URDF_PATH)


EXAMPLE_ROBOT_DATA = "cmeel.prefix/share/example-robot-data/robots"
"""Where ``example-robot-data`` installs its robots, inside its distribution."""


def example_robot_data(relative_path: str) -> Path:
    """Path of a file in the installed ``example-robot-data``'s robots folder.

    ``relative_path`` is e.g. ``"tiago_description/robots/tiago.urdf"``; the file may not exist.

    Raises:
        importlib.metadata.PackageNotFoundError: the package is not installed.
    """
    distribution = importlib.metadata.distribution("example-robot-data")
    return Path(str(distribution.locate_file(f"{EXAMPLE_ROBOT_DATA}/{relative_path}")))


def centauro_urdf() -> Path:
    """Path of Centauro's URDF in the installed ``example-robot-data`` package.

    Raises:
        URDFError: the package is not installed or has no Centauro URDF.
    """
    try:
        path = example_robot_data("centauro_description/urdf/centauro.urdf")
    except importlib.metadata.PackageNotFoundError:
        raise URDFError("", "example-robot-data is not installed (pip install example-robot-data)") from None
    if not path.is_file():
        raise URDFError(str(path), "example-robot-data has no Centauro URDF here")
    return path


def load_upkie() -> WheeledRobot:
    """Upkie on its two wheels, free-flying root, reference stance :data:`UPKIE_CROUCH` (7 speeds there)."""
    return load_robot(upkie_urdf(), UPKIE_WHEELS, root="free_flyer", stance=UPKIE_CROUCH)


def load_centauro(lock_legs: bool = True) -> WheeledRobot:
    """Centauro on its four wheels, upper body and steering locked at :data:`CENTAURO_HOME`.

    Steering: hip and ankle yaw. With ``lock_legs`` also the leg pitch joints (a rigid
    four-wheeled cart with one speed, forward).
    """
    locked = {name: CENTAURO_HOME.get(name, 0.0) for name in CENTAURO_UPPER_BODY}
    for k in range(1, 5):
        names = [f"hip_yaw_{k}", f"ankle_yaw_{k}"]
        if lock_legs:
            names += [f"hip_pitch_{k}", f"knee_pitch_{k}", f"ankle_pitch_{k}"]
        locked.update({name: CENTAURO_HOME[name] for name in names})
    stance = {} if lock_legs else {name: CENTAURO_HOME[name] for k in range(1, 5)
                                   for name in (f"hip_pitch_{k}", f"knee_pitch_{k}", f"ankle_pitch_{k}")}
    return load_robot(centauro_urdf(), CENTAURO_WHEELS, root="free_flyer", locked_joints=locked, stance=stance)
