"""Upkie's whole-body control scenario (``krang-dyn wbc --robot upkie --scenario crouch-drive``).

Upkie (its URDF from the installed ``upkie_description``, the ``robots`` extra) on its two
wheels with a free-flying root, legs at a mirror-symmetric crouch (:data:`POSTURE`),
simulated by :func:`krang_dyn.simulate` (RK4 at :data:`DT`, the controller at the same
rate, 200 Hz) under :class:`krang_dyn.WholeBodyController`, and on the same commands under
:class:`krang_dyn.BalanceController` (LQR on the wheel states, PD on the legs, the legs sent
along a blend to the pose the whole-body run ended in).  Goal figures are measured on the
simulated states with Pinocchio's forward kinematics on the plant's model, never taken from
the controller.

* ``crouch-drive``: balance, drive at :data:`SPEED` (ramped at the controller's
  ``drive_acceleration``) and, on the way, lower the root link by :data:`CROUCH`
  (:meth:`~krang_dyn.WholeBodyController.base_height`, a minimum-jerk path of
  :data:`CROUCH_DURATION` from :data:`CROUCH_START`); goals: the axle's final speed (the
  wheel centres' mean, over the last :data:`SPEED_WINDOW`) within :data:`SPEED_TOLERANCE`
  of :data:`SPEED`, the root link :data:`CROUCH` lower than at the start within
  :data:`HEIGHT_TOLERANCE`, no event, the pitch within :data:`PITCH_BOUND` of its start and
  settled (rate below :data:`SETTLED_RATE` over the last 0.2 s).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin

from krang.wbc_scenarios import Outcome, blend
from krang_dyn import (
    BalanceController,
    Reference,
    SimulationResult,
    WheeledRobot,
    WholeBodyController,
    load_robot,
    simulate,
)
from krang_dyn.errors import MissingExtraError

SCENARIOS = ("crouch-drive",)
WHEELS = ("left_wheel", "right_wheel")
POSTURE = {"left_hip": 0.6, "left_knee": -1.2, "right_hip": -0.6, "right_knee": 1.2}
"""The legs' crouch [rad], mirror-symmetric: the right leg's joint axes are mirrored, so its angles flip sign."""
DT = 5e-3
SPEED = 0.3
"""Commanded forward speed [m/s]."""
CROUCH = 0.05
"""How far the root link goes down [m]."""
CROUCH_START, CROUCH_DURATION = 0.5, 1.0
SPEED_WINDOW = 0.25
"""Time over which the final speed is averaged [s]."""
SPEED_TOLERANCE = 0.03
HEIGHT_TOLERANCE = 0.005
PITCH_BOUND = 0.5
"""Largest pitch excursion from the start [rad] (the crouch tilts the root forward by about 0.3 rad)."""
SETTLED_RATE = 0.05
"""Pitch rate [rad/s] below which (over the last 0.2 s) the run counts as settled."""
DOC_MARKERS = ("<!-- upkie-figures:start -->", "<!-- upkie-figures:end -->")
"""Where ``krang-dyn wbc --robot upkie --update-doc`` writes the figures in ``docs/whole-body-control.md``."""


def urdf_path() -> Path:
    """Upkie's URDF in the installed ``upkie_description``.

    Raises:
        MissingExtraError: ``upkie_description`` is not installed.
    """
    try:
        import upkie_description
    except ModuleNotFoundError as error:
        raise MissingExtraError("Upkie's scenarios", "robots", "upkie_description") from error
    return Path(upkie_description.URDF_PATH)


def load() -> WheeledRobot:
    """Upkie on its two wheels, free-flying root, speeds chosen at :data:`POSTURE`.

    Raises:
        MissingExtraError: ``upkie_description`` is not installed.
    """
    return load_robot(urdf_path(), WHEELS, root="free_flyer", stance=POSTURE)


def root_height(robot: WheeledRobot, q: np.ndarray) -> np.ndarray:
    """Height of the root link's origin above the ground at each row of ``q`` (shape ``(N, nq)``), ``(N,)`` [m].

    By Pinocchio's forward kinematics on a fresh ``Data`` (the ground is the plane z = 0).
    """
    model, data = robot.model, robot.model.createData()
    out = np.empty(len(q))
    for i, qi in enumerate(q):
        pin.forwardKinematics(model, data, qi)
        out[i] = data.oMi[1].translation[2]
    return out


def axle_position(robot: WheeledRobot, q: np.ndarray) -> np.ndarray:
    """The wheel centres' mean, world, at each row of ``q`` (shape ``(N, nq)``), shape ``(N, 3)`` [m]."""
    model, data = robot.model, robot.model.createData()
    out = np.empty((len(q), 3))
    for i, qi in enumerate(q):
        pin.forwardKinematics(model, data, qi)
        out[i] = np.mean([data.oMi[j].translation for j in robot.wheel_joint_ids], axis=0)
    return out


def final_speed(robot: WheeledRobot, result: SimulationResult, window: float = SPEED_WINDOW) -> float:
    """The axle's horizontal speed [m/s] over the last ``window`` [s], from positions alone (a difference)."""
    tail = np.flatnonzero(result.t >= result.t[-1] - window - 1e-12)
    ends = axle_position(robot, result.q[[tail[0], tail[-1]]])
    return float(np.linalg.norm(ends[1, :2] - ends[0, :2]) / (result.t[tail[-1]] - result.t[tail[0]]))


def _joint_pose(robot: WheeledRobot, q: np.ndarray) -> dict[str, float]:
    """Coordinates of the actuated joints other than the wheels at ``q``."""
    c = robot.coordinates(q)
    return {robot.speed_names[k]: c[robot.speed_names[k]] for k in robot.layout.joints}


