"""Named coordinates of a Pinocchio configuration, for any robot of the package.

A configuration ``q`` (shape ``(model.nq,)``) holds the root joint first, then
one entry or one ``(cos, sin)`` pair per joint below it.  Its named
coordinates are the root's (a planar root: ground position and heading; a
free flyer: position and Z-Y-X Euler angles ``roll, pitch, yaw``) and one per
joint (its angle [rad], or its travel [m] for a prismatic joint).  This module
is the one place that converts between the two, for one configuration or a
whole time series.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import pinocchio as pin

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError

PLANAR = "planar"
FREE_FLYER = "free_flyer"
ROOTS = (PLANAR, FREE_FLYER)


def root_kind(model: pin.Model) -> str:
    """``"planar"`` or ``"free_flyer"``: the kind of joint 1 of ``model``."""
    shortname = model.joints[1].shortname()
    if shortname == "JointModelPlanar":
        return PLANAR
    if shortname == "JointModelFreeFlyer":
        return FREE_FLYER
    raise InvalidInputError("model", "a planar or free-flyer root joint", shortname)


class Coordinates:
    """The named coordinates of one model.

    Args:
        model: a Pinocchio model with a planar or free-flyer root (joint 1) and
            one-degree-of-freedom joints below it.
        root_names: the root's coordinate names: three for a planar root
            (position x, y [m] in the world, heading [rad]), six for a free
            flyer (x, y, z [m], roll, pitch, yaw [rad]).
        joint_names: ``(joint id, coordinate name)`` for every joint below the
            root, in coordinate order.

    Attributes:
        names: every coordinate name, the root's first.
        angles: per name, whether it is an angle (unwrapped in a time series).
    """

    def __init__(self, model: pin.Model, root_names: Sequence[str], joint_names: Sequence[tuple[int, str]]) -> None:
        self.model = model
        self.root = root_kind(model)
        self.root_names = tuple(root_names)
        expected = 3 if self.root == PLANAR else 6
        if len(self.root_names) != expected:
            raise InvalidInputError("root_names", f"{expected} names for a {self.root} root", self.root_names)
        self.joint_names = tuple(name for _, name in joint_names)
        self.names: tuple[str, ...] = self.root_names + self.joint_names
        self.joint_ids = {name: int(j) for j, name in joint_names}
        # per joint coordinate: (index in q, a (cos, sin) pair?, an angle?)
        self._joints = []
        for j, name in joint_names:
            joint = model.joints[j]
            prismatic = "Prismatic" in joint.shortname() or joint.shortname() in (
                "JointModelPX",
                "JointModelPY",
                "JointModelPZ",
            )
            self._joints.append((name, joint.idx_q, joint.nq == 2, not prismatic))
        position_count = 2 if self.root == PLANAR else 3
        self.angles = {name: k >= position_count for k, name in enumerate(self.root_names)}
        self.angles.update({name: angle for name, _, _, angle in self._joints})
        self._index = {name: k for k, name in enumerate(self.names)}

    def configuration(self, values: Mapping[str, float] | None = None) -> np.ndarray:
        """``q`` (shape ``(model.nq,)``) from named coordinates; missing ones are 0.

        Raises:
            InvalidInputError: an unknown name or a value that is not a finite real.
        """
        values = {} if values is None else checks.mapping(values, "coordinates")
        unknown = sorted(set(values) - set(self.names), key=str)
        if unknown:
            raise InvalidInputError("coordinates", f"names from {list(self.names)}", f"unknown name(s) {unknown}")
        value = {name: checks.real(values.get(name, 0.0), f"coordinates[{name!r}]") for name in self.names}
        q = pin.neutral(self.model)
        r = [value[name] for name in self.root_names]
        if self.root == PLANAR:
            q[:4] = r[0], r[1], math.cos(r[2]), math.sin(r[2])
        else:
            q[:3] = r[:3]
            q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(r[3], r[4], r[5])).coeffs()
        for name, index, pair, _ in self._joints:
            if pair:
                q[index], q[index + 1] = math.cos(value[name]), math.sin(value[name])
            else:
                q[index] = value[name]
        return q

    def values(self, q: np.ndarray) -> dict[str, float]:
        """Named coordinates of ``q`` (checked by the caller); angle pairs come back in ``(-pi, pi]``."""
        root: tuple[float, ...]
        if self.root == PLANAR:
            root = (float(q[0]), float(q[1]), math.atan2(q[3], q[2]))
        else:
            rpy = pin.rpy.matrixToRpy(pin.Quaternion(q[3:7]).toRotationMatrix())
            root = (float(q[0]), float(q[1]), float(q[2]), float(rpy[0]), float(rpy[1]), float(rpy[2]))
        values = dict(zip(self.root_names, root, strict=True))
        for name, index, pair, _ in self._joints:
            values[name] = math.atan2(q[index + 1], q[index]) if pair else float(q[index])
        return values

    def value(self, q: np.ndarray, name: str) -> float:
        """One named coordinate of ``q``, without building the others."""
        k = self._index.get(name) if isinstance(name, str) else None
        if k is None:
            raise InvalidInputError("name", f"a coordinate name from {list(self.names)}", repr(name))
        if k < len(self.root_names):
            if self.root == PLANAR:
                return (float(q[0]), float(q[1]), math.atan2(q[3], q[2]))[k]
            if k < 3:
                return float(q[k])
            return float(pin.rpy.matrixToRpy(pin.Quaternion(q[3:7]).toRotationMatrix())[k - 3])
        _, index, pair, _ = self._joints[k - len(self.root_names)]
        return math.atan2(q[index + 1], q[index]) if pair else float(q[index])

    def series(self, q: np.ndarray) -> np.ndarray:
        """Named coordinates of configurations ``q`` (shape ``(N, model.nq)``), every angle unwrapped in time.

        Returns:
            shape ``(N, len(names))``, columns in ``names`` order.
        """
        q = np.asarray(q, dtype=float)
        if self.root == PLANAR:
            columns = [q[:, 0], q[:, 1], np.arctan2(q[:, 3], q[:, 2])]
        else:
            rpy = np.array([pin.rpy.matrixToRpy(pin.Quaternion(row[3:7]).toRotationMatrix()) for row in q])
            rpy = rpy.reshape(len(q), 3)
            columns = [q[:, 0], q[:, 1], q[:, 2], rpy[:, 0], rpy[:, 1], rpy[:, 2]]
        for _, index, pair, _ in self._joints:
            columns.append(np.arctan2(q[:, index + 1], q[:, index]) if pair else q[:, index])
        coordinates = np.column_stack(columns) if columns else np.zeros((len(q), 0))
        angle_columns = [k for k, name in enumerate(self.names) if self.angles[name]]
        coordinates[:, angle_columns] = np.unwrap(coordinates[:, angle_columns], axis=0)
        return coordinates
