"""The whole-body scenarios: goal figures recomputed here from the simulated states with
Pinocchio's forward kinematics on the plant's model (not from the controller's report, nor
from the scenario module's own figures).  The short reach runs by default; the others are slow."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from krang import wbc_scenarios
from krang.cli import main


def _positions(robot, q_series, frame):
    model = robot.model
    data = model.createData()
    index = model.getFrameId(frame)
    out = []
    for q in q_series:
        pin.framesForwardKinematics(model, data, q)
        out.append(data.oMf[index].translation.copy())
    return np.array(out)


def _pitch(robot, result):
    return result.coordinate("q_imu")


def _no_lift_off(result):
    return result.normal.min() > 0


@pytest.fixture(scope="module")
def short_reach():
    return wbc_scenarios.reach(short=True, baseline=False)


def test_short_reach_meets_its_goals(short_reach):
    robot, result = short_reach.runs["wbc"]
    start = _positions(robot, result.q[:1], "left_ee")[0]
    target = start + np.array([0.35, 0.0, 0.25])
    error = np.linalg.norm(_positions(robot, result.q[-1:], "left_ee")[0] - target)
    assert error <= 0.01
    pitch = _pitch(robot, result)
    assert np.abs(pitch - pitch[0]).max() <= wbc_scenarios.PITCH_BOUND
    assert _no_lift_off(result)
    assert short_reach.passed and short_reach.figures["final_error"] == pytest.approx(error, abs=1e-9)


def test_doc_figures_replace_the_marked_section(short_reach, tmp_path):
    doc = tmp_path / "doc.md"
    doc.write_text(f"before\n{wbc_scenarios.DOC_START}\nold\n{wbc_scenarios.DOC_END}\nafter\n")
    wbc_scenarios.update_doc(doc, [short_reach])
    text = doc.read_text()
    assert "old" not in text and "before" in text and "after" in text and short_reach.verdict in text
    assert "](doc/reach.png)" in text and (tmp_path / "doc" / "reach.png").stat().st_size > 10_000


def test_overview_shows_the_hand_error_measured_on_the_plant(short_reach, tmp_path):
    """The overview's top panel is the hand's distance to its target, recomputed here by forward
    kinematics; a target 1 cm off (the control) gives a different curve."""
    robot, result = short_reach.runs["wbc"]
    label, measure, logarithmic = short_reach.tracked
    target = _positions(robot, result.q[:1], "left_ee")[0] + np.array([0.35, 0.0, 0.25])
    error = np.linalg.norm(_positions(robot, result.q, "left_ee") - target, axis=1)
    assert "left_ee" in label and logarithmic and short_reach.goal == 0.01
    np.testing.assert_allclose(measure(robot, result), error, atol=1e-12)
    shifted = np.linalg.norm(_positions(robot, result.q, "left_ee") - (target + [0.01, 0, 0]), axis=1)
    assert np.abs(measure(robot, result) - shifted).max() > 1e-3
    path = wbc_scenarios.plot_overview(short_reach, tmp_path / "overview.png")
    assert path.stat().st_size > 10_000


@pytest.mark.slow
def test_reach_lqr_pd_misses_the_world_target_and_outputs_are_written(tmp_path):
    """The comparison is not a foregone conclusion in the other direction: LQR+PD sent to the
    same joint pose leaves the hand where the base's lean puts it."""
    outcome = wbc_scenarios.reach(short=True)
    wbc_robot, wbc_result = outcome.runs["wbc"]
    start = _positions(wbc_robot, wbc_result.q[:1], "left_ee")[0]
    robot, result = outcome.runs["lqr_pd"]
    error = np.linalg.norm(_positions(robot, result.q[-1:], "left_ee")[0] - (start + [0.35, 0.0, 0.25]))
    assert error > 0.01
    paths = wbc_scenarios.write_outputs(outcome, tmp_path / "reach", html=True)
    assert all(path.stat().st_size > 0 for path in paths)
    assert (tmp_path / "reach" / "playback.html").stat().st_size > 10_000


@pytest.mark.slow
def test_reach_in_three_seconds():
    outcome = wbc_scenarios.reach(baseline=False)
    robot, result = outcome.runs["wbc"]
    target = _positions(robot, result.q[:1], "left_ee")[0] + np.array([0.35, 0.0, 0.25])
    assert result.t[-1] == pytest.approx(3.0)
    assert np.linalg.norm(_positions(robot, result.q[-1:], "left_ee")[0] - target) <= 0.01
    assert _no_lift_off(result) and outcome.passed


