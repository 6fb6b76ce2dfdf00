"""Third-party robots for the tests, loaded from their installed packages (never copied here).

Each entry: the URDF inside its package, the wheel joints, and the joints to lock.
"""

from __future__ import annotations

import importlib.metadata
import importlib.resources
from dataclasses import dataclass
from pathlib import Path

import pytest

from krang_dyn.legged.robots import example_robot_data

CASTERS = tuple(f"caster_{end}_{side}_{k}_joint" for end in ("front", "back") for side in ("left", "right")
                for k in (1, 2))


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
    "tiago": ThirdPartyRobot("tiago", "example-robot-data", "tiago_description/robots/tiago.urdf",
                             ("wheel_left_joint", "wheel_right_joint")),
    "tiago_no_hand": ThirdPartyRobot("tiago_no_hand", "example-robot-data",
                                     "tiago_description/robots/tiago_no_hand.urdf",
                                     ("wheel_left_joint", "wheel_right_joint")),
    "tiago_dual": ThirdPartyRobot("tiago_dual", "example-robot-data", "tiago_description/robots/tiago_dual.urdf",
                                  ("wheel_left_joint", "wheel_right_joint"),
                                  ("suspension_left_joint", "suspension_right_joint", *CASTERS)),
    "stretch": ThirdPartyRobot("stretch", "stretch_urdf",
                               "SE3/stretch_description_SE3_eoa_wrist_dw3_tool_sg3.urdf",
                               ("joint_left_wheel", "joint_right_wheel")),
}


def robot_path(name: str) -> Path:
    """The installed URDF of ``name``; skips the test where the package is missing,
    except in CI (``KRANG_REQUIRE_ROBOTS=1``), where a missing robot fails."""
    import os
    entry = ROBOTS[name]
    try:
        path = entry.path
    except (importlib.metadata.PackageNotFoundError, ModuleNotFoundError):
        path = None
    if path is None or not path.is_file():
        if os.environ.get("KRANG_REQUIRE_ROBOTS"):
            raise FileNotFoundError(f"{entry.package} does not provide {entry.relative_path}")
        pytest.skip(f"{entry.package} is not installed")
    return path
