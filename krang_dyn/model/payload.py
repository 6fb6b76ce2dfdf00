"""A payload held rigidly by a frame: the same robot with the payload's inertia added to one body.

The payload's inertia is added to the body of the frame's parent joint in a copy
of the Pinocchio model, and the derived models (the speed model of
:mod:`krang_dyn.model.quasi_velocity`) are rebuilt from it; the original robot is
left as it was, so a plant that carries the load and a controller that does
not can be simulated together.
"""

from __future__ import annotations

import copy
from typing import Any, Protocol, TypeVar

import numpy as np
import pinocchio as pin

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError
from krang_dyn.model.urdf import INERTIA_TOLERANCE, inertia_fault


class _Robot(Protocol):
    """What is used of :class:`krang_dyn.model.robot.WheeledRobot`.

    Its ``with_payload`` calls this module, so this module cannot import it.
    """

    model: pin.Model
    base: Any
    end_effector_frames: dict[str, str]

    def rebuild(self) -> None:
        """Rebuild the derived models after editing ``model``."""
        ...


Robot = TypeVar("Robot", bound=_Robot)


def with_payload(
    robot: Robot, frame: str, mass: float, com: np.ndarray | None = None, inertia: np.ndarray | None = None
) -> Robot:
    """A new robot carrying a rigid payload held by ``frame``.

    Args:
        frame: a model frame (or an end-effector side, e.g. ``"left"``) that holds the payload.
        mass: [kg], > 0.
        com: the payload's centre of mass in ``frame``'s axes and origin, shape ``(3,)`` [m] (default: the origin).
        inertia: its rotational inertia about its centre of mass, in ``frame``'s axes,
            shape ``(3, 3)`` [kg m^2], symmetric positive semi-definite (default: a point mass).

    Returns:
        A :class:`~krang_dyn.model.robot.WheeledRobot` with its own model and data.

    Raises:
        InvalidInputError: a bad argument, e.g. an ``inertia`` the URDF loader would refuse for a link.
        URDFError: the loaded body fails the loader's checks (:meth:`rebuild` runs them).
    """
    name = robot.end_effector_frames.get(frame, frame) if isinstance(frame, str) else frame
    if not isinstance(name, str) or not robot.model.existFrame(name):
        raise InvalidInputError("frame", "a frame name of the model or an end-effector side", repr(frame))
    mass = checks.positive(mass, "mass")
    com = np.zeros(3) if com is None else checks.vector(com, 3, "com")
    inertia = np.zeros((3, 3)) if inertia is None else checks.matrix(inertia, (3, 3), "inertia")
    # the URDF loader's test of a link's inertia, to its tolerance relative to this inertia's own size
    fault = inertia_fault(inertia, INERTIA_TOLERANCE * float(np.trace(np.abs(inertia))))
    if fault is not None:
        raise InvalidInputError(
            "inertia",
            "the rotational inertia of a rigid body (symmetric, principal moments >= 0 and I1 + I2 >= I3)",
            fault[1],
            detail=fault[0],
        )
    model = pin.Model(robot.model)
    held = model.frames[model.getFrameId(name)]
    model.inertias[held.parentJoint] = model.inertias[held.parentJoint] + held.placement.act(
        pin.Inertia(mass, com, inertia)
    )
    loaded = copy.copy(robot)
    loaded.base = copy.copy(robot.base)
    loaded.base.model = loaded.model = model
    loaded.end_effector_frames = dict(robot.end_effector_frames)
    loaded.rebuild()
    return loaded
