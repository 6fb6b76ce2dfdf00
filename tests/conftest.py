"""Shared fixtures: Krang's model and seeded random states."""

from __future__ import annotations

import os

# One BLAS thread, as the Makefile sets, also for a plain `pytest`: it must be set before NumPy loads
# OpenBLAS. On a 2-core machine threaded OpenBLAS made identification's small SVDs 2.5 to 30 times slower.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import krang  # noqa: E402


@pytest.fixture(scope="session")
def robot():
    return krang.load()


@pytest.fixture(scope="session")
def tree():
    """Krang's tree as the symbolic reference (krang_dyn.symbolic) reads it."""
    from krang import symbolic

    return symbolic.load_tree()


@pytest.fixture(scope="session")
def route_a():
    """The symbolic reference, route (a) (Kane by differentiation), compiled."""
    from krang import symbolic

    return symbolic.numeric_model("a")


@pytest.fixture(scope="session")
def route_b():
    """The symbolic reference, route (b) (the report's explicit forms), compiled."""
    from krang import symbolic

    return symbolic.numeric_model("b")


def random_coordinates(robot, rng: np.random.Generator) -> dict[str, float]:
    """Report coordinates drawn uniformly inside the joint limits (continuous: (-pi, pi])."""
    model = robot.model
    values = {
        "x0": rng.uniform(-2, 2),
        "y0": rng.uniform(-2, 2),
        "psi": rng.uniform(-np.pi, np.pi),
        "theta_l": rng.uniform(-np.pi, np.pi),
        "theta_r": rng.uniform(-np.pi, np.pi),
    }
    for name in robot.speed_names[2:]:
        joint = model.joints[model.getJointId(_joint_of(name))]
        low, high = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
        if joint.nq == 2 or not np.isfinite(low):
            low, high = -np.pi, np.pi
        values[name] = rng.uniform(low, high)
    return values


def random_state(robot, rng: np.random.Generator, speed: float = 1.0):
    """(q, u): a configuration inside the limits and speeds of scale ``speed``."""
    q = robot.configuration(random_coordinates(robot, rng))
    u = speed * rng.standard_normal(robot.n_speeds)
    return q, u


def _joint_of(coordinate: str) -> str:
    return {v: k for k, v in krang.JOINT_COORDINATES.items()}[coordinate]
