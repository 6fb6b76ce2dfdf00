"""One robot, three evaluators: where the constant speed map applies, its evaluators give the general one's numbers.

The general evaluator (rolling contacts, ``S(q)``, ``krang_dyn.model.rolling_contacts``) runs on the
very same Pinocchio model and speeds as the two-wheeled base's quasi-velocity and projection paths;
every term, the ground forces and the kinematics must agree to 1e-10 at seeded random states.
"""

import numpy as np
import pytest

import krang
import krang_dyn
from tests.conftest import random_state
from tests.third_party import ROBOTS, robot_path

CASES = [("krang", "quasi-velocity"), ("krang", "projection"), ("tiago", "projection")]


def load(name: str, evaluation: str | None):
    if name == "krang":
        return krang.load(evaluation)
    return krang_dyn.load_robot(robot_path(name), ROBOTS[name].wheel_joints, evaluation=evaluation)


def close(ours, theirs, tolerance=1e-10):
    ours, theirs = np.asarray(ours), np.asarray(theirs)
    return np.abs(ours - theirs).max() <= tolerance * max(1.0, np.abs(theirs).max())


def states(robot, seed, count=4):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q = (
            robot.configuration({name: rng.uniform(-1.0, 1.0) for name in robot.coordinate_names})
            if robot.name != "krang"
            else random_state(robot, rng)[0]
        )
        yield q, rng.standard_normal(robot.n_speeds), rng.standard_normal(robot.n_torques)


def disagreements(constant, general, seed=3):
    """Names of the quantities on which the two robots differ at seeded random states."""
    bad = set()
    frame = constant.model.frames[-1].name
    wrench = {frame: np.array([3.0, -2.0, 5.0, 0.4, 0.1, -0.3])}
    for q, u, tau in states(constant, seed):
        pairs = {
            "speed_map": (general.speed_map(q), constant.speed_map(q)),
            "mass_matrix": (general.mass_matrix(q), constant.mass_matrix(q)),
            "nonlinear_effects": (general.nonlinear_effects(q, u), constant.nonlinear_effects(q, u)),
            "gravity": (general.gravity(q), constant.gravity(q)),
            "coriolis_matrix": (general.coriolis_matrix(q, u), constant.coriolis_matrix(q, u)),
            "input_matrix": (general.input_matrix(q), constant.input_matrix(q)),
            "forward_dynamics": (
                general.forward_dynamics(q, u, tau, wrench),
                constant.forward_dynamics(q, u, tau, wrench),
            ),
            "inverse_dynamics": (general.inverse_dynamics(q, u, u).torques, constant.inverse_dynamics(q, u, u).torques),
            "frame_jacobian": (general.frame_jacobian(q, frame), constant.frame_jacobian(q, frame)),
            "frame_acceleration_drift": (
                general.frame_acceleration_drift(q, u, frame),
                constant.frame_acceleration_drift(q, u, frame),
            ),
            "integrate": (general.integrate(q, u, 1e-2), constant.integrate(q, u, 1e-2)),
        }
        ours, theirs = general.contact_forces(q, u, tau, wrench), constant.contact_forces(q, u, tau, wrench)
        # forward and normal forces per wheel; the lateral force of one axle only as a total (indeterminate)
        pairs["contact_forces"] = (
            np.concatenate((ours[:, [0, 2]].ravel(), [ours[:, 1].sum()])),
            np.concatenate((theirs[:, [0, 2]].ravel(), [theirs[:, 1].sum()])),
        )
        bad |= {name for name, (a, b) in pairs.items() if not close(a, b)}
    return bad


@pytest.mark.parametrize(("name", "evaluation"), CASES)
def test_every_evaluator_gives_the_general_ones_numbers(name, evaluation):
    constant, general = load(name, evaluation), load(name, "rolling-contacts")
    assert constant.evaluation == evaluation and general.evaluation == "rolling-contacts"
    assert general.speed_names == constant.speed_names and general.torque_names == constant.torque_names
    assert disagreements(constant, general) == set()


def test_a_wrong_rim_is_caught():
    """Negative control: a general evaluator whose rims are 1 % too large disagrees."""
    from dataclasses import replace

    from krang_dyn.model.rolling_contacts import RollingContactsCore

    constant, general = krang.load(), krang.load("rolling-contacts")
    rims = [replace(rim, radius=1.01 * rim.radius) for rim in general.core.wheels]
    general.core = RollingContactsCore(general.model, rims, general.full_input_matrix, general.core.choice)
    assert {"speed_map", "forward_dynamics", "contact_forces"} <= disagreements(constant, general)


def test_the_loader_reports_the_evaluator_it_chose():
    assert krang.load().evaluation == "quasi-velocity"
    tiago = load("tiago", None)
    assert tiago.evaluation == "projection" and tiago.evaluation_reason
    with pytest.raises(krang_dyn.InvalidInputError) as error:
        load("tiago", "quasi-velocity")
    assert error.value.argument == "evaluation"
    with pytest.raises(krang_dyn.InvalidInputError) as error:
        krang.load("exact")
    assert error.value.argument == "evaluation"
