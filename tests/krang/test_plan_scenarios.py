"""``krang-dyn plan``'s files: the plan against the plant, drawn and saved.

The CLI's short drive runs here on a shortened scenario (5 cm in 0.8 s, knots of 50 ms: seconds,
not the minutes of the real one). What the figures draw is read back from their ``Line2D``
objects and compared with the plan's arrays as the CLI saved them (``plan-knots.npz``) and with
the simulated run it saved (``plan.npz``, read by :func:`krang_dyn.load_result`); a figure drawn
from other torques is the negative control.
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("crocoddyl")

from krang import plan_scenarios  # noqa: E402
from krang.cli import main  # noqa: E402
from krang.wbc_scenarios import frame_position  # noqa: E402
from krang_dyn import load_result  # noqa: E402

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    """``krang-dyn plan --scenario drive --short`` on a drive shortened to 5 cm in 0.8 s; the outcome kept."""
    folder = tmp_path_factory.mktemp("plan")
    captured = {}
    drive = plan_scenarios.drive
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(plan_scenarios, "DRIVE_DISTANCE", 0.1)  # --short: half of it
        patch.setattr(plan_scenarios, "DRIVE_HORIZON", 0.8 / 0.75)  # --short: three quarters of it
        patch.setattr(plan_scenarios, "KNOT", 0.05)
        patch.setitem(plan_scenarios.RUNNERS, "drive", lambda short: captured.setdefault("outcome", drive(short)))
        printed = io.StringIO()
        with contextlib.redirect_stdout(printed):
            status = main(["plan", "--scenario", "drive", "--short", "--no-html", "--output", str(folder)])
    return folder / "drive", status, printed.getvalue(), captured["outcome"]


def _lines(fig):
    return {line.get_gid(): line for ax in fig.axes for line in ax.lines if line.get_gid()}


def _planned_mismatch(fig, knots) -> float:
    """Largest gap between the figure's planned torque steps and the saved plan's torques [N m]."""
    lines = _lines(fig)
    gaps = []
    for i, name in enumerate(knots["torque_names"]):
        line = lines[f"planned:{name}"]
        x, y = line.get_data()
        assert np.array_equal(x, knots["t"])
        gaps.append(np.abs(np.asarray(y)[:-1] - knots["tau"][:, i]).max())
    return max(gaps)


def test_the_cli_writes_the_plan_against_the_plant(cli_run):
    folder, status, printed, outcome = cli_run
    assert status == 0, printed
    for name in (*plan_scenarios.PLANNED_FILES, "plan.npz", "summary.json", "overview.png"):
        assert (folder / name).is_file(), name
        assert name in printed or name == "overview.png", name  # the CLI says what it wrote
    for name in plan_scenarios.PLANNED_FILES:
        if name.endswith(".png"):
            assert (folder / name).read_bytes()[:8] == PNG_MAGIC
            assert (folder / name).stat().st_size > 10_000  # drawn, not an empty canvas
    assert str(folder.parent) in printed


def test_the_saved_plan_is_the_plans_arrays(cli_run):
    folder, _, _, outcome = cli_run
    knots = np.load(folder / "plan-knots.npz")
    plan = outcome.plan
    for name in ("t", "q", "u", "tau", "gains"):
        assert np.array_equal(knots[name], getattr(plan, name)), name
    assert list(knots["torque_names"]) == list(plan.robot.torque_names)
    assert knots["tau"].shape == (16, plan.robot.n_torques)


def test_the_planned_curves_are_the_saved_plan_and_the_simulated_ones_the_saved_run(cli_run):
    folder, _, _, outcome = cli_run
    knots = np.load(folder / "plan-knots.npz")
    run = load_result(folder / "plan.npz")
    robot = outcome.plan.robot
    torques = plan_scenarios.torque_figure(outcome)
    assert _planned_mismatch(torques, knots) == 0.0
    lines = _lines(torques)
    applied_gaps = []
    for i, name in enumerate(run.torque_names):
        x, y = lines[f"applied:{name}"].get_data()
        assert np.array_equal(x, run.t) and np.array_equal(y, run.tau[:, i])
        steps = knots["tau"][np.minimum(np.searchsorted(knots["t"], run.t, side="right") - 1, len(knots["tau"]) - 1)]
        applied_gaps.append(np.abs(run.tau[:, i] - steps[:, i]).max())
    assert max(applied_gaps) > 1e-3  # the feedback acts: the applied curves are not the planned ones drawn twice

    trajectories = _lines(plan_scenarios.trajectory_figure(outcome))
    expected_names = {*robot.position_coordinates, robot.heading_coordinate, robot.pitch_coordinate}
    assert {gid.split(":", 1)[1] for gid in trajectories if gid.startswith("planned:")} == expected_names
    for name in expected_names:
        x, y = trajectories[f"planned:{name}"].get_data()
        assert np.array_equal(x, knots["t"])
        assert np.array_equal(y, [robot.coordinate(q, name) for q in knots["q"]])
        x, y = trajectories[f"simulated:{name}"].get_data()
        assert np.array_equal(x, run.t)
        assert np.allclose(y, run.coordinate(name), rtol=0, atol=1e-12)


def test_a_figure_of_other_torques_is_caught(cli_run):
    """Negative control: the comparison of the planned curves with the saved plan can fail."""
    folder, _, _, outcome = cli_run
    knots = np.load(folder / "plan-knots.npz")
    other = replace(outcome, plan=replace(outcome.plan, tau=outcome.plan.tau + 0.5))
    assert _planned_mismatch(plan_scenarios.torque_figure(other), knots) == pytest.approx(0.5)


def test_a_scenarios_measure_is_drawn_on_the_plan_and_the_plant(cli_run):
    """The reach's panel (the hand's position), drawn here on the drive: Pinocchio's kinematics of the saved knots."""
    folder, _, _, outcome = cli_run
    knots = np.load(folder / "plan-knots.npz")
    robot = outcome.plan.robot
    measure = plan_scenarios.Measure("hand [m]", ("x", "y", "z"), lambda q: frame_position(robot, q, "left_ee"))
    lines = _lines(plan_scenarios.trajectory_figure(replace(outcome, measure=measure)))
    hand = frame_position(robot, knots["q"], "left_ee")
    for i, axis in enumerate("xyz"):
        x, y = lines[f"planned:hand [m]:{axis}"].get_data()
        assert np.array_equal(x, knots["t"]) and np.array_equal(y, hand[:, i])
