"""argparse types of the ``krang-dyn`` command line: each refuses a bad value with a one-line reason.

argparse turns an :class:`argparse.ArgumentTypeError` into its usage message and exit status 2.
"""

from __future__ import annotations

import argparse
import math
import socket
from pathlib import Path
from urllib.parse import urlsplit

SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss")
"""Dask schedulers' address schemes that reach another process over TCP (``host:port`` alone is ``tcp``)."""
CONNECT_TIMEOUT = 5.0
"""Seconds to wait for a scheduler's port to accept a connection before refusing ``--address``."""


def number(low: float, high: float, *, low_open: bool = False, kind: type = float):
    """A finite ``kind`` in ``[low, high]`` (``(low, high]`` if ``low_open``)."""

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected {'an integer' if kind is int else 'a number'}, got {text!r}"
            ) from None
        if not math.isfinite(value) or value > high or value < low or (low_open and value == low):
            what = "an integer" if kind is int else "a number"
            raise argparse.ArgumentTypeError(f"expected {what} in {'(' if low_open else '['}{low}, {high}], got {text}")
        return value

    parse.__name__ = kind.__name__  # argparse names the type in its messages
    return parse


def output_folder(text: str) -> str:
    """A folder to write into: absent (it is made) or a folder, not a file."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} exists and is not a folder; name a folder (it is made if absent)")
    for parent in path.resolve().parents:
        if parent.exists():
            if not parent.is_dir():
                raise argparse.ArgumentTypeError(f"{str(parent)!r} is a file, so {text!r} cannot be a folder")
            break
    return text


def output_file(text: str) -> str:
    """A file to write: not a folder, in a folder that exists."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a folder; expected a file name")
    if not path.resolve().parent.is_dir():
        raise argparse.ArgumentTypeError(f"the folder of {text!r} does not exist; make it first or write elsewhere")
    return text


def existing_file(text: str) -> str:
    """A file that exists (to read, or to rewrite in place)."""
    if not Path(text).is_file():
        raise argparse.ArgumentTypeError(f"{text!r} is not an existing file")
    return text


def scheduler_address(text: str) -> str:
    """A Dask scheduler's address, ``scheme://host:port`` or ``host:port``, with something listening there."""
    url = urlsplit(text if "://" in text else f"tcp://{text}")
    try:
        port = url.port
    except ValueError:
        port = None
    if url.scheme not in SCHEDULER_SCHEMES or not url.hostname or port is None or url.path not in ("", "/"):
        raise argparse.ArgumentTypeError(
            f"expected a scheduler address such as tcp://127.0.0.1:8786 (schemes "
            f"{', '.join(SCHEDULER_SCHEMES)}), got {text!r}"
        )
    try:
        socket.create_connection((url.hostname, port), timeout=CONNECT_TIMEOUT).close()
    except OSError as error:
        raise argparse.ArgumentTypeError(
            f"nothing accepts connections at {text} ({error.strerror or error}); start "
            "a scheduler there (dask scheduler) or leave --address out for a local "
            "cluster"
        ) from None
    return text


def add_robot_options(parser: argparse.ArgumentParser, *, motor_mount: bool = True) -> None:
    """The options that describe a robot given by its URDF: wheels, root, locked joints (and motor mount)."""
    parser.add_argument(
        "--wheels", nargs="+", metavar="JOINT", help="the wheel joints: LEFT RIGHT, or with --root any number"
    )
    parser.add_argument(
        "--root",
        choices=("free_flyer", "planar"),
        help="a root joint for wheels anywhere in the tree (wheel-legged robots)",
    )
    parser.add_argument("--lock", nargs="+", metavar="JOINT", help="joints to hold at 0 (casters, ...)")
    if motor_mount:
        parser.add_argument(
            "--motor-mount", metavar="JOINT", help="the passive joint carrying the wheel motors of a balancing robot"
        )
