"""Reduced equations of motion of a tree on a two-wheeled rolling base.

In the report's form (eq. 61), for the speeds ``u`` of :mod:`krang_dyn.model.rolling_base`:

    A(q) udot + C(q, u) u + Q(q) = B tau + J_L^T f_L + J_R^T f_R

Every term is Pinocchio's full-model term projected with the constant speed map
``S`` (``v = S u``): ``A = S^T M S``, ``C = S^T C_pin S``, ``Q = S^T g``,
``B = S^T B_full``, ``J = J_full S``.  Because ``S`` is constant, ``Adot - 2 C``
stays skew-symmetric, and ``S^T`` removes the rolling constraints' forces
exactly (their generalized forces lie in the left null space of ``S``).

The methods evaluate those numbers on ``speed_model``
(:mod:`krang_dyn.model.quasi_velocity`), a Pinocchio model of the same robot whose
velocity is ``u`` itself, so no projection is paid for on every call; the
Coriolis matrix and the Jacobians are the exceptions (see their methods).

Gravity sits on the left, so ``Q = +dV/dq``; :meth:`WheeledRobot.rhs_terms`
reports the report's right-hand side, whose gravity column is ``-Q``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError, URDFError
from krang_dyn.model.quasi_velocity import build_speed_model, why_not_exact
from krang_dyn.model.rolling_base import RollingBase

SIDES = ("left", "right")
_FLOAT64 = np.dtype(np.float64)
REFERENCES = ("world", "local")
_PIN_REFERENCE = {"world": pin.LOCAL_WORLD_ALIGNED, "local": pin.LOCAL}


@dataclass(frozen=True)
class InverseDynamics:
    """What :meth:`WheeledRobot.inverse_dynamics` returns.

    Attributes:
        generalized_forces: ``F = A udot + C u + Q - J_L^T f_L - J_R^T f_R``,
            shape ``(n_speeds,)``, speed order: what the actuators must supply.
        torques: actuator torques, shape ``(n_torques,)``, torque order, that
            supply ``F`` on every actuated row (wheel torques from the ``x`` and
            ``psi`` rows).
        residual: ``F - B tau``, shape ``(n_speeds,)``; nonzero only on the
            unactuated row (Krang: ``q_imu``), where no motor can help: a motion
            with a nonzero residual cannot be realized.
    """

    generalized_forces: np.ndarray
    torques: np.ndarray
    residual: np.ndarray


class WheeledRobot:
    """Whole-body dynamics of a wheeled tree in the independent speeds ``u``.

    Arrays: ``q`` is Pinocchio's configuration, shape ``(model.nq,)`` (build it
    with :meth:`configuration`); ``u`` the speeds, shape ``(n_speeds,)``, order
    ``speed_names`` (m/s for ``x``, rad/s otherwise); ``tau`` the actuator
    torques, shape ``(n_torques,)``, order ``torque_names`` [N m].  Wrenches are
    mappings ``{"left": (6,), "right": (6,)}`` of (force [N]; torque [N m])
    applied by the environment at the origin of the end-effector frame, in
    world-aligned axes; either side may be left out, and wrenches on any other
    frame of the model go under its frame name (e.g. ``"torso"``).

    Two evaluation paths give the same numbers (:attr:`evaluation`):
    ``"quasi-velocity"``, Pinocchio's algorithms on a model whose velocity is
    ``u`` (:mod:`krang_dyn.model.quasi_velocity`), when the wheels are
    axisymmetric with their centre of mass on the axle; otherwise
    ``"projection"``, the full model's terms projected with ``S``.

    Methods reuse ``pinocchio.Data`` objects and set the speed model's
    gravity: an instance is not thread-safe.
    """

    def __init__(self, base: RollingBase, end_effector_frames: Mapping[str, str], name: str = "",
                 path: str = "", locked_joints: Mapping[str, float] | None = None) -> None:
        self.base = base
        self.name = name
        self.urdf_path = path
        self.locked_joints = dict(locked_joints or {})
        self.model = base.model
        self.data = self.model.createData()
        self.end_effector_frames = _check_end_effector_frames(self.model, end_effector_frames)
        self._check_gravity()
        reason = why_not_exact(self.model, base.wheels)
        self.evaluation = "quasi-velocity" if reason is None else "projection"
        """``"quasi-velocity"`` or ``"projection"`` (see the class docstring)."""
        self.evaluation_reason = reason or ""
        """Why the projection path is used (empty on the quasi-velocity path)."""
        self.speed_model = build_speed_model(self.model, base.wheels, base.tree_joint_ids) if reason is None else None
        self._q_shape, self._u_shape = (self.model.nq,), (self.n_speeds,)
        self._tree_q_slice = _as_slice(self.speed_model.tree_q) if self.speed_model is not None else None
        self._checked_q: np.ndarray | None = None
        self._checked_bytes = b""
        B = self.speed_map.T @ base.full_input_matrix
        B.flags.writeable = False
        self._input_matrix = B
        S = self.speed_map
        self._lift = S @ np.linalg.inv(S.T @ S)
        self._constraint_jacobian = np.ascontiguousarray(self.constraint_jacobian)
        self._no_drift = np.zeros(self._constraint_jacobian.shape[0])
        actuated_rows = [i for i in range(self.n_speeds) if i != self.unactuated_speed]
        self._actuated_rows = np.array(actuated_rows)
        self._actuated_inverse = np.linalg.inv(B[actuated_rows])

    # -- the rolling base's names and kinematics ------------------------------------

    speed_names = property(lambda self: self.base.speed_names, doc="Speed names, ``(n_speeds,)``.")
    coordinate_names = property(lambda self: self.base.coordinate_names, doc="Coordinate names.")
    torque_names = property(lambda self: self.base.torque_names, doc="Torque names, ``(n_torques,)``.")
    n_speeds = property(lambda self: self.base.n_speeds)
    n_torques = property(lambda self: self.base.n_torques)
    speed_map = property(lambda self: self.base.speed_map, doc="``S``, shape ``(nv, n_speeds)``, read-only.")
    constraint_jacobian = property(lambda self: self.base.constraint_jacobian)
    full_input_matrix = property(lambda self: self.base.full_input_matrix,
                                 doc="``B_full``, shape ``(nv, n_torques)``, read-only.")
    layout = property(lambda self: self.base.layout, doc="Where things are in ``u``: a SpeedLayout.")
    wheel_radius = property(lambda self: self.base.wheel_radius, doc="``R`` [m].")
    track_width = property(lambda self: self.base.track_width, doc="``L`` [m].")
    motor_mount_joint = property(lambda self: self.base.motor_mount_joint)
    unactuated_speed = property(lambda self: self.base.layout.unactuated,
                                doc="Index in ``u`` of the passive mount joint (the pitch), or None.")
    tree_joint_ids = property(lambda self: self.base.tree_joint_ids)
    tree_velocity_indices = property(lambda self: self.base.tree_velocity_indices)
    wheel_joint_ids = property(lambda self: self.base.wheel_joint_ids)
    wheel_velocity_indices = property(lambda self: self.base.wheel_velocity_indices)

    def configuration(self, coordinates: Mapping[str, float] | None = None) -> np.ndarray:
        """Pinocchio configuration ``q`` (shape ``(model.nq,)``) from named coordinates; see
        :meth:`RollingBase.configuration`."""
        return self.base.configuration(coordinates)

    def coordinates(self, q: np.ndarray) -> dict[str, float]:
        """Named coordinates of ``q``; see :meth:`RollingBase.coordinates`."""
        return self.base.coordinates(q)

    def integrate(self, q: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """Configuration after moving with constant speeds ``u`` for ``dt`` seconds (eqs. 8–11)."""
        return self.base.integrate(q, u, dt)

    def velocity(self, u: np.ndarray) -> np.ndarray:
        """Pinocchio velocity ``v = S u``, shape ``(model.nv,)``."""
        return self.base.velocity(u)

    def speeds(self, v: np.ndarray) -> np.ndarray:
        """Speeds ``u`` of a Pinocchio velocity that satisfies the rolling constraints."""
        return self.base.speeds(v)

    def check_configuration(self, q: np.ndarray, name: str = "q") -> np.ndarray:
        """Return ``q`` if it is a valid configuration, shape ``(model.nq,)``, or raise."""
        return self.base.check_configuration(q, name)

    def rebuild(self) -> None:
        """Rebuild the derived models after editing ``model`` (e.g. its inertias).

        Raises:
            URDFError: the edited gravity is not along the ground's -z axis.
        """
        self._check_gravity()
        self.data = self.model.createData()
        reason = why_not_exact(self.model, self.base.wheels)
        self.evaluation = "quasi-velocity" if reason is None else "projection"
        self.evaluation_reason = reason or ""
        self.speed_model = build_speed_model(self.model, self.base.wheels, self.tree_joint_ids) \
            if reason is None else None
        self._tree_q_slice = _as_slice(self.speed_model.tree_q) if self.speed_model is not None else None
        self._checked_q = None  # the new speed model's buffer holds no configuration yet

    def _check_gravity(self) -> None:
        gravity = np.asarray(self.model.gravity.linear)
        if not np.isfinite(gravity).all() or abs(gravity[0]) + abs(gravity[1]) > 1e-12 * max(1.0, abs(gravity[2])) \
                or gravity[2] > 0 or self.model.gravity.angular.any():
            raise URDFError(self.urdf_path, "gravity must act along the ground's -z axis (the rolling model "
                            "keeps the wheels on horizontal ground)", "model.gravity", gravity.tolist())

    # -- left-hand side ---------------------------------------------------------

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Generalized inertia ``A(q) = S^T M S``, shape ``(n_speeds, n_speeds)``, symmetric positive definite."""
        speed = self.speed_model
        if speed is None:
            S = self.speed_map
            M = pin.crba(self.model, self.data, self.check_configuration(q), pin.Convention.WORLD)
            return S.T @ M @ S
        # Pinocchio's WORLD variant of CRBA gives the same matrix, 15 % faster here.
        return pin.crba(speed.model, speed.data, self._speed_q(q), pin.Convention.WORLD)

    def coriolis_matrix(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``C(q, u) = S^T C_pin(q, S u) S``, shape ``(n_speeds, n_speeds)``.

        ``C u`` are the velocity-product terms and ``Adot - 2 C`` is
        skew-symmetric.  ``C`` is not unique; the projection of the full model's
        (Christoffel) matrix keeps the skew symmetry, which the speed model's
        own matrix would lose to the heading term of :mod:`krang_dyn.model.quasi_velocity`.
        """
        q = self.check_configuration(q)
        v = self.speed_map @ checks.vector(u, self.n_speeds, "u")
        return self.speed_map.T @ pin.computeCoriolisMatrix(self.model, self.data, q, v) @ self.speed_map

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """``Q(q) = dV/dq`` [N or N m], shape ``(n_speeds,)``; zero on ``x`` and ``psi``."""
        speed = self.speed_model
        if speed is None:
            return self.speed_map.T @ pin.computeGeneralizedGravity(self.model, self.data, self.check_configuration(q))
        q = self._speed_q(q)
        speed.gravity_linear[1] = speed.gravity[1]  # no turning term
        return pin.computeGeneralizedGravity(speed.model, speed.data, q)

    def nonlinear_effects(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``C(q, u) u + Q(q)``, shape ``(n_speeds,)``."""
        speed = self.speed_model
        if speed is None:
            q, v = self.check_configuration(q), self.speed_map @ checks.vector(u, self.n_speeds, "u")
            return self.speed_map.T @ pin.nonLinearEffects(self.model, self.data, q, v)
        q, u = self._speed_q(q), self._speed_u(u)
        return pin.nonLinearEffects(speed.model, speed.data, q, u)

    # -- right-hand side ----------------------------------------------------------

    def input_matrix(self, q: np.ndarray | None = None) -> np.ndarray:
        """``B = S^T B_full``, shape ``(n_speeds, n_torques)``: generalized forces of unit actuator torques.

        Constant for this base (eqs. 47, 48, 51): row ``x`` is ``(tau_l + tau_r)/R``,
        row ``psi`` is ``L (tau_r - tau_l) / (2 R)``, on a balancing robot the motor
        mount row (``q_imu``) is ``-(tau_l + tau_r)``, and each joint row its own
        motor.  ``q`` is accepted (and checked) for the report's ``B(q)``
        signature.  The array is read-only.
        """
        if q is not None:
            self.check_configuration(q)
        return self._input_matrix

    def ee_jacobian(self, q: np.ndarray, side: str, reference: str = "world") -> np.ndarray:
        """Jacobian of an end-effector frame, shape ``(6, n_speeds)``.

        Rows: linear velocity of the frame origin [m/s], then angular velocity
        [rad/s], in world-aligned axes (``reference="world"``) or in the
        end-effector frame's axes (``"local"``), so that ``J u`` is its velocity
        (eqs. 55-56).
        """
        checks.choice(side, tuple(self.end_effector_frames), "side")
        return self.frame_jacobian(q, self.end_effector_frames[side], reference)

    def frame_jacobian(self, q: np.ndarray, frame: str, reference: str = "world") -> np.ndarray:
        """Jacobian of any frame of ``model`` (e.g. ``"torso"``), as :meth:`ee_jacobian`.

        ``J_full S`` on the full model: one product is cheaper here than turning
        the speed model's heading-aligned Jacobian into world axes.
        """
        q = self.check_configuration(q)
        checks.choice(reference, REFERENCES, "reference")
        if not isinstance(frame, str) or not self.model.existFrame(frame):
            raise ValueError(f"frame: the model has no frame {frame!r}")
        jacobian = pin.computeFrameJacobian(self.model, self.data, q, self.model.getFrameId(frame),
                                            _PIN_REFERENCE[reference])
        return jacobian @ self.speed_map

    def check_wrenches(self, wrenches: Mapping[str, np.ndarray] | None) -> dict[str, np.ndarray]:
        """Return ``wrenches`` as ``{frame name: (6,) array}``, or raise.

        Keys are end-effector sides (``"left"``, ``"right"``) or frame names of
        ``model``; values (force [N]; torque [N m]) applied at the frame origin,
        world-aligned axes.
        """
        if wrenches is None:
            return {}
        checks.mapping(wrenches, "wrenches")
        result = {}
        for key, value in wrenches.items():
            frame = self.end_effector_frames.get(key, key)
            if not isinstance(frame, str) or not self.model.existFrame(frame):
                raise ValueError(f"wrenches: unknown key {key!r}; expected an end-effector side from "
                                 f"{list(self.end_effector_frames)} or a frame name of the model")
            result[frame] = result.get(frame, 0.0) + checks.vector(value, 6, f"wrenches[{key!r}]")
        return result

    def wrench_forces(self, q: np.ndarray, wrenches: Mapping[str, np.ndarray] | None) -> np.ndarray:
        """``sum J_k^T f_k`` (``J_L^T f_L + J_R^T f_R`` for the end effectors), shape
        ``(n_speeds,)``, of wrenches as in :meth:`check_wrenches`."""
        total = np.zeros(self.n_speeds)
        for frame, wrench in self.check_wrenches(wrenches).items():
            total += self.frame_jacobian(q, frame).T @ wrench
        return total

    def rhs_terms(self, q: np.ndarray, tau: np.ndarray,
                  wrenches: Mapping[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        """The report's right-hand side (eq. 61) split by source, each shape ``(n_speeds,)``.

        Keys: ``"torques"`` (wheel and joint motors, ``B tau``), ``"left_force"``,
        ``"left_torque"``, ``"right_force"``, ``"right_torque"`` (each end-effector
        wrench's force and torque parts through its Jacobian), ``"other_wrenches"``
        (wrenches on any other frame) and ``"gravity"`` (``-Q``).  Their sum
        equals ``A udot + C u``.
        """
        q = self.check_configuration(q)
        tau = checks.vector(tau, self.n_torques, "tau")
        wrenches = self.check_wrenches(wrenches)
        terms = {"torques": self._input_matrix @ tau}
        for side in SIDES:
            frame = self.end_effector_frames.get(side)
            wrench = wrenches.pop(frame, np.zeros(6))
            jacobian = self.frame_jacobian(q, frame) if wrench.any() else np.zeros((6, self.n_speeds))
            terms[f"{side}_force"] = jacobian[:3].T @ wrench[:3]
            terms[f"{side}_torque"] = jacobian[3:].T @ wrench[3:]
        terms["other_wrenches"] = self.wrench_forces(q, wrenches)
        terms["gravity"] = -self.gravity(q)
        return terms

    # -- dynamics -------------------------------------------------------------------

    def forward_dynamics(self, q: np.ndarray, u: np.ndarray, tau: np.ndarray,
                         wrenches: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
        """Accelerations ``udot`` (shape ``(n_speeds,)``) under torques ``tau`` and wrenches.

        ``udot = A^{-1} (B tau + J^T f - C u - Q)``, by Pinocchio's ABA on the
        speed model.
        """
        forces = np.dot(self._input_matrix, checks.vector(tau, self.n_torques, "tau"))
        if wrenches is not None:
            forces += self.wrench_forces(q, wrenches)
        speed = self.speed_model
        if speed is None:
            # The constrained forward dynamics of the full model (G vdot = 0, exact for a constant S)
            # with any full-model force whose projection is ``forces``: S (S^T S)^-1 forces.
            q, v = self.check_configuration(q), self.speed_map @ checks.vector(u, self.n_speeds, "u")
            vdot = pin.forwardDynamics(self.model, self.data, q, v, self._lift @ forces,
                                       self._constraint_jacobian, self._no_drift)
            return vdot[self.base.speed_velocity_indices]
        q, u = self._speed_q(q), self._speed_u(u)
        return pin.aba(speed.model, speed.data, q, u, forces, pin.Convention.WORLD)  # faster than LOCAL here

    def inverse_dynamics(self, q: np.ndarray, u: np.ndarray, udot: np.ndarray,
                         wrenches: Mapping[str, np.ndarray] | None = None) -> InverseDynamics:
        """Generalized forces and actuator torques that produce ``udot``; see :class:`InverseDynamics`."""
        udot = checks.vector(udot, self.n_speeds, "udot")
        external = None if wrenches is None else self.wrench_forces(q, wrenches)
        speed = self.speed_model
        if speed is None:
            q, v = self.check_configuration(q), self.speed_map @ checks.vector(u, self.n_speeds, "u")
            forces = self.speed_map.T @ pin.rnea(self.model, self.data, q, v, self.speed_map @ udot)
        else:
            forces = pin.rnea(speed.model, speed.data, self._speed_q(q), self._speed_u(u), udot)
        if external is not None:
            forces -= external
        torques = self._actuated_inverse @ forces[self._actuated_rows]
        residual = forces - self._input_matrix @ torques
        residual[self._actuated_rows] = 0.0  # exact there by construction; drop round-off
        return InverseDynamics(forces, torques, residual)

    # -- helpers ----------------------------------------------------------------------

    def _speed_q(self, q: np.ndarray) -> np.ndarray:
        """Check ``q`` and return the speed model's configuration ``(0, 0, tree joints)``.

        Written for speed (this runs on every call of every term): the cheap
        tests come first and the precise ones only run to word the error.  A
        controller usually asks for several terms at one configuration, so the
        last array checked is remembered with its bytes: the same array with the
        same contents skips the checks and the copy.  The returned array is a
        buffer that the next call overwrites.
        """
        speed = self.speed_model
        if q is self._checked_q and q.tobytes() == self._checked_bytes:
            return speed.q
        if type(q) is not np.ndarray or q.dtype is not _FLOAT64 or q.shape != self._q_shape \
                or not math.isfinite(q.dot(q)):
            q = checks.vector(q, self._q_shape[0], "q")  # raises the precise error (or passes on overflow)
        if not pin.isNormalized(self.model, q, 1e-6):
            self.check_configuration(q)
        speed.q_tree[:] = q[self._tree_q_slice]
        self._checked_q, self._checked_bytes = q, q.tobytes()
        return speed.q

    def _speed_u(self, u: np.ndarray) -> np.ndarray:
        """Check ``u`` and set the speed model's gravity to ``g - xdot psidot y0`` for it."""
        if type(u) is not np.ndarray or u.dtype is not _FLOAT64 or u.shape != self._u_shape \
                or not math.isfinite(u.dot(u)):
            u = checks.vector(u, self.n_speeds, "u")
        speed = self.speed_model
        speed.gravity_linear[1] = speed.gravity[1] - u[0] * u[1]
        return u


def _as_slice(indices: np.ndarray) -> slice | np.ndarray:
    """A slice for consecutive indices (a cheaper copy), else the indices themselves."""
    if len(indices) and (np.diff(indices) == 1).all():
        return slice(int(indices[0]), int(indices[-1]) + 1)
    return indices


def _check_end_effector_frames(model: pin.Model, end_effector_frames: Mapping[str, str]) -> dict[str, str]:
    """Return ``end_effector_frames`` if every side names a distinct frame of ``model``, or raise."""
    frames = dict(checks.mapping(end_effector_frames, "end_effector_frames"))
    for side, frame in frames.items():
        if side not in ("left", "right"):
            raise InvalidInputError("end_effector_frames", "keys 'left' and 'right'", repr(side))
        if not isinstance(frame, str) or not model.existFrame(frame):
            raise InvalidInputError(f"end_effector_frames[{side!r}]", "a frame of the model", repr(frame))
    if len(set(frames.values())) != len(frames):
        raise InvalidInputError("end_effector_frames", "a different frame for each side", frames)
    return frames
