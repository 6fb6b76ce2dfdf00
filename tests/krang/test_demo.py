"""The demo (short version): it balances, survives the push, and writes its files."""

from __future__ import annotations

import json

import pytest

from krang import demo
from krang.cli import main
from krang.demo import DEMO_POSES, run_demo
from krang_dyn.errors import InvalidInputError
from krang_dyn.sim.result import load_result


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    return run_demo(tmp_path_factory.mktemp("demo"), short=True, progress=False)


def test_push_is_absorbed_within_three_seconds(summary):
    assert summary["push_recovery_time"] <= 3.0
    assert summary["pitch_error_3s_after_push"] < 0.01


def test_physics_checks_of_the_run(summary):
    assert summary["ok"] and summary["events"] == []
    assert summary["energy_balance_error_relative"] < 1e-6
    assert summary["smallest_normal_force"] > 0 and not summary["lift_off"]
    assert summary["worst_friction_ratio"] < 0.8
    assert summary["final_heading_error"] == pytest.approx(0.0, abs=0.05)


def test_files_are_written(summary, tmp_path):
    from pathlib import Path

    folder = Path(summary["output_dir"])
    for name in ("demo.npz", "demo.csv", "summary.json", "pitch.png", "reactions.png", "energy.png"):
        assert (folder / name).stat().st_size > 0
    assert json.loads((folder / "summary.json").read_text())["short"] is True


@pytest.mark.parametrize("pose", [p for p in DEMO_POSES if p != "home"])  # home: the fixture above
def test_cli_demo_balances_at_every_offered_pose(tmp_path, capsys, pose):
    assert main(["demo", "--short", "--pose", pose, "--output", str(tmp_path / "cli")]) == 0
    assert "push recovery" in capsys.readouterr().out
    assert (tmp_path / "cli" / "demo.npz").exists()


def test_a_demo_that_falls_exits_non_zero_and_names_the_event(tmp_path, capsys, monkeypatch):
    """Why: `krang-dyn demo --short --pose zero` exited 0 after printing impossible figures."""
    monkeypatch.setattr(demo, "PUSH_FORCE", 3000.0)  # a shove no wheel can hold
    assert main(["demo", "--short", "--output", str(tmp_path / "shoved")]) == 1
    out = capsys.readouterr()
    assert "NOT OK" in out.out and "slip" in out.out and "not ok" in out.err
    saved = json.loads((tmp_path / "shoved" / "summary.json").read_text())
    assert saved["ok"] is False and saved["events"][0]["kind"] == "slip"
    assert load_result(tmp_path / "shoved" / "demo.npz").events[0].kind == "slip"  # nothing lost


def test_poses_not_offered_are_refused(tmp_path):
    with pytest.raises(InvalidInputError) as caught:
        run_demo(tmp_path, short=True, pose="cartwheel")
    assert caught.value.argument == "pose"
    with pytest.raises(SystemExit) as exit_:
        main(["demo", "--short", "--pose", "zero"])  # its spine sits on its joint limit
    assert exit_.value.code == 2


@pytest.mark.slow
@pytest.mark.parametrize("pose", DEMO_POSES)
def test_full_demo_at_every_offered_pose(tmp_path, pose):
    assert main(["demo", "--pose", pose, "--output", str(tmp_path / pose)]) == 0
