"""The documentation site in a real browser: the math is typeset, the API page documents the robot.

The site is the one ``make docs`` built when ``KRANG_DOCS_BUILD`` names its
directory (``.ci/run`` does), else this module builds it once into a temporary
directory (about half a minute, hence ``slow``).  Headless Chromium loads each
page from disk with the network closed, so MathJax must come with the site.
"Typeset" means that every math element of the page holds MathJax's output and
none holds a MathJax error; the negative control is the same page with its
MathJax script missing, which must fail that check.

The screenshots of the home page and one API page are written into ``docs/``.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.browser import chromium_path, headless

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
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
    result = subprocess.run(command, capture_output=True, text=True, timeout=120)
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
    subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert out.is_file() and out.stat().st_size > 20_000
