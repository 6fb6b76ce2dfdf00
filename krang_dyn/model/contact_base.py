"""The coordinates, speeds and torques of a robot whose wheels may hang anywhere (Upkie, Centauro).

The counterpart of :mod:`.rolling_base` for the general evaluator
(:mod:`.rolling_contacts`): the root is a free flyer (coordinates ``x, y, z``
[m], ``roll, pitch, yaw`` [rad], Z-Y-X Euler angles; speeds Pinocchio's root
velocity in the root frame) or planar (``x, y`` [m], ``psi`` [rad]); every joint
below it keeps its name as its coordinate and has a motor, ``tau_<joint>``.
Which velocity entries are the speeds is chosen at a reference stance put on
the ground (:mod:`.speed_choice`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pinocchio as pin

from krang_dyn.errors import URDFError
from krang_dyn.model.contacts import Wheel, contact_jacobian, rim_contacts
from krang_dyn.model.coordinates import FREE_FLYER, PLANAR, Coordinates, root_kind
from krang_dyn.model.rolling_base import SpeedLayout
from krang_dyn.model.rolling_contacts import put_on_ground
from krang_dyn.model.speed_choice import SpeedChoice, choose_speeds, greedy_independent

ROOT_COORDINATES = {FREE_FLYER: ("x", "y", "z", "roll", "pitch", "yaw"), PLANAR: ("x", "y", "psi")}
"""The root's coordinate names, which are also its velocity entries' speed names."""
_HEIGHT_ENTRIES = {FREE_FLYER: (2, 3, 4), PLANAR: ()}
"""Root velocity entries that can lift or tilt the robot (z, roll, pitch)."""


class ContactBase:
    """Names, layout and input matrix of a robot on the general evaluator.

    Args:
        model: Pinocchio model with a free-flyer or planar root and one-degree-of-freedom joints below.
        wheels: the rims (:class:`~krang_dyn.model.contacts.Wheel`), in the order given.
        stance: named coordinates of the reference stance (missing ones 0), put on the ground here.
        path: the URDF, for error messages.

    Attributes:
        root: ``"free_flyer"`` or ``"planar"``.
        reference_configuration: the stance on the ground, shape ``(model.nq,)``.
        choice: the :class:`~krang_dyn.model.speed_choice.SpeedChoice` made there.
        speed_names: the independent velocity entries' names (root names, joint names).
        torque_names: ``tau_<joint>`` for every joint below the root, in joint order.
        full_input_matrix: ``B_full``, shape ``(nv, n_torques)``: one motor per joint.
        layout: :class:`~krang_dyn.model.rolling_base.SpeedLayout`.
    """

    def __init__(
        self, model: pin.Model, wheels: Sequence[Wheel], stance: Mapping[str, float] | None = None, path: str = ""
    ) -> None:
        self.model = model
        self.wheels = tuple(wheels)
        self.wheel_joint_ids = tuple(w.joint_id for w in self.wheels)
        self.root = root_kind(model)
        for j in range(2, model.njoints):
            if model.joints[j].nv != 1:
                raise URDFError(
                    path,
                    f"only one-degree-of-freedom joints are supported below the root, it has {model.joints[j].nv}",
                    f"joint {model.names[j]!r}",
                )
        joints = list(range(2, model.njoints))
        self.coordinates = Coordinates(model, ROOT_COORDINATES[self.root], [(j, model.names[j]) for j in joints])
        self.torque_names = tuple(f"tau_{model.names[j]}" for j in joints)
        B = np.zeros((model.nv, len(joints)))
        for k, j in enumerate(joints):
            B[model.joints[j].idx_v, k] = 1.0
        B.flags.writeable = False
        self.full_input_matrix = B

        data = model.createData()
        q = self.coordinates.configuration(stance)
        normal_rows = [3 * k + 2 for k in range(len(self.wheels))]
        gradient = contact_jacobian(rim_contacts(model, data, self.wheels, q))[normal_rows]
        movable = greedy_independent(gradient, _HEIGHT_ENTRIES[self.root], rows=False)
        self.reference_configuration = put_on_ground(model, data, self.wheels, q, movable)
        G = contact_jacobian(rim_contacts(model, data, self.wheels, self.reference_configuration))
        wheel_v = [model.joints[w.joint_id].idx_v for w in self.wheels]
        self.choice: SpeedChoice = choose_speeds(
            G, len(self.wheels), wheel_v, self.root, model.joints[1].nv, [w.name for w in self.wheels]
        )
        velocity_names = list(ROOT_COORDINATES[self.root]) + [model.names[j] for j in joints]
        self.speed_names = tuple(velocity_names[i] for i in self.choice.independent_velocity)
        self.speed_velocity_indices = self.choice.independent_velocity

        wheel_names = {w.name for w in self.wheels}
        index = {name: k for k, name in enumerate(self.speed_names)}
        joint_speeds = [
            k
            for k, name in enumerate(self.speed_names)
            if name in model.names and model.getJointId(name) >= 2 and name not in wheel_names
        ]
        torque_index = {name: k for k, name in enumerate(self.torque_names)}
        self.layout = SpeedLayout(
            forward=index.get("x", 0),
            heading=index.get("yaw" if self.root == FREE_FLYER else "psi"),
            pitch=index.get("pitch") if self.root == FREE_FLYER else None,
            joints=tuple(joint_speeds),
            joint_torques=tuple(torque_index[f"tau_{self.speed_names[k]}"] for k in joint_speeds),
            wheel_torques=tuple(torque_index[f"tau_{w.name}"] for w in self.wheels),
        )
        self.pitch_coordinate = None if self.layout.pitch is None else "pitch"
        self.heading_coordinate = "yaw" if self.root == FREE_FLYER else "psi"
        self.position_coordinates = ("x", "y")
        points = np.array([c.point for c in rim_contacts(model, data, self.wheels, self.reference_configuration)])
        self.wheel_radius = float(np.mean([w.radius for w in self.wheels]))
        self.track_width = float(np.linalg.norm(points[1] - points[0])) if len(points) > 1 else 0.0
