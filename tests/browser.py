"""Headless Chromium for the browser tests (the viewer's pages, the documentation site).

Chromium is skipped when absent, unless ``KRANG_REQUIRE_BROWSER=1`` (set by
``.ci/run``, which installs it), where its absence fails the test.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
from collections.abc import Sequence

import pytest

# Chromium 156's headless run with a virtual-time budget hangs now and then on a page that
# animates (about one run in seven on the viewer's default scene, measured on a quiet machine);
# with every compositor stage run before each draw none of 24 runs hung.  A hung run is killed
# and run again, so a rare hang costs time instead of the suite.
HANG_SECONDS = 240
ATTEMPTS = 3


def chromium_path() -> str:
    """The Chromium executable, or skip (fail under ``KRANG_REQUIRE_BROWSER=1``)."""
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    if os.environ.get("KRANG_REQUIRE_BROWSER") == "1":
        pytest.fail("KRANG_REQUIRE_BROWSER=1 but Chromium is not installed (apt-get install chromium)")
    pytest.skip("Chromium is not installed")


def headless(chromium: str, profile: str) -> list[str]:
    """The command prefix of one headless run with a fresh ``profile`` directory and no network but loopback."""
    return [
        chromium,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={profile}",
        "--enable-unsafe-swiftshader",
        "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
        "--run-all-compositor-stages-before-draw",
    ]


def run_headless(command: Sequence[str]) -> subprocess.CompletedProcess[str]:
    """Run one headless Chromium command; a run that hangs past ``HANG_SECONDS`` is run again.

    The guard is against a hung browser, not a timing check: software WebGL on a loaded
    machine takes a minute or more.  A hung run's whole process group (the browser's helper
    processes too) is killed, and the next attempt gets a profile directory of its own.  After
    ``ATTEMPTS`` hung runs the last timeout is raised.
    """
    for attempt in range(ATTEMPTS):
        arguments = [
            f"{argument}-retry{attempt}" if attempt and argument.startswith("--user-data-dir=") else argument
            for argument in command
        ]
        process = subprocess.Popen(
            arguments, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
        )
        try:
            stdout, stderr = process.communicate(timeout=HANG_SECONDS)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
            if attempt == ATTEMPTS - 1:
                raise
            continue
        return subprocess.CompletedProcess(arguments, process.returncode, stdout, stderr)
    raise AssertionError("ATTEMPTS must be at least 1")
