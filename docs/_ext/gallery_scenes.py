"""The gallery's 3-D scenes: an HTML page an example writes is embedded in the example's page.

A sphinx-gallery scraper (:func:`scrape`, run after every code block, as the matplotlib
scraper is) takes each ``*.html`` file the block left in the example's folder, moves it to
``<gallery>/scenes/`` and returns the reST of an ``<iframe>`` showing it; at the end of the
build (:func:`copy_scenes`) the scenes go beside the gallery's HTML pages.  An example run by
hand leaves its page where it was written.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

SCENES = "scenes"
HEIGHT_PX = 480


def scrape(block: Any, block_vars: dict, gallery_conf: dict) -> str:
    """Move the pages the block wrote into the gallery; return the reST that embeds them."""
    source = Path(block_vars["src_file"]).parent
    pages = sorted(source.glob("*.html"))
    if not pages:
        return ""
    target = Path(block_vars["target_file"]).parent / SCENES
    target.mkdir(parents=True, exist_ok=True)
    rst = []
    for page in pages:
        shutil.move(page, target / page.name)
        rst += [
            ".. raw:: html",
            "",
            f'    <iframe class="krang-scene" src="{SCENES}/{page.name}" title="{page.stem}" '
            f'style="width: 100%; height: {HEIGHT_PX}px; border: 0"></iframe>',
            "",
        ]
    return "\n".join(rst)


def copy_scenes(app: Any, exception: Exception | None) -> None:
    """After an HTML build, copy every gallery's ``scenes/`` folder beside its pages."""
    if exception is not None or app.builder.format != "html":
        return
    galleries = app.config.sphinx_gallery_conf["gallery_dirs"]
    for gallery in [galleries] if isinstance(galleries, str) else galleries:
        scenes = Path(app.srcdir) / gallery / SCENES
        if scenes.is_dir():
            shutil.copytree(scenes, Path(app.outdir) / gallery / SCENES, dirs_exist_ok=True)


def setup(app: Any) -> dict:
    """Sphinx extension entry point: copy the scenes when the build ends."""
    app.connect("build-finished", copy_scenes)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
