"""URDF -> checked description and Pinocchio model with a planar root.

Reading a robot description is where most of what can go wrong with a
third-party robot shows up, so this module checks everything the rolling model
relies on before any dynamics is computed, and says which file, link or joint
and which value is at fault (:class:`krang_dyn.errors.URDFError`).

Before any URDF parser builds the file (:func:`check_structure`, on the XML itself):

- the tree: every link and joint named once, every joint's parent and child links
  present, no joint naming one link as both (a self-loop makes
  ``pinocchio.buildModelFromUrdf`` loop for good), one parent joint per link, one
  root link, no cycle;
- every number: the right count of finite numbers in each origin (``xyz``,
  ``rpy``), mass, inertia, axis, limit, dynamics, mimic, safety controller,
  calibration and geometry attribute, within the physical bounds
  :data:`MAX_MASS`, :data:`MAX_LENGTH`, :data:`MAX_ANGLE`, :data:`MAX_INERTIA`,
  :data:`MAX_VALUE`.

Then, on the parsed file:

- physical inertias: mass finite and > 0 wherever a link has inertia, rotational
  inertia symmetric, positive semi-definite and within the triangle inequality
  (to a tolerance relative to the robot's own scale);
- joints: axes of non-zero length, limits ordered, no ``floating`` or ``planar``
  joint (the package adds its own planar root), mimic joints only when locked;
- locked joints exist and their values are within the joint's limits;

and on the built model (locked joints removed): every joint left free moves mass
(a prismatic joint) or rotational inertia about its axis (a revolute one), so
that the mass matrix is positive definite (:func:`check_moving_bodies`): a
massless leaf joint, or a point mass on its own joint's axis, is refused by name.

Parsers' own messages are kept off the user's terminal.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import tempfile
import xml.etree.ElementTree as ElementTree
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import yourdfpy

from krang_dyn.errors import InvalidInputError, InvalidTypeError, URDFError

INERTIA_TOLERANCE = 1e-7
"""Tolerance of the inertia checks, relative to the robot's scale (total mass times its size squared)."""

MOTION_TOLERANCE = 1e-12
"""Least inertia a free joint must move, relative to the robot's scale: its total mass [kg] for a
translation, total mass times its size squared [kg m^2] for a rotation.  Rounding leaves about
1e-16 of the scale where a joint moves nothing; the lightest joints of the robots the tests load
(TIAGo's wrist, Stretch's wheels) move about 1e-7 of it."""

MAX_MASS = 1e6
"""Largest mass of one link [kg] (the heaviest wheeled machines weigh a few 1e5 kg)."""
MAX_LENGTH = 1e3
"""Largest offset or shape size [m]."""
MAX_ANGLE = 1e3
"""Largest roll, pitch or yaw of an origin [rad] (beyond, their sines lose their digits)."""
MAX_INERTIA = MAX_MASS * MAX_LENGTH**2
"""Largest entry of a link's rotational inertia [kg m^2]."""
MAX_VALUE = 1e9
"""Largest magnitude of any other number: joint limits, efforts, speeds, damping, friction, mimic
factors, mesh scales."""


@dataclass(frozen=True)
class Description:
    """A checked URDF and the Pinocchio model built from it.

    Attributes:
        path: the URDF file.
        urdf: the parsed file (geometry look-ups: wheel cylinders, collision shapes).
        model: Pinocchio model with a planar (or free-flyer) root joint (joint 1) whose
            frame is the URDF's root link, locked joints removed.
        locked: locked joint name -> the value it is held at [rad or m].
    """

    path: Path
    urdf: yourdfpy.URDF
    model: pin.Model
    locked: dict[str, float]