@pytest.mark.slow
def test_push_holds_thirty_newtons():
    outcome = wbc_scenarios.push(baseline=False)
    robot, result = outcome.runs["wbc"]
    # The wall's force recomputed from the hand's simulated position (spring, and damper from the
    # hand speed by finite differences): independent of the simulator's record.
    hand = _positions(robot, result.q, "right_ee")
    wall_x = hand[0, 0] + 0.02
    depth = np.maximum(hand[:, 0] - wall_x, 0.0)
    speed = np.gradient(hand[:, 0], result.t)
    force = np.where(depth > 0, np.maximum(5000.0 * depth + 100.0 * speed, 0.0), 0.0)
    tail = result.t >= result.t[-1] - 0.5
    assert np.abs(force[tail] - 30.0).mean() <= 1.0
    assert _no_lift_off(result) and abs(result.speed("q_imu")[-1]) < 0.05
    assert _pitch(robot, result)[-1] > _pitch(robot, result)[0]  # it leans into the wall


@pytest.mark.slow
def test_carry_balances_with_and_without_the_payload_in_the_model():
    outcome = wbc_scenarios.carry(baseline=False)
    for label in ("aware", "unaware"):
        plant, result = outcome.runs[label]
        assert sum(i.mass for i in plant.model.inertias) == pytest.approx(162.1576 + 5.0, abs=1e-3)
        assert _no_lift_off(result)
        assert np.abs(result.speed("q_imu")[-200:]).max() < 0.05
    assert outcome.passed
    assert outcome.figures["steady_pitch_offset"] != 0.0


@pytest.mark.slow
def test_drive_reach_keeps_the_hand_on_its_target():
    outcome = wbc_scenarios.drive_reach(baseline=False)
    robot, result = outcome.runs["wbc"]
    target = np.array([0.5, 0.30, 1.0])
    during = result.t >= 2.2
    error = np.linalg.norm(_positions(robot, result.q[during], "left_ee") - target, axis=1)
    assert error.max() <= 0.02
    assert result.coordinate("x0")[-1] - result.coordinate("x0")[0] >= 0.95
    assert _no_lift_off(result)


@pytest.mark.slow
def test_cli_exit_status(tmp_path, capsys):
    assert main(["wbc", "--scenario", "reach", "--short", "--output", str(tmp_path), "--no-html"]) == 0
    assert capsys.readouterr().out.startswith("reach: PASS")


# -- Upkie ---------------------------------------------------------------------------------------


def _root_heights(robot, q_series):
    model, data = robot.model, robot.model.createData()
    out = []
    for q in q_series:
        pin.framesForwardKinematics(model, data, q)
        out.append(data.oMf[model.getFrameId(model.names[1])].translation[2])
    return np.array(out)


def _axle_speed(robot, result, end, window=0.25):
    """The wheel centres' mean horizontal speed over [t_end - window, t_end], from positions alone."""
    model, data = robot.model, robot.model.createData()
    ends = []
    for t in (end - window, end):
        pin.forwardKinematics(model, data, result.q[np.argmin(np.abs(result.t - t))])
        ends.append(np.mean([data.oMi[j].translation[:2] for j in robot.wheel_joint_ids], axis=0))
    return float(np.linalg.norm(ends[1] - ends[0]) / window)


def _check_crouch_drive(outcome):
    from krang import upkie_scenarios

    robot, result = outcome.runs["wbc"]
    heights = _root_heights(robot, result.q)
    assert abs(heights[-1] - heights[0] + 0.05) <= 0.005
    assert _axle_speed(robot, result, result.t[-1]) == pytest.approx(0.3, abs=0.03)
    assert result.ok and result.t[-1] == pytest.approx(result.duration)
    pitch = result.coordinate("pitch")
    assert np.abs(pitch - pitch[0]).max() <= upkie_scenarios.PITCH_BOUND
    assert np.abs(result.speed("pitch")[result.t >= result.t[-1] - 0.2]).max() < upkie_scenarios.SETTLED_RATE
    assert np.abs(result.tau[:, list(robot.layout.wheel_torques)]).max() <= 1.7 + 1e-9
    assert np.abs(result.tau).max() <= 16.0 + 1e-9
    # The legs stay mirror-symmetric (with the posture left behind the crouch the knees drifted
    # apart e-fold every 0.3 s: 2.9e-4 rad at 2.5 s, 2.2e-2 rad at 4 s).
    for joint in ("hip", "knee"):
        assert np.abs(result.coordinate(f"left_{joint}") + result.coordinate(f"right_{joint}")).max() < 5e-5
    assert outcome.passed and outcome.figures["height_change"] == pytest.approx(heights[-1] - heights[0], abs=1e-12)
    # Negative control: the same measures just before the crouch starts fail both goals.
    before = upkie_scenarios.CROUCH_START - 0.05
    k = int(np.argmin(np.abs(result.t - before)))
    assert abs(heights[k] - heights[0] + 0.05) > 0.04
    assert abs(_axle_speed(robot, result, before, window=0.2) - 0.3) > 0.1


