"""Headless Chromium for the browser tests (the viewer's pages, the documentation site).

Chromium is skipped when absent, unless ``KRANG_REQUIRE_BROWSER=1`` (set by
``.ci/run``, which installs it), where its absence fails the test.
"""

from __future__ import annotations

import os
import shutil

import pytest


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
    ]
