r"""
The viewer
==========

A :class:`krang_dyn.Scene <krang_dyn.viz.scene.Scene>` is what is drawn: the URDF's visual
geometry, the centre of mass, the wheel contacts and the load arrows.  The
same scene is shown live in a browser by :class:`krang_dyn.Viewer <krang_dyn.viz.server.Viewer>`
or written into one self-contained HTML file by
:func:`krang_dyn.export_html <krang_dyn.viz.html_export.export_html>`, as here: a short arm swing
that opens from disk, offline.  Below, the page this example wrote is embedded: drag to
turn the view, scroll to zoom, and the controls at its top right replay the animation.
"""

# %%
import numpy as np

import krang
from krang_dyn import Scene, export_html, make_playback

robot = krang.load()
time_s = np.linspace(0.0, 2.0, 21)
q = np.array([robot.configuration({**krang.POSES["home"], "q_1l": 1.5708 - 0.4 * t}) for t in time_s])
playback = make_playback(time_s, q)

scene = Scene(robot, krang.URDF_PATH)
frame = scene.frame(q[0])
print(
    f"{len(scene.objects())} objects under /meshcat/{scene.root}/; centre of mass at",
    np.round(frame[f"{scene.root}/com/point"][:3, 3], 3),
)

# %%
# The page goes into the working folder; open it in any browser.
page = export_html(robot, krang.URDF_PATH, "swing.html", playback, fps=15, repetitions=20)
print(f"wrote {page.name}: {page.stat().st_size / 1e6:.1f} MB, no network needed")
# For a live view instead: ``with Viewer(robot, krang.URDF_PATH) as viewer: viewer.play(playback)``.
# sphinx_gallery_thumbnail_path = "viewer.png"
