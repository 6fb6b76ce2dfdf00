"""Write ``urdf/krang.urdf`` from the report's frames and Krang's figures.

    python scripts/generate_urdf.py           # write the URDF
    python scripts/generate_urdf.py --check   # exit 1 if the committed URDF differs

Kinematics follow the report "Equations Of Motion of Krang" (sections 5.3.2,
5.3.3 and ``getKrangFrames``): each report frame R_i becomes one URDF joint
whose origin is ^{a(i)}P_i, whose origin rotation is ^{a(i)}A_i at q_i = 0 and
whose axis is the report's ^i e_i, expressed in the child frame.  The numbers
(lengths, masses, centres of mass, inertias about the centre of mass, wheel
radius and track, joint limits, drawn sizes) are read from
``krang/parameters.toml``, where each has its unit and source.  The generated
file is committed, so that nobody needs to run this to use the package.
"""

from __future__ import annotations

import argparse
import math
import sys
import tomllib  # Python >= 3.11
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PARAMETERS = ROOT / "krang" / "parameters.toml"
URDF = ROOT / "urdf" / "krang.urdf"
WHEEL_UNITS = {"radius": "m", "track": "m", "mass": "kg", "YY": "kg m^2", "ZZ": "kg m^2", "width": "m"}


def read_figures(path: Path = PARAMETERS) -> dict:
    """The data file with every figure checked to carry a known source and the expected unit."""
    data = tomllib.loads(path.read_text())
    sources = data["sources"]

    def figure(entry: dict, unit: str, where: str):
        if entry.get("unit") != unit or entry.get("source") not in sources:
            raise SystemExit(f"{path}: {where} needs unit {unit!r} and a source from [sources], got {entry}")
        return entry

    wheel = {k: figure(data["wheel"][k], unit, f"wheel.{k}")["value"] for k, unit in WHEEL_UNITS.items()}
    lengths = {k: figure(v, "m", f"lengths.{k}")["value"] for k, v in data["lengths"].items()}
    links = {}
    for name, link in data["links"].items():
        mass = figure(link["mass"], "kg", f"links.{name}.mass")["value"]
        com = figure(link["com"], "m", f"links.{name}.com")["value"]
        inertia = figure(link["inertia"], "kg m^2", f"links.{name}.inertia")["value"]
        box = figure(link["box"], "m", f"links.{name}.box")
        links[name] = (mass, tuple(com), tuple(inertia), (tuple(box["size"]), tuple(box["centre"])))
    limits = {}
    for name, entry in data["joint_limits"].items():
        value = figure(entry, "rad", f"joint_limits.{name}")["value"]
        limits[name] = None if value == "continuous" else tuple(value)
    return {"wheel": wheel, "lengths": lengths, "links": links, "limits": limits}


def columns(x, y, z) -> np.ndarray:
    """Rotation whose columns are the child's unit vectors in the parent frame."""
    return np.array([x, y, z], dtype=float).T


FLIP_XY = columns((-1, 0, 0), (0, -1, 0), (0, 0, 1))  # frames 5 ... 9