def load_description(urdf_path: str | os.PathLike, locked_joints=(), root: str = "planar") -> Description:
    """Read, check and build ``urdf_path`` with ``locked_joints`` held fixed.

    Args:
        urdf_path: the URDF file.
        root: the root joint Pinocchio puts on the URDF's root link: ``"planar"``
            (x, y, psi on the ground) or ``"free_flyer"``.
        locked_joints: joint names (held at 0, or at the middle of their limits
            when 0 is outside them) or a mapping joint name -> value [rad or m].

    Raises:
        URDFError: the file is missing, unreadable, not one tree, holds a number
            that is not finite or beyond the physical bounds, or fails a physical
            check (see the module); its ``path``, ``element`` and ``value`` say where.
        InvalidInputError: ``locked_joints`` names an unknown joint or a value
            outside the joint's limits.
    """
    if root not in ("planar", "free_flyer"):
        raise InvalidInputError("root", "'planar' or 'free_flyer'", repr(root))
    path = _check_path(urdf_path)
    check_structure(path)
    urdf = _read(path)
    check_physical(urdf, path)
    locked = _locked_values(urdf, path, locked_joints)
    _check_mimic_and_root_joints(urdf, path, locked)
    with _quiet():
        try:
            root_joint = pin.JointModelFreeFlyer() if root == "free_flyer" else pin.JointModelPlanar()
            model = pin.buildModelFromUrdf(str(path), root_joint)
        except (ValueError, RuntimeError) as error:
            raise URDFError(path, f"Pinocchio cannot load it ({error})") from None
    if locked:
        model = _lock(model, locked)
    check_moving_bodies(model, urdf, path)
    return Description(path, urdf, model, locked)


def _check_path(urdf_path) -> Path:
    if not isinstance(urdf_path, (str, os.PathLike)):
        raise InvalidTypeError("urdf_path", "a path to a URDF file", type(urdf_path).__name__)
    path = Path(urdf_path)
    if not path.is_file():
        raise URDFError(path, "no URDF file there")
    return path


def _read(path: Path) -> yourdfpy.URDF:
    with _quiet():
        try:
            return yourdfpy.URDF.load(
                str(path), build_scene_graph=False, load_meshes=False, load_collision_meshes=False
            )
        except Exception as error:  # yourdfpy raises lxml's and its own errors
            raise URDFError(path, f"not a valid URDF ({type(error).__name__}: {error})") from None


# -- the XML, before any parser builds it -------------------------------------------------------

_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")


def check_structure(path: str | os.PathLike) -> None:
    """Refuse a file that is not one tree of named links and joints with bounded, finite numbers.

    Read from the XML itself, so that nothing reaches a parser that could loop on it
    (see the module docstring for the list).

    Raises:
        URDFError: naming the file, the link or joint (``element``) and the value.
    """
    path = Path(path)
    robot = _parse_xml(path)
    links = _named(robot, "link", path)
    joints = _named(robot, "joint", path)
    if not links:
        raise URDFError(path, "has no <link>: a robot needs at least its root link", "", 0)
    for name, link in links.items():
        _check_link_numbers(link, f"link {name!r}", path)
    parent_joint: dict[str, str] = {}  # child link -> the joint it hangs from
    children: dict[str, list[str]] = {name: [] for name in links}
    for name, joint in joints.items():
        where = f"joint {name!r}"
        kind = joint.get("type")
        if kind not in _JOINT_TYPES:
            raise URDFError(path, f"type must be one of {_JOINT_TYPES}", where, kind)
        parent = _joint_link(joint, "parent", links, where, path)
        child = _joint_link(joint, "child", links, where, path)
        if parent == child:
            raise URDFError(
                path,
                f"names link {child!r} as both its parent and its child (a self-loop): a joint "
                "joins two different links",
                where,
                child,
            )
        if child in parent_joint:
            raise URDFError(
                path,
                f"link {child!r} already hangs from joint {parent_joint[child]!r}: each link has "
                "one parent joint (the file has a cycle or a second parent)",
                where,
                child,
            )
        parent_joint[child] = name
        children[parent].append(child)
        _check_joint_numbers(joint, kind, where, path)
    roots = [name for name in links if name not in parent_joint]
    if len(roots) > 1:
        raise URDFError(
            path,
            f"has {len(roots)} root links {roots}: a robot is one tree with one root link "
            "(join the others to it with a joint, or remove them)",
            f"link {roots[1]!r}",
            roots,
        )
    reached, stack = set(roots), list(roots)
    while stack:
        for child in children[stack.pop()]:
            reached.add(child)
            stack.append(child)
    if len(reached) < len(links):
        cycle = _cycle([name for name in links if name not in reached][0], parent_joint, joints)
        raise URDFError(
            path, f"joints {cycle} form a cycle: a robot description is a tree", f"joint {cycle[0]!r}", cycle
        )


