"""The two wheels: where they are, how big, and the ground frame under them.

The wheels may hang from the URDF's root link (the chassis) through fixed or
locked joints, with the axle along any horizontal axis of that link and its
midpoint anywhere.  "Horizontal" and "up" are the root link's own: gravity acts
along its −z axis.  From the geometry this module builds the **ground frame**
``G`` that the planar root joint then moves:

- origin on the ground under the midpoint of the two wheel centres;
- ``y`` along the axle, towards the left wheel; ``z`` up; ``x = y × z`` forward.

Each wheel's radius comes from every source the file offers (its collision and
visual cylinders or spheres), from ``wheel_radius`` when given, and from the
axle's height above the root link when the root lies on the ground; they must
agree, else the load is refused.  Tolerances are relative to the robot's size.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
import yourdfpy

from krang_dyn.errors import InvalidInputError, InvalidTypeError, URDFError
from krang_dyn.model.contacts import Wheel
from krang_dyn.model.urdf import Description

RADIUS_TOLERANCE = 1e-3
"""Relative agreement required between the sources of a wheel radius and of the track width."""

GEOMETRY_TOLERANCE = 1e-6
"""Relative (to the track width) and angular [rad] tolerance of "coaxial", "horizontal", "on the axle"."""

CAMBER_TOLERANCE = 1e-3
"""Largest tilt [rad] of a spin axis out of the horizontal (CAD files round their angles), tested
on the angle itself.  The contact point is taken R below the wheel centre, where a tilt only
changes the spin rate needed for a given rolling speed, by the factor 1 / cos(tilt), which the
speed map keeps."""


def _tilt(axis: np.ndarray, up: np.ndarray) -> float:
    """The angle [rad] of a spin ``axis`` out of the horizontal plane normal to ``up`` (unit vectors).

    Measured as an angle, not through ``1 - |cos|``, which against a limit of 1e-3 lets 0.045 rad through.
    """
    vertical = float(axis @ up)
    return math.atan2(abs(vertical), float(np.linalg.norm(axis - vertical * up)))


@dataclass(frozen=True)
class WheelGeometry:
    """Where the wheels sit, in the ground frame ``G``.

    Attributes:
        left_joint_id, right_joint_id: Pinocchio joint indices of the wheels.
        left_axis, right_axis: unit spin axes in the wheel joint frames, shape ``(3,)``.
        left_axis_sign, right_axis_sign: the wheel joint's spin axis along ``y`` of ``G``
            (the axle, towards the left wheel): +1 if about ``+y``, -1 if about ``-y``
            (exactly ``±cos(tilt)`` for an axis tilted by :data:`CAMBER_TOLERANCE` or less).
        radius: wheel radius ``R`` [m].
        track_width: distance ``L`` between the wheels' mid-planes [m].
        radius_sources: where ``R`` was read, source -> value [m] (all agree).
        ground_in_root: placement of ``G`` in the URDF root link's frame.
        root_link: name of the URDF root link (the chassis the wheels hang from).
    """

    left_joint_id: int
    right_joint_id: int
    left_axis: np.ndarray
    right_axis: np.ndarray
    left_axis_sign: float
    right_axis_sign: float
    radius: float
    track_width: float
    radius_sources: dict[str, float] = field(default_factory=dict)
    ground_in_root: pin.SE3 = field(default_factory=pin.SE3.Identity)
    root_link: str = ""


def locate_wheels(
    description: Description, wheel_joints, wheel_radius: float | None = None, track_width: float | None = None
) -> tuple[pin.Model, WheelGeometry]:
    """Check the wheels and re-express the model's planar root in the ground frame.

    Args:
        description: the checked URDF and its model (planar root on the root link).
        wheel_joints: ``(left, right)`` wheel joint names; "left" is the wheel on
            ``+y`` of ``G``, which this call defines from the wheel centres.
        wheel_radius: ``R`` [m] to use (checked against the file's sources).
        track_width: ``L`` [m] to check the wheel centres against.

    Returns:
        The model whose planar root joint moves ``G`` (a copy), and the geometry.

    Raises:
        InvalidInputError, InvalidTypeError: bad ``wheel_joints``.
        URDFError: wheels that do not hang rigidly from the root, do not share a
            horizontal axle, disagreeing radii or track, or another body that
            touches the ground through a joint left free.
    """
    path, urdf, model = description.path, description.urdf, description.model
    names = _check_names(wheel_joints, description)
    ids = [model.getJointId(name) for name in names]
    for name, joint_id in zip(names, ids, strict=True):
        _check_hangs_from_root(model, joint_id, name, description)

    axes_local, axes, centres, radii = [], [], [], []
    for name, joint_id in zip(names, ids, strict=True):
        placement = model.jointPlacements[joint_id]
        axis_local = _unit(urdf.joint_map[name].axis)
        axis = placement.rotation @ axis_local
        centre, sources = _wheel_shapes(description, name, placement, axis)
        axes_local.append(axis_local)
        axes.append(axis)
        centres.append(centre)
        radii.append(sources)

    across = centres[0] - centres[1]
    track = float(np.linalg.norm(across))
    if track < 1e-9:
        raise URDFError(
            path, "the two wheels are at the same place", f"joints {names[0]!r}, {names[1]!r}", centres[0].tolist()
        )
    axle = across / track
    up = np.array([0.0, 0.0, 1.0])
    if abs(axle @ up) > GEOMETRY_TOLERANCE:
        raise URDFError(
            path,
            f"the axle must be horizontal: the wheel centres must be at one height above the "
            f"root link {_root(urdf)!r} (gravity acts along its -z axis)",
            f"joints {names[0]!r}, {names[1]!r}",
            [c.tolist() for c in centres],
        )
    forward = np.cross(axle, up)
    for name, axis in zip(names, axes, strict=True):
        # A spin axis turned about z would scrub sideways as the wheel rolls.
        if abs(axis @ forward) > GEOMETRY_TOLERANCE:
            raise URDFError(
                path,
                "the wheels must share one axle: this wheel's spin axis (root frame) is not "
                "along the line through both wheel centres " + str(np.round(axle, 9).tolist()),
                f"joint {name!r}",
                np.round(axis, 9).tolist(),
            )
        tilt = _tilt(axis, up)
        if tilt > CAMBER_TOLERANCE:
            raise URDFError(
                path,
                f"the wheel's spin axis is tilted {tilt:.6g} rad out of the horizontal, more than "
                f"the {CAMBER_TOLERANCE:g} rad the rolling model allows (CAMBER_TOLERANCE)",
                f"joint {name!r}",
                tilt,
            )
    root_forward = np.array([1.0, 0.0, 0.0])
    if forward @ root_forward < -0.5:
        raise InvalidInputError(
            "wheel_joints",
            f"(left, right): the left wheel on the +y side of the root link "
            f"{_root(urdf)!r}, so that forward is its +x axis",
            f"{names!r}, the other way round",
        )
    midpoint = 0.5 * (centres[0] + centres[1])
    radius, sources = _radius(path, names, radii, float(midpoint @ up), wheel_radius, _root(urdf))
    if track_width is not None and abs(track_width - track) > RADIUS_TOLERANCE * track:
        raise URDFError(
            path,
            f"track_width {track_width} m does not match the distance between the wheel centres, {track} m",
            f"joints {names[0]!r}, {names[1]!r}",
            track,
        )

    ground = pin.SE3(np.column_stack((forward, axle, up)), midpoint - radius * up)
    moved = _reexpress_root(model, ground)
    geometry = WheelGeometry(
        ids[0],
        ids[1],
        axes_local[0],
        axes_local[1],
        float(axes[0] @ axle),
        float(axes[1] @ axle),
        radius,
        track,
        sources,
        ground,
        _root(urdf),
    )
    _check_nothing_else_touches(description, moved, geometry)
    return moved, geometry


def _check_names(wheel_joints, description: Description) -> tuple[str, str]:
    if isinstance(wheel_joints, str) or not isinstance(wheel_joints, (tuple, list)) or len(wheel_joints) != 2:
        raise InvalidTypeError("wheel_joints", "a (left, right) pair of joint names", repr(wheel_joints))
    left, right = wheel_joints
    for name in (left, right):
        if not isinstance(name, str):
            raise InvalidTypeError("wheel_joints", "joint names (str)", repr(name))
        joint = description.urdf.joint_map.get(name)
        if joint is None:
            raise InvalidInputError("wheel_joints", f"joint names of {description.path}", repr(name))
        if name in description.locked:
            raise InvalidInputError("wheel_joints", "wheel joints that are not locked", repr(name))
        if joint.type not in ("continuous", "revolute"):
            raise URDFError(
                description.path, "a wheel joint must be continuous or revolute", f"joint {name!r}", joint.type
            )
    if left == right:
        raise InvalidInputError("wheel_joints", "two different joints", repr(wheel_joints))
    return left, right


def _check_hangs_from_root(model: pin.Model, joint_id: int, name: str, description: Description) -> None:
    if model.parents[joint_id] == 1:
        return
    between = []
    parent = model.parents[joint_id]
    while parent > 1:
        between.append(model.names[parent])
        parent = model.parents[parent]
    raise URDFError(
        description.path,
        "a wheel must hang from the root link through fixed or locked joints; "
        f"this one hangs from it through {between[::-1]}: add them to locked_joints (e.g. a "
        "suspension), or load a description rooted at the wheels' chassis",
        f"joint {name!r}",
        between[::-1],
    )


def _unit(axis) -> np.ndarray:
    axis = np.array([1.0, 0.0, 0.0]) if axis is None else np.asarray(axis, dtype=float)
    return axis / np.linalg.norm(axis)


def _root(urdf) -> str:
    children = {joint.child for joint in urdf.joint_map.values()}
    roots = [name for name in urdf.link_map if name not in children]
    return roots[0] if roots else ""


@dataclass(frozen=True)
class RoundShape:
    """A cylinder or a sphere of a URDF link: what a wheel's radius can be read from.

    Attributes:
        label: which shape of the link, e.g. ``"collision cylinder 0"`` (index among that kind's shapes).
        radius: its radius [m].
        centre: its centre, shape ``(3,)`` [m], in the frame the link was placed in.
        axis: a cylinder's unit axis in that frame, shape ``(3,)``; ``None`` for a sphere.
    """

    label: str
    radius: float
    centre: np.ndarray
    axis: np.ndarray | None


def round_shapes(link, placement: pin.SE3, kinds: tuple[str, ...] = ("collision", "visual")) -> list[RoundShape]:
    """The cylinders and spheres of a yourdfpy ``link`` whose frame sits at ``placement``.

    ``kinds`` selects the link's ``"collision"`` and/or ``"visual"`` shapes; the others
    (boxes, meshes) are skipped.  One reader for the two wheel models: this module's
    (every round shape must give the same radius) and
    :func:`rim_from_urdf` (the largest cylinder is the rim).
    """
    found = []
    for kind in kinds:
        for index, shape in enumerate(link.collisions if kind == "collision" else link.visuals):
            geometry = shape.geometry
            if geometry is None or (geometry.cylinder is None and geometry.sphere is None):
                continue
            origin = np.eye(4) if shape.origin is None else np.asarray(shape.origin)
            pose = placement * pin.SE3(origin[:3, :3], origin[:3, 3])
            if geometry.cylinder is not None:
                found.append(
                    RoundShape(
                        f"{kind} cylinder {index}",
                        float(geometry.cylinder.radius),
                        pose.translation.copy(),
                        pose.rotation[:, 2].copy(),
                    )
                )
            else:
                found.append(
                    RoundShape(f"{kind} sphere {index}", float(geometry.sphere.radius), pose.translation.copy(), None)
                )
    return found


def _wheel_shapes(
    description: Description, name: str, placement: pin.SE3, axis: np.ndarray
) -> tuple[np.ndarray, dict[str, float]]:
    """The wheel's centre in the root frame and its radii, one per round shape of its link."""
    link = description.urdf.link_map[description.urdf.joint_map[name].child]
    sources: dict[str, float] = {}
    centres = []
    for shape in round_shapes(link, placement):
        if shape.axis is not None and np.linalg.norm(np.cross(shape.axis, axis)) > GEOMETRY_TOLERANCE:
            continue  # a cylinder across the axle (e.g. a hub detail) is not the tread
        offset = shape.centre - placement.translation
        if np.linalg.norm(np.cross(offset, axis)) > GEOMETRY_TOLERANCE * max(shape.radius, 1e-3):
            raise URDFError(
                description.path,
                f"the centre of the wheel's {shape.label} is off the joint axis",
                f"link {link.name!r}",
                shape.centre.tolist(),
            )
        sources[f"{link.name} {shape.label}"] = shape.radius
        centres.append(shape.centre)
    # The mid-plane of the tread: the round shapes' centre; the joint origin if there is none.
    centre = np.mean(centres, axis=0) if centres else placement.translation.copy()
    return centre, sources


def _radius(
    path, names, per_wheel: list[dict[str, float]], height: float, wheel_radius: float | None, root: str
) -> tuple[float, dict[str, float]]:
    sources = {**per_wheel[0], **per_wheel[1]}
    if wheel_radius is not None:
        sources["wheel_radius"] = wheel_radius
    if not sources:
        if height <= 0.0:
            raise URDFError(
                path,
                "no wheel radius: the wheel links have no cylinder or sphere and the axle is "
                f"not above the root link {root!r}; pass wheel_radius",
                f"joints {names}",
                height,
            )
        # The root link lies on the ground: the axle height is the radius.
        return height, {f"axle height above {root}": height}
    reference = wheel_radius if wheel_radius is not None else next(iter(sources.values()))
    for side, wheel in zip(names, per_wheel, strict=True):
        for value in wheel.values():
            if abs(value - reference) > RADIUS_TOLERANCE * reference:
                raise URDFError(
                    path,
                    f"wheel radius sources disagree: {sources} m (left and right wheels of "
                    "different radii are not supported)",
                    f"joint {side!r}",
                    value,
                )
    if reference <= 0.0:
        raise URDFError(path, "the wheel radius must be > 0", f"joints {names}", reference)
    if abs(height - reference) <= RADIUS_TOLERANCE * reference:
        sources[f"axle height above {root}"] = height  # the root lies on the ground and agrees
    return float(reference), sources


def _reexpress_root(model: pin.Model, ground: pin.SE3) -> pin.Model:
    """A copy of ``model`` whose planar joint (joint 1) has the frame ``ground``.

    Instead of the URDF root link's frame: the root body, its children and frames are
    re-expressed in ``G``.
    """
    moved = model.copy()
    moved.inertias[1] = ground.actInv(model.inertias[1])
    for joint_id in range(2, model.njoints):
        if model.parents[joint_id] == 1:
            moved.jointPlacements[joint_id] = ground.actInv(model.jointPlacements[joint_id])
    for frame_id, frame in enumerate(model.frames):
        if frame.parentJoint == 1 and not (frame.type == pin.FrameType.JOINT and frame.name == model.names[1]):
            moved.frames[frame_id].placement = ground.actInv(frame.placement)
    return moved


def _check_nothing_else_touches(description: Description, model: pin.Model, wheels: WheelGeometry) -> None:
    """Refuse a free joint that carries a body touching the ground (a caster swivel left free).

    The rolling model has no contact for it, so its speed would be free.
    """
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    wheel_ids = (wheels.left_joint_id, wheels.right_joint_id)
    tolerance = RADIUS_TOLERANCE * wheels.radius
    for link in description.urdf.link_map.values():
        if not model.existBodyName(link.name):
            continue
        frame = model.frames[model.getBodyId(link.name)]
        chain = _joints_to_root(model, frame.parentJoint)
        if any(j in wheel_ids for j in chain):
            continue
        free = [model.names[j] for j in chain if j > 1]
        if not free:
            continue
        placement = data.oMf[model.getBodyId(link.name)]
        lowest = _lowest_point(link, placement)
        if lowest is not None and lowest <= tolerance:
            raise URDFError(
                description.path,
                f"touches the ground ({lowest:.4g} m) and hangs from the chassis "
                f"through free joint(s) {free[::-1]}: the rolling model has no contact for it; hold "
                "them with locked_joints (casters, caster wheels, suspension)",
                f"link {link.name!r}",
                free[::-1],
            )


def _joints_to_root(model: pin.Model, joint_id: int) -> list[int]:
    chain = []
    while joint_id > 0:
        chain.append(joint_id)
        joint_id = model.parents[joint_id]
    return chain


def _lowest_point(link, placement: pin.SE3) -> float | None:
    """Lowest height [m] of the link's primitive shapes, ``None`` if it has none (meshes are not read).

    Its collision shapes, or its visual ones if it has no collision shape: a wheel drawn but not
    given a collision shape still touches the ground.
    """
    lowest = None
    for shape in link.collisions or link.visuals:
        geometry = shape.geometry
        if geometry is None:
            continue
        origin = np.eye(4) if shape.origin is None else np.asarray(shape.origin)
        rotation = placement.rotation @ origin[:3, :3]
        centre = (placement.translation + placement.rotation @ origin[:3, 3])[2]
        if geometry.sphere is not None:
            z = centre - geometry.sphere.radius
        elif geometry.cylinder is not None:
            tilt = abs(rotation[2, 2])
            z = (
                centre
                - tilt * geometry.cylinder.length / 2
                - math.sqrt(max(0.0, 1 - tilt**2)) * geometry.cylinder.radius
            )
        elif geometry.box is not None:
            z = centre - 0.5 * float(np.abs(rotation[2]) @ np.asarray(geometry.box.size))
        else:
            continue
        lowest = z if lowest is None else min(lowest, z)
    return lowest


def rim_from_urdf(model: pin.Model, urdf: yourdfpy.URDF, urdf_path: str | os.PathLike, joint_name: str) -> Wheel:
    """The rim of wheel joint ``joint_name``: the largest collision cylinder on its body.

    A link without collision geometry offers its visual cylinders instead.

    The centre and radius come from that cylinder (not the joint origin, nor
    any ``..._contact`` frame); its axis must be the joint's axis and its
    centre on it, or the wheel would wobble.

    Raises:
        URDFError: no such revolute/continuous joint, no cylinder, or a cylinder off the joint axis.
    """
    path = str(urdf_path)
    if not isinstance(joint_name, str) or not model.existJointName(joint_name):
        raise URDFError(path, "no such joint (wheel_joints)", f"joint {joint_name!r}", joint_name)
    joint_id = model.getJointId(joint_name)
    joint = urdf.joint_map.get(joint_name)
    if joint is None or joint.type not in ("revolute", "continuous"):
        raise URDFError(
            path,
            "a wheel joint must be revolute or continuous",
            f"joint {joint_name!r}",
            None if joint is None else joint.type,
        )
    axis = np.array([1.0, 0.0, 0.0]) if joint.axis is None else np.asarray(joint.axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    best: tuple[RoundShape, str] | None = None
    for link in urdf.robot.links:
        if not model.existFrame(link.name, pin.BODY):
            continue
        frame = model.frames[model.getFrameId(link.name, pin.BODY)]
        if frame.parentJoint != joint_id:
            continue
        # collision shapes first: visual ones only if the link has no collision shape
        for shape in round_shapes(link, frame.placement, ("collision",) if link.collisions else ("visual",)):
            if shape.axis is not None and (best is None or shape.radius > best[0].radius):
                best = (shape, link.name)
    if best is None:
        raise URDFError(
            path, "the wheel's body has no collision cylinder to read its rim from", f"joint {joint_name!r}"
        )
    rim, link_name = best
    radius, centre = rim.radius, rim.centre
    cylinder_axis = rim.axis
    assert cylinder_axis is not None  # only cylinders were kept
    if np.linalg.norm(np.cross(cylinder_axis, axis)) > 1e-9 or np.linalg.norm(np.cross(centre, axis)) > 1e-9:
        raise URDFError(
            path,
            "the wheel's collision cylinder must be centred on the joint axis and turn about it",
            f"link {link_name!r}",
            {"cylinder_axis": cylinder_axis.tolist(), "centre": centre.tolist()},
        )
    return Wheel(joint_name, joint_id, centre.copy(), axis, radius)
