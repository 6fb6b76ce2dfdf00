"""Forward kinematics in the speeds ``u``: frame placements, velocities, ``Jdot u``, centre of mass.

Every quantity is Pinocchio's on the full model at ``v = S(q) u``.  With
``vdot = S udot + Sdot u`` the acceleration of a frame is

    a = J(q) udot + Jdot(q, u) u,    J = J_full S,    Jdot u = Jdot_full v + J_full Sdot u,

so on a two-wheeled base, where ``S`` is constant, the drift ``Jdot u`` is the
full model's frame acceleration at ``v = S u`` and ``vdot = 0``.

Conventions: positions in the world frame [m]; velocities and accelerations
of a frame's origin in world-aligned axes (Pinocchio's ``LOCAL_WORLD_ALIGNED``),
as ``(linear [m/s or m/s^2]; angular [rad/s or rad/s^2])``, shape ``(6,)``,
the same rows as :meth:`~krang_dyn.model.robot.WheeledRobot.frame_jacobian`.
The linear part of the acceleration is the classical one (``d^2 p / dt^2`` of
the frame origin), so ``d/dt (J u) = J udot + Jdot u`` holds row by row.

The functions evaluate on ``robot.core.data``, the calling thread's own
``pinocchio.Data``, so that, like the robot's methods, they may run in several
threads at once.
The robot's methods of the same names (:meth:`~krang_dyn.model.robot.WheeledRobot.frame_placement`, ...)
call these.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import pinocchio as pin

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError


class _Core(Protocol):
    """What these functions use of :mod:`krang_dyn.model.core`'s cores."""

    @property
    def data(self) -> pin.Data:
        """This thread's ``pinocchio.Data`` of the full model."""
        ...

    def velocity(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``v = S(q) u``, shape ``(nv,)``."""
        ...

    def speed_map(self, q: np.ndarray) -> np.ndarray:
        """``S(q)``, shape ``(nv, n_speeds)``."""
        ...

    def velocity_drift(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``Sdot u``, shape ``(nv,)``."""
        ...


class _Robot(Protocol):
    """What these functions use of :class:`krang_dyn.model.robot.WheeledRobot`.

    The robot calls them from its methods of the same names, so this module cannot import it.
    """

    model: pin.Model
    end_effector_frames: dict[str, str]

    @property
    def core(self) -> _Core:
        """The robot's evaluation core (its per-thread ``data``)."""
        ...

    @property
    def n_speeds(self) -> int:
        """Number of speeds."""
        ...

    def check_configuration(self, q: np.ndarray, name: str = "q") -> np.ndarray:
        """``q`` if valid, else raise."""
        ...


_WORLD_ALIGNED = pin.LOCAL_WORLD_ALIGNED


def frame_id(robot: _Robot, frame: str) -> int:
    """Pinocchio id of a frame of ``robot.model``; an end-effector side (``"left"``) names its frame.

    Raises:
        InvalidInputError: no such frame.
    """
    name = robot.end_effector_frames.get(frame, frame) if isinstance(frame, str) else frame
    if not isinstance(name, str) or not robot.model.existFrame(name):
        raise InvalidInputError(
            "frame",
            f"a frame name of the model or an end-effector side {sorted(robot.end_effector_frames)}",
            repr(frame),
        )
    return robot.model.getFrameId(name)


def frame_placement(robot: _Robot, q: np.ndarray, frame: str) -> pin.SE3:
    """Placement of ``frame`` in the world, a ``pinocchio.SE3`` (rotation: frame axes in world axes)."""
    q = robot.check_configuration(q)
    index = frame_id(robot, frame)
    data = robot.core.data
    pin.forwardKinematics(robot.model, data, q)
    return pin.updateFramePlacement(robot.model, data, index).copy()


def frame_velocity(robot: _Robot, q: np.ndarray, u: np.ndarray, frame: str) -> np.ndarray:
    """Velocity of ``frame``'s origin, ``J(q) u``, shape ``(6,)``, world-aligned axes (linear; angular)."""
    q = robot.check_configuration(q)
    v = robot.core.velocity(q, checks.vector(u, robot.n_speeds, "u"))
    index = frame_id(robot, frame)
    data = robot.core.data
    pin.forwardKinematics(robot.model, data, q, v)
    return pin.getFrameVelocity(robot.model, data, index, _WORLD_ALIGNED).vector.copy()


def frame_acceleration_drift(robot: _Robot, q: np.ndarray, u: np.ndarray, frame: str) -> np.ndarray:
    """``Jdot(q, u) u``, shape ``(6,)``: the frame origin's acceleration when ``udot = 0``.

    World-aligned axes: classical linear acceleration [m/s^2], then angular [rad/s^2].
    """
    q = robot.check_configuration(q)
    u = checks.vector(u, robot.n_speeds, "u")
    v = robot.core.velocity(q, u)
    index = frame_id(robot, frame)
    data = robot.core.data
    pin.forwardKinematics(robot.model, data, q, v, robot.core.velocity_drift(q, u))
    return pin.getFrameClassicalAcceleration(robot.model, data, index, _WORLD_ALIGNED).vector.copy()


def center_of_mass(robot: _Robot, q: np.ndarray) -> np.ndarray:
    """Centre of mass of the whole robot, world frame, shape ``(3,)`` [m]."""
    q = robot.check_configuration(q)
    return pin.centerOfMass(robot.model, robot.core.data, q).copy()


def com_jacobian(robot: _Robot, q: np.ndarray) -> np.ndarray:
    """Jacobian of the centre of mass, shape ``(3, n_speeds)``, world axes: the CoM velocity is ``J u`` [m/s]."""
    q = robot.check_configuration(q)
    return pin.jacobianCenterOfMass(robot.model, robot.core.data, q) @ robot.core.speed_map(q)
