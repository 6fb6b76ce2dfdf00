"""Sharded results of a sweep: one Parquet file per finished run, then one table.

Layout of a results folder::

    sweep.json                  the scenario's name and the space (recognises the sweep on resume)
    shards/run-000017.parquet   one row: run, seed, every parameter, the verdict
    results.parquet             all rows, sorted by run (written by :meth:`ResultStore.table`)

A shard is written to a temporary name and renamed into place, so a shard that
exists is complete; whatever was lost with an interruption is simply absent,
and computed again on resume.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path

import pandas as pd

from krang_dyn.errors import InvalidInputError

TABLE = "results.parquet"
MANIFEST = "sweep.json"


class ResultStore:
    """A sweep's results folder (created if missing).

    Args:
        directory: the folder.
        description: JSON-able description of the sweep (scenario name, space);
            a folder holding another sweep's results is refused.
    """

    def __init__(self, directory: str | os.PathLike, description: Mapping) -> None:
        self.directory = Path(directory)
        self.shards = self.directory / "shards"
        self.shards.mkdir(parents=True, exist_ok=True)
        manifest = self.directory / MANIFEST
        text = json.dumps(description, indent=1, sort_keys=True)
        if manifest.exists():
            stored = manifest.read_text()
            if json.loads(stored) != json.loads(text):
                raise InvalidInputError("results_dir", f"a folder of this sweep or a new one ({text})",
                                        f"{self.directory} holding {stored}")
        else:
            manifest.write_text(text)

    def shard(self, run: int) -> Path:
        """Path of run ``run``'s shard."""
        return self.shards / f"run-{run:06d}.parquet"

    def done(self) -> set[int]:
        """Numbers of the runs whose shard is stored."""
        return {int(path.stem.removeprefix("run-")) for path in self.shards.glob("run-*.parquet")}

    def write(self, row: Mapping[str, object]) -> Path:
        """Store one run's row (it must have ``"run"``); atomic (temporary file, then rename)."""
        path = self.shard(int(row["run"]))  # type: ignore[call-overload]
        temporary = path.with_suffix(".tmp")
        pd.DataFrame([dict(row)]).to_parquet(temporary, engine="pyarrow", index=False)
        os.replace(temporary, path)
        return path

    def table(self) -> pd.DataFrame:
        """Every stored row in one table sorted by run; also written as ``results.parquet``."""
        paths = sorted(self.shards.glob("run-*.parquet"))
        if not paths:
            return pd.DataFrame()
        table = pd.concat([pd.read_parquet(path, engine="pyarrow") for path in paths], ignore_index=True)
        table = table.sort_values("run", kind="stable").reset_index(drop=True)
        table.to_parquet(self.directory / TABLE, engine="pyarrow", index=False)
        return table
