"""Excitation trajectories: derivatives against differences, the limits kept, a better condition than a plain design;
the controller on a rigid chassis against its closed-form targets."""

import dataclasses

import numpy as np
import pytest

import krang
from krang_dyn import simulate
from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.identification import ExcitationController, base_parameters, excitation_trajectory
from krang_dyn.identification.excitation import condition_number, joint_limits
from tests.identification.conftest import mid_pose, tiago_arm


@pytest.fixture(scope="module")
def design():
    robot = krang.load()
    base = base_parameters(robot, count=20)
    trajectory = excitation_trajectory(robot, krang.POSES["home"], base=base, harmonics=2, restarts=4, amplitude=0.3)
    return robot, base, trajectory


def test_derivatives_are_the_differences(design):
    _, _, trajectory = design
    for t in (0.3, 0.99, 2.0, 5.5):  # inside the ramp, at its end, after it
        q, qd, qdd = trajectory(t)
        h = 1e-5
        assert np.abs((trajectory(t + h)[0] - trajectory(t - h)[0]) / (2 * h) - qd).max() < 1e-7
        assert np.abs((trajectory(t + h)[1] - trajectory(t - h)[1]) / (2 * h) - qdd).max() < 1e-6
    assert np.abs(trajectory(0.0)[0] - trajectory.center).max() == 0.0 and not trajectory(0.0)[1].any()


def test_limits_and_conditioning(design):
    robot, base, trajectory = design
    low, high, _ = joint_limits(robot, 0.1)
    times = np.linspace(0.0, trajectory.period, 200)
    q = np.array([trajectory(t)[0] for t in times])
    qd = np.array([trajectory(t)[1] for t in times])
    assert (q >= low - 1e-9).all() and (q <= high + 1e-9).all()
    assert (np.abs(q - trajectory.center) <= 0.3 + 1e-9).all() and (np.abs(qd) <= 1.0 + 1e-9).all()
    sample = np.linspace(0.0, trajectory.period, 40, endpoint=False)
    chosen = condition_number(robot, trajectory, sample, base, krang.POSES["home"])
    # negative control: one joint alone, the others still, is far worse conditioned
    still = dataclasses.replace(trajectory, a=trajectory.a * 0, b=trajectory.b * 0)
    still.a[0], still.b[0] = trajectory.a[0], trajectory.b[0]
    assert condition_number(robot, still, sample, base, krang.POSES["home"]) > 10 * chosen


def test_a_joint_without_room_stays_and_the_others_move(design):
    """Krang's home pose holds the waist on its lower limit plus the margin: it stays, the others still move."""
    robot, _, trajectory = design
    low, _, _ = joint_limits(robot, 0.1)
    assert trajectory.center[0] == low[0]  # the waist q_w: no room
    times = np.linspace(0.0, trajectory.period, 200)
    excursion = np.abs(np.array([trajectory(t)[0] for t in times]) - trajectory.center).max(axis=0)
    assert excursion[0] == 0.0
    assert (excursion[1:] > 0.05).all(), excursion  # not scaled down with the waist to nothing


def test_a_joint_a_hair_inside_its_limit_stays_too(design):
    """The waist 1e-9 rad inside its limit less the margin: it stays; one ratio over every joint had
    scaled the others down to that room too."""
    robot, base, _ = design
    low, _, _ = joint_limits(robot, 0.1)
    pose = {**krang.POSES["home"], robot.speed_names[robot.layout.joints[0]]: low[0] + 1e-9}
    trajectory = excitation_trajectory(robot, pose, base=base, harmonics=2, restarts=4, amplitude=0.3)
    times = np.linspace(0.0, trajectory.period, 200)
    excursion = np.abs(np.array([trajectory(t)[0] for t in times]) - trajectory.center).max(axis=0)
    assert excursion[0] == 0.0 and (excursion[1:] > 0.05).all(), excursion


def test_controller_refuses_other_joints(design):
    robot, _, trajectory = design
    with pytest.raises(InvalidInputError, match="trajectory"):
        ExcitationController(robot, dataclasses.replace(trajectory, joints=trajectory.joints[:-1]))


# -- a rigid chassis: TIAGo's base driven, its joints on the trajectory --------------------------


@pytest.fixture(scope="module")
def tiago_design():
    robot = tiago_arm()
    base = base_parameters(robot, count=20)
    trajectory = excitation_trajectory(robot, mid_pose(robot), base=base, harmonics=2, restarts=4, amplitude=0.3)
    return robot, trajectory


