"""A robot scene as one self-contained HTML file, and the encoding of meshcat commands and animations.

:func:`export_html` writes meshcat's JavaScript bundle inline, then the scene's
commands (geometry, view, the first frame, then one animation) as msgpack
bytes in base64, which the page hands to meshcat's viewer on load.  The page
loads nothing else: it opens from disk, offline.  What is drawn is
:class:`krang_dyn.viz.scene.Scene`'s; :func:`animation` and :func:`pack` are
also what :class:`krang_dyn.viz.server.Viewer` sends.
"""

from __future__ import annotations

import base64
import html
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.files import write_text
from krang_dyn.model.robot import WheeledRobot
from krang_dyn.viz.playback import Playback
from krang_dyn.viz.scene import Camera, Scene, meshcat_path, view_commands


def meshcat_javascript() -> str:
    """The meshcat viewer's JavaScript bundle (``main.min.js``, shipped in the meshcat Python package)."""
    import meshcat

    path = Path(meshcat.__file__).resolve().parent / "viewer" / "dist" / "main.min.js"
    if not path.is_file():
        raise RuntimeError(f"meshcat's JavaScript bundle is missing: {path}")
    return path.read_text(encoding="utf-8")


def pack(command: Any) -> bytes:
    """A meshcat command as the msgpack bytes its viewer's ``handle_command_bytearray`` reads."""
    import umsgpack

    return umsgpack.packb(command.lower())


def html_document(commands: Sequence, title: str = "krang-dyn") -> str:
    """One self-contained HTML page: meshcat's JavaScript inlined, then ``commands`` applied in order on load.

    The page references no other file and no network address.
    """
    script = meshcat_javascript().replace("</script", "<\\/script")  # cannot end the inline <script> early
    payload = json.dumps([base64.b64encode(pack(command)).decode("ascii") for command in commands])
    return "\n".join(
        [
            "<!DOCTYPE html>",
            "<html>",
            "<head>",
            '<meta charset="utf-8">',
            f"<title>{html.escape(title, quote=False)}</title>",
            "<style>html, body { margin: 0; height: 100%; overflow: hidden; } "
            "#meshcat-pane { width: 100vw; height: 100vh; }</style>",
            "</head>",
            "<body>",
            '<div id="meshcat-pane"></div>',
            "<script>",
            script,
            "</script>",
            "<script>",
            "(function () {",
            '  var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));',
            "  window.viewer = viewer;",
            f"  var commands = {payload};",
            "  commands.forEach(function (text) {",
            "    var raw = atob(text), bytes = new Uint8Array(raw.length);",
            "    for (var i = 0; i < raw.length; i++) { bytes[i] = raw.charCodeAt(i); }",
            "    viewer.handle_command_bytearray(bytes);",
            "  });",
            "  document.title = document.title + ' (ready)';",  # a marker that every command ran
            "})();",
            "</script>",
            "</body>",
            "</html>",
            "",
        ]
    )


def animation(scene: Scene, playback: Playback, speed: float = 1.0, fps: float = 30.0) -> Any:
    """A ``meshcat.animation.Animation`` of ``playback``: keyframes at ``fps``, ``speed`` simulated s per s."""
    from meshcat.animation import Animation, AnimationClip
    from meshcat.transformations import quaternion_from_matrix

    fps = checks.positive(fps, "fps")
    result = Animation(default_framerate=fps)
    for k, (_, transforms) in enumerate(scene.frames(playback, speed, fps)):
        for path, matrix in transforms.items():
            key = meshcat_path(path)
            clip = result.clips.get(key)
            if clip is None:
                clip = result.clips[key] = AnimationClip(fps=fps)
            scale = np.linalg.norm(matrix[:3, :3], axis=0)
            rotation = np.eye(4)
            rotation[:3, :3] = matrix[:3, :3] / np.where(scale > 0, scale, 1.0)
            w, x, y, z = quaternion_from_matrix(rotation)
            clip.set_property(k, "position", "vector3", matrix[:3, 3].tolist())
            clip.set_property(k, "quaternion", "quaternion", [x, y, z, w])
            clip.set_property(k, "scale", "vector3", scale.tolist())
    return result