def _figures(robot: WheeledRobot, result: SimulationResult) -> dict[str, float]:
    height = root_height(robot, result.q[[0, -1]])
    pitch = result.coordinate(robot.pitch_coordinate)
    tail = result.t >= result.t[-1] - 0.2
    layout = robot.layout
    return {
        "final_speed": final_speed(robot, result),
        "height_change": float(height[1] - height[0]),
        "pitch_excursion": float(np.abs(pitch - pitch[0]).max()),
        "final_pitch_rate": float(np.abs(result.speed(robot.speed_names[layout.pitch])[tail]).max()),
        "min_normal": float(result.normal.min()),
        "max_wheel_torque": float(np.abs(result.tau[:, list(layout.wheel_torques)]).max()),
        "max_leg_torque": float(np.abs(result.tau[:, list(layout.joint_torques)]).max()),
        "leg_asymmetry": float(
            max(
                np.abs(result.coordinate("left_hip") + result.coordinate("right_hip")).max(),
                np.abs(result.coordinate("left_knee") + result.coordinate("right_knee")).max(),
            )
        ),
        "events": float(len(result.events)),
        "duration": float(result.t[-1]),
    }


def _passed(figures: dict[str, float]) -> bool:
    return (
        abs(figures["final_speed"] - SPEED) <= SPEED_TOLERANCE
        and abs(figures["height_change"] + CROUCH) <= HEIGHT_TOLERANCE
        and figures["events"] == 0
        and figures["pitch_excursion"] <= PITCH_BOUND
        and figures["final_pitch_rate"] < SETTLED_RATE
    )


def crouch_drive(short: bool = False, baseline: bool = True) -> Outcome:
    """The ``crouch-drive`` scenario (see the module).

    Figures: ``final_speed`` [m/s], ``height_change`` [m] of the root link, ``pitch_excursion``
    [rad], ``final_pitch_rate`` [rad/s], ``min_normal`` [N], ``max_wheel_torque`` and
    ``max_leg_torque`` [N m], ``leg_asymmetry`` (the largest ``|left + right|`` of the hips' and
    the knees' angles, zero for mirror-symmetric legs) [rad], ``events`` (a count), ``duration`` [s].

    Args:
        short: a shorter run (for tests and the documentation build).
        baseline: also run the LQR+PD baseline on the same commands (else its figures are NaN).

    Raises:
        MissingExtraError: ``upkie_description`` is not installed.
    """
    robot = load()
    duration = 2.5 if short else 4.0
    wbc = WholeBodyController(robot, posture=POSTURE, period=DT)
    q0 = wbc.start_configuration
    start_height = float(root_height(robot, q0[None])[0])
    wbc.drive(SPEED, 0.0)
    crouching = {"started": False}

    def controller(t: float, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        if not crouching["started"] and t >= CROUCH_START - 1e-9:
            wbc.base_height(start_height - CROUCH, duration=CROUCH_DURATION)
            crouching["started"] = True
        return wbc(t, q, u)

    result = simulate(robot, q0, duration=duration, dt=DT, controller=controller, control_period=DT, progress=False)
    figures = _figures(robot, result)
    runs = {"wbc": (robot, result)}
    lqr_figures = dict.fromkeys(figures, math.nan)
    stopped = ""
    if baseline:
        legs = blend(POSTURE, _joint_pose(robot, result.q[-1]), CROUCH_START, CROUCH_DURATION)
        x_name, y_name = robot.position_coordinates
        start = (float(robot.coordinate(q0, x_name)), float(robot.coordinate(q0, y_name)))
        ramp = SPEED / wbc.drive_acceleration  # the same ramped speed as the whole-body run's target

        def reference(t: float) -> Reference:
            speed = SPEED * min(t / ramp, 1.0)
            distance = 0.5 * SPEED * t**2 / ramp if t < ramp else SPEED * (t - 0.5 * ramp)
            return Reference(position=(start[0] + distance, start[1]), speed=speed, pose=legs(t))

        lqr = BalanceController(robot, POSTURE, reference=reference, period=DT)
        base = simulate(robot, q0, duration=duration, dt=DT, controller=lqr, control_period=DT, progress=False)
        runs["lqr_pd"] = (robot, base)
        lqr_figures = _figures(robot, base)
        if base.events:
            stopped = f"; it stopped at {base.t[-1]:.3f} s: {base.events[0].kind} ({base.events[0].detail})"
    passed = _passed(figures)
    verdict = (
        f"crouch-drive: {'PASS' if passed else 'FAIL'}: final speed {figures['final_speed']:.3f} m/s "
        f"(goal {SPEED:g} +- {SPEED_TOLERANCE:g}), root height change {1e3 * figures['height_change']:+.1f} mm "
        f"(goal {-1e3 * CROUCH:+.0f} +- {1e3 * HEIGHT_TOLERANCE:.0f}), pitch excursion "
        f"{figures['pitch_excursion']:.3f} rad, {len(result.events)} events; LQR+PD with the legs sent to "
        f"the same pose: {1e3 * lqr_figures['height_change']:+.1f} mm, {lqr_figures['final_speed']:.3f} m/s"
        f"{stopped}"
    )
    tracked = (
        "root height change [m]",
        lambda robot, result: root_height(robot, result.q) - root_height(robot, result.q[:1])[0],
        False,
    )
    return Outcome("crouch-drive", passed, verdict, figures, lqr_figures, runs, tracked, -CROUCH)


RUNNERS: dict[str, Callable[..., Outcome]] = {"crouch-drive": crouch_drive}
