"""Where a scene's robot lands on the screen: helpers of the viewer tests, not of the package.

A pinhole model of meshcat's camera (:func:`project`) and the corners of every
visual shape's own box (:func:`geometry_points`): the robot's image lies inside
their projection (:func:`pixel_box`), which the browser tests compare with a screenshot
(:func:`differing`, :func:`shows_robot`).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from krang_dyn.viz.scene import Camera, Scene

# Pixels whose summed |RGB difference| from the background exceeds this differ from it.
COLOR_TOLERANCE = 40
INSIDE_MIN = 0.25  # the robot's boxes and wheels fill well over half of their box; markers alone ~3 %
OUTSIDE_MAX = 0.01
GUI_ROWS = 24  # meshcat's "Open Controls" bar at the top right


def project(camera: Camera, points: np.ndarray, width: int, height: int) -> np.ndarray:
    """Pixel coordinates (column, row from the top-left), shape ``(N, 2)``, of world points ``(N, 3)`` [m].

    The view is ``width`` x ``height``, pinhole, looking from ``camera.position``
    at ``camera.target`` with z up, as three.js's ``lookAt``.
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    eye, target = np.asarray(camera.position, float), np.asarray(camera.target, float)
    back = (eye - target) / np.linalg.norm(eye - target)
    right = np.cross([0.0, 0.0, 1.0], back)
    right /= np.linalg.norm(right)
    up = np.cross(back, right)
    relative = points - eye
    x, y, depth = relative @ right, relative @ up, -(relative @ back)
    focal = (height / 2) / math.tan(math.radians(camera.fov_degrees) / 2)
    return np.column_stack((width / 2 + focal * x / depth, height / 2 - focal * y / depth))


def geometry_points(scene: Scene, q: np.ndarray) -> np.ndarray:
    """Corners of every drawn shape's own bounding box at ``q``, world frame [m], shape ``(8 * n_shapes, 3)``."""
    data = scene.model.createData()
    geometry_data = pin.GeometryData(scene.geometry_model)
    pin.forwardKinematics(scene.model, data, q)
    pin.updateGeometryPlacements(scene.model, data, scene.geometry_model, geometry_data)
    corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    points = [
        placement.homogeneous[:3, :3] @ shape.correction[:3, :3] @ (corners * shape.half_extents).T
        + placement.homogeneous[:3, 3:4]
        for placement, shape in zip(geometry_data.oMg, scene.shapes, strict=True)
        if shape is not None
    ]
    return np.hstack(points).T


def pixel_box(scene: Scene, configurations, camera: Camera, width: int, height: int) -> tuple[int, int, int, int]:
    """(left, top, right, bottom) pixels of the robot's geometry over ``configurations`` in a ``width`` x ``height`` view."""
    points = np.vstack([geometry_points(scene, q) for q in configurations])
    pixels = project(camera, points, width, height)
    left, top = np.floor(pixels.min(axis=0)).astype(int)
    right, bottom = np.ceil(pixels.max(axis=0)).astype(int)
    return max(left, 0), max(top, 0), min(right, width), min(bottom, height)


def differing(image: np.ndarray, background: np.ndarray) -> np.ndarray:
    """Mask (height, width) of pixels that differ from ``background`` (an RGB triple
    in 0..255, or an image of the same shape)."""
    return np.abs(image.astype(int) - np.asarray(background, dtype=int)).sum(axis=-1) > COLOR_TOLERANCE


def shows_robot(mask: np.ndarray, box: tuple[int, int, int, int]) -> tuple[bool, float, float]:
    """(verdict, share of differing pixels inside ``box``, share outside it, the GUI bar excluded)."""
    left, top, right, bottom = box
    inside = np.zeros_like(mask)
    inside[top:bottom, left:right] = True
    outside = ~inside
    outside[:GUI_ROWS, :] = False
    inside_share = mask[inside].mean()
    outside_share = mask[outside].mean()
    return bool(inside_share > INSIDE_MIN and outside_share < OUTSIDE_MAX), float(inside_share), float(outside_share)
