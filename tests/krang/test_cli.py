"""The command line: every option checked by argparse (status 2 and a usage message), bounded
playback, named errors for bad result files, a live viewer that stays up until closed."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import krang
from krang.cli import MAX_FRAMES, main
from krang_dyn.errors import InvalidInputError, NoEquilibriumError
from krang_dyn.sim.simulate import simulate


def _exit_code(argv) -> int:
    with pytest.raises(SystemExit) as caught:
        main(argv)
    return caught.value.code


@pytest.mark.parametrize(
    "argv",
    [
        ["view", "--fps", "0"],
        ["view", "--fps", "nan"],
        ["view", "--speed", "-1"],
        ["view", "--speed", "1e-6"],
        ["view", "--opacity", "2"],
        ["view", "--opacity", "0"],
        ["view", "--repeat", "0"],
        ["view", "--repeat", "2.5"],
        ["view", "--html", "/nonexistent-folder/out.html"],
        ["summary", "--pose", "cartwheel"],
        ["demo", "--pose", "arms_forward"],
        ["demo", "--output", __file__],
        ["frobnicate"],
    ],
)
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


# -- every misuse through the real entry point: status 2, a one-line reason, no traceback --------------------

ROOT = Path(__file__).resolve().parents[2]


def _free_port() -> int:
    """A port nothing listens on (bound and released)."""
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def run_cli(argv, preexec_fn=None) -> subprocess.CompletedProcess:
    """``krang-dyn argv`` in a child process (a deadline, so that nothing can hang the suite)."""
    return subprocess.run(
        [sys.executable, "-m", "krang.cli", *argv],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        preexec_fn=preexec_fn,
    )


@pytest.fixture(scope="module")
def misuse_files(result_file, tmp_path_factory):
    folder = tmp_path_factory.mktemp("misuse")
    a_file = folder / "a-file"
    a_file.write_text("not a folder")
    unnormalized = folder / "unnormalized.npz"
    data = dict(np.load(result_file))
    data["q"] = data["q"].copy()
    data["q"][:, 2:4] *= 2.0  # (cos psi, sin psi) of norm 2
    np.savez(unnormalized, **data)
    loop = folder / "loop.urdf"
    loop.write_text(
        krang.URDF_PATH.read_text().replace(
            "</robot>", '<joint name="loop" type="fixed"><parent link="torso"/><child link="torso"/></joint></robot>'
        )
    )
    return {
        "FILE": str(a_file),
        "UNNORMALIZED": str(unnormalized),
        "LOOP": str(loop),
        "RESULT": str(result_file),
        "FOLDER": str(folder),
        "OUT": str(folder / "out.html"),
        "FREE": f"tcp://127.0.0.1:{_free_port()}",
    }


# name -> (argv, run in a child process): the child processes cover each kind of check once (each
# argparse type, the checks while running); the others run in this process through main().
MISUSES = {
    "sweep --runs 0": (["sweep", "push-recovery", "--runs", "0"], True),
    "sweep --runs 2.5": (["sweep", "push-recovery", "--runs", "2.5"], False),
    "sweep --workers 0": (["sweep", "push-recovery", "--workers", "0"], False),
    "sweep --seed -1": (["sweep", "push-recovery", "--seed", "-1"], False),
    "sweep --duration -1": (["sweep", "push-recovery", "--duration", "-1"], True),
    "sweep --duration inf": (["sweep", "push-recovery", "--duration", "inf"], False),
    "sweep --address of nothing listening": (["sweep", "push-recovery", "--address", "FREE"], True),
    "sweep --address not a URL": (["sweep", "push-recovery", "--address", "not a url"], True),
    "sweep --address of another scheme": (["sweep", "push-recovery", "--address", "http://127.0.0.1:80"], False),
    "sweep --output a file": (["sweep", "push-recovery", "--output", "FILE"], True),
    "sweep --output under a file": (["sweep", "push-recovery", "--output", "FILE/sub"], False),
    "view unnormalized pairs": (["view", "UNNORMALIZED", "--html", "OUT"], True),
    "view a folder": (["view", "FOLDER", "--html", "OUT"], False),
    "view a result and a pose": (["view", "RESULT", "--pose", "lean", "--html", "OUT"], False),
    "view --once with --html": (["view", "--once", "--html", "OUT"], False),
    "summary --wheels without a URDF": (["summary", "--wheels", "a", "b"], False),
    "summary a URDF without --wheels": (["summary", "LOOP"], False),
    "summary a self-loop": (["summary", "LOOP", "--wheels", "wheel_left_joint", "wheel_right_joint"], True),
    "demo --output a file": (["demo", "--output", "FILE"], False),
    "wbc --update-doc of no file": (["wbc", "--update-doc", "FOLDER/none.md"], False),
    "plan --scenario of no such": (["plan", "--scenario", "fly"], False),
    "plan --output a file": (["plan", "--output", "FILE"], False),
}


def _substituted(argv, files):
    return [next((arg.replace(key, value) for key, value in files.items() if arg.startswith(key)), arg) for arg in argv]


@pytest.fixture(scope="module")
def misuse_runs(misuse_files):
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(2) as pool:  # the child processes start in parallel (each imports Pinocchio)
        futures = {
            name: pool.submit(run_cli, _substituted(argv, misuse_files))
            for name, (argv, child) in MISUSES.items()
            if child
        }
        return {name: future.result() for name, future in futures.items()}


def assert_usage_error(done: subprocess.CompletedProcess) -> str:
    """Status 2, no traceback, the last line of stderr the reason (``krang-dyn <command>: ...``)."""
    assert done.returncode == 2, done.stderr[-2000:]
    assert "Traceback" not in done.stderr, done.stderr[-2000:]
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("krang-dyn") and len(last) > len("krang-dyn x: error: "), done.stderr
    return last


def _in_process(argv, capsys) -> subprocess.CompletedProcess:
    capsys.readouterr()
    try:
        code = main(argv)
    except SystemExit as exit_:
        code = exit_.code
    captured = capsys.readouterr()
    return subprocess.CompletedProcess(argv, code, captured.out, captured.err)


@pytest.mark.parametrize("name", list(MISUSES))
def test_every_misuse_is_a_one_line_usage_error(misuse_runs, misuse_files, capsys, name):
    argv, child = MISUSES[name]
    assert_usage_error(misuse_runs[name] if child else _in_process(_substituted(argv, misuse_files), capsys))


def test_the_reasons_say_what_to_do(misuse_runs):
    reasons = {name: done.stderr.strip().splitlines()[-1] for name, done in misuse_runs.items()}
    assert "start a scheduler there" in reasons["sweep --address of nothing listening"]
    assert "pairs of unit norm" in reasons["view unnormalized pairs"]
    assert "joint 'loop'" in reasons["summary a self-loop"]
    assert "name a folder" in reasons["sweep --output a file"]


def test_workers_and_an_address_together_are_refused():
    import socket

    with socket.create_server(("127.0.0.1", 0)) as listening:  # something that accepts connections
        address = f"tcp://127.0.0.1:{listening.getsockname()[1]}"
        last = assert_usage_error(run_cli(["sweep", "push-recovery", "--address", address, "--workers", "2"]))
    assert "--workers" in last


def test_a_write_that_fails_midway_is_a_one_line_error(misuse_files):
    """The HTML export onto a full disk (a file-size limit of 64 kB stands in for it: the write
    fails in the kernel whatever Python writes with)."""
    import resource
    import signal

    def limit_file_size():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write beyond the limit fails instead of killing
        resource.setrlimit(resource.RLIMIT_FSIZE, (64_000, 64_000))

    last = assert_usage_error(run_cli(["view", "--html", misuse_files["OUT"]], preexec_fn=limit_file_size))
    assert "--html" in last
    # Negative control: without the limit the same command writes the page.
    done = run_cli(["view", "--html", misuse_files["OUT"]])
    assert done.returncode == 0 and Path(misuse_files["OUT"]).stat().st_size > 64_000


@pytest.mark.parametrize(
    "error, status",
    [
        (OSError(28, "No space left on device", "output/demo/demo.npz"), 2),
        (InvalidInputError("pose", "a balancing pose", "'zero'"), 2),
        (NoEquilibriumError("no balancing pitch", 0.5), 1),
    ],
)
def test_an_error_while_a_command_runs_is_one_line(monkeypatch, capsys, error, status):
    """Whatever command: a named error or a failed write ends it with one line, no traceback."""
    from krang import cli

    def fails(args):
        raise error

    monkeypatch.setattr(cli, "_demo", fails)
    assert main(["demo"]) == status
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("krang-dyn demo: ")


def test_a_reader_that_stops_reading_gets_no_complaint():
    """``krang-dyn summary | head -1``: the closed pipe ends the command quietly (status 1), not with a
    traceback or the full-disk advice; the control, the pipe kept open, gets the summary (status 0)."""
    command = [sys.executable, "-m", "krang.cli", "summary"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    process.stdout.close()  # before the command writes a byte
    _, err = process.communicate(timeout=300)
    assert err == b"" and process.returncode == 1
    kept = subprocess.run(command, capture_output=True, cwd=ROOT, timeout=300)
    assert kept.returncode == 0 and b"mass" in kept.stdout
