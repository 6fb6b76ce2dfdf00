"""Plants whose parameters the estimators are not told: the nominal robot perturbed; TIAGo without its hands and head."""

import numpy as np
import pinocchio as pin

import krang_dyn
from krang_dyn.identification.excitation import joint_limits
from tests.third_party import ROBOTS, robot_path


def perturbed(robot, rng, payload: bool = True):
    """``robot`` with every massive body's mass and inertia scaled by 1 +- 5 % and its centre of mass
    moved by 1-2 cm (wheels: along their axle only, so they stay axisymmetric), and a 1 kg payload
    5 cm from the left hand where the robot has one."""
    pi = robot.dynamic_parameters().copy()
    for j in range(1, robot.model.njoints):
        body = robot.model.inertias[j]
        if body.mass == 0:
            continue
        scale = 1 + rng.uniform(-0.05, 0.05)
        shift = rng.standard_normal(3)
        shift *= rng.uniform(0.01, 0.02) / np.linalg.norm(shift)
        if j in robot.wheel_joint_ids:
            shift[:] = 0.0
        pi[10 * (j - 1) : 10 * j] = pin.Inertia(
            body.mass * scale, body.lever + shift, body.inertia * scale
        ).toDynamicParameters()
    plant = robot.with_dynamic_parameters(pi)
    if payload and "left" in robot.end_effector_frames:
        plant = plant.with_payload("left", 1.0, np.array([0.0, 0.0, 0.05]))
    return plant


def relative(ours, theirs):
    return float(np.linalg.norm(np.asarray(ours) - theirs) / np.linalg.norm(theirs))


def tiago_arm():
    """TIAGo with its hands and head locked: the base, the torso lift and the arm (10 motors)."""
    full = krang_dyn.load_robot(robot_path("tiago"), ROBOTS["tiago"].wheel_joints)
    locked = tuple(name[4:] for name in full.torque_names if name.startswith(("tau_hand", "tau_head")))
    return krang_dyn.load_robot(robot_path("tiago"), ROBOTS["tiago"].wheel_joints, locked_joints=locked)


def mid_pose(robot):
    """The middle of each joint's range (less the excitation's margin): TIAGo's zero pose is outside its torso's."""
    low, high, _ = joint_limits(robot, 0.1)
    return {robot.speed_names[k]: float(c) for k, c in zip(robot.layout.joints, (low + high) / 2, strict=True)}
