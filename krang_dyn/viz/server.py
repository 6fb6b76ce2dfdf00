"""A live meshcat view of a robot scene, on a server that listens on 127.0.0.1 only.

:class:`Viewer` starts meshcat's ZMQ/websocket server in a child process
(``python -m krang_dyn.viz.server --serve``), sends it the commands of a
:class:`krang_dyn.viz.scene.Scene`, and shows configurations or plays results in
the browser at :attr:`Viewer.url`.  meshcat's own launcher binds its web
server on every interface; this child binds both of its sockets to the
loopback address.  :meth:`Viewer.close` (or leaving its ``with`` block) ends
the child; so does this process's exit, and the child stops by itself if this
process dies without closing it.

The server survives its clients: a command it cannot use (not UTF-8, wrong frames,
data that is not msgpack, an unknown command or one that would make it wait for a
browser) gets an ``error: ...`` reply at once instead of none, and a browser
connection that closes, at any moment, is dropped from the ones it writes to.  The
viewer checks each reply, asks again when one is late (libzmq can send a reply to
the wrong peer after junk bytes from a client that left), and raises
:class:`~krang_dyn.errors.ViewerError` at once for a server that has ended, after
``reply_timeout`` for one that does not answer.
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

from krang_dyn import checks
from krang_dyn.errors import InvalidTypeError, ViewerError
from krang_dyn.model.robot import WheeledRobot
from krang_dyn.viz.html_export import animation, checked_repetitions, pack
from krang_dyn.viz.playback import Playback, check_loads
from krang_dyn.viz.scene import Camera, Scene, view_commands

LOOPBACK = "127.0.0.1"
POLL_INTERVAL = 0.05
"""Seconds between two looks at the server process while waiting for its reply."""
FIRST_RETRY = 0.25
"""Seconds without a reply after which a request is sent again (then after twice as long, and so on)."""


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
        reply_timeout: seconds to wait for the server's reply to one command.

    Raises:
        RuntimeError: the server did not start.
        ViewerError: the server ended, did not answer or refused a command.
    """

    def __init__(
        self,
        robot: WheeledRobot,
        urdf_path: str | os.PathLike,
        *,
        geometry: bool = True,
        ground: bool = True,
        opacity: float = 1.0,
        camera: Camera | None = None,
        background: tuple[float, float, float] | None = None,
        grid: bool = True,
        startup_timeout: float = 30.0,
        reply_timeout: float = 30.0,
    ) -> None:
        self.reply_timeout = checks.positive(reply_timeout, "reply_timeout")
        startup_timeout = checks.positive(startup_timeout, "startup_timeout")
        self.scene = Scene(robot, urdf_path, geometry=geometry, ground=ground, opacity=opacity)
        view = view_commands(camera, background, grid)  # checked before a server is started for it
        self._process, self.zmq_url, self.url = _start_server(startup_timeout)
        self._finalizer = weakref.finalize(self, _stop_server, self._process)
        try:
            self._socket = _connect(self.zmq_url)
            self._send_all(self.scene.objects() + view)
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

    def display(
        self, q: np.ndarray, ground_reactions: ArrayLike | None = None, ee_wrenches: ArrayLike | None = None
    ) -> None:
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

        if not isinstance(playback, Playback):
            raise InvalidTypeError("playback", "a Playback", type(playback).__name__)
        repetitions = checked_repetitions(repetitions)
        self._send_all([SetAnimation(animation(self.scene, playback, speed, fps), play=True, repetitions=repetitions)])

    def static_html(self) -> str:
        """The server's current scene as a self-contained HTML page (meshcat's export)."""
        return self._request([b"get_scene"]).decode("utf-8")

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
        for command in commands:
            data = command.lower()
            reply = self._request([data["type"].encode("utf-8"), data.get("path", "").encode("utf-8"), pack(command)])
            if reply != b"ok":
                raise ViewerError(
                    f"refused a {data['type']} command: {reply[:300].decode('utf-8', 'replace')}", self.zmq_url
                )

    def _request(self, frames: list[bytes]) -> bytes:
        """Send one request and return the reply.

        Raises:
            ViewerError: the viewer is closed, the server has ended (at once) or did not
                answer within :attr:`reply_timeout`.
        """
        if self._socket is None:
            raise ViewerError("the viewer is closed", self.zmq_url, self._process.poll())
        self._check_running()
        self._socket.send_multipart(frames)
        start = time.monotonic()
        retry = FIRST_RETRY
        while not self._socket.poll(int(POLL_INTERVAL * 1000)):
            self._check_running()
            waited = time.monotonic() - start
            if waited > self.reply_timeout:
                raise ViewerError(f"no reply in {self.reply_timeout:g} s", self.zmq_url)
            if waited > retry:
                # libzmq's REP socket can route a reply to another peer, one that sent it bytes that
                # are not ZMTP and left: ask again (every command is idempotent; the relaxed, correlated
                # socket drops a late reply to the first asking).
                self._socket.send_multipart(frames)
                retry *= 2
        return self._socket.recv()

    def _check_running(self) -> None:
        status = self._process.poll()
        if status is not None:
            raise ViewerError(
                f"the server process {self._process.pid} has ended (exit status {status}); open a new Viewer",
                self.zmq_url,
                status,
            )


