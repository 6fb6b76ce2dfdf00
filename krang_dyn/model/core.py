"""The unchecked evaluation core of :class:`krang_dyn.model.robot.WheeledRobot`.

The robot's public methods check their arguments once and call this core; the
simulator, the controllers, the ground reactions and the derivatives, which
hold arrays that are already known to be good, call it directly
(``robot.core``).  Nothing here checks values: every ``q`` is a float64
configuration of the full model, shape ``(model.nq,)``, normalized; every
``u`` a float64 speed vector, shape ``(n_speeds,)``, in ``speed_names`` order;
generalized forces ``F`` shape ``(n_speeds,)``.  A wrong argument reaches
Pinocchio (which may raise) or gives a wrong number.  (On the speed-model path
``forward_dynamics``, the simulator's call, hands plain arrays to the compiled
edge, which tests only their layout, what C reads, and sets up the ABA there.)

Two cores, one per evaluation path of the robot, with the same methods:
:class:`SpeedModelCore` (Pinocchio's algorithms on the quasi-velocity model,
:mod:`krang_dyn.model.quasi_velocity`) and :class:`ProjectionCore` (the full
model's terms projected with ``S``).

Both have analytic derivatives (``analytic_derivatives`` is True): with ``S``
constant the reduced terms' derivatives are Pinocchio's full-model ones projected
with ``S``, exactly (:meth:`DynamicsCore.inverse_dynamics_derivatives`,
:meth:`DynamicsCore.forward_dynamics_derivatives`; the speed model's ABA
derivatives on the quasi-velocity path).  The general evaluator's core
(:mod:`krang_dyn.model.rolling_contacts`) has its own (``analytic_derivatives`` is
False there): exact in ``u`` and ``tau``, differenced along the tangent in ``q``.

Threads: every thread gets its own ``pinocchio.Data`` objects and, on the
quasi-velocity path, its own copy of the speed model, because that model
carries the turning term in its gravity (``g - xdot psidot y0``), which each
call writes.  One core is therefore safe to call from several threads at once,
with the same numbers as serially.  Results are fresh arrays.
"""

from __future__ import annotations

import threading
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin
import scipy.linalg.lapack

from krang_dyn.model.batch import BatchDynamics, StateLoops, build_batch_model
from krang_dyn.model.contacts import RimSet, Wheel, contact_geometry, rim_contacts
from krang_dyn.model.ground_forces import (
    axle_forces,
    constant_force_map,
    contact_force_map,
    force_solve,
    split_axle_forces,
)
from krang_dyn.model.quasi_velocity import SpeedModel
from krang_dyn.model.rolling_base import NORMALIZATION_TOLERANCE
from krang_dyn.model.speed_choice import SET_ASIDE_TOLERANCE

try:
    from krang_dyn.model import _edge
except ImportError:  # a source tree nobody built: correct, only slower
    _edge = None  # type: ignore[assignment]
    warnings.warn(
        "krang_dyn.model._edge is not built (it is compiled at install where a C compiler is found; "
        "reinstall with one to build it): the robots' public methods check and evaluate in Python "
        "alone, some 1.5 times slower",
        RuntimeWarning,
        stacklevel=1,
    )

WORLD = pin.LOCAL_WORLD_ALIGNED
"""Pinocchio reference frame of the Jacobians and wrenches: world-aligned axes at the frame origin."""

_WORLD_CONVENTION = pin.Convention.WORLD  # CRBA and ABA in this convention: same numbers, faster here

# Module-level names for the per-call algorithms: a call here costs a few microseconds, so
# the two attribute lookups of ``pin.aba`` are worth saving.
_aba, _crba, _rnea, _nle = pin.aba, pin.crba, pin.rnea, pin.nonLinearEffects
_gravity, _coriolis = pin.computeGeneralizedGravity, pin.computeCoriolisMatrix
_frame_jacobian = pin.computeFrameJacobian
_aba_derivatives = pin.computeABADerivatives

BASE_COORDINATE_COUNT = 5
"""Coordinates of the two-wheeled base before the tree's: ``x0, y0, psi, theta_l, theta_r``
(:data:`~krang_dyn.model.rolling_base.BASE_COORDINATES`)."""


