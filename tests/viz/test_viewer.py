"""The meshcat viewer without a browser: server binding and lifetime, HTML export, scene content."""

from __future__ import annotations

import base64
import json
import re
import socket
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

import krang
from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.viz import html_export as meshcat_html
from krang_dyn.viz import playback as playbacks
from krang_dyn.viz import scene as scenes
from krang_dyn.viz import server as meshcat_server
from tests.pixels import project


@pytest.fixture(scope="module")
def scene(robot):
    return scenes.Scene(robot, krang.URDF_PATH)


def _playback(robot, count: int = 12) -> playbacks.Playback:
    time_s = np.linspace(0.0, 1.1, count)
    q = np.array([robot.configuration({**krang.POSES["home"], "x0": 0.2 * t, "q_w": 0.2 * t}) for t in time_s])
    reactions = np.tile([[1.0, 0.0, 700.0], [1.0, 0.0, 710.0]], (count, 1, 1))
    wrenches = np.zeros((count, 2, 6))
    wrenches[:, 0, 2] = -20.0
    return playbacks.make_playback(time_s, q, reactions, wrenches)


# -- server -------------------------------------------------------------------------------


def _listening(port: int) -> list[tuple[str, str]]:
    """(table, local address hex) of every LISTEN socket on ``port`` in this network namespace."""
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            address, hex_port = fields[1].rsplit(":", 1)
            if int(hex_port, 16) == port and fields[3] == "0A":  # 0A: TCP_LISTEN
                found.append((table, address))
    return found


def _port(url: str) -> int:
    return int(re.search(r":(\d+)(/|$)", url).group(1))


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/net/tcp")
def test_server_listens_on_loopback_only_and_close_ends_it(robot):
    with meshcat_server.Viewer(robot, krang.URDF_PATH) as live:
        assert live.url.startswith("http://127.0.0.1:")
        assert live.zmq_url.startswith("tcp://127.0.0.1:")
        process = live._process
        for url in (live.url, live.zmq_url):
            sockets = _listening(_port(url))
            assert sockets, f"nothing listens on {url}"
            # 0100007F is 127.0.0.1 in /proc's little-endian hex; nothing on 0.0.0.0 or IPv6.
            assert sockets == [("/proc/net/tcp", "0100007F")], sockets
        assert process.poll() is None
        live.display(robot.configuration(krang.POSES["lean"]))
    assert process.poll() is not None, "closing the viewer must end the server process"
    with pytest.raises(OSError):
        socket.create_connection(("127.0.0.1", _port(live.url)), timeout=1).close()
    with pytest.raises(RuntimeError, match="closed"):
        live.display(robot.configuration())
    live.close()  # idempotent


def test_live_scene_exports_through_the_server(robot):
    with meshcat_server.Viewer(robot, krang.URDF_PATH) as live:
        live.animate(_playback(robot))
        html = live.static_html()
    # meshcat's own export: its JavaScript inlined, the scene (with the animation) as data.
    assert "new MeshCat.Viewer" in html and meshcat_html.meshcat_javascript().strip() in html
    assert "data:application/octet-binary;base64," in html
    assert not re.search(r"<script[^>]*\bsrc\s*=", html)


# -- the server survives its clients -------------------------------------------------------
# Each bad client below, on meshcat's own bridge, left every later display without a reply.


@pytest.fixture(scope="module")
def live_viewer(robot):
    with meshcat_server.Viewer(robot, krang.URDF_PATH, geometry=False, reply_timeout=20.0) as live:
        yield live


def _still_serves(live, robot):
    """Displays and the scene export still work (each reply checked by the viewer)."""
    for pose in ("lean", "home"):
        live.display(robot.configuration(krang.POSES[pose]))
    assert "new MeshCat.Viewer" in live.static_html()


def _websocket_handshake(port: int) -> socket.socket:
    import os

    connection = socket.create_connection(("127.0.0.1", port), timeout=10)
    key = base64.b64encode(os.urandom(16)).decode()
    connection.sendall(
        f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
        f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n".encode()
    )
    assert connection.recv(12) == b"HTTP/1.1 101"  # switched to the websocket protocol
    return connection


def test_a_browser_that_leaves_right_after_the_handshake_does_not_wedge_it(live_viewer, robot):
    for _ in range(3):
        _websocket_handshake(_port(live_viewer.url)).close()
        _still_serves(live_viewer, robot)


