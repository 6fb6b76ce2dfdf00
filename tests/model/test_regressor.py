"""``robot.regressor``: ``A udot + C u + Q = Y pi`` on every evaluator, held to the robot's own inverse dynamics.

``Y`` comes from Pinocchio's joint-torque regressor of the full model projected with the speed
map (and, on the general path, the velocity drift ``Sdot u``); ``inverse_dynamics`` comes from
RNEA on the speed model (quasi-velocity), ``S^T rnea`` (projection) or the rolling contacts'
``S^T (M (S udot + Sdot u) + h)``: the quasi-velocity model folds the wheels' spin inertia into
the root and locks them, so agreement there is not a tautology.  Krang is also held to the
symbolic reference's stored terms (Kane's method, no Pinocchio).
"""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import krang
import krang_dyn
from krang_dyn.errors import InvalidInputError, URDFError
from tests.conftest import random_state
from tests.third_party import ROBOTS, UPKIE_CROUCH, load_upkie, robot_path

REFERENCE = Path(__file__).resolve().parents[1] / "data" / "reference_terms.npz"


def relative(ours, theirs):
    return float(np.abs(np.asarray(ours) - theirs).max() / max(1.0, np.abs(theirs).max()))


def krang_states(robot, seed, count=5):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q, u = random_state(robot, rng)
        yield q, u, rng.standard_normal(robot.n_speeds)


def upkie_states(robot, seed, count=5):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        pose = {name: value + rng.uniform(-0.3, 0.3) for name, value in UPKIE_CROUCH.items()}
        q = robot.on_ground(robot.configuration({**pose, "pitch": rng.uniform(-0.3, 0.3)}))
        u = robot.admissible_speeds(q, rng.standard_normal(robot.n_speeds))
        yield q, u, rng.standard_normal(robot.n_speeds)


def tiago_states(robot, seed, count=5):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q = robot.configuration({name: rng.uniform(-1.0, 1.0) for name in robot.coordinate_names})
        yield q, rng.standard_normal(robot.n_speeds), rng.standard_normal(robot.n_speeds)


@pytest.fixture(scope="module", params=["quasi-velocity", "projection", "rolling-contacts"])
def krang_robot(request):
    robot = krang.load(request.param)
    assert robot.evaluation == request.param
    return robot


@pytest.fixture(scope="module")
def tiago():
    return krang_dyn.load_robot(robot_path("tiago"), ROBOTS["tiago"].wheel_joints)


@pytest.fixture(scope="module")
def upkie():
    return load_upkie()


def worst_mismatch(robot, states, parameters=None):
    pi = robot.dynamic_parameters() if parameters is None else parameters
    worst = 0.0
    for q, u, udot in states:
        Y = robot.regressor(q, u, udot)
        assert Y.shape == (robot.n_speeds, 10 * (robot.model.njoints - 1))
        worst = max(worst, relative(Y @ pi, robot.inverse_dynamics(q, u, udot).generalized_forces))
    return worst


def test_krang_regressor_is_the_inverse_dynamics_on_every_evaluator(krang_robot):
    assert worst_mismatch(krang_robot, krang_states(krang_robot, 1)) < 1e-10


def test_tiago_regressor_is_the_inverse_dynamics(tiago):
    assert tiago.evaluation == "projection"
    assert worst_mismatch(tiago, tiago_states(tiago, 2)) < 1e-10


def test_upkie_regressor_includes_the_velocity_drift(upkie):
    assert upkie.evaluation == "rolling-contacts"
    assert worst_mismatch(upkie, upkie_states(upkie, 3)) < 1e-10
    # negative control: the projection without Sdot u is not Upkie's dynamics
    model, data = upkie.model, upkie.model.createData()
    worst = 0.0
    for q, u, udot in upkie_states(upkie, 3):
        S = upkie.speed_map(q)
        no_drift = S.T @ pin.computeJointTorqueRegressor(model, data, q, S @ u, S @ udot)
        worst = max(
            worst,
            relative(no_drift @ upkie.dynamic_parameters(), upkie.inverse_dynamics(q, u, udot).generalized_forces),
        )
    assert worst > 1e-4


def test_wrong_parameters_break_the_identity(krang_robot):
    """Negative control: one body's mass 1 % off shows."""
    pi = krang_robot.dynamic_parameters()
    pi[10 * (krang_robot.model.getJointId("torso_joint") - 1)] *= 1.01
    assert worst_mismatch(krang_robot, krang_states(krang_robot, 4), pi) > 1e-5


def test_energy_regressors_give_the_energies(krang_robot, upkie):
    for robot, states in ((krang_robot, krang_states(krang_robot, 5)), (upkie, upkie_states(upkie, 5))):
        pi = robot.dynamic_parameters()
        for q, u, _ in states:
            T, V = robot.kinetic_energy(q, u), robot.potential_energy(q)
            assert abs(robot.kinetic_energy_regressor(q, u) @ pi - T) <= 1e-10 * max(1.0, abs(T))
            assert abs(robot.potential_energy_regressor(q) @ pi - V) <= 1e-10 * max(1.0, abs(V))


def test_krang_regressor_matches_the_symbolic_reference():
    """``Y pi`` against Kane's method's stored ``A``, ``C u`` and ``Q`` (no Pinocchio) at the stored states."""
    robot = krang.load()
    rng = np.random.default_rng(6)
    with np.load(REFERENCE) as f:
        ref = {k: f[k] for k in f.files}
    names = list(ref["coordinate_names"])
    pi = robot.dynamic_parameters()
    worst = 0.0
    for i in range(len(ref["state_names"])):
        q = robot.configuration(dict(zip(names, map(float, ref["coords"][i]))))
        u, udot = ref["u"][i], rng.standard_normal(robot.n_speeds)
        expected = ref["A"][i] @ udot + ref["Cu"][i] + ref["Q"][i]
        worst = max(worst, relative(robot.regressor(q, u, udot) @ pi, expected))
    assert worst < 1e-9


def test_with_dynamic_parameters_carries_them(krang_robot):
    rng = np.random.default_rng(7)
    pi = krang_robot.dynamic_parameters()
    changed_pi = pi.copy()
    torso = 10 * (krang_robot.model.getJointId("torso_joint") - 1)
    changed_pi[torso : torso + 4] *= 1.05  # mass and first moment: the same centre of mass, 5 % heavier
    changed = krang_robot.with_dynamic_parameters(changed_pi)
    assert changed.evaluation == krang_robot.evaluation
    assert np.allclose(changed.dynamic_parameters(), changed_pi, rtol=0, atol=1e-12)
    assert np.array_equal(krang_robot.dynamic_parameters(), pi)  # the original is unchanged
    assert worst_mismatch(changed, krang_states(changed, 8), changed_pi) < 1e-10
    q, u = random_state(krang_robot, rng)
    assert not np.allclose(changed.mass_matrix(q), krang_robot.mass_matrix(q))
    assert len(krang_robot.parameter_names()) == len(pi) and krang_robot.parameter_names()[torso] == "torso_joint.m"


def test_bad_arguments_are_named(krang_robot):
    q, u, udot = next(krang_states(krang_robot, 9))
    with pytest.raises(InvalidInputError, match="udot"):
        krang_robot.regressor(q, u, udot[:-1])
    with pytest.raises(InvalidInputError, match="parameters"):
        krang_robot.with_dynamic_parameters(np.zeros(3))
    bad = krang_robot.dynamic_parameters()
    bad[10 * (krang_robot.model.getJointId("torso_joint") - 1)] = -1.0
    with pytest.raises(URDFError):
        krang_robot.with_dynamic_parameters(bad)