def _parse_xml(path: Path) -> ElementTree.Element:
    try:
        robot = ElementTree.parse(path).getroot()
    except ElementTree.ParseError as error:
        raise URDFError(path, f"not valid XML ({error})", "", str(error)) from None
    except OSError as error:
        raise URDFError(path, f"cannot be read ({error})", "", str(error)) from None
    if robot.tag != "robot":
        raise URDFError(path, "the root element must be <robot>", "", f"<{robot.tag}>")
    return robot


def _named(robot: ElementTree.Element, tag: str, path: Path) -> dict[str, ElementTree.Element]:
    """The ``<robot>``'s own ``tag`` children by name.

    Those inside ``<transmission>``, ``<gazebo>``, ... are not the tree's.
    """
    found: dict[str, ElementTree.Element] = {}
    for index, element in enumerate(robot.findall(tag)):
        name = element.get("name")
        if not name:
            raise URDFError(path, f"a <{tag}> needs a name", f"{tag} number {index + 1}", name)
        if name in found:
            raise URDFError(
                path, f"two <{tag}> elements have this name: each {tag} has its own", f"{tag} {name!r}", name
            )
        found[name] = element
    return found


def _joint_link(
    joint: ElementTree.Element, role: str, links: Mapping[str, ElementTree.Element], where: str, path: Path
) -> str:
    elements = joint.findall(role)
    if len(elements) != 1:
        raise URDFError(path, f"needs one <{role} link=...>, has {len(elements)}", where, len(elements))
    name = elements[0].get("link")
    if name is None or name not in links:
        raise URDFError(path, f"its {role} link is not a <link> of the file", where, name)
    return name


def _cycle(start: str, parent_joint: Mapping[str, str], joints: Mapping[str, ElementTree.Element]) -> list[str]:
    """The joints of the cycle reached by walking up from link ``start`` (every link on it has a parent joint)."""
    seen: list[str] = []
    link = start
    while parent_joint[link] not in seen:
        seen.append(parent_joint[link])
        parent = joints[parent_joint[link]].find("parent")
        assert parent is not None  # checked by _joint_link
        link = str(parent.get("link"))
    return seen[seen.index(parent_joint[link]) :]


def _numbers(
    element: ElementTree.Element | None,
    attribute: str,
    counts: tuple[int, ...],
    what: str,
    where: str,
    path: Path,
    bound: float,
    unit: str,
    low: float = -math.inf,
) -> list[float] | None:
    """The numbers of ``element``'s ``attribute``, ``None`` where absent.

    ``counts`` of them, finite, within ``[max(low, -bound), bound]``.
    """
    if element is None or attribute not in element.attrib:
        return None
    text = element.attrib[attribute]
    counts_text = " or ".join(map(str, counts))
    try:
        values = [float(part) for part in text.split()]
    except ValueError:
        raise URDFError(path, f"{what} must be {counts_text} number(s)", where, text) from None
    if len(values) not in counts:
        raise URDFError(path, f"{what} must be {counts_text} number(s), has {len(values)}", where, text)
    shown: Any = values[0] if len(values) == 1 else values
    if not all(math.isfinite(value) for value in values):
        raise URDFError(path, f"{what} must be finite", where, shown)
    lowest = max(low, -bound)
    for value in values:
        if not lowest <= value <= bound:
            within = f"[{lowest:g}, {bound:g}]" if lowest > -bound else f"at most {bound:g} in magnitude"
            raise URDFError(path, f"{what} must be {within} {unit}".rstrip(), where, shown)
    return values


