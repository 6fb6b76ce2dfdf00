"""What every task and constraint of one tick reads: the robot's terms at ``(q, u)``, computed once.

The whole-body problem's decision variable is ``udot`` (shape ``(n_speeds,)``).  The
dynamics ``A udot + C u + Q = B tau + sum_k J_k^T w_k + E^T lambda``, ``E udot = -e``
(``E, e``: the rolling rows the speed map sets aside, on a robot whose speed map
depends on ``q``; none on a two-wheeled base) give the torques and the ground forces as
affine functions of it:

* with ``V`` the unit directions in which ``E`` acts (its right singular vectors of
  singular value above the core's ``rank_tolerance``, below which the plant holds none:
  :data:`~krang_dyn.model.speed_choice.SET_ASIDE_TOLERANCE`) and ``B' = [B, V^T]``:
  ``(tau, mu) = B'^+ (A udot + C u + Q - sum J^T w)``, so ``tau = T udot + t0``; the rows
  that neither a motor nor the set-aside contacts drive (``N^T B' = 0``, e.g. a passive pitch) stay an equality,
  ``N^T (A udot + C u + Q - sum J^T w) = 0``, and so do the set-aside rows,
  ``V udot = -(e along V)``.  On those equalities ``B' (tau, mu)`` is the whole
  left-hand side, so every row of the dynamics holds.
* the ground forces from the model's map (``robot.core.contact_force_map``),
  ``forces.ravel() = D_udot udot + D_tau tau + d``, become ``F udot + f`` through ``tau``.

Kinematics (placements, frame Jacobians, velocities and the drifts ``Jdot u``, world-aligned
axes) are Pinocchio's on the full model at ``v = S u``, ``vdot = Sdot u`` (the speed map's
drift), read once per tick and frame.  This is the analogue of pink's ``Configuration``:
tasks read it, never write it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import NamedTuple

import numpy as np
import pinocchio as pin
import scipy.linalg

from krang_dyn.model.robot import WheeledRobot

WORLD = pin.LOCAL_WORLD_ALIGNED
"""Reference of every Jacobian, velocity and drift here: world-aligned axes at the frame origin."""
RANK_TOLERANCE = 1e-9
"""Relative singular value of ``B' = [B, V^T]`` below which it has no rank there."""


class ControlLayout(NamedTuple):
    """Where the controller finds things in ``u`` and ``tau``.

    Attributes:
        forward: speed index of the forward base speed.  heading: of the heading rate.
        pitch: speed index of the passive pitch, or None (a rigid chassis).
        joints: speed indices of the actuated joints other than the wheels.
        joint_ids: their Pinocchio joint ids, same order.
        joint_torques: torque indices of the motors driving ``joints``, same order.
        wheel_torques: torque indices of the wheel motors, wheel order (left, right).
    """

    forward: int
    heading: int
    pitch: int | None
    joints: tuple[int, ...]
    joint_ids: tuple[int, ...]
    joint_torques: tuple[int, ...]
    wheel_torques: tuple[int, ...]


def control_layout(robot: WheeledRobot) -> ControlLayout:
    """The robot's :class:`ControlLayout`: its speed layout, with each joint speed's Pinocchio joint."""
    layout = robot.layout
    joint_ids = tuple(int(robot.joint_coordinate_ids[robot.speed_names[k]]) for k in layout.joints)
    return ControlLayout(
        layout.forward,
        layout.heading,
        layout.pitch,
        layout.joints,
        joint_ids,
        layout.joint_torques,
        layout.wheel_torques,
    )


class FrameState(NamedTuple):
    """One frame at this tick.

    Attributes:
        placement: world placement (``pinocchio.SE3``; a copy).
        jacobian: ``J`` of its origin, shape ``(6, n_speeds)``, (linear; angular), world-aligned.
        velocity: ``J u``, shape ``(6,)`` [m/s; rad/s].
        drift: ``Jdot u``, shape ``(6,)``: the classical acceleration at ``udot = 0`` [m/s^2; rad/s^2].
    """

    placement: pin.SE3
    jacobian: np.ndarray
    velocity: np.ndarray
    drift: np.ndarray


