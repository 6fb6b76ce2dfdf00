"""Bad input to the scene and the view is a named error naming the argument."""

from __future__ import annotations

import math

import numpy as np
import pytest

import krang
from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.viz.html_export import scene_commands
from krang_dyn.viz.playback import make_playback, samples
from krang_dyn.viz.scene import Camera, Scene, view_commands


@pytest.fixture(scope="module")
def scene():
    robot = krang.load()
    return Scene(robot, robot.urdf_path)


def _named(error_type, argument, call):
    with pytest.raises(error_type) as caught:
        call()
    assert caught.value.argument == argument


@pytest.mark.parametrize(
    ("error_type", "argument", "kwargs"),
    [
        (InvalidInputError, "Camera.position", {"position": (math.nan, 0.0, 1.0)}),
        (InvalidInputError, "Camera.target", {"target": (0.0, 0.0)}),
        (InvalidInputError, "Camera.position", {"position": (0.0, 0.0, 0.65)}),  # at its target
        (InvalidInputError, "Camera.fov_degrees", {"fov_degrees": 180.0}),
        (InvalidInputError, "Camera.fov_degrees", {"fov_degrees": 0.0}),
        (InvalidTypeError, "Camera.fov_degrees", {"fov_degrees": "wide"}),
    ],
)
def test_a_camera_refuses_by_name(error_type, argument, kwargs):
    _named(error_type, argument, lambda: Camera(**kwargs))


def test_the_view_refuses_by_name():
    _named(InvalidTypeError, "background", lambda: view_commands(background="white"))
    _named(InvalidInputError, "background", lambda: view_commands(background=(1.0, 1.0)))
    _named(InvalidInputError, "background", lambda: view_commands(background=(math.nan, 1.0, 1.0)))
    _named(InvalidTypeError, "camera", lambda: view_commands(camera=(1.0, 2.0, 3.0)))
    _named(InvalidTypeError, "grid", lambda: view_commands(grid="no"))
    assert len(view_commands(Camera(), (1.0, 1.0, 1.0), False)) == len(view_commands()) + 4  # negative control


def test_a_frame_refuses_bad_loads(scene):
    q = scene.robot.configuration()
    _named(InvalidInputError, "ground_reactions", lambda: scene.frame(q, np.full((2, 3), math.nan)))
    _named(InvalidInputError, "ee_wrenches", lambda: scene.frame(q, None, np.zeros(3)))
    _named(InvalidTypeError, "ee_wrenches", lambda: scene.frame(q, None, np.zeros((2, 6), dtype=complex)))
    shown = scene.frame(q, np.tile([0.0, 0.0, 100.0], (2, 1)), np.zeros((2, 6)))
    assert all(np.isfinite(matrix).all() for matrix in shown.values())


def test_a_showing_refuses_bad_counts_and_speeds(scene):
    q = scene.robot.configuration()
    playback = make_playback([0.0, 1.0], [q, q])
    _named(InvalidTypeError, "repetitions", lambda: scene_commands(scene, playback, repetitions=1.7))
    _named(InvalidInputError, "repetitions", lambda: scene_commands(scene, playback, repetitions=0))
    _named(InvalidTypeError, "playback", lambda: scene_commands(scene, "run.npz"))
    _named(InvalidInputError, "speed, fps", lambda: list(samples(scene.model, playback, speed=1e-12)))
    _named(InvalidInputError, "speed", lambda: list(samples(scene.model, playback, speed=math.nan)))
    # negative control: one second at 30 frames per second is 31 frames, the last at the end
    frames = list(samples(scene.model, playback, speed=1.0, fps=30.0))
    assert len(frames) == 31 and frames[-1].wall_time == pytest.approx(1.0)
