"""The rolling, non-skidding wheeled base: coordinates, the speed map and its constraints.

Pinocchio describes the robot with a planar root joint and two wheel joints, so
its velocity ``v`` (``model.nv`` entries) has three more entries than there are
independent speeds.  The report (eqs. 5-11) removes them: with the root frame on
the ground under the axle midpoint, Pinocchio's planar velocity is expressed in
that moving frame, and the no-slip, no-skid conditions are

    v_x = xdot,  v_y = 0,  omega = psidot,
    thetadot_L = xdot / R - L psidot / (2 R),  thetadot_R = xdot / R + L psidot / (2 R).

That is a constant matrix ``S`` with ``v = S u`` and ``vdot = S udot``, for the
speeds ``u = (xdot, psidot, qdot of every tree joint)``.  The same conditions
written as ``G v = 0`` (``G S = 0``) give, as Lagrange multipliers, the ground's
tangential forces on the wheels.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pinocchio as pin

from krang_dyn import checks
from krang_dyn.model.quasi_velocity import build_speed_model
from krang_dyn.model.urdf import WheelGeometry

BASE_COORDINATES = ("x0", "y0", "psi", "theta_l", "theta_r")
"""Coordinates of the base: root position X0, Y0 [m] on the ground, heading psi
[rad] from the world x axis, and the wheel angles theta_L, theta_R [rad]."""

BASE_SPEEDS = ("x", "psi")
"""Base speeds: forward quasi-velocity xdot [m/s] along x0 and heading rate psidot [rad/s]."""

WHEEL_TORQUES = ("tau_l", "tau_r")


class NonholonomicBase:
    """Coordinates and speeds of a tree on a two-wheeled, rolling base.

    Attributes:
        model: the Pinocchio model (planar root, wheel joints, tree), ``nq``
            configuration entries and ``nv`` velocity entries.
        wheel_radius: R [m].
        track_width: L, distance between the wheel centres [m].
        coordinate_names: the ``5 + n_tree`` position coordinates:
            ``x0, y0, psi, theta_l, theta_r`` then the tree joints in speed order.
        speed_names: the ``2 + n_tree`` independent speeds ``x, psi`` then the
            tree joints, in Pinocchio's joint order.
        torque_names: ``tau_l, tau_r`` (wheel motors, acting between the motor
            mount body and each wheel), then one per actuated tree joint.
        tree_joint_ids: Pinocchio joint ids of the tree joints, in speed order.
        tree_velocity_indices: their indices in Pinocchio's velocity, shape ``(n_speeds - 2,)``.
        wheel_joint_ids: Pinocchio joint ids of the (left, right) wheels.
        wheel_velocity_indices: their indices in Pinocchio's velocity.
        unactuated_speed: index in ``speed_names`` of the motor mount joint,
            which has no motor of its own (Krang: ``q_imu``).
        speed_map: ``S``, shape ``(nv, n_speeds)``, ``v = S u``.
        speed_model: the same robot as a Pinocchio model whose velocity is
            ``u`` (:mod:`krang_dyn.model.quasi_velocity`); the reduced terms are computed on it.
        constraint_jacobian: ``G``, shape ``(3, nv)``, ``G v`` = (lateral
            velocity of the axle midpoint along y0, slip velocity of the left
            contact point along x0, slip of the right contact point along x0)
            [m/s]; ``G S = 0``.
    """

    def __init__(self, model: pin.Model, wheels: WheelGeometry, motor_mount_joint: str,
                 joint_coordinates: Mapping[str, str]) -> None:
        self.model = model
        self.data = model.createData()
        self.wheel_radius = wheels.radius
        self.track_width = wheels.track_width
        self._wheels = wheels

        wheel_ids = (wheels.left_joint_id, wheels.right_joint_id)
        tree_ids = [j for j in range(2, model.njoints) if j not in wheel_ids]
        tree_names = [joint_coordinates.get(model.names[j], model.names[j]) for j in tree_ids]
        self.tree_joint_ids = tree_ids
        self.coordinate_names: tuple[str, ...] = BASE_COORDINATES + tuple(tree_names)
        self.speed_names: tuple[str, ...] = BASE_SPEEDS + tuple(tree_names)
        mount_id = model.getJointId(motor_mount_joint)
        self.unactuated_speed = 2 + tree_ids.index(mount_id)
        actuated = [name for j, name in zip(tree_ids, tree_names) if j != mount_id]
        self.torque_names: tuple[str, ...] = WHEEL_TORQUES + tuple(
            "tau_" + (name[2:] if name.startswith("q_") else name) for name in actuated)

        for j in tree_ids:
            if model.joints[j].nv != 1:
                raise ValueError(f"joint {model.names[j]!r}: only one-degree-of-freedom tree joints are "
                                 f"supported, it has {model.joints[j].nv}")
        self.n_speeds = len(self.speed_names)
        self.n_torques = len(self.torque_names)
        # Pinocchio velocity index of each tree speed, and of the base entries.
        self.tree_velocity_indices = np.array([model.joints[j].idx_v for j in tree_ids])
        self._speed_v = np.concatenate(([0, 2], self.tree_velocity_indices))  # u = v[_speed_v] whenever v = S u
        left_v, right_v = model.joints[wheel_ids[0]].idx_v, model.joints[wheel_ids[1]].idx_v
        self.wheel_velocity_indices = (left_v, right_v)
        self.wheel_joint_ids = wheel_ids

        R, L = self.wheel_radius, self.track_width
        sl, sr = wheels.left_axis_sign, wheels.right_axis_sign
        S = np.zeros((model.nv, self.n_speeds))
        S[0, 0] = 1.0  # v_x = xdot
        S[2, 1] = 1.0  # omega = psidot
        S[left_v, 0], S[left_v, 1] = sl / R, -sl * L / (2 * R)
        S[right_v, 0], S[right_v, 1] = sr / R, sr * L / (2 * R)
        S[self.tree_velocity_indices, np.arange(2, self.n_speeds)] = 1.0
        self.speed_map = S
        self._speed_map_t = np.ascontiguousarray(S.T)

        G = np.zeros((3, model.nv))
        G[0, 1] = 1.0
        G[1, 0], G[1, 2], G[1, left_v] = 1.0, -L / 2, -sl * R
        G[2, 0], G[2, 2], G[2, right_v] = 1.0, L / 2, -sr * R
        self.constraint_jacobian = G

        # Generalized forces of the actuators on Pinocchio's velocity, (nv, n_torques).
        B = np.zeros((model.nv, self.n_torques))
        mount_v = model.joints[mount_id].idx_v
        mount_sign = self._mount_axis_sign(mount_id)
        # tau_l turns the left wheel about its axis and the mount body the other way (eqs. 45-48).
        B[left_v, 0], B[mount_v, 0] = 1.0, -sl * mount_sign
        B[right_v, 1], B[mount_v, 1] = 1.0, -sr * mount_sign
        actuated_v = [model.joints[j].idx_v for j in tree_ids if j != mount_id]
        B[actuated_v, np.arange(2, self.n_torques)] = 1.0
        self.joint_input_matrix = B

        self.speed_model = build_speed_model(model, wheels, tree_ids)

        # Pinocchio q index of every coordinate: (index, is_angle_pair) per name.
        self._q_layout: dict[str, tuple[int, bool]] = {}
        for name, j in zip(tree_names, tree_ids):
            self._q_layout[name] = (model.joints[j].idx_q, model.joints[j].nq == 2)
        self._wheel_q = tuple(model.joints[j].idx_q for j in wheel_ids)
        self._wheel_q_pairs = tuple(model.joints[j].nq == 2 for j in wheel_ids)

    def _mount_axis_sign(self, mount_id: int) -> float:
        """+1 or -1: the mount joint's axis along the axle's +y or -y.

        The wheel motors push back on the body they are mounted on, about the
        axle; that reaction is a generalized force on the mount joint only if
        the joint turns about the axle direction.
        """
        data = self.model.createData()
        v = np.zeros(self.model.nv)
        v[self.model.joints[mount_id].idx_v] = 1.0
        pin.forwardKinematics(self.model, data, pin.neutral(self.model), v)
        omega = data.oMi[mount_id].rotation @ data.v[mount_id].angular  # root frame = world at neutral
        if abs(abs(omega[1]) - 1.0) > 1e-9:
            raise ValueError(f"motor mount joint {self.model.names[mount_id]!r} must turn about the axle "
                             f"(the root's y axis), but it turns about {np.round(omega, 9).tolist()}")
        return math.copysign(1.0, omega[1])

    # -- positions -------------------------------------------------------------

    def configuration(self, coordinates: Mapping[str, float] | None = None) -> np.ndarray:
        """Pinocchio configuration from named coordinates.

        Args:
            coordinates: mapping from names in ``coordinate_names`` to values
                (X0, Y0 in metres; angles in radians); missing ones are 0.

        Returns:
            q, shape ``(model.nq,)``, Pinocchio's layout (planar root as
            ``x, y, cos psi, sin psi``; continuous joints as ``cos, sin``).
        """
        coordinates = {} if coordinates is None else checks.mapping(coordinates, "coordinates")
        unknown = sorted(set(coordinates) - set(self.coordinate_names), key=str)
        if unknown:
            raise ValueError(f"coordinates: unknown name(s) {unknown}; expected names from {list(self.coordinate_names)}")
        value = {name: checks.real(coordinates.get(name, 0.0), f"coordinates[{name!r}]")
                 for name in self.coordinate_names}
        q = pin.neutral(self.model)
        q[0], q[1] = value["x0"], value["y0"]
        q[2], q[3] = math.cos(value["psi"]), math.sin(value["psi"])
        for name, index, pair in zip(("theta_l", "theta_r"), self._wheel_q, self._wheel_q_pairs):
            _put_angle(q, index, pair, value[name])
        for name, (index, pair) in self._q_layout.items():
            _put_angle(q, index, pair, value[name])
        return q

    def coordinates(self, q: np.ndarray) -> dict[str, float]:
        """Named coordinates of a Pinocchio configuration ``q`` (shape ``(model.nq,)``).

        Angles of continuous joints (and psi) come back in ``(-pi, pi]``.
        """
        q = self.check_configuration(q)
        values = {"x0": float(q[0]), "y0": float(q[1]), "psi": math.atan2(q[3], q[2])}
        for name, index, pair in zip(("theta_l", "theta_r"), self._wheel_q, self._wheel_q_pairs):
            values[name] = _get_angle(q, index, pair)
        for name, (index, pair) in self._q_layout.items():
            values[name] = _get_angle(q, index, pair)
        return values

    def integrate(self, q: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """Configuration after moving with constant speeds ``u`` for ``dt`` seconds.

        Exact for constant ``u`` (eqs. 8-11: the base follows a circular arc),
        on Pinocchio's configuration manifold.

        Args:
            q: shape ``(model.nq,)``.  u: speeds, shape ``(n_speeds,)``.  dt: [s].
        """
        q = self.check_configuration(q)
        u = checks.vector(u, self.n_speeds, "u")
        dt = checks.real(dt, "dt")
        return pin.integrate(self.model, q, self.speed_map @ (u * dt))

    def velocity(self, u: np.ndarray) -> np.ndarray:
        """Pinocchio velocity ``v = S u``, shape ``(model.nv,)``, of the speeds ``u``."""
        return self.speed_map @ checks.vector(u, self.n_speeds, "u")

    def speeds(self, v: np.ndarray) -> np.ndarray:
        """Speeds ``u`` (shape ``(n_speeds,)``) of a Pinocchio velocity that satisfies
        the rolling constraints; raises ValueError if ``v`` violates them."""
        v = checks.vector(v, self.model.nv, "v")
        violation = self.constraint_jacobian @ v
        if np.abs(violation).max() > 1e-9 * max(1.0, np.abs(v).max()):
            raise ValueError(f"v violates the rolling constraints: G v = {violation.tolist()} (expected 0)")
        return v[self._speed_v]

    def rebuild(self) -> None:
        """Rebuild the derived model after editing ``model`` (e.g. its inertias)."""
        self.data = self.model.createData()
        self.speed_model = build_speed_model(self.model, self._wheels, self.tree_joint_ids)

    def check_configuration(self, q: np.ndarray, name: str = "q") -> np.ndarray:
        """Return ``q`` if it is a valid configuration, shape ``(model.nq,)``, or raise."""
        q = checks.vector(q, self.model.nq, name)
        if not pin.isNormalized(self.model, q, 1e-6):
            raise ValueError(f"{name} is not a valid configuration: its (cos, sin) pairs must have unit norm; "
                             "build it with configuration() or integrate()")
        return q


def _put_angle(q: np.ndarray, index: int, pair: bool, angle: float) -> None:
    if pair:
        q[index], q[index + 1] = math.cos(angle), math.sin(angle)
    else:
        q[index] = angle


def _get_angle(q: np.ndarray, index: int, pair: bool) -> float:
    return math.atan2(q[index + 1], q[index]) if pair else float(q[index])
