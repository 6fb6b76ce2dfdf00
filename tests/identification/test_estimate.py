"""identify(): plants the estimator is not told (tests.identification.conftest.perturbed), their motion, the estimate.

References: the plant's own parameters (base parameters ``K pi_plant``) and its own torques;
negative controls corrupt the log.
"""

import numpy as np
import pytest
import scipy.linalg

import krang_dyn.identification.estimate as estimate_module
import krang
import krang_dyn
from krang_dyn import simulate
from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.model.speed_choice import SET_ASIDE_TOLERANCE
from krang_dyn.identification import (
    ExcitationController,
    Log,
    ZeroOrderHold,
    base_parameters,
    compare_torques,
    excitation_trajectory,
    identify,
    read_log,
)
from krang_dyn.identification.base_parameters import random_states
from tests.identification.conftest import mid_pose, perturbed, relative, tiago_arm
from tests.third_party import ROBOTS, robot_path


ENCODER_NOISE = 1e-4
"""Joint encoders [rad]."""
PITCH_NOISE = 1e-3
"""The IMU's pitch [rad]."""
TORQUE_NOISE = 0.01
"""Of each motor's RMS torque."""


@pytest.fixture(scope="module")
def tiago():
    return krang_dyn.load_robot(robot_path("tiago"), ROBOTS["tiago"].wheel_joints)


def state_log(plant, count, seed):
    """A log of random states with the plant's exact accelerations and torques (TIAGo: every speed actuated)."""
    states = random_states(plant, count, np.random.default_rng(seed), speed=0.5)
    q, u, udot = (np.array(x) for x in zip(*states))
    tau = np.array([plant.inverse_dynamics(*s).torques for s in states])
    assert max(np.abs(plant.inverse_dynamics(*s).residual).max() for s in states) < 1e-9
    return Log(np.arange(count) * 1e-2, q, u, tau, udot)


def result_logs(plant, result):
    """A simulation as two logs: with the plant's exact accelerations, and as recorded (t, q, u, tau)."""
    udot = np.array([plant.forward_dynamics(q, u, tau) for q, u, tau in zip(result.q, result.u, result.tau)])
    return Log(result.t, result.q, result.u, result.tau, udot), Log(result.t, result.q, result.u, result.tau)


def assert_base_parameters(robot, plant, base, log, stride):
    """``log`` of ``plant`` identifies its base parameters to 1e-6, by least squares and with the
    consistency step; the nominal ``robot`` is more than 1e-3 off (the negative control)."""
    estimate = identify(robot, log, base=base, stride=stride, friction=None)
    truth = base.of(plant.dynamic_parameters())
    assert relative(estimate.beta, truth) < 1e-6
    assert relative(estimate.beta_consistent, truth) < 1e-6
    assert relative(base.of(robot.dynamic_parameters()), truth) > 1e-3
    return estimate


def test_tiago_noise_free_base_parameters(tiago):
    plant = perturbed(tiago, np.random.default_rng(0))
    base = base_parameters(tiago)
    estimate = identify(tiago, state_log(plant, 60, 1), base=base, friction=None)
    truth = base.of(plant.dynamic_parameters())
    assert relative(estimate.beta, truth) < 1e-6
    assert relative(estimate.beta_consistent, truth) < 1e-6
    # the identified robot moves like the plant at states it never saw
    for q, u, udot in random_states(tiago, 3, np.random.default_rng(2)):
        assert (
            relative(estimate.robot.inverse_dynamics(q, u, udot).torques, plant.inverse_dynamics(q, u, udot).torques)
            < 1e-6
        )
    # negative control: the nominal model is not the plant
    assert relative(base.of(tiago.dynamic_parameters()), truth) > 1e-3


def test_corrupted_torques_spoil_the_estimate(tiago):
    plant = perturbed(tiago, np.random.default_rng(0))
    base = base_parameters(tiago)
    log = state_log(plant, 60, 1)
    bad = Log(log.t, log.q, log.u, log.tau * np.r_[1.0, 1.0, 1.1, np.ones(log.tau.shape[1] - 3)], log.udot)
    estimate = identify(tiago, bad, base=base, friction=None)
    assert relative(estimate.beta, base.of(plant.dynamic_parameters())) > 1e-3


