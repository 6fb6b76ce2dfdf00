"""Krang's whole-body control scenarios (``krang-dyn wbc --scenario ...``), each next to today's LQR+PD.

Every scenario simulates Krang (RK4 at 1 kHz, controller at 1 kHz) under
:class:`krang_dyn.WholeBodyController` and, on the same disturbance,
under :class:`krang_dyn.BalanceController` (LQR on the wheel
states, PD on the joints, the joints sent to the pose the whole-body run ended
in).  Goal figures are measured on the simulated state with Pinocchio's
forward kinematics on the plant's model (:func:`frame_position`), never taken
from the controller.

* ``reach``: the left hand to 0.35 m forward and 0.25 m up from its home
  position; goal: error <= 1 cm at 3 s, pitch excursion <= 0.35 rad, no lift-off.
* ``push``: the right arm forward, a wall 2 cm ahead of the hand; the hand
  pushes 30 N on it; goal: mean force error over the last 0.5 s <= 1 N, balanced.
* ``carry``: a 5 kg payload in the left hand, which reaches forward; once with
  the payload in the controller's model, once without; goal: balanced in both;
  the steady pitch offset between the two is reported.
* ``drive-reach``: the left hand goes to a world-fixed target, then the base
  drives 1 m forward; goal: hand within 2 cm of the target during the drive,
  base at >= 0.95 m.

"Balanced": no lift-off, pitch rate below 0.05 rad/s over the last 0.2 s.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

import krang
from krang_dyn import BalanceController, Reference, SimulationResult, Wall, WheeledRobot, WholeBodyController, simulate
from krang_dyn.files import write_text

SCENARIOS = ("reach", "push", "carry", "drive-reach")
DT = 1e-3
PITCH_BOUND = 0.35
"""Largest pitch excursion from the start a reach may cause [rad]."""
SETTLED_RATE = 0.05
"""Pitch rate [rad/s] below which (over the last 0.2 s) a run counts as balanced."""
PUSH_FORCE = 30.0
PAYLOAD_MASS = 5.0
RIGHT_ARM_FORWARD = {"q_1r": 0.0, "q_2r": 1.5708}
DOC_START, DOC_END = "<!-- figures:start -->", "<!-- figures:end -->"


@dataclass
class Outcome:
    """One scenario's run: its goal figures, whether they were met, the LQR+PD figures.

    Attributes:
        name: scenario name.  passed: every goal met.  verdict: one line.
        figures: whole-body controller figures (SI units, radians).
        baseline: LQR+PD figures on the same disturbance.
        runs: ``{label: (plant robot, result)}`` of every simulation, for plots and playback.
        tracked: what the scenario is about, over time, for the overview plot: ``(label,
            measure, logarithmic)``, ``measure(robot, result)`` of shape ``(N,)`` (the hand's
            distance to its target in metres, drawn on a logarithmic axis, or the force on the
            wall in newtons), or None.
        goal: the measure's goal or set point (drawn as a line), or None.
    """

    name: str
    passed: bool
    verdict: str
    figures: dict[str, float]
    baseline: dict[str, float]
    runs: dict[str, tuple[WheeledRobot, SimulationResult]] = field(default_factory=dict, repr=False)
    tracked: tuple[str, Callable[[WheeledRobot, SimulationResult], np.ndarray], bool] | None = field(
        default=None, repr=False
    )
    goal: float | None = None


def frame_position(robot: WheeledRobot, q: np.ndarray, frame: str) -> np.ndarray:
    """World position [m] of ``frame`` at each row of ``q`` (shape ``(N, nq)``), shape ``(N, 3)``.

    By Pinocchio's forward kinematics on a fresh ``Data`` (independent of any controller).
    """
    model = robot.model
    data = model.createData()
    index = model.getFrameId(frame)
    out = np.empty((len(q), 3))
    for i, qi in enumerate(q):
        pin.framesForwardKinematics(model, data, qi)
        out[i] = data.oMf[index].translation
    return out


def _joint_pose(robot: WheeledRobot, q: np.ndarray) -> dict[str, float]:
    """Coordinates of the actuated tree joints at ``q`` (the pitch left out)."""
    c = robot.coordinates(q)
    pitch = robot.speed_names[robot.unactuated_speed]
    return {name: c[name] for name in robot.speed_names[2:] if name != pitch}


def blend(start: dict[str, float], end: dict[str, float], t0: float, duration: float) -> Callable[[float], dict]:
    """Joint coordinates along a minimum-jerk blend from ``start`` to ``end`` over ``[t0, t0 + duration]`` [s]."""

    def pose(t: float) -> dict[str, float]:
        s = min(max((t - t0) / duration, 0.0), 1.0)
        s = s**3 * (10 - 15 * s + 6 * s**2)
        return {k: (1 - s) * start.get(k, 0.0) + s * end[k] for k in end}

    return pose


def _hand_error(
    frame: str, target: np.ndarray
) -> tuple[str, Callable[[WheeledRobot, SimulationResult], np.ndarray], bool]:
    """The overview's measure: the distance [m] of ``frame`` from the world point ``target`` (3,), on a log axis."""

    def measure(robot: WheeledRobot, result: SimulationResult) -> np.ndarray:
        return np.linalg.norm(frame_position(robot, result.q, frame) - target, axis=1)

    return f"{frame} error to its target [m]", measure, True