def test_a_browser_that_sends_junk_and_leaves_does_not_wedge_it(live_viewer, robot):
    connection = _websocket_handshake(_port(live_viewer.url))
    connection.sendall(b"\x81\x85" + b"\x00" * 4 + b"junk!")  # a masked text frame "junk!"
    _still_serves(live_viewer, robot)
    connection.close()
    _still_serves(live_viewer, robot)


@pytest.mark.parametrize("which", ["web", "zmq"])
def test_junk_tcp_bytes_do_not_wedge_it(live_viewer, robot, which):
    port = _port(live_viewer.url if which == "web" else live_viewer.zmq_url)
    rng = np.random.default_rng(7)
    for size in (1, 64, 5000):
        with socket.create_connection(("127.0.0.1", port), timeout=10) as connection:
            connection.sendall(rng.bytes(size))
    _still_serves(live_viewer, robot)


@pytest.mark.parametrize(
    "frames",
    [
        [b"\xff\xfe"],
        [b""],
        [b"set_transform"],
        [b"set_transform", b"\xff", b"x"],
        [b"set_object", b"/meshcat/x", b"not msgpack \xc1"],
        [b"set_object", b"/meshcat/x", umsgpack.packb([1, 2])],
        [b"wait"],
        [b"capture_image"],
        [b"frobnicate"],
        [b"url", b"extra"],
        [b"get_scene", b"", b""],
    ],
    ids=lambda frames: repr(frames)[:40],
)
def test_malformed_commands_get_an_error_reply_and_later_displays_work(live_viewer, robot, frames):
    import zmq

    client = zmq.Context.instance().socket(zmq.REQ)
    client.setsockopt(zmq.RCVTIMEO, 20000)
    client.setsockopt(zmq.LINGER, 0)
    try:
        client.connect(live_viewer.zmq_url)
        client.send_multipart(frames)
        assert client.recv().startswith(b"error: ")
    finally:
        client.close()
    _still_serves(live_viewer, robot)


def test_a_client_that_leaves_before_its_reply_does_not_wedge_it(live_viewer, robot):
    import zmq

    client = zmq.Context.instance().socket(zmq.REQ)
    client.setsockopt(zmq.LINGER, 0)
    client.connect(live_viewer.zmq_url)
    client.send_multipart([b"get_scene"])
    client.close()
    _still_serves(live_viewer, robot)


def test_a_display_to_a_dead_server_fails_at_once_naming_it(robot):
    import signal

    from krang_dyn.errors import ViewerError

    # A reply timeout no test would wait for: the error must come from seeing the process ended.
    live = meshcat_server.Viewer(robot, krang.URDF_PATH, geometry=False, reply_timeout=3600.0)
    try:
        live._process.send_signal(signal.SIGKILL)
        live._process.wait(timeout=30)
        for call in (lambda: live.display(robot.configuration()), live.static_html):
            with pytest.raises(ViewerError) as caught:
                call()
            assert caught.value.status == -signal.SIGKILL and caught.value.url == live.zmq_url
    finally:
        live.close()


def test_a_refused_command_is_a_named_error(live_viewer):
    from krang_dyn.errors import ViewerError

    with pytest.raises(ViewerError, match="refused"):
        live_viewer._send_all([_Wait()])


class _Wait:
    """meshcat's "wait for a browser", a command this server does not take."""

    def lower(self):
        return {"type": "wait"}


# -- HTML export --------------------------------------------------------------------------


def _commands_of(html: str) -> list[dict]:
    payload = re.search(r"var commands = (\[.*?\]);", html, re.S).group(1)
    return [umsgpack.unpackb(base64.b64decode(item)) for item in json.loads(payload)]


def test_everything_is_drawn_under_the_robots_own_name(robot):
    original = robot.model.name
    assert original == "krang"  # what Krang's URDF calls the robot
    try:
        robot.model.name = "other robot"
        renamed = scenes.Scene(robot, krang.URDF_PATH)
        robot.model.name = ""
        nameless = scenes.Scene(robot, krang.URDF_PATH)
    finally:
        robot.model.name = original
    assert (renamed.root, nameless.root) == ("other_robot", "robot")
    paths = {c.lower()["path"] for c in renamed.objects()}
    assert paths and all(p.startswith("/meshcat/other_robot/") for p in paths)
    assert all(p.startswith("other_robot/") for p in renamed.frame(robot.configuration()))