def test_tiago_arm_held_out_torques_within_twice_the_noise_floor():
    """The default suite's noisy case: TIAGo's arm (hands and head locked), exact accelerations.

    Encoders 1e-4 rad and torques 1 % (of each motor's RMS) on random states; the held-out
    residual per motor against the floor the plant's own parameters leave on the same noisy log.
    """
    tiago = tiago_arm()
    plant = perturbed(tiago, np.random.default_rng(0))
    train, held_out = state_log(plant, 300, 1), state_log(plant, 100, 2)
    rng = np.random.default_rng(3)
    sigma_tau = TORQUE_NOISE * np.sqrt(np.mean(train.tau**2, axis=0))
    names = tiago.coordinate_names
    sigma_q = np.array([ENCODER_NOISE if tiago.joint_coordinate_ids.get(n) is not None else 0.0 for n in names])

    def noisy(log):
        coordinates = tiago.coordinate_series(log.q) + sigma_q * rng.standard_normal((len(log), len(names)))
        q = np.array([tiago.configuration(dict(zip(names, row, strict=True))) for row in coordinates])
        return Log(log.t, q, log.u, log.tau + sigma_tau * rng.standard_normal(log.tau.shape), log.udot)

    measured = noisy(held_out)
    estimate = identify(tiago, noisy(train))
    floor = compare_torques(plant, measured).residual_rms
    ratio = estimate.compare(measured).residual_rms / floor
    assert (ratio <= 2.0).all(), dict(zip(tiago.torque_names, ratio.round(2), strict=True))
    nominal = compare_torques(tiago, measured).residual_rms / floor  # negative control
    assert (nominal > 2.0).sum() >= len(nominal) - 1, nominal


def test_log_files_and_bad_logs(tmp_path):
    robot = krang.load()
    result = simulate(robot, robot.configuration({"q_imu": 0.01}), duration=0.1, progress=False, stop_on=())
    npz, csv = result.save_npz(tmp_path / "run.npz"), result.save_csv(tmp_path / "run.csv")
    from_npz, from_csv = read_log(robot, npz), read_log(robot, csv)
    assert np.array_equal(from_npz.q, result.q) and from_npz.udot is None
    assert np.abs(from_csv.q - result.q).max() < 1e-9 and np.abs(from_csv.tau - result.tau).max() < 1e-9
    with pytest.raises(InvalidTypeError):
        read_log(robot, 3.0)
    with pytest.raises(InvalidInputError, match="tau"):
        read_log(robot, {"t": result.t, "q": result.q, "u": result.u, "tau": result.tau[:, :-1]})
    with pytest.raises(InvalidInputError, match="log"):
        read_log(robot, {"t": result.t, "q": result.q, "u": result.u})
    with pytest.raises(InvalidInputError, match="t"):
        read_log(robot, {"t": result.t[::-1], "q": result.q, "u": result.u, "tau": result.tau})
    with pytest.raises(InvalidInputError, match="log"):
        read_log(robot, tmp_path / "missing.npz")


# -- Krang, balancing: the acceptance -----------------------------------------------------


@pytest.fixture(scope="module")
def krang_runs():
    """The nominal Krang, its base parameters, the perturbed plant and two excitation runs on it (train, held out).

    Each run's log as the simulator records it (torques held from each sample on, no ``udot``)
    and with the plant's exact accelerations under them (the simulator's first stage).
    """
    robot = krang.load()
    plant = perturbed(robot, np.random.default_rng(0))
    base = base_parameters(robot)
    runs, logs = [], []
    for seed in (0, 1):
        trajectory = excitation_trajectory(
            robot, krang.POSES["home"], base=base, harmonics=3, amplitude=0.4, max_speed=1.5, period=10.0, seed=seed
        )
        controller = ExcitationController(robot, trajectory, turn=0.3)  # designed on the nominal model
        result = simulate(plant, controller.equilibrium.q, duration=12.0, controller=controller, progress=False)
        assert result.ok, result.explain()
        with_udot, recorded = result_logs(plant, result)
        runs.append(with_udot)
        logs.append(recorded)
    return robot, plant, base, runs, logs


@pytest.mark.slow
def test_krang_noise_free_base_parameters(krang_runs):
    robot, plant, base, (train, _), _ = krang_runs
    assert_base_parameters(robot, plant, base, train, stride=5)