def _balanced(result: SimulationResult) -> tuple[bool, float]:
    tail = result.t >= result.t[-1] - 0.2
    rate = float(np.abs(result.speed("q_imu")[tail]).max())
    return bool(rate < SETTLED_RATE and result.normal.min() > 0), rate


def _run(robot, q0, duration, controller, environment=()) -> SimulationResult:
    return simulate(
        robot,
        q0,
        duration=duration,
        dt=DT,
        controller=controller,
        control_period=DT,
        environment=environment,
        progress=False,
    )


# -- the scenarios ---------------------------------------------------------------------------


def reach(short: bool = False, baseline: bool = True) -> Outcome:
    """The ``reach`` scenario: the left hand 0.35 m forward and 0.25 m up from home.

    Figures: ``final_error`` [m] of the hand, ``pitch_excursion`` [rad] from the start,
    ``min_normal`` [N] (the smallest wheel normal force), ``duration`` [s].

    Args:
        short: a shorter run (for tests and the documentation build).
        baseline: also run the LQR+PD baseline on the same disturbance (else its figures are NaN).
    """
    robot = krang.load()
    home = krang.POSES["home"]
    wbc = WholeBodyController(robot, posture=home, period=DT)
    q0 = wbc.start_configuration
    target = frame_position(robot, q0[None], "left_ee")[0] + np.array([0.35, 0.0, 0.25])
    move, duration = (1.2, 1.8) if short else (2.0, 3.0)
    wbc.reach("left_ee", target, duration=move)
    result = _run(robot, q0, duration, wbc)
    error = np.linalg.norm(frame_position(robot, result.q, "left_ee") - target, axis=1)
    pitch = result.coordinate("q_imu")
    figures = {
        "final_error": float(error[-1]),
        "pitch_excursion": float(np.abs(pitch - pitch[0]).max()),
        "min_normal": float(result.normal.min()),
        "duration": duration,
    }

    runs = {"wbc": (robot, result)}
    lqr_figures = {"final_error": math.nan, "pitch_excursion": math.nan, "min_normal": math.nan}
    if baseline:
        pose = blend(home, _joint_pose(robot, result.q[-1]), 0.0, move)
        lqr = BalanceController(robot, home, reference=lambda t: Reference(pose=pose(t)))
        base = _run(robot, q0, duration, lqr)
        runs["lqr_pd"] = (robot, base)
        base_error = np.linalg.norm(frame_position(robot, base.q, "left_ee") - target, axis=1)
        base_pitch = base.coordinate("q_imu")
        lqr_figures = {
            "final_error": float(base_error[-1]),
            "pitch_excursion": float(np.abs(base_pitch - base_pitch[0]).max()),
            "min_normal": float(base.normal.min()),
        }
    passed = figures["final_error"] <= 0.01 and figures["pitch_excursion"] <= PITCH_BOUND and figures["min_normal"] > 0
    verdict = (
        f"reach: {'PASS' if passed else 'FAIL'}: hand error {1e3 * figures['final_error']:.1f} mm at "
        f"{duration:g} s (goal <= 10 mm), pitch excursion {figures['pitch_excursion']:.3f} rad, "
        f"smallest normal force {figures['min_normal']:.0f} N; LQR+PD to the same joint pose: "
        f"{1e3 * lqr_figures['final_error']:.1f} mm"
    )
    return Outcome("reach", passed, verdict, figures, lqr_figures, runs, _hand_error("left_ee", target), 0.01)


