"""Reduced equations of motion of a tree on a two-wheeled rolling base.

In the report's form (eq. 61), for the speeds ``u`` of :mod:`krang_dyn.model.rolling_base`:

    A(q) udot + C(q, u) u + Q(q) = B tau + J_L^T f_L + J_R^T f_R

Every term is Pinocchio's full-model term projected with the constant speed map
``S`` (``v = S u``): ``A = S^T M S``, ``C = S^T C_pin S``, ``Q = S^T g``,
``B = S^T B_full``, ``J = J_full S``.  Because ``S`` is constant, ``Adot - 2 C``
stays skew-symmetric, and ``S^T`` removes the rolling constraints' forces
exactly (their generalized forces lie in the left null space of ``S``).

The public methods check their arguments once and evaluate through
``robot.core`` (:mod:`krang_dyn.model.core`): on the quasi-velocity path on
``speed_model`` (:mod:`krang_dyn.model.quasi_velocity`), a Pinocchio model of the
same robot whose velocity is ``u`` itself, so no projection is paid for on
every call (the Coriolis matrix and the Jacobians are the exceptions, see their
methods); on the projection path on the full model.

Gravity sits on the left, so ``Q = +dV/dq``; :meth:`WheeledRobot.rhs_terms`
reports the report's right-hand side, whose gravity column is ``-Q``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError, InvalidTypeError, URDFError
from krang_dyn.model import kinematics, payload
from krang_dyn.model.core import DynamicsCore, ProjectionCore, SpeedModelCore, unit_norm_pairs
from krang_dyn.model.quasi_velocity import build_speed_model, why_not_exact
from krang_dyn.model.rolling_base import NORMALIZATION_TOLERANCE, RollingBase

SIDES = ("left", "right")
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

    The public methods check their arguments and call :attr:`core`
    (:mod:`krang_dyn.model.core`), which code holding checked arrays calls
    directly.  Results are fresh arrays; ``speed_map`` and the input matrix are
    read-only.  ``core`` and the compiled edge over it are built together, by
    the constructor and by :meth:`rebuild`: replace neither by hand.  One
    robot may be used from several threads at once: every thread evaluates
    on its own Pinocchio data (``data`` itself is for single-threaded callers
    of Pinocchio on ``model``; ``core.data`` is this thread's).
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
        B = self.speed_map.T @ base.full_input_matrix
        B.flags.writeable = False
        self._input_matrix = B
        self._end_effector_ids = {side: self.model.getFrameId(frame)
                                  for side, frame in self.end_effector_frames.items()}
        self._angle_pairs = unit_norm_pairs(self.model)  # (k, 2) (cos, sin) indices of q, or None
        self.core = self._build_core()
        self._edge = self.core.edge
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
        """Pinocchio configuration ``q`` (shape ``(model.nq,)``) from named coordinates.

        See :meth:`RollingBase.configuration`.
        """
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
        if self._edge.is_configuration(q):
            return q
        return self.base.check_configuration(q, name)

    def check_arguments(self, q: np.ndarray, u: np.ndarray,
                        tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, u, tau)`` as :meth:`forward_dynamics` takes them, checked; or raise.

        Shapes ``(model.nq,)``, ``(n_speeds,)``, ``(n_torques,)``; each is
        returned as it is if it needs no conversion.
        """
        if self._edge.is_input(q, u, tau):
            return q, u, tau
        return (self.check_configuration(q), checks.vector(u, self.n_speeds, "u"),
                checks.vector(tau, self.n_torques, "tau"))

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
        self.core = self._build_core()
        self._edge = self.core.edge

    def _build_core(self) -> DynamicsCore:
        """The core of the robot's evaluation path (:mod:`krang_dyn.model.core`)."""
        base = self.base
        if self.speed_model is None:
            return ProjectionCore(self.model, self.speed_map, self._input_matrix, base.speed_velocity_indices,
                                  base.wheel_joint_ids, self.constraint_jacobian)
        return SpeedModelCore(self.model, self.speed_model, self.speed_map, self._input_matrix,
                              base.speed_velocity_indices, base.wheel_joint_ids)

    def _check_gravity(self) -> None:
        gravity = np.asarray(self.model.gravity.linear)
        if not np.isfinite(gravity).all() or abs(gravity[0]) + abs(gravity[1]) > 1e-12 * max(1.0, abs(gravity[2])) \
                or gravity[2] > 0 or self.model.gravity.angular.any():
            raise URDFError(self.urdf_path, "gravity must act along the ground's -z axis (the rolling model "
                            "keeps the wheels on horizontal ground)", "model.gravity", gravity.tolist())

    # -- left-hand side ---------------------------------------------------------

    # Each public method first offers its arguments to the compiled edge (krang_dyn.model._edge),
    # which evaluates those that need no conversion as the core would; for the rest (None) it
    # checks them here, raising the named error, and calls the core.

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Generalized inertia ``A(q) = S^T M S``, shape ``(n_speeds, n_speeds)``, symmetric positive definite."""
        A = self._edge.mass_matrix(q)
        return self.core.mass_matrix(self.check_configuration(q)) if A is None else A

    def coriolis_matrix(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``C(q, u) = S^T C_pin(q, S u) S``, shape ``(n_speeds, n_speeds)``.

        ``C u`` are the velocity-product terms and ``Adot - 2 C`` is
        skew-symmetric.  ``C`` is not unique; the projection of the full model's
        (Christoffel) matrix keeps the skew symmetry, which the speed model's
        own matrix would lose to the heading term of :mod:`krang_dyn.model.quasi_velocity`.
        """
        if not self._edge.is_state(q, u):
            q, u = self.check_configuration(q), checks.vector(u, self.n_speeds, "u")
        return self.core.coriolis_matrix(q, u)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """``Q(q) = dV/dq`` [N or N m], shape ``(n_speeds,)``; zero on ``x`` and ``psi``."""
        Q = self._edge.gravity(q)
        return self.core.gravity(self.check_configuration(q)) if Q is None else Q

    def nonlinear_effects(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``C(q, u) u + Q(q)``, shape ``(n_speeds,)``."""
        result = self._edge.nonlinear_effects(q, u)
        if result is None:
            q, u = self.check_configuration(q), checks.vector(u, self.n_speeds, "u")
            result = self.core.nonlinear_effects(q, u)
        return result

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
        frame_id = self._end_effector_ids.get(side) if isinstance(side, str) else None
        pin_reference = _PIN_REFERENCE.get(reference) if isinstance(reference, str) else None
        if frame_id is not None and pin_reference is not None:
            jacobian = self._edge.frame_jacobian(q, frame_id, pin_reference)
            if jacobian is not None:
                return jacobian
        # the Python path: side, then q, then reference
        if frame_id is None:  # not a side: the check raises
            frame_id = self._end_effector_ids[checks.choice(side, tuple(self.end_effector_frames), "side")]
        q = self.check_configuration(q)
        return self.core.frame_jacobian(q, frame_id, self._reference(reference))

    def frame_jacobian(self, q: np.ndarray, frame: str, reference: str = "world") -> np.ndarray:
        """Jacobian of any frame of ``model`` (e.g. ``"torso"``), as :meth:`ee_jacobian`.

        ``J_full S`` on the full model (for a frame that no wheel carries, the
        speed columns of ``J_full``): cheaper than turning the speed model's
        heading-aligned Jacobian into world axes.
        """
        q = self.check_configuration(q)  # q, then reference, then frame
        pin_reference = self._reference(reference)
        return self.core.frame_jacobian(q, self.frame_id(frame), pin_reference)

    def frame_id(self, frame: str) -> int:
        """Pinocchio id of a frame of ``model`` by name, for :meth:`core.frame_jacobian`."""
        if not isinstance(frame, str) or not self.model.existFrame(frame):
            raise InvalidInputError("frame", "a frame name of the model", repr(frame))
        return self.model.getFrameId(frame)

    def with_payload(self, frame: str, mass: float, com: np.ndarray | None = None,
                     inertia: np.ndarray | None = None) -> WheeledRobot:
        """A new robot carrying a rigid payload held by ``frame``; this robot is unchanged.

        ``mass`` [kg]; ``com`` shape ``(3,)`` [m] and ``inertia`` shape ``(3, 3)`` [kg m^2]
        in the frame's axes.  See :func:`krang_dyn.model.payload.with_payload`.
        """
        return payload.with_payload(self, frame, mass, com, inertia)

    # -- kinematics (krang_dyn.model.kinematics) -----------------------------------

    def frame_placement(self, q: np.ndarray, frame: str) -> pin.SE3:
        """World placement of ``frame`` (a model frame or an end-effector side), ``pinocchio.SE3``."""
        return kinematics.frame_placement(self, q, frame)

    def frame_velocity(self, q: np.ndarray, u: np.ndarray, frame: str) -> np.ndarray:
        """``J u`` of ``frame``, shape ``(6,)`` (linear [m/s]; angular [rad/s]), world-aligned axes."""
        return kinematics.frame_velocity(self, q, u, frame)

    def frame_acceleration_drift(self, q: np.ndarray, u: np.ndarray, frame: str) -> np.ndarray:
        """``Jdot u`` of ``frame``, shape ``(6,)`` (linear [m/s^2]; angular [rad/s^2]), world-aligned axes."""
        return kinematics.frame_acceleration_drift(self, q, u, frame)

    def center_of_mass(self, q: np.ndarray) -> np.ndarray:
        """Centre of mass, world frame, shape ``(3,)`` [m]."""
        return kinematics.center_of_mass(self, q)

    def com_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Centre-of-mass Jacobian, shape ``(3, n_speeds)``, world axes."""
        return kinematics.com_jacobian(self, q)

    def check_wrenches(self, wrenches: Mapping[str, np.ndarray] | None) -> dict[str, np.ndarray]:
        """Return ``wrenches`` as ``{frame name: (6,) array}``, or raise.

        Keys are end-effector sides (``"left"``, ``"right"``) or frame names of
        ``model``; values (force [N]; torque [N m]) applied at the frame origin,
        world-aligned axes.
        """
        if wrenches is None:
            return {}
        checks.mapping(wrenches, "wrenches")
        result: dict[str, np.ndarray] = {}
        for key, value in wrenches.items():
            frame = self.end_effector_frames.get(key, key)
            if not isinstance(frame, str) or not self.model.existFrame(frame):
                raise InvalidInputError("wrenches",
                                        f"keys that are end-effector sides {list(self.end_effector_frames)} "
                                        "or frame names of the model", repr(key))
            result[frame] = result.get(frame, 0.0) + checks.vector(value, 6, f"wrenches[{key!r}]")
        return result

    def frame_wrenches(self, wrenches: Mapping[str, np.ndarray] | None) -> list[tuple[int, np.ndarray]]:
        """:meth:`check_wrenches` as ``(frame id, (6,) wrench)`` pairs.

        The form :meth:`core.wrench_forces <krang_dyn.model.core.DynamicsCore.wrench_forces>` takes.
        """
        return [(self.model.getFrameId(frame), wrench) for frame, wrench in self.check_wrenches(wrenches).items()]

    def wrench_forces(self, q: np.ndarray, wrenches: Mapping[str, np.ndarray] | None) -> np.ndarray:
        """``sum J_k^T f_k``, shape ``(n_speeds,)``, of wrenches as in :meth:`check_wrenches`.

        For the end effectors this is ``J_L^T f_L + J_R^T f_R``.
        """
        return self.core.wrench_forces(self.check_configuration(q), self.frame_wrenches(wrenches))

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
        core = self.core
        terms = {"torques": self._input_matrix @ tau}
        for side in SIDES:
            frame = self.end_effector_frames.get(side)
            wrench = np.zeros(6) if frame is None else wrenches.pop(frame, np.zeros(6))
            jacobian = (core.frame_jacobian(q, self._end_effector_ids[side]) if wrench.any()
                        else np.zeros((6, self.n_speeds)))
            terms[f"{side}_force"] = jacobian[:3].T @ wrench[:3]
            terms[f"{side}_torque"] = jacobian[3:].T @ wrench[3:]
        terms["other_wrenches"] = core.wrench_forces(q, [(self.model.getFrameId(frame), wrench)
                                                         for frame, wrench in wrenches.items()])
        terms["gravity"] = -core.gravity(q)
        return terms

    # -- dynamics -------------------------------------------------------------------

    def forward_dynamics(self, q: np.ndarray, u: np.ndarray, tau: np.ndarray,
                         wrenches: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
        """Accelerations ``udot`` (shape ``(n_speeds,)``) under torques ``tau`` and wrenches.

        ``udot = A^{-1} (B tau + J^T f - C u - Q)``, by Pinocchio's ABA on the
        speed model (on the projection path: its constrained ``forwardDynamics``
        on the full model).
        """
        if wrenches is None:
            udot = self._edge.forward_dynamics(q, u, tau)
            if udot is not None:
                return udot
        q, u, tau = self.check_arguments(q, u, tau)
        forces = self._input_matrix.dot(tau)
        if wrenches is not None:
            forces += self.core.wrench_forces(q, self.frame_wrenches(wrenches))
        return self.core.forward_dynamics(q, u, forces)

    def inverse_dynamics(self, q: np.ndarray, u: np.ndarray, udot: np.ndarray,
                         wrenches: Mapping[str, np.ndarray] | None = None) -> InverseDynamics:
        """Generalized forces and actuator torques that produce ``udot``; see :class:`InverseDynamics`."""
        if not (self._edge.is_state(q, u) and self._edge.is_state(q, udot)):
            q = self.check_configuration(q)
            u, udot = checks.vector(u, self.n_speeds, "u"), checks.vector(udot, self.n_speeds, "udot")
        forces = self.core.inverse_dynamics(q, u, udot)
        if wrenches is not None:
            forces -= self.core.wrench_forces(q, self.frame_wrenches(wrenches))
        torques = self._actuated_inverse @ forces[self._actuated_rows]
        residual = forces - self._input_matrix @ torques
        residual[self._actuated_rows] = 0.0  # exact there by construction; drop round-off
        return InverseDynamics(forces, torques, residual)

    # -- batches ----------------------------------------------------------------------

    def forward_dynamics_batch(self, q: np.ndarray, u: np.ndarray, tau: np.ndarray, *,
                               num_threads: int = 1) -> np.ndarray:
        """:meth:`forward_dynamics` (without wrenches) of ``N`` states in one call.

        Args:
            q: configurations, shape ``(N, model.nq)``, one per row.
            u: speeds, shape ``(N, n_speeds)``.  tau: torques, shape ``(N, n_torques)``.
            num_threads: threads Pinocchio's ``abaInParallel`` uses (>= 1).

        Returns:
            ``udot``, shape ``(N, n_speeds)``, row ``i`` that of state ``i``
            (:mod:`krang_dyn.model.batch`: the same numbers to round-off).
        """
        q = self._q_rows(q)
        u = self._rows(u, self.n_speeds, "u", len(q))
        tau = self._rows(tau, self.n_torques, "tau", len(q))
        forces = tau @ self._input_matrix.T
        return self.core.forward_dynamics_batch(q, u, forces, self._threads(num_threads))

    def inverse_dynamics_batch(self, q: np.ndarray, u: np.ndarray, udot: np.ndarray, *,
                               num_threads: int = 1) -> np.ndarray:
        """Generalized forces ``F = A udot + C u + Q`` of ``N`` states, shape ``(N, n_speeds)``.

        Each row as :attr:`InverseDynamics.generalized_forces`; shapes as :meth:`forward_dynamics_batch`.
        """
        q = self._q_rows(q)
        u = self._rows(u, self.n_speeds, "u", len(q))
        udot = self._rows(udot, self.n_speeds, "udot", len(q))
        return self.core.inverse_dynamics_batch(q, u, udot, self._threads(num_threads))

    def nonlinear_effects_batch(self, q: np.ndarray, u: np.ndarray, *, num_threads: int = 1) -> np.ndarray:
        """:meth:`nonlinear_effects` of ``N`` states, shape ``(N, n_speeds)``."""
        q = self._q_rows(q)
        u = self._rows(u, self.n_speeds, "u", len(q))
        return self.core.nonlinear_effects_batch(q, u, self._threads(num_threads))

    def gravity_batch(self, q: np.ndarray, *, num_threads: int = 1) -> np.ndarray:
        """:meth:`gravity` of ``N`` states, shape ``(N, n_speeds)``."""
        return self.core.gravity_batch(self._q_rows(q), self._threads(num_threads))

    # -- checks ------------------------------------------------------------------------

    def _rows(self, value: np.ndarray, width: int, name: str, count: int | None = None) -> np.ndarray:
        """``value`` as a finite float64 array of shape ``(count, width)`` (any ``count`` >= 1 if None)."""
        try:
            shape = np.shape(value)
        except ValueError:  # ragged nested sequences
            shape = ()
        if len(shape) != 2 or shape[0] < 1 or (count is not None and shape[0] != count):
            expected = f"shape (N, {width}), N >= 1" if count is None else f"shape ({count}, {width})"
            raise InvalidInputError(name, expected, f"shape {shape}")
        return checks.matrix(value, (shape[0], width), name)

    def _q_rows(self, q: np.ndarray) -> np.ndarray:
        """``q`` as checked configurations, one per row, shape ``(N, model.nq)``, or raise."""
        q = self._rows(q, self.model.nq, "q")
        if self._angle_pairs is None:  # a quaternion somewhere: Pinocchio tests every row
            suspects = np.arange(len(q))
        else:  # a superset of the rows Pinocchio's test refuses; it decides for those
            cosine, sine = q[:, self._angle_pairs[:, 0]], q[:, self._angle_pairs[:, 1]]
            suspects = np.flatnonzero((np.abs(np.hypot(cosine, sine) - 1.0) > 0.5 * NORMALIZATION_TOLERANCE)
                                      .any(axis=1))
        for i in suspects:
            if not pin.isNormalized(self.model, q[i], NORMALIZATION_TOLERANCE):
                self.check_configuration(q[i], f"q[{i}]")
        return q

    @staticmethod
    def _threads(num_threads: int) -> int:
        if isinstance(num_threads, bool) or not isinstance(num_threads, (int, np.integer)):
            raise InvalidTypeError("num_threads", "an integer >= 1", type(num_threads).__name__)
        if num_threads < 1:
            raise InvalidInputError("num_threads", "an integer >= 1", num_threads)
        return int(num_threads)

    def _reference(self, reference: str) -> pin.ReferenceFrame:
        pin_reference = _PIN_REFERENCE.get(reference) if isinstance(reference, str) else None
        if pin_reference is None:
            checks.choice(reference, REFERENCES, "reference")
        return pin_reference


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