@pytest.mark.slow
def test_krang_noise_free_from_the_logs_own_speeds(krang_runs):
    """No udot: the accelerations from the logged speeds, one equation per held-torque interval."""
    robot, plant, base, _, (train, _) = krang_runs
    estimate = identify(robot, train, base=base, stride=5, friction=None, filter=ZeroOrderHold())
    truth = base.of(plant.dynamic_parameters())
    assert relative(estimate.beta, truth) < 1e-5  # second order in the 1 ms interval: 4.9e-6 measured
    assert relative(estimate.beta_consistent, truth) < 1e-5
    # negative control: the nominal model is off (the differentiation's own: tests/identification/test_log.py)
    assert relative(base.of(robot.dynamic_parameters()), truth) > 1e-3


def noisy_log(robot, log, sigma_tau, rng):
    """``log`` as sensors see it: encoder noise on the joints and wheels, pitch noise, torque noise (speeds as logged).

    The position and heading (dead-reckoned; no term of the dynamics depends on them) are as logged;
    on a free-flying root the coordinates the ground sets (height, roll) follow the noisy joints
    and pitch (``on_ground``).
    """
    names = robot.coordinate_names
    root = {*robot.position_coordinates, robot.heading_coordinate}
    grounded = [
        n for n in names if n not in robot.joint_coordinate_ids and n not in root and n != robot.pitch_coordinate
    ]
    sigma = np.array(
        [
            PITCH_NOISE if n == robot.pitch_coordinate else 0.0 if n in root or n in grounded else ENCODER_NOISE
            for n in names
        ]
    )
    coordinates = robot.coordinate_series(log.q) + sigma * rng.standard_normal((len(log), len(names)))
    q = np.array([robot.configuration(dict(zip(names, row, strict=True))) for row in coordinates])
    if grounded:
        q = np.array([robot.on_ground(x) for x in q])
    return Log(log.t, q, log.u, log.tau + sigma_tau * rng.standard_normal(log.tau.shape))


@pytest.mark.slow
def test_krang_held_out_torques_within_twice_the_noise_floor(krang_runs, tmp_path):
    """Encoders 1e-4 rad, pitch 1 mrad, torques 1 %: the held-out residual against what noise alone leaves.

    The floor is the residual the plant's own parameters leave on the same noisy held-out log
    through the same differentiation; the estimate must be within twice it on every motor, the
    nominal model must not be on the arm that carries the payload.
    """
    robot, plant, base, _, (train, held_out) = krang_runs
    rng = np.random.default_rng(3)
    sigma_tau = TORQUE_NOISE * np.sqrt(np.mean(train.tau**2, axis=0))
    measured = noisy_log(robot, held_out, sigma_tau, rng)
    estimate = identify(robot, noisy_log(robot, train, sigma_tau, rng), base=base, stride=5)
    floor = compare_torques(plant, measured).residual_rms
    ratio = estimate.compare(measured).residual_rms / floor
    assert (ratio <= 2.0).all(), dict(zip(robot.torque_names, ratio.round(2), strict=True))
    nominal = compare_torques(robot, measured).residual_rms / floor
    left_arm = [k for k, name in enumerate(robot.torque_names) if name.endswith("l") and name != "tau_l"]
    assert len(left_arm) == 7 and (nominal[left_arm] > 2.0).all(), nominal
    # the URDF of the estimate loads back to the same bodies
    path = estimate.to_urdf(tmp_path / "identified.urdf")
    loaded = krang_dyn.load_robot(
        path, krang.WHEEL_JOINTS, joint_coordinates=krang.JOINT_COORDINATES, motor_mount_joint="base_joint"
    )
    assert np.abs(loaded.dynamic_parameters() - estimate.parameters).max() < 1e-9 * np.abs(estimate.parameters).max()