def report_frames(lengths: dict[str, float]) -> dict:
    """The report's frames at q = 0, by joint (``arm_k``: either arm's k-th joint):
    (^{a}A_i(0) as columns x_i, y_i, z_i;  ^{a}P_i [m];  ^i e_i)."""
    L1, L2, L3, L4, L5, L6, L7, L8, L9 = (lengths[f"L{k}"] for k in range(1, 10))
    return {
        "base_joint": (columns((0, -1, 0), (0, 0, 1), (-1, 0, 0)), (0, 0, 0), (-1, 0, 0)),
        "waist_joint": (np.eye(3), (0, L1, -L2), (-1, 0, 0)),
        "torso_joint": (columns((-1, 0, 0), (0, 1, 0), (0, 0, -1)), (0, L3, L4), (0, -1, 0)),
        "left_arm_1_joint": (columns((0, 1, 0), (1, 0, 0), (0, 0, -1)), (L6, L5, 0), (0, -1, 0)),
        "right_arm_1_joint": (columns((0, 1, 0), (-1, 0, 0), (0, 0, 1)), (-L6, L5, 0), (0, -1, 0)),
        "arm_2": (FLIP_XY, (0, 0, 0), (-1, 0, 0)),
        "arm_3": (FLIP_XY, (0, -L7, 0), (0, -1, 0)),
        "arm_4": (FLIP_XY, (0, 0, 0), (-1, 0, 0)),
        "arm_5": (FLIP_XY, (0, -L8, 0), (0, -1, 0)),
        "arm_6": (FLIP_XY, (0, 0, 0), (-1, 0, 0)),
        "arm_7": (columns((-1, 0, 0), (0, 0, -1), (0, -1, 0)), (0, -L9, 0), (0, 0, -1)),
    }


COLOURS = {"dark": (0.2, 0.2, 0.22, 1.0), "body": (0.75, 0.55, 0.1, 1.0), "arm": (0.6, 0.62, 0.66, 1.0)}