def _check_origin(element: ElementTree.Element, context: str, where: str, path: Path) -> None:
    origins = element.findall("origin")
    if len(origins) > 1:
        raise URDFError(path, f"{context} has {len(origins)} <origin> elements, at most one", where, len(origins))
    for origin in origins:
        _numbers(origin, "xyz", (3,), f"{context}<origin xyz>", where, path, MAX_LENGTH, "m")
        _numbers(origin, "rpy", (3,), f"{context}<origin rpy>", where, path, MAX_ANGLE, "rad")


def _check_link_numbers(link: ElementTree.Element, where: str, path: Path) -> None:
    inertials = link.findall("inertial")
    if len(inertials) > 1:
        raise URDFError(path, f"has {len(inertials)} <inertial> elements, at most one", where, len(inertials))
    for inertial in inertials:
        _check_origin(inertial, "<inertial>", where, path)
        mass = inertial.find("mass")
        if mass is None or "value" not in mass.attrib:
            raise URDFError(path, "<inertial> needs <mass value=...>", where, None)
        value = _numbers(mass, "value", (1,), "<mass value>", where, path, MAX_MASS, "kg", low=0.0)
        assert value is not None
        inertia = inertial.find("inertia")
        names = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        missing = [name for name in names if inertia is None or name not in inertia.attrib]
        if missing:
            raise URDFError(
                path, f"<inertial> needs <inertia> with {', '.join(names)}; missing {missing}", where, missing
            )
        for name in names:
            _numbers(inertia, name, (1,), f"<inertia {name}>", where, path, MAX_INERTIA, "kg m^2")
    for kind in ("visual", "collision"):
        for index, shape in enumerate(link.findall(kind)):
            context = f"<{kind}> {index}: "
            _check_origin(shape, context, where, path)
            geometry = shape.find("geometry")
            if geometry is None:
                continue
            _numbers(geometry.find("box"), "size", (3,), f"{context}<box size>", where, path, MAX_LENGTH, "m", 0.0)
            for tag, attribute in (("cylinder", "radius"), ("cylinder", "length"), ("sphere", "radius")):
                _numbers(
                    geometry.find(tag),
                    attribute,
                    (1,),
                    f"{context}<{tag} {attribute}>",
                    where,
                    path,
                    MAX_LENGTH,
                    "m",
                    0.0,
                )
            _numbers(geometry.find("mesh"), "scale", (1, 3), f"{context}<mesh scale>", where, path, MAX_VALUE, "")
            material = shape.find("material")
            color = None if material is None else material.find("color")
            _numbers(color, "rgba", (4,), f"{context}<color rgba>", where, path, 1.0, "", 0.0)


_JOINT_NUMBERS = (
    ("limit", ("lower", "upper"), -math.inf),
    ("limit", ("effort", "velocity"), 0.0),
    ("dynamics", ("damping", "friction"), 0.0),
    ("mimic", ("multiplier", "offset"), -math.inf),
    ("safety_controller", ("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity"), -math.inf),
    ("calibration", ("rising", "falling"), -math.inf),
)


def _check_joint_numbers(joint: ElementTree.Element, kind: str, where: str, path: Path) -> None:
    _check_origin(joint, "", where, path)
    axis = _numbers(joint.find("axis"), "xyz", (3,), "<axis xyz>", where, path, MAX_VALUE, "")
    if axis is not None and kind in ("revolute", "continuous", "prismatic") and math.hypot(*axis) < 1e-9:
        raise URDFError(path, "joint axis must be finite and of non-zero length", where, axis)
    for tag, attributes, low in _JOINT_NUMBERS:
        for attribute in attributes:
            _numbers(joint.find(tag), attribute, (1,), f"<{tag} {attribute}>", where, path, MAX_VALUE, "", low)


# -- the parsed file ----------------------------------------------------------------------------