def test_upkie_noise_free_base_parameters_despite_the_set_aside_rows():
    """Upkie (general evaluator): the set-aside rolling row's force is projected out of the equations."""
    from tests.third_party import load_upkie

    upkie = load_upkie()
    plant = perturbed(upkie, np.random.default_rng(0))
    rng = np.random.default_rng(1)
    states = random_states(plant, 80, rng, speed=0.5)
    q, u = np.array([s[0] for s in states]), np.array([s[1] for s in states])
    tau = rng.standard_normal((80, upkie.n_torques))
    udot = np.array([plant.forward_dynamics(*x) for x in zip(q, u, tau)])
    base = base_parameters(upkie)
    truth = base.of(plant.dynamic_parameters())
    estimate = identify(upkie, Log(np.arange(80) * 1e-2, q, u, tau, udot), base=base, friction=None)
    assert relative(estimate.beta, truth) < 1e-6
    assert relative(estimate.beta_consistent, truth) < 1e-6  # the consistency step reaches it
    # negative control: without the projection the constraint force spoils the fit
    original = estimate_module.constraint_free
    try:
        estimate_module.constraint_free = lambda robot, q, u: None
        unprojected = identify(upkie, Log(np.arange(80) * 1e-2, q, u, tau, udot), base=base, friction=None)
    finally:
        estimate_module.constraint_free = original
    assert relative(unprojected.beta, truth) > 1e-2


def test_a_log_without_torques_and_half_a_friction_model_are_named_errors():
    from krang_dyn.identification import FrictionModel, accelerations, model_torques

    robot = krang.load()
    falling = simulate(robot, robot.configuration({"q_imu": 0.01}), duration=0.2, progress=False, stop_on=())
    with pytest.raises(InvalidInputError, match="tau"):  # motors off: only ratios of the parameters
        identify(robot, falling, friction=None)
    data = accelerations(read_log(robot, falling), robot=robot)  # the held torques' midpoints
    with pytest.raises(InvalidInputError, match="friction_model"):
        model_torques(robot, data, None, np.zeros(3))
    with pytest.raises(InvalidInputError, match="friction"):
        model_torques(robot, data, FrictionModel(), None)
    assert model_torques(robot, data).shape == (len(data), robot.n_torques)  # the valid neighbour


# -- TIAGo, rigid chassis: the wheels drive the base, the joints track the excitation ----------------


def excitation_runs(robot, plant, base, seeds, duration, turn=0.3, drive=0.3):
    """Excitation runs of ``plant`` (a rigid chassis) under the controller designed on ``robot``, one per seed.

    Each as two logs: with the plant's exact accelerations under the held torques, and as the
    simulator records it (no ``udot``).
    """
    exact, recorded = [], []
    for seed in seeds:
        trajectory = excitation_trajectory(
            robot, mid_pose(robot), base=base, harmonics=3, amplitude=0.4, max_speed=1.5, period=10.0, seed=seed
        )
        controller = ExcitationController(robot, trajectory, turn=turn, drive=drive)
        result = simulate(plant, controller.start, duration=duration, controller=controller, progress=False)
        assert result.ok, result.explain()
        with_udot, log = result_logs(plant, result)
        exact.append(with_udot)
        recorded.append(log)
    return exact, recorded


def test_tiago_noise_free_base_parameters_from_its_excitation():
    """4 s of the arm-only TIAGo driven forward and turned, the arm on its excitation, the plant's accelerations."""
    robot = tiago_arm()
    plant = perturbed(robot, np.random.default_rng(0))
    base = base_parameters(robot)
    truth = base.of(plant.dynamic_parameters())
    (log,), _ = excitation_runs(robot, plant, base, (0,), duration=4.0)
    assert_base_parameters(robot, plant, base, log, stride=10)  # 1.9e-12 measured
    # negative control: the base held still (the computed torque cancels the arm's reaction), its
    # chassis's parameters are barely excited and the same test fails (1.8e-4 measured)
    (still,), _ = excitation_runs(robot, plant, base, (0,), duration=4.0, turn=0.0, drive=0.0)
    assert relative(identify(robot, still, base=base, stride=10, friction=None).beta, truth) > 1e-6


@pytest.mark.slow
def test_full_tiago_noise_free_base_parameters_from_its_excitation():
    """The whole TIAGo (hands and head too: 48 motors, 324 base parameters), 6 s."""
    robot = krang_dyn.load_robot(robot_path("tiago"), ROBOTS["tiago"].wheel_joints)
    plant = perturbed(robot, np.random.default_rng(0))
    base = base_parameters(robot)
    (log,), _ = excitation_runs(robot, plant, base, (0,), duration=6.0)
    assert_base_parameters(robot, plant, base, log, stride=10)