def test_rigid_chassis_tracks_the_trajectory_and_the_base_oscillations(tiago_design):
    """On its own model the computed torque follows the closed-form targets (the simulator integrates it).

    The heading against ``turn s(t) sin(2 pi t / turn_period)``, the distance along the heading to
    the target point (which moves by ``drive s(t) sin(2 pi t / drive_period)``), the joints against
    the trajectory; a controller that ignored any of them would be off by its whole excursion.
    """
    robot, trajectory = tiago_design
    controller = ExcitationController(robot, trajectory, turn=0.3, drive=0.3)
    assert controller.balance is None
    result = simulate(robot, controller.start, duration=4.0, controller=controller, progress=False)
    assert result.ok, result.explain()
    names = robot.coordinate_names
    coordinates = robot.coordinate_series(result.q)
    x, y, heading = (coordinates[:, names.index(n)] for n in ("x0", "y0", "psi"))
    ramp = np.array([trajectory._ramp(t)[0] for t in result.t])
    heading_ref = 0.3 * ramp * np.sin(2 * np.pi * result.t / 5.0)
    drive_ref = 0.3 * ramp * np.sin(2 * np.pi * result.t / 7.0)
    assert np.abs(heading - heading_ref).max() < 1e-4  # 2e-5 measured
    assert np.abs(heading_ref).max() > 0.25 and np.abs(drive_ref).max() > 0.25  # the excursions
    # the distance along the heading: the robot cannot follow the target sideways (a 9 mm lag measured)
    along = (x - drive_ref) * np.cos(heading) + y * np.sin(heading)
    assert np.abs(along).max() < 0.02
    joints = coordinates[:, [names.index(n) for n in trajectory.joints]]
    reference = np.array([trajectory(t)[0] for t in result.t])
    assert np.abs(joints - reference).max() < 1e-3  # 2e-4 measured
    assert (np.abs(reference - trajectory.center).max(axis=0) > 0.01).all()  # every joint moves


def test_rigid_chassis_bad_input(tiago_design, monkeypatch):
    robot, trajectory = tiago_design
    with pytest.raises(InvalidInputError, match="trajectory"):
        ExcitationController(robot, dataclasses.replace(trajectory, joints=trajectory.joints[::-1]))
    with pytest.raises(InvalidTypeError, match="trajectory"):
        ExcitationController(robot, trajectory(0.0))
    with pytest.raises(InvalidTypeError, match="robot"):
        ExcitationController("tiago", trajectory)
    for argument, value, error in (
        ("turn", float("nan"), InvalidInputError),
        ("drive", "0.3", InvalidTypeError),
        ("turn_period", 0.0, InvalidInputError),
        ("drive_period", -7.0, InvalidInputError),
        ("period", 0.0, InvalidInputError),
    ):
        with pytest.raises(error, match=argument):
            ExcitationController(robot, trajectory, **{argument: value})
    controller = ExcitationController(robot, trajectory, turn=0.1, drive=0.1)  # the valid neighbour
    with pytest.raises(InvalidInputError, match="robot"):  # no equilibrium on a rigid chassis
        _ = controller.equilibrium
    # a rigid chassis with a speed no motor drives: the computed torque cannot be had
    B = robot.input_matrix(controller.start).copy()
    B[:, 2] = 0.0
    monkeypatch.setattr(robot, "input_matrix", lambda q: B)
    with pytest.raises(InvalidInputError, match="robot"):
        ExcitationController(robot, trajectory)


def test_controller_designed_elsewhere_and_without_the_heading(design):
    """``pose``: the balance designed there, the joints still sent to the trajectory; ``heading=False``: no heading loop."""
    robot, _, trajectory = design
    with pytest.raises(InvalidInputError, match="turn"):
        ExcitationController(robot, trajectory, turn=0.1, heading=False)
    names = trajectory.joints
    home = {name: float(value) for name, value in zip(names, trajectory.center, strict=True)}
    elsewhere = {name: value + 0.05 for name, value in home.items()}
    controller = ExcitationController(robot, trajectory, pose=elsewhere, heading=False)
    wheel = controller.balance.gains.wheel
    assert not wheel[:, [1, 4]].any() and wheel[:, [0, 2, 3, 5]].all()  # heading and its rate: WHEEL_STATES
    reference = ExcitationController(robot, trajectory)
    assert reference.balance.gains.wheel[:, [1, 4]].all()  # negative control: the default holds the heading
    # at the trajectory's start the joints are driven to its centre, not to the design pose
    q = reference.equilibrium.q
    u = np.zeros(robot.n_speeds)
    joints = list(robot.layout.joint_torques)
    gravity = robot.gravity(q)[list(robot.layout.joints)]
    assert np.abs(controller(0.0, q, u)[joints] - gravity).max() < 1e-9
    with pytest.raises(InvalidInputError, match="pose"):  # a rigid chassis has no balance to design
        ExcitationController(
            tiago_arm(), excitation_trajectory(tiago_arm(), mid_pose(tiago_arm()), restarts=1), heading=False
        )