class TickState:
    """The robot's terms at one tick, refreshed by :meth:`update` (one Pinocchio data, reused).

    Attributes:
        t: time of the tick [s]; ``q`` (shape ``(model.nq,)``) and ``u`` (shape ``(n_speeds,)``) its state.
        tick: counts the updates (what a per-tick cache compares).
        wrenches: frame name -> (6,) wrench on the robot the controller expects (world-aligned).
        torque_matrix: ``T``, shape ``(n_torques, n_speeds)``; ``torque_offset`` ``t0``, ``(n_torques,)``.
        equality_matrix: shape ``(n_equalities, n_speeds)``; ``equality_vector``, ``(n_equalities,)``:
            ``equality_matrix @ udot = equality_vector``, the rows no motor drives and the set-aside
            rolling rows (``n_speeds - n_torques`` rows and one per set-aside row; unused rows zero).
        force_matrix: ``F``, shape ``(3 n_wheels, n_speeds)``; ``force_offset`` ``f``: the ground forces
            ``F udot + f``, rows wheel-major (forward, lateral, normal) [N].
        com: centre of mass, world, shape ``(3,)`` [m]; ``com_velocity`` its velocity [m/s].
        axle: the wheel centres' mean, world, shape ``(3,)`` [m]; ``axle_velocity`` its velocity [m/s].
        base_position: the point on the ground under ``axle``, world, shape ``(3,)`` [m].
        forward_axis: the heading direction (the root's x axis, horizontal), a unit vector, shape
            ``(3,)``; ``heading`` its angle from the world x axis [rad].
        forward_speed: ``axle_velocity`` along ``forward_axis`` [m/s].  heading_rate: the root's
            angular velocity about the world z axis [rad/s].
    """

    def __init__(self, robot: WheeledRobot, layout: ControlLayout) -> None:
        self.robot = robot
        self.model = robot.model
        self.layout = layout
        self.n_wheels = len(robot.wheel_joint_ids)
        self.data = robot.model.createData()
        # The rolling rows a speed map S(q) sets aside (``E udot = -e``; none on a constant map), with the
        # singular value of E below which a direction carries no force in the core's dynamics.
        self._set_aside = robot.core.set_aside_constraints
        self._force_tolerance = float(robot.core.rank_tolerance)
        n_set_aside = len(self._set_aside(robot.configuration(), np.zeros(robot.n_speeds))[0])
        self._n_set_aside = n_set_aside
        self.n_equalities = robot.n_speeds - robot.n_torques + n_set_aside
        """Rows of :attr:`equality_matrix` (those a tick does not need are zero)."""
        self.equality_matrix = np.zeros((self.n_equalities, robot.n_speeds))
        self.equality_vector = np.zeros(self.n_equalities)
        # Placements through frames: reading data.oMi[j] from Python costs several microseconds.
        self._wheel_frames = tuple(
            robot.model.getFrameId(robot.model.names[j], pin.FrameType.JOINT) for j in robot.wheel_joint_ids
        )
        self.root_frame = robot.model.getFrameId(robot.model.names[1], pin.FrameType.JOINT)
        """Frame id of the root joint's frame (the root link's placement)."""
        self._input_matrix: np.ndarray | None = None
        self._frames: dict[int, FrameState] = {}
        self.tick = 0

    def update(self, t: float, q: np.ndarray, u: np.ndarray, wrenches: Mapping[str, np.ndarray]) -> None:
        """Every term at ``(q, u)`` (checked arrays) with the expected ``wrenches`` on the robot."""
        model, data, core = self.model, self.data, self.robot.core
        self.tick += 1
        self.t, self.q, self.u, self.wrenches = t, q, u, wrenches
        self._frames = {}
        external = [(model.getFrameId(name), wrench) for name, wrench in wrenches.items()]

        A = core.mass_matrix(q)
        bias = core.nonlinear_effects(q, u)
        if external:
            bias = bias - core.wrench_forces(q, external)
        pseudo_inverse, unactuated, set_aside, set_aside_target = self._torque_map(core.input_matrix(q), q, u)
        T = pseudo_inverse.dot(A)
        t0 = pseudo_inverse.dot(bias)
        self.torque_matrix, self.torque_offset = T, t0
        if set_aside is None and len(unactuated) == self.n_equalities:
            self.equality_matrix, self.equality_vector = unactuated.dot(A), -unactuated.dot(bias)
        else:  # into the kept arrays, the rows this tick does not need zero
            k, j = len(unactuated), len(unactuated) + len(set_aside_target)
            self.equality_matrix = np.zeros((self.n_equalities, len(u)))
            self.equality_vector = np.zeros(self.n_equalities)
            self.equality_matrix[:k], self.equality_vector[:k] = unactuated.dot(A), -unactuated.dot(bias)
            if set_aside is not None:
                self.equality_matrix[k:j], self.equality_vector[k:j] = set_aside, set_aside_target

        D_udot, D_tau, d = core.contact_force_map(q, u, external)
        self.force_matrix = D_udot + D_tau.dot(T)
        self.force_offset = d + D_tau.dot(t0)

        pin.forwardKinematics(model, data, q, core.velocity(q, u), core.velocity_drift(q, u))
        self.com = pin.centerOfMass(model, data, pin.KinematicLevel.VELOCITY, False).copy()
        self.com_velocity = data.vcom[0].copy()
        # Plain floats on the 3-vectors: there each numpy call costs more than its arithmetic.
        px = py = pz = vx = vy = vz = 0.0
        for frame_id in self._wheel_frames:
            x, y, z = pin.updateFramePlacement(model, data, frame_id).translation.tolist()
            px, py, pz = px + x, py + y, pz + z
            x, y, z = pin.getFrameVelocity(model, data, frame_id, WORLD).linear.tolist()
            vx, vy, vz = vx + x, vy + y, vz + z
        count = len(self._wheel_frames)
        px, py, pz, vx, vy, vz = px / count, py / count, pz / count, vx / count, vy / count, vz / count
        self.axle, self.axle_velocity = np.array((px, py, pz)), np.array((vx, vy, vz))
        self.base_position = np.array((px, py, 0.0))
        rotation = pin.updateFramePlacement(model, data, self.root_frame).rotation
        self.heading = heading = math.atan2(rotation[1, 0], rotation[0, 0])
        cos, sin = math.cos(heading), math.sin(heading)
        self.forward_axis = np.array((cos, sin, 0.0))
        self.forward_speed = vx * cos + vy * sin
        self.heading_rate = float(pin.getFrameVelocity(model, data, self.root_frame, WORLD).angular[2])

    def _torque_map(
        self, B: np.ndarray, q: np.ndarray, u: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]:
        """``B'^+``'s torque rows, ``N^T`` (orthonormal rows, ``N^T B' = 0``), and the set-aside rows.

        The set-aside rows as unit rows ``V`` and targets ``v``, ``V udot = v``, or ``(None, ...)``
        where none acts.  Without set-aside rows the first two are kept while ``B`` is the same array.
        """
        if self._n_set_aside:
            E, e = self._set_aside(q, u)
            if len(E):
                left, sigma, right = np.linalg.svd(E, full_matrices=False)
                active = sigma > self._force_tolerance
                if active.any():
                    return self._with_set_aside(B, right[active], -(left[:, active].T.dot(e)) / sigma[active])
        if B is not self._input_matrix:
            self._input_matrix = B
            self._pseudo_inverse = np.linalg.pinv(B)
            self._unactuated = np.ascontiguousarray(scipy.linalg.null_space(B.T).T)
        return self._pseudo_inverse, self._unactuated, None, np.zeros(0)

    @staticmethod
    def _with_set_aside(
        B: np.ndarray, directions: np.ndarray, target: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`_torque_map` where the set-aside rows act along ``directions`` (unit rows).

        Where a set-aside force is one the motors can also give (``V^T`` in the range of ``B``:
        Upkie's lateral pair, which only turns the base), ``B'`` has less than full column rank
        and a motion no longer fixes the torques: ``B'^+`` takes the least ``|tau|^2 + |mu|^2``
        that gives it, and the forward dynamics under those torques give the same motion
        (they have one answer).
        """
        m = B.shape[1]
        extended = np.hstack((B, directions.T))  # B' = [B, V^T]: what motors and set-aside contacts push
        left, sigma, right = np.linalg.svd(extended, full_matrices=True)
        rank = int((sigma > RANK_TOLERANCE * sigma[0]).sum())
        pseudo_inverse = (right[:rank, :m].T / sigma[:rank]).dot(left[:, :rank].T)  # torque rows of B'^+
        return pseudo_inverse, np.ascontiguousarray(left[:, rank:].T), directions, target

    def torques(self, udot: np.ndarray) -> np.ndarray:
        """``tau = T udot + t0``, shape ``(n_torques,)`` [N m]."""
        return self.torque_matrix.dot(udot) + self.torque_offset

    def ground_forces(self, udot: np.ndarray) -> np.ndarray:
        """The ground force on each wheel, shape ``(n_wheels, 3)``: (forward, lateral, normal) [N]."""
        return (self.force_matrix.dot(udot) + self.force_offset).reshape(self.n_wheels, 3)

    def position(self, frame_id: int) -> np.ndarray:
        """World position of a frame's origin, shape ``(3,)`` [m] (a view into the data)."""
        return pin.updateFramePlacement(self.model, self.data, frame_id).translation

    def frame(self, frame_id: int) -> FrameState:
        """A frame's placement, Jacobian, velocity and drift at this tick (computed once)."""
        state = self._frames.get(frame_id)
        if state is None:
            model, data = self.model, self.data
            placement = pin.updateFramePlacement(model, data, frame_id).copy()
            jacobian = self.robot.core.frame_jacobian(self.q, frame_id, WORLD)
            drift = pin.getFrameClassicalAcceleration(model, data, frame_id, WORLD).vector
            state = self._frames[frame_id] = FrameState(placement, jacobian, jacobian.dot(self.u), drift)
        return state
