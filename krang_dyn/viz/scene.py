"""What the meshcat viewer draws of a wheeled robot: the objects and their transforms at a configuration.

What is drawn (world frame, z up, metres), under one meshcat folder named
after the robot (:attr:`Scene.root`, the Pinocchio model's name):

* the URDF's visual geometry (boxes, cylinders, spheres; meshes if present),
  read by ``pinocchio.buildGeomFromUrdf`` and placed with Pinocchio's kinematics;
* a ground plane at :math:`z = 0`;
* the total centre of mass (red sphere), its ground projection (red disc) and
  the vertical between them;
* the wheel contact points (black discs at each rim's lowest point, ``robot.contact_points``);
* arrows: ground reactions at the contact points (green, ``ground_scale`` m/N), one per wheel
  and end-effector wrenches at the end-effector frame origins (force orange,
  ``wrench_scale`` m/N; torque purple, ``torque_scale`` m/(N m)).

This module only produces meshcat commands (:class:`Scene`, :class:`Camera`,
:func:`view_commands`).  The package's one interface to a scene: build a
:class:`Scene`, then either show it live (:class:`krang_dyn.viz.server.Viewer`)
or write it into one HTML file (:func:`krang_dyn.viz.html_export.export_html`);
both take the same scene options and a :class:`krang_dyn.viz.playback.Playback`.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError, InvalidTypeError
from krang_dyn.model.robot import SIDES, WheeledRobot
from krang_dyn.sim.events import wheel_labels
from krang_dyn.viz.playback import Playback, samples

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


class DrawnShape(NamedTuple):
    """A Pinocchio geometry object as meshcat draws it."""

    geometry: Any
    """The meshcat geometry (``meshcat.geometry.Box``, ``Cylinder``, ...)."""
    correction: np.ndarray
    """Transform from meshcat's shape axes to the object's, shape ``(4, 4)``."""
    half_extents: np.ndarray
    """Half sizes along the shape's own axes [m], shape ``(3,)``."""


