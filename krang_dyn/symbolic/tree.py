"""A robot's URDF as a tree of report frames, with symbolic inertial parameters.

The URDF is read with :mod:`xml.etree` (no Pinocchio).  Which joint is which
frame comes from a :class:`~krang_dyn.symbolic.description.TreeDescription`:
frame ``0`` is the axle (R0), ``wl``/``wr`` the wheels, the other keys are the
description's (Krang's, from :mod:`krang.symbolic`: ``1`` base, ``2`` spine,
``3`` torso, ``4l`` … ``10l`` and ``4r`` … ``10r`` arms, ``EL``/``ER`` end effectors).

Inertial symbols follow the report "Equations Of Motion of Krang" (section
5.3.4): for each massive tree frame ``k`` the mass ``m_k`` [kg], first moments
``MX_k, MY_k, MZ_k`` [kg m] and the inertia ``XX_k … ZZ_k`` [kg m²] *about the
frame origin* in the frame's axes (the report's J_k); wheels have ``m_w, YY_w,
ZZ_w``; plus ``R`` (wheel radius), ``L`` (track) [m] and ``g`` [m/s²].  Numeric
values come from the URDF (parallel-axis theorem from its centre-of-mass
inertias) and ``g = 9.81`` (Pinocchio's default).
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp

from krang_dyn.errors import URDFError

from .description import TreeDescription
from .rotations import axis_rotation

GRAVITY = 9.81  # m/s², the value Pinocchio's Model uses by default
WHEEL_COORDINATES = {"wl": "theta_l", "wr": "theta_r"}


@dataclass(frozen=True)
class Frame:
    """One report frame R_i.

    ``P`` = ^{a(i)}P_i (3×1) [m] and ``A0`` = ^{a(i)}A_i(0) (3×3; columns: the
    frame's unit vectors in the parent frame) come from the URDF joint origin;
    ``axis`` is ^i e_i (3×1) in the frame itself, ``None`` for a fixed frame.
    """

    key: str
    link: str
    parent: str | None
    coordinate: str | None
    P: sp.Matrix
    A0: sp.Matrix
    axis: sp.Matrix | None
    massive: bool

    def rotation(self, q: sp.Expr) -> sp.Matrix:
        """^{a(i)}A_i(q) = A0 · Rot(axis, q) (3×3) of a jointed frame at angle ``q`` [rad]."""
        return self.A0 * axis_rotation(self.axis, q)


@dataclass
class Tree:
    """A robot's tree of frames plus the symbols and URDF values of its parameters.

    ``R``, ``L``, ``g``: wheel radius [m], track [m] and gravity [m/s²] symbols;
    ``values``: every parameter symbol -> its URDF value (SI units);
    ``description``: what the tree was read with; ``mount``: the frame key of
    the body carrying the wheel motors.
    """

    frames: dict[str, Frame]  # parents before children; '0' is the axle (R0)
    values: dict[sp.Symbol, float]
    R: sp.Symbol
    L: sp.Symbol
    g: sp.Symbol
    description: TreeDescription
    mount: str

    def chain(self, key: str) -> list[str]:
        """Frames from the root '0' to ``key`` inclusive."""
        out = []
        current: str | None = key
        while current is not None:
            out.append(current)
            current = self.frames[current].parent
        return out[::-1]

    def params(self, key: str) -> tuple[sp.Expr, sp.Matrix, sp.Matrix]:
        """(m [kg], MS = m S (3×1, frame axes) [kg m], J about the frame origin (3×3) [kg m²])."""
        if key in ("wl", "wr"):
            m, yy, zz = sp.symbols("m_w YY_w ZZ_w", positive=True)
            return m, sp.zeros(3, 1), sp.diag(zz, yy, zz)
        m = sp.Symbol(f"m_{key}", positive=True)
        mx, my, mz = (sp.Symbol(f"M{a}_{key}", real=True) for a in "XYZ")
        xx, xy, xz, yy, yz, zz = (sp.Symbol(f"{a}_{key}", real=True) for a in ("XX", "XY", "XZ", "YY", "YZ", "ZZ"))
        return m, sp.Matrix([mx, my, mz]), sp.Matrix([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def _element(path: str | os.PathLike, parent: ET.Element, tag: str, where: str) -> ET.Element:
    """The required child ``<tag>`` of ``parent`` (in ``where``, e.g. ``"joint 'j1'"``), or raise."""
    found = parent.find(tag)
    if found is None:
        raise URDFError(path, f"a <{tag}> element is required in <{parent.tag}>", where)
    return found


def _attribute(path: str | os.PathLike, element: ET.Element, name: str, where: str) -> str:
    """The required attribute ``name`` of ``element`` (in ``where``), or raise."""
    value = element.get(name)
    if value is None:
        raise URDFError(path, f"<{element.tag}> needs a {name!r} attribute", where)
    return value


def _number(path: str | os.PathLike, element: ET.Element, name: str, where: str) -> float:
    """The required attribute ``name`` of ``element`` as a finite number, or raise."""
    text = _attribute(path, element, name, where)
    try:
        value = float(text)
    except ValueError:
        raise URDFError(path, f"<{element.tag} {name}> must be a number", where, text) from None
    if not math.isfinite(value):
        raise URDFError(path, f"<{element.tag} {name}> must be finite", where, text)
    return value


def _triple(
    path: str | os.PathLike, element: ET.Element | None, name: str, where: str, default: str = "0 0 0"
) -> list[str]:
    """The three numbers of an ``xyz`` or ``rpy`` attribute, as text (``default`` when absent), or raise."""
    text = default if element is None or element.get(name) is None else str(element.get(name))
    words = text.split()
    try:
        finite = len(words) == 3 and all(math.isfinite(float(word)) for word in words)
    except ValueError:
        finite = False
    if not finite:
        tag = "origin" if element is None else element.tag
        raise URDFError(path, f"<{tag} {name}> must be three finite numbers", where, text)
    return words


def _rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    r, p, y = rpy
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx


def _exact_rotation(rot: np.ndarray) -> sp.Matrix:
    # The report's frames are axis permutations; the URDF prints rpy to 10
    # digits (|error| ~ 4e-10), so snap entries to -1, 0, 1.  Anything else is
    # kept as a float rather than silently changed.
    def snap(v: float):
        n = round(v)
        return sp.Integer(n) if abs(v - n) < 1e-8 else sp.Float(v)

    return sp.Matrix(3, 3, [snap(v) for v in rot.flatten()])


def load_tree(description: TreeDescription) -> Tree:
    """Parse the description's URDF into report frames and parameter values.

    Raises:
        URDFError: the file lacks a joint of the description, a joint is not
            connected to the axle, or a wheel is not axisymmetric about its axle.
    """
    urdf_path = description.urdf_path
    root = ET.parse(urdf_path).getroot()
    joints = {j.get("name"): j for j in root.findall("joint")}
    links = {l.get("name"): l for l in root.findall("link")}
    missing = [n for n in (*description.joints, *description.wheel_joints) if n not in joints]
    if missing:
        raise URDFError(urdf_path, "the description's joints are missing", value=missing)

    def origin(j):
        o, where = j.find("origin"), f"joint {j.get('name')!r}"
        xyz = [sp.Rational(v) for v in _triple(urdf_path, o, "xyz", where)]
        rpy = [float(v) for v in _triple(urdf_path, o, "rpy", where)]
        return sp.Matrix(xyz), _rpy_matrix(rpy)

    def axis(j):
        where = f"joint {j.get('name')!r}"
        return sp.Matrix([sp.Rational(v) for v in _triple(urdf_path, j.find("axis"), "xyz", where, "1 0 0")])

    R, L, g = sp.Symbol("R", positive=True), sp.Symbol("L", positive=True), sp.Symbol("g", positive=True)
    left, right = (joints[name] for name in description.wheel_joints)

    def link_of(joint: ET.Element, end: str) -> str:  # end: "parent" or "child"
        where = f"joint {joint.get('name')!r}"
        return _attribute(urdf_path, _element(urdf_path, joint, end, where), "link", where)

    axle = link_of(left, "parent")
    up = [j for j in joints.values() if link_of(j, "child") == axle]
    if not up:  # the report's R0 hangs from the ground point at the height of the wheel radius
        raise URDFError(
            urdf_path, "no joint hangs the axle link from the ground point (its height is R)", f"link {axle!r}"
        )
    radius = float(origin(up[0])[0][2])
    y_left, y_right = float(origin(left)[0][1]), float(origin(right)[0][1])
    values: dict[sp.Symbol, float] = {R: radius, L: y_left - y_right, g: GRAVITY}

    frames: dict[str, Frame] = {"0": Frame("0", axle, None, None, sp.zeros(3, 1), sp.eye(3), None, False)}
    key_of_link = {axle: "0"}
    for (side, coordinate), j, sign in zip(WHEEL_COORDINATES.items(), (left, right), (1, -1), strict=True):
        _, rot = origin(j)
        frames[side] = Frame(
            side,
            link_of(j, "child"),
            "0",
            coordinate,
            sp.Matrix([0, sign * L / 2, 0]),
            _exact_rotation(rot),
            axis(j),
            True,
        )
    pending = dict(description.joints)
    while pending:  # parents before children
        progressed = False
        for name, (key, coord) in list(pending.items()):
            j = joints[name]
            parent = link_of(j, "parent")
            if parent not in key_of_link:
                continue
            xyz, rot = origin(j)
            child = link_of(j, "child")
            frames[key] = Frame(
                key,
                child,
                key_of_link[parent],
                coord,
                xyz,
                _exact_rotation(rot),
                axis(j) if coord else None,
                coord is not None,
            )
            key_of_link[child] = key
            del pending[name]
            progressed = True
        if not progressed:
            raise URDFError(urdf_path, "joints not connected to the axle", value=sorted(pending))

    tree = Tree(frames, values, R, L, g, description, description.joints[description.motor_mount_joint][0])
    for key, frame in frames.items():
        if not frame.massive:
            continue
        where = f"link {frame.link!r}"
        if frame.link not in links:
            raise URDFError(urdf_path, "a joint names a link the file does not have", where)
        inertial = _element(urdf_path, links[frame.link], "inertial", where)
        mass = _number(urdf_path, _element(urdf_path, inertial, "mass", where), "value", where)
        o = inertial.find("origin")
        com = np.array([float(v) for v in _triple(urdf_path, o, "xyz", where)])
        rot = _rpy_matrix([float(v) for v in _triple(urdf_path, o, "rpy", where)])
        i = _element(urdf_path, inertial, "inertia", where)
        ixx, ixy, ixz, iyy, iyz, izz = (
            _number(urdf_path, i, name, where) for name in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        )
        i_com = rot @ np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]) @ rot.T
        # parallel axis: inertia about the frame origin = about the com + m (c·c I - c cᵀ)
        j_origin = i_com + mass * (com @ com * np.eye(3) - np.outer(com, com))
        m, ms, jo = tree.params(key)
        if key in ("wl", "wr"):
            if np.abs(com).max() > 0 or abs(j_origin[0, 0] - j_origin[2, 2]) > 1e-12:
                raise URDFError(urdf_path, "not axisymmetric about its axle", f"link '{frame.link}'")
            values.update({m: mass, jo[1, 1]: j_origin[1, 1], jo[0, 0]: j_origin[0, 0]})
            continue
        values[m] = mass
        for a in range(3):
            values[ms[a]] = mass * com[a]
            for b in range(a, 3):
                values[jo[a, b]] = j_origin[a, b]
    tree.values = {k: float(v) for k, v in values.items()}
    return tree
