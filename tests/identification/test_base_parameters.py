"""Base parameters: ``Y pi = Y_b (K pi)`` at states the QR never saw, for every evaluator."""

import numpy as np
import pytest

import krang
import krang_dyn
from krang_dyn.errors import InvalidInputError
from krang_dyn.identification import base_parameters
from krang_dyn.identification.base_parameters import random_states
from tests.third_party import ROBOTS, load_upkie, robot_path


@pytest.fixture(scope="module", params=["krang", "tiago", "upkie"])
def robot(request):
    if request.param == "krang":
        return krang.load()
    if request.param == "tiago":
        return krang_dyn.load_robot(robot_path("tiago"), ROBOTS["tiago"].wheel_joints)
    return load_upkie()


def worst(robot, base, pi, seed=11):
    out = 0.0
    for q, u, udot in random_states(robot, 5, np.random.default_rng(seed)):
        Y = robot.regressor(q, u, udot)
        full = Y @ pi
        out = max(out, float(np.abs(base.regressor(Y) @ base.of(pi) - full).max() / max(1.0, np.abs(full).max())))
    return out


def test_base_parameters_reproduce_the_dynamics_at_new_states(robot):
    base = base_parameters(robot, count=30)
    p = 10 * (robot.model.njoints - 1)
    assert base.K.shape == (base.rank, p) and 0 < base.rank < p
    rng = np.random.default_rng(12)
    for pi in (robot.dynamic_parameters(), rng.standard_normal(p)):  # any pi, not only a physical one
        assert worst(robot, base, pi) < 1e-9
    assert "can be identified" in base.explain()


def test_too_few_states_miss_combinations(robot):
    """Negative control: the column space of one state's regressor is not the robot's."""
    base = base_parameters(robot, count=1)
    assert worst(robot, base, np.random.default_rng(13).standard_normal(10 * (robot.model.njoints - 1))) > 1e-3


def test_krang_unidentifiable_parameters_are_named():
    base = base_parameters(krang.load())
    root = [base.parameter_names[i] for i in base.zero]
    # the planar root turns only about the vertical: its body's tilting inertias act on nothing
    assert {"root_joint.I_xx", "root_joint.I_yy", "root_joint.I_xy"} <= set(root)
    assert "root_joint" in base.explain()


def test_bad_count_is_named():
    with pytest.raises(InvalidInputError, match="count"):
        base_parameters(krang.load(), count=0)
