r"""The robot's inertial parameters as one vector ``pi``, in Pinocchio's order, and a robot carrying new ones.

Each body (the links a joint carries, lumped: ``model.inertias[j]``) has ten parameters,
``pinocchio.Inertia.toDynamicParameters``'s

    (m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz),

mass [kg], first mass moment [kg m] and the rotational inertia about the *joint frame's
origin* [kg m^2], in the joint frame's axes.  ``pi`` stacks them for the joints
``1 ... njoints - 1`` (the root, the wheels and the tree), so that the regressor of
:meth:`~krang_dyn.model.robot.WheeledRobot.regressor` gives ``A udot + C u + Q = Y pi``.
"""

from __future__ import annotations

import copy
from typing import Any, Protocol, TypeVar

import numpy as np
import pinocchio as pin

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError

PARAMETER_NAMES = ("m", "mc_x", "mc_y", "mc_z", "I_xx", "I_xy", "I_yy", "I_xz", "I_yz", "I_zz")
"""The ten parameters of one body, Pinocchio's order (``Inertia.toDynamicParameters``)."""


class _Robot(Protocol):
    model: pin.Model
    base: Any

    def rebuild(self) -> None:
        """Rebuild the derived models after editing ``model``."""
        ...


Robot = TypeVar("Robot", bound=_Robot)


def dynamic_parameters(model: pin.Model) -> np.ndarray:
    """``pi``, shape ``(10 (njoints - 1),)``: every body's ten parameters, joint order."""
    return np.concatenate([model.inertias[j].toDynamicParameters() for j in range(1, model.njoints)])


def parameter_names(model: pin.Model) -> tuple[str, ...]:
    """A name per entry of ``pi``: ``"<joint>.<parameter>"`` (e.g. ``"torso_joint.mc_x"``)."""
    return tuple(f"{model.names[j]}.{name}" for j in range(1, model.njoints) for name in PARAMETER_NAMES)


def with_dynamic_parameters(robot: Robot, parameters: np.ndarray) -> Robot:
    """A new robot whose bodies carry ``parameters`` (``pi``, shape ``(10 (njoints - 1),)``); ``robot`` is unchanged.

    Raises:
        InvalidInputError: ``parameters`` of the wrong shape or not finite.
        URDFError: a body the URDF loader would refuse (a negative mass, an inertia that is
            no rigid body's), from :meth:`~krang_dyn.model.robot.WheeledRobot.rebuild`.
    """
    n_bodies = robot.model.njoints - 1
    parameters = checks.vector(parameters, 10 * n_bodies, "parameters")
    model = pin.Model(robot.model)
    for j in range(1, model.njoints):
        body = parameters[10 * (j - 1) : 10 * j]
        if body[0] == 0.0:  # a massless body (e.g. a root frame): nothing else may be there
            if body.any():
                raise InvalidInputError(
                    "parameters",
                    f"a massless body of joint {model.names[j]!r} with no first moment and no inertia",
                    f"{body.tolist()}",
                )
            model.inertias[j] = pin.Inertia.Zero()
        else:
            model.inertias[j] = pin.Inertia.FromDynamicParameters(body)
    changed = copy.copy(robot)
    changed.base = copy.copy(robot.base)
    changed.base.model = changed.model = model
    changed.rebuild()
    return changed
