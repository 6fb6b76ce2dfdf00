"""Rolling contacts anywhere in the tree: wheel-legged robots on flat ground.

A robot with a free-flying (or planar) root and any number of wheels, each at
the end of a leg, touches the ground ``z = 0`` (normal ``n = e_z``) at the
lowest point of each wheel's rim.  For a wheel with centre ``c``, unit axle
``a`` and radius ``r`` (all moving with the leg joints), that point is

    d = (n - (n.a) a) / |n - (n.a) a|,        p = c - r d,

and rolling without slipping makes the velocity of the wheel's material point
at ``p`` zero.  In the wheel's contact frame (forward ``t = a x n / |a x n|``,
lateral ``l = n x t``, normal ``n``) that is three rows of

    G(q) v = 0,     G_k = [t; l; n]^T (J_lin - [p - o]x J_ang),

with ``J`` the wheel joint's Pinocchio Jacobian at its origin ``o`` in world
axes.  The forward and lateral rows are non-holonomic; the normal row is the
contact-height condition ``h_k(q) = n.p = 0`` at velocity level (``p`` is the
rim's lowest point, so ``dh/dt`` is the normal velocity of the material point
there).  Differentiating along the motion,

    G vdot + Gdot v = 0,  Gdot v = [t;l;n]^T (a_P + w x (pdot - v_P)) + [tdot;ldot;0]^T v_P,

where ``a_P`` is the classical acceleration of the wheel's material point at
``p`` and ``pdot`` the velocity of the (geometric) contact point along the
ground: on a rolling rim the material point accelerates towards the centre
(``V^2 / r`` upwards) while the constraint's drift is zero; a fixed point's
drift would be ``a_P`` alone.

Independent speeds.  Rows that are dependent at a reference stance (rigidly
redundant like a four-wheel table's fourth normal row, or coincident only
there, like two side-by-side wheels' lateral rows) are set aside by a greedy
rank test in the order forward rows, normal rows, lateral rows.  The ``r``
kept rows ``G_R`` are solved for ``r`` dependent velocity entries, chosen
greedily in the order wheel spins, then root entries (free flyer, root-frame
axes: z, roll, pitch, y, yaw, x; planar: y, x, psi), then (if the contacts
constrain more than the root can absorb, e.g. four wheels on free legs) one
joint at a time, the one that leaves ``G_{R,d}`` best conditioned; every
other velocity entry is an independent speed:

    v = S(q) u,   S = P_i^T - P_d^T G_{R,d}^{-1} G_{R,i},   Sdot u = -P_d^T G_{R,d}^{-1} Gdot_R v.

The reduced equations are

    A udot + C u + Q = B tau + J^T f + E^T lambda,     E udot = -e,

with ``A = S^T M S``, ``C u = S^T (C_pin v + M Sdot u)``, ``Q = S^T g``,
``B = S^T B_full``, and for the set-aside rows ``E = G_D S``,
``e = G_D Sdot u + Gdot_D v``.  Where ``E`` vanishes (always, for rigidly
redundant rows; at the mirror-symmetric stance, for Upkie's lateral rows) its
force is undetermined and ``e`` must vanish too, or ideal rolling has no
finite-force solution: :class:`~krang_dyn.errors.RollingContactError`.  Near
that stance ``E`` is small and the lateral force grows like ``1 / |E|``.
"""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import yourdfpy

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError, RollingContactError, URDFError
from krang_dyn.model.robot import InverseDynamics
from krang_dyn.model.rolling_base import NORMALIZATION_TOLERANCE
from krang_dyn.model.urdf import load_description
from krang_dyn.model.wheels import RoundShape, round_shapes

ROOTS = ("free_flyer", "planar")
ROW_KINDS = ("forward", "lateral", "normal")
_ROOT_SPEED_NAMES = {"free_flyer": ("x", "y", "z", "roll", "pitch", "yaw"), "planar": ("x", "y", "psi")}
# Root velocity entries tried as dependent speeds, in this order (see the module docstring).
_ROOT_DEPENDENT_ORDER = {"free_flyer": (2, 3, 4, 1, 5, 0), "planar": (1, 0, 2)}
_NORMAL = np.array([0.0, 0.0, 1.0])
_RANK_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Wheel:
    """One wheel: a rim circle fixed to a revolute joint's body.

    Attributes:
        name: the wheel joint's name.
        joint_id: its Pinocchio joint index.
        centre: rim centre in the joint frame [m], shape ``(3,)``.
        axis: unit normal of the rim's plane (the axle) in the joint frame, shape ``(3,)``.
        radius: rim radius r [m].
    """

    name: str
    joint_id: int
    centre: np.ndarray
    axis: np.ndarray
    radius: float