@pytest.fixture(scope="module")
def tiago_runs():
    """The arm-only TIAGo, its base parameters, the perturbed plant and two 12 s excitation runs (train, held out)."""
    robot = tiago_arm()
    plant = perturbed(robot, np.random.default_rng(0))
    base = base_parameters(robot)
    runs, logs = excitation_runs(robot, plant, base, (0, 1), duration=12.0)
    return robot, plant, base, runs, logs


@pytest.mark.slow
def test_tiago_noise_free_from_the_logs_own_speeds(tiago_runs):
    robot, plant, base, _, (train, _) = tiago_runs
    estimate = identify(robot, train, base=base, stride=5, friction=None, filter=ZeroOrderHold())
    truth = base.of(plant.dynamic_parameters())
    assert relative(estimate.beta, truth) < 1e-5  # the midpoints' second-order error: 4.3e-7 measured
    assert relative(estimate.beta_consistent, truth) < 1e-5
    assert relative(base.of(robot.dynamic_parameters()), truth) > 1e-3  # negative control: nominal is off


@pytest.mark.slow
def test_tiago_held_out_torques_within_twice_the_noise_floor(tiago_runs):
    """Encoders 1e-4 rad (joints and wheels; no pitch on a rigid chassis), torques 1 %: held out against the floor.

    The floor as on Krang: the residual the plant's own parameters leave on the same noisy
    held-out log (a different excitation) through the same differentiation.
    """
    robot, plant, base, _, (train, held_out) = tiago_runs
    rng = np.random.default_rng(3)
    sigma_tau = TORQUE_NOISE * np.sqrt(np.mean(train.tau**2, axis=0))
    measured = noisy_log(robot, held_out, sigma_tau, rng)
    estimate = identify(robot, noisy_log(robot, train, sigma_tau, rng), base=base, stride=5)
    floor = compare_torques(plant, measured).residual_rms
    ratio = estimate.compare(measured).residual_rms / floor
    assert (ratio <= 2.0).all(), dict(zip(robot.torque_names, ratio.round(2), strict=True))
    # negative control: the nominal model fails on the wheels (every body's mass and yaw inertia) and
    # on half the motors or more (6 of 10 measured; the torso lift and the first and third arm
    # joints, whose 1 % is of large gravity torques, at 1.1-1.7)
    nominal = compare_torques(robot, measured).residual_rms / floor
    wheels = list(robot.layout.wheel_torques)
    assert (nominal[wheels] > 2.0).all() and (nominal > 2.0).sum() >= len(nominal) // 2, nominal


# -- Upkie, balancing on its legs ------------------------------------------------------------------

UPKIE_APART = {"left_hip": 0.75, "left_knee": -1.2, "right_hip": -0.45, "right_knee": 1.2}
"""The crouch with both hips turned 0.15 rad the same way: the left wheel's contact 8.5 cm ahead of the right's.

Apart (more than ``SET_ASIDE_TOLERANCE``) the lateral squeeze holds and locks the heading; an
excitation around here keeps them apart, so that the squeeze never starts to hold while turning
(an impulse, a slip), which it would at the mirror-symmetric crouch once the legs move unevenly.
"""


def contact_spread(robot, q):
    """The left contact point's distance ahead of the right one along the heading [m], shape ``(N,)``."""
    out = np.empty(len(q))
    for i, x in enumerate(q):
        points = robot.contact_points(x)
        heading = robot.coordinate(x, robot.heading_coordinate)
        out[i] = (points[0, :2] - points[1, :2]) @ np.array([np.cos(heading), np.sin(heading)])
    return out


@pytest.fixture(scope="module")
def upkie_runs():
    """The nominal Upkie, its base parameters, the perturbed plant and two excitation runs on it (train, held out).

    Each an excitation (the package's, designed on the nominal model) around :data:`UPKIE_APART`,
    tracked with the balance controller designed at the mirror-symmetric crouch and without the
    heading loop; logs as in ``krang_runs``.
    """
    from tests.third_party import UPKIE_CROUCH, load_upkie

    robot = load_upkie()
    plant = perturbed(robot, np.random.default_rng(0))
    base = base_parameters(robot)
    runs, logs = [], []
    for seed in (0, 1):
        trajectory = excitation_trajectory(
            robot, UPKIE_APART, base=base, harmonics=2, amplitude=0.1, max_speed=0.5, period=5.0, seed=seed
        )
        controller = ExcitationController(robot, trajectory, pose=UPKIE_CROUCH, heading=False)
        result = simulate(plant, controller.start, duration=10.0, controller=controller, progress=False)
        assert result.ok, result.explain()
        spread = contact_spread(plant, result.q)
        assert spread.min() > 10 * SET_ASIDE_TOLERANCE, spread.min()  # apart all along: the squeeze held
        with_udot, recorded = result_logs(plant, result)
        runs.append(with_udot)
        logs.append(recorded)
    return robot, plant, base, runs, logs