def root_name(robot: WheeledRobot) -> str:
    """The meshcat folder of everything drawn of ``robot``: its model's name, or ``"robot"`` if it has none."""
    name = re.sub(r"[^A-Za-z0-9_.-]", "_", robot.model.name or "")
    return name or "robot"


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
        robot: the model; its ``model``, wheels (``contact_points``) and end-effector
            frames are used (with a ``pinocchio.Data`` of its own).
        urdf_path: the URDF ``robot`` was loaded from (for its visual geometry).
        geometry: draw the robot's visual geometry (False leaves the markers
            and arrows only).
        ground: draw the ground plane.
        opacity: of the robot's geometry, in (0, 1] (below 1 the centre of mass
            marker inside the body shows through).
        ground_scale, wrench_scale: arrow length per newton [m/N] of ground
            reactions and end-effector forces; torque_scale [m/(N m)].
        package_dirs: folders that ``package://`` mesh paths resolve against
            (default: every folder above the URDF).

    Attributes:
        root: the meshcat folder everything is drawn under (:func:`root_name`).
        shapes: how each object of ``geometry_model`` is drawn (None: a shape
            meshcat cannot draw), in its order.

    Raises:
        TypeError: ``robot`` is not a WheeledRobot.
        ValueError: no URDF at ``urdf_path``, or a scale is not positive.
    """

    def __init__(
        self,
        robot: WheeledRobot,
        urdf_path: str | os.PathLike,
        *,
        geometry: bool = True,
        ground: bool = True,
        opacity: float = 1.0,
        ground_scale: float = 5e-4,
        wrench_scale: float = 1e-2,
        torque_scale: float = 2e-2,
        package_dirs: Sequence[str | os.PathLike] | None = None,
    ) -> None:
        if not isinstance(robot, WheeledRobot):
            raise InvalidTypeError("robot", "a WheeledRobot", type(robot).__name__)
        urdf_path = Path(urdf_path)
        if not urdf_path.is_file():
            raise InvalidInputError("urdf_path", "a URDF file", f"no file at {str(urdf_path)!r}")
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.show_geometry = bool(geometry)
        self.show_ground = bool(ground)
        self.opacity = checks.positive(opacity, "opacity")
        if self.opacity > 1.0:
            raise InvalidInputError("opacity", "a number in (0, 1]", self.opacity)
        self.ground_scale = checks.positive(ground_scale, "ground_scale")
        self.wrench_scale = checks.positive(wrench_scale, "wrench_scale")
        self.torque_scale = checks.positive(torque_scale, "torque_scale")
        # ``package://name/...`` meshes resolve against these; by default every folder above the
        # URDF, which finds an installed description package's own meshes.
        if package_dirs is None:
            package_dirs = [urdf_path.resolve().parent, *urdf_path.resolve().parents]
        self.geometry_model = pin.buildGeomFromUrdf(
            self.model, str(urdf_path), pin.GeometryType.VISUAL, package_dirs=[str(path) for path in package_dirs]
        )
        self.geometry_data = pin.GeometryData(self.geometry_model)
        self.root = root_name(robot)
        self.shapes: list[DrawnShape | None] = [_meshcat_shape(obj) for obj in self.geometry_model.geometryObjects]
        # Every wheel has a contact marker and a ground-force arrow, named as the simulator names it.
        self.wheels = wheel_labels(robot)
        self._wheel_axes = [(j, self.model.joints[j].idx_v) for j in robot.wheel_joint_ids]
        frames = robot.end_effector_frames
        self._ee_ids = {side: self.model.getFrameId(frame) for side, frame in frames.items()}
        self._arrows: dict[str, _Arrow] = {}
        for wheel in self.wheels:
            self._arrows[f"ground_{wheel}"] = _Arrow(f"{self.root}/arrows/ground_{wheel}", GROUND_ARROW_COLOR)
        for side in self._ee_ids:
            self._arrows[f"force_{side}"] = _Arrow(f"{self.root}/arrows/force_{side}", FORCE_ARROW_COLOR)
            self._arrows[f"torque_{side}"] = _Arrow(f"{self.root}/arrows/torque_{side}", TORQUE_ARROW_COLOR)

    # -- objects ---------------------------------------------------------------------

    def objects(self) -> list:
        """The meshcat ``SetObject`` commands that create the scene."""
        import meshcat.geometry as g
        from meshcat.commands import SetObject

        def material(color: int, opacity: float = 1.0):
            return g.MeshLambertMaterial(color=color, opacity=opacity, transparent=opacity < 1.0)

        commands = []
        if self.show_geometry:
            for obj, shape in zip(self.geometry_model.geometryObjects, self.shapes, strict=True):
                if shape is None:
                    continue
                rgba = np.asarray(obj.meshColor, dtype=float)
                color = int(round(rgba[0] * 255)) << 16 | int(round(rgba[1] * 255)) << 8 | int(round(rgba[2] * 255))
                commands.append(
                    SetObject(
                        shape.geometry,
                        material(color, float(rgba[3]) * self.opacity),
                        meshcat_path(self._geometry_path(obj)),
                    )
                )
        if self.show_ground:
            commands.append(
                SetObject(g.Box([8.0, 8.0, 0.01]), material(GROUND_COLOR), meshcat_path(f"{self.root}/ground"))
            )
        com = f"{self.root}/com"
        commands.append(SetObject(g.Sphere(0.035), material(COM_COLOR), meshcat_path(f"{com}/point")))
        commands.append(SetObject(g.Cylinder(0.004, 0.05), material(COM_COLOR), meshcat_path(f"{com}/ground")))
        commands.append(SetObject(g.Cylinder(1.0, 0.004), material(COM_COLOR, 0.7), meshcat_path(f"{com}/line")))
        for wheel in self.wheels:
            commands.append(
                SetObject(
                    g.Cylinder(0.004, 0.03), material(CONTACT_COLOR), meshcat_path(f"{self.root}/contacts/{wheel}")
                )
            )
        for arrow in self._arrows.values():
            commands.append(
                SetObject(g.Cylinder(1.0, _ARROW_RADIUS), material(arrow.color), meshcat_path(arrow.path + "/shaft"))
            )
            commands.append(
                SetObject(
                    g.Cylinder(_HEAD_LENGTH, radiusTop=0.0, radiusBottom=2 * _ARROW_RADIUS),
                    material(arrow.color),
                    meshcat_path(arrow.path + "/head"),
                )
            )
        return commands

    def _geometry_path(self, obj: pin.GeometryObject) -> str:
        return f"{self.root}/robot/{obj.name}"

    # -- one configuration -----------------------------------------------------------------

    def frame(
        self, q: np.ndarray, ground_reactions: np.ndarray | None = None, ee_wrenches: np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        """Transforms of every drawn object at ``q``: ``{meshcat path: 4x4 matrix}``.

        The matrices may contain a scale (arrow shafts, the centre of mass
        vertical): meshcat decomposes them into position, rotation and scale.

        Args:
            q: configuration, shape ``(model.nq,)``.
            ground_reactions: shape ``(n_wheels, 3)`` [N], (forward, lateral, normal) in each
                wheel's contact frame (see :class:`Playback`).
            ee_wrenches: shape ``(2, 6)``, world-aligned (force [N]; torque [N m]).
        """
        q = self.robot.check_configuration(q)
        model, data = self.model, self.data
        if ground_reactions is not None:
            ground_reactions = checks.matrix(ground_reactions, (len(self.wheels), 3), "ground_reactions")
        if ee_wrenches is not None:
            ee_wrenches = checks.matrix(ee_wrenches, (2, 6), "ee_wrenches")
        pin.computeJointJacobians(model, data, q)  # the placements, and the wheels' axes
        pin.updateFramePlacements(model, data)
        transforms = {}
        if self.show_geometry:
            pin.updateGeometryPlacements(model, data, self.geometry_model, self.geometry_data)
            for obj, placement, shape in zip(
                self.geometry_model.geometryObjects, self.geometry_data.oMg, self.shapes, strict=True
            ):
                if shape is not None:
                    transforms[self._geometry_path(obj)] = placement.homogeneous @ shape.correction
        com = pin.centerOfMass(model, data, q, False)
        transforms[f"{self.root}/com/point"] = _translation(com)
        ground_point = np.array([com[0], com[1], 0.0])
        transforms[f"{self.root}/com/ground"] = _translation(ground_point) @ _Y_TO_Z
        transforms[f"{self.root}/com/line"] = _segment(ground_point, com)
        contacts = self.contact_points(q)
        for wheel, point in zip(self.wheels, contacts, strict=True):
            transforms[f"{self.root}/contacts/{wheel}"] = _translation(point) @ _Y_TO_Z
        for index, wheel in enumerate(self.wheels):
            force = np.zeros(3) if ground_reactions is None else self._contact_axes(index) @ ground_reactions[index]
            transforms.update(self._arrow(f"ground_{wheel}", contacts[index], force * self.ground_scale))
        for index, side in enumerate(SIDES):
            if side not in self._ee_ids:
                continue
            origin = data.oMf[self._ee_ids[side]].translation
            wrench = np.zeros(6) if ee_wrenches is None else ee_wrenches[index]
            transforms.update(self._arrow(f"force_{side}", origin, wrench[:3] * self.wrench_scale))
            transforms.update(self._arrow(f"torque_{side}", origin, wrench[3:] * self.torque_scale))
        return transforms

    def contact_points(self, q: np.ndarray) -> np.ndarray:
        """World positions [m] of the wheels' contact points, shape ``(n_wheels, 3)`` (``robot.contact_points``)."""
        return self.robot.contact_points(q)

    def _contact_axes(self, index: int) -> np.ndarray:
        """Columns: wheel ``index``'s contact frame (forward, lateral, normal) in world axes, at the last ``frame``.

        Forward is the wheel's spin axis crossed with the ground normal, the convention of
        ``robot.contact_forces`` (on a two-wheeled base, whose wheels turn about the axle's
        +y, the heading frame).
        """
        joint, column = self._wheel_axes[index]
        axle = pin.getJointJacobian(self.model, self.data, joint, pin.LOCAL_WORLD_ALIGNED)[3:, column]
        forward = np.array([axle[1], -axle[0], 0.0])  # axle x (0, 0, 1)
        forward /= np.linalg.norm(forward)
        return np.column_stack((forward, (-forward[1], forward[0], 0.0), (0.0, 0.0, 1.0)))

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

    def frames(
        self, playback: Playback, speed: float = 1.0, fps: float = 30.0
    ) -> Iterator[tuple[float, dict[str, np.ndarray]]]:
        """Transforms of each frame of :func:`~krang_dyn.viz.playback.samples`.

        Yields:
            ``(wall-clock time [s] from the start, transforms as :meth:`frame`)``.
        """
        for sample in samples(self.model, playback, speed, fps):
            yield sample.wall_time, self.frame(sample.q, sample.ground_reactions, sample.ee_wrenches)

    def transform_commands(self, transforms: dict[str, np.ndarray]) -> list:
        """The meshcat ``SetTransform`` commands of :meth:`frame`'s output."""
        from meshcat.commands import SetTransform

        return [SetTransform(matrix, meshcat_path(path)) for path, matrix in transforms.items()]