@dataclass(frozen=True)
class ContactKinematics:
    """Rolling-contact quantities at one state, all in world axes.

    Attributes:
        points: contact points ``p_k`` [m], shape ``(n_wheels, 3)``.
        jacobian: ``G``, shape ``(3 n_wheels, nv)``, rows (forward, lateral,
            normal) per wheel in wheel order: velocity of each wheel's material
            point at its contact point in its contact frame [m/s].
        drift: ``Gdot v``, shape ``(3 n_wheels,)`` [m/s^2].
        jacobian_rate: ``Gdot``, shape ``(3 n_wheels, nv)``.
    """

    points: np.ndarray
    jacobian: np.ndarray
    drift: np.ndarray
    jacobian_rate: np.ndarray


def _cross(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    # np.cross costs ~20 times more on 3-vectors
    return np.array([x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]])


def skew(x: np.ndarray) -> np.ndarray:
    """Cross-product matrix of ``x`` (shape ``(3,)``), shape ``(3, 3)``: ``skew(x) @ y == cross(x, y)``."""
    return np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])


class RollingContactRobot:
    """Reduced dynamics of a tree with wheels rolling on flat ground.

    Arrays: ``q`` Pinocchio's configuration, shape ``(model.nq,)``; ``u`` the
    independent speeds, shape ``(n_speeds,)``, order ``speed_names`` (root
    entries are Pinocchio's root velocity in the root frame: ``x, y, z`` [m/s],
    ``roll, pitch, yaw`` [rad/s] for a free flyer, ``x, y`` [m/s] and ``psi``
    [rad/s] for a planar root; joint entries [rad/s]); ``tau`` one torque per
    joint other than the root, shape ``(n_torques,)``, order ``torque_names``
    [N m].  Wrenches: mapping frame name -> (6,) (force [N]; torque [N m])
    at the frame origin, world-aligned axes.

    Attributes:
        model: Pinocchio model (root joint, then the tree with the wheel joints).
        wheels: the :class:`Wheel` of every wheel joint, in the order given.
        root: ``"free_flyer"`` or ``"planar"``.
        row_names: ``"<wheel>.<forward|lateral|normal>"`` for the rows of ``G``.
        kept_rows, set_aside_rows: indices of the rows of ``G`` solved by the
            speed map and of those enforced as constraints on ``u`` (see the module).
        dependent_velocity, independent_velocity: Pinocchio velocity indices
            solved from the kept rows and those that are the speeds ``u``.
        reference_configuration: the stance at which rows and speeds were chosen.

    One robot may be used from several threads: each evaluates on its own
    ``pinocchio.Data`` (:attr:`data`).
    """

    def __init__(self, model: pin.Model, wheels: Sequence[Wheel], root: str,
                 reference_configuration: np.ndarray | None = None,
                 stance: Mapping[str, float] | None = None) -> None:
        """Choose the rows and speeds at the reference stance.

        The stance is ``reference_configuration`` (put on the ground here) or else ``stance``
        (named coordinates for :meth:`configuration`).
        """
        self.model = model
        self._local = threading.local()  # each thread's Data and last state (see data)
        self.wheels = tuple(wheels)
        self.root = root
        self.n_wheels = len(self.wheels)
        self.row_names = tuple(f"{w.name}.{kind}" for w in self.wheels for kind in ROW_KINDS)
        root_names = _ROOT_SPEED_NAMES[root]
        velocity_names = list(root_names)
        for j in range(2, model.njoints):
            if model.joints[j].nv != 1:
                raise URDFError("", f"only one-degree-of-freedom joints are supported below the root, it has "
                                f"{model.joints[j].nv}", f"joint {model.names[j]!r}")
            velocity_names.append(model.names[j])
        self.torque_joint_ids = list(range(2, model.njoints))
        self.torque_names = tuple(f"tau_{model.names[j]}" for j in self.torque_joint_ids)
        self.n_torques = len(self.torque_names)
        self.joint_input_matrix = np.zeros((model.nv, self.n_torques))
        for k, j in enumerate(self.torque_joint_ids):
            self.joint_input_matrix[model.joints[j].idx_v, k] = 1.0

        if reference_configuration is None:
            reference_configuration = self.configuration(stance)
        q_ref = self.on_ground(self.check_configuration(reference_configuration, "reference_configuration"))
        self.reference_configuration = q_ref
        G = self.contact_kinematics(q_ref, np.zeros(model.nv)).jacobian
        order = [3 * k + ROW_KINDS.index(kind) for kind in ("forward", "normal", "lateral")
                 for k in range(self.n_wheels)]
        kept = _greedy_independent(G, order, rows=True)
        self.kept_rows = np.array(sorted(kept), dtype=int)
        self.set_aside_rows = np.array(sorted(set(range(G.shape[0])) - set(kept)), dtype=int)
        G_kept = G[self.kept_rows]
        wheel_v = [model.joints[w.joint_id].idx_v for w in self.wheels]
        dependent = _greedy_independent(G_kept, wheel_v + list(_ROOT_DEPENDENT_ORDER[root]), rows=False)
        others = [i for i in range(model.nv) if i not in dependent and i not in wheel_v and i >= model.joints[1].nv]
        while len(dependent) < len(self.kept_rows) and others:
            # the joint that keeps the block best conditioned (largest smallest singular value)
            best = max(others, key=lambda i: np.linalg.svd(G_kept[:, dependent + [i]], compute_uv=False)[-1])
            if np.linalg.svd(G_kept[:, dependent + [best]], compute_uv=False)[-1] <= 1e-6:
                break
            dependent.append(best)
            others.remove(best)
        if len(dependent) < len(self.kept_rows):
            raise URDFError("", f"the {len(self.kept_rows)} independent rolling conditions cannot be solved for "
                            "any choice of velocity entries", "wheel_joints", [w.name for w in self.wheels])
        self.dependent_velocity = np.array(dependent, dtype=int)
        self.independent_velocity = np.array([i for i in range(model.nv) if i not in dependent], dtype=int)
        self.speed_names = tuple(velocity_names[i] for i in self.independent_velocity)
        self.n_speeds = len(self.speed_names)
        self.rank_tolerance = _RANK_TOLERANCE
        self.consistency_tolerance = 1e-7

    @property
    def data(self) -> pin.Data:
        """This thread's ``pinocchio.Data`` of ``model``.

        Every thread evaluates on its own Data and keeps its own last state, so one
        robot may be used from several threads at once, with the serial numbers.
        """
        try:
            return self._local.data
        except AttributeError:  # this thread's first call
            self._local.data = self.model.createData()
            self._local.state_key, self._local.state = None, None
            return self._local.data

    # -- kinematics -----------------------------------------------------------

    def contact_kinematics(self, q: np.ndarray, v: np.ndarray) -> ContactKinematics:
        """Contact points, ``G(q)``, ``Gdot(q, v)`` and ``Gdot v`` (see :class:`ContactKinematics`).

        ``v`` is any Pinocchio velocity, shape ``(model.nv,)`` (not necessarily
        rolling).  Raises :class:`RollingContactError` if a wheel lies flat
        (its axle vertical), where the lowest rim point is undefined.
        """
        return self._contact_rates(self._contact_geometry(q), q, v)

    def _contact_geometry(self, q: np.ndarray) -> list[dict]:
        """Per wheel: placements, contact point, contact frame and ``G`` rows at ``q``."""
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)  # also the placements
        n = _NORMAL
        wheels = []
        for k, wheel in enumerate(self.wheels):
            placement = data.oMi[wheel.joint_id]
            o, R = placement.translation.copy(), placement.rotation
            J = pin.getJointJacobian(model, data, wheel.joint_id, pin.LOCAL_WORLD_ALIGNED)
            a = R @ wheel.axis
            c = o + R @ wheel.centre
            n_perp = n - a[2] * a
            s = math.sqrt(n_perp @ n_perp)
            if s < 1e-6:
                raise RollingContactError(f"wheel {wheel.name!r} lies flat (its axle is vertical): no lowest rim point",
                                          rows=(3 * k + 2,), value=float(s))
            d = n_perp / s
            p = c - wheel.radius * d
            t = _cross(a, n) / s
            frame = np.vstack((t, _cross(n, t), n))
            Jp = J[:3] - skew(p - o) @ J[3:]
            wheels.append({"J": J, "o": o, "a": a, "c": c, "s": s, "d": d, "p": p, "t": t, "frame": frame,
                           "Jp": Jp, "rows": frame @ Jp})
        return wheels

    def _contact_rates(self, geometry: list[dict], q: np.ndarray, v: np.ndarray) -> ContactKinematics:
        """``G``, ``Gdot`` and ``Gdot v`` from :meth:`_contact_geometry` at ``q`` and the velocity ``v``."""
        model, data = self.model, self.data
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        n = _NORMAL
        G = np.empty((3 * self.n_wheels, model.nv))
        G_dot = np.empty_like(G)
        points = np.empty((self.n_wheels, 3))
        for k, (wheel, g) in enumerate(zip(self.wheels, geometry, strict=True)):
            J, o, a, c, s, d, p, t = g["J"], g["o"], g["a"], g["c"], g["s"], g["d"], g["p"], g["t"]
            dJ = pin.getJointJacobianTimeVariation(model, data, wheel.joint_id, pin.LOCAL_WORLD_ALIGNED)
            v_o, omega = J[:3] @ v, J[3:] @ v
            # rates of the axle, of the rim's "up" direction d and of the geometric points c and p
            a_dot = _cross(omega, a)
            n_perp_dot = -a_dot[2] * a - a[2] * a_dot
            s_dot = d @ n_perp_dot
            d_dot = (n_perp_dot - d * s_dot) / s
            p_dot = v_o + _cross(omega, c - o) - wheel.radius * d_dot
            t_dot = (_cross(a_dot, n) - t * s_dot) / s
            frame_dot = np.vstack((t_dot, _cross(n, t_dot), np.zeros(3)))
            Jp_dot = dJ[:3] - skew(p_dot - v_o) @ J[3:] - skew(p - o) @ dJ[3:]
            G[3 * k:3 * k + 3] = g["rows"]
            G_dot[3 * k:3 * k + 3] = frame_dot @ g["Jp"] + g["frame"] @ Jp_dot
            points[k] = p
        return ContactKinematics(points, G, G_dot @ v, G_dot)

    def _jacobian(self, q: np.ndarray) -> np.ndarray:
        return np.vstack([g["rows"] for g in self._contact_geometry(q)])

    def contact_points(self, q: np.ndarray) -> np.ndarray:
        """Contact points (lowest rim points) [m], world frame, shape ``(n_wheels, 3)``."""
        q = self.check_configuration(q)
        return np.array([g["p"] for g in self._contact_geometry(q)])

    def contact_heights(self, q: np.ndarray) -> np.ndarray:
        """Height of each wheel's lowest rim point above the ground [m], shape ``(n_wheels,)``.

        Zero on the holonomic contact manifold.
        """
        return self.contact_points(q)[:, 2]

    def contact_velocities(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``G S u``: velocity [m/s] of each wheel's material point at its contact point.

        Shape ``(3 n_wheels,)``, contact-frame rows as ``row_names``.
        """
        q = self.check_configuration(q)
        u = checks.vector(u, self.n_speeds, "u")
        G = self._jacobian(q)
        return G @ (self._speed_map(G) @ u)

    def speed_map(self, q: np.ndarray) -> np.ndarray:
        """``S(q)``, shape ``(model.nv, n_speeds)``: ``v = S u`` satisfies the kept rolling rows."""
        q = self.check_configuration(q)
        return self._speed_map(self._jacobian(q))

    def velocity(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Pinocchio velocity ``v = S(q) u``, shape ``(model.nv,)``."""
        return self._state(q, u)["v"].copy()

    def speed_map_condition(self, q: np.ndarray) -> float:
        """Condition number of ``G_{R,d}``, the block the speed map inverts (large: a bad speed choice there)."""
        q = self.check_configuration(q)
        G = self._jacobian(q)
        return float(np.linalg.cond(G[np.ix_(self.kept_rows, self.dependent_velocity)]))

    def _speed_map(self, G: np.ndarray) -> np.ndarray:
        G_kept = G[self.kept_rows]
        S = np.zeros((self.model.nv, self.n_speeds))
        S[self.independent_velocity, np.arange(self.n_speeds)] = 1.0
        S[self.dependent_velocity] = -np.linalg.solve(G_kept[:, self.dependent_velocity],
                                                      G_kept[:, self.independent_velocity])
        return S

    # -- positions ------------------------------------------------------------

    def configuration(self, coordinates: Mapping[str, float] | None = None) -> np.ndarray:
        """Pinocchio configuration from named coordinates (not yet put on the ground: see :meth:`on_ground`).

        Names: the root's (free flyer ``x, y, z`` [m], ``roll, pitch, yaw``
        [rad], Z-Y-X Euler angles; planar ``x, y`` [m], ``psi`` [rad]) and the
        joint names [rad]; missing ones are 0.  Wheel angles are not limited.
        """
        coordinates = {} if coordinates is None else checks.mapping(coordinates, "coordinates")
        names = self.coordinate_names
        unknown = sorted(set(coordinates) - set(names), key=str)
        if unknown:
            raise InvalidInputError("coordinates", f"names from {list(names)}", unknown)
        value = {name: checks.real(coordinates.get(name, 0.0), f"coordinates[{name!r}]") for name in names}
        q = pin.neutral(self.model)
        if self.root == "free_flyer":
            q[:3] = value["x"], value["y"], value["z"]
            rotation = pin.rpy.rpyToMatrix(value["roll"], value["pitch"], value["yaw"])
            q[3:7] = pin.Quaternion(rotation).coeffs()
        else:
            q[:4] = value["x"], value["y"], math.cos(value["psi"]), math.sin(value["psi"])
        for j in range(2, self.model.njoints):
            joint = self.model.joints[j]
            angle = value[self.model.names[j]]
            if joint.nq == 2:
                q[joint.idx_q], q[joint.idx_q + 1] = math.cos(angle), math.sin(angle)
            else:
                q[joint.idx_q] = angle
        return q

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        """Root coordinates then joint names (see :meth:`configuration`)."""
        root = ("x", "y", "z", "roll", "pitch", "yaw") if self.root == "free_flyer" else ("x", "y", "psi")
        return root + tuple(self.model.names[j] for j in range(2, self.model.njoints))

    def coordinates(self, q: np.ndarray) -> dict[str, float]:
        """Named coordinates of ``q`` (inverse of :meth:`configuration`; angles of continuous joints in (-pi, pi])."""
        q = self.check_configuration(q)
        if self.root == "free_flyer":
            rpy = pin.rpy.matrixToRpy(pin.Quaternion(q[3:7]).toRotationMatrix())
            values = {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]),
                      "roll": float(rpy[0]), "pitch": float(rpy[1]), "yaw": float(rpy[2])}
        else:
            values = {"x": float(q[0]), "y": float(q[1]), "psi": math.atan2(q[3], q[2])}
        for j in range(2, self.model.njoints):
            joint = self.model.joints[j]
            values[self.model.names[j]] = (math.atan2(q[joint.idx_q + 1], q[joint.idx_q]) if joint.nq == 2
                                           else float(q[joint.idx_q]))
        return values

    def integrate(self, q: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """``q`` moved by the Pinocchio velocity ``S(q) u`` for ``dt`` seconds.

        First order in ``S``'s change: the contact heights drift at ``O(dt^2)``; correct them
        with :meth:`on_ground`.
        """
        q = self.check_configuration(q)
        u = checks.vector(u, self.n_speeds, "u")
        dt = checks.real(dt, "dt")
        return pin.integrate(self.model, q, self.speed_map(q) @ (u * dt))

    def on_ground(self, q: np.ndarray, tolerance: float = 1e-12, max_iterations: int = 20) -> np.ndarray:
        """``q`` moved (least change) so that every contact height is zero [m].

        Gauss-Newton on the heights with the normal rows of ``G`` as their
        gradient, moving only the dependent velocity entries (those the speed
        map solves for: for Upkie the root's height and roll; for Centauro on
        free legs also two leg joints), so that the independent coordinates
        stay as given.  Before the speed map exists (finding the reference
        stance) only the root's vertical entries move (free flyer: z, then
        roll, then pitch, as many as the wheels need).

        Raises:
            RollingContactError: the heights cannot be brought below ``tolerance``.
        """
        q = self.check_configuration(q).copy()
        dependent = getattr(self, "dependent_velocity", None)
        if dependent is not None:
            movable: Sequence[int] = [int(i) for i in dependent]
        else:
            movable = (2, 3, 4) if self.root == "free_flyer" else ()
        heights = np.zeros(self.n_wheels)
        for _ in range(max_iterations):
            geometry = self._contact_geometry(q)
            heights = np.array([g["p"][2] for g in geometry])
            if np.abs(heights).max() <= tolerance:
                return q
            gradient = np.array([g["rows"][2] for g in geometry])
            columns = _greedy_independent(gradient, movable, rows=False)
            if not columns:
                break
            step = np.zeros(self.model.nv)
            step[columns] = -np.linalg.lstsq(gradient[:, columns], heights, rcond=1e-10)[0]
            q = pin.integrate(self.model, q, step)
        raise RollingContactError(f"cannot put the wheels on the ground: contact heights {heights.tolist()} m",
                                  rows=tuple(3 * k + 2 for k in range(self.n_wheels)),
                                  value=float(np.abs(heights).max()))

    def check_configuration(self, q: np.ndarray, name: str = "q") -> np.ndarray:
        """Return ``q`` if it is a valid configuration, shape ``(model.nq,)``, or raise."""
        q = checks.vector(q, self.model.nq, name)
        if not pin.isNormalized(self.model, q, NORMALIZATION_TOLERANCE):
            raise InvalidInputError(name, "a normalized configuration (unit quaternion and (cos, sin) pairs)",
                                    "a configuration off the manifold", "build it with configuration()")
        return q

    # -- reduced terms ---------------------------------------------------------

    def _state(self, q: np.ndarray, u: np.ndarray) -> dict[str, np.ndarray]:
        """Everything the reduced terms need at ``(q, u)``, kept for this thread's last state."""
        q = self.check_configuration(q).copy()  # copies: the caller may change its arrays afterwards
        u = checks.vector(u, self.n_speeds, "u").copy()
        key = (q.tobytes(), u.tobytes())
        data, local = self.data, self._local
        if key == local.state_key:
            return local.state
        geometry = self._contact_geometry(q)
        S = self._speed_map(np.vstack([g["rows"] for g in geometry]))
        v = S @ u
        kin = self._contact_rates(geometry, q, v)
        G, G_dot = kin.jacobian, kin.jacobian_rate
        kept, aside = self.kept_rows, self.set_aside_rows
        G_d = G[np.ix_(kept, self.dependent_velocity)]
        # Sdot = -P_d^T G_{R,d}^{-1} Gdot_R S  (from d/dt (G_R S) = 0, independent rows of S constant)
        S_dot = np.zeros_like(S)
        S_dot[self.dependent_velocity] = -np.linalg.solve(G_d, G_dot[kept] @ S)
        S_dot_u = S_dot @ u
        M = pin.crba(self.model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.nonLinearEffects(self.model, data, q, v).copy()
        state = {"q": q, "u": u, "S": S, "v": v, "S_dot": S_dot, "S_dot_u": S_dot_u, "M": M, "h": h,
                 "G": G, "drift": kin.drift,
                 "E": G[aside] @ S, "e": G[aside] @ S_dot_u + kin.drift[aside]}
        local.state_key, local.state = key, state
        return state

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """``A(q) = S^T M S``, shape ``(n_speeds, n_speeds)``, symmetric positive definite."""
        state = self._state(q, np.zeros(self.n_speeds))
        return state["S"].T @ state["M"] @ state["S"]

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """``Q(q) = S^T g = dV/du`` [N or N m], shape ``(n_speeds,)``."""
        q = self.check_configuration(q)
        g = pin.computeGeneralizedGravity(self.model, self.data, q)
        return self.speed_map(q).T @ g

    def nonlinear_effects(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``C(q, u) u + Q(q) = S^T (C_pin v + g + M Sdot u)``, shape ``(n_speeds,)``."""
        state = self._state(q, u)
        return state["S"].T @ (state["h"] + state["M"] @ state["S_dot_u"])

    def coriolis_matrix(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``C(q, u) = S^T (C_pin(q, S u) S + M Sdot)``, shape ``(n_speeds, n_speeds)``; ``Adot - 2 C`` is skew."""
        state = self._state(q, u)
        C_pin = pin.computeCoriolisMatrix(self.model, self.data, state["q"], state["v"])
        return state["S"].T @ (C_pin @ state["S"] + state["M"] @ state["S_dot"])

    def input_matrix(self, q: np.ndarray) -> np.ndarray:
        """``B(q) = S^T B_full``, shape ``(n_speeds, n_torques)``: generalized forces of unit joint torques."""
        return self.speed_map(q).T @ self.joint_input_matrix

    def set_aside_constraints(self, q: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(E, e)``: the set-aside rolling rows as ``E udot = -e`` on the speeds.

        Shapes ``(n_set_aside, n_speeds)`` and ``(n_set_aside,)``.
        """
        state = self._state(q, u)
        return state["E"].copy(), state["e"].copy()

    def admissible_speeds(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``u`` made to satisfy the set-aside rows ``E u = 0``, shape ``(n_speeds,)``.

        The change is the one of least kinetic energy (an ``A``-orthogonal projection).  Directions
        where ``E`` is singular are left alone.
        """
        u = checks.vector(u, self.n_speeds, "u")
        if not len(self.set_aside_rows):
            return u.copy()
        state = self._state(q, np.zeros(self.n_speeds))
        E = state["E"]
        _, sigma, Vt = np.linalg.svd(E, full_matrices=False)
        active = sigma > self.rank_tolerance
        if not active.any():
            return u.copy()
        E_a = Vt[active]
        A = state["S"].T @ state["M"] @ state["S"]
        A_inv_Et = np.linalg.solve(A, E_a.T)
        return u - A_inv_Et @ np.linalg.solve(E_a @ A_inv_Et, E_a @ u)

    def wrench_forces(self, q: np.ndarray, wrenches: Mapping[str, np.ndarray] | None) -> np.ndarray:
        """``sum_k S^T J_k^T w_k``, shape ``(n_speeds,)``, of wrenches on model frames.

        Each wrench ``w_k``, shape ``(6,)``: force [N]; torque [N m] at the frame origin, world-aligned axes.
        """
        if not wrenches:
            return np.zeros(self.n_speeds)
        total = np.zeros(self.model.nv)
        q = self.check_configuration(q)
        checks.mapping(wrenches, "wrenches")
        for frame, wrench in wrenches.items():
            if not isinstance(frame, str) or not self.model.existFrame(frame):
                raise InvalidInputError("wrenches", "keys that are frame names of the model", repr(frame))
            wrench = checks.vector(wrench, 6, f"wrenches[{frame!r}]")
            J = pin.computeFrameJacobian(self.model, self.data, q, self.model.getFrameId(frame),
                                         pin.LOCAL_WORLD_ALIGNED)
            total += J.T @ wrench
        return self.speed_map(q).T @ total

    def forward_dynamics(self, q: np.ndarray, u: np.ndarray, tau: np.ndarray,
                         wrenches: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
        """Accelerations ``udot``, shape ``(n_speeds,)``, under joint torques ``tau`` and wrenches.

        Solves ``A udot = F + E^T lambda``, ``E udot = -e`` with
        ``F = B tau + J^T f - C u - Q``; directions in which ``E`` is singular
        (singular value below ``rank_tolerance``) carry no force, so there the
        drift ``e`` must vanish (to ``consistency_tolerance`` [m/s^2]).

        Raises:
            RollingContactError: ideal rolling has no finite-force solution
                (e.g. turning at Upkie's mirror-symmetric stance while its legs
                move asymmetrically).
        """
        state = self._state(q, u)
        udot, _ = self._solve(state, checks.vector(tau, self.n_torques, "tau"), wrenches)
        return udot

    def contact_forces(self, q: np.ndarray, u: np.ndarray, tau: np.ndarray,
                       wrenches: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
        """Ground forces on the wheels, contact-frame rows as ``row_names`` [N], shape ``(3 n_wheels,)``.

        The least-norm ``lambda`` with ``G^T lambda = M vdot + C_pin v + g - B tau - J^T f``
        (unique unless rows are redundant, as for a four-wheel table's normal forces).
        """
        state = self._state(q, u)
        tau = checks.vector(tau, self.n_torques, "tau")
        udot, _ = self._solve(state, tau, wrenches)
        vdot = state["S"] @ udot + state["S_dot_u"]
        external = np.zeros(self.model.nv)
        if wrenches:
            external = np.linalg.lstsq(state["S"].T, self.wrench_forces(q, wrenches), rcond=None)[0]
        rhs = state["M"] @ vdot + state["h"] - self.joint_input_matrix @ tau - external
        return np.linalg.lstsq(state["G"].T, rhs, rcond=1e-12)[0]

    def _solve(self, state, tau, wrenches) -> tuple[np.ndarray, np.ndarray]:
        S = state["S"]
        A = S.T @ state["M"] @ S
        F = S.T @ (self.joint_input_matrix @ tau - state["h"] - state["M"] @ state["S_dot_u"])
        if wrenches:
            F = F + self.wrench_forces(state["q"], wrenches)
        if not len(self.set_aside_rows):
            return np.linalg.solve(A, F), np.zeros(0)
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
                rows=tuple(int(r) for r in self.set_aside_rows), value=float(np.abs(inactive_drift).max()))
        if not active.any():
            return np.linalg.solve(A, F), np.zeros(0)
        E_a = sigma[active, None] * Vt[active]
        e_a = U[:, active].T @ e
        A_inv_F = np.linalg.solve(A, F)
        A_inv_Et = np.linalg.solve(A, E_a.T)
        lam = np.linalg.solve(E_a @ A_inv_Et, -e_a - E_a @ A_inv_F)
        return A_inv_F + A_inv_Et @ lam, lam

    def inverse_dynamics(self, q: np.ndarray, u: np.ndarray, udot: np.ndarray,
                         wrenches: Mapping[str, np.ndarray] | None = None) -> InverseDynamics:
        """Generalized forces ``F = A udot + C u + Q - J^T f`` and the torques that best supply them.

        ``torques`` are the least-squares solution of ``B tau = F`` and
        ``residual = F - B tau`` (nonzero on the directions no motor drives,
        e.g. Upkie's pitch about the wheel axle).  The set-aside rows' force is
        not included: where ``E`` is nonzero, add ``E^T lambda`` yourself.
        """
        udot = checks.vector(udot, self.n_speeds, "udot")
        forces = self.mass_matrix(q) @ udot + self.nonlinear_effects(q, u)
        if wrenches:
            forces -= self.wrench_forces(q, wrenches)
        B = self.input_matrix(q)
        torques = np.linalg.lstsq(B, forces, rcond=None)[0]
        return InverseDynamics(forces, torques, forces - B @ torques)

    def frame_jacobian(self, q: np.ndarray, frame: str) -> np.ndarray:
        """Jacobian of a model frame in the speeds, shape ``(6, n_speeds)``.

        Rows: linear velocity of its origin [m/s] then angular velocity [rad/s], world-aligned axes.
        """
        q = self.check_configuration(q)
        if not isinstance(frame, str) or not self.model.existFrame(frame):
            raise InvalidInputError("frame", "a frame name of the model", repr(frame))
        J = pin.computeFrameJacobian(self.model, self.data, q, self.model.getFrameId(frame), pin.LOCAL_WORLD_ALIGNED)
        return J @ self.speed_map(q)

    def potential_energy(self, q: np.ndarray) -> float:
        """Gravitational potential energy V [J] (zero at the world origin's height)."""
        return float(pin.computePotentialEnergy(self.model, self.data, self.check_configuration(q)))

    def kinetic_energy(self, q: np.ndarray, u: np.ndarray) -> float:
        """``u^T A u / 2`` [J]."""
        u = checks.vector(u, self.n_speeds, "u")
        return 0.5 * float(u @ self.mass_matrix(q) @ u)


def _greedy_independent(G: np.ndarray, order: Sequence[int], rows: bool) -> list[int]:
    """Indices from ``order`` (of rows or columns of ``G``) kept when each raises the rank."""
    chosen: list[int] = []
    scale = max(1.0, float(np.abs(G).max()))
    for index in order:
        trial = chosen + [index]
        block = G[trial] if rows else G[:, trial]
        singular_values = np.linalg.svd(block, compute_uv=False)
        if len(singular_values) == len(trial) and singular_values.min() > 1e-6 * scale:
            chosen = trial
    return chosen


# -- loading ------------------------------------------------------------------

def wheel_from_urdf(model: pin.Model, urdf: yourdfpy.URDF, urdf_path: str | os.PathLike,
                    joint_name: str) -> Wheel:
    """The rim of wheel joint ``joint_name``: the largest collision cylinder on its body.

    A link without collision geometry offers its visual cylinders instead.

    The centre and radius come from that cylinder (not the joint origin, nor
    any ``..._contact`` frame); its axis must be the joint's axis and its
    centre on it, or the wheel would wobble.

    Raises:
        URDFError: no such revolute/continuous joint, no cylinder, or a cylinder off the joint axis.
    """
    path = str(urdf_path)
    if not isinstance(joint_name, str) or not model.existJointName(joint_name):
        raise URDFError(path, "no such joint (wheel_joints)", f"joint {joint_name!r}", joint_name)
    joint_id = model.getJointId(joint_name)
    joint = urdf.joint_map.get(joint_name)
    if joint is None or joint.type not in ("revolute", "continuous"):
        raise URDFError(path, "a wheel joint must be revolute or continuous", f"joint {joint_name!r}",
                        None if joint is None else joint.type)
    axis = np.array([1.0, 0.0, 0.0]) if joint.axis is None else np.asarray(joint.axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    best: tuple[RoundShape, str] | None = None
    for link in urdf.robot.links:
        if not model.existFrame(link.name, pin.BODY):
            continue
        frame = model.frames[model.getFrameId(link.name, pin.BODY)]
        if frame.parentJoint != joint_id:
            continue
        # collision shapes first: visual ones only if the link has no collision shape
        for shape in round_shapes(link, frame.placement, ("collision",) if link.collisions else ("visual",)):
            if shape.axis is not None and (best is None or shape.radius > best[0].radius):
                best = (shape, link.name)
    if best is None:
        raise URDFError(path, "the wheel's body has no collision cylinder to read its rim from",
                        f"joint {joint_name!r}")
    rim, link_name = best
    radius, centre = rim.radius, rim.centre
    cylinder_axis = rim.axis
    assert cylinder_axis is not None  # only cylinders were kept
    if np.linalg.norm(np.cross(cylinder_axis, axis)) > 1e-9 or np.linalg.norm(np.cross(centre, axis)) > 1e-9:
        raise URDFError(path, "the wheel's collision cylinder must be centred on the joint axis and turn about it",
                        f"link {link_name!r}", {"cylinder_axis": cylinder_axis.tolist(), "centre": centre.tolist()})
    return Wheel(joint_name, joint_id, centre.copy(), axis, radius)


def load_wheel_legged(urdf_path: str | os.PathLike, wheel_joints: Sequence[str], *, root: str = "free_flyer",
                      locked_joints: Mapping[str, float] | Sequence[str] = (),
                      stance: Mapping[str, float] | None = None) -> RollingContactRobot:
    """Load a robot whose wheels may hang anywhere in the tree.

    Args:
        urdf_path: the URDF.
        wheel_joints: names of the wheel joints (any number >= 1).
        root: ``"free_flyer"`` (6 root speeds) or ``"planar"`` (x, y, psi on the ground).
        locked_joints: joint names to lock at 0, or a mapping name -> angle [rad].
        stance: joint name -> angle [rad] of the reference stance at which
            redundant rolling rows and the dependent speeds are chosen (see the
            module); missing joints at 0.  Choose the nominal, e.g. mirror-symmetric, stance.

    Raises:
        InvalidInputError: a bad ``root`` or ``locked_joints``.
        URDFError: a missing file, joint or wheel cylinder.
    """
    checks.choice(root, ROOTS, "root")
    if isinstance(wheel_joints, str) or not isinstance(wheel_joints, Sequence) or not wheel_joints:
        raise InvalidInputError("wheel_joints", "a non-empty sequence of joint names", repr(wheel_joints))
    if isinstance(locked_joints, Mapping):
        locked_joints = {name: checks.real(value, f"locked_joints[{name!r}]") for name, value in locked_joints.items()}
    else:
        if isinstance(locked_joints, str):
            raise InvalidInputError("locked_joints", "joint names or a mapping name -> value", repr(locked_joints))
        locked_joints = {name: 0.0 for name in locked_joints}
    for name in wheel_joints:
        if name in locked_joints:
            raise InvalidInputError("locked_joints", "no wheel joints", repr(name))
    # The same checked reading as load_robot's: physical inertias, limits, axes, mimic joints, quiet parsers.
    description = load_description(urdf_path, locked_joints, root=root)
    model, urdf, path = description.model, description.urdf, description.path
    wheels = [wheel_from_urdf(model, urdf, path, name) for name in wheel_joints]
    return RollingContactRobot(model, wheels, root, reference_configuration=None, stance=stance)
