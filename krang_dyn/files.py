"""Saving a file so that a fault leaves the old file or the new one, never a broken one.

Every file krang-dyn writes (results, tables, manifests, HTML pages, figures)
goes through :func:`atomic_write`: the bytes go to a temporary file in the
target's folder, which is flushed, synced to the disk and then renamed over the
target.  A rename within one folder is atomic on POSIX file systems, so a full
disk, a crash or an error half-way through leaves the previous file as it was
(and at most a hidden temporary file, ``.<name>.<random>.tmp``, which
:data:`TEMPORARY` recognises); the new file, once there, is complete.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from krang_dyn.errors import InvalidInputError

TEMPORARY = re.compile(r"^\.(?P<name>.+)\.[0-9a-f]{16}\.tmp$")
"""The name of a temporary file :func:`atomic_write` makes for the file ``name`` (group ``name``)."""


def temporary_name(path: Path) -> Path:
    """A new temporary path beside ``path``, matching :data:`TEMPORARY`."""
    return path.with_name(f".{path.name}.{secrets.token_hex(8)}.tmp")


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "wb", **open_kwargs: Any) -> Iterator[IO[Any]]:
    """Open a temporary file to write ``path``; on success it replaces ``path`` (see the module).

    Args:
        path: the file to write (its folder must exist).
        mode: ``"wb"`` (bytes) or ``"w"`` (text).
        open_kwargs: for :func:`open` in text mode (``encoding``, ``newline``).

    Yields:
        The open temporary file.  When the ``with`` block ends without an
        exception it is flushed, synced and renamed to ``path``; when the block
        or any of these steps raises, it is removed and ``path`` is untouched.
    """
    if mode not in ("wb", "w"):
        raise InvalidInputError("mode", "'wb' or 'w'", repr(mode))
    target = Path(path)
    temporary = temporary_name(target)
    # O_EXCL: never write through a file that is already there; mode 0o666 lets the umask decide,
    # as for any file this process creates.
    descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
    try:
        with open(descriptor, mode, **open_kwargs) as stream:
            yield stream
            stream.flush()
            os.fsync(stream.fileno())
        with contextlib.suppress(FileNotFoundError):  # a file written over keeps its permissions
            os.chmod(temporary, stat.S_IMODE(os.stat(target).st_mode))
        os.replace(temporary, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        raise
    _sync_folder(target.parent)


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`atomic_write`); return the path."""
    with atomic_write(path) as stream:
        stream.write(data)
    return Path(path)


def write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (:func:`atomic_write`); return the path."""
    return write_bytes(path, text.encode(encoding))


def write_new(path: str | os.PathLike, data: bytes) -> bool:
    """Write ``data`` to ``path`` atomically unless a file is there already; True if written.

    Of several processes creating the same file at once exactly one writes it, whole
    (a hard link of a synced temporary file, which fails where a file exists); the
    others find its contents, never a mixture.
    """
    target = Path(path)
    temporary = temporary_name(target)
    try:
        with open(temporary, "xb") as stream:
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())
        try:
            os.link(temporary, target)
        except FileExistsError:
            return False
        except OSError:  # a file system without hard links: the next best, a rename if still absent
            if target.exists():
                return False
            os.replace(temporary, target)
    finally:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
    _sync_folder(target.parent)
    return True


def _sync_folder(folder: Path) -> None:
    """Sync the folder's entry list, so that the rename itself survives a power cut (POSIX only)."""
    try:
        descriptor = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:  # not possible on this platform (Windows) or file system
        return
    try:
        with contextlib.suppress(OSError):
            os.fsync(descriptor)
    finally:
        os.close(descriptor)