class DynamicsCore(StateLoops):
    """What both paths share: the full model's per-thread data and its projected terms.

    The Coriolis matrix, frame Jacobians and wrench forces, all on the full model,
    projected with ``S``.

    Attributes:
        model: the full Pinocchio model (planar root, wheels, tree); shared, never written.
        n_speeds: number of speeds ``u``.
        S: the constant speed map, shape ``(model.nv, n_speeds)``, read-only.
        B: ``B = S^T B_full``, shape ``(n_speeds, n_torques)``, read-only.
        rims: the wheels' rims (:class:`~krang_dyn.model.contacts.Wheel`), for the contacts.
        rank_tolerance: as the general core's (every core has it): here no rolling row is set aside.
        edge: the compiled edge over this core (:mod:`krang_dyn.model._edge`), which
            the robot's public methods call first.
    """

    edge: _edge.Edge | RefusingEdge  # set by each path's constructor, once its fields are there

    analytic_derivatives = True
    """The derivatives of the reduced terms are exact here (``S`` constant):
    :meth:`forward_dynamics_derivatives` and :meth:`inverse_dynamics_derivatives`."""

    def __init__(
        self,
        model: pin.Model,
        speed_map: np.ndarray,
        input_matrix: np.ndarray,
        speed_velocity_indices: np.ndarray,
        wheel_joint_ids: Sequence[int],
        rims: Sequence[Wheel],
        full_input_matrix: np.ndarray,
    ) -> None:
        self.model = model
        self.rims = tuple(rims)
        self._rim_set = RimSet(model, self.rims)
        self.n_wheels = len(self.rims)
        self.rank_tolerance = SET_ASIDE_TOLERANCE
        self._no_set_aside = (np.zeros((0, speed_map.shape[1])), np.zeros(0))
        # wheels rigidly hung from a planar root: the ground forces' least-norm solve is the same everywhere
        self._constant_forces = self._constant_force_solve(speed_map, full_input_matrix)
        self.full_input_matrix = full_input_matrix
        self._inverse_track = 1.0 / _track(model, self.rims)
        self._root_frame = model.getFrameId(model.names[1])
        self.n_speeds = speed_map.shape[1]
        self.S = speed_map
        self._speed_map_t = np.ascontiguousarray(speed_map.T)
        self.B = input_matrix
        self._local = threading.local()
        # For a frame that no wheel carries, J S is J's speed columns (x, psi, tree joints):
        # S has ones there and its other entries sit in the wheel rows.
        self._speed_columns = np.asarray(speed_velocity_indices)
        wheels = set(wheel_joint_ids)
        self._on_wheels = frozenset(
            i for i, frame in enumerate(model.frames) if wheels & set(model.supports[frame.parentJoint])
        )
        # Pinocchio's velocity index of each coordinate, in coordinate order: the planar root's
        # (x, y, heading), the wheels', then the tree joints' in speed order.
        self._coordinate_velocity = np.concatenate(
            ([0, 1, 2], [model.joints[j].idx_v for j in wheel_joint_ids], self._speed_columns[2:])
        ).astype(int)
        # chart_columns: the base coordinates' change per (x, psi) displacement, but for the root's
        # rotation R(psi), and the root's tangent entries per (x, psi) it rotates
        self._chart_base = np.zeros((BASE_COORDINATE_COUNT, 2))
        self._chart_base[2:] = speed_map[self._coordinate_velocity[2:BASE_COORDINATE_COUNT], :2]
        self._root_speeds = speed_map[:2, :2].tolist()

    def _workspace(self):
        try:
            return self._local.workspace
        except AttributeError:  # this thread's first call
            self._local.workspace = self._new_workspace()
            return self._local.workspace

    def _new_workspace(self):
        raise NotImplementedError

    def _build_edge(self) -> _edge.Edge | RefusingEdge:
        """The compiled argument tests (:mod:`krang_dyn.model._edge`), without evaluation.

        Its ``is_configuration``, ``is_state`` and ``is_input`` test in C; every evaluation
        is refused (None), so the robot computes through this core.  A
        :class:`RefusingEdge` if the model has a joint whose normalization the
        edge cannot test (neither planar nor an unbounded revolute joint), or
        if the edge is not built.
        """
        return self._compiled_edge()

    def _compiled_edge(self, **evaluation: Any) -> _edge.Edge | RefusingEdge:
        """An edge with the tests of this model and the ``evaluation`` keywords of :class:`_edge.Edge`."""
        pairs = unit_norm_pairs(self.model)
        if pairs is None or _edge is None:
            return RefusingEdge()
        return _edge.Edge(
            nq=self.model.nq,
            n_speeds=self.n_speeds,
            n_torques=self.B.shape[1],
            pairs=pairs.ravel(),
            tolerance=NORMALIZATION_TOLERANCE,
            **evaluation,
        )

    @property
    def data(self) -> pin.Data:
        """This thread's ``pinocchio.Data`` of the full model.

        For callers that run their own Pinocchio algorithm on ``model``, e.g. ``centerOfMass``.
        """
        return self._workspace().data

    # -- each path's own terms: shapes as in the module docstring ------------------

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """``A(q)``, shape ``(n_speeds, n_speeds)``."""
        raise NotImplementedError

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """``Q(q)``, shape ``(n_speeds,)``."""
        raise NotImplementedError

    def nonlinear_effects(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``C(q, u) u + Q(q)``, shape ``(n_speeds,)``."""
        raise NotImplementedError

    def forward_dynamics(self, q: np.ndarray, u: np.ndarray, generalized_forces: np.ndarray) -> np.ndarray:
        """``udot = A^{-1} (F - C u - Q)``, shape ``(n_speeds,)``, for generalized forces ``F``."""
        raise NotImplementedError

    def inverse_dynamics(self, q: np.ndarray, u: np.ndarray, udot: np.ndarray) -> np.ndarray:
        """``F = A udot + C u + Q``, shape ``(n_speeds,)``."""
        raise NotImplementedError

    # -- shared: on the full model, projected with S ------------------------------

    def coriolis_matrix(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``C(q, u) = S^T C_pin(q, S u) S``, shape ``(n_speeds, n_speeds)``, on the full model."""
        S = self.S
        # ndarray.dot: on these small matrices it costs half of what the ``@`` operator does
        return self._speed_map_t.dot(_coriolis(self.model, self._workspace().data, q, S.dot(u))).dot(S)

    def frame_jacobian(self, q: np.ndarray, frame_id: int, reference: pin.ReferenceFrame = WORLD) -> np.ndarray:
        """``J_full(q) S`` of a frame of ``model``, shape ``(6, n_speeds)``.

        Rows: (linear; angular) velocity of the frame origin in ``reference`` axes
        (world-aligned by default).
        """
        jacobian = _frame_jacobian(self.model, self._workspace().data, q, frame_id, reference)
        if frame_id in self._on_wheels:
            return jacobian @ self.S
        return jacobian.take(self._speed_columns, axis=1)  # the wheel columns of J are zero

    def wrench_forces(self, q: np.ndarray, wrenches: Sequence[tuple[int, np.ndarray]]) -> np.ndarray:
        """``sum J_k^T f_k``, shape ``(n_speeds,)``, of ``(frame id, (6,) wrench)`` pairs.

        Each wrench: force [N]; torque [N m] at the frame origin, world-aligned axes.
        """
        total = np.zeros(self.n_speeds)
        for frame_id, wrench in wrenches:
            total += self.frame_jacobian(q, frame_id).T.dot(wrench)
        return total

    # -- regressors: the full model's, projected with S (Sdot = 0) -----------------------

    def regressor(self, q: np.ndarray, u: np.ndarray, udot: np.ndarray) -> np.ndarray:
        """``Y`` with ``A udot + C u + Q = Y pi``, shape ``(n_speeds, 10 (njoints - 1))``.

        ``S^T Y_pin(q, S u, S udot)``: Pinocchio's joint-torque regressor of the full model
        (every body, the wheels' included, in Pinocchio's parameter order), projected.
        """
        S = self.S
        return self._speed_map_t @ pin.computeJointTorqueRegressor(
            self.model, self._workspace().data, q, S.dot(u), S.dot(udot)
        )

    def kinetic_energy_regressor(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``y_T`` with ``T(q, u) = y_T pi`` [J], shape ``(10 (njoints - 1),)``."""
        return pin.computeKineticEnergyRegressor(self.model, self._workspace().data, q, self.S.dot(u)).copy()

    def potential_energy_regressor(self, q: np.ndarray) -> np.ndarray:
        """``y_V`` with ``V(q) = y_V pi`` [J], shape ``(10 (njoints - 1),)``."""
        return pin.computePotentialEnergyRegressor(self.model, self._workspace().data, q).copy()

    # -- derivatives: S constant, so the full model's, projected, are exact ------------------

    def coordinate_tangent(self, q: np.ndarray) -> np.ndarray:
        """``T``, shape ``(model.nv, n_coordinates)``: the tangent displacement ``dv = T dc`` of a coordinate change.

        Coordinates in the two-wheeled base's order (``x0, y0, psi, theta_l, theta_r``, the tree's).
        Pinocchio's planar root moves in its own axes, so the root block is ``R(psi)^T``; every
        other coordinate is a tangent entry.  ``T`` is orthogonal: ``T^T`` maps back.  A
        row-vector derivative along the tangent, ``D`` (``(..., nv)``), is ``D @ T`` along the
        coordinates.
        """
        T = np.zeros((self.model.nv, len(self._coordinate_velocity)))
        T[self._coordinate_velocity, np.arange(len(self._coordinate_velocity))] = 1.0
        cos_psi, sin_psi = q[2], q[3]
        T[0, 0], T[0, 1] = cos_psi, sin_psi
        T[1, 0], T[1, 1] = -sin_psi, cos_psi
        return T

    def chart_columns(self, q: np.ndarray, d_dc: np.ndarray) -> np.ndarray:
        """A derivative along the coordinates, shape ``(rows, n_coordinates)``, along the chart instead.

        The chart displacement ``delta`` (one entry per speed) moves the coordinates by
        ``dc = T^T S delta`` (:meth:`coordinate_tangent`), so the result is ``d_dc T^T S``, shape
        ``(rows, n_speeds)``.  Only the base's block is a product: the tree's coordinates are its
        speeds' displacements.
        """
        cos_psi, sin_psi = q.item(2), q.item(3)
        (a, b), (c, d) = self._root_speeds
        base = self._chart_base.copy()  # the base coordinates' change per (x, psi) displacement
        # the root moves in its own axes: its world displacement is R(psi) times its tangent one
        base[0, 0], base[0, 1] = cos_psi * a - sin_psi * c, cos_psi * b - sin_psi * d
        base[1, 0], base[1, 1] = sin_psi * a + cos_psi * c, sin_psi * b + cos_psi * d
        result = np.empty((d_dc.shape[0], self.n_speeds))
        result[:, :2] = d_dc[:, :BASE_COORDINATE_COUNT].dot(base)
        result[:, 2:] = d_dc[:, BASE_COORDINATE_COUNT:]
        return result

    def inverse_dynamics_derivatives(
        self, q: np.ndarray, u: np.ndarray, udot: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Jacobians of ``F(q, u, udot) = S^T rnea(q, S u, S udot)``: ``(dF/dc, dF/du, A)``.

        Shapes ``(n_speeds, n_coordinates)`` (coordinate order as :meth:`coordinate_tangent`),
        ``(n_speeds, n_speeds)``, ``(n_speeds, n_speeds)``; from Pinocchio's
        ``computeRNEADerivatives`` along its tangent, mapped by :meth:`coordinate_tangent`.
        """
        S = self.S
        dq, dv, da = pin.computeRNEADerivatives(self.model, self._workspace().data, q, S.dot(u), S.dot(udot))
        M = np.triu(da) + np.triu(da, 1).T  # Pinocchio fills only the upper triangle here
        St = self._speed_map_t
        return St @ dq @ self.coordinate_tangent(q), St @ dv @ S, St @ M @ S

    def forward_dynamics_derivatives(
        self, q: np.ndarray, u: np.ndarray, generalized_forces: np.ndarray, base_columns: int = 0
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``udot`` and its derivatives at fixed generalized forces ``F``: ``(udot, d_dq, d_du, A_inverse)``.

        Shapes ``(n,)``, ``(n, base_columns + n - 2)``, ``(n, n)``, ``(n, n)``.  The columns of
        ``d_dq`` are the base's coordinates (``base_columns``: all
        :data:`BASE_COORDINATE_COUNT` of them, or 0 for none) then one per tree joint, in speed
        order.  Here: the projected RNEA derivatives (:meth:`inverse_dynamics_derivatives`) and
        one Cholesky factorization of ``A`` (LAPACK directly, without scipy's per-call
        finiteness scans).
        """
        if base_columns not in (0, BASE_COORDINATE_COUNT):
            raise ValueError(f"base_columns must be 0 or {BASE_COORDINATE_COUNT}, not {base_columns}")
        udot = self.forward_dynamics(q, u, generalized_forces)
        d_dq, d_du, A = self.inverse_dynamics_derivatives(q, u, udot)
        factor, info = scipy.linalg.lapack.dpotrf(A, lower=False, clean=False)
        if info != 0:
            raise np.linalg.LinAlgError(f"the mass matrix is not positive definite (LAPACK dpotrf info {info})")

        def solve(rhs: np.ndarray) -> np.ndarray:
            return scipy.linalg.lapack.dpotrs(factor, rhs, lower=False)[0]

        return (
            udot,
            -solve(d_dq)[:, BASE_COORDINATE_COUNT - base_columns :],
            -solve(d_du),
            solve(np.eye(self.n_speeds)),
        )

    # -- the rolling base: S constant, the wheels always on the ground ------------------------

    def speed_map(self, q: np.ndarray) -> np.ndarray:
        """``S``, shape ``(model.nv, n_speeds)``: constant (read-only)."""
        return self.S

    def input_matrix(self, q: np.ndarray) -> np.ndarray:
        """``B = S^T B_full``, shape ``(n_speeds, n_torques)``: constant (read-only)."""
        return self.B

    def velocity(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``v = S u``, shape ``(model.nv,)``."""
        return self.S.dot(u)

    def velocity_drift(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``Sdot u``, shape ``(model.nv,)``: zero, ``S`` is constant (``vdot = S udot``)."""
        return np.zeros(self.model.nv)

    def _constant_force_solve(
        self, speed_map: np.ndarray, full_input_matrix: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """The ground forces' ``(solve, D_tau)`` where they do not depend on the configuration, else None.

        Compared at two unrelated configurations, to 1e-13 (wheels hung rigidly from a planar root).
        """
        model = self.model
        data = model.createData()
        found = []
        for q in (pin.neutral(model), pin.integrate(model, pin.neutral(model), np.linspace(-0.7, 0.9, model.nv))):
            M = pin.crba(model, data, q, pin.Convention.WORLD)
            geometry = contact_geometry(model, data, self._rim_set, q)
            solve = force_solve(model, data, geometry, q, M, speed_map, full_input_matrix)
            found.append((solve.solve, solve.D_tau))
        (first, D_tau), (second, _) = found
        if np.abs(first - second).max() > 1e-13 * max(1.0, float(np.abs(first).max())):
            return None
        return first, D_tau

    def set_aside_constraints(self, q: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(E, e)`` of shapes ``(0, n_speeds)``, ``(0,)``: a constant speed map solves every rolling row."""
        return self._no_set_aside[0].copy(), self._no_set_aside[1].copy()

    def on_ground(self, q: np.ndarray) -> np.ndarray:
        """``q`` itself: a planar root keeps the wheels on the ground."""
        return q

    def admissible_speeds(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``u`` itself (a copy): every speed vector rolls."""
        return u.copy()

    def constrain(self, q: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """``(q, u, 0.0)``: nothing drifts off the ground."""
        return q, u, 0.0

    def contact_points(self, q: np.ndarray) -> np.ndarray:
        """Contact points [m], world frame, shape ``(2, 3)``."""
        return np.array([c.point for c in rim_contacts(self.model, self._workspace().data, self.rims, q)])

    def contact_forces(
        self,
        q: np.ndarray,
        u: np.ndarray,
        udot: np.ndarray,
        tau: np.ndarray,
        wrenches: Sequence[tuple[int, np.ndarray]] = (),
    ) -> np.ndarray:
        """The ground's force on each wheel, shape ``(2, 3)`` (forward, lateral, normal) [N].

        :func:`~krang_dyn.model.ground_forces.axle_forces` (the lateral total split by load); ``tau``
        enters through ``udot``, the motion's answer under it.
        """
        S = self.S
        forces = axle_forces(
            self.model,
            self._workspace().data,
            S.dot(u),
            S.dot(udot),
            q,
            self._inverse_track,
            self._root_frame,
            wrenches,
        )
        return split_axle_forces(forces)

    def contact_force_map(
        self, q: np.ndarray, u: np.ndarray, wrenches: Sequence[tuple[int, np.ndarray]] = ()
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The ground forces as an affine map of ``(udot, tau)`` (:func:`.ground_forces.contact_force_map`).

        The lateral rows split the total equally (the least-norm choice of the indeterminate part).
        """
        if self._constant_forces is not None:
            solve, D_tau = self._constant_forces
            return constant_force_map(
                self.model, self._workspace().data, solve, D_tau, q, self.S.dot(u), self.S, wrenches
            )
        return contact_force_map(
            self.model,
            self._workspace().data,
            self._rim_set,
            q,
            self.S.dot(u),
            self.S,
            np.zeros(self.model.nv),
            self.full_input_matrix,
            wrenches,
        )


class _SpeedWorkspace:
    """One thread's Pinocchio objects: full-model data, a speed model of its own and its data."""

    def __init__(self, model: pin.Model, speed: SpeedModel, batch_model: pin.Model) -> None:
        self.data = model.createData()
        self.speed_model = pin.Model(speed.model)  # a copy: its gravity is written on every call
        self.speed_data = self.speed_model.createData()
        self.gravity_linear = self.speed_model.gravity.linear  # a view into the copy
        self.q = np.zeros(self.speed_model.nq)  # the speed configuration (0, 0, tree joints)
        self.q_tree = self.q[2:]
        self.batch = BatchDynamics(batch_model, speed.tree_q)


def _edge_factory(local: threading.local, model: pin.Model, speed: SpeedModel, batch_model: pin.Model):
    """The compiled edge's factory: this thread's objects, from the workspace the core uses too.

    A closure over what it needs rather than a method of the core, so that the
    edge, which the core holds, holds no reference back to it: a dropped robot
    is freed at once, without waiting for the cycle collector.
    """

    def factory() -> tuple[pin.Model, pin.Data, np.ndarray, np.ndarray, pin.Data]:
        try:
            w = local.workspace
        except AttributeError:  # this thread's first call (as DynamicsCore._workspace)
            w = local.workspace = _SpeedWorkspace(model, speed, batch_model)
        local.edge = (w.speed_model, w.speed_data, w.q, w.gravity_linear, w.data)
        return local.edge

    return factory


class SpeedModelCore(DynamicsCore):
    """The quasi-velocity path: CRBA, RNEA, ABA and their derivatives on the speed model.

    Batches go through Pinocchio's parallel ABA and RNEA (:mod:`krang_dyn.model.batch`).
    """

    def __init__(
        self,
        model: pin.Model,
        speed: SpeedModel,
        speed_map: np.ndarray,
        input_matrix: np.ndarray,
        speed_velocity_indices: np.ndarray,
        wheel_joint_ids: Sequence[int],
        rims: Sequence[Wheel],
        full_input_matrix: np.ndarray,
    ) -> None:
        super().__init__(
            model, speed_map, input_matrix, speed_velocity_indices, wheel_joint_ids, rims, full_input_matrix
        )
        self._speed = speed
        self._gravity_y, self._gravity_z = float(speed.gravity[1]), float(speed.gravity[2])
        self._tree_q = _as_slice(speed.tree_q)
        self._batch_model = build_batch_model(speed.model)
        self.edge = self._build_edge()  # forward_dynamics, the simulator's call, also sets up its ABA there

    def _new_workspace(self) -> _SpeedWorkspace:
        return _SpeedWorkspace(self.model, self._speed, self._batch_model)

    def _build_edge(self) -> _edge.Edge | RefusingEdge:
        """The compiled edge over this core: :mod:`krang_dyn.model._edge`.

        It accepts arguments that need no conversion and evaluates them with the
        very Pinocchio calls of this core's methods (the same numbers; ``B tau``
        is summed in its own order); for anything else it returns None.  A
        :class:`RefusingEdge` as in :meth:`DynamicsCore._build_edge`.
        """
        frames = range(len(self.model.frames))
        return self._compiled_edge(
            local=self._local,
            factory=_edge_factory(self._local, self.model, self._speed, self._batch_model),
            model=self.model,
            functions=(_aba, _crba, _nle, _gravity, _frame_jacobian, _aba_derivatives),
            convention=_WORLD_CONVENTION,
            tree_q=np.arange(self.model.nq)[self._tree_q],
            input_matrix=self.B,
            speed_columns=self._speed_columns,
            on_wheels=np.array([i in self._on_wheels for i in frames], dtype=bool),
            gravity_y=self._gravity_y,
        )

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """``A(q)``, shape ``(n_speeds, n_speeds)``."""
        w = self._workspace()
        w.q_tree[:] = q[self._tree_q]
        return _crba(w.speed_model, w.speed_data, w.q, _WORLD_CONVENTION)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """``Q(q)``, shape ``(n_speeds,)``."""
        w = self._workspace()
        w.gravity_linear[1] = self._gravity_y  # no turning term
        w.q_tree[:] = q[self._tree_q]
        return _gravity(w.speed_model, w.speed_data, w.q)

    def nonlinear_effects(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``C(q, u) u + Q(q)``, shape ``(n_speeds,)``."""
        w = self._workspace()
        w.gravity_linear[1] = self._gravity_y - u.item(0) * u.item(1)
        w.q_tree[:] = q[self._tree_q]
        return _nle(w.speed_model, w.speed_data, w.q, u)

    def forward_dynamics(self, q: np.ndarray, u: np.ndarray, generalized_forces: np.ndarray) -> np.ndarray:
        """``udot = A^{-1} (F - C u - Q)``, shape ``(n_speeds,)``, by ABA.

        ``F``: generalized forces, shape ``(n_speeds,)`` (e.g. ``B tau + J^T f``).
        """
        udot = self.edge.accelerations(q, u, generalized_forces)  # the same call, set up in C
        if udot is None:  # arrays the compiled path does not take (e.g. strided views)
            w = self._workspace()
            w.gravity_linear[1] = self._gravity_y - u.item(0) * u.item(1)
            w.q_tree[:] = q[self._tree_q]
            udot = _aba(w.speed_model, w.speed_data, w.q, u, generalized_forces, _WORLD_CONVENTION)
        return udot

    def inverse_dynamics(self, q: np.ndarray, u: np.ndarray, udot: np.ndarray) -> np.ndarray:
        """``F = A udot + C u + Q``, shape ``(n_speeds,)``, by RNEA."""
        w = self._workspace()
        w.gravity_linear[1] = self._gravity_y - u.item(0) * u.item(1)
        w.q_tree[:] = q[self._tree_q]
        return _rnea(w.speed_model, w.speed_data, w.q, u, udot)

    def forward_dynamics_derivatives(
        self, q: np.ndarray, u: np.ndarray, generalized_forces: np.ndarray, base_columns: int = 0
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``udot`` and its derivatives at fixed ``F``.

        Returns ``(udot, d_dq, d_du, A_inverse)``: shapes ``(n,)``,
        ``(n, base_columns + n - 2)``, ``(n, n)``, ``(n, n)``.  The columns of
        ``d_dq`` are ``base_columns`` zero columns (coordinates the dynamics do
        not depend on, e.g. the base's position, heading and wheel angles) then
        one per tree joint, in speed order.

        Pinocchio's ``computeABADerivatives`` holds the model's gravity fixed,
        but the turning term ``g_y = g_y0 - xdot psidot`` moves with ``u``.
        ``Q`` is linear in gravity, so ``d udot / d g_y = -A^{-1} Q_y`` with
        ``Q_y`` the generalized gravity of a unit gravity along y0, and
        ``d g_y / d(xdot, psidot) = -(psidot, xdot)``: the correction adds
        ``A^{-1} Q_y psidot`` to the ``xdot`` column and ``A^{-1} Q_y xdot`` to
        the ``psidot`` one.
        """
        return self._speed_derivatives(q, u, generalized_forces, base_columns)

    def forward_dynamics_chart_derivatives(
        self, q: np.ndarray, u: np.ndarray, generalized_forces: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(udot, d_ddelta, d_du, A_inverse)``, each ``(n,)`` or ``(n, n)``: the position columns on the chart.

        The numbers of :meth:`forward_dynamics_derivatives` followed by :meth:`chart_columns`,
        without building the coordinates' columns: the dynamics do not depend on the base's
        coordinates, so the chart's two base columns (forward, heading) are zero and the tree's
        are the tree joints' own.  For callers that evaluate it at every knot of a horizon
        (:mod:`krang_dyn.ocp`): arguments as the core's other methods take them, unchecked.
        """
        n = self.n_speeds
        f_x = np.zeros((n, 2 * n))
        udot, a_inverse = self._aba_derivatives_into(q, u, generalized_forces, f_x[:, 2:n], f_x[:, n:])
        assert udot is not None
        return udot, f_x[:, :n], f_x[:, n:], a_inverse

    def forward_dynamics_state_derivatives(
        self, q: np.ndarray, u: np.ndarray, generalized_forces: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``([d_ddelta, d_du], A_inverse)``: the chart's and the speeds' columns side by side, ``(n, 2 n)``.

        :meth:`forward_dynamics_chart_derivatives`'s Jacobians as an optimal control problem's
        state Jacobian, without ``udot``.
        """
        n = self.n_speeds
        f_x = np.zeros((n, 2 * n))
        _, a_inverse = self._aba_derivatives_into(q, u, generalized_forces, f_x[:, 2:n], f_x[:, n:], False)
        return f_x, a_inverse

    def forward_dynamics_state_derivatives_into(
        self, q: np.ndarray, u: np.ndarray, generalized_forces: np.ndarray, f_x: np.ndarray, f_tau: np.ndarray
    ) -> None:
        """:meth:`forward_dynamics_state_derivatives` written into ``f_x`` ``(n, 2 n)`` and ``f_tau = A^{-1} B``.

        For an optimal control knot's ``Fx`` and ``Fu`` (views of Crocoddyl's data): the compiled
        edge's ``state_derivatives_into`` makes the same Pinocchio calls and writes the results in
        C, without the intermediate arrays (the sums ``A^{-1} Q_y`` and ``A^{-1} B`` in its own
        order: the same numbers to round-off); arrays it does not take go through
        :meth:`_aba_derivatives_into`.  ``f_x``'s first two columns (the chart's forward and
        heading entries, on which the dynamics do not depend) are not written: the caller keeps
        zeros there.  ``f_tau`` is ``(n, n_torques)``.
        """
        if self.edge.state_derivatives_into(q, u, generalized_forces, f_x, f_tau) is None:
            n = self.n_speeds
            _, a_inverse = self._aba_derivatives_into(q, u, generalized_forces, f_x[:, 2:n], f_x[:, n:], False)
            f_tau[:] = a_inverse.dot(self.B)

    def _speed_derivatives(
        self, q: np.ndarray, u: np.ndarray, generalized_forces: np.ndarray, zero_columns: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(udot, d_dq, d_du, A_inverse)`` with ``zero_columns`` zero columns before the tree's in ``d_dq``."""
        n = self.n_speeds
        d_dq, d_du = np.zeros((n, zero_columns + n - 2)), np.empty((n, n))
        udot, a_inverse = self._aba_derivatives_into(q, u, generalized_forces, d_dq[:, zero_columns:], d_du)
        assert udot is not None
        return udot, d_dq, d_du, a_inverse

    def _aba_derivatives_into(
        self,
        q: np.ndarray,
        u: np.ndarray,
        generalized_forces: np.ndarray,
        d_tree: np.ndarray,
        d_du: np.ndarray,
        accelerations: bool = True,
    ) -> tuple[np.ndarray | None, np.ndarray]:
        """``(udot or None, A_inverse)``, Pinocchio's ABA derivatives with the turning term's correction.

        The tree joints' position columns go into ``d_tree`` ``(n, n - 2)``, ``d udot / d u``
        into ``d_du`` ``(n, n)``.
        """
        w = self._workspace()
        w.q_tree[:] = q[self._tree_q]
        gravity = w.gravity_linear
        gravity[1], gravity[2] = 1.0, 0.0  # gravity[0] is 0: the robot checks that gravity is along -z
        gravity_y = _gravity(w.speed_model, w.speed_data, w.q)  # a fresh array
        xdot, psidot = u.item(0), u.item(1)
        gravity[1], gravity[2] = self._gravity_y - xdot * psidot, self._gravity_z
        # Pinocchio's outputs (views of Data: copied, so that the next call leaves them alone)
        # (Pinocchio 4 fills both triangles of A^{-1}; the tests hold it to the reference.)
        ddq_dq, ddq_dv, minv = _aba_derivatives(w.speed_model, w.speed_data, w.q, u, generalized_forces)
        a_inverse = minv.copy()
        d_du[:] = ddq_dv
        d_tree[:] = ddq_dq[:, 2:]
        correction = a_inverse.dot(gravity_y)
        d_du[:, 0] += psidot * correction  # two column updates: np.outer costs several times more here
        d_du[:, 1] += xdot * correction
        return (w.speed_data.ddq.copy() if accelerations else None), a_inverse

    def forward_dynamics_batch(
        self, q: np.ndarray, u: np.ndarray, generalized_forces: np.ndarray, num_threads: int = 1
    ) -> np.ndarray:
        """``udot`` of N states, shape ``(N, n_speeds)`` (:mod:`krang_dyn.model.batch`)."""
        return self._workspace().batch.forward_dynamics(q, u, generalized_forces, num_threads)

    def inverse_dynamics_batch(
        self, q: np.ndarray, u: np.ndarray, udot: np.ndarray, num_threads: int = 1
    ) -> np.ndarray:
        """Generalized forces ``A udot + C u + Q`` of N states, shape ``(N, n_speeds)``."""
        return self._workspace().batch.inverse_dynamics(q, u, udot, num_threads)

    def nonlinear_effects_batch(self, q: np.ndarray, u: np.ndarray, num_threads: int = 1) -> np.ndarray:
        """``C u + Q`` of N states, shape ``(N, n_speeds)``."""
        return self._workspace().batch.nonlinear_effects(q, u, num_threads)

    def gravity_batch(self, q: np.ndarray, num_threads: int = 1) -> np.ndarray:
        """``Q`` of N configurations, shape ``(N, n_speeds)``."""
        return self._workspace().batch.gravity(q, num_threads)


class _FullWorkspace:
    def __init__(self, model: pin.Model) -> None:
        self.data = model.createData()


class ProjectionCore(DynamicsCore):
    """The projection path, for wheels the speed model cannot hold exactly.

    The full model's terms projected with ``S``; forward dynamics by Pinocchio's
    constrained ``forwardDynamics`` with the rolling constraints ``G vdot = 0``
    (exact for a constant ``S``).  Batches are loops.
    """

    def __init__(
        self,
        model: pin.Model,
        speed_map: np.ndarray,
        input_matrix: np.ndarray,
        speed_velocity_indices: np.ndarray,
        wheel_joint_ids: Sequence[int],
        rims: Sequence[Wheel],
        full_input_matrix: np.ndarray,
        constraint_jacobian: np.ndarray,
    ) -> None:
        super().__init__(
            model, speed_map, input_matrix, speed_velocity_indices, wheel_joint_ids, rims, full_input_matrix
        )
        S = speed_map
        # Any full-model force whose projection is F: S (S^T S)^-1 F.
        self._lift = S @ np.linalg.inv(S.T @ S)
        self._constraint_jacobian = np.ascontiguousarray(constraint_jacobian)
        self._no_drift = np.zeros(constraint_jacobian.shape[0])
        self.edge = self._build_edge()

    def _new_workspace(self) -> _FullWorkspace:
        return _FullWorkspace(self.model)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """``A = S^T M S``."""
        S = self.S
        return self._speed_map_t @ pin.crba(self.model, self._workspace().data, q, _WORLD_CONVENTION) @ S

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """``Q = S^T g``."""
        return self._speed_map_t @ pin.computeGeneralizedGravity(self.model, self._workspace().data, q)

    def nonlinear_effects(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``C u + Q = S^T h(q, S u)``."""
        return self._speed_map_t @ pin.nonLinearEffects(self.model, self._workspace().data, q, self.S @ u)

    def forward_dynamics(self, q: np.ndarray, u: np.ndarray, generalized_forces: np.ndarray) -> np.ndarray:
        """``udot`` from the full model's constrained dynamics."""
        vdot = pin.forwardDynamics(
            self.model,
            self._workspace().data,
            q,
            self.S @ u,
            self._lift @ generalized_forces,
            self._constraint_jacobian,
            self._no_drift,
        )
        return vdot[self._speed_columns]

    def inverse_dynamics(self, q: np.ndarray, u: np.ndarray, udot: np.ndarray) -> np.ndarray:
        """``S^T rnea(q, S u, S udot)``."""
        S = self.S
        return self._speed_map_t @ pin.rnea(self.model, self._workspace().data, q, S @ u, S @ udot)


class RefusingEdge:
    """An edge that accepts nothing: for a model with a quaternion joint, or a tree whose edge is not built.

    Every method of :class:`krang_dyn.model._edge.Edge` returns None here (or
    False), so the robot takes its Python path, which checks and converts
    each argument and raises the named error of :mod:`krang_dyn.errors`.
    """

    def forward_dynamics(self, q: object, u: object, tau: object) -> None:
        """Refuse: None."""
        return None

    def accelerations(self, q: object, u: object, generalized_forces: object) -> None:
        """Refuse: None."""
        return None

    def rk4_step(
        self, q: object, u: object, forces: object, dt: float, k1: object, v1: object, context: object
    ) -> None:
        """Refuse: None."""
        return None

    def state_derivatives_into(
        self, q: object, u: object, generalized_forces: object, f_x: object, f_tau: object
    ) -> None:
        """Refuse: None."""
        return None

    def mass_matrix(self, q: object) -> None:
        """Refuse: None."""
        return None

    def gravity(self, q: object) -> None:
        """Refuse: None."""
        return None

    def nonlinear_effects(self, q: object, u: object) -> None:
        """Refuse: None."""
        return None

    def frame_jacobian(self, q: object, frame_id: object, reference: object) -> None:
        """Refuse: None."""
        return None

    def is_configuration(self, q: object) -> bool:
        """Refuse: False."""
        return False

    def is_state(self, q: object, u: object) -> bool:
        """Refuse: False."""
        return False

    def is_input(self, q: object, u: object, tau: object) -> bool:
        """Refuse: False."""
        return False


def _track(model: pin.Model, rims: Sequence[Wheel]) -> float:
    """Distance between the two rims' centres [m] (the track width ``L``), at the neutral configuration."""
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    centres = [data.oMi[rim.joint_id].act(rim.centre) for rim in rims]
    return float(np.linalg.norm(centres[0] - centres[1]))


def unit_norm_pairs(model: pin.Model) -> np.ndarray | None:
    """Indices of the ``(cos, sin)`` pairs of ``q`` that ``pinocchio.isNormalized`` tests.

    Returns:
        shape ``(k, 2)``, one row per planar or unbounded revolute joint, in joint
        order; None if ``model`` has a joint normalized otherwise (a quaternion).
    """
    pairs = []
    for joint in model.joints[1:]:
        if joint.nq == joint.nv:
            continue
        if joint.nq == 2 and joint.nv == 1:  # an unbounded revolute joint
            pairs.append((joint.idx_q, joint.idx_q + 1))
        elif joint.shortname() == "JointModelPlanar":  # (x, y, cos, sin)
            pairs.append((joint.idx_q + 2, joint.idx_q + 3))
        else:
            return None
    return np.array(pairs, dtype=np.intp).reshape(-1, 2)


def _as_slice(indices: np.ndarray) -> slice | np.ndarray:
    """A slice for consecutive indices (a cheaper copy), else the indices themselves."""
    if len(indices) and (np.diff(indices) == 1).all():
        return slice(int(indices[0]), int(indices[-1]) + 1)
    return indices
