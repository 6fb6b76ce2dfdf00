"""URDF -> checked description and Pinocchio model with a planar root.

Reading a robot description is where most of what can go wrong with a
third-party robot shows up, so this module checks everything the rolling model
relies on before any dynamics is computed, and says which file, link or joint
and which value is at fault (:class:`krang_dyn.errors.URDFError`):

- physical inertias: mass finite and > 0 wherever a link has inertia, rotational
  inertia symmetric, positive semi-definite and within the triangle inequality
  (to a tolerance relative to the robot's own scale);
- joints: axes of non-zero length, limits ordered, no ``floating`` or ``planar``
  joint (the package adds its own planar root), mimic joints only when locked;
- locked joints exist and their values are within the joint's limits.

Parsers' own messages are kept off the user's terminal.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import tempfile
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import yourdfpy

from krang_dyn.errors import InvalidInputError, InvalidTypeError, URDFError

INERTIA_TOLERANCE = 1e-7
"""Tolerance of the inertia checks, relative to the robot's scale (total mass times its size squared)."""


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
        URDFError: the file is missing, unreadable or fails a physical check.
        InvalidInputError: ``locked_joints`` names an unknown joint or a value
            outside the joint's limits.
    """
    if root not in ("planar", "free_flyer"):
        raise InvalidInputError("root", "'planar' or 'free_flyer'", repr(root))
    path = _check_path(urdf_path)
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
            return yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False,
                                      load_collision_meshes=False)
        except Exception as error:  # yourdfpy raises lxml's and its own errors
            raise URDFError(path, f"not a valid URDF ({type(error).__name__}: {error})") from None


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
    """Refuse inertias and joints no physical robot has (see the module docstring)."""
    links = list(urdf.link_map.values())
    masses = []
    for link in links:
        inertial = link.inertial
        if inertial is None:
            continue
        inertia = np.asarray(inertial.inertia if inertial.inertia is not None else np.zeros((3, 3)), dtype=float)
        fault = mass_fault(inertial.mass, inertia)
        if fault is not None:
            raise URDFError(path, fault[0], f"link {link.name!r}", fault[1])
        masses.append(inertial.mass)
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
        if joint.type in ("revolute", "continuous", "prismatic"):
            axis = np.array([1.0, 0.0, 0.0]) if joint.axis is None else np.asarray(joint.axis, dtype=float)
            if not np.isfinite(axis).all() or np.linalg.norm(axis) < 1e-9:
                raise URDFError(path, "joint axis must be finite and of non-zero length",
                                f"joint {joint.name!r}", axis.tolist())
        limit = joint.limit
        if joint.type in ("revolute", "prismatic") and limit is not None \
                and limit.lower is not None and limit.upper is not None:
            if not (math.isfinite(limit.lower) and math.isfinite(limit.upper)) or limit.lower > limit.upper:
                raise URDFError(path, "joint limits must be finite with lower <= upper",
                                f"joint {joint.name!r}", (limit.lower, limit.upper))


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
    offsets = [float(np.linalg.norm(p.translation)) for p in [*model.jointPlacements, *(f.placement for f in
                                                                                         model.frames)]]
    scale = max(sum(body.mass for _, body in bodies), 1e-12) * max([1e-3, *offsets])**2
    for name, body in bodies:
        fault = inertia_fault(np.asarray(body.inertia), INERTIA_TOLERANCE * scale)
        if fault is not None:
            raise URDFError(path, fault[0], f"body of joint {name!r}", fault[1])


def _size(urdf: yourdfpy.URDF) -> float:
    """A length of the robot's own scale [m]: the largest joint offset (at least 1 mm)."""
    offsets = [float(np.linalg.norm(joint.origin[:3, 3])) for joint in urdf.joint_map.values()
               if joint.origin is not None]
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
            raise InvalidTypeError("locked_joints", "joint names or a mapping name -> value",
                                   type(locked_joints).__name__) from None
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
            raise InvalidInputError("locked_joints", "revolute, continuous or prismatic joints",
                                    f"{name!r} ({joint.type})")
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
    if joint.type == "continuous" or limit is None or limit.lower is None or limit.upper is None \
            or (limit.lower == 0.0 and limit.upper == 0.0):  # URDF revolute joints with no limits
        return -math.inf, math.inf
    return float(limit.lower), float(limit.upper)


def _check_mimic_and_root_joints(urdf: yourdfpy.URDF, path: Path, locked: Mapping[str, float]) -> None:
    for joint in urdf.joint_map.values():
        if joint.type in ("floating", "planar"):
            raise URDFError(path, f"is a {joint.type} joint: krang-dyn gives the robot its own planar rolling "
                            "root, so load a description whose root link is the robot's chassis (remove this "
                            "joint and its parent link)", f"joint {joint.name!r}", joint.type)
        if joint.mimic is not None and joint.name not in locked:
            raise URDFError(path, f"mimics joint {joint.mimic.joint!r}; the rolling model would make it an "
                            "independent speed: hold it with locked_joints", f"joint {joint.name!r}",
                            joint.mimic.joint)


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
