"""com_from_balance: 30 balanced poses of a perturbed Krang with 1 mrad pitch noise, held-out poses' balancing pitch.

The reference is the plant's own equilibrium (``find_equilibrium`` on the plant, which the
estimator never sees); the nominal model's pitch is the negative control.
"""

import numpy as np
import pytest

import krang
from krang_dyn import find_equilibrium
from krang_dyn.errors import InvalidInputError
from krang_dyn.identification import RecursiveCom, com_from_balance
from tests.identification.conftest import perturbed


@pytest.fixture(scope="module")
def case():
    robot = krang.load()
    rng = np.random.default_rng(0)
    plant = perturbed(robot, rng)
    home = krang.POSES["home"]
    names = [robot.speed_names[k] for k in robot.layout.joints]

    def pose():
        return {name: home.get(name, 0.0) + rng.uniform(-0.4, 0.4) for name in names}

    train, test = [pose() for _ in range(30)], [pose() for _ in range(10)]
    measured = [
        robot.configuration({**p, "q_imu": find_equilibrium(plant, p).pitch + 1e-3 * rng.standard_normal()})
        for p in train
    ]
    return robot, plant, measured, test


def test_balanced_pitch_at_held_out_poses(case):
    robot, plant, measured, test = case
    estimate = com_from_balance(robot, measured, pitch_noise=1e-3)
    errors, nominal = [], []
    for p in test:
        true = find_equilibrium(plant, p).pitch
        errors.append(find_equilibrium(estimate.robot, p).pitch - true)
        nominal.append(find_equilibrium(robot, p).pitch - true)
    assert np.abs(errors).max() < 2e-3, errors
    assert np.sqrt(np.mean(np.square(nominal))) > 2 * 2e-3  # the nominal model is off by several mrad
    # at the plant's balanced configurations its centre of mass is over the axle: the estimate's closer than nominal
    offsets = []
    for p in test:
        q = find_equilibrium(plant, p).q
        axle = robot.contact_points(q).mean(axis=0)[0]
        com, std = estimate.center_of_mass(q), estimate.center_of_mass_std(q)
        assert com.shape == std.shape == (3,) and (std >= 0).all()
        offsets.append((com[0] - axle, robot.center_of_mass(q)[0] - axle))
    estimated, nominal_offsets = np.abs(np.array(offsets)).T
    assert np.sqrt(np.mean(estimated**2)) < 0.5 * np.sqrt(np.mean(nominal_offsets**2))


def test_recursive_equals_batch(case):
    robot, _, measured, _ = case
    batch = com_from_balance(robot, measured)
    online = RecursiveCom(robot)
    for q in measured:
        online.update(q)
    assert np.abs(online.estimate().moments - batch.moments).max() < 1e-12
    assert online.poses == 30


def test_bad_input_is_named(case):
    robot = case[0]
    with pytest.raises(InvalidInputError, match="configurations"):
        com_from_balance(robot, [])
    with pytest.raises(InvalidInputError, match="pitch_noise"):
        RecursiveCom(robot, pitch_noise=0.0)
