r"""The general evaluator: rolling contacts anywhere in the tree, speed map ``S(q)``.

The contacts and their Jacobian ``G(q)`` are :mod:`.contacts`'; which rows the
speed map solves and which velocity entries are the speeds, :mod:`.speed_choice`'s:

    v = S(q) u,   S = P_i^T - P_d^T G_{R,d}^{-1} G_{R,i},   Sdot u = -P_d^T G_{R,d}^{-1} Gdot_R v.

The reduced equations are

    A udot + C u + Q = B tau + J^T f + E^T lambda,     E udot = -e,

with ``A = S^T M S``, ``C u = S^T (C_pin v + M Sdot u)``, ``Q = S^T g``,
``B = S^T B_full``, and for the set-aside rows ``E = G_D S``,
``e = G_D Sdot u + Gdot_D v``.  Where ``E`` vanishes (always, for rigidly
redundant rows; at the mirror-symmetric stance, for Upkie's lateral rows) its
force is undetermined and ``e`` must vanish too, or ideal rolling has no
finite-force solution: :class:`~krang_dyn.errors.RollingContactError`.

With a constant speed map (wheels hanging rigidly from a planar root: Krang,
TIAGo) ``Sdot = 0``, every set-aside row vanishes and this evaluator gives the
projection's numbers (the tests hold the others to it).

**On the ground.**  The normal rows are holonomic: a configuration is put on the
ground (every contact height zero) by :func:`put_on_ground`, a minimum-norm
Gauss-Newton iteration over the entries the speed map solves for (the root's
height and tilt, and the joints the contacts need), within the joint limits.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from krang_dyn.errors import RollingContactError

if TYPE_CHECKING:
    from krang_dyn.model import _edge
from krang_dyn.model.contacts import (
    ROW_KINDS,
    ContactKinematics,
    Wheel,
    contact_jacobian,
    contact_rates,
    rim_contacts,
)
from krang_dyn.model.core import WORLD, RefusingEdge
from krang_dyn.model.ground_forces import DETERMINED, contact_force_map
from krang_dyn.model.speed_choice import SpeedChoice

GROUND_TOLERANCE = 1e-12
"""Largest contact height [m] that :func:`put_on_ground` leaves."""


def put_on_ground(
    model: pin.Model,
    data: pin.Data,
    wheels: Sequence[Wheel],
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
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    wheel_entries = {model.joints[w.joint_id].idx_v for w in wheels}  # a spin moves no contact point
    free = [int(i) for i in movable if int(i) not in wheel_entries]
    limited = {}  # velocity index -> configuration index of one-coordinate joints with a range
    for j in range(2, model.njoints):
        joint = model.joints[j]
        if joint.nq == 1 and joint.idx_v in free and lower[joint.idx_q] < upper[joint.idx_q]:
            limited[joint.idx_v] = joint.idx_q
    normal_rows = [3 * k + 2 for k in range(len(wheels))]
    delta = np.zeros(model.nv)
    current = q.copy()
    heights = _heights(model, data, wheels, current)
    for _ in range(max_iterations):
        worst = float(np.abs(heights).max())
        if worst <= tolerance:
            return current
        if not free:
            break
        gradient = contact_jacobian(rim_contacts(model, data, wheels, current))[normal_rows]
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
            trial_heights = _heights(model, data, wheels, trial_q)
            if np.abs(trial_heights).max() < worst or outside:
                delta, current, heights = trial, trial_q, trial_heights
                break
            scale *= 0.5
        else:
            break
    raise RollingContactError(
        f"cannot put the wheels on the ground: contact heights {heights.tolist()} m",
        rows=tuple(3 * k + 2 for k in range(len(wheels))),
        value=float(np.abs(heights).max()),
    )


def _heights(model: pin.Model, data: pin.Data, wheels: Sequence[Wheel], q: np.ndarray) -> np.ndarray:
    """Each wheel's contact height [m], shape ``(n_wheels,)``."""
    return np.array([c.point[2] for c in rim_contacts(model, data, wheels, q)])


class _Workspace:
    """One thread's Pinocchio data and the state last evaluated in it."""

    def __init__(self, model: pin.Model) -> None:
        self.data = model.createData()
        self.key: tuple[bytes, bytes] | None = None
        self.state: dict[str, np.ndarray] = {}


