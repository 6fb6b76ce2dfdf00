"""A live meshcat view of a robot scene, on a server that listens on 127.0.0.1 only.

:class:`Viewer` starts meshcat's ZMQ/websocket server in a child process
(``python -m krang_dyn.viz.server --serve``), sends it the commands of a
:class:`krang_dyn.viz.scene.Scene`, and shows configurations or plays results in
the browser at :attr:`Viewer.url`.  meshcat's own launcher binds its web
server on every interface; this child binds both of its sockets to the
loopback address.  :meth:`Viewer.close` (or leaving its ``with`` block) ends
the child; so does this process's exit, and the child stops by itself if this
process dies without closing it.
"""

from __future__ import annotations

import atexit
import os
import subprocess
import sys
import tempfile
import time
import weakref
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from krang_dyn.errors import InvalidTypeError
from krang_dyn.model.robot import WheeledRobot
from krang_dyn.viz.html_export import animation, pack
from krang_dyn.viz.playback import Playback, check_loads
from krang_dyn.viz.scene import Camera, Scene, view_commands

LOOPBACK = "127.0.0.1"


class Viewer:
    """A live meshcat viewer on a loopback-only server (a child process).

    Use as a context manager, or call :meth:`close`, which ends the server::

        with Viewer(robot, urdf_path) as viewer:
            print(viewer.url)           # http://127.0.0.1:<port>/static/
            viewer.display(q)
            viewer.play(playback, speed=0.5)

    Args:
        robot, urdf_path, geometry, ground, opacity: as :class:`krang_dyn.viz.scene.Scene`.
        camera, background, grid: the view, as :func:`krang_dyn.viz.scene.view_commands`.
        startup_timeout: seconds to wait for the server to report its addresses.

    Raises:
        RuntimeError: the server did not start.
    """

    def __init__(self, robot: WheeledRobot, urdf_path: str | os.PathLike, *, geometry: bool = True,
                 ground: bool = True, opacity: float = 1.0, camera: Camera | None = None,
                 background: tuple[float, float, float] | None = None, grid: bool = True,
                 startup_timeout: float = 30.0) -> None:
        self.scene = Scene(robot, urdf_path, geometry=geometry, ground=ground, opacity=opacity)
        self._process, self.zmq_url, self.url = _start_server(startup_timeout)
        self._finalizer = weakref.finalize(self, _stop_server, self._process)
        try:
            self._socket = _connect(self.zmq_url)
            self._send_all(self.scene.objects() + view_commands(camera, background, grid))
            self.display(pin.neutral(self.scene.model))
        except BaseException:
            self.close()
            raise

    @property
    def server_pid(self) -> int:
        """Process id of the meshcat server."""
        return self._process.pid

    @property
    def closed(self) -> bool:
        """The server has ended and the socket is closed."""
        return self._process.poll() is not None and self._socket is None

    def display(self, q: np.ndarray, ground_reactions: ArrayLike | None = None,
                ee_wrenches: ArrayLike | None = None) -> None:
        """Show configuration ``q`` (shape ``(nq,)``) with optional loads.

        Args:
            q: configuration, shape ``(nq,)``.
            ground_reactions: shape ``(n_wheels, 3)`` [N, each wheel's contact frame], or None.
            ee_wrenches: shape ``(2, 6)`` [N; N m, world-aligned], or None
                (see :class:`krang_dyn.viz.playback.Playback`).
        """
        ground_reactions, ee_wrenches = check_loads(ground_reactions, ee_wrenches)
        self._send_all(self.scene.transform_commands(self.scene.frame(q, ground_reactions, ee_wrenches)))

    def play(self, playback: Playback, speed: float = 1.0, fps: float = 30.0) -> int:
        """Stream ``playback``; return the number of frames shown.

        ``speed`` is simulated seconds per wall-clock second (1 = real time), ``fps``
        frames per second.  Frames that fall behind the clock are skipped, so
        the timing stays right.
        """
        if not isinstance(playback, Playback):
            raise InvalidTypeError("playback", "a Playback", type(playback).__name__)
        start, shown = time.perf_counter(), 0
        for wall, transforms in self.scene.frames(playback, speed, fps):
            lag = time.perf_counter() - start - wall
            if lag > 1.0 / fps:
                continue
            if lag < 0:
                time.sleep(-lag)
            self._send_all(self.scene.transform_commands(transforms))
            shown += 1
        return shown

    def animate(self, playback: Playback, speed: float = 1.0, fps: float = 30.0, repetitions: int = 1) -> None:
        """Send ``playback`` as a meshcat animation: the browser plays it (with its own controls)."""
        from meshcat.commands import SetAnimation

        self._send_all([SetAnimation(animation(self.scene, playback, speed, fps), play=True,
                                     repetitions=int(repetitions))])

    def static_html(self) -> str:
        """The server's current scene as a self-contained HTML page (meshcat's export)."""
        self._socket.send(b"get_scene")
        return self._socket.recv().decode("utf-8")

    def close(self) -> None:
        """Disconnect and end the server process (idempotent)."""
        socket, self._socket = getattr(self, "_socket", None), None
        if socket is not None:
            socket.close(linger=0)
        self._finalizer()

    def __enter__(self) -> Viewer:
        """The viewer itself; leaving the block closes it."""
        return self

    def __exit__(self, *exc_info: object) -> None:
        """Close the viewer."""
        self.close()

    def _send_all(self, commands: Sequence) -> None:
        if self._socket is None:
            raise RuntimeError("the viewer is closed")
        for command in commands:
            data = command.lower()
            self._socket.send_multipart([data["type"].encode("utf-8"), data.get("path", "").encode("utf-8"),
                                         pack(command)])
            self._socket.recv()


