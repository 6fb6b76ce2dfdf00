"""Krang's main demonstration: balance, drive, turn, absorb a push, reach with one arm.

Scenario (full version, 19 s simulated; the short one, 8.3 s, has every phase, smaller):

1. start at the balancing pitch of the chosen pose, at rest;
2. drive 1 m forward (1-5 s), then turn 90 degrees in place (6-8.5 s);
3. a 50 N push on the torso, along the heading, for 0.2 s (9.5-9.7 s), and 3 s to recover;
4. the right arm reaches forward and back (13-18 s) while balancing.

The controller is :class:`krang_dyn.BalanceController` (LQR on the
wheel states at 500 Hz, joints by PD), the simulator RK4 at 1 kHz.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import krang
from krang_dyn import BalanceController, InvalidInputError, Reference, plot_result, simulate
from krang_dyn.files import write_text
from krang_dyn.model.planar import heading_rotation, wrap_angle

REACH = {"q_1r": 0.0, "q_2r": 1.5708, "q_3r": 0.0, "q_4r": 0.0, "q_5r": 0.0, "q_6r": 0.0, "q_7r": 0.0}
"""Right arm stretched forward, horizontal (the right arm of ``POSES["arms_forward"]``)."""

DEMO_POSES = ("home", "lean")
"""The poses the demo offers: those of :data:`krang.POSES` whose run the rolling model holds
for.  ``zero`` and ``arms_forward`` put the spine on its lower limit (``q_w = 0``); the model
has no joint stop, so the first sag below it ends the run as a ``joint_limit`` event."""

PUSH_FORCE = 50.0
PUSH_DURATION = 0.2
RECOVERY_TIME = 3.0
PITCH_TOLERANCE = 0.01


@dataclass(frozen=True)
class Scenario:
    """Times [s] and sizes of the demo's phases."""

    drive_start: float
    drive_end: float
    distance: float
    turn_start: float
    turn_end: float
    turn: float
    push_start: float
    reach_start: float
    reach_duration: float
    reach_hold: float
    duration: float


FULL = Scenario(
    drive_start=1.0,
    drive_end=5.0,
    distance=1.0,
    turn_start=6.0,
    turn_end=8.5,
    turn=math.pi / 2,
    push_start=9.5,
    reach_start=13.0,
    reach_duration=2.0,
    reach_hold=1.0,
    duration=19.0,
)
SHORT = Scenario(
    drive_start=3.8,
    drive_end=5.0,
    distance=0.2,
    turn_start=5.3,
    turn_end=6.3,
    turn=math.pi / 4,
    push_start=0.5,
    reach_start=6.3,
    reach_duration=0.8,
    reach_hold=0.2,
    duration=8.3,
)


def _smooth(t: float, start: float, end: float) -> tuple[float, float]:
    """Minimum-jerk blend from 0 to 1 over [start, end]: (value, rate [1/s])."""
    if t <= start:
        return 0.0, 0.0
    if t >= end:
        return 1.0, 0.0
    T = end - start
    s = (t - start) / T
    return s**3 * (10 - 15 * s + 6 * s**2), 30 * s**2 * (1 - s) ** 2 / T


def make_reference(scenario: Scenario, pose: dict[str, float]):
    """``t -> Reference`` for the scenario: drive along x, turn in place, reach and return."""
    start_arm = {name: pose.get(name, 0.0) for name in REACH}

    def reference(t: float) -> Reference:
        d, d_rate = _smooth(t, scenario.drive_start, scenario.drive_end)
        h, h_rate = _smooth(t, scenario.turn_start, scenario.turn_end)
        out_end = scenario.reach_start + scenario.reach_duration
        back_start = out_end + scenario.reach_hold
        r_out, _ = _smooth(t, scenario.reach_start, out_end)
        r_back, _ = _smooth(t, back_start, back_start + scenario.reach_duration)
        blend = r_out - r_back
        arm = {name: (1 - blend) * start_arm[name] + blend * REACH[name] for name in REACH}
        # Driving and turning overlap only in the short scenario; the target point moves along x.
        return Reference(
            position=(scenario.distance * d, 0.0),
            heading=scenario.turn * h,
            speed=scenario.distance * d_rate * math.cos(scenario.turn * h),
            heading_rate=scenario.turn * h_rate,
            pose=arm,
        )

    return reference


