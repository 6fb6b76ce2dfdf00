"""The compiled edge of :class:`krang_dyn.model.robot.WheeledRobot` (``_edge.c``).

Built by :meth:`krang_dyn.model.core.SpeedModelCore.edge`.  Each method
returns None (the tests: False) unless every argument is an exact
``numpy.ndarray`` of native float64, C-contiguous, of its shape, finite, and
``q``'s ``(cos, sin)`` pairs satisfy ``|c^2 + s^2 - 1| < tolerance`` (a
norm within about half of it: never what Pinocchio refuses); then it
evaluates with the same Pinocchio call as the core, on the calling thread's
objects, and returns a fresh array.  It never raises for a bad argument: the
robot's Python path does, with the named error.
"""

from collections.abc import Callable

import numpy as np

class Edge:
    """The fast test and evaluation of the hottest public methods over one :class:`krang_dyn.model.core.SpeedModelCore`.

    Args (all read once; arrays are copied):
        nq: ``model.nq``.  n_speeds: length of ``u``.  n_torques: length of ``tau``.
        pairs: ``(cos, sin)`` indices into ``q``, flattened ``(2 k,)``.
        tolerance: on ``|cos^2 + sin^2 - 1|`` (which bounds ``|norm - 1|`` by about half of it).

    Without ``factory`` the edge has the tests alone and refuses every
    evaluation.  With it, every other keyword is needed:

        local: a ``threading.local``; its attribute ``edge`` is the thread's
            ``(speed_model, speed_data, q_speed (speed model nq,), gravity_linear (3,), data)``.
        factory: ``() -> that tuple``, for a thread's first call (it also sets ``local.edge``).
        model: the full Pinocchio model.
        functions: ``(aba, crba, nonLinearEffects, computeGeneralizedGravity, computeFrameJacobian,
            computeABADerivatives)``.
        convention: ``pinocchio.Convention.WORLD``, passed to ``aba`` and ``crba``.
        tree_q: indices of ``q`` copied into ``q_speed[2:]``.
        input_matrix: ``B``, ``(n_speeds, n_torques)``.
        speed_columns: columns of the full Jacobian that make ``J S``, ``(n_speeds,)``.
        on_wheels: per frame id, True if a wheel carries the frame (``frame_jacobian`` refuses it).
        gravity_y: the speed model's gravity along y0 without the turning term [m/s^2].
    """

    def __init__(
        self,
        nq: int,
        n_speeds: int,
        n_torques: int,
        pairs: np.ndarray,
        tolerance: float,
        *,
        local: object = ...,
        factory: Callable[[], tuple[object, ...]] = ...,
        model: object = ...,
        functions: tuple[object, object, object, object, object, object] = ...,
        convention: object = ...,
        tree_q: np.ndarray = ...,
        input_matrix: np.ndarray = ...,
        speed_columns: np.ndarray = ...,
        on_wheels: np.ndarray = ...,
        gravity_y: float = ...,
    ) -> None: ...
    def forward_dynamics(self, q: object, u: object, tau: object) -> np.ndarray | None:
        """``udot = aba(speed model, q_speed, u, B tau)``, shape ``(n_speeds,)``."""

    def accelerations(self, q: object, u: object, generalized_forces: object) -> np.ndarray | None:
        """``udot = aba(speed model, q_speed, u, F)`` for generalized forces ``F`` ``(n_speeds,)``.

        The core's call: only the layout is tested (type, dtype, shape, contiguity), not the values.
        """

    def rk4_step(
        self, q: object, u: object, forces: object, dt: float, k1: object, v1: object, context: object
    ) -> tuple[np.ndarray, np.ndarray, float] | None:
        """One RK4 step of the simulator's plain path (:func:`krang_dyn.sim.integrators.plain_rk4_step`).

        From ``(q, u)`` under the held generalized forces ``forces`` ``(n_speeds,)`` with the first
        stage's ``k1 = udot`` ``(n_speeds,)`` and ``v1 = S u`` ``(nv,)``: the stages'
        accelerations by the core's call (:meth:`accelerations`), their chart velocities
        ``S u_k`` with the root block through ``dDifference(root, q[:root_nq], q_k[:root_nq], ARG1)``,
        and ``q (+) dt/6 (x1 + 2 x2 + 2 x3 + x4)``, ``u + dt/6 (k1 + 2 k2 + 2 k3 + k4)``.

        ``context``: ``(model, root, integrate, dDifference, ARG1, S (nv, n_speeds) C-contiguous,
        root_nq, root_nv)``, Pinocchio's functions and the root joint's model.  Returns
        ``(q_next, u_next, actuator work [J])``; None for arrays it does not take (only the layout is
        tested: the caller vouches for the values).
        """

    def state_derivatives_into(
        self, q: object, u: object, generalized_forces: object, f_x: object, f_tau: object
    ) -> bool | None:
        """The core's ``_aba_derivatives_into`` written into ``f_x`` ``(n_speeds, 2 n_speeds)`` and ``f_tau``.

        ``f_x[:, 2:n_speeds]``: ``d udot / d delta`` of the tree joints; ``f_x[:, n_speeds:]``:
        ``d udot / d u`` with the turning term; ``f_x``'s first two columns are not written;
        ``f_tau = A^{-1} B`` ``(n_speeds, n_torques)``.
        The core's call: only the layout is tested (``q``, ``u``, ``generalized_forces`` as in
        :meth:`accelerations`; ``f_x``, ``f_tau`` writeable aligned float64 of their shapes, any
        strides).  True once written; None (nothing written) for arguments it does not take.
        """

    def mass_matrix(self, q: object) -> np.ndarray | None:
        """``A = crba(speed model, q_speed)``, shape ``(n_speeds, n_speeds)``."""

    def gravity(self, q: object) -> np.ndarray | None:
        """``Q``, shape ``(n_speeds,)``."""

    def nonlinear_effects(self, q: object, u: object) -> np.ndarray | None:
        """``C u + Q``, shape ``(n_speeds,)``."""

    def frame_jacobian(self, q: object, frame_id: object, reference: object) -> np.ndarray | None:
        """``J_full`` of a frame no wheel carries, its speed columns, shape ``(6, n_speeds)``."""

    def is_configuration(self, q: object) -> bool:
        """True if ``q`` passes the test."""

    def is_state(self, q: object, u: object) -> bool:
        """True if ``q`` and the speed vector ``u`` pass the test."""

    def is_input(self, q: object, u: object, tau: object) -> bool:
        """True if ``q``, ``u`` and the torque vector ``tau`` pass the test."""
