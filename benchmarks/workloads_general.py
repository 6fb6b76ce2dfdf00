"""The general rolling path's gated ratios (wheel-legged robots, ``S(q)``), beside :mod:`workloads`'.

Each is registered in :data:`workloads.RATIOS` by :func:`ratios` (which :mod:`workloads` calls
while it builds that table: this module reads :mod:`workloads` only inside its functions).
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np
import pinocchio as pin
from interleave import cycle

Workloads = dict[str, Callable[[], object]]


@functools.cache
def _upkie_states(count: int = 16):
    """``count`` crouched Upkie states on the ground: ``(robot, [(q, u, tau, v, tau_full), ...])``."""
    from workloads import SEED

    from tests.third_party import UPKIE_CROUCH, load_upkie

    robot = load_upkie()
    rng = np.random.default_rng(SEED)
    states = []
    for _ in range(count):
        pose = {name: value + rng.uniform(-0.1, 0.1) for name, value in UPKIE_CROUCH.items()}
        q = robot.on_ground(robot.configuration({**pose, "pitch": rng.uniform(-0.05, 0.05)}))
        u = robot.admissible_speeds(q, rng.standard_normal(robot.n_speeds))
        tau = rng.uniform(-1, 1, robot.n_torques)
        states.append((q, u, tau, robot.velocity(q, u), robot.full_input_matrix @ tau))
    return robot, states


def upkie_derivatives() -> tuple[Workloads, Workloads]:
    """Upkie's ``forward_dynamics_derivatives`` (exact in ``u`` and ``tau``, one central difference of
    the core per tangent direction in ``q``) vs ``computeABADerivatives`` on its free-flyer model."""
    from krang_dyn.analysis.derivatives import forward_dynamics_derivatives

    robot, states = _upkie_states()
    model, data = robot.model, robot.model.createData()
    ours_next, floor_next = cycle(states), cycle(states)

    def ours():
        q, u, tau, _, _ = ours_next()
        return forward_dynamics_derivatives(robot, q, u, tau)

    def floor():
        q, _, _, v, tau_full = floor_next()
        return pin.computeABADerivatives(model, data, q, v, tau_full)

    return {"upkie forward_dynamics_derivatives": ours}, {"pin.computeABADerivatives (free flyer)": floor}


def upkie_core() -> tuple[Workloads, Workloads]:
    """Upkie's unchecked core, ``forward_dynamics`` under ``B(q) tau`` (what the simulator calls: the
    contacts, ``S(q)``, the rims' drift, Pinocchio's KKT) vs ``pin.aba`` on its free-flyer model."""
    robot, states = _upkie_states()
    core = robot.core
    model, data = robot.model, robot.model.createData()
    ours_next, floor_next = cycle(states), cycle(states)

    def ours():
        q, u, tau, _, _ = ours_next()
        return core.forward_dynamics(q, u, core.input_matrix(q).dot(tau))

    def floor():
        q, _, _, v, tau_full = floor_next()
        return pin.aba(model, data, q, v, tau_full)

    return {"upkie core.forward_dynamics": ours}, {"pin.aba (free flyer) ": floor}


def ratios() -> dict:
    """The ratios of this module, by name (:class:`workloads.Ratio` each)."""
    from workloads import Ratio

    return {
        "upkie_core_fd_over_aba": Ratio(
            upkie_core, "Upkie robot.core forward_dynamics (unchecked, B(q) tau) / aba on its free-flyer model", 3.0
        ),
        "upkie_derivatives_over_pin": Ratio(
            upkie_derivatives,
            "Upkie forward_dynamics_derivatives (rolling contacts, S(q)) / computeABADerivatives",
            4.0,
            rounds=60,
        ),
    }
