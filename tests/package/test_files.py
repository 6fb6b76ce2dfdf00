"""Saving is atomic: a save that fails (a full disk) leaves the old file, byte for byte.

The fault is the kernel's own: a file-size limit (``RLIMIT_FSIZE``) smaller than the new file
makes its ``write`` fail with ``EFBIG`` half-way, as a full disk makes it fail with ``ENOSPC``;
where a private mount namespace is allowed (``unshare``), a real 64 KiB tmpfs is filled.  The
negative control: the same fault under a plain, non-atomic write leaves a truncated file.  And the
positive one: without the fault each writer does replace the file (so the old bytes found after the
fault are not a writer that writes nothing, or elsewhere).
"""

from __future__ import annotations

import contextlib
import errno
import os
import resource
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import krang
from krang_dyn.errors import InvalidInputError
from krang_dyn.files import TEMPORARY, atomic_write, write_bytes, write_text
from krang_dyn import load_result, simulate

ROOT = Path(__file__).resolve().parents[2]
LIMIT = 4096
"""Bytes a file may reach while the fault is on: more than nothing, less than any new file below."""


@contextlib.contextmanager
def file_size_limit(size: int = LIMIT):
    """Writes beyond ``size`` bytes of any file fail (EFBIG) while inside; Python ignores SIGXFSZ."""
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (size, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))


@pytest.fixture(scope="module")
def results(robot):
    """An old result (short run) and a new one (longer: its files exceed LIMIT)."""
    q = robot.configuration(krang.POSES["home"])
    return (simulate(robot, q, duration=0.003, progress=False), simulate(robot, q, duration=0.05, progress=False))


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if TEMPORARY.match(p.name))


# -- the helper itself ------------------------------------------------------------------------------


def test_a_write_replaces_the_file_whole_and_leaves_nothing_else(tmp_path):
    path = tmp_path / "a.txt"
    write_text(path, "old")
    os.chmod(path, 0o640)
    with atomic_write(path, "w", encoding="utf-8") as stream:
        stream.write("new")
        assert path.read_text() == "old"  # the new text is elsewhere until the end
    assert path.read_text() == "new" and os.stat(path).st_mode & 0o777 == 0o640  # its permissions kept
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]


def test_an_error_inside_the_block_keeps_the_old_file(tmp_path):
    path = write_bytes(tmp_path / "a.bin", b"old")

    class Boom(Exception):
        pass

    with pytest.raises(Boom), atomic_write(path) as stream:
        stream.write(b"half of the new")
        raise Boom
    assert path.read_bytes() == b"old" and _leftovers(tmp_path) == []
    with pytest.raises(InvalidInputError) as error:
        with atomic_write(path, "a"):
            pass
    assert error.value.argument == "mode"


def test_the_fault_breaks_a_plain_write(tmp_path):
    """Negative control: the injected fault does destroy the old file when the write is not atomic."""
    path = tmp_path / "a.bin"
    path.write_bytes(b"old")
    with file_size_limit(), pytest.raises(OSError) as error:
        path.write_bytes(bytes(LIMIT + 1))
    assert error.value.errno == errno.EFBIG
    assert path.read_bytes() == bytes(LIMIT)  # truncated: the old bytes are gone
    path.write_bytes(b"old")
    with file_size_limit(), pytest.raises(OSError):
        write_bytes(path, bytes(LIMIT + 1))
    assert path.read_bytes() == b"old" and _leftovers(tmp_path) == []


# -- every writer ------------------------------------------------------------------------------------
# Each case prepares what its writer needs from a result, then returns the save itself (the only
# step run under the fault) and the file that save writes.


def _save_npz(robot, result, folder):
    return lambda: result.save_npz(folder / "run.npz"), folder / "run.npz"


def _save_csv(robot, result, folder):
    return lambda: result.save_csv(folder / "run.csv"), folder / "run.csv"


def _export_html(robot, result, folder):
    from krang_dyn.viz.html_export import export_html
    from krang_dyn.viz.playback import make_playback

    playback = make_playback(result.t, result.q, nq=robot.model.nq)
    path = folder / "page.html"
    return lambda: export_html(robot, krang.URDF_PATH, path, playback, geometry=False), path


def _plot_result(robot, result, folder):
    from krang_dyn.viz.plots import plot_result

    return lambda: plot_result(result, folder, pitch="q_imu"), folder / "pitch.png"  # its first figure


