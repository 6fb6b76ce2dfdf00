"""The command line: every option checked by argparse (status 2 and a usage message), bounded
playback, named errors for bad result files, a live viewer that stays up until closed."""

from __future__ import annotations

import numpy as np
import pytest

import krang
from krang.cli import MAX_FRAMES, main
from krang_dyn.sim.simulate import simulate


def _exit_code(argv) -> int:
    with pytest.raises(SystemExit) as caught:
        main(argv)
    return caught.value.code


@pytest.mark.parametrize("argv", [
    ["view", "--fps", "0"], ["view", "--fps", "nan"], ["view", "--speed", "-1"], ["view", "--speed", "1e-6"],
    ["view", "--opacity", "2"], ["view", "--opacity", "0"], ["view", "--repeat", "0"], ["view", "--repeat", "2.5"],
    ["view", "--html", "/nonexistent-folder/out.html"], ["summary", "--pose", "cartwheel"],
    ["demo", "--pose", "arms_forward"], ["demo", "--output", __file__], ["frobnicate"],
])
def test_bad_options_exit_2_with_a_usage_message(argv, capsys):
    """Why: --fps 0, --speed -1, --opacity 2 gave tracebacks; --speed 1e-6 grew to 2.7 GB."""
    assert _exit_code(argv) == 2
    assert "usage:" in capsys.readouterr().err


@pytest.fixture(scope="module")
def result_file(robot, tmp_path_factory):
    result = simulate(robot, robot.configuration(krang.POSES["home"]), duration=0.02, progress=False)
    return result.save_npz(tmp_path_factory.mktemp("view") / "run.npz")


def test_playback_memory_is_bounded(result_file, capsys):
    # 0.02 s at 1/100 of real time and 120 fps: 240 frames, allowed; the bound is on the count
    assert 0.02 / 0.01 * 120 < MAX_FRAMES
    long = result_file.with_name("long.npz")
    data = dict(np.load(result_file))
    data["t"] = data["t"] * 1e5  # the same samples spread over 2000 s
    data["duration"] = data["duration"] * 1e5
    np.savez(long, **data)
    assert _exit_code(["view", str(long), "--speed", "0.01", "--html", str(long.with_suffix(".html"))]) == 2
    assert "frames" in capsys.readouterr().err


def test_bad_result_files_exit_2(tmp_path, result_file, capsys):
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(result_file.read_bytes()[:500])
    for path in (truncated, tmp_path / "absent.npz"):
        assert main(["view", str(path), "--html", str(tmp_path / "out.html")]) == 2
        assert "krang-dyn view:" in capsys.readouterr().err


class _FakeViewer:
    def __init__(self, *args, **kwargs):
        self.url, self.played = "http://127.0.0.1:7000/static/", 0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def display(self, q):
        pass

    def play(self, playback, speed, fps):
        self.played += 1


@pytest.mark.parametrize("once", [False, True])
def test_the_live_viewer_stays_up_until_closed(result_file, monkeypatch, once):
    """Why: the live viewer exited before anyone could open its URL."""
    import time

    from krang_dyn.viz import server
    monkeypatch.setattr(server, "Viewer", _FakeViewer)
    naps = []

    def sleep(seconds):
        naps.append(seconds)
        raise KeyboardInterrupt  # the user closes it

    monkeypatch.setattr(time, "sleep", sleep)
    assert main(["view", str(result_file)] + (["--once"] if once else [])) == 0
    assert bool(naps) is not once