def checked_repetitions(repetitions: Any) -> int:
    """``repetitions`` as an int >= 1 (not a float rounded down), or raise by name."""
    if isinstance(repetitions, (bool, np.bool_)) or not isinstance(repetitions, (int, np.integer)):
        raise InvalidTypeError("repetitions", "an integer >= 1", type(repetitions).__name__)
    if repetitions < 1:
        raise InvalidInputError("repetitions", "an integer >= 1", int(repetitions))
    return int(repetitions)


def scene_commands(
    scene: Scene,
    playback: Playback | None = None,
    q: np.ndarray | None = None,
    speed: float = 1.0,
    fps: float = 30.0,
    camera: Camera | None = None,
    background: tuple[float, float, float] | None = None,
    grid: bool = True,
    repetitions: int = 1,
) -> list:
    """Every command of a static page: objects, camera, the first frame, then the animation.

    Args:
        scene: what is drawn.
        playback: the time series to animate, or None for a still.
        q: the still's configuration, shape ``(nq,)`` (default: the first
            configuration of ``playback``, else Pinocchio's neutral).
        speed: simulated seconds per second of animation.
        fps: keyframes per second.
        camera: the view (default :class:`krang_dyn.viz.scene.Camera`).
        background: a uniform background colour (RGB in [0, 1]) instead of meshcat's gradient.
        grid: show meshcat's grid and axes.
        repetitions: times the animation plays.
    """
    from meshcat.commands import SetAnimation

    if not isinstance(scene, Scene):
        raise InvalidTypeError("scene", "a Scene", type(scene).__name__)
    if playback is not None and not isinstance(playback, Playback):
        raise InvalidTypeError("playback", "a Playback or None", type(playback).__name__)
    repetitions = checked_repetitions(repetitions)
    commands = list(scene.objects()) + view_commands(camera, background, grid)
    if q is None:
        q = playback.q[0] if playback is not None else pin.neutral(scene.model)
    ground = wrenches = None  # the first frame's loads
    if playback is not None:
        ground = playback.ground_reactions[0] if playback.ground_reactions is not None else None
        wrenches = playback.ee_wrenches[0] if playback.ee_wrenches is not None else None
    commands += scene.transform_commands(scene.frame(q, ground, wrenches))
    if playback is not None and len(playback.time) > 1:
        commands.append(SetAnimation(animation(scene, playback, speed, fps), play=True, repetitions=repetitions))
    return commands


def export_html(
    robot: WheeledRobot,
    urdf_path: str | os.PathLike,
    path: str | os.PathLike,
    playback: Playback | None = None,
    q: np.ndarray | None = None,
    *,
    speed: float = 1.0,
    fps: float = 30.0,
    geometry: bool = True,
    ground: bool = True,
    opacity: float = 1.0,
    camera: Camera | None = None,
    background: tuple[float, float, float] | None = None,
    grid: bool = True,
    repetitions: int = 1,
) -> Path:
    """Write a self-contained HTML animation of ``playback`` (or a still of ``q``) to ``path``.

    No server is started: the page embeds meshcat's JavaScript and the scene.
    ``speed`` is simulated seconds per second of animation; ``geometry=False``
    leaves the robot's geometry out (markers and arrows stay); ``ground``,
    ``opacity`` as :class:`~krang_dyn.viz.scene.Scene`; the view as :func:`scene_commands`.
    The file is replaced atomically (:func:`krang_dyn.files.atomic_write`).  Returns the path.
    """
    scene = Scene(robot, urdf_path, geometry=geometry, ground=ground, opacity=opacity)
    commands = scene_commands(
        scene,
        playback,
        q,
        speed=speed,
        fps=fps,
        camera=camera,
        background=background,
        grid=grid,
        repetitions=repetitions,
    )
    path = Path(path)
    write_text(path, html_document(commands, title=f"{robot.model.name or 'robot'} - krang-dyn"))
    return path
