"""Result files: what is saved comes back equal, field for field; what a file may not hold is refused
by name, on saving and on loading; paths that are not file paths get a named error."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.sim.result import SCHEMA_VERSION, load_result
from krang_dyn.sim.events import Event
from krang_dyn.viz import playback as playbacks
from tests.sim.conftest import LONG, assert_results_equal


@pytest.fixture(scope="module")
def saved(result, tmp_path_factory):
    return result.save_npz(tmp_path_factory.mktemp("results") / "run.npz")


def test_a_result_comes_back_equal_field_for_field(result, saved):
    assert_results_equal(load_result(saved), result)


def test_the_old_fixed_width_cut_the_detail():
    """Negative control: the 200-character field the file used to have loses the end of LONG."""
    cut = np.array(
        [("slip", 0.0, LONG, "", 0.0)],
        dtype=[("kind", "U16"), ("t", float), ("detail", "U200"), ("subject", "U64"), ("value", float)],
    )
    assert len(LONG) > 200 and cut["detail"][0] != LONG


def test_the_file_says_its_schema_version_and_another_is_refused(saved, tmp_path):
    with np.load(saved) as archive:
        arrays = dict(archive)
    assert int(arrays["schema_version"]) == SCHEMA_VERSION
    arrays["schema_version"] = np.array(SCHEMA_VERSION + 1)
    np.savez(tmp_path / "future.npz", **arrays)
    with pytest.raises(InvalidInputError) as caught:
        load_result(tmp_path / "future.npz")
    assert caught.value.argument == "path"


def _edited(saved, tmp_path, **changes):
    with np.load(saved) as archive:
        arrays = dict(archive)
    for key, change in changes.items():
        arrays[key] = change(arrays[key].copy())
    path = tmp_path / "edited.npz"
    np.savez(path, **arrays)
    return path


def _put(index, value):
    def change(array):
        array[index] = value
        return array

    return change


@pytest.mark.parametrize(
    "key, change, argument",
    [
        ("t", _put(3, math.nan), "t"),
        ("t", _put(3, 0.0), "t"),  # not increasing
        ("t", lambda t: t * 2, "t"),  # beyond the duration
        ("q", _put((2, 0), math.nan), "q"),
        ("u", _put((4, 5), math.inf), "u"),
        ("tau", _put((1, 0), -math.inf), "tau"),
        ("coordinates", _put((0, 0), math.nan), "coordinates"),
        ("kinetic", _put(2, math.nan), "kinetic"),
        ("com", _put((2, 2), math.inf), "com"),
        ("normal", _put((2, 1), math.nan), "normal"),
        ("friction_ratio", _put((2, 1), math.nan), "friction_ratio"),
        ("friction_ratio", _put((2, 1), -1.0), "friction_ratio"),
        ("environment_wrenches", _put((0, 1, 2), math.nan), "environment_wrenches['torso']"),
        ("duration", lambda d: np.array(math.nan), "duration"),
        ("duration", lambda d: np.array(-1.0), "duration"),
        ("duration", lambda d: np.array("1.0"), "duration"),
        ("wall_time", lambda w: np.array(-1.0), "wall_time"),
        ("events", _put((1,), ("slip", math.nan, "x", "left", 0.0)), "events[1].t"),
        ("events", _put((1,), ("bounce", 0.001, "x", "left", 0.0)), "events[1].kind"),
        ("q", lambda q: q.astype(np.complex128), "q"),
        ("u", lambda u: u > 0, "u"),
    ],
)
def test_content_a_file_may_not_hold_is_refused_naming_the_field(saved, tmp_path, key, change, argument):
    with pytest.raises(InvalidInputError) as caught:
        load_result(_edited(saved, tmp_path, **{key: change}))
    assert caught.value.argument == f"path[{argument!r}]"


def test_a_wheel_off_the_ground_keeps_its_infinite_friction_ratio(saved, tmp_path):
    """Negative control of the friction_ratio check: +inf is what lift-off records, and is kept."""
    loaded = load_result(_edited(saved, tmp_path, friction_ratio=_put((2, 1), math.inf)))
    assert loaded.friction_ratio[2, 1] == math.inf


def test_unnormalized_pairs_are_refused_with_the_model(robot, saved, tmp_path):
    def stretch_heading(q):
        q[5:, 2:4] *= 1.5  # (cos psi, sin psi) of norm 1.5 from sample 5 on
        return q

    path = _edited(saved, tmp_path, q=stretch_heading)
    load_result(path)  # without the model the file cannot tell which columns pair
    for load in (lambda: load_result(path, robot.model), lambda: playbacks.load_result(path, model=robot.model)):
        with pytest.raises(InvalidInputError) as caught:
            load()
        assert caught.value.argument == "path['q']" and "sample 5" in caught.value.got
    load_result(saved, robot.model)  # the unedited file: every row a configuration
    plain = tmp_path / "plain.npz"
    np.savez(plain, time=[0.0, 1.0], q=stretch_heading(np.tile(robot.configuration(), (10, 1)))[4:6])
    with pytest.raises(InvalidInputError) as caught:
        playbacks.load_result(plain, model=robot.model)
    assert caught.value.argument == "path['q']"


@pytest.mark.parametrize("bad", [None, 3, 2.5, b"run.npz", ["run.npz"]])
def test_paths_that_are_not_paths_get_a_named_type_error(result, bad):
    for call in (load_result, result.save_npz, result.save_csv, playbacks.load_result):
        with pytest.raises(InvalidTypeError) as caught:
            call(bad)
        assert caught.value.argument == "path"


def test_a_folder_is_not_a_result_file(result, tmp_path):
    (tmp_path / "run.npz").mkdir()
    for call, path in (
        (load_result, tmp_path),
        (result.save_npz, tmp_path),
        (result.save_npz, tmp_path / "run"),
        (result.save_csv, tmp_path),
        (playbacks.load_result, tmp_path),
        (result.save_npz, ""),
    ):
        with pytest.raises(InvalidInputError) as caught:
            call(path)
        assert caught.value.argument == "path"


@pytest.mark.parametrize(
    "changes, argument",
    [
        ({"q": "nan"}, "q"),
        ({"events": [Event("slip", 0.001, "ends in NUL\x00", "left")]}, "events[0].detail"),
        ({"events": [Event("slip", math.inf, "x", "left")]}, "events[0].t"),
        ({"duration": 0.0}, "duration"),
        ({"coordinate_names": ("x0", 3)}, "coordinate_names[1]"),
    ],
)
def test_saving_refuses_what_loading_would(result, tmp_path, changes, argument):
    if changes.get("q") == "nan":
        q = result.q.copy()
        q[1, 0] = math.nan
        changes = {"q": q}
    bad = dataclasses.replace(result, **changes)
    for save in (bad.save_npz, bad.save_csv):
        with pytest.raises(InvalidInputError) as caught:
            save(tmp_path / "bad.npz")
        assert caught.value.argument == argument
    assert not (tmp_path / "bad.npz").exists()
