"""TIAGo, TIAGo without hand, TIAGo++ and Stretch, from their own installed files, against a reference built here.

The reference shares no code with the package's model layer: it is a Pinocchio
free-flyer model of the same file, with the same joints locked, whose speed map
is a basis of the motions in which **each wheel's material contact point has zero
velocity** and the chassis neither rolls nor pitches (the casters' job), chosen
so that its coordinates are the forward speed of the axle midpoint, the yaw rate
and the joint rates.  Its terms are ``S_ref^T M S_ref`` and so on, at the same
physical state.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg
import yourdfpy

from krang_dyn import load_robot, summary
from krang_dyn.sim.simulate import simulate
from tests.third_party import ROBOTS, robot_path

NAMES = list(ROBOTS)
STATES = 50


class Reference:
    """The free-flyer model of a robot's URDF and its contact-point speed map."""

    def __init__(self, name: str):
        entry = ROBOTS[name]
        path = robot_path(name)
        full = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
        q_lock = pin.neutral(full)
        self.model = (
            pin.buildReducedModel(full, [full.getJointId(j) for j in entry.locked_joints], q_lock)
            if entry.locked_joints
            else full
        )
        self.data = self.model.createData()
        urdf = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False, load_collision_meshes=False)
        root = urdf.base_link
        model = self.model
        self.wheel_ids = [model.getJointId(j) for j in entry.wheel_joints]
        # Wheel centres, spin axes and radius from the file (all four robots: the axle is along the
        # root's y axis, centred above its origin, and the root lies on the ground).
        centres, axes = [], []
        for joint in entry.wheel_joints:
            transform = urdf.get_transform(urdf.joint_map[joint].child, root)
            centres.append(transform[:3, 3])
            axes.append(transform[:3, :3] @ np.asarray(urdf.joint_map[joint].axis, dtype=float))
        self.radius = float(centres[0][2])
        assert np.allclose([c[0] for c in centres], 0) and np.isclose(centres[0][1], -centres[1][1])

        # Constraints on the free-flyer velocity (local frame of the root = ground frame at a level pose):
        # contact point of wheel k at c_k - R z: v + w x p_k + thetadot_k a_k x (p_k - c_k) = 0 (3 rows each),
        # and no roll or pitch rate of the chassis.
        rows = []
        for joint_id, centre, axis in zip(self.wheel_ids, centres, axes):
            contact = centre - self.radius * np.array([0.0, 0.0, 1.0])
            block = np.zeros((3, model.nv))
            block[:, 0:3] = np.eye(3)
            block[:, 3:6] = -pin.skew(contact)
            block[:, model.joints[joint_id].idx_v] = np.cross(axis, contact - centre)
            rows.append(block)
        no_tilt = np.zeros((2, model.nv))
        no_tilt[0, 3], no_tilt[1, 4] = 1.0, 1.0
        constraints = np.vstack(rows + [no_tilt])
        basis = scipy.linalg.null_space(constraints)
        # Coordinates of the basis: forward speed of the axle midpoint, yaw rate, each joint's rate.
        tree = [j for j in range(2, model.njoints) if j not in self.wheel_ids]
        self.tree_names = [model.names[j] for j in tree]
        measure = np.zeros((2 + len(tree), model.nv))
        midpoint = 0.5 * (centres[0] + centres[1])
        measure[0, 0:3] = [1.0, 0.0, 0.0]
        measure[0, 3:6] = -pin.skew(midpoint)[0]
        measure[1, 5] = 1.0
        for row, j in enumerate(tree, start=2):
            measure[row, model.joints[j].idx_v] = 1.0
        self.S = basis @ np.linalg.inv(measure @ basis)
        # Actuators: a joint motor between two bodies is a generalized force on its own joint only.
        B = np.zeros((model.nv, 2 + len(tree)))
        for k, (joint_id, axis) in enumerate(zip(self.wheel_ids, axes)):
            B[model.joints[joint_id].idx_v, k] = 1.0
        for column, j in enumerate(tree, start=2):
            B[model.joints[j].idx_v, column] = 1.0
        self.B = self.S.T @ B

    def configuration(self, values: dict[str, float]) -> np.ndarray:
        """Free-flyer configuration of named values (x0, y0, psi, theta_l, theta_r, joint names)."""
        model = self.model
        q = pin.neutral(model)
        q[0:3] = values["x0"], values["y0"], 0.0
        q[3:7] = pin.Quaternion(pin.utils.rpyToMatrix(0.0, 0.0, values["psi"])).coeffs()
        named = {model.names[self.wheel_ids[0]]: values["theta_l"], model.names[self.wheel_ids[1]]: values["theta_r"]}
        named.update({name: values[name] for name in self.tree_names})
        for name, value in named.items():
            joint = model.joints[model.getJointId(name)]
            if joint.nq == 2:
                q[joint.idx_q : joint.idx_q + 2] = np.cos(value), np.sin(value)
            else:
                q[joint.idx_q] = value
        return q

    def terms(self, q: np.ndarray, u: np.ndarray):
        S = self.S
        A = S.T @ pin.crba(self.model, self.data, q) @ S
        A = np.triu(A) + np.triu(A, 1).T
        h = S.T @ pin.nonLinearEffects(self.model, self.data, q, S @ u)
        Q = S.T @ pin.computeGeneralizedGravity(self.model, self.data, q)
        return A, h, Q


