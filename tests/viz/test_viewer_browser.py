"""The viewer in a real browser: headless Chromium screenshots must show the robot.

"Shows the robot" means: inside the robot's bounding box projected with the
viewer's camera, a good share of the pixels differ from the background, and
outside it (almost) none do.  Each check has a negative control, the same scene
with the robot's geometry left out, which must fail it, so a page that renders
nothing, or only the markers, cannot pass.

Chromium is skipped when absent, unless ``KRANG_REQUIRE_BROWSER=1`` (set by
``.ci/run``, which installs it).  ``KRANG_UPDATE_SCREENSHOT=1`` rewrites
``docs/viewer.png`` and ``docs/wheel-legged/upkie.png``.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import krang
from krang_dyn.viz import html_export as meshcat_html
from krang_dyn.viz import playback as playbacks
from krang_dyn.viz import scene as scenes
from krang_dyn.viz import server as meshcat_server
from tests.browser import chromium_path, headless, run_headless
from tests.pixels import differing, pixel_box, shows_robot

WIDTH, HEIGHT = 800, 600
WHITE = (1.0, 1.0, 1.0)
DOCS_SCREENSHOT = Path(__file__).resolve().parents[2] / "docs" / "viewer.png"
UPKIE_SCREENSHOT = Path(__file__).resolve().parents[2] / "docs" / "wheel-legged" / "upkie.png"


@pytest.fixture(scope="module")
def chromium() -> str:
    return chromium_path()


def screenshot(chromium: str, url: str, out: Path, wait_ms: int = 3000) -> np.ndarray:
    """Load ``url`` in headless Chromium and return its screenshot, shape (HEIGHT, WIDTH, 3), uint8.

    The network is closed to the page (every host name resolves to nothing) except the
    loopback address, so an exported file that needed a download would render blank.
    """
    profile = out.parent / f"{out.stem}-profile"  # a fresh profile per shot
    command = headless(chromium, str(profile)) + [  # swiftshader: software WebGL without a GPU
        f"--window-size={WIDTH},{HEIGHT}",
        f"--virtual-time-budget={wait_ms}",
        f"--screenshot={out}",
        url,
    ]
    result = run_headless(command)
    assert out.is_file(), f"Chromium wrote no screenshot (exit {result.returncode}): {result.stderr[-2000:]}"
    image = np.asarray(Image.open(out).convert("RGB"))
    assert image.shape == (HEIGHT, WIDTH, 3)
    return image


@pytest.fixture(scope="module")
def playback(robot) -> playbacks.Playback:
    # The arms swing; the base stays, so the robot's box over the motion stays small.
    time_s = np.linspace(0.0, 2.0, 21)
    q = np.array(
        [
            robot.configuration({**krang.POSES["home"], "q_1l": 1.5708 - 0.4 * t, "q_1r": 1.5708 - 0.4 * t})
            for t in time_s
        ]
    )
    reactions = np.tile([[0.0, 0.0, 700.0], [0.0, 0.0, 700.0]], (len(time_s), 1, 1))
    return playbacks.make_playback(time_s, q, reactions)


def test_exported_html_shows_the_robot(robot, chromium, playback, tmp_path):
    camera = scenes.Camera()
    scene = scenes.Scene(robot, krang.URDF_PATH)
    box = pixel_box(scene, playback.q, camera, WIDTH, HEIGHT)
    results = {}
    for geometry in (True, False):  # False: the negative control
        page = meshcat_html.export_html(
            robot,
            krang.URDF_PATH,
            tmp_path / f"geometry-{geometry}.html",
            playback,
            geometry=geometry,
            ground=False,
            grid=False,
            background=WHITE,
            camera=camera,
        )
        image = screenshot(chromium, page.as_uri(), tmp_path / f"geometry-{geometry}.png")
        results[geometry] = shows_robot(differing(image, (255, 255, 255)), box)
    assert results[True][0], f"robot not visible in the exported page: {results[True]}"
    assert not results[False][0], f"the check passes without the robot's geometry: {results[False]}"


def test_live_server_page_shows_the_robot(robot, chromium, tmp_path):
    camera = scenes.Camera()
    q = robot.configuration(krang.POSES["lean"])
    results = {}
    for geometry in (True, False):
        with meshcat_server.Viewer(
            robot, krang.URDF_PATH, geometry=geometry, ground=False, grid=False, background=WHITE, camera=camera
        ) as live:
            live.display(q, ground_reactions=[[0.0, 0.0, 700.0], [0.0, 0.0, 700.0]])
            assert live.url.startswith("http://127.0.0.1:")
            image = screenshot(chromium, live.url, tmp_path / f"live-{geometry}.png")
            box = pixel_box(live.scene, [q], camera, WIDTH, HEIGHT)
        results[geometry] = shows_robot(differing(image, (255, 255, 255)), box)
    assert results[True][0], f"robot not visible on the live page: {results[True]}"
    assert not results[False][0], f"the check passes without the robot's geometry: {results[False]}"


def test_default_look_shows_the_robot_against_ground_and_sky(robot, chromium, playback, tmp_path):
    """The default scene (gradient sky, ground, grid): the background is the negative
    control's screenshot, so the robot is what the two pictures differ by."""
    camera = scenes.Camera()
    images = {}
    for geometry in (True, False):
        page = meshcat_html.export_html(
            robot,
            krang.URDF_PATH,
            tmp_path / f"default-{geometry}.html",
            playback,
            geometry=geometry,
            opacity=0.7,
            camera=camera,
        )
        images[geometry] = screenshot(chromium, page.as_uri(), tmp_path / f"default-{geometry}.png", wait_ms=1500)
    box = pixel_box(scenes.Scene(robot, krang.URDF_PATH), playback.q, camera, WIDTH, HEIGHT)
    verdict, inside, outside = shows_robot(differing(images[True], images[False]), box)
    assert verdict, (inside, outside)
    # The control against itself shows nothing.
    assert not shows_robot(differing(images[False], images[False]), box)[0]
    if os.environ.get("KRANG_UPDATE_SCREENSHOT") == "1":
        DOCS_SCREENSHOT.parent.mkdir(exist_ok=True)
        shutil.copyfile(tmp_path / "default-True.png", DOCS_SCREENSHOT)