def push(short: bool = False, baseline: bool = True) -> Outcome:
    """The ``push`` scenario: the right hand pushes :data:`PUSH_FORCE` [N] on a wall ahead of it.

    Figures: ``steady_force_error`` (mean over the last 0.5 s) and ``peak_force`` [N],
    ``start_pitch``, ``final_pitch`` [rad], ``final_pitch_rate`` [rad/s], ``min_normal`` [N],
    ``duration`` [s].

    Args:
        short: a shorter run (for tests and the documentation build).
        baseline: also run the LQR+PD baseline on the same disturbance (else its figures are NaN).
    """
    robot = krang.load()
    posture = {**krang.POSES["home"], **RIGHT_ARM_FORWARD}
    probe = WholeBodyController(robot, posture=posture, period=DT)
    q0 = probe.start_configuration
    hand = frame_position(robot, q0[None], "right_ee")[0]
    wall = Wall(
        hand + np.array([0.02, 0.0, 0.0]), [-1.0, 0.0, 0.0], stiffness=5000.0, damping=100.0, frames=["right_ee"]
    )
    duration = 2.5 if short else 4.0
    wbc = WholeBodyController(robot, posture=posture, period=DT, sensors=[wall])
    wbc.push("right_ee", [PUSH_FORCE, 0.0, 0.0])
    result = _run(robot, q0, duration, wbc, [wall])
    applied = _applied_force(result, wall)
    tail = result.t >= duration - 0.5
    balanced, rate = _balanced(result)
    figures = {
        "steady_force_error": float(np.abs(PUSH_FORCE - applied[tail]).mean()),
        "peak_force": float(applied.max()),
        "final_pitch": float(result.coordinate("q_imu")[-1]),
        "start_pitch": float(result.coordinate("q_imu")[0]),
        "min_normal": float(result.normal.min()),
        "final_pitch_rate": rate,
        "duration": duration,
    }

    runs = {"wbc": (robot, result)}
    lqr_figures = {"steady_force_error": math.nan, "peak_force": math.nan, "min_normal": math.nan}
    if baseline:
        pose = blend(posture, _joint_pose(robot, result.q[-1]), 0.0, 1.0)
        lqr = BalanceController(robot, posture, reference=lambda t: Reference(pose=pose(t)))
        base = _run(robot, q0, duration, lqr, [wall])
        runs["lqr_pd"] = (robot, base)
        base_applied = _applied_force(base, wall)
        lqr_figures = {
            "steady_force_error": float(np.abs(PUSH_FORCE - base_applied[tail]).mean()),
            "peak_force": float(base_applied.max()),
            "min_normal": float(base.normal.min()),
        }
    passed = figures["steady_force_error"] <= 1.0 and balanced
    verdict = (
        f"push: {'PASS' if passed else 'FAIL'}: steady force error {figures['steady_force_error']:.2f} N "
        f"of {PUSH_FORCE:g} N (goal <= 1 N), pitch {figures['start_pitch']:.3f} -> "
        f"{figures['final_pitch']:.3f} rad (leaning into the wall), balanced: {balanced}; "
        f"LQR+PD to the same joint pose: {lqr_figures['steady_force_error']:.1f} N error"
    )
    tracked = ("force on the wall [N]", lambda robot, result: _applied_force(result, wall), False)
    return Outcome("push", passed, verdict, figures, lqr_figures, runs, tracked, PUSH_FORCE)


def _applied_force(result: SimulationResult, wall: Wall) -> np.ndarray:
    """Force the hand applies on the wall along its inward normal [N], shape ``(N,)``."""
    wrench = result.environment_wrenches.get("right_ee", np.zeros((len(result.t), 6)))
    return wrench[:, :3] @ wall.normal  # the wall pushes back along its normal with the same magnitude


