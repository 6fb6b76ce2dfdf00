"""A robot's model in a few lines: what was loaded, and how it will be evaluated."""

from __future__ import annotations

import pinocchio as pin

from krang_dyn.model.contact_base import ContactBase
from krang_dyn.model.robot import WheeledRobot
from krang_dyn.model.rolling_base import RollingBase


def summary(robot: WheeledRobot) -> str:
    """Text summary of ``robot``.

    Mass, wheel radius and track with their sources, the kind of base, locked joints,
    speeds, torques and the evaluation path.
    """
    mass = pin.computeTotalMass(robot.model)
    if not isinstance(robot.base, RollingBase):
        return _general_summary(robot, mass)
    wheels = robot.base.wheels
    if robot.motor_mount_joint is None:
        kind = "rigid chassis (wheel motors between the chassis and the wheels; every joint has its own motor)"
    else:
        kind = (
            f"balancing (passive joint {robot.motor_mount_joint!r} carries the wheel motors; "
            f"speed {robot.speed_names[robot.unactuated_speed]!r} has no motor)"
        )
    sources = ", ".join(f"{source} {value:.6g} m" for source, value in wheels.radius_sources.items())
    locked = ", ".join(f"{name}={value:g}" for name, value in robot.locked_joints.items()) or "none"
    evaluation = _evaluation(robot)
    ground = wheels.ground_in_root
    lines = [
        f"robot           {robot.name} ({robot.urdf_path})",
        f"mass            {mass:.6g} kg in {robot.model.nbodies - 1} bodies",
        f"wheels          {robot.model.names[wheels.left_joint_id]} (left), "
        f"{robot.model.names[wheels.right_joint_id]} (right)",
        f"wheel radius R  {robot.wheel_radius:.6g} m  [{sources}]",
        f"track width L   {robot.track_width:.6g} m  (between the wheel centres)",
        f"ground frame    under the axle midpoint, in {wheels.root_link!r}: origin "
        f"{_round(ground.translation)} m, rpy {_round(pin.rpy.matrixToRpy(ground.rotation))} rad",
        f"base            {kind}",
        f"locked joints   {locked}",
        f"speeds ({robot.n_speeds:2d})    {', '.join(robot.speed_names)}",
        f"torques ({robot.n_torques:2d})   {', '.join(robot.torque_names)}",
        f"end effectors   {robot.end_effector_frames or 'none'}",
        f"evaluation      {evaluation}",
    ]
    return "\n".join(lines)


def _evaluation(robot: WheeledRobot) -> str:
    if robot.evaluation == "quasi-velocity":
        return "quasi-velocity model (Pinocchio's CRBA, RNEA and ABA on a model whose velocity is u)"
    if robot.evaluation == "projection":
        return f"projection of the full model (S^T M S, S^T h): {robot.evaluation_reason}"
    return f"rolling contacts, speed map S(q) (S^T M S, S^T (h + M Sdot u)): {robot.evaluation_reason}"


def _general_summary(robot: WheeledRobot, mass: float) -> str:
    """The summary of a robot whose wheels may hang anywhere (a root joint)."""
    assert isinstance(robot.base, ContactBase)
    rims = ", ".join(f"{wheel.name} (r {wheel.radius:.6g} m)" for wheel in robot.base.wheels)
    locked = ", ".join(f"{name}={value:g}" for name, value in robot.locked_joints.items()) or "none"
    pitch = robot.pitch_coordinate or "none (the contacts hold the root's pitch)"
    lines = [
        f"robot           {robot.name} ({robot.urdf_path})",
        f"mass            {mass:.6g} kg in {robot.model.nbodies - 1} bodies",
        f"root            {robot.root} on the URDF's root link",
        f"wheels ({robot.n_wheels})      {rims}",
        f"passive pitch   {pitch}",
        f"locked joints   {locked}",
        f"speeds ({robot.n_speeds:2d})    {', '.join(robot.speed_names)}",
        f"torques ({robot.n_torques:2d})   {', '.join(robot.torque_names)}",
        f"evaluation      {_evaluation(robot)}",
    ]
    return "\n".join(lines)


def _round(values) -> list[float]:
    return [round(float(value), 6) + 0.0 for value in values]  # + 0.0: no "-0.0"
