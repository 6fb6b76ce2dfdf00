"""The reduced dynamics of many states in one call, by Pinocchio's parallel ABA and RNEA.

Pinocchio's ``abaInParallel`` and ``rneaInParallel`` evaluate one model (one
``ModelPool``) at a batch of states; the model's gravity is the same for all
of them.  The speed model of :mod:`krang_dyn.model.quasi_velocity` needs its
gravity changed per state (the turning term ``-xdot psidot`` along y0), so the
batch runs on a sibling of it whose root carries that term itself:

- the speed model's root (a prismatic joint along x0, then a revolute joint
  about z0) becomes one planar joint ``(v_x, v_y, omega)`` in the root's own
  axes, as in the full model.  Its motion subspace is constant in those axes,
  so at ``v_y = 0`` the root's acceleration is exactly the rolling base's: the
  ``xdot psidot`` term comes out of Pinocchio's velocity products, for every
  state of the batch;
- ``v_y`` is the no-skid direction.  Its joint gets an armature of
  ``1e30 kg``: ABA's articulated inertia of that joint is then ``1e30 +
  O(10^3)``, which rounds to ``1e30``, so its acceleration is ``O(1e-27)`` and
  what it passes on to the parent and the children is below the last bit of
  every other entry.  In floating point that is the locked (no-skid) joint,
  not an approximation of it at some stiffness.  RNEA is exact with ``a_y = 0``
  (its ``v_y`` row, the lateral constraint force, is dropped).

The results agree with the speed model's per-state calls to round-off (the
tests hold them to ``1e-12`` relative).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import pinocchio as pin


class _PerState(Protocol):
    """The per-state methods the loops call."""

    def forward_dynamics(self, q: np.ndarray, u: np.ndarray, generalized_forces: np.ndarray) -> np.ndarray: ...
    def inverse_dynamics(self, q: np.ndarray, u: np.ndarray, udot: np.ndarray) -> np.ndarray: ...
    def nonlinear_effects(self, q: np.ndarray, u: np.ndarray) -> np.ndarray: ...
    def gravity(self, q: np.ndarray) -> np.ndarray: ...


class StateLoops:
    """The batch methods as loops over the states, for a core without a parallel call.

    Rows are states: ``q`` shape ``(N, nq)``; ``u``, ``udot`` and the generalized forces
    ``F`` shape ``(N, n_speeds)``.  ``num_threads`` is accepted for the parallel cores'
    signature and ignored.
    """

    def forward_dynamics_batch(
        self: _PerState, q: np.ndarray, u: np.ndarray, generalized_forces: np.ndarray, num_threads: int = 1
    ) -> np.ndarray:
        """``forward_dynamics`` of ``N`` states, shape ``(N, n_speeds)``."""
        return np.array([self.forward_dynamics(*state) for state in zip(q, u, generalized_forces, strict=True)])

    def inverse_dynamics_batch(
        self: _PerState, q: np.ndarray, u: np.ndarray, udot: np.ndarray, num_threads: int = 1
    ) -> np.ndarray:
        """``inverse_dynamics`` of ``N`` states, shape ``(N, n_speeds)``."""
        return np.array([self.inverse_dynamics(*state) for state in zip(q, u, udot, strict=True)])

    def nonlinear_effects_batch(self: _PerState, q: np.ndarray, u: np.ndarray, num_threads: int = 1) -> np.ndarray:
        """``nonlinear_effects`` of ``N`` states, shape ``(N, n_speeds)``."""
        return np.array([self.nonlinear_effects(*state) for state in zip(q, u, strict=True)])

    def gravity_batch(self: _PerState, q: np.ndarray, num_threads: int = 1) -> np.ndarray:
        """``gravity`` of ``N`` states, shape ``(N, n_speeds)``."""
        return np.array([self.gravity(configuration) for configuration in q])


LOCK_ARMATURE = 1e30
"""Armature [kg] on the root's lateral direction: locks it in floating point (see the module docstring)."""