def carry(short: bool = False, baseline: bool = True) -> Outcome:
    """The ``carry`` scenario: :data:`PAYLOAD_MASS` [kg] in the left hand, known and unknown to the controller.

    Figures, for each of ``aware`` and ``unaware`` (``<label>_...``): ``balanced`` (1.0 or 0.0),
    ``steady_pitch`` [rad], ``drift`` [m] along x, ``min_normal`` [N], ``hand_error`` [m]; then
    ``steady_pitch_offset`` (unaware - aware) [rad] and ``duration`` [s].

    Args:
        short: a shorter run (for tests and the documentation build).
        baseline: also run the LQR+PD baseline on the same disturbance (else its figures are NaN).
    """
    nominal = krang.load()
    plant = nominal.with_payload("left_ee", PAYLOAD_MASS)
    home = krang.POSES["home"]
    duration, move = (2.5, 1.2) if short else (4.0, 2.0)
    figures: dict[str, float] = {}
    runs = {}
    q0 = WholeBodyController(plant, posture=home, period=DT).start_configuration  # both start balanced with the load
    target = frame_position(plant, q0[None], "left_ee")[0] + np.array([0.30, 0.0, 0.20])
    final_pose: dict[str, float] = {}
    for label, model in (("aware", plant), ("unaware", nominal)):
        wbc = WholeBodyController(model, posture=home, period=DT)
        wbc.reach("left_ee", target, duration=move)
        result = _run(plant, q0, duration, wbc)
        runs[label] = (plant, result)
        balanced, _ = _balanced(result)
        tail = result.t >= duration - 0.5
        figures[f"{label}_balanced"] = float(balanced)
        figures[f"{label}_steady_pitch"] = float(result.coordinate("q_imu")[tail].mean())
        figures[f"{label}_drift"] = float(result.coordinate("x0")[-1] - q0[0])
        figures[f"{label}_min_normal"] = float(result.normal.min())
        figures[f"{label}_hand_error"] = float(
            np.linalg.norm(frame_position(plant, result.q[-1:], "left_ee")[0] - target)
        )
        final_pose = final_pose or _joint_pose(plant, result.q[-1])
    figures["steady_pitch_offset"] = figures["unaware_steady_pitch"] - figures["aware_steady_pitch"]
    figures["duration"] = duration

    lqr_figures: dict[str, float] = {}
    pose = blend(home, final_pose, 0.0, move)
    for label, model in (("aware", plant), ("unaware", nominal)) if baseline else ():
        lqr = BalanceController(model, home, reference=lambda t: Reference(pose=pose(t)))
        base = _run(plant, q0, duration, lqr)
        runs[f"lqr_pd_{label}"] = (plant, base)
        tail = base.t >= duration - 0.5
        lqr_figures[f"{label}_balanced"] = float(_balanced(base)[0])
        lqr_figures[f"{label}_steady_pitch"] = float(base.coordinate("q_imu")[tail].mean())
        lqr_figures[f"{label}_drift"] = float(base.coordinate("x0")[-1] - q0[0])
        lqr_figures[f"{label}_hand_error"] = float(
            np.linalg.norm(frame_position(plant, base.q[-1:], "left_ee")[0] - target)
        )
    lqr_figures["steady_pitch_offset"] = lqr_figures.get("unaware_steady_pitch", math.nan) - lqr_figures.get(
        "aware_steady_pitch", math.nan
    )
    passed = bool(figures["aware_balanced"] and figures["unaware_balanced"])
    verdict = (
        f"carry: {'PASS' if passed else 'FAIL'}: {PAYLOAD_MASS:g} kg in the left hand, balanced when "
        f"known: {bool(figures['aware_balanced'])}, unknown: {bool(figures['unaware_balanced'])}; "
        f"steady pitch offset (unknown - known) {figures['steady_pitch_offset']:+.4f} rad, drift "
        f"{figures['unaware_drift']:+.3f} m vs {figures['aware_drift']:+.3f} m; hand error "
        f"{1e3 * figures['unaware_hand_error']:.1f} / {1e3 * figures['aware_hand_error']:.1f} mm; "
        f"LQR+PD offset {lqr_figures['steady_pitch_offset']:+.4f} rad"
    )
    return Outcome("carry", passed, verdict, figures, lqr_figures, runs, _hand_error("left_ee", target))