def test_exported_html_is_self_contained(robot, tmp_path):
    path = meshcat_html.export_html(robot, krang.URDF_PATH, tmp_path / "out.html", _playback(robot), fps=10)
    html = path.read_text()
    assert meshcat_html.meshcat_javascript() in html  # meshcat's bundle inlined, not referenced
    # Nothing is loaded from anywhere: no src/href attributes, no URLs other than XML namespaces.
    assert not re.search(r"<(script|link|img|iframe)[^>]*(src|href)\s*=", html, re.I)
    urls = set(re.findall(r"https?://[^\s\"')<>]+", html))
    assert all(url.startswith("http://www.w3.org/") for url in urls), urls
    commands = _commands_of(html)
    kinds = [c["type"] for c in commands]
    assert kinds.count("set_animation") == 1 and kinds[-1] == "set_animation"
    paths = {c["path"] for c in commands if c["type"] == "set_object"}
    geometry = [p for p in paths if p.startswith("/meshcat/krang/robot/")]
    assert len(geometry) == len(scenes.Scene(robot, krang.URDF_PATH).geometry_model.geometryObjects)
    for marker in (
        "ground",
        "com/point",
        "com/ground",
        "contacts/left",
        "contacts/right",
        "arrows/ground_left/shaft",
        "arrows/force_left/head",
        "arrows/torque_right/shaft",
    ):
        assert f"/meshcat/krang/{marker}" in paths
    clips = commands[-1]["animations"]
    assert {clip["path"] for clip in clips} >= set(geometry)
    # 1.1 s at 10 frames per second, real time: frames 0 .. 11.
    keys = clips[0]["clip"]["tracks"][0]["keys"]
    assert [k["time"] for k in keys] == list(range(12))


def test_html_without_geometry_keeps_markers(robot, tmp_path):
    html = meshcat_html.export_html(robot, krang.URDF_PATH, tmp_path / "out.html", geometry=False).read_text()
    paths = {c["path"] for c in _commands_of(html) if c["type"] == "set_object"}
    assert not any(p.startswith("/meshcat/krang/robot/") for p in paths)
    assert "/meshcat/krang/com/point" in paths


def test_cli_writes_html(robot, tmp_path):
    from krang import cli

    playback = _playback(robot)
    result = tmp_path / "result.npz"
    np.savez(result, time=playback.time, q=playback.q, ground_reactions=playback.ground_reactions)
    out = tmp_path / "view.html"
    assert cli.main(["view", str(result), "--html", str(out), "--speed", "0.5"]) == 0
    animation = _commands_of(out.read_text())[-1]
    keys = animation["animations"][0]["clip"]["tracks"][0]["keys"]
    assert len(keys) == int(1.1 / 0.5 * 30) + 1  # half speed: 2.2 s of animation at 30 fps
    assert cli.main(["view", str(tmp_path / "missing.npz"), "--html", str(out)]) == 2


# -- scene content --------------------------------------------------------------------------


def test_markers_sit_where_the_model_says(robot, scene):
    q = robot.configuration({**krang.POSES["lean"], "x0": 0.5, "y0": -0.3, "psi": 0.8})
    reactions = np.array([[10.0, 0.0, 600.0], [-10.0, 5.0, 650.0]])
    transforms = scene.frame(q, reactions, np.zeros((2, 6)))
    com = pin.centerOfMass(robot.model, robot.model.createData(), q)
    assert np.allclose(transforms["krang/com/point"][:3, 3], com)
    assert np.allclose(transforms["krang/com/ground"][:3, 3], [com[0], com[1], 0.0])
    contacts = scene.contact_points(q)
    centre = np.array([0.5, -0.3, 0.0])
    lateral = np.array([-np.sin(0.8), np.cos(0.8), 0.0])  # y0 axis in the world
    assert np.allclose(contacts[0], centre + lateral * robot.track_width / 2)
    assert np.allclose(contacts[1], centre - lateral * robot.track_width / 2)
    # The ground arrow starts at the contact, points along the force rotated into the world, scaled.
    heading = np.array([[np.cos(0.8), -np.sin(0.8), 0], [np.sin(0.8), np.cos(0.8), 0], [0, 0, 1]])
    base = transforms["krang/arrows/ground_right"]
    assert np.allclose(base[:3, 3], contacts[1])
    direction = heading @ reactions[1]
    assert np.allclose(base[:3, 1], direction / np.linalg.norm(direction))
    shaft = transforms["krang/arrows/ground_right/shaft"]
    assert np.isclose(shaft[1, 1], np.linalg.norm(direction) * scene.ground_scale)
    # Zero wrenches draw nothing.
    assert np.allclose(transforms["krang/arrows/force_left/shaft"][:3, :3], 0.0, atol=1e-8)