def _sweep_shard(robot, result, folder):
    from krang_dyn.sweep.results import ResultStore

    store = ResultStore(folder, {"scenario": "files"})
    row = {"run": 0, "seed": 1, **{f"t{k}": t for k, t in enumerate(result.t)}}
    return lambda: store.write(row), store.shard(0)


def _sweep_table(robot, result, folder):
    from krang_dyn.sweep.results import ResultStore

    store = ResultStore(folder, {"scenario": "files"})
    for k, t in enumerate(result.t):
        store.write({"run": k, "seed": k, "t": t, **dict(zip(result.coordinate_names, result.coordinates[k]))})
    return store.table, folder / "results.parquet"


WRITERS = [_save_npz, _save_csv, _export_html, _plot_result, _sweep_shard, _sweep_table]


@pytest.mark.parametrize("case", WRITERS, ids=lambda case: case.__name__.lstrip("_"))
def test_a_save_that_fails_keeps_the_old_file(tmp_path, robot, results, case):
    old, new = results
    save, path = case(robot, old, tmp_path)
    save()
    before = path.read_bytes()
    save, _ = case(robot, new, tmp_path)
    with file_size_limit(), pytest.raises(OSError):
        save()
    assert path.read_bytes() == before, f"{case.__name__} lost the old file"
    assert _leftovers(path.parent) == []
    save()  # positive control: without the fault this save does replace that file
    assert path.read_bytes() != before and path.stat().st_size > LIMIT


def test_the_old_result_still_loads_after_a_failed_save(tmp_path, results):
    old, new = results
    path = old.save_npz(tmp_path / "run.npz")
    with file_size_limit(), pytest.raises(OSError):
        new.save_npz(path)
    loaded = load_result(path)
    assert np.array_equal(loaded.q, old.q) and np.array_equal(loaded.t, old.t)
    # negative control: numpy's own save under the same fault leaves no readable result
    with file_size_limit(), pytest.raises(OSError):
        np.savez_compressed(path, q=new.q, t=new.t, u=new.u, tau=new.tau)
    with pytest.raises(InvalidInputError):
        load_result(path)


def _can_unshare() -> bool:
    unshare = shutil.which("unshare")
    if unshare is None:
        return False
    probe = subprocess.run(
        [unshare, "-rm", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /tmp"], capture_output=True, timeout=30
    )
    return probe.returncode == 0


FULL_DISK = textwrap.dedent("""
    import errno, subprocess, sys, tempfile
    from pathlib import Path
    import numpy as np
    import krang
    from krang_dyn import load_result, simulate

    folder = Path(tempfile.mkdtemp())
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(folder)], check=True)
    robot = krang.load()
    q = robot.configuration(krang.POSES["home"])
    old = simulate(robot, q, duration=0.003, progress=False)
    new = simulate(robot, q, duration=0.2, progress=False)   # about 90 kB: no room for it
    path = old.save_npz(folder / "run.npz")
    before = path.read_bytes()
    try:
        new.save_npz(path)
    except OSError as error:
        assert error.errno == errno.ENOSPC, error
    else:
        sys.exit("the save did not fail")
    assert path.read_bytes() == before and sorted(p.name for p in folder.iterdir()) == ["run.npz"]
    assert np.array_equal(load_result(path).q, old.q)
    path.unlink()                                            # with the room, the same save succeeds
    small = simulate(robot, q, duration=0.03, progress=False)
    assert np.array_equal(load_result(small.save_npz(path)).q, small.q)
    # negative control: numpy's own save onto the full disk loses the old file
    old.save_npz(path)
    try:
        np.savez_compressed(path, q=new.q, t=new.t, u=new.u, coordinates=new.coordinates, tau=new.tau)
    except OSError:
        pass
    try:
        load_result(path)
    except ValueError:
        print("old file kept by save_npz, lost by np.savez_compressed")
    else:
        sys.exit("the negative control kept the file")
""")


@pytest.mark.skipif(
    sys.platform != "linux" or not _can_unshare(),
    reason="needs a private mount namespace (unshare -rm) for a small tmpfs",
)
def test_a_full_filesystem_keeps_the_old_result():
    done = subprocess.run(
        ["unshare", "-rm", sys.executable, "-c", FULL_DISK], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "old file kept by save_npz, lost by np.savez_compressed" in done.stdout