def test_exported_html_shows_upkie(chromium, tmp_path):
    """A wheel-legged robot (Upkie, from its installed package, its own meshes) in the exported page:
    its shapes cover the picture's middle, and without them (the negative control) only the
    centre-of-mass marker is left."""
    from tests.third_party import load_upkie, upkie_urdf

    upkie = load_upkie()
    q = upkie.reference_configuration
    camera = scenes.Camera(position=(0.8, -0.8, 0.55), target=(0.0, 0.0, 0.25))  # Upkie is 0.5 m tall
    share = {}
    for geometry in (True, False):
        page = meshcat_html.export_html(
            upkie,
            upkie_urdf(),
            tmp_path / f"upkie-{geometry}.html",
            None,
            q,
            geometry=geometry,
            ground=False,
            grid=False,
            background=WHITE,
            camera=camera,
        )
        image = screenshot(chromium, page.as_uri(), tmp_path / f"upkie-{geometry}.png")
        middle = differing(image, (255, 255, 255))[HEIGHT // 4 : 3 * HEIGHT // 4, WIDTH // 4 : 3 * WIDTH // 4]
        share[geometry] = float(middle.mean())
    assert share[True] > 0.05, f"Upkie not visible in the exported page: {share}"
    assert share[False] < share[True] / 4, f"the check passes without Upkie's geometry: {share}"
    if os.environ.get("KRANG_UPDATE_SCREENSHOT") == "1":
        UPKIE_SCREENSHOT.parent.mkdir(exist_ok=True)
        shutil.copyfile(tmp_path / "upkie-True.png", UPKIE_SCREENSHOT)
