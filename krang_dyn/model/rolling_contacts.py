r"""The general evaluator: rolling contacts anywhere in the tree, speed map ``S(q)``.

The contacts and their Jacobian ``G(q)`` are :mod:`.contacts`'; which rows the
speed map solves and which velocity entries are the speeds, :mod:`.speed_choice`'s:

    v = S(q) u,   S = P_i^T - P_d^T G_{R,d}^{-1} G_{R,i},   Sdot u = -P_d^T G_{R,d}^{-1} Gdot_R v.

The reduced equations are

    A udot + C u + Q = B tau + J^T f + E^T lambda,     E udot = -e,

with ``A = S^T M S``, ``C u = S^T (C_pin v + M Sdot u)``, ``Q = S^T g``,
``B = S^T B_full``, and for the set-aside rows ``E = G_D S``,
``e = G_D Sdot u + Gdot_D v``.  Along the directions in which ``E`` is below
:data:`~krang_dyn.model.speed_choice.SET_ASIDE_TOLERANCE` (always, for rigidly
redundant rows; within a millimetre of the mirror-symmetric stance, for Upkie's
lateral rows) the rows carry no force and are not enforced: the wheels are taken
as coaxial, and the contacts may scrub along them at most that tolerance times the
speeds.  When such a direction starts to carry force, :meth:`RollingContactsCore.constrain`
puts the speeds on it; where that would take more kinetic energy than
:data:`IMPULSE_TOLERANCE` (turning while the legs part), ideal rolling needs an
impulse there: :class:`~krang_dyn.errors.RollingContactError`.

With a constant speed map (wheels hanging rigidly from a planar root: Krang,
TIAGo) ``Sdot = 0``, every set-aside row vanishes and this evaluator gives the
projection's numbers (the tests hold the others to it).

**On the ground.**  The normal rows are holonomic: a configuration is put on the
ground (every contact height zero) by :func:`put_on_ground`, a minimum-norm
Gauss-Newton iteration over the entries the speed map solves for (the root's
height and tilt, and the joints the contacts need), within the joint limits.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin
import scipy.linalg.lapack

from krang_dyn.errors import RollingContactError

if TYPE_CHECKING:
    from krang_dyn.model import _edge
from krang_dyn.model.batch import StateLoops
from krang_dyn.model.contacts import (
    ROW_KINDS,
    ContactGeometry,
    ContactKinematics,
    RimSet,
    Wheel,
    contact_drift,
    contact_geometry,
    contact_rates,
    rim_contacts,
)
from krang_dyn.model.core import WORLD, RefusingEdge
from krang_dyn.model.ground_forces import ForceSolve, force_offset, force_solve
from krang_dyn.model.speed_choice import SET_ASIDE_TOLERANCE, SpeedChoice

GROUND_TOLERANCE = 1e-12
"""Largest contact height [m] that :func:`put_on_ground` leaves."""

IMPULSE_TOLERANCE = 1e-6
"""Kinetic energy [J] that putting the speeds back on the rolling rows after a step may take.

