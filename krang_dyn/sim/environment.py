"""Things in the world that push on the robot: elements ``simulate(..., environment=[...])`` evaluates.

An element has ``wrenches(robot, t, q, u) -> {frame name: (6,) wrench}``: the
(force [N]; torque [N m]) applied *on* the robot at the frame's origin, in
world-aligned axes, at time ``t`` [s] and state ``(q, u)``.  The simulator
evaluates every element at every integrator stage and adds the wrenches to the
external ones.  A payload held by a hand is not an element but a change of the
robot itself: :meth:`~krang_dyn.model.robot.WheeledRobot.with_payload`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Protocol

import numpy as np
import numpy.typing as npt

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError
from krang_dyn.model.robot import WheeledRobot

__all__ = ["EnvironmentElement", "Wall"]


class EnvironmentElement(Protocol):
    """The interface ``simulate`` expects of an environment element."""

    def wrenches(self, robot: WheeledRobot, t: float, q: np.ndarray, u: np.ndarray) -> Mapping[str, np.ndarray]:
        """Frame name -> (6,) wrench on the robot (force [N]; torque [N m]) at its origin, world-aligned."""
        ...


class Wall:
    """A frictionless plane that pushes back on the listed frames when they go into it.

    The wall is the half-space ``(p - point) . normal < 0``; a frame origin ``p``
    at depth ``d = (point - p) . normal > 0`` with speed ``v`` receives the force
    ``max(0, stiffness d - damping (v . normal)) normal`` (a spring-damper that
    only pushes), and no torque.

    Args:
        point: a point of the wall's surface, world, shape ``(3,)`` [m].
        normal: the surface normal pointing out of the wall (toward the robot), shape ``(3,)``; normalized.
        stiffness: [N/m], > 0.  damping: [N s/m], >= 0.
        frames: model frame names (or end-effector sides) that can touch it (default: every end effector).
    """

    def __init__(
        self,
        point: npt.ArrayLike,
        normal: npt.ArrayLike,
        stiffness: float,
        damping: float,
        frames: Sequence[str] | None = None,
    ) -> None:
        self.point = checks.vector(point, 3, "point").copy()
        normal = checks.vector(normal, 3, "normal")
        length = float(np.linalg.norm(normal))
        if length < 1e-12:
            raise InvalidInputError("normal", "a nonzero vector", normal.tolist())
        self.normal = normal / length
        self.stiffness = checks.positive(stiffness, "stiffness")
        self.damping = checks.real(damping, "damping")
        if self.damping < 0:
            raise InvalidInputError("damping", "a number >= 0", self.damping)
        if frames is not None and (isinstance(frames, str) or not all(isinstance(f, str) for f in frames)):
            raise InvalidInputError("frames", "a sequence of frame names", repr(frames))
        self.frames = None if frames is None else tuple(frames)

    def depth(self, robot: WheeledRobot, q: np.ndarray, frame: str) -> float:
        """How far ``frame``'s origin is inside the wall [m] (negative: outside)."""
        return float((self.point - robot.frame_placement(q, frame).translation) @ self.normal)

    def wrenches(self, robot: WheeledRobot, t: float, q: np.ndarray, u: np.ndarray) -> dict[str, np.ndarray]:
        """``{frame: (6,) wrench}`` on each listed frame inside the wall (frames outside are left out)."""
        frames = self.frames if self.frames is not None else tuple(robot.end_effector_frames.values())
        result = {}
        for frame in frames:
            name = robot.end_effector_frames.get(frame, frame)
            depth = self.depth(robot, q, name)
            if depth <= 0.0:
                continue
            speed = float(robot.frame_velocity(q, u, name)[:3] @ self.normal)
            push = max(0.0, self.stiffness * depth - self.damping * speed)
            if push > 0.0:
                result[name] = np.concatenate((push * self.normal, np.zeros(3)))
        return result