def build_batch_model(speed: pin.Model) -> pin.Model:
    """The speed model with its ``x, psi`` root joints replaced by a laterally locked planar joint.

    The joint order is otherwise the same.

    ``q = (0, 0, 1, 0, tree joints)``, ``v = (xdot, 0, psidot, tree speeds)``.
    """
    batch = pin.Model()
    batch.gravity = pin.Motion(speed.gravity)
    root = batch.addJoint(0, pin.JointModelPlanar(), pin.SE3.Identity(), "base")
    # The x joint carries a point mass at the origin (the wheels' spin), the psi
    # joint the root link, the locked wheels and their yaw inertia: one body now.
    batch.appendBodyToJoint(root, speed.inertias[1] + speed.inertias[2], pin.SE3.Identity())
    for j in range(3, speed.njoints):
        parent = speed.parents[j]
        new_parent = root if parent in (1, 2) else parent - 1
        joint = batch.addJoint(new_parent, speed.joints[j], speed.jointPlacements[j], speed.names[j])
        batch.appendBodyToJoint(joint, speed.inertias[j], pin.SE3.Identity())
    armature = np.concatenate(([0.0, LOCK_ARMATURE, 0.0], speed.armature[2:]))
    batch.armature = armature
    return batch


class BatchDynamics:
    """Reduced terms for ``N`` states at once; no argument checks.

    Arrays are row-per-state: ``q`` shape ``(N, nq)`` (full-model
    configurations), ``u``, ``udot`` and generalized forces ``F`` shape
    ``(N, n_speeds)``.  ``num_threads`` is the number of OpenMP threads
    Pinocchio uses.  Not for concurrent use from several Python threads (the
    pools hold Pinocchio data).
    """

    def __init__(self, model: pin.Model, tree_q: np.ndarray) -> None:
        """Batches on ``model``, from :func:`build_batch_model` (shared: nothing writes it).

        ``tree_q``: indices of the tree joints' entries in the full configuration.
        """
        self.model = model
        self.n_speeds = model.nv - 1
        self._tree_q = tree_q
        self._pools: dict[int, pin.ModelPool] = {}

    def _pool(self, num_threads: int) -> pin.ModelPool:
        pool = self._pools.get(num_threads)
        if pool is None:
            pool = self._pools[num_threads] = pin.ModelPool(self.model, num_threads)
        return pool

    def _configurations(self, q: np.ndarray) -> np.ndarray:
        """Batch-model configurations, shape ``(nq_batch, N)`` (a transposed view: one state per column)."""
        rows = np.empty((len(q), self.model.nq))
        rows[:, :4] = (0.0, 0.0, 1.0, 0.0)
        rows[:, 4:] = q[:, self._tree_q]
        return rows.T

    def _velocities(self, u: np.ndarray) -> np.ndarray:
        """``(xdot, 0, psidot, tree speeds)`` per column, shape ``(n_speeds + 1, N)``."""
        rows = np.empty((len(u), self.n_speeds + 1))
        rows[:, 0] = u[:, 0]
        rows[:, 1] = 0.0
        rows[:, 2:] = u[:, 1:]
        return rows.T

    def _speeds(self, columns: np.ndarray) -> np.ndarray:
        """Drop the lateral row of a ``(n_speeds + 1, N)`` result: ``(N, n_speeds)``."""
        rows = columns.reshape(self.n_speeds + 1, -1).T  # Pinocchio returns a vector for N = 1
        return np.concatenate((rows[:, :1], rows[:, 2:]), axis=1)

    def forward_dynamics(
        self, q: np.ndarray, u: np.ndarray, generalized_forces: np.ndarray, num_threads: int = 1
    ) -> np.ndarray:
        """``udot`` per state, shape ``(N, n_speeds)``."""
        accelerations = pin.abaInParallel(
            num_threads,
            self._pool(num_threads),
            self._configurations(q),
            self._velocities(u),
            self._velocities(generalized_forces),
        )
        return self._speeds(accelerations)

    def inverse_dynamics(self, q: np.ndarray, u: np.ndarray, udot: np.ndarray, num_threads: int = 1) -> np.ndarray:
        """``F = A udot + C u + Q`` per state, shape ``(N, n_speeds)``."""
        forces = pin.rneaInParallel(
            num_threads, self._pool(num_threads), self._configurations(q), self._velocities(u), self._velocities(udot)
        )
        return self._speeds(forces)

    def nonlinear_effects(self, q: np.ndarray, u: np.ndarray, num_threads: int = 1) -> np.ndarray:
        """``C(q, u) u + Q(q)`` per state, shape ``(N, n_speeds)``."""
        return self.inverse_dynamics(q, u, np.zeros_like(u), num_threads)

    def gravity(self, q: np.ndarray, num_threads: int = 1) -> np.ndarray:
        """``Q(q)`` per state, shape ``(N, n_speeds)``."""
        zeros = np.zeros((len(q), self.n_speeds))
        return self.inverse_dynamics(q, zeros, zeros, num_threads)
