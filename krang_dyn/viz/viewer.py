"""The viewer's names at their former path (``krang_dyn.viz.viewer``), for code written before the split.

New code imports from the modules that own them: :mod:`krang_dyn.viz.scene`
(what is drawn, the camera), :mod:`krang_dyn.viz.playback` (results and their
interpolation), :mod:`krang_dyn.viz.html_export` and :mod:`krang_dyn.viz.server`.
"""

from krang_dyn.viz.playback import Playback, check_loads, load_result, make_playback
from krang_dyn.viz.scene import Camera, Scene, view_commands

__all__ = ["Camera", "Playback", "Scene", "check_loads", "load_result", "make_playback", "view_commands"]
