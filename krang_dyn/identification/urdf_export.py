"""A URDF carrying a robot's identified bodies.

Pinocchio lumps every link a joint carries (its child link and the links fixed or locked to
it) into one body, ``model.inertias[j]``, and only that sum is identified.  The URDF written
here is the robot's own (``robot.urdf_path``) with, for each joint whose body has mass, the
whole body put on the joint's child link (expressed in that link's frame) and the inertial
elements of the other links it lumps removed; loading it with the same wheels and locked
joints gives back the identified bodies.  Geometry, joints and limits are untouched.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pinocchio as pin
import yourdfpy

from krang_dyn.errors import InvalidInputError
from krang_dyn.files import atomic_write
from krang_dyn.model.robot import WheeledRobot


def write_urdf(robot: WheeledRobot, path: str | os.PathLike) -> Path:
    """Write ``robot``'s URDF with its bodies (``robot.model.inertias``) to ``path``; returns it.

    Raises:
        InvalidInputError: ``robot`` has no URDF file to start from, or a massive body none of
            whose links is in it.
    """
    source = Path(robot.urdf_path) if robot.urdf_path else None
    if source is None or not source.is_file():
        raise InvalidInputError("robot", "a robot loaded from a URDF file", repr(robot.urdf_path))
    urdf = yourdfpy.URDF.load(str(source), load_meshes=False, build_scene_graph=False, load_collision_meshes=False)
    model = robot.model
    for j in range(1, model.njoints):
        body = model.inertias[j]
        links = [
            frame
            for frame in model.frames
            if frame.type == pin.FrameType.BODY and frame.parentJoint == j and frame.name in urdf.link_map
        ]
        if not links:
            if body.mass > 0:
                raise InvalidInputError("robot", f"a URDF link for the body of joint {model.names[j]!r}", "none")
            continue
        primary = next((frame for frame in links if frame.placement.isIdentity()), links[0])
        for frame in links:
            urdf.link_map[frame.name].inertial = None
        if body.mass <= 0:
            continue
        local = primary.placement.actInv(body)  # the body in the link's frame
        origin = np.eye(4)
        origin[:3, 3] = local.lever
        urdf.link_map[primary.name].inertial = yourdfpy.Inertial(
            origin=origin, mass=float(local.mass), inertia=np.asarray(local.inertia).copy()
        )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = urdf.write_xml_string()
    with atomic_write(path, "w", encoding="utf-8") as stream:
        stream.write(text if isinstance(text, str) else text.decode())
    return path
