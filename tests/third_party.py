"""Third-party robots for the tests, loaded from their installed packages (never copied here).

Each entry: the URDF inside its package, the wheel joints, and the joints to lock.
"""

from __future__ import annotations

import importlib.metadata
import importlib.resources
from dataclasses import dataclass
from pathlib import Path

import pytest

import krang_dyn

EXAMPLE_ROBOT_DATA = "cmeel.prefix/share/example-robot-data/robots"
"""Where ``example-robot-data`` installs its robots, inside its distribution."""


def example_robot_data(relative_path: str) -> Path:
    """Path of a file in the installed ``example-robot-data``'s robots folder (it may not exist).

    Raises:
        importlib.metadata.PackageNotFoundError: the package is not installed.
    """
    distribution = importlib.metadata.distribution("example-robot-data")
    return Path(str(distribution.locate_file(f"{EXAMPLE_ROBOT_DATA}/{relative_path}")))


CASTERS = tuple(
    f"caster_{end}_{side}_{k}_joint" for end in ("front", "back") for side in ("left", "right") for k in (1, 2)
)


@dataclass(frozen=True)
class ThirdPartyRobot:
    name: str
    package: str  # the distribution that ships it
    relative_path: str
    wheel_joints: tuple[str, str]
    locked_joints: tuple[str, ...] = ()

    @property
    def path(self) -> Path:
        if self.package == "example-robot-data":
            return example_robot_data(self.relative_path)
        return Path(str(importlib.resources.files(self.package))) / self.relative_path


ROBOTS = {
    "tiago": ThirdPartyRobot(
        "tiago", "example-robot-data", "tiago_description/robots/tiago.urdf", ("wheel_left_joint", "wheel_right_joint")
    ),
    "tiago_no_hand": ThirdPartyRobot(
        "tiago_no_hand",
        "example-robot-data",
        "tiago_description/robots/tiago_no_hand.urdf",
        ("wheel_left_joint", "wheel_right_joint"),
    ),
    "tiago_dual": ThirdPartyRobot(
        "tiago_dual",
        "example-robot-data",
        "tiago_description/robots/tiago_dual.urdf",
        ("wheel_left_joint", "wheel_right_joint"),
        ("suspension_left_joint", "suspension_right_joint", *CASTERS),
    ),
    "stretch": ThirdPartyRobot(
        "stretch",
        "stretch_urdf",
        "SE3/stretch_description_SE3_eoa_wrist_dw3_tool_sg3.urdf",
        ("joint_left_wheel", "joint_right_wheel"),
    ),
}


def _installed(package: str, locate) -> Path:
    """The file ``locate()`` finds in ``package``; skips the test where it is missing,
    except in CI (``KRANG_REQUIRE_ROBOTS=1``), where a missing robot fails."""
    import os

    try:
        path = locate()
    except (importlib.metadata.PackageNotFoundError, ModuleNotFoundError):
        path = None
    if path is None or not path.is_file():
        if os.environ.get("KRANG_REQUIRE_ROBOTS"):
            raise FileNotFoundError(f"{package} is not installed or lacks the robot")
        pytest.skip(f"{package} is not installed")
    return path


def robot_path(name: str) -> Path:
    """The installed URDF of ``name`` (skips the test where its package is missing, but in CI)."""
    entry = ROBOTS[name]
    return _installed(entry.package, lambda: entry.path)


# -- wheel-legged robots -----------------------------------------------------------------

UPKIE_WHEELS = ("left_wheel", "right_wheel")
UPKIE_CROUCH = {"left_hip": 0.6, "left_knee": -1.2, "right_hip": -0.6, "right_knee": 1.2}
"""A mirror-symmetric crouch [rad]: the right leg's joint axes are mirrored, so its angles flip sign."""

CENTAURO_WHEELS = tuple(f"j_wheel_{k}" for k in range(1, 5))
_SIGNS = (-1, 1, 1, -1)
CENTAURO_HOME = {
    # example-robot-data's SRDF state "homing_nominal" for the legs; ankle yaw = -hip yaw: wheels straight.
    **{f"hip_yaw_{k}": s * 0.746874 for k, s in zip(range(1, 5), _SIGNS, strict=True)},
    **{f"hip_pitch_{k}": s * 1.25409 for k, s in zip(range(1, 5), _SIGNS, strict=True)},
    **{f"knee_pitch_{k}": s * 1.55576 for k, s in zip(range(1, 5), _SIGNS, strict=True)},
    **{f"ankle_pitch_{k}": s * 0.301666 for k, s in zip(range(1, 5), _SIGNS, strict=True)},
    **{f"ankle_yaw_{k}": -s * 0.746874 for k, s in zip(range(1, 5), _SIGNS, strict=True)},
    # arms folded as in the same state
    "j_arm1_1": 0.520149,
    "j_arm1_2": 0.320865,
    "j_arm1_3": 0.274669,
    "j_arm1_4": -2.23604,
    "j_arm1_5": 0.0500815,
    "j_arm1_6": -0.781461,
    "j_arm2_1": 0.520149,
    "j_arm2_2": -0.320865,
    "j_arm2_3": -0.274669,
    "j_arm2_4": -2.23604,
    "j_arm2_5": -0.0500815,
    "j_arm2_6": -0.781461,
}
CENTAURO_UPPER_BODY = (
    "torso_yaw",
    "velodyne_joint",
    "d435_head_joint",
    *(f"j_arm{a}_{k}" for a in (1, 2) for k in range(1, 7)),
)


def upkie_urdf() -> Path:
    """Upkie's URDF in the installed ``upkie-description``."""

    def locate() -> Path:
        import upkie_description

        return Path(upkie_description.URDF_PATH)

    return _installed("upkie-description", locate)


def centauro_urdf() -> Path:
    """Centauro's URDF in the installed ``example-robot-data``."""
    return _installed("example-robot-data", lambda: example_robot_data("centauro_description/urdf/centauro.urdf"))


def load_upkie():
    """Upkie on its two wheels, free-flying root, reference stance :data:`UPKIE_CROUCH`."""
    return krang_dyn.load_robot(upkie_urdf(), UPKIE_WHEELS, root="free_flyer", stance=UPKIE_CROUCH)


def load_centauro(lock_legs: bool = True):
    """Centauro on its four wheels, upper body and steering locked at :data:`CENTAURO_HOME`.

    Steering: hip and ankle yaw.  With ``lock_legs`` also the leg pitch joints (a rigid
    four-wheeled cart with one speed, forward).
    """
    locked = {name: CENTAURO_HOME.get(name, 0.0) for name in CENTAURO_UPPER_BODY}
    for k in range(1, 5):
        names = [f"hip_yaw_{k}", f"ankle_yaw_{k}"]
        if lock_legs:
            names += [f"hip_pitch_{k}", f"knee_pitch_{k}", f"ankle_pitch_{k}"]
        locked.update({name: CENTAURO_HOME[name] for name in names})
    stance = (
        {}
        if lock_legs
        else {
            name: CENTAURO_HOME[name]
            for k in range(1, 5)
            for name in (f"hip_pitch_{k}", f"knee_pitch_{k}", f"ankle_pitch_{k}")
        }
    )
    return krang_dyn.load_robot(
        centauro_urdf(), CENTAURO_WHEELS, root="free_flyer", locked_joints=locked, stance=stance
    )
