"""Robots of several sizes for the cost-against-size benchmark.

Krang, and synthetic wheeled trees written as URDFs into a temporary folder and
loaded through :func:`krang_dyn.load_robot` like any user's robot: two wheels
on an axle, a body on a pitch joint (the motor mount), then a torso carrying
two arms of ``links`` revolute joints each, axes cycling through x, y, z.
"""

from __future__ import annotations

import functools
import tempfile
from pathlib import Path

import krang
import krang_dyn
from tests.third_party import ROBOTS

WHEEL_RADIUS = 0.25
WHEEL_JOINTS = ("wheel_left_joint", "wheel_right_joint")
CHAIN_LINKS = (3, 12, 30)
"""Links per arm of the synthetic trees (speeds: 2 + 1 + 1 + 2 * links)."""

ROBOT_NAMES = ("chain3", "krang", "chain12", "chain30")
"""The robots of :func:`robots`, smallest first."""

_AXES = ("1 0 0", "0 1 0", "0 0 1")


def _inertial(mass: float, size: float) -> str:
    moment = mass * size**2 / 6.0
    return (
        f'<inertial><origin xyz="0 0 {size / 2}"/><mass value="{mass}"/>'
        f'<inertia ixx="{moment}" ixy="0" ixz="0" iyy="{moment * 1.1}" iyz="0" izz="{moment * 0.9}"/></inertial>'
    )


def chain_urdf(links: int) -> str:
    """URDF text of the synthetic tree with two arms of ``links`` links."""
    r = WHEEL_RADIUS
    parts = [
        '<?xml version="1.0"?>',
        f'<robot name="chain{links}">',
        '<link name="base_footprint"/>',
        '<link name="axle"/>',
        f'<joint name="axle_joint" type="fixed"><parent link="base_footprint"/><child link="axle"/>'
        f'<origin xyz="0 0 {r}"/></joint>',
    ]
    for side, y in (("left", 0.3), ("right", -0.3)):
        parts += [
            f'<link name="wheel_{side}"><inertial><mass value="4"/>'
            f'<inertia ixx="0.07" ixy="0" ixz="0" iyy="0.12" iyz="0" izz="0.07"/></inertial>'
            f'<visual><origin rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="{r}" length="0.08"/>'
            f"</geometry></visual></link>",
            f'<joint name="wheel_{side}_joint" type="continuous"><parent link="axle"/>'
            f'<child link="wheel_{side}"/><origin xyz="0 {y} 0"/><axis xyz="0 1 0"/></joint>',
        ]
    parts += [
        f'<link name="body">{_inertial(30.0, 0.5)}</link>',
        '<joint name="base_joint" type="continuous"><parent link="axle"/><child link="body"/>'
        '<axis xyz="0 1 0"/></joint>',
        f'<link name="torso">{_inertial(10.0, 0.4)}</link>',
        '<joint name="waist_joint" type="revolute"><parent link="body"/><child link="torso"/>'
        '<origin xyz="0 0 0.5"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="100" velocity="5"/>'
        "</joint>",
    ]
    for side, y in (("left", 0.2), ("right", -0.2)):
        parent = "torso"
        for k in range(links):
            name = f"{side}_link{k}"
            origin = f"0 {y} 0.4" if k == 0 else "0 0 0.15"
            parts += [
                f'<link name="{name}">{_inertial(1.0, 0.15)}</link>',
                f'<joint name="{side}_joint{k}" type="revolute"><parent link="{parent}"/><child link="{name}"/>'
                f'<origin xyz="{origin}"/><axis xyz="{_AXES[k % 3]}"/>'
                '<limit lower="-3" upper="3" effort="50" velocity="5"/></joint>',
            ]
            parent = name
    parts.append("</robot>")
    return "\n".join(parts)


@functools.cache
def robots() -> dict[str, krang_dyn.WheeledRobot]:
    """``{name: robot}``: :data:`ROBOT_NAMES` (Krang and the synthetic trees, smallest first),
    then TIAGo without its hand (example-robot-data; it takes the projection path)."""
    folder = Path(tempfile.mkdtemp(prefix="krang-bench-"))
    result = {"krang": krang.load()}
    for links in CHAIN_LINKS:
        path = folder / f"chain{links}.urdf"
        path.write_text(chain_urdf(links))
        result[f"chain{links}"] = krang_dyn.load_robot(
            path, WHEEL_JOINTS, end_effector_frames={"left": f"left_link{links - 1}", "right": f"right_link{links - 1}"}
        )
    tiago = ROBOTS["tiago_no_hand"]
    result["tiago_no_hand"] = krang_dyn.load_robot(tiago.path, tiago.wheel_joints, locked_joints=tiago.locked_joints)
    return {name: result[name] for name in (*ROBOT_NAMES, "tiago_no_hand")}


def bodies(robot: krang_dyn.WheeledRobot) -> int:
    """Number of moving bodies of the full model (joints other than the universe)."""
    return robot.model.njoints - 1
