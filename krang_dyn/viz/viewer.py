"""What the meshcat viewer draws of a wheeled robot, and the results it plays.

What is drawn (world frame, z up, metres):

* the URDF's visual geometry (boxes, cylinders, spheres; meshes if present),
  read by ``pinocchio.buildGeomFromUrdf`` and placed with Pinocchio's kinematics;
* a ground plane at ``z = 0``;
* the total centre of mass (red sphere), its ground projection (red disc) and
  the vertical between them;
* the wheel contact points (black discs under the wheel centres);
* arrows: ground reactions at the contact points (green, ``ground_scale`` m/N)
  and end-effector wrenches at the end-effector frame origins (force orange,
  ``wrench_scale`` m/N; torque purple, ``torque_scale`` m/(N m)).

A *result* (:class:`Playback`, or an ``.npz`` read by :func:`load_result`, e.g.
one saved by :mod:`krang_dyn.sim.simulation`) is a time series: ``time`` (T,) [s]
and ``q`` (T, nq) Pinocchio configurations,
optionally ``ground_reactions`` (T, 2, 3) (or (T, 6)) [N], the ground's force
on the (left, right) wheel in the heading frame (x0 forward, y0 left, z up; the
convention of :mod:`krang_dyn.analysis.ground_reactions`), and ``ee_wrenches``
(T, 2, 6) (or (T, 12)), the (left, right) end-effector wrenches
(force [N]; torque [N m]) in world-aligned axes.

This module only produces meshcat commands (:class:`Scene`, :class:`Camera`,
:func:`view_commands`); :mod:`krang_dyn.viz.server` sends them to a live
browser view and :mod:`krang_dyn.viz.html_export` writes them into one HTML file.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from krang_dyn import checks
from krang_dyn.model.robot import SIDES, WheeledRobot

ROOT = "krang"  # meshcat path of everything this module draws

GROUND_COLOR = 0xB8B8B0
COM_COLOR = 0xD62020
CONTACT_COLOR = 0x101010
GROUND_ARROW_COLOR = 0x20A040
FORCE_ARROW_COLOR = 0xF08010
TORQUE_ARROW_COLOR = 0x8030C0

# Below this drawn length [m] an arrow is collapsed to nothing rather than
# drawn as a head without a shaft pointing in a numerically random direction.
_MIN_ARROW = 1e-4
_ARROW_RADIUS = 0.012  # shaft radius [m]; the head is twice as wide and 0.06 m long
_HEAD_LENGTH = 0.06


# -- results ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Playback:
    """A time series to show.

    Attributes:
        time: sample times [s], shape ``(T,)``, strictly increasing.
        q: Pinocchio configurations, shape ``(T, nq)``.
        ground_reactions: ground force on the (left, right) wheel at its contact
            point, heading frame, [N], shape ``(T, 2, 3)``, or None.
        ee_wrenches: (left, right) end-effector wrenches, world-aligned
            (force [N]; torque [N m]), shape ``(T, 2, 6)``, or None.
    """

    time: np.ndarray
    q: np.ndarray
    ground_reactions: np.ndarray | None = None
    ee_wrenches: np.ndarray | None = None

    @property
    def duration(self) -> float:
        """``time[-1] - time[0]`` [s]."""
        return float(self.time[-1] - self.time[0])


def make_playback(time_s: np.ndarray, q: np.ndarray, ground_reactions: np.ndarray | None = None,
                  ee_wrenches: np.ndarray | None = None, nq: int | None = None) -> Playback:
    """Check and normalise arrays into a :class:`Playback` (shapes as documented there;
    ``(T, 6)`` ground reactions and ``(T, 12)`` wrenches are accepted and reshaped).

    Raises:
        ValueError: wrong shapes, non-finite values, times not increasing.
        TypeError: non-numeric arrays.
    """
    time_s = _float_array(time_s, "time")
    if time_s.ndim != 1 or time_s.size < 1:
        raise ValueError(f"time must have shape (T,) with T >= 1, got shape {time_s.shape}")
    if time_s.size > 1 and not np.all(np.diff(time_s) > 0):
        raise ValueError("time must be strictly increasing")
    count = time_s.size
    q = _float_array(q, "q")
    if q.ndim != 2 or q.shape[0] != count or (nq is not None and q.shape[1] != nq):
        expected = f"({count}, {nq if nq is not None else 'nq'})"
        raise ValueError(f"q must have shape {expected}, got shape {q.shape}")
    if ground_reactions is not None:
        ground_reactions = _reshape_series(ground_reactions, count, (2, 3), "ground_reactions")
    if ee_wrenches is not None:
        ee_wrenches = _reshape_series(ee_wrenches, count, (2, 6), "ee_wrenches")
    return Playback(time_s, q, ground_reactions, ee_wrenches)


def check_loads(ground_reactions: ArrayLike | None = None, ee_wrenches: ArrayLike | None = None
                ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Check and normalise the loads of one sample (one row of a :class:`Playback`).

    Args:
        ground_reactions: ground force on the (left, right) wheel, heading frame [N],
            shape ``(2, 3)`` or ``(6,)``, or None.
        ee_wrenches: (left, right) end-effector wrenches, world-aligned
            (force [N]; torque [N m]), shape ``(2, 6)`` or ``(12,)``, or None.

    Returns:
        ``(ground_reactions (2, 3) or None, ee_wrenches (2, 6) or None)``.

    Raises:
        ValueError: wrong shapes, non-finite values.
        TypeError: non-numeric arrays.
    """
    if ground_reactions is not None:
        ground_reactions = _reshape_series(np.asarray(ground_reactions)[None], 1, (2, 3), "ground_reactions")[0]
    if ee_wrenches is not None:
        ee_wrenches = _reshape_series(np.asarray(ee_wrenches)[None], 1, (2, 6), "ee_wrenches")[0]
    return ground_reactions, ee_wrenches