def test_geometry_follows_pinocchio(robot, scene):
    q = robot.configuration(krang.POSES["arms_forward"])
    transforms = scene.frame(q)
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    geometry_data = pin.GeometryData(scene.geometry_model)
    pin.updateGeometryPlacements(robot.model, data, scene.geometry_model, geometry_data)
    for obj, placement in zip(scene.geometry_model.geometryObjects, geometry_data.oMg):
        assert np.allclose(transforms[f"krang/robot/{obj.name}"][:3, 3], placement.translation)


def test_frames_run_at_the_requested_speed(robot, scene):
    playback = _playback(robot)
    frames = list(scene.frames(playback, speed=2.0, fps=10.0))
    assert [round(t, 9) for t, _ in frames] == [k / 10 for k in range(6)]  # 1.1 s at 2x: 0.55 s


def test_camera_projection_centres_the_target():
    camera = scenes.Camera(position=(3.0, 0.0, 1.0), target=(0.0, 0.0, 1.0))
    assert np.allclose(project(camera, [[0.0, 0.0, 1.0]], 800, 600), [[400.0, 300.0]])
    right, up = project(camera, [[0.0, 1.0, 1.0], [0.0, 0.0, 2.0]], 800, 600)
    assert right[0] > 400 and up[1] < 300  # seen from +x (looking along -x, z up), +y is to the right


@pytest.mark.parametrize(
    "kwargs, error, argument",
    [
        ({"time": [0.0, 1.0], "q": np.zeros((3, 4))}, InvalidInputError, "q"),
        ({"time": [1.0, 0.0], "q": np.zeros((2, 4))}, InvalidInputError, "time"),
        ({"time": [0.0, np.nan], "q": np.zeros((2, 4))}, InvalidInputError, "time"),
        (
            {"time": [0.0, 1.0], "q": np.zeros((2, 4)), "ground_reactions": np.zeros((2, 3))},
            InvalidInputError,
            "ground_reactions",
        ),
        ({"time": [0.0, 1.0], "q": [["a", "b"]] * 2}, InvalidTypeError, "q"),
    ],
)
def test_bad_playback(kwargs, error, argument):
    with pytest.raises(error) as caught:
        playbacks.make_playback(kwargs.pop("time"), kwargs.pop("q"), **kwargs)
    assert caught.value.argument == argument


def test_bad_result_files(tmp_path):
    with pytest.raises(InvalidInputError) as caught:
        playbacks.load_result(tmp_path / "absent.npz")
    assert caught.value.argument == "path"
    np.savez(tmp_path / "partial.npz", time=np.zeros(2))
    with pytest.raises(InvalidInputError) as caught:
        playbacks.load_result(tmp_path / "partial.npz")
    assert "'q'" in caught.value.got


def test_bad_scene_arguments(robot):
    with pytest.raises(TypeError, match="robot"):
        scenes.Scene("krang", krang.URDF_PATH)
    with pytest.raises(ValueError, match="urdf_path"):
        scenes.Scene(robot, "/nonexistent.urdf")
    with pytest.raises(ValueError, match="opacity"):
        scenes.Scene(robot, krang.URDF_PATH, opacity=2.0)
    with pytest.raises(ValueError, match="background"):
        scenes.view_commands(background=(2.0, 0.0, 0.0))


def test_reads_the_simulator_format(robot, tmp_path):
    # A simulation result, read through its schema: ground forces split per direction become (T, 2, 3).
    from krang_dyn.sim.simulate import simulate

    result = simulate(robot, robot.configuration(krang.POSES["home"]), duration=0.005, progress=False)
    loaded = playbacks.load_result(result.save_npz(tmp_path / "sim"), nq=robot.model.nq)
    assert np.allclose(loaded.time, result.t) and np.allclose(loaded.q, result.q)
    assert loaded.ground_reactions.shape == (len(result.t), 2, 3)
    np.testing.assert_array_equal(loaded.ground_reactions[:, :, 2], result.normal)
    np.testing.assert_array_equal(loaded.ground_reactions[:, :, 0], result.longitudinal)
    assert loaded.ee_wrenches is None
