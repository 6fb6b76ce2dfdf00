"""A result as a table: ``SimulationResult.to_dataframe()`` and Parquet beside ``.npz``, one schema.

What is saved as Parquet comes back equal field for field, as from ``.npz``; pandas' own readers
(``read_parquet``, ``read_csv``) see the same columns and numbers as the DataFrame and the CSV;
what a Parquet file may not hold is refused by name, as for ``.npz``; without pandas or pyarrow the
table is a named error with its ``pip install``.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from krang_dyn.errors import InvalidInputError
from krang_dyn.sim.result import PARQUET_METADATA, SERIES, load_result
from krang_dyn.viz import playback as playbacks
from tests.sim.conftest import LONG, assert_results_equal

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def files(result, tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("table")
    return {
        "parquet": result.save_parquet(folder / "run"),
        "npz": result.save_npz(folder / "run"),
        "csv": result.save_csv(folder / "run.csv"),
    }


def test_parquet_comes_back_equal_field_for_field_as_npz_does(result, files):
    assert files["parquet"].suffix == ".parquet"
    from_parquet, from_npz = load_result(files["parquet"]), load_result(files["npz"])
    assert_results_equal(from_parquet, result)
    assert_results_equal(from_parquet, from_npz)


def test_the_format_is_told_by_the_bytes_not_the_name(result, files, tmp_path):
    disguised = tmp_path / "run.npz"
    disguised.write_bytes(files["parquet"].read_bytes())
    assert_results_equal(load_result(disguised), result)


def test_the_dataframe_is_what_pandas_reads_from_the_parquet_and_the_csv(result, files):
    frame = result.to_dataframe()
    assert len(frame) == len(result.t)
    pd.testing.assert_frame_equal(pd.read_parquet(files["parquet"]), frame, check_exact=True)
    # the CSV: the same names and numbers, without the configuration and the environment
    csv = pd.read_csv(files["csv"])  # pandas' default float parser reads repr's digits back exactly
    in_csv = [c for c in frame.columns if not c.startswith(("q[", "environment["))]
    assert list(csv.columns) == [*in_csv, "energy"]
    np.testing.assert_array_equal(csv[in_csv].to_numpy(), frame[in_csv].to_numpy())


def test_the_columns_are_the_series_named(result, robot):
    frame = result.to_dataframe()
    np.testing.assert_array_equal(frame["t"], result.t)
    np.testing.assert_array_equal(frame[[f"q[{i}]" for i in range(robot.model.nq)]].to_numpy(), result.q)
    for name in robot.speed_names:
        np.testing.assert_array_equal(frame[f"u_{name}"], result.speed(name))
    for name in robot.coordinate_names:
        np.testing.assert_array_equal(frame[name], result.coordinate(name))
    np.testing.assert_array_equal(frame[["normal_left", "normal_right"]].to_numpy(), result.normal)
    np.testing.assert_array_equal(
        frame[[f"environment[base]_{c}" for c in ("fx", "fy", "fz", "mx", "my", "mz")]],
        result.environment_wrenches["base"],
    )
    widths = {
        "": 1,
        "nq": robot.model.nq,
        "coordinates": len(robot.coordinate_names),
        "speeds": robot.n_speeds,
        "torques": robot.n_torques,
        "axes": 3,
        "wheels": 2,
    }
    assert frame.shape[1] == sum(widths[s.columns] for s in SERIES) + 6 * len(result.environment_wrenches)
    assert frame.attrs["events"][0]["detail"] == LONG and frame.attrs["speed_names"] == list(robot.speed_names)


def test_two_columns_of_one_name_are_refused(result, tmp_path):
    clash = dataclasses.replace(result, torque_names=(result.coordinate_names[0], *result.torque_names[1:]))
    with pytest.raises(InvalidInputError) as caught:
        clash.to_dataframe()
    assert caught.value.argument == "names"
    with pytest.raises(InvalidInputError):
        clash.save_parquet(tmp_path / "never-written.parquet")
    assert not list(tmp_path.iterdir())


def _rewritten(files, tmp_path, table=None, metadata=None) -> Path:
    original = pq.read_table(files["parquet"])
    meta = json.loads(original.schema.metadata[PARQUET_METADATA])
    if metadata is not None:
        meta = metadata(meta)
    table = (table or (lambda t: t))(original)
    path = tmp_path / "edited.parquet"
    pq.write_table(table.replace_schema_metadata({PARQUET_METADATA: json.dumps(meta).encode()}), path)
    return path


def _set(key, value):
    def change(meta):
        meta[key] = value
        return meta

    return change


@pytest.mark.parametrize(
    "edit, argument",
    [
        ({"table": lambda t: t.drop(["u_x"])}, "u_x"),
        ({"table": lambda t: t.set_column(t.column_names.index("t"), "t", pa.array(np.zeros(t.num_rows)))}, "t"),
        (
            {"table": lambda t: t.set_column(t.column_names.index("kinetic"), "kinetic", pa.array(["1"] * t.num_rows))},
            "kinetic",
        ),
        ({"metadata": _set("events", [{"kind": "slip"}])}, "events[0]"),
        (
            {"metadata": _set("events", [{"kind": "bounce", "t": 0.001, "detail": "", "subject": "", "value": 0}])},
            "events[0].kind",
        ),
        ({"metadata": _set("speed_names", "x")}, "speed_names"),
        ({"metadata": _set("nq", -1)}, "nq"),
        ({"metadata": _set("duration", "1.0")}, "duration"),
        ({"metadata": _set("environment_frames", ["torso", "hand"])}, "environment[hand]_fx"),
    ],
)
def test_content_a_parquet_file_may_not_hold_is_refused_naming_the_field(files, tmp_path, edit, argument):
    with pytest.raises(InvalidInputError) as caught:
        load_result(_rewritten(files, tmp_path, **edit))
    assert caught.value.argument == f"path[{argument!r}]"


def test_the_untouched_rewrite_loads(result, files, tmp_path):
    """Negative control of the edits above: the same rewrite without an edit gives the result back."""
    assert_results_equal(load_result(_rewritten(files, tmp_path)), result)


def test_a_parquet_file_of_another_kind_or_damaged_is_refused(result, files, tmp_path):
    foreign = tmp_path / "table.parquet"
    pd.DataFrame({"t": [0.0, 1.0]}).to_parquet(foreign)  # a table, but not a result
    future = _rewritten(files, tmp_path, metadata=_set("schema_version", 99))
    damaged = tmp_path / "damaged.parquet"
    damaged.write_bytes(files["parquet"].read_bytes()[: files["parquet"].stat().st_size // 2])
    for path, expected in ((foreign, "schema"), (future, "schema"), (damaged, "readable Parquet")):
        with pytest.raises(InvalidInputError) as caught:
            load_result(path)
        assert caught.value.argument == "path" and expected in caught.value.expected, (path, caught.value)


def test_the_viewer_plays_a_parquet_result_as_the_npz(robot, files):
    a = playbacks.load_result(files["parquet"], model=robot.model)
    b = playbacks.load_result(files["npz"], model=robot.model)
    for field in ("time", "q", "ground_reactions"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)


HIDE = r"""
import json, sys
hidden = set(sys.argv[1].split(","))