def _meshcat_shape(obj: pin.GeometryObject) -> DrawnShape | None:
    """How meshcat draws a Pinocchio geometry object, or None for a shape it cannot draw."""
    import meshcat.geometry as g

    shape = obj.geometry
    kind = type(shape).__name__
    if kind == "Box":
        half = np.asarray(shape.halfSide, dtype=float)
        return DrawnShape(g.Box((2 * half).tolist()), np.eye(4), half)
    if kind == "Cylinder":
        # coal's cylinders run along z, three.js's along y.
        r, h = float(shape.radius), float(shape.halfLength)
        return DrawnShape(g.Cylinder(2 * h, r), _Y_TO_Z, np.array([r, h, r]))
    if kind == "Sphere":
        r = float(shape.radius)
        return DrawnShape(g.Sphere(r), np.eye(4), np.array([r, r, r]))
    mesh_path = getattr(obj, "meshPath", "")
    if mesh_path and Path(mesh_path).suffix.lower() in (".stl", ".obj", ".dae"):
        loader = {".stl": g.StlMeshGeometry, ".obj": g.ObjMeshGeometry, ".dae": g.DaeMeshGeometry}
        scale = np.diag([*np.asarray(obj.meshScale, dtype=float), 1.0])
        half = np.asarray(getattr(shape, "aabb_radius", 0.1), dtype=float) * np.ones(3)
        return DrawnShape(loader[Path(mesh_path).suffix.lower()].from_file(mesh_path), scale, half)
    return None