def mass_fault(mass: float | None, inertia: np.ndarray) -> tuple[str, object] | None:
    """Why ``mass`` [kg] cannot carry the rotational inertia ``inertia`` (3, 3) [kg m^2], and the value at fault.

    None if it can: a finite mass, > 0 wherever there is inertia, and finite inertia.
    """
    if mass is None or not math.isfinite(mass):
        return "mass must be finite", mass
    if not np.isfinite(inertia).all():
        return "inertia must be finite", inertia.tolist()
    if mass < 0 or (mass == 0 and inertia.any()):
        return "mass must be > 0 where a link has inertia", mass
    return None


def inertia_fault(inertia: np.ndarray, tolerance: float) -> tuple[str, object] | None:
    """Why ``inertia`` (3, 3) [kg m^2], about the centre of mass, is no rigid body's, and the value at fault.

    None if it is one: symmetric, positive semi-definite, principal moments within the
    triangle inequality, each to ``tolerance`` [kg m^2].
    """
    if np.abs(inertia - inertia.T).max() > tolerance:
        return "inertia must be symmetric", inertia.tolist()
    moments = np.linalg.eigvalsh(inertia)
    if moments[0] < -tolerance:
        return "inertia must be positive semi-definite (principal moments >= 0)", moments.tolist()
    if moments[0] + moments[1] < moments[2] - tolerance:
        return "principal moments must satisfy the triangle inequality (I1 + I2 >= I3)", moments.tolist()
    return None


def check_physical(urdf: yourdfpy.URDF, path: Path) -> None:
    """Refuse inertias and joints no physical robot has (see the module docstring).

    ``urdf`` is a file :func:`check_structure` passed: its numbers are finite and bounded.
    """
    links = list(urdf.link_map.values())
    masses = []
    for link in links:
        inertial = link.inertial
        if inertial is None:
            continue
        mass = float(inertial.mass) if inertial.mass is not None else 0.0
        inertia = np.asarray(inertial.inertia if inertial.inertia is not None else np.zeros((3, 3)), dtype=float)
        fault = mass_fault(mass, inertia)
        if fault is not None:
            raise URDFError(path, fault[0], f"link {link.name!r}", fault[1])
        masses.append(mass)
    size = _size(urdf)
    scale = max(sum(masses), 1e-12) * size**2
    for link in links:
        inertial = link.inertial
        if inertial is None or inertial.inertia is None:
            continue
        fault = inertia_fault(np.asarray(inertial.inertia, dtype=float), INERTIA_TOLERANCE * scale)
        if fault is not None:
            raise URDFError(path, fault[0], f"link {link.name!r}", fault[1])
    for joint in urdf.joint_map.values():
        limit = joint.limit
        if (
            joint.type in ("revolute", "prismatic")
            and limit is not None
            and limit.lower is not None
            and limit.upper is not None
            and limit.lower > limit.upper
        ):
            raise URDFError(
                path, "joint limits must have lower <= upper", f"joint {joint.name!r}", (limit.lower, limit.upper)
            )


def check_model_inertias(model: pin.Model, path: str | os.PathLike) -> None:
    """The checks of :func:`check_physical` on the bodies of a built model, e.g. after editing its inertias.

    Each joint's body (``model.inertias``, the links it carries lumped into one) must have a
    finite mass, > 0 wherever it has inertia, a finite centre of mass and a rotational
    inertia that is a rigid body's, to the tolerance the loader uses, relative to the
    model's total mass and size (its largest joint or frame offset).

    Raises:
        URDFError: naming the body (``"body of joint 'torso_joint'"``) and the value.
    """
    bodies = [(model.names[j], model.inertias[j]) for j in range(1, model.njoints)]
    for name, body in bodies:
        fault = mass_fault(body.mass, np.asarray(body.inertia))
        if fault is None and not np.isfinite(body.lever).all():
            fault = "centre of mass must be finite", np.asarray(body.lever).tolist()
        if fault is not None:
            raise URDFError(path, fault[0], f"body of joint {name!r}", fault[1])
    offsets = [
        float(np.linalg.norm(p.translation)) for p in [*model.jointPlacements, *(f.placement for f in model.frames)]
    ]
    scale = max(sum(body.mass for _, body in bodies), 1e-12) * max([1e-3, *offsets]) ** 2
    for name, body in bodies:
        fault = inertia_fault(np.asarray(body.inertia), INERTIA_TOLERANCE * scale)
        if fault is not None:
            raise URDFError(path, fault[0], f"body of joint {name!r}", fault[1])


