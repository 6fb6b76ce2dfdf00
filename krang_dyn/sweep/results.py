"""Sharded results of a sweep: one Parquet file per finished run, then one table.

Layout of a results folder::

    sweep.json                  the sweep's description (recognises the sweep on resume)
    sweep.lock                  held by the sweep writing into the folder (see :meth:`ResultStore.lock`)
    shards/run-000017.parquet   one row: run, seed, every parameter, the verdict
    results.parquet             all stored rows, sorted by run (written by :meth:`ResultStore.table`)

Every file is written atomically (:mod:`krang_dyn.files`), so an interruption
leaves whole files and at most a hidden temporary one.  A shard is still not
trusted for being there: it counts as stored only if it reads, holds one row
whose ``run`` and ``seed`` are its run's, and carries this sweep's
*fingerprint* (a hash of the description, in the file's metadata).  One that
does not is *damaged* (a disk fault, a file copied from another sweep, an edit):
it is left out of the table and computed again on resume.  Any other file in
``shards/`` is refused by name: the folder holds one sweep's shards and nothing
else.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import re
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

from krang_dyn import extras
from krang_dyn.errors import InvalidInputError
from krang_dyn.files import TEMPORARY, atomic_write, write_new
from krang_dyn.sweep.space import Run

extras.require("sweep", __name__)  # before pandas: a missing extra is a named error with its pip line
import pandas as pd  # noqa: E402
import pyarrow as pa  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

TABLE = "results.parquet"
MANIFEST = "sweep.json"
LOCK = "sweep.lock"
FINGERPRINT = b"krang_dyn.sweep.fingerprint"
"""Key of the fingerprint in a shard's Parquet metadata."""

_SHARD = re.compile(r"^run-(?P<run>[0-9]{6,})\.parquet$")