def load_result(path: str | os.PathLike, nq: int | None = None) -> Playback:
    """Read a simulation result ``.npz`` into a :class:`Playback`.

    Arrays: ``time`` (or ``t``, as :meth:`krang_dyn.sim.simulation.SimulationResult.save_npz`
    writes) and ``q``; optionally ``ground_reactions`` (T, 2, 3), or the
    simulator's ``longitudinal``, ``lateral``, ``normal`` (each (T, 2)), and
    ``ee_wrenches`` (T, 2, 6).  Other arrays are ignored.

    Raises:
        ValueError: missing file or arrays, or bad shapes (see :func:`make_playback`).
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"path: no result file at {str(path)!r}")
    try:
        archive = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as error:
        raise ValueError(f"{path}: not a readable .npz ({error})") from None
    with archive:
        files = set(archive.files)
        time_key = "time" if "time" in files else "t"  # krang_dyn.sim.simulation saves ``t``
        missing = [key for key in (time_key, "q") if key not in files]
        if missing:
            raise ValueError(f"{path}: missing array(s) {missing}; it has {sorted(files)}")
        ground = archive["ground_reactions"] if "ground_reactions" in files else None
        if ground is None and {"longitudinal", "lateral", "normal"} <= files:
            # krang_dyn.sim.simulation's split (each (T, 2), heading frame): stack as (x0, y0, z).
            ground = np.stack([archive["longitudinal"], archive["lateral"], archive["normal"]], axis=-1)
        wrenches = archive["ee_wrenches"] if "ee_wrenches" in files else None
        return make_playback(archive[time_key], archive["q"], ground, wrenches, nq=nq)


def _float_array(value: ArrayLike, name: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be an array of real numbers") from None
    if not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite")
    return array


def _reshape_series(value: ArrayLike, count: int, shape: tuple[int, int], name: str) -> np.ndarray:
    array = _float_array(value, name)
    if array.shape == (count, shape[0] * shape[1]):
        array = array.reshape(count, *shape)
    if array.shape != (count, *shape):
        raise ValueError(f"{name} must have shape ({count}, {shape[0]}, {shape[1]}) or "
                         f"({count}, {shape[0] * shape[1]}), got shape {array.shape}")
    return array


# -- the scene -------------------------------------------------------------------------


@dataclass(frozen=True)
class _Arrow:
    path: str
    color: int


class Scene:
    """The meshcat objects of one robot and their transforms at a configuration.

    Independent of any server: :meth:`objects` and :meth:`frame` produce meshcat
    commands that :class:`krang_dyn.viz.server.Viewer` sends and
    :func:`krang_dyn.viz.html_export.export_html` records.

    Args:
        robot: the model; only its ``model``, wheel radius and end-effector
            frames are used (with a ``pinocchio.Data`` of its own).
        urdf_path: the URDF ``robot`` was loaded from (for its visual geometry).
        geometry: draw the robot's visual geometry (False leaves it out: the
            browser test's negative control).
        ground: draw the ground plane.
        opacity: of the robot's geometry, in (0, 1] (below 1 the centre of mass
            marker inside the body shows through).
        ground_scale, wrench_scale: arrow length per newton [m/N] of ground
            reactions and end-effector forces; torque_scale [m/(N m)].

    Raises:
        TypeError: ``robot`` is not a WheeledRobot.
        ValueError: no URDF at ``urdf_path``, or a scale is not positive.
    """

    def __init__(self, robot: WheeledRobot, urdf_path: str | os.PathLike, *, geometry: bool = True,
                 ground: bool = True, opacity: float = 1.0, ground_scale: float = 5e-4,
                 wrench_scale: float = 1e-2, torque_scale: float = 2e-2,
                 package_dirs: Sequence[str | os.PathLike] | None = None) -> None:
        if not isinstance(robot, WheeledRobot):
            raise TypeError(f"robot must be a WheeledRobot, got {type(robot).__name__}")
        urdf_path = Path(urdf_path)
        if not urdf_path.is_file():
            raise ValueError(f"urdf_path: no URDF file at {str(urdf_path)!r}")
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.show_geometry = bool(geometry)
        self.show_ground = bool(ground)
        self.opacity = checks.positive(opacity, "opacity")
        if self.opacity > 1.0:
            raise ValueError(f"opacity must be in (0, 1], got {self.opacity}")
        self.ground_scale = checks.positive(ground_scale, "ground_scale")
        self.wrench_scale = checks.positive(wrench_scale, "wrench_scale")
        self.torque_scale = checks.positive(torque_scale, "torque_scale")
        # ``package://name/...`` meshes resolve against these; by default every folder above the
        # URDF, which finds an installed description package's own meshes.
        if package_dirs is None:
            package_dirs = [urdf_path.resolve().parent, *urdf_path.resolve().parents]
        self.geometry_model = pin.buildGeomFromUrdf(self.model, str(urdf_path), pin.GeometryType.VISUAL,
                                                    package_dirs=[str(path) for path in package_dirs])
        self.geometry_data = pin.GeometryData(self.geometry_model)
        self._shapes = [_meshcat_shape(obj) for obj in self.geometry_model.geometryObjects]
        # The wheel joints as the robot identified them from the URDF (no public accessor yet).
        self._wheel_ids = robot.wheel_joint_ids
        self._ee_ids = {side: self.model.getFrameId(frame) for side, frame in robot.end_effector_frames.items()}
        self._arrows: dict[str, _Arrow] = {}
        for side in SIDES:
            self._arrows[f"ground_{side}"] = _Arrow(f"{ROOT}/arrows/ground_{side}", GROUND_ARROW_COLOR)
        for side in self._ee_ids:
            self._arrows[f"force_{side}"] = _Arrow(f"{ROOT}/arrows/force_{side}", FORCE_ARROW_COLOR)
            self._arrows[f"torque_{side}"] = _Arrow(f"{ROOT}/arrows/torque_{side}", TORQUE_ARROW_COLOR)

    # -- objects ---------------------------------------------------------------------

    def objects(self) -> list:
        """meshcat ``SetObject`` / ``SetProperty`` commands that create the scene."""
        import meshcat.geometry as g
        from meshcat.commands import SetObject

        def material(color: int, opacity: float = 1.0):
            return g.MeshLambertMaterial(color=color, opacity=opacity, transparent=opacity < 1.0)

        commands = []
        if self.show_geometry:
            for obj, shape in zip(self.geometry_model.geometryObjects, self._shapes):
                if shape is None:
                    continue
                rgba = np.asarray(obj.meshColor, dtype=float)
                color = int(round(rgba[0] * 255)) << 16 | int(round(rgba[1] * 255)) << 8 | int(round(rgba[2] * 255))
                commands.append(SetObject(shape[0], material(color, float(rgba[3]) * self.opacity),
                                          _path(self._geometry_path(obj))))
        if self.show_ground:
            commands.append(SetObject(g.Box([8.0, 8.0, 0.01]), material(GROUND_COLOR), _path(f"{ROOT}/ground")))
        commands.append(SetObject(g.Sphere(0.035), material(COM_COLOR), _path(f"{ROOT}/com/point")))
        commands.append(SetObject(g.Cylinder(0.004, 0.05), material(COM_COLOR), _path(f"{ROOT}/com/ground")))
        commands.append(SetObject(g.Cylinder(1.0, 0.004), material(COM_COLOR, 0.7), _path(f"{ROOT}/com/line")))
        for side in SIDES:
            commands.append(SetObject(g.Cylinder(0.004, 0.03), material(CONTACT_COLOR),
                                      _path(f"{ROOT}/contacts/{side}")))
        for arrow in self._arrows.values():
            commands.append(SetObject(g.Cylinder(1.0, _ARROW_RADIUS), material(arrow.color),
                                      _path(arrow.path + "/shaft")))
            commands.append(SetObject(g.Cylinder(_HEAD_LENGTH, radiusTop=0.0, radiusBottom=2 * _ARROW_RADIUS),
                                      material(arrow.color), _path(arrow.path + "/head")))
        return commands

    def _geometry_path(self, obj: pin.GeometryObject) -> str:
        return f"{ROOT}/robot/{obj.name}"

    # -- one configuration -----------------------------------------------------------------

    def frame(self, q: np.ndarray, ground_reactions: np.ndarray | None = None,
              ee_wrenches: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Transforms of every drawn object at ``q``: ``{meshcat path: 4x4 matrix}``.

        Args:
            q: configuration, shape ``(model.nq,)``.
            ground_reactions: shape ``(2, 3)`` [N], heading frame (see :class:`Playback`).
            ee_wrenches: shape ``(2, 6)``, world-aligned (force [N]; torque [N m]).

        The matrices may contain a scale (arrow shafts, the centre of mass
        vertical): meshcat decomposes them into position, rotation and scale.
        """
        q = self.robot.check_configuration(q)
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        transforms = {}
        if self.show_geometry:
            pin.updateGeometryPlacements(model, data, self.geometry_model, self.geometry_data)
            for obj, placement, shape in zip(self.geometry_model.geometryObjects, self.geometry_data.oMg,
                                             self._shapes):
                if shape is not None:
                    transforms[self._geometry_path(obj)] = placement.homogeneous @ shape[1]
        com = pin.centerOfMass(model, data, q, False)
        transforms[f"{ROOT}/com/point"] = _translation(com)
        ground_point = np.array([com[0], com[1], 0.0])
        transforms[f"{ROOT}/com/ground"] = _translation(ground_point) @ _Y_TO_Z
        transforms[f"{ROOT}/com/line"] = _segment(ground_point, com)
        contacts = self.contact_points(q, kinematics_done=True)
        for side, point in zip(SIDES, contacts):
            transforms[f"{ROOT}/contacts/{side}"] = _translation(point) @ _Y_TO_Z
        psi = math.atan2(q[3], q[2])
        heading = np.array([[math.cos(psi), -math.sin(psi), 0.0], [math.sin(psi), math.cos(psi), 0.0],
                            [0.0, 0.0, 1.0]])
        for index, side in enumerate(SIDES):
            force = np.zeros(3) if ground_reactions is None else heading @ ground_reactions[index]
            transforms.update(self._arrow(f"ground_{side}", contacts[index], force * self.ground_scale))
        for index, side in enumerate(SIDES):
            if side not in self._ee_ids:
                continue
            origin = data.oMf[self._ee_ids[side]].translation
            wrench = np.zeros(6) if ee_wrenches is None else ee_wrenches[index]
            transforms.update(self._arrow(f"force_{side}", origin, wrench[:3] * self.wrench_scale))
            transforms.update(self._arrow(f"torque_{side}", origin, wrench[3:] * self.torque_scale))
        return transforms

    def contact_points(self, q: np.ndarray, kinematics_done: bool = False) -> np.ndarray:
        """World positions [m] of the (left, right) wheel contact points, shape ``(2, 3)``:
        on the ground (z = 0) under each wheel centre."""
        if not kinematics_done:
            q = self.robot.check_configuration(q)
            pin.forwardKinematics(self.model, self.data, q)
        points = np.array([self.data.oMi[j].translation for j in self._wheel_ids])
        points[:, 2] = 0.0
        return points

    def geometry_points(self, q: np.ndarray) -> np.ndarray:
        """Corners of every visual shape's own bounding box at ``q``, world frame [m],
        shape ``(8 * n_shapes, 3)``: the robot's image lies inside their projection."""
        q = self.robot.check_configuration(q)
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateGeometryPlacements(self.model, self.data, self.geometry_model, self.geometry_data)
        corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        points = [placement.homogeneous[:3, :3] @ shape[1][:3, :3] @ (corners * shape[2]).T
                  + placement.homogeneous[:3, 3:4]
                  for placement, shape in zip(self.geometry_data.oMg, self._shapes) if shape is not None]
        return np.hstack(points).T

    def _arrow(self, name: str, origin: np.ndarray, vector: np.ndarray) -> dict[str, np.ndarray]:
        path = self._arrows[name].path
        length = float(np.linalg.norm(vector))
        if length < _MIN_ARROW:
            tiny = np.diag([1e-9, 1e-9, 1e-9, 1.0])
            return {path: _translation(origin), path + "/shaft": tiny, path + "/head": tiny}
        base = _translation(origin)
        base[:3, :3] = _rotation_y_to(vector / length)
        shaft = np.diag([1.0, length, 1.0, 1.0])
        shaft[1, 3] = length / 2
        head = _translation([0.0, length + _HEAD_LENGTH / 2, 0.0])
        return {path: base, path + "/shaft": shaft, path + "/head": head}

    # -- time series -------------------------------------------------------------------------

    def frames(self, playback: Playback, speed: float = 1.0, fps: float = 30.0
               ) -> Iterator[tuple[float, dict[str, np.ndarray]]]:
        """``(wall-clock time [s] from the start, transforms)`` at ``fps`` frames per
        second of playback, ``speed`` simulated seconds per wall-clock second;
        configurations are interpolated on the manifold between samples."""
        speed = checks.positive(speed, "speed")
        fps = checks.positive(fps, "fps")
        times = playback.time
        count = max(1, int(math.floor(playback.duration / speed * fps + 1e-9)) + 1)
        for k in range(count):
            t = min(times[0] + k * speed / fps, times[-1])
            i = int(np.searchsorted(times, t, side="right")) - 1
            i = min(max(i, 0), len(times) - 1)
            if i + 1 < len(times):
                alpha = (t - times[i]) / (times[i + 1] - times[i])
                q = pin.interpolate(self.model, playback.q[i], playback.q[i + 1], alpha)
            else:
                alpha, q = 0.0, playback.q[i]
            yield k / fps, self.frame(q, _lerp(playback.ground_reactions, i, alpha),
                                      _lerp(playback.ee_wrenches, i, alpha))

    def animation(self, playback: Playback, speed: float = 1.0, fps: float = 30.0):
        """A ``meshcat.animation.Animation`` of ``playback`` (keyframes at ``fps``)."""
        from meshcat.animation import Animation, AnimationClip
        from meshcat.transformations import quaternion_from_matrix

        fps = checks.positive(fps, "fps")
        animation = Animation(default_framerate=fps)
        for k, (_, transforms) in enumerate(self.frames(playback, speed, fps)):
            for path, matrix in transforms.items():
                key = _path(path)
                clip = animation.clips.get(key)
                if clip is None:
                    clip = animation.clips[key] = AnimationClip(fps=fps)
                scale = np.linalg.norm(matrix[:3, :3], axis=0)
                rotation = np.eye(4)
                rotation[:3, :3] = matrix[:3, :3] / np.where(scale > 0, scale, 1.0)
                w, x, y, z = quaternion_from_matrix(rotation)
                clip.set_property(k, "position", "vector3", matrix[:3, 3].tolist())
                clip.set_property(k, "quaternion", "quaternion", [x, y, z, w])
                clip.set_property(k, "scale", "vector3", scale.tolist())
        return animation

    def transform_commands(self, transforms: dict[str, np.ndarray]) -> list:
        """meshcat ``SetTransform`` commands of :meth:`frame`'s output."""
        from meshcat.commands import SetTransform

        return [SetTransform(matrix, _path(path)) for path, matrix in transforms.items()]