def rpy(rotation: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch, yaw (URDF convention R = Rz(y) Ry(p) Rx(r)) of a rotation matrix."""
    pitch = math.atan2(-rotation[2, 0], math.hypot(rotation[0, 0], rotation[1, 0]))
    if abs(math.cos(pitch)) < 1e-12:  # gimbal lock: put everything in roll
        return math.atan2(-rotation[1, 2], rotation[1, 1]), pitch, 0.0
    roll = math.atan2(rotation[2, 1], rotation[2, 2])
    yaw = math.atan2(rotation[1, 0], rotation[0, 0])
    return roll, pitch, yaw


def fmt(values, digits: int = 10) -> str:
    return " ".join(f"{float(v) + 0.0:.{digits}g}" for v in values)


def origin(xyz, rotation=np.eye(3)) -> str:
    r = rpy(np.asarray(rotation, dtype=float))
    # Full precision for the angles: multiples of pi/2 must give exact axes.
    return f'<origin xyz="{fmt(xyz)}" rpy="{fmt(r, 17)}"/>'


def inertial(mass, com, inertia) -> str:
    ixx, ixy, ixz, iyy, iyz, izz = inertia
    return (
        "    <inertial>\n"
        f"      {origin(com)}\n"
        f'      <mass value="{mass:.10g}"/>\n'
        f'      <inertia ixx="{ixx:.10g}" ixy="{ixy:.10g}" ixz="{ixz:.10g}" '
        f'iyy="{iyy:.10g}" iyz="{iyz:.10g}" izz="{izz:.10g}"/>\n'
        "    </inertial>\n"
    )


def box_visual(size, centre, colour) -> str:
    return (
        "    <visual>\n"
        f"      {origin(centre)}\n"
        f'      <geometry><box size="{fmt(size)}"/></geometry>\n'
        f'      <material name="{colour}"/>\n'
        "    </visual>\n"
    )


def link(name: str, body: str = "") -> str:
    return f'  <link name="{name}">\n{body}  </link>\n'


def joint(name, kind, parent, child, xyz, rotation=np.eye(3), axis=None, limit=None) -> str:
    text = f'  <joint name="{name}" type="{kind}">\n'
    text += f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
    text += f"    {origin(xyz, rotation)}\n"
    if axis is not None:
        text += f'    <axis xyz="{fmt(axis)}"/>\n'
    if limit is not None:
        # Effort and velocity are unknown (the published file has placeholders);
        # URDF requires the attributes, so they carry no limit here.
        text += f'    <limit lower="{limit[0]:.10g}" upper="{limit[1]:.10g}" effort="0" velocity="0"/>\n'
    return text + "  </joint>\n"


def massive_link(name: str, figures: tuple, colour: str) -> str:
    mass, com, inertia, (size, centre) = figures
    return link(name, inertial(mass, com, inertia) + box_visual(size, centre, colour))


def arm(side: str, figures: dict, frames: dict) -> str:
    text = ""
    parent = "torso"
    for k in range(1, 8):
        key = f"{side}_arm_1_joint" if k == 1 else f"arm_{k}"
        rotation, xyz, axis = frames[key]
        name = f"{side}_arm_{k}"
        text += joint(f"{name}_joint", "revolute", parent, name, xyz, rotation, axis, figures["limits"][key])
        text += massive_link(name, figures["links"][f"arm_{k}"], "arm" if k % 2 else "dark")
        parent = name
    text += joint(f"{side}_ee_joint", "fixed", parent, f"{side}_ee", (0, 0, 0))
    text += link(f"{side}_ee")
    return text


def wheel(side: str, y: float, figures: dict) -> str:
    w = figures["wheel"]
    body = inertial(w["mass"], (0, 0, 0), (w["ZZ"], 0, 0, w["YY"], 0, w["ZZ"]))
    body += (
        "    <visual>\n"
        f"      {origin((0, 0, 0), columns((1, 0, 0), (0, 0, 1), (0, -1, 0)))}\n"
        f'      <geometry><cylinder radius="{w["radius"]:.10g}" length="{w["width"]:.10g}"/></geometry>\n'
        '      <material name="dark"/>\n'
        "    </visual>\n"
    )
    return joint(f"wheel_{side}_joint", "continuous", "axle", f"wheel_{side}", (0, y, 0), axis=(0, 1, 0)) + link(
        f"wheel_{side}", body
    )


def urdf(figures: dict) -> str:
    """The URDF text for the figures of :func:`read_figures`."""
    frames = report_frames(figures["lengths"])
    radius, track = figures["wheel"]["radius"], figures["wheel"]["track"]
    text = '<?xml version="1.0"?>\n'
    text += '<!-- Golem Krang in the frames of the report "Equations Of Motion of Krang".\n'
    text += "     Generated by scripts/generate_urdf.py from krang/parameters.toml: edit those, not this file. -->\n"
    text += '<robot name="krang">\n'
    for name, rgba in COLOURS.items():
        text += f'  <material name="{name}"><color rgba="{fmt(rgba)}"/></material>\n'
    text += link("base_footprint")
    text += joint("axle_joint", "fixed", "base_footprint", "axle", (0, 0, radius))
    text += link("axle")
    text += wheel("left", track / 2, figures)
    text += wheel("right", -track / 2, figures)
    rotation, xyz, axis = frames["base_joint"]
    text += joint("base_joint", "continuous", "axle", "base", xyz, rotation, axis)
    text += massive_link("base", figures["links"]["base"], "body")
    for name, parent, child in (("waist_joint", "base", "spine"), ("torso_joint", "spine", "torso")):
        rotation, xyz, axis = frames[name]
        text += joint(name, "revolute", parent, child, xyz, rotation, axis, figures["limits"][name])
        text += massive_link(child, figures["links"][child], "body" if child == "spine" else "dark")
    text += arm("left", figures, frames) + arm("right", figures, frames)
    return text + "</robot>\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--check", action="store_true", help="write nothing; exit 1 if the URDF differs from what this would write"
    )
    parser.add_argument("--parameters", type=Path, default=PARAMETERS, help="the figures (TOML)")
    parser.add_argument("--urdf", type=Path, default=URDF, help="the URDF to write or check")
    args = parser.parse_args(argv)
    text = urdf(read_figures(args.parameters))
    if args.check:
        if not args.urdf.is_file() or args.urdf.read_text() != text:
            print(
                f"{args.urdf} is not what {Path(__file__).name} writes from {args.parameters}: run it without --check",
                file=sys.stderr,
            )
            return 1
        print(f"{args.urdf} is up to date")
        return 0
    args.urdf.write_text(text)
    print(f"wrote {args.urdf}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