class Hide:
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in hidden:
            raise ModuleNotFoundError(name, name=name)

sys.meta_path.insert(0, Hide())
import krang
from krang_dyn import MissingExtraError, load_result, simulate
r = krang.load()
result = simulate(r, r.configuration(krang.POSES["home"]), duration=0.002, progress=False)
answers = {}
for name, call in (("to_dataframe", result.to_dataframe), ("save_parquet", lambda: result.save_parquet(sys.argv[2])),
                   ("load_result", lambda: load_result(sys.argv[3]))):
    try:
        call()
        answers[name] = "worked"
    except MissingExtraError as error:
        answers[name] = [error.extra, error.missing, str(error)]
print(json.dumps(answers))
"""


@pytest.mark.parametrize(
    "hidden, refused",
    [
        ("pandas,pyarrow", {"to_dataframe", "save_parquet", "load_result"}),
        ("pyarrow", {"save_parquet", "load_result"}),
        ("sympy", set()),  # the negative control: hiding another extra's module changes nothing
    ],
)
def test_without_pandas_or_pyarrow_the_table_is_a_named_error(files, tmp_path, hidden, refused):
    out = subprocess.run(
        [sys.executable, "-c", HIDE, hidden, str(tmp_path / "new.parquet"), str(files["parquet"])],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    answers = json.loads(out.stdout.strip().splitlines()[-1])
    for name, answer in answers.items():
        if name in refused:
            assert answer[0] == "sweep" and answer[1] in hidden.split(",")
            assert "pip install 'krang-dyn[sweep]'" in answer[2]
        else:
            assert answer == "worked", (name, answer)