class ResultStore:
    """A sweep's results folder (created if missing).

    Args:
        directory: the folder.
        description: JSON-able description of the sweep (scenario name, space);
            a folder holding another sweep's results is refused.

    Attributes:
        fingerprint: hex SHA-256 of the description (as stored in ``sweep.json``).
        damaged: run number -> why its shard was not taken, from the last :meth:`done` or :meth:`table`.

    Raises:
        InvalidInputError: ``argument="results_dir"``: the folder holds another
            sweep, or its ``sweep.json`` cannot be read.
    """

    def __init__(self, directory: str | os.PathLike, description: Mapping) -> None:
        self.directory = Path(directory)
        self.shards = self.directory / "shards"
        self.shards.mkdir(parents=True, exist_ok=True)
        text = json.dumps(description, indent=1, sort_keys=True)
        self.fingerprint = hashlib.sha256(text.encode()).hexdigest()
        self.damaged: dict[int, str] = {}
        manifest = self.directory / MANIFEST
        if manifest.exists() or not write_new(manifest, text.encode()):  # of two new sweeps, one writes it
            stored = _read_manifest(manifest)
            if stored != json.loads(text):
                raise InvalidInputError(
                    "results_dir",
                    f"a folder of this sweep or a new one ({text})",
                    f"{self.directory} holding {json.dumps(stored, sort_keys=True)}",
                )

    def shard(self, run: int) -> Path:
        """Path of run ``run``'s shard."""
        return self.shards / f"run-{run:06d}.parquet"

    @contextlib.contextmanager
    def lock(self) -> Iterator[None]:
        """Hold the folder for one writer while inside; a second holder is refused.

        The lock is the operating system's (``flock`` on ``sweep.lock``): the
        kernel drops it when the holding process ends, however it ends, so a
        sweep that crashed leaves nothing to clean up.  While it is held,
        temporary files that interrupted writes left in ``shards/`` are
        removed (no writer can be using them).

        Raises:
            InvalidInputError: ``argument="results_dir"``: another sweep (this
                process or another) is writing into the folder.
        """
        import fcntl  # POSIX; krang-dyn runs on Linux and macOS

        stream = open(self.directory / LOCK, "a+")  # held open for the whole block
        try:
            try:
                fcntl.flock(stream.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                stream.seek(0)
                holder = stream.read().strip() or "another process"
                raise InvalidInputError(
                    "results_dir",
                    "a folder no other sweep is writing into",
                    f"{self.directory}, held by {holder}",
                    detail="wait for that sweep to end, or use another folder",
                ) from None
            stream.seek(0)
            stream.truncate()
            stream.write(f"process {os.getpid()} on {os.uname().nodename}\n")
            stream.flush()
            for path in self.shards.iterdir():
                match = TEMPORARY.match(path.name)
                if match and _SHARD.match(match["name"]):
                    path.unlink(missing_ok=True)
            yield
        finally:
            stream.close()  # closing drops the flock

    def shard_files(self, runs: Sequence[Run] | None = None) -> dict[int, Path]:
        """The shard files by run number (not yet verified).

        Raises:
            InvalidInputError: ``argument="results_dir"``: a file in ``shards/``
                that is no shard of this sweep (another name, or a run number
                beyond ``runs``); temporary files of writes in progress are skipped.
        """
        count = None if runs is None else len(runs)
        found: dict[int, Path] = {}
        for path in sorted(self.shards.iterdir()):
            match = _SHARD.match(path.name)
            if match and path.is_file() and (count is None or int(match["run"]) < count):
                found[int(match["run"])] = path
                continue
            temporary = TEMPORARY.match(path.name)
            if temporary and _SHARD.match(temporary["name"]):
                continue
            expected = "run-NNNNNN.parquet" if count is None else f"run-NNNNNN.parquet for runs 0 to {count - 1}"
            raise InvalidInputError(
                "results_dir",
                f"only this sweep's shards in {self.shards} ({expected})",
                f"a foreign file {path.name!r}",
                detail="move it out of the folder: a sweep's folder holds its own files only",
            )
        return found

    def _verified(self, path: Path, run: int, seed: int | None) -> bytes | None:
        """The bytes of ``path`` if it is a whole shard of run ``run`` (and ``seed``) of this sweep, else None."""
        try:
            data = path.read_bytes()
            table = pq.read_table(pa.BufferReader(data))
        except Exception as error:  # noqa: BLE001 -- damaged bytes make pyarrow raise many kinds
            self.damaged[run] = f"unreadable ({type(error).__name__}: {error})"
            return None
        metadata = table.schema.metadata or {}
        if metadata.get(FINGERPRINT) != self.fingerprint.encode():
            self.damaged[run] = "not this sweep's (its fingerprint differs or is missing)"
            return None
        if table.num_rows != 1 or "run" not in table.column_names or "seed" not in table.column_names:
            self.damaged[run] = f"{table.num_rows} rows, columns {table.column_names[:4]}...: not one run's row"
            return None
        stored_run, stored_seed = table.column("run")[0].as_py(), table.column("seed")[0].as_py()
        if stored_run != run or (seed is not None and stored_seed != seed):
            self.damaged[run] = f"it holds run {stored_run} with seed {stored_seed}, not run {run} with seed {seed}"
            return None
        return data

    def _stored(self, runs: Sequence[Run] | None) -> dict[int, bytes]:
        seeds = None if runs is None else {run.run: run.seed for run in runs}
        self.damaged = {}
        stored = {}
        for number, path in self.shard_files(runs).items():
            data = self._verified(path, number, None if seeds is None else seeds[number])
            if data is not None:
                stored[number] = data
        return stored

    def done(self, runs: Sequence[Run] | None = None) -> set[int]:
        """Numbers of the runs whose shard is stored and verified (see the module).

        Args:
            runs: the sweep's runs: their seeds are checked too, and a file of a
                run number beyond them is refused.  None: the shards' own run numbers.

        The shards that fail are listed in :attr:`damaged`.
        """
        return set(self._stored(runs))

    def write(self, row: Mapping[str, object]) -> Path:
        """Store one run's row (it must have ``"run"``), with this sweep's fingerprint; atomic."""
        path = self.shard(int(row["run"]))  # type: ignore[call-overload]
        table = pa.Table.from_pandas(pd.DataFrame([dict(row)]), preserve_index=False)
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), FINGERPRINT: self.fingerprint.encode()})
        with atomic_write(path) as stream:
            pq.write_table(table, stream)
        return path

    def table(self, runs: Sequence[Run] | None = None) -> pd.DataFrame:
        """Every stored, verified row in one table sorted by run; also written as ``results.parquet``.

        ``runs`` as in :meth:`done`; damaged shards are left out (listed in :attr:`damaged`).
        """
        stored = self._stored(runs)
        if not stored:
            return pd.DataFrame()
        table = pd.concat(
            [pd.read_parquet(io.BytesIO(stored[number]), engine="pyarrow") for number in sorted(stored)],
            ignore_index=True,
        )
        table = table.sort_values("run", kind="stable").reset_index(drop=True)
        with atomic_write(self.directory / TABLE) as stream:
            table.to_parquet(stream, engine="pyarrow", index=False)
        return table


def _read_manifest(path: Path) -> object:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise InvalidInputError(
            "results_dir",
            f"a readable {MANIFEST} (the sweep's description)",
            f"{path}: {type(error).__name__}: {error}",
            detail=f"remove {path} to resume: the shards carry their sweep's fingerprint, "
            "so this sweep's are kept and any other's computed again",
        ) from None