def _size(urdf: yourdfpy.URDF) -> float:
    """A length of the robot's own scale [m]: the largest joint offset (at least 1 mm)."""
    offsets = [
        float(np.linalg.norm(joint.origin[:3, 3])) for joint in urdf.joint_map.values() if joint.origin is not None
    ]
    return max([1e-3, *offsets])


def _locked_values(urdf: yourdfpy.URDF, path: Path, locked_joints) -> dict[str, float]:
    if isinstance(locked_joints, str):
        raise InvalidTypeError("locked_joints", "joint names or a mapping name -> value", "a str")
    if isinstance(locked_joints, Mapping):
        items = list(locked_joints.items())
    else:
        try:
            items = [(name, None) for name in locked_joints]
        except TypeError:
            raise InvalidTypeError(
                "locked_joints", "joint names or a mapping name -> value", type(locked_joints).__name__
            ) from None
    values: dict[str, float] = {}
    for name, value in items:
        if not isinstance(name, str):
            raise InvalidTypeError("locked_joints", "joint names (str)", repr(name))
        joint = urdf.joint_map.get(name)
        if joint is None or joint.type == "fixed":
            raise InvalidInputError("locked_joints", f"movable joints of {path}", repr(name))
        if name in values:
            raise InvalidInputError("locked_joints", "each joint once", f"{name!r} twice")
        if joint.type not in ("revolute", "continuous", "prismatic"):
            raise InvalidInputError(
                "locked_joints", "revolute, continuous or prismatic joints", f"{name!r} ({joint.type})"
            )
        low, high = _limits(joint)
        if value is None:
            value = 0.0 if low <= 0.0 <= high else 0.5 * (low + high)
        elif isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise InvalidTypeError(f"locked_joints[{name!r}]", "a real number", type(value).__name__)
        value = float(value)
        if not (math.isfinite(value) and low <= value <= high):
            raise InvalidInputError(f"locked_joints[{name!r}]", f"a finite value within [{low}, {high}]", value)
        values[name] = value
    return values


def _limits(joint) -> tuple[float, float]:
    limit = joint.limit
    if (
        joint.type == "continuous"
        or limit is None
        or limit.lower is None
        or limit.upper is None
        or (limit.lower == 0.0 and limit.upper == 0.0)
    ):  # URDF revolute joints with no limits
        return -math.inf, math.inf
    return float(limit.lower), float(limit.upper)


def _check_mimic_and_root_joints(urdf: yourdfpy.URDF, path: Path, locked: Mapping[str, float]) -> None:
    for joint in urdf.joint_map.values():
        if joint.type in ("floating", "planar"):
            raise URDFError(
                path,
                f"is a {joint.type} joint: krang-dyn gives the robot its own planar rolling "
                "root, so load a description whose root link is the robot's chassis (remove this "
                "joint and its parent link)",
                f"joint {joint.name!r}",
                joint.type,
            )
        if joint.mimic is not None and joint.name not in locked:
            raise URDFError(
                path,
                f"mimics joint {joint.mimic.joint!r}; the rolling model would make it an "
                "independent speed: hold it with locked_joints",
                f"joint {joint.name!r}",
                joint.mimic.joint,
            )


def _lock(model: pin.Model, locked: Mapping[str, float]) -> pin.Model:
    q = pin.neutral(model)
    ids = []
    for name, value in locked.items():
        joint = model.joints[model.getJointId(name)]
        if joint.nq == 2:  # continuous: (cos, sin)
            q[joint.idx_q], q[joint.idx_q + 1] = math.cos(value), math.sin(value)
        else:
            q[joint.idx_q] = value
        ids.append(model.getJointId(name))
    return pin.buildReducedModel(model, ids, q)


