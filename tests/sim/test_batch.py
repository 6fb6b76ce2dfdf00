"""``simulate_batch`` against ``N`` sequential ``simulate`` calls (Pinocchio's parallel ABA vs per-state ABA)."""

from __future__ import annotations

import numpy as np
import pytest

import krang
from krang_dyn import BalanceController, InvalidInputError, InvalidTypeError, simulate, simulate_batch

FIELDS = ("t", "q", "u", "tau", "normal", "lateral", "longitudinal", "kinetic", "potential", "com", "work_actuators")


@pytest.fixture(scope="module")
def controller(robot):
    return BalanceController(robot, krang.POSES["home"])


@pytest.fixture(scope="module")
def starts(robot, controller):
    """Six starts about the equilibrium: small speeds, one pitch rate that ends in a fall, one in a joint limit."""
    rng = np.random.default_rng(7)
    q = np.array(
        [robot.configuration({**controller.equilibrium.coordinates, "psi": rng.uniform(-0.05, 0.05)}) for _ in range(6)]
    )
    u = np.zeros((6, robot.n_speeds))
    u[:, robot.layout.forward] = rng.uniform(-0.05, 0.05, 6)
    u[:, robot.layout.heading] = rng.uniform(-0.1, 0.1, 6)
    u[1, robot.layout.pitch] = 6.0
    u[4, robot.layout.pitch] = -2.0
    return q, u


def largest_difference(a, b) -> float:
    assert len(a.t) == len(b.t)
    return max(
        float(np.abs(getattr(a, f) - getattr(b, f)).max() / max(1.0, np.abs(getattr(b, f)).max())) for f in FIELDS
    )


def test_batch_equals_sequential_runs(robot, controller, starts):
    q, u = starts
    batch = simulate_batch(robot, q, u, duration=0.2, controller=controller)
    sequential = [simulate(robot, qk, uk, duration=0.2, controller=controller, progress=False) for qk, uk in zip(q, u)]
    assert len(batch) == len(q)
    assert {r.ok for r in batch} == {True, False}  # some ended at an event, the others ran on
    for ours, theirs in zip(batch, sequential, strict=True):
        assert [(e.kind, e.subject) for e in ours.events] == [(e.kind, e.subject) for e in theirs.events]
        np.testing.assert_allclose([e.t for e in ours.events], [e.t for e in theirs.events], rtol=0, atol=1e-12)
        assert largest_difference(ours, theirs) < 1e-12
    # Negative control: the same comparison tells a different start apart.
    other = simulate(robot, q[0], u[0] + 1e-6, duration=0.2, controller=controller, progress=False)
    assert largest_difference(batch[0], other) > 1e-9


def test_one_controller_per_run(robot, controller, starts):
    q, u = starts[0][[0, 2]], starts[1][[0, 2]]
    silent = lambda t, q, u: np.zeros(robot.n_torques)  # noqa: E731
    batch = simulate_batch(robot, q, u, duration=0.05, controller=[controller, silent], control_period=2e-3)
    for k, ctl in enumerate((controller, silent)):
        theirs = simulate(robot, q[k], u[k], duration=0.05, controller=ctl, control_period=2e-3, progress=False)
        assert largest_difference(batch[k], theirs) < 1e-12


def test_bad_input_is_named(robot, controller, starts):
    q, u = starts
    with pytest.raises(InvalidInputError, match="q0"):
        simulate_batch(robot, q[0], duration=0.01)
    with pytest.raises(InvalidInputError, match="controller"):
        simulate_batch(robot, q, duration=0.01, controller=[controller])
    with pytest.raises(InvalidTypeError, match="controller"):
        simulate_batch(robot, q, duration=0.01, controller="lqr")
    with pytest.raises(InvalidInputError, match="num_threads"):
        simulate_batch(robot, q, duration=0.01, num_threads=0)
    with pytest.raises(InvalidInputError, match=r"u0"):
        simulate_batch(robot, q, u[:2], duration=0.01)
    with pytest.raises(InvalidInputError, match=r"q0\[3\]"):
        simulate_batch(robot, np.where(np.arange(6)[:, None] == 3, np.nan, q), duration=0.01)
