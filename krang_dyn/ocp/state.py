"""The state ``x = (q, u)`` of a rolling robot, as a Crocoddyl state on the speeds' chart.

``x`` stacks Pinocchio's configuration ``q`` (``nq``) and the speeds ``u`` (``n_speeds``); its
tangent ``dx = (delta, du)`` has ``2 n_speeds`` entries, ``delta`` on the chart of
:class:`~krang_dyn.ocp.dynamics.RollingDynamics` (``q(delta) = on_ground(q (+) S(q) delta)``), so
``integrate`` moves the heading, the position and the wheel angles together, as the wheels roll,
and Crocoddyl's integrators (``v dt + a dt^2``, ``a dt`` on the two halves) apply unchanged.

``diff(x0, x1)`` reads the chart off Pinocchio's ``difference(q0, q1)``: the speeds' own rows
(the rows of ``S`` that are unit rows), else the least-squares ``S^+``.  A rolling base is
nonholonomic: two configurations differ also in ways no speed produces (a sideways offset, the
wheel angles against the distance), which ``diff`` does not see; ``integrate(x, diff(x, y))``
is ``y`` only where ``y`` is on the chart of ``x``.  The Jacobians take ``S`` as constant over a
step (exact on a two-wheeled base) and drop the part of a displacement that leaves the chart
(for a heading change followed by a forward move, the sideways offset): goals on the world
position are costs on ``q`` itself (:mod:`krang_dyn.ocp.costs`), which see it.
"""

from __future__ import annotations

import crocoddyl
import numpy as np
import pinocchio as pin

from krang_dyn.errors import RollingContactError
from krang_dyn.ocp.dynamics import FixedBaseDynamics, RollingDynamics, chart_rows