def run_demo(
    output_dir: str | Path = "output/demo", short: bool = False, pose: str = "home", progress: bool | None = None
) -> dict:
    """Run the demo, write ``demo.npz``, ``demo.csv``, ``summary.json`` and plots into ``output_dir``.

    Returns:
        The summary (also in ``summary.json``): pitch excursion, push recovery,
        final position and heading errors, energy balance, worst friction
        ratio and smallest normal force, ``ok`` and the events (a run that stops at an
        event is shorter than the scenario; figures it did not reach are NaN), wall vs
        simulated time.

    Raises:
        InvalidInputError: ``pose`` is not one of :data:`DEMO_POSES`.
    """
    if pose not in DEMO_POSES:
        raise InvalidInputError("pose", f"one of {list(DEMO_POSES)}", repr(pose))
    output_dir = Path(output_dir)
    scenario = SHORT if short else FULL
    robot = krang.load()
    base_pose = dict(krang.POSES[pose])
    reference = make_reference(scenario, base_pose)
    controller = BalanceController(robot, base_pose, reference=reference)
    equilibrium = controller.equilibrium

    def push(t: float) -> np.ndarray:
        if scenario.push_start <= t < scenario.push_start + PUSH_DURATION:
            forward = heading_rotation(reference(t).heading)[:, 0]  # world direction of x0
            return np.concatenate((PUSH_FORCE * forward, np.zeros(3)))
        return np.zeros(6)

    started = time.perf_counter()
    result = simulate(
        robot,
        equilibrium.q,
        duration=scenario.duration,
        dt=1e-3,
        controller=controller,
        control_period=2e-3,
        wrenches={"torso": push},
        progress=progress,
    )
    # A run that stopped at an event is shorter than the scenario: the figures below cover what ran.
    simulated_wall = time.perf_counter() - started

    # Balancing pitch of the target pose along the run (every 10 ms, interpolated).
    coarse = result.t[::10]
    pitch_targets = [controller.equilibrium_pitch({**base_pose, **reference(t).pose}) for t in coarse]
    pitch_reference = np.interp(result.t, coarse, pitch_targets)
    pitch_error = result.coordinate("q_imu") - pitch_reference

    # Recovery: from the end of the push until the pitch error stays inside the tolerance for
    # the rest of the recovery window (the next phase starts after it).
    push_end = scenario.push_start + PUSH_DURATION
    window = (result.t >= push_end) & (result.t <= push_end + RECOVERY_TIME)
    outside = np.flatnonzero(window & (np.abs(pitch_error) > PITCH_TOLERANCE))
    recovery = 0.0 if outside.size == 0 else float(result.t[outside[-1]] + 1e-3 - push_end)
    final_ref = reference(scenario.duration)
    position = np.array([result.coordinate("x0")[-1], result.coordinate("y0")[-1]])
    heading_error = wrap_angle(result.coordinate("psi")[-1] - final_ref.heading)
    work = result.work_actuators + result.work_external
    balance = result.energy_balance_error
    summary = {
        "pose": pose,
        "short": short,
        "equilibrium_pitch": equilibrium.pitch,
        "largest_pitch_excursion": float(np.abs(pitch_error).max()),
        "largest_pitch_excursion_after_push": _largest(pitch_error[window]),
        "push_recovery_time": recovery,
        "pitch_error_3s_after_push": (
            float(abs(pitch_error[np.searchsorted(result.t, push_end + RECOVERY_TIME)]))
            if result.t[-1] >= push_end + RECOVERY_TIME
            else math.nan
        ),
        "final_position_error": float(np.linalg.norm(position - np.array(final_ref.position))),
        "final_heading_error": heading_error,
        "energy_balance_error_max": float(np.abs(balance).max()),
        "energy_balance_error_relative": float(np.abs(balance).max() / max(np.abs(work).max(), 1e-12)),
        "worst_friction_ratio": float(result.friction_ratio.max()),
        "smallest_normal_force": float(result.normal.min()),
        "lift_off": bool((result.normal <= 0).any()),
        "ok": result.ok,
        "events": [{"kind": e.kind, "t": e.t, "detail": e.detail} for e in result.events],
        "simulated_time": float(result.t[-1]),
        "wall_time": simulated_wall,
    }
    output_dir.mkdir(parents=True, exist_ok=True)
    result.save_npz(output_dir / "demo.npz")
    result.save_csv(output_dir / "demo.csv")
    plot_result(result, output_dir, pitch=robot.speed_names[robot.unactuated_speed], pitch_reference=pitch_reference)
    summary["wall_time_total"] = time.perf_counter() - started
    write_text(output_dir / "summary.json", json.dumps(summary, indent=2))
    summary["output_dir"] = str(output_dir)
    return summary


def _largest(values: np.ndarray) -> float:
    return float(np.abs(values).max()) if values.size else math.nan


def format_summary(summary: dict) -> str:
    """Human-readable lines of :func:`run_demo`'s summary."""
    s = summary
    lines = [
        f"Krang demo ({'short' if s['short'] else 'full'}, pose {s['pose']!r}), "
        f"equilibrium pitch {s['equilibrium_pitch']:.4f} rad",
        f"  largest pitch excursion from equilibrium: {s['largest_pitch_excursion']:.4f} rad "
        f"(after the push: {s['largest_pitch_excursion_after_push']:.4f} rad)",
        f"  push recovery (|pitch error| < {PITCH_TOLERANCE} rad for good): {s['push_recovery_time']:.3f} s",
        f"  final position error {s['final_position_error'] * 1000:.1f} mm, "
        f"heading error {math.degrees(s['final_heading_error']):.3f} deg",
        f"  energy balance |E - E0 - W| <= {s['energy_balance_error_max']:.3g} J "
        f"({s['energy_balance_error_relative']:.2g} of the largest work)",
        f"  worst friction ratio {s['worst_friction_ratio']:.3f}, smallest normal force "
        f"{s['smallest_normal_force']:.1f} N{' (LIFT-OFF)' if s['lift_off'] else ''}",
        (
            "  the rolling model held for the whole run"
            if s["ok"]
            else "  NOT OK, the rolling model stopped holding:\n"
            + "\n".join(f"    {e['kind']} at t = {e['t']:.4f} s: {e['detail']}" for e in s["events"])
        ),
        f"  {s['simulated_time']:.1f} s simulated in {s['wall_time']:.1f} s of wall time "
        f"({s['wall_time_total']:.1f} s with plots and files), written to {s['output_dir']}",
    ]
    return "\n".join(lines)