def _lerp(series: np.ndarray | None, i: int, alpha: float) -> np.ndarray | None:
    """``series[i]`` moved the fraction ``alpha`` in [0, 1) towards ``series[i + 1]``."""
    if series is None:
        return None
    if alpha == 0.0:
        return series[i]
    return (1 - alpha) * series[i] + alpha * series[i + 1]


def _meshcat_shape(obj: pin.GeometryObject) -> tuple[object, np.ndarray, np.ndarray] | None:
    """(meshcat geometry, correction transform, half extents in its own axes) of a
    Pinocchio geometry object, or None for a shape meshcat cannot draw."""
    import meshcat.geometry as g

    shape = obj.geometry
    kind = type(shape).__name__
    if kind == "Box":
        half = np.asarray(shape.halfSide, dtype=float)
        return g.Box((2 * half).tolist()), np.eye(4), half
    if kind == "Cylinder":
        # coal's cylinders run along z, three.js's along y.
        r, h = float(shape.radius), float(shape.halfLength)
        return g.Cylinder(2 * h, r), _Y_TO_Z, np.array([r, h, r])
    if kind == "Sphere":
        r = float(shape.radius)
        return g.Sphere(r), np.eye(4), np.array([r, r, r])
    mesh_path = getattr(obj, "meshPath", "")
    if mesh_path and Path(mesh_path).suffix.lower() in (".stl", ".obj", ".dae"):
        loader = {".stl": g.StlMeshGeometry, ".obj": g.ObjMeshGeometry, ".dae": g.DaeMeshGeometry}
        scale = np.diag([*np.asarray(obj.meshScale, dtype=float), 1.0])
        half = np.asarray(getattr(shape, "aabb_radius", 0.1), dtype=float) * np.ones(3)
        return loader[Path(mesh_path).suffix.lower()].from_file(mesh_path), scale, half
    return None