def meshcat_path(text: str) -> Any:
    """The meshcat path of ``text`` (slash-separated) in meshcat's scene: ``/meshcat/<text>``."""
    return _path_root(f"meshcat/{text}")


def _path_root(text: str) -> Any:
    """The meshcat path ``/<text>``, outside the scene.

    For meshcat's own ``Background``, ``Grid``, ``Axes``, ``Cameras`` and the scene folder ``meshcat``.
    """
    from meshcat.path import Path as MeshcatPath

    return MeshcatPath(tuple(text.split("/")))


def _translation(point: ArrayLike) -> np.ndarray:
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
    """The view: meshcat's perspective camera at ``position`` [m, world frame] looking at ``target`` [m], z up.

    ``fov_degrees`` is the vertical field of view.

    meshcat 0.3.2's orbit controls always look at (and orbit) the origin of its
    scene, so the drawn world is shifted by ``-target`` (meshcat's scene folder
    with everything this module draws, meshcat's grid and axes) and the camera placed at ``position - target``:
    the picture is that of the documented view and the mouse orbits ``target``.
    """

    position: tuple[float, float, float] = (2.0, 1.3, 1.3)
    target: tuple[float, float, float] = (0.0, 0.0, 0.65)
    fov_degrees: float = 75.0

    def __post_init__(self) -> None:
        position = checks.vector(self.position, 3, "Camera.position")
        target = checks.vector(self.target, 3, "Camera.target")
        if not np.abs(position - target).max() > 0:
            raise InvalidInputError("Camera.position", "a point other than the target", position.tolist())
        fov = checks.positive(self.fov_degrees, "Camera.fov_degrees")
        if not fov < 180.0:
            raise InvalidInputError("Camera.fov_degrees", "an angle in (0, 180) degrees", fov)
        object.__setattr__(self, "position", tuple(position.tolist()))
        object.__setattr__(self, "target", tuple(target.tolist()))
        object.__setattr__(self, "fov_degrees", fov)

    def commands(self) -> list:
        """The meshcat commands that place the camera and shift the drawn world."""
        from meshcat.commands import SetProperty, SetTransform

        offset = np.subtract(self.position, self.target)
        # The camera object lives in meshcat's "rotated" frame (y up): world (x, y, z) is (x, z, -y) there.
        local = [float(offset[0]), float(offset[2]), float(-offset[1])]
        shift = _translation(-np.asarray(self.target, dtype=float))
        return [
            SetTransform(shift, _path_root("meshcat")),
            SetTransform(shift, _path_root("Grid")),
            SetTransform(shift, _path_root("Axes")),
            SetProperty("position", local, _path_root("Cameras/default/rotated/<object>")),
        ]


def view_commands(
    camera: Camera | None = None, background: tuple[float, float, float] | None = None, grid: bool = True
) -> list:
    """Commands for the view: the camera, the background and meshcat's grid and axes.

    Args:
        camera: default :class:`Camera`.
        background: a uniform background colour (RGB in [0, 1]); None keeps meshcat's gradient.
        grid: show meshcat's grid and axes.

    Raises:
        ValueError: ``background`` is not an RGB triple in [0, 1].
    """
    from meshcat.commands import SetProperty

    if camera is not None and not isinstance(camera, Camera):
        raise InvalidTypeError("camera", "a Camera", type(camera).__name__)
    if not isinstance(grid, (bool, np.bool_)):
        raise InvalidTypeError("grid", "True or False", type(grid).__name__)
    commands = (camera or Camera()).commands()
    if background is not None:
        color = checks.vector(background, 3, "background").tolist()
        if not all(0.0 <= c <= 1.0 for c in color):
            raise InvalidInputError("background", "an RGB triple in [0, 1]", repr(background))
        commands += [
            SetProperty("top_color", color, _path_root("Background")),
            SetProperty("bottom_color", color, _path_root("Background")),
        ]
    if not grid:
        commands += [
            SetProperty("visible", False, _path_root("Grid")),
            SetProperty("visible", False, _path_root("Axes")),
        ]
    return commands