@pytest.fixture(scope="module")
def short_crouch_drive():
    from krang import upkie_scenarios
    from tests.third_party import upkie_urdf

    upkie_urdf()  # skips where upkie_description is missing
    return upkie_scenarios.crouch_drive(short=True, baseline=False)


def test_short_crouch_drive_meets_its_goals(short_crouch_drive):
    """Upkie balances, drives at 0.3 m/s and crouches by 5 cm on the way (2.5 s): judged from the
    simulated states (Pinocchio's forward kinematics on the plant: the root link's height, the wheel
    centres' speed from their positions)."""
    _check_crouch_drive(short_crouch_drive)


@pytest.mark.slow
def test_crouch_drive():
    from krang import upkie_scenarios

    outcome = upkie_scenarios.crouch_drive(baseline=False)
    assert outcome.runs["wbc"][1].t[-1] == pytest.approx(4.0)
    _check_crouch_drive(outcome)


def test_cli_upkie_scenarios_and_a_missing_package(monkeypatch, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_status:  # a usage error: another robot's scenario
        main(["wbc", "--robot", "upkie", "--scenario", "reach", "--output", str(tmp_path)])
    assert exit_status.value.code == 2
    err = capsys.readouterr().err
    assert "usage:" in err and "crouch-drive" in err
    monkeypatch.setitem(__import__("sys").modules, "upkie_description", None)  # as if not installed
    assert main(["wbc", "--robot", "upkie", "--scenario", "crouch-drive", "--output", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "upkie_description" in err and "robots" in err


def test_every_scenario_shows_a_bar_its_verdicts_and_where_the_files_went(short_reach, tmp_path, capsys, monkeypatch):
    """The command's own part of ``wbc --scenario all`` (each scenario is the short reach here; the
    scenarios themselves are the slow tests above)."""
    monkeypatch.setattr(wbc_scenarios, "RUNNERS", {name: lambda short: short_reach for name in wbc_scenarios.SCENARIOS})
    written = []

    def write(outcome, folder, html=True):
        folder.mkdir(parents=True)
        written.append(folder)

    monkeypatch.setattr(wbc_scenarios, "write_outputs", write)
    assert main(["wbc", "--scenario", "all", "--short", "--output", str(tmp_path), "--no-html"]) == 0
    out, err = capsys.readouterr()
    n = len(wbc_scenarios.SCENARIOS)
    assert f"/{n} [" in err and all(f"scenario/s, {name}]" in err for name in wbc_scenarios.SCENARIOS)
    lines = out.strip().splitlines()
    assert lines[:n] == [short_reach.verdict] * n
    assert str(tmp_path) in lines[-1] and all(f"{name}/" in lines[-1] for name in wbc_scenarios.SCENARIOS)
    assert written == [tmp_path / name for name in wbc_scenarios.SCENARIOS]
    main(["wbc", "--scenario", "reach", "--short", "--output", str(tmp_path / "one"), "--no-html"])
    out, err = capsys.readouterr()
    assert "/1" not in err and str(tmp_path / "one" / "reach") in out  # no bar for one scenario


@pytest.mark.slow
def test_a_posture_that_stays_behind_the_crouch_lets_the_legs_drift_apart(monkeypatch):
    """Negative control of the symmetry bound: with the posture left where it was while the root
    crouches, the same short run ends with the knees further apart than the bound allows."""
    from krang import upkie_scenarios
    from krang_dyn.control.wbc.tasks import PostureTask

    monkeypatch.setattr(PostureTask, "move_to", lambda self, target, duration: None)
    robot, result = upkie_scenarios.crouch_drive(short=True, baseline=False).runs["wbc"]
    assert np.abs(result.coordinate("left_knee") + result.coordinate("right_knee")).max() > 5e-5


def test_overview_marks_each_run_s_events(short_reach):
    """An event of a run is a dotted line at its time on every panel, labelled with its kind;
    the same outcome without it (the control) has none."""
    import dataclasses

    import matplotlib.pyplot as plt

    from krang_dyn.sim.events import Event

    robot, result = short_reach.runs["wbc"]

    def marks(outcome):
        fig = wbc_scenarios.overview_figure(outcome)
        lines = [line.get_xdata()[0] for ax in fig.axes for line in ax.get_lines() if line.get_linestyle() == ":"]
        texts = [text.get_text() for ax in fig.axes for text in ax.texts]
        plt.close(fig)
        return lines, texts

    event = Event("slip", 0.75, "a slip, for the plot", "left")
    with_event = dataclasses.replace(short_reach, runs={"wbc": (robot, dataclasses.replace(result, events=[event]))})
    lines, texts = marks(with_event)
    assert lines == [0.75, 0.75] and texts == ["slip"]
    assert marks(short_reach) == ([], [])