def drive_reach(short: bool = False, baseline: bool = True) -> Outcome:
    """The ``drive-reach`` scenario: the left hand to a world-fixed target, then the base drives forward.

    Figures: ``max_error_while_driving`` [m] of the hand, ``travel`` and ``distance`` [m] of the
    base, ``min_normal`` [N], ``joint_limit_events`` (a count), ``duration`` [s].

    Args:
        short: a shorter run (for tests and the documentation build).
        baseline: also run the LQR+PD baseline on the same disturbance (else its figures are NaN).
    """
    robot = krang.load()
    home = krang.POSES["home"]
    target = np.array([0.5, 0.30, 1.0])
    distance, speed = (0.4, 0.4) if short else (1.0, 0.4)
    reach_time, drive_start = 2.0, 2.2
    duration = drive_start + distance / speed + 2.5
    wbc = WholeBodyController(robot, posture=home, period=DT)
    q0 = wbc.start_configuration
    wbc.reach("left_ee", target, duration=reach_time)
    # The commanded speed ramps up and down at drive_acceleration: stop early by half the ramp distance.
    stop_at = distance - 0.5 * speed**2 / wbc.drive_acceleration
    phase = {"driving": False, "done": False}

    def controller(t: float, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        if not phase["driving"] and t >= drive_start:
            wbc.drive(speed, 0.0)
            phase["driving"] = True
        elif phase["driving"] and not phase["done"] and wbc.base_target[0] - q0[0] >= stop_at:
            wbc.drive(0.0, 0.0)
            phase["done"] = True
        return wbc(t, q, u)

    result = _run(robot, q0, duration, controller)
    during = result.t >= drive_start
    error = np.linalg.norm(frame_position(robot, result.q, "left_ee") - target, axis=1)
    figures = {
        "max_error_while_driving": float(error[during].max()),
        "travel": float(result.coordinate("x0")[-1] - q0[0]),
        "min_normal": float(result.normal.min()),
        "joint_limit_events": float(len(result.events)),
        "duration": duration,
        "distance": distance,
    }

    runs = {"wbc": (robot, result)}
    lqr_figures = {"max_error_while_driving": math.nan, "travel": math.nan, "min_normal": math.nan}
    if baseline:
        hold = _joint_pose(robot, result.q[round(drive_start / DT)])
        arm = blend(home, hold, 0.0, reach_time)

        def reference(t: float) -> Reference:
            s = min(max((t - drive_start) / (distance / speed), 0.0), 1.0)
            s = s**3 * (10 - 15 * s + 6 * s**2)
            return Reference(position=(q0[0] + distance * s, q0[1]), pose=arm(t))

        base = _run(robot, q0, duration, BalanceController(robot, home, reference=reference))
        runs["lqr_pd"] = (robot, base)
        base_error = np.linalg.norm(frame_position(robot, base.q, "left_ee") - target, axis=1)
        lqr_figures = {
            "max_error_while_driving": float(base_error[during].max()),
            "travel": float(base.coordinate("x0")[-1] - q0[0]),
            "min_normal": float(base.normal.min()),
        }
    passed = (
        figures["max_error_while_driving"] <= 0.02
        and figures["travel"] >= 0.95 * distance
        and figures["min_normal"] > 0
    )
    verdict = (
        f"drive-reach: {'PASS' if passed else 'FAIL'}: base travelled {figures['travel']:.3f} m of "
        f"{distance:g} m, hand within {1e3 * figures['max_error_while_driving']:.1f} mm of its world-fixed "
        f"target while driving (goal <= 20 mm), {len(result.events)} joint-limit events; LQR+PD with the "
        f"arm held: {1e3 * lqr_figures['max_error_while_driving']:.0f} mm"
    )
    return Outcome("drive-reach", passed, verdict, figures, lqr_figures, runs, _hand_error("left_ee", target), 0.02)


RUNNERS: dict[str, Callable[..., Outcome]] = {"reach": reach, "push": push, "carry": carry, "drive-reach": drive_reach}


# -- files ---------------------------------------------------------------------------------------


def write_outputs(outcome: Outcome, output_dir: str | Path, html: bool = True) -> list[Path]:
    """Write the outcome's files into ``output_dir``.

    ``overview.png`` (:func:`plot_overview`), plots of every run, ``<label>.npz``,
    ``summary.json`` and (``html``) a playback of the whole-body run.
    """
    from krang_dyn import plot_result

    folder = Path(output_dir)
    folder.mkdir(parents=True, exist_ok=True)
    paths = [plot_overview(outcome, folder / "overview.png")]
    for label, (_, result) in outcome.runs.items():
        paths.append(result.save_npz(folder / f"{label}.npz"))
        paths += plot_result(result, folder / label)
    summary = {
        "scenario": outcome.name,
        "passed": outcome.passed,
        "verdict": outcome.verdict,
        "figures": outcome.figures,
        "lqr_pd": outcome.baseline,
    }
    write_text(folder / "summary.json", json.dumps(summary, indent=2))
    paths.append(folder / "summary.json")
    if html:
        from krang_dyn import export_html, make_playback

        label = next(iter(outcome.runs))
        robot, result = outcome.runs[label]
        stride = max(1, round(0.02 / float(result.t[1] - result.t[0])))  # 50 frames per simulated second
        wrenches = np.zeros((len(result.t), 2, 6))
        for i, side in enumerate(("left", "right")):
            frame = robot.end_effector_frames.get(side)
            if frame in result.environment_wrenches:
                wrenches[:, i] = result.environment_wrenches[frame]
        playback = make_playback(
            result.t[::stride], result.q[::stride], ee_wrenches=wrenches[::stride], nq=robot.model.nq
        )
        paths.append(export_html(robot, robot.urdf_path, folder / "playback.html", playback))
    return paths


def overview_figure(outcome: Outcome) -> Any:
    """The matplotlib figure of what the scenario is about, every run beside the others.

    Top (when the outcome tracks something): its measure over time with the goal as a dashed
    line; below: the passive pitch [rad]. Each run's events are marked where they happened
    (a dotted line in the run's colour on every panel, labelled with the event's kind).
    """
    import matplotlib

    matplotlib.use("Agg")  # files only
    import matplotlib.pyplot as plt

    rows = 2 if outcome.tracked is not None else 1
    fig, axes = plt.subplots(rows, 1, figsize=(8, 2.6 * rows + 0.6), sharex=True, squeeze=False)
    axes = axes[:, 0]
    for index, (label, (robot, result)) in enumerate(outcome.runs.items()):
        color = f"C{index}"
        if outcome.tracked is not None:
            axes[0].plot(result.t, outcome.tracked[1](robot, result), color=color, label=label)
        axes[-1].plot(result.t, result.coordinate(robot.pitch_coordinate), color=color, label=label)
        for event in result.events:
            for ax in axes:
                ax.axvline(event.t, color=color, ls=":", lw=1)
            axes[-1].annotate(
                event.kind, (event.t, 1.0), xycoords=("data", "axes fraction"), rotation=90, va="top", fontsize=7
            )
    if outcome.tracked is not None:
        axes[0].set_ylabel(outcome.tracked[0])
        if outcome.tracked[2]:
            axes[0].set_yscale("log")
        if outcome.goal is not None:
            axes[0].axhline(outcome.goal, color="gray", ls="--", lw=1, label="goal")
        axes[0].legend(fontsize=8)
    axes[-1].set_ylabel("pitch [rad]")
    axes[-1].set_xlabel("t [s]")
    if outcome.tracked is None:
        axes[-1].legend(fontsize=8)
    axes[0].set_title(outcome.name)
    fig.tight_layout()
    return fig


def plot_overview(outcome: Outcome, path: str | Path) -> Path:
    """Write :func:`overview_figure` of ``outcome`` to ``path`` (PNG); returns ``path``."""
    import matplotlib.pyplot as plt

    from krang_dyn.files import atomic_write

    fig = overview_figure(outcome)
    path = Path(path)
    with atomic_write(path) as stream:
        fig.savefig(stream, dpi=100, format="png")
    plt.close(fig)
    return path


def markdown_figures(outcomes: list[Outcome], images: str | None = None) -> str:
    """The generated part of ``docs/whole-body-control.md``: each scenario's figures next to LQR+PD.

    ``images``: the folder, relative to the page, of each scenario's ``<name>.png`` overview
    (:func:`plot_overview`), shown under its verdict; None for none.
    """
    lines = []
    for outcome in outcomes:
        lines += [f"### {outcome.name}", "", f"Verdict: `{outcome.verdict}`", ""]
        if images is not None:
            lines += [f"![{outcome.name}: what it tracked and the pitch, every run]({images}/{outcome.name}.png)", ""]
        lines += ["| figure | whole-body QP | LQR+PD |", "|---|---|---|"]
        for key, value in outcome.figures.items():
            other = outcome.baseline.get(key)
            lines.append(f"| {key} | {_number(value)} | {'' if other is None else _number(other)} |")
        lines.append("")
    return "\n".join(lines)


def _number(value: float) -> str:
    return f"{value:.4g}" if math.isfinite(value) else str(value)


def update_doc(path: str | Path, outcomes: list[Outcome], markers: tuple[str, str] = (DOC_START, DOC_END)) -> Path:
    """Replace the text between the ``markers`` of ``path`` with :func:`markdown_figures`.

    Each scenario's overview goes to ``<page's folder>/<page's name>/<scenario>.png``
    (``docs/whole-body-control/reach.png``).
    """
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    start, end = text.index(markers[0]) + len(markers[0]), text.index(markers[1])
    images = path.with_suffix("")
    images.mkdir(exist_ok=True)
    for outcome in outcomes:
        plot_overview(outcome, images / f"{outcome.name}.png")
    write_text(path, text[:start] + "\n" + markdown_figures(outcomes, images.name) + "\n" + text[end:])
    return path