class RollingContactsCore:
    """The general evaluator (see the module), unchecked like :mod:`.core`'s cores.

    Args:
        model: the full Pinocchio model (planar or free-flyer root, wheel joints, tree).
        wheels: the rims, in wheel order.
        full_input_matrix: ``B_full``, shape ``(nv, n_torques)``: generalized forces on
            Pinocchio's velocity of unit actuator torques.
        choice: the rows and speeds chosen at the reference stance (:mod:`.speed_choice`).

    Attributes:
        rank_tolerance: singular value of ``E`` below which a set-aside direction carries no force.
        consistency_tolerance: largest drift [m/s^2] such a direction may need.

    One core may be used from several threads: each evaluates in its own Data.
    """

    analytic_derivatives = False
    """``S(q)`` moves with the legs: no analytic derivatives here; :mod:`krang_dyn.analysis.derivatives`
    differences the robot's forward dynamics on its chart instead."""

    def __init__(
        self, model: pin.Model, wheels: Sequence[Wheel], full_input_matrix: np.ndarray, choice: SpeedChoice
    ) -> None:
        self.model = model
        self.wheels = tuple(wheels)
        self.n_wheels = len(self.wheels)
        self.row_names = tuple(f"{w.name}.{kind}" for w in self.wheels for kind in ROW_KINDS)
        self.full_input_matrix = full_input_matrix
        self.choice = choice
        self.kept_rows, self.set_aside_rows = choice.kept_rows, choice.set_aside_rows
        self.dependent_velocity, self.independent_velocity = choice.dependent_velocity, choice.independent_velocity
        self.n_speeds = len(self.independent_velocity)
        self.n_torques = full_input_matrix.shape[1]
        self.rank_tolerance = DETERMINED
        self.consistency_tolerance = 1e-7
        self._local = threading.local()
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

    # -- the speed map ----------------------------------------------------------------

    def _speed_map(self, G: np.ndarray) -> np.ndarray:
        G_kept = G[self.kept_rows]
        S = np.zeros((self.model.nv, self.n_speeds))
        S[self.independent_velocity, np.arange(self.n_speeds)] = 1.0
        S[self.dependent_velocity] = -np.linalg.solve(
            G_kept[:, self.dependent_velocity], G_kept[:, self.independent_velocity]
        )
        return S

    def _state(self, q: np.ndarray, u: np.ndarray) -> dict[str, np.ndarray]:
        """Everything the reduced terms need at ``(q, u)``, kept for this thread's last state."""
        w = self._workspace()
        key = (q.tobytes(), u.tobytes())
        if key == w.key:
            return w.state
        q, u = q.copy(), u.copy()  # the caller may change its arrays afterwards
        model, data = self.model, w.data
        contacts = rim_contacts(model, data, self.wheels, q)
        S = self._speed_map(contact_jacobian(contacts))
        v = S @ u
        kin = contact_rates(model, data, self.wheels, contacts, q, v)
        G, G_dot = kin.jacobian, kin.jacobian_rate
        kept, aside = self.kept_rows, self.set_aside_rows
        G_d = G[np.ix_(kept, self.dependent_velocity)]
        # Sdot = -P_d^T G_{R,d}^{-1} Gdot_R S  (from d/dt (G_R S) = 0, independent rows of S constant)
        S_dot = np.zeros_like(S)
        S_dot[self.dependent_velocity] = -np.linalg.solve(G_d, G_dot[kept] @ S)
        S_dot_u = S_dot @ u
        M = pin.crba(model, data, q, pin.Convention.WORLD)  # Pinocchio 4 fills both triangles
        h = pin.nonLinearEffects(model, data, q, v).copy()
        state = {
            "q": q,
            "u": u,
            "S": S,
            "v": v,
            "S_dot": S_dot,
            "S_dot_u": S_dot_u,
            "M": M,
            "h": h,
            "G": G,
            "points": kin.points,
            "drift": kin.drift,
            "E": G[aside] @ S,
            "e": G[aside] @ S_dot_u + kin.drift[aside],
        }
        w.key, w.state = key, state
        return state

    def speed_map(self, q: np.ndarray) -> np.ndarray:
        """``S(q)``, shape ``(model.nv, n_speeds)``."""
        return self._speed_map(contact_jacobian(rim_contacts(self.model, self.data, self.wheels, q)))

    def velocity(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``v = S(q) u``, shape ``(model.nv,)``."""
        return self.speed_map(q).dot(u)

    def velocity_drift(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``Sdot u``, shape ``(model.nv,)``: ``vdot = S udot + Sdot u``."""
        return self._state(q, u)["S_dot_u"].copy()

    def input_matrix(self, q: np.ndarray) -> np.ndarray:
        """``B(q) = S^T B_full``, shape ``(n_speeds, n_torques)``."""
        return self.speed_map(q).T @ self.full_input_matrix

    # -- terms -------------------------------------------------------------------------

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """``A(q) = S^T M S``, shape ``(n_speeds, n_speeds)``."""
        state = self._state(q, np.zeros(self.n_speeds))
        return state["S"].T @ state["M"] @ state["S"]

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """``Q(q) = S^T g``, shape ``(n_speeds,)``."""
        S = self.speed_map(q)
        return S.T @ pin.computeGeneralizedGravity(self.model, self.data, q)

    def nonlinear_effects(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``C(q, u) u + Q(q) = S^T (C_pin v + g + M Sdot u)``, shape ``(n_speeds,)``."""
        state = self._state(q, u)
        return state["S"].T @ (state["h"] + state["M"] @ state["S_dot_u"])

    def coriolis_matrix(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``C(q, u) = S^T (C_pin(q, S u) S + M Sdot)``, shape ``(n_speeds, n_speeds)``; ``Adot - 2 C`` is skew."""
        state = self._state(q, u)
        C_pin = pin.computeCoriolisMatrix(self.model, self.data, state["q"], state["v"])
        return state["S"].T @ (C_pin @ state["S"] + state["M"] @ state["S_dot"])

    def inverse_dynamics(self, q: np.ndarray, u: np.ndarray, udot: np.ndarray) -> np.ndarray:
        """``A udot + C u + Q``, shape ``(n_speeds,)`` (the set-aside rows' force not included)."""
        state = self._state(q, u)
        S = state["S"]
        return S.T @ (state["M"] @ (S @ udot + state["S_dot_u"]) + state["h"])

    def frame_jacobian(self, q: np.ndarray, frame_id: int, reference: pin.ReferenceFrame = WORLD) -> np.ndarray:
        """``J_full(q) S(q)`` of a frame, shape ``(6, n_speeds)``, in ``reference`` axes."""
        data = self.data
        J = pin.computeFrameJacobian(self.model, data, q, frame_id, reference)
        return J @ self.speed_map(q)

    def wrench_forces(self, q: np.ndarray, wrenches: Sequence[tuple[int, np.ndarray]]) -> np.ndarray:
        """``S^T sum J_k^T w_k``, shape ``(n_speeds,)``, of ``(frame id, (6,) wrench)`` pairs (world-aligned)."""
        if not wrenches:
            return np.zeros(self.n_speeds)
        total = np.zeros(self.model.nv)
        data = self.data
        for frame_id, wrench in wrenches:
            total += pin.computeFrameJacobian(self.model, data, q, frame_id, WORLD).T @ wrench
        return self.speed_map(q).T @ total

    def forward_dynamics(self, q: np.ndarray, u: np.ndarray, generalized_forces: np.ndarray) -> np.ndarray:
        """``udot`` (shape ``(n_speeds,)``) under generalized forces ``F`` (e.g. ``B tau + J^T f``).

        Solves ``A udot = F - C u - Q + E^T lambda``, ``E udot = -e``; directions in which ``E``
        is singular carry no force, so there the drift ``e`` must vanish.

        Raises:
            RollingContactError: ideal rolling has no finite-force solution here.
        """
        state = self._state(q, u)
        S = state["S"]
        A = S.T @ state["M"] @ S
        F = generalized_forces - S.T @ (state["h"] + state["M"] @ state["S_dot_u"])
        if not len(self.set_aside_rows):
            return np.linalg.solve(A, F)
        E, e = state["E"], state["e"]
        U, sigma, Vt = np.linalg.svd(E, full_matrices=False)
        active = sigma > self.rank_tolerance
        inactive_drift = U[:, ~active].T @ e
        if inactive_drift.size and np.abs(inactive_drift).max() > self.consistency_tolerance:
            stuck = np.flatnonzero(np.abs(U[:, ~active]).max(axis=1) > 1e-6)
            raise RollingContactError(
                "ideal rolling has no finite-force solution here: rolling rows "
                f"{[self.row_names[self.set_aside_rows[i]] for i in stuck]} "
                f"have no force direction but need an acceleration {inactive_drift.tolist()} m/s^2",
                rows=tuple(int(r) for r in self.set_aside_rows),
                value=float(np.abs(inactive_drift).max()),
            )
        if not active.any():
            return np.linalg.solve(A, F)
        E_a = sigma[active, None] * Vt[active]
        e_a = U[:, active].T @ e
        factor = np.linalg.cholesky(A)  # one factorization for both solves
        A_inv_F = _cho_solve(factor, F)
        A_inv_Et = _cho_solve(factor, E_a.T)
        lam = np.linalg.solve(E_a @ A_inv_Et, -e_a - E_a @ A_inv_F)
        return A_inv_F + A_inv_Et @ lam

    def set_aside_constraints(self, q: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(E, e)``: the set-aside rolling rows as ``E udot = -e``, shapes ``(n_set_aside, n_speeds)``, ``(n,)``."""
        state = self._state(q, u)
        return state["E"].copy(), state["e"].copy()

    # -- the ground ------------------------------------------------------------------

    def contact_points(self, q: np.ndarray) -> np.ndarray:
        """Contact points (lowest rim points) [m], world frame, shape ``(n_wheels, 3)``."""
        return np.array([c.point for c in rim_contacts(self.model, self.data, self.wheels, q)])

    def contact_kinematics(self, q: np.ndarray, v: np.ndarray) -> ContactKinematics:
        """Contact points, ``G(q)``, ``Gdot(q, v)`` and ``Gdot v`` for any velocity ``v`` (shape ``(nv,)``)."""
        data = self.data
        return contact_rates(self.model, data, self.wheels, rim_contacts(self.model, data, self.wheels, q), q, v)

    def speed_map_condition(self, q: np.ndarray) -> float:
        """Condition number of ``G_{R,d}``, the block the speed map inverts (large: a bad speed choice there)."""
        G = contact_jacobian(rim_contacts(self.model, self.data, self.wheels, q))
        return float(np.linalg.cond(G[np.ix_(self.kept_rows, self.dependent_velocity)]))

    def contact_velocities(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``G S u`` [m/s], shape ``(3 n_wheels,)``: each wheel's material velocity at its contact point."""
        G = contact_jacobian(rim_contacts(self.model, self.data, self.wheels, q))
        return G @ (self._speed_map(G) @ u)

    def on_ground(self, q: np.ndarray) -> np.ndarray:
        """``q`` with every contact height zero, by the least change of the dependent entries."""
        return put_on_ground(self.model, self.data, self.wheels, q, self.dependent_velocity)

    def admissible_speeds(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``u`` made to satisfy the set-aside rows ``E u = 0`` by the change of least kinetic energy."""
        if not len(self.set_aside_rows):
            return u.copy()
        state = self._state(q, np.zeros(self.n_speeds))
        _, sigma, Vt = np.linalg.svd(state["E"], full_matrices=False)
        active = sigma > self.rank_tolerance
        if not active.any():
            return u.copy()
        E_a = Vt[active]
        A = state["S"].T @ state["M"] @ state["S"]
        A_inv_Et = np.linalg.solve(A, E_a.T)
        return u - A_inv_Et @ np.linalg.solve(E_a @ A_inv_Et, E_a @ u)

    def constrain(self, q: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """After a step: ``(q, u)`` back on the ground and on the set-aside rows, and the height drift [m] removed."""
        drift = float(np.abs(self.contact_points(q)[:, 2]).max())
        q = self.on_ground(q)
        return q, self.admissible_speeds(q, u), drift

    def contact_force_map(
        self, q: np.ndarray, u: np.ndarray, wrenches: Sequence[tuple[int, np.ndarray]] = ()
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The ground forces as an affine map of ``(udot, tau)`` (:func:`.ground_forces.contact_force_map`)."""
        state = self._state(q, u)
        return contact_force_map(
            self.model,
            self.data,
            self.wheels,
            state["q"],
            state["v"],
            state["S"],
            state["S_dot_u"],
            self.full_input_matrix,
            wrenches,
        )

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
        return (D_udot @ udot + D_tau @ tau + d).reshape(self.n_wheels, 3)

    # -- batches: loops -----------------------------------------------------------------

    def forward_dynamics_batch(
        self, q: np.ndarray, u: np.ndarray, generalized_forces: np.ndarray, num_threads: int = 1
    ) -> np.ndarray:
        """``forward_dynamics`` of ``N`` states, shape ``(N, n_speeds)``."""
        return np.array([self.forward_dynamics(*state) for state in zip(q, u, generalized_forces, strict=True)])

    def inverse_dynamics_batch(
        self, q: np.ndarray, u: np.ndarray, udot: np.ndarray, num_threads: int = 1
    ) -> np.ndarray:
        """``inverse_dynamics`` of ``N`` states, shape ``(N, n_speeds)``."""
        return np.array([self.inverse_dynamics(*state) for state in zip(q, u, udot, strict=True)])

    def nonlinear_effects_batch(self, q: np.ndarray, u: np.ndarray, num_threads: int = 1) -> np.ndarray:
        """``nonlinear_effects`` of ``N`` states, shape ``(N, n_speeds)``."""
        return np.array([self.nonlinear_effects(*state) for state in zip(q, u, strict=True)])

    def gravity_batch(self, q: np.ndarray, num_threads: int = 1) -> np.ndarray:
        """``gravity`` of ``N`` states, shape ``(N, n_speeds)``."""
        return np.array([self.gravity(configuration) for configuration in q])


def _cho_solve(factor: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``A^{-1} b`` from the lower Cholesky factor of ``A``."""
    import scipy.linalg

    return scipy.linalg.cho_solve((factor, True), b)