def _path(text: str):
    """The meshcat path of ``text`` (slash-separated) in meshcat's scene: ``/meshcat/<text>``."""
    return _path_root(f"meshcat/{text}")


def _path_root(text: str):
    """The meshcat path ``/<text>``, outside the scene (meshcat's own ``Background``,
    ``Grid``, ``Axes``, ``Cameras``)."""
    from meshcat.path import Path as MeshcatPath

    return MeshcatPath(tuple(text.split("/")))


def _translation(point: Sequence[float]) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, 3] = point
    return matrix


def _rotation_y_to(direction: np.ndarray) -> np.ndarray:
    """The smallest rotation taking +y onto the unit vector ``direction``."""
    y = np.array([0.0, 1.0, 0.0])
    axis = np.cross(y, direction)
    sine, cosine = float(np.linalg.norm(axis)), float(y @ direction)
    if sine < 1e-12:
        return np.eye(3) if cosine > 0 else np.diag([1.0, -1.0, -1.0])
    return pin.AngleAxis(math.atan2(sine, cosine), axis / sine).matrix()


def _segment(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Transform of a unit-height y-axis cylinder stretched from ``start`` to ``end``."""
    vector = np.asarray(end, dtype=float) - start
    length = float(np.linalg.norm(vector))
    matrix = _translation((np.asarray(start) + end) / 2)
    if length < _MIN_ARROW:
        matrix[:3, :3] = np.diag([1e-9, 1e-9, 1e-9])
        return matrix
    matrix[:3, :3] = _rotation_y_to(vector / length) @ np.diag([1.0, length, 1.0])
    return matrix


_Y_TO_Z = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
"""Rotation by +90 degrees about x: a y-axis (three.js) cylinder becomes a z-axis one."""


# -- camera and view -------------------------------------------------------------------


@dataclass(frozen=True)
class Camera:
    """The view: meshcat's perspective camera (vertical field of view ``fov_degrees``)
    at ``position`` [m, world frame] looking at ``target`` [m], z up.

    meshcat 0.3.2's orbit controls always look at (and orbit) the origin of its
    scene, so the drawn world is shifted by ``-target`` (this module's objects,
    meshcat's grid and axes) and the camera placed at ``position - target``:
    the picture is that of the documented view and the mouse orbits ``target``.
    """

    position: tuple[float, float, float] = (2.0, 1.3, 1.3)
    target: tuple[float, float, float] = (0.0, 0.0, 0.65)
    fov_degrees: float = 75.0

    def commands(self) -> list:
        """meshcat commands that place the camera and shift the drawn world."""
        from meshcat.commands import SetProperty, SetTransform

        offset = np.subtract(self.position, self.target)
        # The camera object lives in meshcat's "rotated" frame (y up): world (x, y, z) is (x, z, -y) there.
        local = [float(offset[0]), float(offset[2]), float(-offset[1])]
        shift = _translation(-np.asarray(self.target, dtype=float))
        return [SetTransform(shift, _path(ROOT)), SetTransform(shift, _path_root("Grid")),
                SetTransform(shift, _path_root("Axes")),
                SetProperty("position", local, _path_root("Cameras/default/rotated/<object>"))]

    def project(self, points: np.ndarray, width: int, height: int) -> np.ndarray:
        """Pixel coordinates (column, row from the top-left), shape ``(N, 2)``, of world
        points ``(N, 3)`` [m] in a ``width`` x ``height`` view (pinhole, looking from
        ``position`` at ``target`` with z up, as three.js's ``lookAt``)."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        eye, target = np.asarray(self.position, float), np.asarray(self.target, float)
        back = (eye - target) / np.linalg.norm(eye - target)
        right = np.cross([0.0, 0.0, 1.0], back)
        right /= np.linalg.norm(right)
        up = np.cross(back, right)
        relative = points - eye
        x, y, depth = relative @ right, relative @ up, -(relative @ back)
        focal = (height / 2) / math.tan(math.radians(self.fov_degrees) / 2)
        return np.column_stack((width / 2 + focal * x / depth, height / 2 - focal * y / depth))


def view_commands(camera: Camera | None = None, background: tuple[float, float, float] | None = None,
                  grid: bool = True) -> list:
    """Commands for the camera (default :class:`Camera`), a uniform background colour
    (RGB in [0, 1]; None keeps meshcat's gradient) and meshcat's grid and axes.

    Raises:
        ValueError: ``background`` is not an RGB triple in [0, 1].
    """
    from meshcat.commands import SetProperty

    commands = (camera or Camera()).commands()
    if background is not None:
        color = [float(c) for c in background]
        if len(color) != 3 or not all(0.0 <= c <= 1.0 for c in color):
            raise ValueError(f"background must be an RGB triple in [0, 1], got {background!r}")
        commands += [SetProperty("top_color", color, _path_root("Background")),
                     SetProperty("bottom_color", color, _path_root("Background"))]
    if not grid:
        commands += [SetProperty("visible", False, _path_root("Grid")),
                     SetProperty("visible", False, _path_root("Axes"))]
    return commands