def check_moving_bodies(model: pin.Model, urdf: yourdfpy.URDF, path: Path) -> None:
    """Refuse a joint of ``model`` that moves no inertia along one of its speeds.

    The mass matrix is positive definite at a configuration exactly when every pivot
    ``D`` of its factorisation along the tree (Pinocchio's ``cholesky.decompose``,
    ``M = U D U^T``) is: ``D`` of a speed is the inertia its joint moves once the joints
    it carries move freely.  Checked at the neutral configuration (locked joints held);
    zero for a massless leaf joint, a point mass on its own joint's axis, or a root link
    without inertia whose children all turn about one axis.

    Raises:
        URDFError: naming the joint (or, for the root joint, the root link) and the pivot [kg or kg m^2].
    """
    data = model.createData()
    pin.crba(model, data, pin.neutral(model))
    pin.cholesky.decompose(model, data)
    mass = float(sum(inertia.mass for inertia in model.inertias))
    size = _size(urdf)
    # The factorisation runs from the last speed to the first (leaves to root), so a zero pivot
    # spoils those after it in that order: the first one found, in that order, is the cause.
    for joint_id in range(model.njoints - 1, 0, -1):
        joint = model.joints[joint_id]
        for offset, linear in reversed(list(enumerate(_linear_speeds(joint.shortname(), joint.nv)))):
            scale, unit = (mass, "kg") if linear else (mass * size**2, "kg m^2")
            pivot = float(data.D[joint.idx_v + offset])
            if pivot > MOTION_TOLERANCE * scale:
                continue
            moved = (
                f"{'mass' if linear else 'rotational inertia'} ({pivot:.3g} {unit}, less than "
                f"{MOTION_TOLERANCE:g} of the robot's {scale:.3g} {unit})"
            )
            if joint_id == 1:  # several speeds: the pivot belongs to a combination of them, not to one
                raise URDFError(
                    path,
                    f"the root joint has a motion that moves no inertia (pivot {pivot:.3g}, less "
                    f"than {MOTION_TOLERANCE:g} of the robot's scale): the root link and what its joints "
                    "carry do not resist it (a root link without inertia whose children all turn about "
                    "one axis); give the root link an <inertial>, or load with root='planar'",
                    f"link {_root_link(urdf)!r}",
                    pivot,
                )
            name = model.names[joint_id]
            child = urdf.joint_map[name].child if name in urdf.joint_map else "?"
            raise URDFError(
                path,
                f"moves no {moved}: its link {child!r} and the links it carries are massless, or a "
                "point mass on the joint's axis; lock it (locked_joints) or give its link an <inertial> "
                "with mass and rotational inertia",
                f"joint {name!r}",
                pivot,
            )


def _linear_speeds(shortname: str, nv: int) -> tuple[bool, ...]:
    """Which speeds of a Pinocchio joint are translations (the others rotations)."""
    if shortname == "JointModelPlanar":
        return (True, True, False)
    if shortname == "JointModelFreeFlyer":
        return (True,) * 3 + (False,) * 3
    return (shortname.startswith(("JointModelP", "JointModelPrismatic")),) * nv


def _root_link(urdf: yourdfpy.URDF) -> str:
    children = {joint.child for joint in urdf.joint_map.values()}
    return next((name for name in urdf.link_map if name not in children), "")


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """Keep parser messages (Python logging and the C++ parsers' stderr) off the terminal."""
    logger = logging.getLogger("yourdfpy")
    level = logger.level
    logger.setLevel(logging.CRITICAL)
    try:
        stderr = os.dup(2)
    except OSError:  # no file descriptor 2 (embedded interpreters)
        stderr = None
    try:
        if stderr is not None:
            with tempfile.TemporaryFile() as sink:
                os.dup2(sink.fileno(), 2)
                try:
                    yield
                finally:
                    os.dup2(stderr, 2)
        else:
            yield
    finally:
        if stderr is not None:
            os.close(stderr)
        logger.setLevel(level)
