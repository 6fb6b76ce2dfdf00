"""The documentation site in a real browser: the math is typeset, the API page documents the robot.

The site is the one ``make docs`` built when ``KRANG_DOCS_BUILD`` names its
directory (``.ci/run`` does), else this module builds it once into a temporary
directory (about half a minute, hence ``slow``).  Headless Chromium loads each
page from disk with the network closed, so MathJax must come with the site.
"Typeset" means that every math element of the page holds MathJax's output and
none holds a MathJax error; the negative control is the same page with its
MathJax script missing, which must fail that check.

The gallery: every example's thumbnail is a figure of its own, not sphinx-gallery's
placeholder; the viewer example's page embeds its exported scene, which shows the robot
(against the same page whose scene has no robot geometry, the negative control).

The screenshots of the home page and one API page are written into ``docs/``.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tests.browser import chromium_path, headless, run_headless

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted(path.stem for path in (ROOT / "examples").glob("plot_*.py"))
SCREENSHOTS = {"index.html": ROOT / "docs" / "site-home.png", "api/control.html": ROOT / "docs" / "site-api.png"}


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    built = os.environ.get("KRANG_DOCS_BUILD")
    if built:
        return Path(built)
    out = tmp_path_factory.mktemp("site")
    result = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", str(ROOT / "docs"), str(out)],
        capture_output=True,
        text=True,
        timeout=900,
        cwd=ROOT,
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return out


@pytest.fixture(scope="module")
def chromium() -> str:
    return chromium_path()


def dom(chromium: str, page: Path, profile: Path) -> str:
    """The page's DOM after its scripts ran (Chromium's ``--dump-dom``)."""
    command = headless(chromium, str(profile)) + ["--virtual-time-budget=10000", "--dump-dom", page.as_uri()]
    result = run_headless(command)
    assert result.stdout.strip(), f"Chromium returned no DOM (exit {result.returncode}): {result.stderr[-2000:]}"
    return result.stdout


def typeset(html: str, rendered: str) -> tuple[bool, int, int, list[str]]:
    """(verdict, math elements in the page's HTML, of them holding MathJax output, MathJax errors)."""
    elements = len(re.findall(r'class="[^"]*\bmath notranslate nohighlight"', html))
    holding = len(
        re.findall(
            r'class="[^"]*\bmath notranslate nohighlight"[^>]*>\s*(?:<span class="eqno">.*?</span>)?'
            r"\s*<mjx-container",
            rendered,
            re.S,
        )
    )
    errors = re.findall(r'data-mjx-error="([^"]*)"', rendered)
    return elements > 0 and holding == elements and not errors, elements, holding, errors


@pytest.mark.parametrize("page", ["index.html", "concepts.html", "api/analysis.html", "api/control.html"])
def test_math_is_typeset(site, chromium, tmp_path, page):
    html = (site / page).read_text(encoding="utf-8")
    verdict = typeset(html, dom(chromium, site / page, tmp_path / "profile"))
    assert verdict[0], verdict


def test_math_check_fails_without_mathjax(site, chromium, tmp_path):
    html = (site / "concepts.html").read_text(encoding="utf-8")
    assert "_static/mathjax/tex-chtml.js" in html
    broken = site / "_no_mathjax_control.html"  # beside the page, so that its other files still load
    try:
        broken.write_text(html.replace("_static/mathjax/tex-chtml.js", "_static/mathjax/absent.js"), encoding="utf-8")
        verdict = typeset(html, dom(chromium, broken, tmp_path / "profile"))
    finally:
        broken.unlink(missing_ok=True)
    assert not verdict[0] and verdict[2] == 0, verdict


def _documented(rendered: str) -> set[str]:
    return set(re.findall(r'<dt class="sig sig-object py" id="([^"]+)"', rendered))


def test_api_page_documents_wheeled_robot(site, chromium, tmp_path):
    documented = _documented(dom(chromium, site / "api" / "model.html", tmp_path / "profile"))
    robot = "krang_dyn.model.robot.WheeledRobot"
    assert robot in documented
    for method in (
        "mass_matrix",
        "coriolis_matrix",
        "gravity",
        "nonlinear_effects",
        "input_matrix",
        "ee_jacobian",
        "forward_dynamics",
        "inverse_dynamics",
        "configuration",
        "coordinates",
        "integrate",
    ):
        assert f"{robot}.{method}" in documented, method
    assert "krang_dyn.load_robot" in documented
    # The control: a page of the same site that does not document the robot fails the same check.
    assert robot not in _documented(dom(chromium, site / "api" / "errors.html", tmp_path / "profile-2"))


@pytest.mark.parametrize("page", sorted(SCREENSHOTS))
def test_screenshots_into_docs(site, chromium, tmp_path, page):
    out = SCREENSHOTS[page]
    command = headless(chromium, str(tmp_path / "profile")) + [
        "--hide-scrollbars",
        "--window-size=1200,900",
        "--virtual-time-budget=10000",
        f"--screenshot={out}",
        (site / page).as_uri(),
    ]
    run_headless(command)
    assert out.is_file() and out.stat().st_size > 20_000


def _placeholder_thumbnail(tmp_path: Path) -> np.ndarray:
    """sphinx-gallery's placeholder, made into a thumbnail the way the build makes one."""
    from sphinx_gallery import gen_rst

    out = tmp_path / "placeholder.png"
    gen_rst.scale_image(str(Path(gen_rst.glr_path_static()) / "no_image.png"), str(out), 400, 280)
    return np.asarray(Image.open(out).convert("RGB"), dtype=float)


def _is_placeholder(image: Path, placeholder: np.ndarray) -> bool:
    pixels = np.asarray(Image.open(image).convert("RGB"), dtype=float)
    return pixels.shape == placeholder.shape and float(np.abs(pixels - placeholder).mean()) < 2.0


def test_every_example_has_a_figure_of_its_own(site, tmp_path):
    placeholder = _placeholder_thumbnail(tmp_path)
    thumbnails = {name: site / "_images" / f"sphx_glr_{name}_thumb.png" for name in EXAMPLES}
    assert len(thumbnails) >= 4 and all(path.is_file() for path in thumbnails.values()), thumbnails
    assert not [name for name, path in thumbnails.items() if _is_placeholder(path, placeholder)]
    # The control: the placeholder itself is recognised.
    control = tmp_path / "control.png"
    Image.fromarray(placeholder.astype(np.uint8)).save(control)
    assert _is_placeholder(control, placeholder)


def test_viewer_page_shows_the_robot(site, chromium, tmp_path, robot):
    """The viewer example's page, its embedded scene given the whole window, shows Krang.

    The control is the same page whose scene is exported without the robot's geometry, the same
    playback and look: what the two screenshots differ by must be the robot, inside its box.
    """
    import krang
    from krang_dyn import export_html, make_playback
    from krang_dyn.viz.scene import Camera, Scene
    from tests.pixels import differing, pixel_box, shows_robot

    width, height = 800, 600
    page = site / "gallery" / "plot_viewer.html"
    html = page.read_text(encoding="utf-8")
    scenes = re.findall(r'<iframe class="krang-scene" src="([^"]+)"', html)
    assert scenes == ["scenes/swing.html"], scenes
    assert (page.parent / scenes[0]).is_file()
    # The example's swing (examples/plot_viewer.py), for the control scene and the robot's box.
    time_s = np.linspace(0.0, 2.0, 21)
    q = np.array([robot.configuration({**krang.POSES["home"], "q_1l": 1.5708 - 0.4 * t}) for t in time_s])
    control_scene = page.parent / "scenes" / "_control.html"
    export_html(robot, krang.URDF_PATH, control_scene, make_playback(time_s, q), fps=15, repetitions=20, geometry=False)
    # The iframe over the whole window: the scene's camera then sees what the test's projection sees.
    full = "<style>iframe.krang-scene { position: fixed; inset: 0; width: 100vw !important; height: 100vh !important; z-index: 9999; }</style>"
    shots = {}
    try:
        for geometry, source in ((True, scenes[0]), (False, "scenes/_control.html")):
            variant = page.parent / f"_viewer_{geometry}.html"  # beside the page, so that its links resolve
            variant.write_text(
                html.replace("</head>", full + "</head>", 1).replace(f'src="{scenes[0]}"', f'src="{source}"'),
                encoding="utf-8",
            )
            out = tmp_path / f"viewer-{geometry}.png"
            command = headless(chromium, str(tmp_path / f"profile-{geometry}")) + [
                "--hide-scrollbars",
                f"--window-size={width},{height}",
                "--virtual-time-budget=3000",
                f"--screenshot={out}",
                variant.as_uri(),
            ]
            run_headless(command)
            shots[geometry] = np.asarray(Image.open(out).convert("RGB"))
    finally:
        control_scene.unlink(missing_ok=True)
        for geometry in (True, False):
            (page.parent / f"_viewer_{geometry}.html").unlink(missing_ok=True)
    box = pixel_box(Scene(robot, krang.URDF_PATH), q, Camera(), width, height)
    verdict = shows_robot(differing(shots[True], shots[False]), box)
    assert verdict[0], verdict
    assert not shows_robot(differing(shots[False], shots[False]), box)[0]