@pytest.mark.slow
def test_upkie_noise_free_base_parameters_from_simulated_motion(upkie_runs):
    """All of Upkie's base parameters from 10 s of balancing with the legs excited apart (no turning)."""
    robot, plant, base, (train, _), _ = upkie_runs
    assert_base_parameters(robot, plant, base, train, stride=5)


@pytest.mark.slow
def test_upkie_held_out_torques_within_twice_the_noise_floor(upkie_runs):
    """Encoders 1e-4 rad, pitch 1 mrad, torques 1 %, as for Krang; every motor within twice the floor, nominal not."""
    robot, plant, base, _, (train, held_out) = upkie_runs
    rng = np.random.default_rng(3)
    sigma_tau = TORQUE_NOISE * np.sqrt(np.mean(train.tau**2, axis=0))
    measured = noisy_log(robot, held_out, sigma_tau, rng)
    estimate = identify(robot, noisy_log(robot, train, sigma_tau, rng), base=base, stride=5)
    floor = compare_torques(plant, measured).residual_rms
    ratio = estimate.compare(measured).residual_rms / floor
    assert (ratio <= 2.0).all(), dict(zip(robot.torque_names, ratio.round(2), strict=True))
    nominal = compare_torques(robot, measured).residual_rms / floor
    assert (nominal > 2.0).all(), dict(zip(robot.torque_names, nominal.round(2), strict=True))


def test_upkie_squeeze_takes_one_torque_combination_and_coaxial_wheels_drop_no_row():
    """Legs apart: a torque combination that moves nothing (the dynamics' own), left out of the comparison.

    Within 1 mm of coaxial (the mirror-symmetric crouch, turning) no row carries force and the full
    equations hold: nothing is projected out.
    """
    from krang_dyn.identification import determined_torques
    from krang_dyn.identification.estimate import constraint_free
    from tests.third_party import UPKIE_CROUCH, load_upkie

    robot = load_upkie()
    rng = np.random.default_rng(0)
    q = robot.on_ground(robot.configuration({**UPKIE_APART, "pitch": -0.1}))
    u = robot.admissible_speeds(q, 0.3 * rng.standard_normal(robot.n_speeds))
    P = constraint_free(robot, q, u)
    assert P is not None and np.linalg.matrix_rank(P) == robot.n_speeds - 1
    null = scipy.linalg.null_space(P @ robot.input_matrix(q))
    assert null.shape[1] == 1
    tau = rng.standard_normal(robot.n_torques)
    # the plant's dynamics do not see it: the same accelerations with it added
    accelerations = robot.forward_dynamics(q, u, tau)
    assert np.abs(robot.forward_dynamics(q, u, tau + null[:, 0]) - accelerations).max() < 1e-9
    data = Log(np.zeros(1), q[None], u[None], (tau + null[:, 0])[None], accelerations[None])
    assert np.abs(determined_torques(robot, data)[0] @ null[:, 0]) < 1e-9
    # negative control: a combination that does move the robot is kept
    other = tau - (tau @ null[:, 0]) * null[:, 0]
    assert np.abs(robot.forward_dynamics(q, u, tau + other) - accelerations).max() > 1e-3
    # coaxial: nothing is projected, and the full equations hold at the simulator's accelerations
    q = robot.on_ground(robot.configuration({**UPKIE_CROUCH, "pitch": -0.1}))
    u = np.zeros(robot.n_speeds)
    u[robot.layout.heading] = 1.0
    assert constraint_free(robot, q, u) is None
    udot = robot.forward_dynamics(q, u, tau)
    assert np.abs(robot.regressor(q, u, udot) @ robot.dynamic_parameters() - robot.input_matrix(q) @ tau).max() < 1e-9