def _connect(zmq_url: str) -> Any:
    """A ZMQ request socket connected to the server's ``zmq_url``."""
    import zmq

    socket: Any = zmq.Context.instance().socket(zmq.REQ)
    socket.setsockopt(zmq.RCVTIMEO, 30000)  # a dead server must not hang the caller forever
    socket.connect(zmq_url)
    return socket


_LIVE: weakref.WeakSet[subprocess.Popen] = weakref.WeakSet()


def _start_server(timeout: float) -> tuple[subprocess.Popen, str, str]:
    """Start the server child; return ``(process, zmq_url, web_url)`` once it has printed both addresses.

    It has ``timeout`` seconds to do so.

    Raises:
        RuntimeError: the child exited or was silent for ``timeout`` s (with its stderr).
    """
    errors = tempfile.TemporaryFile()
    process = subprocess.Popen([sys.executable, "-u", "-m", "krang_dyn.viz.server", "--serve"],
                               stdout=subprocess.PIPE, stderr=errors, stdin=subprocess.DEVNULL,
                               start_new_session=True)
    _LIVE.add(process)
    addresses: dict[str, str] = {}
    deadline = time.monotonic() + timeout
    assert process.stdout is not None  # stdout=PIPE above
    while len(addresses) < 2:
        line = process.stdout.readline().decode("utf-8", "replace").strip()
        if "=" in line:
            key, _, value = line.partition("=")
            addresses[key] = value
        if (not line and process.poll() is not None) or time.monotonic() > deadline:
            _stop_server(process)
            errors.seek(0)
            raise RuntimeError("the meshcat server did not start: " + errors.read().decode("utf-8", "replace")[-2000:])
    return process, addresses["zmq_url"], addresses["web_url"]


def _stop_server(process: subprocess.Popen) -> None:
    """End the server child (SIGTERM, then SIGKILL after 5 s); idempotent."""
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    if process.stdout is not None:
        process.stdout.close()


@atexit.register
def _stop_all() -> None:
    """At exit: end every server child still running."""
    for process in list(_LIVE):
        _stop_server(process)


def _serve() -> None:
    """The server process: meshcat's ZMQ/websocket bridge, bound to 127.0.0.1 only.

    meshcat binds its ZMQ socket to the host it is given but starts its web
    server with ``app.listen(port)``, which listens on every interface; the
    listen call is wrapped here to pass the loopback address.
    """
    from meshcat.servers import zmqserver

    class LoopbackBridge(zmqserver.ZMQWebSocketBridge):
        def make_app(self):
            app = super().make_app()
            listen = app.listen

            def loopback_listen(port, address=None, **kwargs):
                return listen(port, address=LOOPBACK, **kwargs)

            app.listen = loopback_listen
            return app

    bridge = LoopbackBridge(host=LOOPBACK)
    # If the owner dies without closing (SIGKILL, a crash), the server must not
    # outlive it: once this process is re-parented, stop.
    import tornado.ioloop

    parent = os.getppid()

    def stop_if_orphaned():
        if os.getppid() != parent:
            bridge.ioloop.stop()

    tornado.ioloop.PeriodicCallback(stop_if_orphaned, 500).start()
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    if sys.argv[1:] == ["--serve"]:
        _serve()
    else:
        print("usage: python -m krang_dyn.viz.server --serve   (the viewer's server process)", file=sys.stderr)
        sys.exit(2)