@pytest.fixture(scope="module", params=NAMES)
def pair(request):
    entry = ROBOTS[request.param]
    robot = load_robot(robot_path(request.param), entry.wheel_joints, locked_joints=entry.locked_joints)
    return request.param, robot, Reference(request.param)


def _random_values(robot, rng):
    values = {
        "x0": rng.uniform(-2, 2),
        "y0": rng.uniform(-2, 2),
        "psi": rng.uniform(-np.pi, np.pi),
        "theta_l": rng.uniform(-np.pi, np.pi),
        "theta_r": rng.uniform(-np.pi, np.pi),
    }
    model = robot.model
    for name in robot.speed_names[2:]:
        joint = model.joints[model.getJointId(name)]
        low, high = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
        if joint.nq == 2 or not (np.isfinite(low) and np.isfinite(high)) or low >= high:
            low, high = -np.pi, np.pi
        values[name] = rng.uniform(low, high)
    return values


def _relative(a, b):
    return np.abs(a - b).max() / max(1.0, np.abs(b).max())


def test_the_speeds_are_the_reference_coordinates(pair):
    name, robot, reference = pair
    assert list(robot.speed_names[2:]) == reference.tree_names


def test_terms_match_the_contact_point_reference(pair):
    name, robot, reference = pair
    rng = np.random.default_rng(8)
    worst = 0.0
    for _ in range(STATES):
        values = _random_values(robot, rng)
        q, q_ref = robot.configuration(values), reference.configuration(values)
        u = rng.standard_normal(robot.n_speeds)
        tau = rng.standard_normal(robot.n_torques)
        A_ref, h_ref, Q_ref = reference.terms(q_ref, u)
        udot_ref = np.linalg.solve(A_ref, reference.B @ tau - h_ref)
        for ours, theirs in (
            (robot.mass_matrix(q), A_ref),
            (robot.nonlinear_effects(q, u), h_ref),
            (robot.gravity(q), Q_ref),
            (robot.input_matrix(q), reference.B),
            (robot.forward_dynamics(q, u, tau), udot_ref),
        ):
            worst = max(worst, _relative(ours, theirs))
    assert worst <= 1e-9, f"{name}: worst relative difference {worst:.2e}"


def test_a_broken_reference_is_caught(pair):
    """The comparison can fail: 1 % more mass on one link shows."""
    name, robot, reference = pair
    rng = np.random.default_rng(3)
    values = _random_values(robot, rng)
    q, q_ref = robot.configuration(values), reference.configuration(values)
    link = max(range(2, reference.model.njoints), key=lambda j: reference.model.inertias[j].mass)
    saved = reference.model.inertias[link].copy()
    reference.model.inertias[link] = pin.Inertia(1.01 * saved.mass, saved.lever, saved.inertia)
    try:
        A_ref, _, _ = reference.terms(q_ref, np.zeros(robot.n_speeds))
    finally:
        reference.model.inertias[link] = saved
    assert _relative(robot.mass_matrix(q), A_ref) > 1e-5