A step's own drift takes some 1e-20 J; a direction that starts to carry force after its contacts
scrubbed (wheels leaving coaxiality while turning) takes what stopping that scrub costs, an impulse
of ideal rolling: above this the step is refused."""


def put_on_ground(
    model: pin.Model,
    data: pin.Data,
    wheels: Sequence[Wheel] | RimSet,
    q: np.ndarray,
    movable: Sequence[int] | np.ndarray,
    tolerance: float = GROUND_TOLERANCE,
    max_iterations: int = 50,
) -> np.ndarray:
    """``q (+) delta``: the least change ``delta`` of the ``movable`` entries that grounds every wheel.

    The minimum-norm Gauss-Newton iteration for ``min |delta|^2`` subject to the contact
    heights ``h(q (+) delta) = 0``: with ``H = dh/d delta`` (the normal rows of ``G`` through
    Pinocchio's ``dIntegrate``), each iterate is the least-norm ``delta`` of the linearized
    condition, ``delta <- H^+ (H delta - h)``, damped until the largest height decreases;
    at its fixed point ``h = 0`` and ``delta`` lies in the row space of ``H`` (the optimality
    condition).  A joint that would leave its limits is held at the limit and the others
    take up the rest.

    Raises:
        RollingContactError: no such change brings the heights below ``tolerance`` [m].
    """
    rims = wheels if isinstance(wheels, RimSet) else RimSet(model, wheels)
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    wheel_entries = {model.joints[j].idx_v for j in rims.joint_ids}  # a spin moves no contact point
    free = [int(i) for i in movable if int(i) not in wheel_entries]
    limited = {}  # velocity index -> configuration index of one-coordinate joints with a range
    for j in range(2, model.njoints):
        joint = model.joints[j]
        if joint.nq == 1 and joint.idx_v in free and lower[joint.idx_q] < upper[joint.idx_q]:
            limited[joint.idx_v] = joint.idx_q
    normal_rows = [3 * k + 2 for k in range(rims.n_wheels)]
    delta = np.zeros(model.nv)
    current = q.copy()
    heights = _heights(model, data, rims, current)
    for _ in range(max_iterations):
        worst = float(np.abs(heights).max())
        if worst <= tolerance:
            return current
        if not free:
            break
        gradient = contact_geometry(model, data, rims, current).G[normal_rows]
        H = gradient @ pin.dIntegrate(model, q, delta, pin.ARG1)
        target = np.zeros(model.nv)
        target[free] = np.linalg.lstsq(H[:, free], H[:, free] @ delta[free] - heights, rcond=1e-10)[0]
        fixed = [i for i in range(model.nv) if i not in free]
        target[fixed] = delta[fixed]
        outside = [
            i for i in free if i in limited and not lower[limited[i]] <= q[limited[i]] + target[i] <= upper[limited[i]]
        ]
        for i in outside:  # held at its limit from here on
            k = limited[i]
            target[i] = min(max(q[k] + target[i], lower[k]), upper[k]) - q[k]
            free.remove(i)
        scale = 1.0
        for _ in range(30):  # damp the step until the heights come down
            trial = delta + scale * (target - delta)
            trial_q = pin.integrate(model, q, trial)
            trial_heights = _heights(model, data, rims, trial_q)
            if np.abs(trial_heights).max() < worst or outside:
                delta, current, heights = trial, trial_q, trial_heights
                break
            scale *= 0.5
        else:
            break
    raise RollingContactError(
        f"cannot put the wheels on the ground: contact heights {heights.tolist()} m",
        rows=tuple(3 * k + 2 for k in range(rims.n_wheels)),
        value=float(np.abs(heights).max()),
    )


def _heights(model: pin.Model, data: pin.Data, rims: RimSet, q: np.ndarray) -> np.ndarray:
    """Each wheel's contact height [m], shape ``(n_wheels,)``."""
    return contact_geometry(model, data, rims, q).points[:, 2].copy()


class _Position:
    """Everything at one configuration that does not depend on the speeds (one thread's last ``q``)."""

    __slots__ = (
        "key",
        "q",
        "geometry",
        "G",
        "S",
        "S_t",
        "dependent_inverse",
        "M",
        "A",
        "E",
        "B",
        "dynamics",
        "forces",
        "constraints",
    )
    key: bytes
    q: np.ndarray
    geometry: ContactGeometry
    G: np.ndarray
    S: np.ndarray
    S_t: np.ndarray
    dependent_inverse: np.ndarray
    M: np.ndarray | None
    A: np.ndarray | None
    E: np.ndarray
    B: np.ndarray
    dynamics: _Dynamics | None
    forces: ForceSolve | None
    constraints: _Constraints | None

    def __init__(self, key: bytes, q: np.ndarray) -> None:
        self.key, self.q = key, q
        self.M = self.A = None
        self.dynamics = self.forces = self.constraints = None


class _Motion:
    """Everything at one state ``(q, u)`` (one thread's last)."""

    __slots__ = ("key", "u", "v", "drift", "S_dot_u", "rnea", "bias", "e")
    key: bytes
    u: np.ndarray
    v: np.ndarray
    drift: np.ndarray
    S_dot_u: np.ndarray
    rnea: np.ndarray
    bias: np.ndarray
    e: np.ndarray


class _Dynamics(NamedTuple):
    """The reduced constrained solve at one configuration: ``udot = X (F - C u - Q) + Y e``.

    What the derivatives and :meth:`RollingContactsCore.admissible_speeds` use (the dynamics
    themselves go through Pinocchio's KKT).
    """

    X: np.ndarray
    Y: np.ndarray | None


class _Constraints(NamedTuple):
    """The rolling rows of the full model's constrained dynamics at one configuration.

    ``matrix``: the kept rows of ``G`` and the set-aside ones that carry force (all of them, ``rows``,
    or, where some do not, ``rotation`` times the set-aside rows); ``inactive``: the set-aside
    directions that carry no force (rows, shape ``(m, n_set_aside)``), or None.
    """

    matrix: np.ndarray
    rows: np.ndarray
    rotation: np.ndarray | None
    inactive: np.ndarray | None


class _Workspace:
    """One thread's Pinocchio data and the configuration and state last evaluated in it."""

    def __init__(self, model: pin.Model) -> None:
        self.data = model.createData()
        self.position: _Position | None = None
        self.motion: _Motion | None = None


class RollingContactsCore(StateLoops):
    """The general evaluator (see the module), unchecked like :mod:`.core`'s cores.

    Args:
        model: the full Pinocchio model (planar or free-flyer root, wheel joints, tree).
        wheels: the rims, in wheel order.
        full_input_matrix: ``B_full``, shape ``(nv, n_torques)``: generalized forces on
            Pinocchio's velocity of unit actuator torques.
        choice: the rows and speeds chosen at the reference stance (:mod:`.speed_choice`).

    Attributes:
        rank_tolerance: singular value of ``E`` below which a set-aside direction carries no force
            (:data:`~krang_dyn.model.speed_choice.SET_ASIDE_TOLERANCE`).
        impulse_tolerance: largest kinetic energy [J] that :meth:`constrain` may take
            (:data:`IMPULSE_TOLERANCE`).

    What depends on ``q`` alone (the contacts, ``G``, ``S``, ``M``, ``A``, ``E``, the
    constrained solve's matrices, the ground forces' least-norm solve) is kept for this
    thread's last configuration, what depends on the speeds too (``v``, ``Gdot v``,
    ``Sdot u``, ``C u + Q``, ``e``) for its last state: a controller's tick asks for many
    terms at one ``(q, u)``, a simulation stage for one term at a new one.

    One core may be used from several threads: each evaluates in its own Data.
    """

    analytic_derivatives = False
    """``S(q)`` moves with the legs: the constant-S derivatives do not apply; :mod:`krang_dyn.analysis.derivatives`
    uses :meth:`forward_dynamics_derivatives` of this core."""

    def __init__(
        self, model: pin.Model, wheels: Sequence[Wheel], full_input_matrix: np.ndarray, choice: SpeedChoice
    ) -> None:
        self.model = model
        self.wheels = tuple(wheels)
        self.rims = RimSet(model, self.wheels)
        self.n_wheels = len(self.wheels)
        self.row_names = tuple(f"{w.name}.{kind}" for w in self.wheels for kind in ROW_KINDS)
        self.full_input_matrix = full_input_matrix
        self.choice = choice
        self.kept_rows, self.set_aside_rows = choice.kept_rows, choice.set_aside_rows
        self.dependent_velocity, self.independent_velocity = choice.dependent_velocity, choice.independent_velocity
        self.n_speeds = len(self.independent_velocity)
        self.n_torques = full_input_matrix.shape[1]
        self.rank_tolerance = SET_ASIDE_TOLERANCE
        self.impulse_tolerance = IMPULSE_TOLERANCE
        self._local = threading.local()
        self._kept_dependent = np.ix_(self.kept_rows, self.dependent_velocity)
        self._kept_independent = np.ix_(self.kept_rows, self.independent_velocity)
        self._planar = model.joints[1].nv == 3
        self._all_rows = np.sort(np.concatenate((self.kept_rows, self.set_aside_rows)))
        # S's independent rows are the identity: a template that each configuration fills in
        self._identity_rows = np.zeros((model.nv, self.n_speeds))
        self._identity_rows[self.independent_velocity, np.arange(self.n_speeds)] = 1.0
        # the robot checks in Python: S(q) leaves nothing for C to fuse
        self.edge: _edge.Edge | RefusingEdge = RefusingEdge()

    def _workspace(self) -> _Workspace:
        try:
            return self._local.workspace
        except AttributeError:  # this thread's first call
            self._local.workspace = _Workspace(self.model)
            return self._local.workspace

    @property
    def data(self) -> pin.Data:
        """This thread's ``pinocchio.Data`` of ``model``."""
        return self._workspace().data

    # -- the state caches --------------------------------------------------------------

    def _position(self, q: np.ndarray) -> _Position:
        """The terms at ``q`` that do not depend on the speeds, kept for this thread's last ``q``."""
        w = self._workspace()
        key = q.tobytes()
        position = w.position
        if position is not None and position.key == key:
            return position
        position = _Position(key, q.copy())  # the caller may change its array afterwards
        model, data = self.model, w.data
        geometry = contact_geometry(model, data, self.rims, position.q)
        G = geometry.G
        dependent_inverse = _inverse(G[self._kept_dependent])
        S = self._identity_rows.copy()
        S[self.dependent_velocity] = -dependent_inverse.dot(G[self._kept_independent])
        S_t = np.ascontiguousarray(S.T)
        position.geometry, position.G, position.S, position.S_t = geometry, G, S, S_t
        position.dependent_inverse = dependent_inverse
        position.E = G[self.set_aside_rows].dot(S)
        position.B = S_t.dot(self.full_input_matrix)
        w.position, w.motion = position, None
        return position

    def _masses(self, position: _Position) -> tuple[np.ndarray, np.ndarray]:
        """The full and reduced mass matrices at ``position``, ``M`` and ``A = S^T M S`` (computed once)."""
        if position.M is None or position.A is None:
            M = pin.crba(self.model, self.data, position.q, pin.Convention.WORLD)  # Pinocchio 4 fills both triangles
            position.M, position.A = M, position.S_t.dot(M).dot(position.S)
        return position.M, position.A

    def _constraints(self, position: _Position) -> _Constraints:
        """The rolling rows the full model's constrained dynamics holds at ``position`` (computed once)."""
        if position.constraints is not None:
            return position.constraints
        E, kept, aside = position.E, self.kept_rows, self.set_aside_rows
        k = len(E)
        rows, rotation, inactive = kept, None, None
        if k == 1 and math.sqrt(E[0].dot(E[0])) > self.rank_tolerance:
            rows = self._all_rows
        elif k:
            U, sigma, _ = np.linalg.svd(E, full_matrices=False)
            active = sigma > self.rank_tolerance
            if active.all():
                rows = self._all_rows
            else:
                inactive = np.ascontiguousarray(U[:, ~active].T)
                if active.any():
                    rotation = np.ascontiguousarray(U[:, active].T)
        G = position.G
        matrix = G[rows] if rotation is None else np.vstack((G[kept], rotation.dot(G[aside])))
        position.constraints = _Constraints(matrix, rows, rotation, inactive)
        return position.constraints

    def _motion(self, q: np.ndarray, u: np.ndarray) -> tuple[_Position, _Motion]:
        """The terms at ``(q, u)``, kept for this thread's last state."""
        position = self._position(q)
        w = self._workspace()
        key = u.tobytes()
        motion = w.motion
        if motion is not None and motion.key == key:
            return position, motion
        motion = _Motion()
        motion.key, motion.u = key, u.copy()
        model, data = self.model, w.data
        v = position.S.dot(u)
        drift = contact_drift(model, data, self.rims, position.geometry, position.q, v)
        # Sdot u = -P_d^T G_{R,d}^{-1} (Gdot v)_R  (from d/dt (G_R S) = 0, independent rows of S constant)
        S_dot_u = np.zeros(model.nv)
        S_dot_u[self.dependent_velocity] = -position.dependent_inverse.dot(drift[self.kept_rows])
        full = pin.rnea(model, data, position.q, v, S_dot_u)  # M Sdot u + C_pin v + g
        motion.v, motion.drift, motion.S_dot_u, motion.rnea = v, drift, S_dot_u, full
        motion.bias = position.S_t.dot(full)
        aside = self.set_aside_rows
        motion.e = position.G[aside].dot(S_dot_u) + drift[aside]
        w.motion = motion
        return position, motion

    def _dynamics(self, position: _Position) -> _Dynamics:
        """The constrained solve at ``position`` (once per configuration: one inverse)."""
        if position.dynamics is not None:
            return position.dynamics
        A, E = self._masses(position)[1], position.E
        constraints = self._constraints(position)
        rotation = constraints.rotation  # the active directions' rows of U^T, where some are inactive
        if constraints.inactive is not None:
            E = E[:0] if rotation is None else rotation.dot(E)
        n, k = self.n_speeds, len(E)
        if not k:
            dynamics = _Dynamics(_inverse(A), None)
        else:
            kkt = np.zeros((n + k, n + k))
            kkt[:n, :n], kkt[:n, n:], kkt[n:, :n] = A, E.T, E
            inverse = _inverse(kkt)
            Y = -inverse[:n, n:]
            dynamics = _Dynamics(inverse[:n, :n], Y if rotation is None else Y.dot(rotation))
        position.dynamics = dynamics
        return dynamics

    def _free_patterns(self, position: _Position) -> np.ndarray | None:
        """The force patterns of the set-aside directions without force, shape ``(3 n_wheels, m)``, or None.

        A direction ``c`` of the set-aside rows with the kept rows' forces that cancel it on the
        dependent velocity entries, ``lambda_R = -G_{R,d}^-T G_{D,d}^T c``: ``G^T lambda = E^T c``,
        small (below the rank tolerance) or zero.
        """
        inactive = self._constraints(position).inactive
        if inactive is None:
            return None
        G, aside = position.G, self.set_aside_rows
        patterns = np.zeros((3 * self.n_wheels, len(inactive)))
        patterns[aside] = inactive.T
        patterns[self.kept_rows] = -position.dependent_inverse.T.dot(G[np.ix_(aside, self.dependent_velocity)].T).dot(
            inactive.T
        )
        return patterns

    # -- the speed map ----------------------------------------------------------------

    def speed_map(self, q: np.ndarray) -> np.ndarray:
        """``S(q)``, shape ``(model.nv, n_speeds)``."""
        return self._position(q).S.copy()

    def velocity(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``v = S(q) u``, shape ``(model.nv,)``."""
        return self._position(q).S.dot(u)

    def velocity_drift(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``Sdot u``, shape ``(model.nv,)``: ``vdot = S udot + Sdot u``."""
        return self._motion(q, u)[1].S_dot_u.copy()

    def input_matrix(self, q: np.ndarray) -> np.ndarray:
        """``B(q) = S^T B_full``, shape ``(n_speeds, n_torques)``."""
        return self._position(q).B.copy()

    # -- terms -------------------------------------------------------------------------

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """``A(q) = S^T M S``, shape ``(n_speeds, n_speeds)``."""
        return self._masses(self._position(q))[1].copy()

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """``Q(q) = S^T g``, shape ``(n_speeds,)``."""
        S_t = self._position(q).S_t
        return S_t.dot(pin.computeGeneralizedGravity(self.model, self.data, q))

    def nonlinear_effects(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``C(q, u) u + Q(q) = S^T (C_pin v + g + M Sdot u)``, shape ``(n_speeds,)``."""
        return self._motion(q, u)[1].bias.copy()

    def coriolis_matrix(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``C(q, u) = S^T (C_pin(q, S u) S + M Sdot)``, shape ``(n_speeds, n_speeds)``; ``Adot - 2 C`` is skew."""
        position, motion = self._motion(q, u)
        model, data, S = self.model, self.data, position.S
        kin = contact_rates(
            model, data, self.wheels, rim_contacts(model, data, self.wheels, position.q), position.q, motion.v
        )
        # Sdot = -P_d^T G_{R,d}^{-1} Gdot_R S
        S_dot = np.zeros_like(S)
        S_dot[self.dependent_velocity] = -position.dependent_inverse.dot(kin.jacobian_rate[self.kept_rows].dot(S))
        C_pin = pin.computeCoriolisMatrix(model, data, position.q, motion.v)
        return position.S_t.dot(C_pin.dot(S) + self._masses(position)[0].dot(S_dot))

    def inverse_dynamics(self, q: np.ndarray, u: np.ndarray, udot: np.ndarray) -> np.ndarray:
        """``A udot + C u + Q``, shape ``(n_speeds,)`` (the set-aside rows' force not included)."""
        position, motion = self._motion(q, u)
        return self._masses(position)[1].dot(udot) + motion.bias

    def regressor(self, q: np.ndarray, u: np.ndarray, udot: np.ndarray) -> np.ndarray:
        """``Y`` with ``A udot + C u + Q = Y pi``, shape ``(n_speeds, 10 (njoints - 1))``.

        ``S^T Y_pin(q, S u, S udot + Sdot u)``: the full model's joint-torque regressor at the
        rolling velocity and acceleration (the velocity drift included), projected.
        """
        position, motion = self._motion(q, u)
        Y = pin.computeJointTorqueRegressor(
            self.model, self.data, position.q, motion.v, position.S.dot(udot) + motion.S_dot_u
        )
        return position.S_t.dot(Y)

    def kinetic_energy_regressor(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``y_T`` with ``T(q, u) = y_T pi`` [J], shape ``(10 (njoints - 1),)``."""
        return pin.computeKineticEnergyRegressor(self.model, self.data, q, self.velocity(q, u)).copy()

    def potential_energy_regressor(self, q: np.ndarray) -> np.ndarray:
        """``y_V`` with ``V(q) = y_V pi`` [J], shape ``(10 (njoints - 1),)``."""
        return pin.computePotentialEnergyRegressor(self.model, self.data, q).copy()

    def frame_jacobian(self, q: np.ndarray, frame_id: int, reference: pin.ReferenceFrame = WORLD) -> np.ndarray:
        """``J_full(q) S(q)`` of a frame, shape ``(6, n_speeds)``, in ``reference`` axes."""
        S = self._position(q).S
        return pin.computeFrameJacobian(self.model, self.data, q, frame_id, reference).dot(S)

    def wrench_forces(self, q: np.ndarray, wrenches: Sequence[tuple[int, np.ndarray]]) -> np.ndarray:
        """``S^T sum J_k^T w_k``, shape ``(n_speeds,)``, of ``(frame id, (6,) wrench)`` pairs (world-aligned)."""
        if not wrenches:
            return np.zeros(self.n_speeds)
        S_t = self._position(q).S_t
        total = np.zeros(self.model.nv)
        data = self.data
        for frame_id, wrench in wrenches:
            total += pin.computeFrameJacobian(self.model, data, q, frame_id, WORLD).T.dot(wrench)
        return S_t.dot(total)

    def forward_dynamics(self, q: np.ndarray, u: np.ndarray, generalized_forces: np.ndarray) -> np.ndarray:
        """``udot`` (shape ``(n_speeds,)``) under generalized forces ``F`` (e.g. ``B tau + J^T f``).

        The reduced system ``A udot = F - C u - Q + E^T lambda``, ``E udot = -e`` is the full
        model's ``M vdot + h = tau_full + G_c^T lambda``, ``G_c vdot = -Gdot_c v`` with the kept and
        the force-carrying set-aside rows ``G_c`` (``vdot = S udot + Sdot u``, ``udot`` its independent
        entries; ``tau_full`` any vector with ``S^T tau_full = F``: ``F`` on the independent entries,
        since ``S``'s rows there are the identity): Pinocchio's KKT ``forwardDynamics``, with the
        rolling rims' drift as the constraint acceleration.  Directions in which ``E`` is below
        :attr:`rank_tolerance` carry no force and are not enforced.
        """
        position = self._position(q)
        constraints = self._constraints(position)
        model, data = self.model, self.data
        v = position.S.dot(u)
        drift = contact_drift(model, data, self.rims, position.geometry, position.q, v)
        if constraints.rotation is None:
            gamma = drift[constraints.rows]
        else:
            gamma = np.concatenate((drift[self.kept_rows], constraints.rotation.dot(drift[self.set_aside_rows])))
        tau = np.zeros(model.nv)
        tau[self.independent_velocity] = generalized_forces
        vdot = pin.forwardDynamics(model, data, position.q, v, tau, constraints.matrix, gamma, 0.0)
        return vdot[self.independent_velocity]

    def set_aside_constraints(self, q: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(E, e)``: the set-aside rolling rows as ``E udot = -e``, shapes ``(n_set_aside, n_speeds)``, ``(n,)``."""
        position, motion = self._motion(q, u)
        return position.E.copy(), motion.e.copy()

    # -- derivatives -----------------------------------------------------------------

    def bias_speed_derivatives(self, q: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``d(C u + Q)/du`` and ``de/du``, shapes ``(n_speeds, n_speeds)`` and ``(n_set_aside, n_speeds)``.

        Exact: ``C u + Q = S^T rnea(q, v, Sdot u)`` with Pinocchio's RNEA derivative in ``v``, and
        ``Gdot v`` (hence ``Sdot u`` and ``e``) is a quadratic form in ``v = S u``, whose derivative
        along ``w`` is ``Gdot v (v + w) - Gdot v (v) - Gdot v (w)`` (polarization, no step error).
        """
        position, motion = self._motion(q, u)
        model, data, rims, geometry = self.model, self.data, self.rims, position.geometry
        S, v = position.S, motion.v
        columns = [
            contact_drift(model, data, rims, geometry, position.q, v + w)
            - contact_drift(model, data, rims, geometry, position.q, w)
            for w in position.S_t
        ]
        drift_rate = np.column_stack(columns) - motion.drift[:, None]  # d (Gdot v) / du, (3 n_wheels, n_speeds)
        S_dot_u_rate = np.zeros((model.nv, self.n_speeds))
        S_dot_u_rate[self.dependent_velocity] = -position.dependent_inverse.dot(drift_rate[self.kept_rows])
        _, rnea_v, _ = pin.computeRNEADerivatives(model, data, position.q, v, motion.S_dot_u)
        d_bias = position.S_t.dot(rnea_v.dot(S) + self._masses(position)[0].dot(S_dot_u_rate))
        aside = self.set_aside_rows
        return d_bias, position.G[aside].dot(S_dot_u_rate) + drift_rate[aside]

    def speed_derivatives(
        self, q: np.ndarray, u: np.ndarray, generalized_forces: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(udot, d udot / du, d udot / dF)``, shapes ``(n,)``, ``(n, n)``, ``(n, n)`` (``n = n_speeds``), exact.

        ``udot = X (F - C u - Q) + Y e`` with the constrained solve's ``X, Y`` (:meth:`forward_dynamics`),
        so ``d udot / du = -X d(C u + Q)/du + Y de/du`` and ``d udot / dF = X``.
        """
        udot = self.forward_dynamics(q, u, generalized_forces)
        dynamics = self._dynamics(self._position(q))
        d_bias, d_e = self.bias_speed_derivatives(q, u)
        d_du = -dynamics.X.dot(d_bias)
        if dynamics.Y is not None:
            d_du += dynamics.Y.dot(d_e)
        return udot, d_du, dynamics.X.copy()

    def ground_projection(self, q: np.ndarray) -> np.ndarray:
        """``P``, shape ``(nv, nv)``: a small tangent displacement ``dv`` becomes ``P dv`` on the ground.

        First order of :meth:`on_ground`: the least change of the entries it moves that zeroes the
        contact heights' change ``H dv``.
        """
        position = self._position(q)
        nv = self.model.nv
        wheel_entries = {self.model.joints[j].idx_v for j in self.rims.joint_ids}
        free = [int(i) for i in self.dependent_velocity if int(i) not in wheel_entries]
        H = position.G[2::3]  # the normal rows: the heights' gradient
        projection = np.eye(nv)
        if free:
            projection[free] -= np.linalg.pinv(H[:, free], rcond=1e-10).dot(H)
        return projection

    # -- the ground ------------------------------------------------------------------

    def contact_points(self, q: np.ndarray) -> np.ndarray:
        """Contact points (lowest rim points) [m], world frame, shape ``(n_wheels, 3)``."""
        return self._position(q).geometry.points.copy()

    def contact_kinematics(self, q: np.ndarray, v: np.ndarray) -> ContactKinematics:
        """Contact points, ``G(q)``, ``Gdot(q, v)`` and ``Gdot v`` for any velocity ``v`` (shape ``(nv,)``)."""
        data = self.data
        return contact_rates(self.model, data, self.wheels, rim_contacts(self.model, data, self.wheels, q), q, v)

    def speed_map_condition(self, q: np.ndarray) -> float:
        """Condition number of ``G_{R,d}``, the block the speed map inverts (large: a bad speed choice there)."""
        return float(np.linalg.cond(self._position(q).G[self._kept_dependent]))

    def contact_velocities(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``G S u`` [m/s], shape ``(3 n_wheels,)``: each wheel's material velocity at its contact point."""
        position = self._position(q)
        return position.G.dot(position.S.dot(u))

    def on_ground(self, q: np.ndarray) -> np.ndarray:
        """``q`` with every contact height zero, by the least change of the dependent entries."""
        return put_on_ground(self.model, self.data, self.rims, q, self.dependent_velocity)

    def admissible_speeds(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``u`` made to satisfy the set-aside rows ``E u = 0`` by the change of least kinetic energy.

        ``X A u`` with the constrained solve's ``X = A^-1 - A^-1 E^T (E A^-1 E^T)^-1 E A^-1``.
        """
        if not len(self.set_aside_rows):
            return u.copy()
        position = self._position(q)
        dynamics = self._dynamics(position)
        if dynamics.Y is None:
            return u.copy()
        return dynamics.X.dot(self._masses(position)[1].dot(u))

    def constrain(self, q: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """After a step: ``(q, u)`` back on the ground and on the set-aside rows, and the height drift [m] removed.

        Raises:
            RollingContactError: putting ``u`` on the set-aside rows takes more kinetic energy than
                :attr:`impulse_tolerance` (``value``, [J]): the contacts scrubbed along a direction
                that now carries force, and ideal rolling would stop them with an impulse.
        """
        drift = float(np.abs(self._position(q).geometry.points[:, 2]).max())
        q = q.copy() if drift <= GROUND_TOLERANCE else self.on_ground(q)
        admissible = self.admissible_speeds(q, u)
        change = u - admissible
        if not change.any():  # the speeds needed no change: no energy taken
            return q, admissible, drift
        position = self._position(q)
        # the least kinetic-energy change: the energy it takes is that of the change itself
        taken = 0.5 * float(change.dot(self._masses(position)[1].dot(change)))
        if taken > self.impulse_tolerance:
            scrub = position.E.dot(u)
            rows = tuple(
                int(self.set_aside_rows[i]) for i in np.flatnonzero(np.abs(scrub) >= 0.5 * np.abs(scrub).max())
            )
            raise RollingContactError(
                "ideal rolling needs an impulse here: rolling rows "
                f"{[self.row_names[r] for r in rows]} carry force again after their contacts scrubbed at "
                f"{np.abs(scrub).max():.3g} m/s (wheels leaving coaxiality while turning); stopping that "
                f"takes {taken:.3g} J of kinetic energy (impulse_tolerance {self.impulse_tolerance:g} J)",
                rows=rows,
                value=taken,
            )
        return q, admissible, drift

    def _force_solve(self, position: _Position) -> ForceSolve:
        """The ground forces' least-norm solve at ``position`` (once per configuration)."""
        if position.forces is None:
            position.forces = force_solve(
                self.model,
                self.data,
                position.geometry,
                position.q,
                self._masses(position)[0],
                position.S,
                self.full_input_matrix,
                self._free_patterns(position),
            )
        return position.forces

    def contact_force_map(
        self, q: np.ndarray, u: np.ndarray, wrenches: Sequence[tuple[int, np.ndarray]] = ()
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The ground forces as an affine map of ``(udot, tau)`` (:func:`.ground_forces.contact_force_map`)."""
        position, motion = self._motion(q, u)
        solve = self._force_solve(position)
        d = force_offset(self.model, self.data, solve, position.q, motion.v, motion.S_dot_u, motion.rnea, wrenches)
        return solve.D_udot.copy(), solve.D_tau.copy(), d

    def contact_forces(
        self,
        q: np.ndarray,
        u: np.ndarray,
        udot: np.ndarray,
        tau: np.ndarray,
        wrenches: Sequence[tuple[int, np.ndarray]] = (),
    ) -> np.ndarray:
        """The ground's force on each wheel, shape ``(n_wheels, 3)`` (forward, lateral, normal) [N]."""
        D_udot, D_tau, d = self.contact_force_map(q, u, wrenches)
        return (D_udot.dot(udot) + D_tau.dot(tau) + d).reshape(self.n_wheels, 3)


def _inverse(matrix: np.ndarray) -> np.ndarray:
    """``matrix^-1`` by LAPACK's LU solve (square, small: NumPy's own wrapper costs more than the solve).

    Raises:
        numpy.linalg.LinAlgError: the matrix is singular.
    """
    identity = _IDENTITIES.get(len(matrix))
    if identity is None:
        identity = _IDENTITIES[len(matrix)] = np.eye(len(matrix))
    *_, inverse, info = _dgesv(matrix, identity)
    if info != 0:
        raise np.linalg.LinAlgError(f"singular matrix (LAPACK dgesv info {info})")
    return inverse


_IDENTITIES: dict[int, np.ndarray] = {}
_dgesv = scipy.linalg.lapack.dgesv