def _connect(zmq_url: str) -> Any:
    """A ZMQ request socket connected to the server's ``zmq_url``.

    Relaxed: a request that got no reply may be sent again (a late reply to the first
    asking is told apart and dropped).
    """
    import zmq

    socket: Any = zmq.Context.instance().socket(zmq.REQ)
    socket.setsockopt(zmq.REQ_RELAXED, 1)
    socket.setsockopt(zmq.REQ_CORRELATE, 1)
    socket.setsockopt(zmq.LINGER, 0)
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
    process = subprocess.Popen(
        [sys.executable, "-u", "-m", "krang_dyn.viz.server", "--serve"],
        stdout=subprocess.PIPE,
        stderr=errors,
        stdin=subprocess.DEVNULL,
        start_new_session=True,
    )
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


def _refusal(frames: list[bytes], commands: Sequence[str], scene_commands: Sequence[str]) -> bytes | None:
    """The error reply to a request the server cannot use, or ``None`` for a good one.

    ``commands`` are those served; ``scene_commands`` those that carry (command, path, msgpack data).
    """
    import umsgpack

    if not frames:
        return b"error: an empty request"
    try:
        command = frames[0].decode("utf-8")
    except UnicodeDecodeError:
        return b"error: the command is not UTF-8 text"
    if command not in commands:
        return f"error: unknown command {command[:40]!r}; this server takes {', '.join(commands)}".encode()
    if command not in scene_commands:
        return None if len(frames) == 1 else f"error: {command} takes 1 frame, got {len(frames)}".encode()
    if len(frames) != 3:
        return f"error: {command} takes 3 frames (command, path, data), got {len(frames)}".encode()
    try:
        frames[1].decode("utf-8")
    except UnicodeDecodeError:
        return b"error: the path is not UTF-8 text"
    try:
        data = umsgpack.unpackb(frames[2])
    except Exception:  # noqa: BLE001 -- umsgpack raises many kinds for damaged bytes
        return b"error: the data is not msgpack"
    if not isinstance(data, dict):
        return b"error: the data is not a msgpack map"
    return None


def _serve() -> None:
    """The server process: meshcat's ZMQ/websocket bridge, bound to 127.0.0.1 only.

    meshcat binds its ZMQ socket to the host it is given but starts its web
    server with ``app.listen(port)``, which listens on every interface; the
    listen call is wrapped here to pass the loopback address.  Its request
    handling and websocket writes are wrapped so that no client can leave the
    ZMQ socket without a reply (which would block it for every later client);
    see the module docstring.
    """
    import tornado.web
    from meshcat.servers import zmqserver
    from tornado.websocket import WebSocketClosedError

    # "wait" and "capture_image" hold the reply until a browser acts, which blocks every other client.
    served = ("url", "get_scene", *zmqserver.MESHCAT_COMMANDS)

    class BrowserHandler(zmqserver.WebSocketHandler):
        def open(self, *args, **kwargs):
            self.bridge.websocket_pool.add(self)
            try:
                self.bridge.send_scene(self)
            except WebSocketClosedError:  # gone right after the handshake
                self.bridge.websocket_pool.discard(self)

        def on_message(self, message):
            pass  # this server asks browsers for nothing (no captured images)

        def on_close(self):
            self.bridge.websocket_pool.discard(self)

    class LoopbackBridge(zmqserver.ZMQWebSocketBridge):
        def make_app(self):
            app = tornado.web.Application(
                [
                    (
                        r"/static/(.*)",
                        zmqserver.StaticFileHandlerNoCache,
                        {"path": zmqserver.VIEWER_ROOT, "default_filename": zmqserver.VIEWER_HTML},
                    ),
                    (r"/", BrowserHandler, {"bridge": self}),
                ]
            )
            listen = app.listen

            def loopback_listen(port, address=None, **kwargs):
                return listen(port, address=LOOPBACK, **kwargs)

            app.listen = loopback_listen  # type: ignore[method-assign]
            return app

        def handle_zmq(self, frames):
            try:
                reply = _refusal(frames, served, zmqserver.MESHCAT_COMMANDS)
                if reply is None:
                    # meshcat answers last in every branch: an exception means it has not answered
                    super().handle_zmq(frames)
                    return
            except Exception as error:  # noqa: BLE001 -- one bad command must not leave the socket unanswered
                reply = f"error: {type(error).__name__}: {error}"[:500].encode("utf-8", "replace")
            self.zmq_socket.send(reply)

        def forward_to_websockets(self, frames):
            for websocket in list(self.websocket_pool):
                try:
                    websocket.write_message(frames[2], binary=True)
                except WebSocketClosedError:
                    self.websocket_pool.discard(websocket)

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
    # The owner reads no more of stdout: anything printed later would fill the pipe and block the server.
    os.dup2(2, 1)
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
