"""Reduced equations of motion of a robot on rolling wheels: one class for every robot.

In the report's form (eq. 61), for the independent speeds ``u``:

    A(q) udot + C(q, u) u + Q(q) = B(q) tau + sum_k J_k^T f_k

Every term is Pinocchio's full-model term projected with the speed map
``S(q)`` (``v = S u``): ``A = S^T M S``, ``C u = S^T (C_pin v + M Sdot u)``,
``Q = S^T g``, ``B = S^T B_full``, ``J = J_full S``.  ``S^T`` removes the
rolling constraints' forces exactly (their generalized forces lie in the left
null space of ``S``).

Three evaluators compute the terms (:attr:`WheeledRobot.evaluation`), chosen by
the loader from the geometry:

* ``"quasi-velocity"``: two wheels hanging rigidly from the chassis, axisymmetric
  with their centre of mass on the axle (Krang): ``S`` is constant and Pinocchio's
  CRBA, RNEA and ABA run on a model whose velocity is ``u`` itself
  (:mod:`krang_dyn.model.quasi_velocity`, :class:`~krang_dyn.model.core.SpeedModelCore`);
* ``"projection"``: two rigidly hung wheels of any inertia (TIAGo, Stretch): ``S``
  constant, the full model's terms projected
  (:class:`~krang_dyn.model.core.ProjectionCore`);
* ``"rolling-contacts"``: wheels anywhere in the tree, e.g. at the end of legs
  (Upkie, Centauro): ``S(q)`` from the rolling contacts
  (:mod:`krang_dyn.model.rolling_contacts`); the constant case is its special case,
  and the tests hold the two others to it.

The public methods check their arguments once and evaluate through
``robot.core``, which code holding checked arrays calls directly.

Gravity sits on the left, so ``Q = +dV/dq``; :meth:`WheeledRobot.rhs_terms`
reports the report's right-hand side, whose gravity column is ``-Q``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError, InvalidTypeError, URDFError
from krang_dyn.model import inertial_parameters, kinematics, payload
from krang_dyn.model.contact_base import ContactBase
from krang_dyn.model.contacts import contact_jacobian, rim_contacts
from krang_dyn.model.core import DynamicsCore, ProjectionCore, RefusingEdge, SpeedModelCore, unit_norm_pairs
from krang_dyn.model.quasi_velocity import build_speed_model, why_not_exact
from krang_dyn.model.rolling_base import NORMALIZATION_TOLERANCE, RollingBase
from krang_dyn.model.rolling_contacts import RollingContactsCore
from krang_dyn.model.speed_choice import SpeedChoice, choose_speeds

if TYPE_CHECKING:
    from krang_dyn.model import _edge as _edge_module

Evaluator = DynamicsCore | RollingContactsCore
"""The cores: the same unchecked methods for every evaluator."""

SIDES = ("left", "right")
REFERENCES = ("world", "local")
_PIN_REFERENCE: dict[object, pin.ReferenceFrame] = {
    "world": pin.LOCAL_WORLD_ALIGNED,
    "local": pin.LOCAL,
    pin.LOCAL_WORLD_ALIGNED: pin.LOCAL_WORLD_ALIGNED,
    pin.LOCAL: pin.LOCAL,
}
"""Frame conventions taken: the names, and Pinocchio's own ``ReferenceFrame`` values."""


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


EVALUATIONS = ("quasi-velocity", "projection", "rolling-contacts")
"""The evaluators of :class:`WheeledRobot` (see the module)."""


