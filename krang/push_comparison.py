"""Push recovery with saturating motors: the balance controller (LQR) against the MPC, on Krang.

One run: Krang balances at a pose (home by default) on motors that saturate, and a
horizontal push lands on the torso at ``push_start`` for ``push_duration``.  The controller
is ``controller`` = :data:`BALANCE` (:class:`~krang_dyn.control.balance.BalanceController`)
or :data:`MPC` (:class:`krang_dyn.ocp.MPC`, which plans within the same limits); a
:class:`~krang_dyn.sweep.watch.Watchdog` ends a run once it has fallen.  The plant is the
nominal Krang and its motors saturate at ``wheel_torque_limit`` (the wheels) and
``joint_torque_limit`` (every other motor) [N m]: Krang's URDF gives no effort limits (its
published ones are placeholders, :func:`krang_dyn.effort_limits` reads none), so these are
parameters of the comparison, not data.

The MPC plans on Krang with its arms locked at the pose (:func:`planning_model`: five speeds,
four torques), its arms held by the balance controller's PD; its knots are
:data:`MPC_HORIZON` / :data:`MPC_KNOTS`, re-solved every :data:`MPC_PERIOD` with one
box-FDDP iteration, its feedback applied every ``control_period`` in between.

:func:`largest_recovered` reads the largest push each controller recovers from a table of
runs over growing pushes (:func:`push_grid`); ``scripts/write_mpc_page.py`` writes the table
and the page ``docs/mpc-push-recovery.md``.
"""

from __future__ import annotations

import functools
import math

import numpy as np

import krang
from krang.sweeps import FALL_ANGLE, failure, verdict  # the push-recovery sweep's judgement
from krang_dyn.analysis.equilibrium import find_equilibrium
from krang_dyn.control.balance import BalanceController
from krang_dyn.errors import InvalidInputError
from krang_dyn.model.loader import load_robot
from krang_dyn.model.robot import WheeledRobot
from krang_dyn.sim.simulate import Controller
from krang_dyn.sweep.disturbances import Push
from krang_dyn.sweep.scenario import Control, Params, Scenario
from krang_dyn.sweep.space import Grid
from krang_dyn.sweep.watch import Watchdog

BALANCE = 0
"""``controller`` value of the balance controller (LQR on the wheel states, PD on the joints)."""
MPC = 1
"""``controller`` value of the MPC."""
CONTROLLERS = {BALANCE: "BalanceController", MPC: "MPC"}

MPC_HORIZON = 1.0
MPC_KNOTS = 50
MPC_PERIOD = 0.02
"""The MPC's horizon [s], knots and re-solve period [s]."""

DEFAULTS: dict[str, float | int] = {
    "controller": BALANCE,
    "push_force": 100.0,
    "push_direction": 0.0,
    "push_start": 0.5,
    "push_duration": 0.2,
    "wheel_torque_limit": 40.0,
    "joint_torque_limit": 150.0,
    "control_period": 2e-3,
}

UNITS = {
    "controller": f"{BALANCE}: {CONTROLLERS[BALANCE]}, {MPC}: {CONTROLLERS[MPC]}",
    "push_force": "N",
    "push_direction": "rad",
    "push_start": "s",
    "push_duration": "s",
    "wheel_torque_limit": "N m",
    "joint_torque_limit": "N m",
    "control_period": "s",
}


def plant(params: Params) -> WheeledRobot:
    """The nominal Krang (the controllers know it exactly: the comparison is about the limits)."""
    return krang.load()


def torque_limits(robot: WheeledRobot, params: Params) -> np.ndarray:
    """The plant's motor limits [N m], order ``robot.torque_names``: the wheels' and every other's."""
    limits = np.full(robot.n_torques, float(params["joint_torque_limit"]))
    limits[list(robot.layout.wheel_torques)] = params["wheel_torque_limit"]
    return limits


def planning_model(pose: str = "home") -> WheeledRobot:
    """Krang with both arms locked at ``pose``: what the MPC plans on (``x, psi, q_imu, q_w, q_torso``)."""
    robot = krang.load()
    arms = [name for name in robot.model.names[1:] if "_arm_" in name]
    coordinates = krang.POSES[pose]
    locked = {joint: coordinates.get(krang.JOINT_COORDINATES.get(joint, joint), 0.0) for joint in arms}
    return load_robot(
        krang.URDF_PATH,
        krang.WHEEL_JOINTS,
        locked_joints=locked,
        name="krang",
        joint_coordinates={k: v for k, v in krang.JOINT_COORDINATES.items() if k not in arms},
        motor_mount_joint="base_joint",
    )


def controller(robot: WheeledRobot, params: Params, rng: np.random.Generator, pose: str = "home") -> Control:
    """The run's controller (``params["controller"]``), watched; starts at the pose's equilibrium."""
    kind = int(params["controller"])
    chosen: Controller
    if kind == BALANCE:
        chosen = BalanceController(robot, krang.POSES[pose])
    elif kind == MPC:
        from krang_dyn.ocp.mpc import MPC as Predictive

        chosen = Predictive(
            robot,
            krang.POSES[pose],
            horizon=MPC_HORIZON,
            knots=MPC_KNOTS,
            period=MPC_PERIOD,
            torque_limits=torque_limits(robot, params),
            model=planning_model(pose),
        )
    else:
        raise InvalidInputError("params['controller']", f"one of {dict(CONTROLLERS)}", kind)
    equilibrium = find_equilibrium(robot, krang.POSES[pose])
    return Control(Watchdog(chosen, robot, equilibrium.pitch, FALL_ANGLE), equilibrium.q, params["control_period"])


def disturbance(robot: WheeledRobot, params: Params) -> dict[str, Push]:
    """The push on the torso (direction 0: forward)."""
    return {
        "torso": Push(params["push_force"], params["push_direction"], params["push_start"], params["push_duration"])
    }


def push_comparison(duration: float = 3.0, pose: str = "home", dt: float = 1e-3) -> Scenario:
    """The scenario (see the module), ``duration`` seconds simulated per run."""
    if pose not in krang.POSES:
        raise InvalidInputError("pose", f"one of {sorted(krang.POSES)}", repr(pose))
    return Scenario(
        name="push-comparison",
        defaults=DEFAULTS,
        robot=plant,
        controller=functools.partial(controller, pose=pose),
        disturbance=disturbance,
        verdict=functools.partial(verdict, pose=pose),
        failure=failure,
        duration=duration,
        dt=dt,
        torque_limits=torque_limits,
    )


def push_grid(forces, controllers=(BALANCE, MPC), **fixed: float) -> Grid:
    """Every controller against every push force [N] (``fixed``: other parameters, one value each)."""
    values = {"controller": tuple(controllers), "push_force": tuple(float(f) for f in forces)}
    values.update({name: (value,) for name, value in fixed.items()})
    return Grid(values)


def largest_recovered(table) -> dict[int, float]:
    """Per controller, the largest push force [N] below which every run of ``table`` recovered.

    NaN where even the smallest push was not recovered.
    """
    largest = {}
    for kind, runs in table.groupby("controller"):
        runs = runs.sort_values("push_force")
        failed = runs.loc[~runs["recovered"].astype(bool), "push_force"]
        below = runs.loc[runs["recovered"].astype(bool), "push_force"]
        if len(failed):
            below = below[below < failed.min()]
        largest[int(kind)] = float(below.max()) if len(below) else math.nan
    return largest