def test_passive_motion_conserves_energy(pair):
    name, robot, _ = pair
    rng = np.random.default_rng(11)
    q0 = robot.configuration({k: 0.5 * v for k, v in _random_values(robot, rng).items()})
    u0 = 0.3 * rng.standard_normal(robot.n_speeds)
    result = simulate(robot, q0, u0, duration=0.2, dt=5e-4)
    drift = np.abs(result.energy - result.energy[0]).max()
    scale = max(1.0, np.abs(result.kinetic).max())
    assert drift <= 1e-6 * scale, f"{name}: energy drifted by {drift:.2e} J"


def test_tiago_drives_and_turns_under_wheel_torques():
    entry = ROBOTS["tiago_no_hand"]
    robot = load_robot(robot_path("tiago_no_hand"), entry.wheel_joints)
    hold = np.zeros(robot.n_torques)
    q0 = robot.configuration()
    gravity = robot.gravity(q0)

    # hold the arm and torso against gravity, drive forward, then turn left
    def controller(t, q, u):
        tau = hold.copy()
        tau[2:] = robot.gravity(q)[2:]
        tau[:2] = (2.0, 2.0) if t < 1.0 else (-1.0, 1.0)
        return tau

    # arm_1_joint rests on its lower limit (0) at this configuration; held by gravity compensation
    # alone it sags past it, a joint_limit event that would end the run: record it, drive on.
    result = simulate(
        robot,
        q0,
        duration=2.0,
        dt=1e-3,
        controller=controller,
        control_period=1e-3,
        stop_on=("lift_off", "slip", "fall", "diverged"),
    )
    assert {e.kind for e in result.events} <= {"joint_limit"}
    final = robot.coordinates(result.q[-1])
    assert np.abs(gravity[:2]).max() < 1e-12 * np.abs(gravity).max(), "gravity does no work on the base speeds"
    assert result.u[999, 0] > 0.1, "forward speed after a second of equal torques"
    assert final["psi"] > 0.05, "the right wheel pushing harder turns the robot left"
    heading = np.array([np.arctan2(q[3], q[2]) for q in result.q])
    velocity = np.gradient(result.q[:, :2], result.t, axis=0)
    sideways = -np.sin(heading) * velocity[:, 0] + np.cos(heading) * velocity[:, 1]
    assert np.abs(sideways[1:-1]).max() < 1e-6, "the base never skids sideways"
    # work of the actuators equals the change of energy
    balance = result.energy - result.energy[0] - result.work_actuators
    assert np.abs(balance).max() < 1e-6 * max(1.0, np.abs(result.work_actuators).max())


def test_the_summary_names_the_kind_of_base_and_the_evaluation_path(pair):
    name, robot, _ = pair
    text = summary(robot)
    assert "rigid chassis" in text and robot.evaluation in text


def test_the_summary_command_prints_any_robot(capsys):
    from krang.cli import main

    entry = ROBOTS["tiago_dual"]
    argv = ["summary", str(robot_path("tiago_dual")), "--wheels", *entry.wheel_joints]
    assert main(argv + ["--lock", *entry.locked_joints]) == 0
    out = capsys.readouterr().out
    assert "rigid chassis" in out and "tiago_dual" in out and "suspension_left_joint=0" in out
    assert main(argv + ["--lock", "suspension_left_joint", "suspension_right_joint"]) == 2
    assert "locked_joints" in capsys.readouterr().err


def test_the_summary_command_prints_a_wheel_legged_robot(capsys):
    """``--root`` loads wheels anywhere in the tree; the summary names the evaluator and the passive pitch."""
    from krang.cli import main
    from tests.third_party import UPKIE_WHEELS, upkie_urdf

    assert main(["summary", str(upkie_urdf()), "--wheels", *UPKIE_WHEELS, "--root", "free_flyer"]) == 0
    out = capsys.readouterr().out
    assert "rolling contacts" in out and "passive pitch   pitch" in out and "free_flyer" in out
    with pytest.raises(SystemExit) as exit_:
        main(["summary", str(upkie_urdf()), "--wheels", "left_wheel", "right_wheel", "third_wheel"])
    assert exit_.value.code == 2 and "--wheels LEFT RIGHT" in capsys.readouterr().err