class WheeledRobot:
    """Whole-body dynamics of a robot on rolling wheels in its independent speeds ``u``.

    Arrays: ``q`` is Pinocchio's configuration, shape ``(model.nq,)`` (build it
    with :meth:`configuration`, then :meth:`on_ground`); ``u`` the speeds, shape
    ``(n_speeds,)``, order ``speed_names`` (m/s for positions, rad/s for
    angles); ``tau`` the actuator torques, shape ``(n_torques,)``, order
    ``torque_names`` [N m].  Wrenches are mappings ``{key: (6,)}`` of (force [N];
    torque [N m]) applied by the environment at a frame's origin, in
    world-aligned axes; a key is an end-effector side (``"left"``, ``"right"``)
    or any frame name of ``model`` (e.g. ``"torso"``).

    The same attributes and methods for every robot; which of the three
    evaluators of the module computes them is :attr:`evaluation`.

    Attributes:
        model: the full Pinocchio model (root joint 1: planar or free flyer).
        name, urdf_path, locked_joints: what was loaded.
        root: ``"planar"`` or ``"free_flyer"``.
        layout: where the forward speed, heading rate, pitch, joints and motors are
            (:class:`~krang_dyn.model.rolling_base.SpeedLayout`).
        pitch_coordinate: name of the passive pitch coordinate (Krang ``"q_imu"``,
            Upkie ``"pitch"``), or ``None`` for a robot that does not balance.
        heading_coordinate: ``"psi"`` or ``"yaw"``; position_coordinates: the root
            origin's world position, ``("x0", "y0")`` or ``("x", "y")``.
        wheel_names, wheel_joint_ids: the wheels, in the order given.
        core: the evaluator (unchecked methods, for callers holding checked arrays).

    Results are fresh arrays (the constant speed map and input matrix are read-only).
    ``core`` and the compiled edge over it are built by the constructor and by
    :meth:`rebuild`: replace neither by hand.  One robot may be used from several
    threads at once: every thread evaluates on its own Pinocchio data (``data``
    itself is for single-threaded callers of Pinocchio on ``model``; ``core.data``
    is this thread's).
    """

    core: Evaluator
    _edge: _edge_module.Edge | RefusingEdge

    def __init__(
        self,
        base: RollingBase | ContactBase,
        end_effector_frames: Mapping[str, str],
        name: str = "",
        path: str = "",
        locked_joints: Mapping[str, float] | None = None,
        evaluation: str | None = None,
    ) -> None:
        self.base = base
        self.name = name
        self.urdf_path = path
        self.locked_joints = dict(locked_joints or {})
        self.model = base.model
        self.data = self.model.createData()
        self.end_effector_frames = _check_end_effector_frames(self.model, end_effector_frames)
        if evaluation is not None:
            checks.choice(evaluation, EVALUATIONS, "evaluation")
        self._requested = evaluation
        self._check_gravity()
        self._end_effector_ids = {
            side: self.model.getFrameId(frame) for side, frame in self.end_effector_frames.items()
        }
        self._angle_pairs = unit_norm_pairs(self.model)  # (k, 2) (cos, sin) indices of q, or None
        self._actuated_inverse: np.ndarray | None = None  # a constant B's inverse on its actuated rows
        self._build()
        layout = base.layout
        self.wheel_joint_ids = tuple(int(j) for j in base.wheel_joint_ids)
        self.wheel_names = tuple(self.model.names[j] for j in self.wheel_joint_ids)
        self.joint_coordinate_ids = dict(base.coordinates.joint_ids)
        wheels = set(self.wheel_joint_ids)
        self.tree_joint_ids = tuple(j for j in range(2, self.model.njoints) if j not in wheels)
        """Pinocchio ids of the joints below the root that are not wheels, in joint order."""
        self.tree_velocity_indices = np.array([self.model.joints[j].idx_v for j in self.tree_joint_ids], dtype=int)
        self.wheel_velocity_indices = tuple(self.model.joints[j].idx_v for j in self.wheel_joint_ids)
        self.extremity_frame_ids = self._extremities()
        self._pitch = layout.pitch

    def _build(self) -> None:
        """Choose the evaluator from the geometry (or the request) and build its core."""
        base = self.base
        self.speed_model = None
        if isinstance(base, ContactBase):
            if self._requested not in (None, "rolling-contacts"):
                raise InvalidInputError(
                    "evaluation", "'rolling-contacts' (wheels anywhere in the tree)", repr(self._requested)
                )
            self.evaluation, self.evaluation_reason = "rolling-contacts", "wheels anywhere in the tree (a root joint)"
            self.core = RollingContactsCore(self.model, base.wheels, base.full_input_matrix, base.choice)
            self._edge = self.core.edge
            self._actuated_inverse = None
            return
        reason = why_not_exact(self.model, base.wheels)
        evaluation = self._requested or ("quasi-velocity" if reason is None else "projection")
        if evaluation == "quasi-velocity" and reason is not None:
            raise InvalidInputError(
                "evaluation", "'projection' or 'rolling-contacts' for these wheels", f"'quasi-velocity' ({reason})"
            )
        self.evaluation = evaluation
        self.evaluation_reason = {
            "quasi-velocity": "",
            "projection": reason or "requested",
            "rolling-contacts": "requested",
        }[evaluation]
        S = base.speed_map
        B = S.T @ base.full_input_matrix
        B.flags.writeable = False
        if evaluation == "rolling-contacts":
            self.core = RollingContactsCore(self.model, base.rims, base.full_input_matrix, self._constant_choice())
        elif evaluation == "projection":
            self.core = ProjectionCore(
                self.model,
                S,
                B,
                base.speed_velocity_indices,
                base.wheel_joint_ids,
                base.rims,
                base.full_input_matrix,
                base.constraint_jacobian,
            )
        else:
            self.speed_model = build_speed_model(self.model, base.wheels, base.tree_joint_ids)
            self.core = SpeedModelCore(
                self.model,
                self.speed_model,
                S,
                B,
                base.speed_velocity_indices,
                base.wheel_joint_ids,
                base.rims,
                base.full_input_matrix,
            )
        self._edge = self.core.edge
        # the two-wheeled base's torques from generalized forces (inverse_dynamics): its B is constant
        actuated_rows = [i for i in range(self.n_speeds) if i != base.layout.pitch]
        self._actuated_rows = np.array(actuated_rows)
        self._actuated_inverse = np.linalg.inv(B[actuated_rows])

    def _constant_choice(self) -> SpeedChoice:
        """The general evaluator's rows and speeds on a two-wheeled base: its own speeds, or raise."""
        base, model = self.base, self.model
        assert isinstance(base, RollingBase)  # _build asks only a two-wheeled base
        data = model.createData()
        G = contact_jacobian(rim_contacts(model, data, base.rims, pin.neutral(model)))
        wheel_v = [model.joints[j].idx_v for j in base.wheel_joint_ids]
        choice = choose_speeds(G, 2, wheel_v, "planar", 3, list(self.model.names[j] for j in base.wheel_joint_ids))
        if not np.array_equal(choice.independent_velocity, np.sort(base.speed_velocity_indices)) or not np.array_equal(
            np.sort(base.speed_velocity_indices), base.speed_velocity_indices
        ):
            raise URDFError(
                self.urdf_path,
                "the rolling contacts choose other speeds than the two-wheeled base",
                "wheel_joints",
                choice.independent_velocity.tolist(),
            )
        return choice

    def _extremities(self) -> tuple[int, ...]:
        """Frame ids of the end effectors and of the leaf joints that carry none and are not wheels."""
        model = self.model
        tips = [model.getFrameId(frame) for frame in self.end_effector_frames.values()]
        frames = model.frames
        carried = {frames[f].parentJoint for f in tips}
        parents = set(model.parents)
        wheels = set(self.wheel_joint_ids)
        tips += [
            model.getFrameId(model.names[j])
            for j in range(2, model.njoints)
            if j not in parents and j not in carried and j not in wheels
        ]
        return tuple(tips)

    # -- names and layout --------------------------------------------------------

    speed_names = property(lambda self: self.base.speed_names, doc="Speed names, ``(n_speeds,)``.")
    coordinate_names = property(lambda self: self.base.coordinates.names, doc="Coordinate names.")
    torque_names = property(lambda self: self.base.torque_names, doc="Torque names, ``(n_torques,)``.")
    n_speeds = property(lambda self: len(self.base.speed_names))
    n_torques = property(lambda self: len(self.base.torque_names))
    n_wheels = property(lambda self: len(self.wheel_joint_ids))
    root = property(lambda self: self.base.root, doc="``'planar'`` or ``'free_flyer'``.")
    layout = property(lambda self: self.base.layout, doc="Where things are in ``u`` and ``tau``: a SpeedLayout.")
    unactuated_speed = property(
        lambda self: self.base.layout.pitch, doc="Index in ``u`` of the passive pitch, or None (``layout.pitch``)."
    )
    pitch_coordinate = property(lambda self: self.base.pitch_coordinate)
    heading_coordinate = property(lambda self: self.base.heading_coordinate)
    position_coordinates = property(lambda self: self.base.position_coordinates)
    wheel_radius = property(lambda self: self.base.wheel_radius, doc="``R`` [m] (the mean rim radius).")
    track_width = property(
        lambda self: self.base.track_width, doc="``L`` [m]: between the (first two) wheels' contact points."
    )
    full_input_matrix = property(
        lambda self: self.base.full_input_matrix, doc="``B_full``, shape ``(nv, n_torques)``, read-only."
    )
    motor_mount_joint = property(lambda self: getattr(self.base, "motor_mount_joint", None))
    speed_velocity_indices = property(
        lambda self: self.base.speed_velocity_indices,
        doc="Pinocchio velocity index of each speed: ``u = v[speed_velocity_indices]``.",
    )
    reference_configuration = property(
        lambda self: (
            getattr(self.base, "reference_configuration", None)
            if hasattr(self.base, "choice")
            else self.configuration()
        ),
        doc="The stance at which the speeds were chosen (on the ground), ``(nq,)``.",
    )

    # -- positions -----------------------------------------------------------------

    def configuration(self, coordinates: Mapping[str, float] | None = None) -> np.ndarray:
        """Pinocchio configuration ``q`` (shape ``(model.nq,)``) from named coordinates; missing ones are 0.

        Names: :attr:`coordinate_names` (the root's, then one per joint: angles [rad],
        prismatic travel [m]).  On a free-flying root the wheels are not yet on the
        ground: :meth:`on_ground` puts them there.
        """
        return self.base.coordinates.configuration(coordinates)

    def coordinates(self, q: np.ndarray) -> dict[str, float]:
        """Named coordinates of ``q`` (angle pairs in ``(-pi, pi]``)."""
        return self.base.coordinates.values(self.check_configuration(q))

    def coordinate(self, q: np.ndarray, name: str) -> float:
        """One named coordinate of ``q`` (cheaper than :meth:`coordinates`)."""
        return self.base.coordinates.value(self.check_configuration(q), name)

    def coordinate_series(self, q: np.ndarray) -> np.ndarray:
        """Named coordinates of configurations ``q`` (shape ``(N, model.nq)``), angles unwrapped in time.

        Returns:
            shape ``(N, len(coordinate_names))``.
        """
        q = self._rows(q, self.model.nq, "q")
        return self.base.coordinates.series(q)

    def integrate(self, q: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """``q`` moved by the Pinocchio velocity ``S(q) u`` for ``dt`` seconds.

        Exact for constant ``u`` on a two-wheeled base (eqs. 8-11: a circular arc); first
        order in ``S``'s change otherwise, where :meth:`on_ground` removes the height drift.
        """
        q = self.check_configuration(q)
        u = checks.vector(u, self.n_speeds, "u")
        dt = checks.real(dt, "dt")
        return pin.integrate(self.model, q, self.core.velocity(q, u) * dt)

    def on_ground(self, q: np.ndarray) -> np.ndarray:
        """``q`` moved by the least change that puts every wheel on the ground.

        Minimum-norm Gauss-Newton over the entries the speed map solves for (a free flyer's
        height and tilt, the joints the contacts need), joint limits respected; ``q`` itself
        (a copy) on a two-wheeled base.

        Raises:
            RollingContactError: no such change exists from ``q``.
        """
        return self.core.on_ground(self.check_configuration(q)).copy()

    def check_configuration(self, q: np.ndarray, name: str = "q") -> np.ndarray:
        """Return ``q`` if it is a valid configuration, shape ``(model.nq,)``, or raise."""
        if self._edge.is_configuration(q):
            return q
        q = checks.vector(q, self.model.nq, name)
        if not pin.isNormalized(self.model, q, NORMALIZATION_TOLERANCE):
            raise InvalidInputError(
                name,
                "a normalized configuration (unit quaternion and (cos, sin) pairs; build "
                "it with configuration() or integrate())",
                "a configuration off the manifold",
            )
        return q

    def check_arguments(
        self, q: np.ndarray, u: np.ndarray, tau: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, u, tau)`` as :meth:`forward_dynamics` takes them, checked; or raise.

        Shapes ``(model.nq,)``, ``(n_speeds,)``, ``(n_torques,)``; each is
        returned as it is if it needs no conversion.
        """
        if self._edge.is_input(q, u, tau):
            return q, u, tau
        return (
            self.check_configuration(q),
            checks.vector(u, self.n_speeds, "u"),
            checks.vector(tau, self.n_torques, "tau"),
        )

    # -- speeds and contacts ------------------------------------------------------------

    def speed_map(self, q: np.ndarray) -> np.ndarray:
        """``S(q)``, shape ``(model.nv, n_speeds)``: ``v = S u`` rolls (read-only where constant)."""
        return self.core.speed_map(self.check_configuration(q))

    def velocity(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Pinocchio velocity ``v = S(q) u``, shape ``(model.nv,)``."""
        q, u = self.check_configuration(q), checks.vector(u, self.n_speeds, "u")
        return self.core.velocity(q, u)

    def admissible_speeds(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``u`` made to satisfy the set-aside rolling rows by the change of least kinetic energy.

        ``u`` itself (a copy) where every speed vector rolls (a two-wheeled base).
        """
        q, u = self.check_configuration(q), checks.vector(u, self.n_speeds, "u")
        return self.core.admissible_speeds(q, u)

    def contact_points(self, q: np.ndarray) -> np.ndarray:
        """Each wheel's contact point (the lowest point of its rim) [m], world frame, shape ``(n_wheels, 3)``."""
        return self.core.contact_points(self.check_configuration(q))

    def contact_heights(self, q: np.ndarray) -> np.ndarray:
        """Height of each contact point above the ground [m], shape ``(n_wheels,)``: zero on the ground."""
        return self.contact_points(q)[:, 2]

    def contact_forces(
        self, q: np.ndarray, u: np.ndarray, tau: np.ndarray, wrenches: Mapping[str, np.ndarray] | None = None
    ) -> np.ndarray:
        """The ground's force on each wheel under ``tau`` and ``wrenches``, shape ``(n_wheels, 3)`` [N].

        Rows (forward, lateral, normal) in each wheel's contact frame (forward: the axle
        crossed with the ground normal; lateral: the normal crossed with forward;
        normal: world z), at its contact point (:mod:`krang_dyn.model.ground_forces`).
        """
        q, u, tau = self.check_arguments(q, u, tau)
        pairs = self.frame_wrenches(wrenches)
        forces = self.core.input_matrix(q).dot(tau) + self.core.wrench_forces(q, pairs)
        udot = self.core.forward_dynamics(q, u, forces)
        return self.core.contact_forces(q, u, udot, tau, pairs)

    def rebuild(self) -> None:
        """Rebuild the derived models after editing ``model`` (e.g. its inertias).

        Raises:
            URDFError: an edited body the URDF loader would refuse, or gravity not along the ground's -z axis.
        """
        from krang_dyn.model.urdf import check_model_inertias  # the loader's physical checks, on the edited bodies

        check_model_inertias(self.model, self.urdf_path)
        self._check_gravity()
        self.data = self.model.createData()
        self._build()

    def _check_gravity(self) -> None:
        gravity = np.asarray(self.model.gravity.linear)
        if (
            not np.isfinite(gravity).all()
            or abs(gravity[0]) + abs(gravity[1]) > 1e-12 * max(1.0, abs(gravity[2]))
            or gravity[2] > 0
            or self.model.gravity.angular.any()
        ):
            raise URDFError(
                self.urdf_path,
                "gravity must act along the ground's -z axis (the rolling model keeps the wheels on horizontal ground)",
                "model.gravity",
                gravity.tolist(),
            )

    # -- left-hand side ---------------------------------------------------------

    # Each public method first offers its arguments to the compiled edge (krang_dyn.model._edge),
    # which evaluates those that need no conversion as the core would; for the rest (None) it
    # checks them here, raising the named error, and calls the core.

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Generalized inertia ``A(q) = S^T M S``, shape ``(n_speeds, n_speeds)``, symmetric positive definite."""
        A = self._edge.mass_matrix(q)
        return self.core.mass_matrix(self.check_configuration(q)) if A is None else A

    def coriolis_matrix(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``C(q, u) = S^T (C_pin(q, S u) S + M Sdot)``, shape ``(n_speeds, n_speeds)``.

        ``C u`` are the velocity-product terms and ``Adot - 2 C`` is
        skew-symmetric.  ``C`` is not unique; the projection of the full model's
        (Christoffel) matrix keeps the skew symmetry, which the speed model's
        own matrix would lose to the heading term of :mod:`krang_dyn.model.quasi_velocity`.
        """
        if not self._edge.is_state(q, u):
            q, u = self.check_configuration(q), checks.vector(u, self.n_speeds, "u")
        return self.core.coriolis_matrix(q, u)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """``Q(q) = S^T dV/dq`` [N or N m], shape ``(n_speeds,)``."""
        Q = self._edge.gravity(q)
        return self.core.gravity(self.check_configuration(q)) if Q is None else Q

    def nonlinear_effects(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``C(q, u) u + Q(q)``, shape ``(n_speeds,)``."""
        result = self._edge.nonlinear_effects(q, u)
        if result is None:
            q, u = self.check_configuration(q), checks.vector(u, self.n_speeds, "u")
            result = self.core.nonlinear_effects(q, u)
        return result

    def kinetic_energy(self, q: np.ndarray, u: np.ndarray) -> float:
        """``u^T A u / 2`` [J]."""
        u = checks.vector(u, self.n_speeds, "u")
        return 0.5 * float(u @ self.mass_matrix(q) @ u)

    def potential_energy(self, q: np.ndarray) -> float:
        """Gravitational potential energy ``V`` [J] (zero at the world origin's height)."""
        return float(pin.computePotentialEnergy(self.model, self.core.data, self.check_configuration(q)))

    # -- right-hand side ----------------------------------------------------------

    def input_matrix(self, q: np.ndarray) -> np.ndarray:
        """``B(q) = S^T B_full``, shape ``(n_speeds, n_torques)``: generalized forces of unit actuator torques.

        On a two-wheeled base it is constant (eqs. 47, 48, 51: row ``x`` is
        ``(tau_l + tau_r)/R``, row ``psi`` is ``L (tau_r - tau_l) / (2 R)``, on a balancing
        robot the motor mount row (``q_imu``) is ``-(tau_l + tau_r)``, and each joint row
        its own motor) and read-only.
        """
        return self.core.input_matrix(self.check_configuration(q))

    def ee_jacobian(self, q: np.ndarray, side: str, reference: str | pin.ReferenceFrame = "world") -> np.ndarray:
        """Jacobian of an end-effector frame, shape ``(6, n_speeds)``.

        Rows: linear velocity of the frame origin [m/s], then angular velocity
        [rad/s], in world-aligned axes (``reference="world"`` or
        ``pin.LOCAL_WORLD_ALIGNED``) or in the end-effector frame's axes (``"local"``,
        ``pin.LOCAL``), so that ``J u`` is its velocity (eqs. 55-56).
        """
        frame_id = self._end_effector_ids.get(side) if isinstance(side, str) else None
        pin_reference = _PIN_REFERENCE.get(reference) if isinstance(reference, str | pin.ReferenceFrame) else None
        if frame_id is not None and pin_reference is not None:
            jacobian = self._edge.frame_jacobian(q, frame_id, pin_reference)
            if jacobian is not None:
                return jacobian
        # the Python path: side, then q, then reference
        if frame_id is None:  # not a side: the check raises
            frame_id = self._end_effector_ids[checks.choice(side, tuple(self.end_effector_frames), "side")]
        q = self.check_configuration(q)
        return self.core.frame_jacobian(q, frame_id, self._reference(reference))

    def frame_jacobian(self, q: np.ndarray, frame: str, reference: str | pin.ReferenceFrame = "world") -> np.ndarray:
        """Jacobian of any frame of ``model`` (e.g. ``"torso"``), as :meth:`ee_jacobian`."""
        q = self.check_configuration(q)  # q, then reference, then frame
        pin_reference = self._reference(reference)
        return self.core.frame_jacobian(q, self.frame_id(frame), pin_reference)

    def frame_id(self, frame: str) -> int:
        """Pinocchio id of a frame of ``model`` by name, for :meth:`core.frame_jacobian`."""
        if not isinstance(frame, str) or not self.model.existFrame(frame):
            raise InvalidInputError("frame", "a frame name of the model", repr(frame))
        return self.model.getFrameId(frame)

    def with_payload(
        self, frame: str, mass: float, com: np.ndarray | None = None, inertia: np.ndarray | None = None
    ) -> WheeledRobot:
        """A new robot carrying a rigid payload held by ``frame``; this robot is unchanged.

        ``mass`` [kg]; ``com`` shape ``(3,)`` [m] and ``inertia`` shape ``(3, 3)`` [kg m^2]
        in the frame's axes.  See :func:`krang_dyn.model.payload.with_payload`.
        """
        return payload.with_payload(self, frame, mass, com, inertia)

    # -- inertial parameters and regressors (krang_dyn.model.inertial_parameters) ------

    def dynamic_parameters(self) -> np.ndarray:
        """``pi``, shape ``(10 (njoints - 1),)``: each body's ``model.inertias[j].toDynamicParameters()``, j = 1...

        (m [kg], m c [kg m] (3), the rotational inertia about the joint origin, joint axes
        [kg m^2] (xx, xy, yy, xz, yz, zz)), stacked in joint order.
        """
        return inertial_parameters.dynamic_parameters(self.model)

    def parameter_names(self) -> tuple[str, ...]:
        """One ``"<joint>.<parameter>"`` per entry of :meth:`dynamic_parameters`."""
        return inertial_parameters.parameter_names(self.model)

    def with_dynamic_parameters(self, parameters: np.ndarray) -> WheeledRobot:
        """A new robot whose bodies carry ``parameters`` (as :meth:`dynamic_parameters`); this one is unchanged."""
        return inertial_parameters.with_dynamic_parameters(self, parameters)

    def regressor(self, q: np.ndarray, u: np.ndarray, udot: np.ndarray) -> np.ndarray:
        """``Y(q, u, udot)``, shape ``(n_speeds, 10 (njoints - 1))``: ``A udot + C u + Q = Y pi``.

        ``pi`` is :meth:`dynamic_parameters`, so ``Y @ pi`` is
        ``inverse_dynamics(q, u, udot).generalized_forces`` (no input, no external wrench).
        Pinocchio's joint-torque regressor of the full model at ``v = S u``,
        ``vdot = S udot + Sdot u``, projected: ``S^T Y_pin``.  Linear in ``udot``.
        """
        if not (self._edge.is_state(q, u) and self._edge.is_state(q, udot)):
            q = self.check_configuration(q)
            u, udot = checks.vector(u, self.n_speeds, "u"), checks.vector(udot, self.n_speeds, "udot")
        return self.core.regressor(q, u, udot)

    def kinetic_energy_regressor(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``y_T``, shape ``(10 (njoints - 1),)``: ``kinetic_energy(q, u) = y_T @ pi`` [J]."""
        if not self._edge.is_state(q, u):
            q, u = self.check_configuration(q), checks.vector(u, self.n_speeds, "u")
        return self.core.kinetic_energy_regressor(q, u)

    def potential_energy_regressor(self, q: np.ndarray) -> np.ndarray:
        """``y_V``, shape ``(10 (njoints - 1),)``: ``potential_energy(q) = y_V @ pi`` [J]."""
        return self.core.potential_energy_regressor(self.check_configuration(q))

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
                raise InvalidInputError(
                    "wrenches",
                    f"keys that are end-effector sides {list(self.end_effector_frames)} or frame names of the model",
                    repr(key),
                )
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

    def rhs_terms(
        self, q: np.ndarray, tau: np.ndarray, wrenches: Mapping[str, np.ndarray] | None = None
    ) -> dict[str, np.ndarray]:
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
        terms = {"torques": core.input_matrix(q) @ tau}
        for side in SIDES:
            frame = self.end_effector_frames.get(side)
            wrench = np.zeros(6) if frame is None else wrenches.pop(frame, np.zeros(6))
            jacobian = (
                core.frame_jacobian(q, self._end_effector_ids[side]) if wrench.any() else np.zeros((6, self.n_speeds))
            )
            terms[f"{side}_force"] = jacobian[:3].T @ wrench[:3]
            terms[f"{side}_torque"] = jacobian[3:].T @ wrench[3:]
        terms["other_wrenches"] = core.wrench_forces(
            q, [(self.model.getFrameId(frame), wrench) for frame, wrench in wrenches.items()]
        )
        terms["gravity"] = -core.gravity(q)
        return terms

    # -- dynamics -------------------------------------------------------------------

    def forward_dynamics(
        self, q: np.ndarray, u: np.ndarray, tau: np.ndarray, wrenches: Mapping[str, np.ndarray] | None = None
    ) -> np.ndarray:
        """Accelerations ``udot`` (shape ``(n_speeds,)``) under torques ``tau`` and wrenches.

        ``udot = A^{-1} (B tau + J^T f - C u - Q)``: by Pinocchio's ABA on the
        speed model (quasi-velocity), its constrained ``forwardDynamics`` on the full
        model (projection), or the rolling contacts' constrained solve.

        Raises:
            RollingContactError: (rolling contacts) a wheel has no contact point (its axle
                vertical).
        """
        if wrenches is None:
            udot = self._edge.forward_dynamics(q, u, tau)
            if udot is not None:
                return udot
        q, u, tau = self.check_arguments(q, u, tau)
        forces = self.core.input_matrix(q).dot(tau)
        if wrenches is not None:
            forces += self.core.wrench_forces(q, self.frame_wrenches(wrenches))
        return self.core.forward_dynamics(q, u, forces)

    def inverse_dynamics(
        self, q: np.ndarray, u: np.ndarray, udot: np.ndarray, wrenches: Mapping[str, np.ndarray] | None = None
    ) -> InverseDynamics:
        """Generalized forces and actuator torques that produce ``udot``; see :class:`InverseDynamics`."""
        if not (self._edge.is_state(q, u) and self._edge.is_state(q, udot)):
            q = self.check_configuration(q)
            u, udot = checks.vector(u, self.n_speeds, "u"), checks.vector(udot, self.n_speeds, "udot")
        forces = self.core.inverse_dynamics(q, u, udot)
        if wrenches is not None:
            forces -= self.core.wrench_forces(q, self.frame_wrenches(wrenches))
        if self._actuated_inverse is not None:  # a constant B, square on the actuated rows
            torques = self._actuated_inverse @ forces[self._actuated_rows]
            residual = forces - self.core.input_matrix(q) @ torques
            residual[self._actuated_rows] = 0.0  # exact there by construction; drop round-off
        else:  # the best the motors can do: least squares
            B = self.core.input_matrix(q)
            torques = np.linalg.lstsq(B, forces, rcond=None)[0]
            residual = forces - B @ torques
        return InverseDynamics(forces, torques, residual)

    # -- batches ----------------------------------------------------------------------

    def forward_dynamics_batch(
        self, q: np.ndarray, u: np.ndarray, tau: np.ndarray, *, num_threads: int = 1
    ) -> np.ndarray:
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
        forces = np.array([self.core.input_matrix(row).dot(torques) for row, torques in zip(q, tau, strict=True)])
        return self.core.forward_dynamics_batch(q, u, forces, self._threads(num_threads))

    def inverse_dynamics_batch(
        self, q: np.ndarray, u: np.ndarray, udot: np.ndarray, *, num_threads: int = 1
    ) -> np.ndarray:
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
            suspects = np.flatnonzero(
                (np.abs(np.hypot(cosine, sine) - 1.0) > 0.5 * NORMALIZATION_TOLERANCE).any(axis=1)
            )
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

    def _reference(self, reference: str | pin.ReferenceFrame) -> pin.ReferenceFrame:
        pin_reference = _PIN_REFERENCE.get(reference) if isinstance(reference, str | pin.ReferenceFrame) else None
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