class RollingState(crocoddyl.StateAbstract):
    """Crocoddyl state ``(q, u)`` with the chart's ``integrate`` and ``diff`` (see the module).

    Args:
        dynamics: a :class:`~krang_dyn.ocp.dynamics.RollingDynamics` or
            :class:`~krang_dyn.ocp.dynamics.FixedBaseDynamics`.
        q_reference: a configuration (default the model's neutral), ``zero()``'s and where the
            speeds' own rows of ``S`` are found.
    """

    def __init__(self, dynamics: RollingDynamics | FixedBaseDynamics, q_reference: np.ndarray | None = None) -> None:
        self.dynamics = dynamics
        model = dynamics.model
        n = dynamics.n_speeds
        crocoddyl.StateAbstract.__init__(self, model.nq + n, 2 * n)
        self.model = model
        self.n_speeds = n
        self.q_reference = pin.neutral(model) if q_reference is None else np.array(q_reference, dtype=float)
        self._rows = chart_rows(dynamics.speed_map(self.q_reference))
        self._reader = None
        if self._rows is not None:
            self._reader = np.zeros((n, model.nv))
            self._reader[np.arange(n), self._rows] = 1.0
        self._identity = np.eye(2 * n)
        self._last_jacobians: tuple[bytes, np.ndarray, np.ndarray] | None = None  # the blocks of (x, dx)

    def reader(self, q: np.ndarray) -> np.ndarray:
        """``R``, shape ``(n_speeds, nv)``, ``R S(q) = I``: the chart displacement of a tangent one."""
        if self._reader is not None:
            return self._reader
        return np.linalg.pinv(self.dynamics.speed_map(q))

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(q, u)`` of ``x``."""
        nq = self.model.nq
        return x[:nq], x[nq:]

    def zero(self) -> np.ndarray:
        """``(q_reference, 0)``."""
        return np.concatenate([self.q_reference, np.zeros(self.n_speeds)])

    def rand(self) -> np.ndarray:
        """``q_reference`` moved by a random chart displacement, random speeds."""
        rng = np.random.default_rng()
        q = self.dynamics.move(self.q_reference, 0.1 * rng.standard_normal(self.n_speeds))
        return np.concatenate([q, rng.standard_normal(self.n_speeds)])

    def diff(self, x0: np.ndarray, x1: np.ndarray) -> np.ndarray:
        """``(R pin.difference(q0, q1), u1 - u0)``, shape ``(2 n_speeds,)``."""
        q0, u0 = self.split(x0)
        q1, u1 = self.split(x1)
        return np.concatenate([self._read(q0, pin.difference(self.model, q0, q1)), u1 - u0])

    def _read(self, q: np.ndarray, tangent: np.ndarray) -> np.ndarray:
        """``R(q) tangent`` (rows of ``tangent``: the full model's tangent at ``q``)."""
        if self._rows is not None:
            return tangent[self._rows]
        return self.reader(q) @ tangent

    def integrate(self, x: np.ndarray, dx: np.ndarray) -> np.ndarray:
        """``(q(delta), u + du)``, shape ``(nq + n_speeds,)``.

        A displacement the wheels cannot follow on the ground (``on_ground`` finds no contact,
        :class:`~krang_dyn.errors.RollingContactError`) gives NaN everywhere: a trial step of
        Crocoddyl's line search that far is then refused by its NaN check and a shorter one
        tried, where a Python exception raised inside the solver would end the solve.
        """
        q, u = self.split(x)
        n = self.n_speeds
        try:
            moved = self.dynamics.move(q, dx[:n])
        except RollingContactError:
            return np.full(self.nx, np.nan)
        return np.concatenate([moved, u + dx[n:]])

    def Jdiff(self, x0: np.ndarray, x1: np.ndarray, firstsecond: crocoddyl.Jcomponent = crocoddyl.Jcomponent.both):
        """``d diff / d x0`` or ``d diff / d x1``, ``(2 n, 2 n)``, or both in a list (``firstsecond``)."""
        q0, _ = self.split(x0)
        q1, _ = self.split(x1)
        first = second = None
        if firstsecond != crocoddyl.Jcomponent.second:
            first = -self._identity
            first[: self.n_speeds, : self.n_speeds] = self.Jdiff_configuration(q0, q1, pin.ARG0)
        if firstsecond != crocoddyl.Jcomponent.first:
            second = self._identity.copy()
            second[: self.n_speeds, : self.n_speeds] = self.Jdiff_configuration(q0, q1, pin.ARG1)
        return _pick(firstsecond, first, second)

    def Jdiff_configuration(self, q0: np.ndarray, q1: np.ndarray, argument: pin.ArgumentPosition) -> np.ndarray:
        """The chart block of :meth:`Jdiff`, ``(n_speeds, n_speeds)``, along ``q0`` (``pin.ARG0``) or ``q1`` (``ARG1``).

        (The speeds' block is ``-I`` or ``I``.)
        """
        J = pin.dDifference(self.model, q0, q1, argument)
        return self._read(q0, J) @ self.dynamics.speed_map(q0 if argument == pin.ARG0 else q1)

    def Jintegrate(self, x: np.ndarray, dx: np.ndarray, firstsecond: crocoddyl.Jcomponent = crocoddyl.Jcomponent.both):
        """``d integrate / d x`` and / or ``/ d dx``, each ``(2 n, 2 n)``, tangents at ``x`` and at the result."""
        first_block, second_block = self._integrate_blocks(np.asarray(x), np.asarray(dx))
        n = self.n_speeds
        first = second = None
        if firstsecond != crocoddyl.Jcomponent.second:
            first = self._identity.copy()
            first[:n, :n] = first_block
        if firstsecond != crocoddyl.Jcomponent.first:
            second = self._identity.copy()
            second[:n, :n] = second_block
        return _pick(firstsecond, first, second)

    def _integrate_blocks(self, x: np.ndarray, dx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The chart blocks of :meth:`Jintegrate` (``/ d x``, ``/ d dx``), each ``(n, n)``; the speeds' are ``I``."""
        key = x.tobytes() + dx.tobytes()
        if self._last_jacobians is None or self._last_jacobians[0] != key:
            # Crocoddyl's Euler step asks for both at the same point, in three calls
            q, _ = self.split(x)
            n = self.n_speeds
            S = self.dynamics.speed_map(q)
            v = S @ dx[:n]
            q_next = q if self._rows is not None else self.dynamics.move(q, dx[:n])  # R is constant then
            first = self._read(q_next, pin.dIntegrate(self.model, q, v, pin.ARG0)) @ S
            second = self._read(q_next, pin.dIntegrate(self.model, q, v, pin.ARG1)) @ S
            self._last_jacobians = (key, first, second)
        _, first, second = self._last_jacobians
        return first, second

    def JintegrateTransport(
        self, x: np.ndarray, dx: np.ndarray, Jin: np.ndarray, firstsecond: crocoddyl.Jcomponent
    ) -> np.ndarray:
        """``Jin`` (rows: tangent at ``x``) carried by ``d integrate / d dx`` (or ``/ d x``).

        By blocks: the chart rows by the chart block, the speeds' rows unchanged (their block is ``I``).
        """
        first_block, second_block = self._integrate_blocks(np.asarray(x), np.asarray(dx))
        block = second_block if firstsecond == crocoddyl.Jcomponent.second else first_block
        n = self.n_speeds
        out = np.array(Jin, dtype=float)
        out[:n] = block @ out[:n]
        return out


def _pick(
    firstsecond: crocoddyl.Jcomponent, first: np.ndarray | None, second: np.ndarray | None
) -> np.ndarray | list[np.ndarray]:
    """One matrix for ``first`` or ``second``, both in a list for ``both`` (what Crocoddyl's bindings expect)."""
    if first is None:
        assert second is not None
        return second
    if second is None:
        return first
    return [first, second]
