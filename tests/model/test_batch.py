"""Batches (Pinocchio's abaInParallel / rneaInParallel on the planar-root sibling of
the speed model) against the per-state methods and against the full model."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.model import batch
from tests.conftest import random_state

N = 200


@pytest.fixture(scope="module")
def states(robot):
    rng = np.random.default_rng(5)
    pairs = [random_state(robot, rng, speed=3.0) for _ in range(N)]
    q = np.array([p[0] for p in pairs])
    u = np.array([p[1] for p in pairs])
    tau = rng.normal(scale=10.0, size=(N, robot.n_torques))
    udot = rng.normal(size=(N, robot.n_speeds))
    return q, u, tau, udot


def _close(batch_rows: np.ndarray, loop_rows: np.ndarray, tolerance: float = 1e-12) -> None:
    scale = np.abs(loop_rows).max(axis=1, keepdims=True)
    assert batch_rows.shape == loop_rows.shape
    assert (np.abs(batch_rows - loop_rows) <= tolerance * scale).all()


@pytest.mark.parametrize("num_threads", [1, 2])
def test_batch_terms_match_the_loop(robot, states, num_threads):
    q, u, tau, udot = states
    _close(
        robot.forward_dynamics_batch(q, u, tau, num_threads=num_threads),
        np.array([robot.forward_dynamics(*state) for state in zip(q, u, tau)]),
    )
    _close(
        robot.nonlinear_effects_batch(q, u, num_threads=num_threads),
        np.array([robot.nonlinear_effects(*state) for state in zip(q, u)]),
    )
    _close(robot.gravity_batch(q, num_threads=num_threads), np.array([robot.gravity(c) for c in q]))
    _close(
        robot.inverse_dynamics_batch(q, u, udot, num_threads=num_threads),
        np.array([robot.inverse_dynamics(*state).generalized_forces for state in zip(q, u, udot)]),
    )


def test_batch_includes_the_turning_term(robot, states):
    """``S^T`` of the full model's RNEA, where the planar root makes the turning term:
    spinning and driving states differ from the same states at rest by it."""
    q, u, _, _ = states
    model, data, S = robot.model, robot.model.createData(), robot.speed_map(robot.configuration())
    expected = np.array([S.T @ pin.nonLinearEffects(model, data, c, S @ s) for c, s in zip(q, u)])
    _close(robot.nonlinear_effects_batch(q, u), expected, 1e-11)
    turning = u.copy()
    turning[:, 2:] = 0.0
    assert np.abs(robot.nonlinear_effects_batch(q, turning) - robot.gravity_batch(q)).max() > 1.0


def test_an_unlocked_lateral_joint_breaks_the_batch(robot, states, monkeypatch):
    """Without the armature the lateral direction is free: the comparison above fails."""
    q, u, tau, _ = states
    monkeypatch.setattr(batch, "LOCK_ARMATURE", 0.0)
    free = batch.BatchDynamics(batch.build_batch_model(robot.speed_model.model), robot.speed_model.tree_q)
    loose = free.forward_dynamics(q, u, tau @ robot.input_matrix(robot.configuration()).T)
    assert np.abs(loose - robot.forward_dynamics_batch(q, u, tau)).max() > 1e-3


def test_one_state_batch(robot, states):
    q, u, tau, _ = states
    _close(robot.forward_dynamics_batch(q[:1], u[:1], tau[:1]), robot.forward_dynamics(q[0], u[0], tau[0])[None])


def test_bad_batches_name_the_argument(robot, states):
    q, u, tau, _ = states
    cases = [
        (InvalidInputError, "q", lambda: robot.forward_dynamics_batch(q[0], u, tau)),
        (InvalidInputError, "u", lambda: robot.forward_dynamics_batch(q, u[:-1], tau)),
        (InvalidInputError, "tau", lambda: robot.forward_dynamics_batch(q, u, tau[:, :-1])),
        (InvalidInputError, "q", lambda: robot.gravity_batch(np.zeros((0, robot.model.nq)))),
        (InvalidTypeError, "num_threads", lambda: robot.gravity_batch(q, num_threads=1.5)),
        (InvalidInputError, "num_threads", lambda: robot.gravity_batch(q, num_threads=0)),
    ]
    for error, argument, call in cases:
        with pytest.raises(error) as caught:
            call()
        assert caught.value.argument == argument
    bad = q.copy()
    bad[7, 2] = 2.0  # cos psi of state 7
    with pytest.raises(ValueError, match=r"q\[7\]"):
        robot.gravity_batch(bad)
    nan = u.copy()
    nan[3, 4] = np.nan
    with pytest.raises(InvalidInputError) as caught:
        robot.nonlinear_effects_batch(q, nan)
    assert caught.value.argument == "u"
