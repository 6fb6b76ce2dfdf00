"""Broken URDFs refused by name before any parser builds them, good robots still loading.

The broken files are made here, each by one edit of Krang's or TIAGo's URDF (the installed
files, never copied into the repository): each must raise :class:`~krang_dyn.errors.URDFError`
naming the file, the link or joint, and the offending value.  Negative controls show that
Pinocchio alone takes the same files and builds a model with NaN, absurd or singular terms, so
the checks refuse something real.
"""

from __future__ import annotations

import math
import subprocess
import sys
import xml.etree.ElementTree as ElementTree
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import krang
from krang_dyn import load_robot
from krang_dyn.errors import URDFError
from krang_dyn.model import urdf as urdf_module
from krang_dyn.model.urdf import check_structure, load_description
from tests.third_party import ROBOTS, load_centauro, load_upkie, robot_path

ROOT = Path(__file__).resolve().parents[2]


def _source(robot: str) -> Path:
    return krang.URDF_PATH if robot == "krang" else robot_path(robot)


def _tree(robot: str) -> ElementTree.Element:
    return ElementTree.parse(_source(robot)).getroot()


def _write(root: ElementTree.Element, path: Path) -> Path:
    path.write_bytes(ElementTree.tostring(root))
    return path


# -- finding what to edit, in either robot ---------------------------------------------------------


def _joints(root, *types):
    return [joint for joint in root.findall("joint") if not types or joint.get("type") in types]


def _link(root, name):
    return next(link for link in root.findall("link") if link.get("name") == name)


def _child(joint) -> str:
    return joint.find("child").get("link")


def _parent(joint) -> str:
    return joint.find("parent").get("link")


def _rigid_subtree(root, link: str) -> list[str]:
    """``link`` and the links fixed to it (through fixed joints, recursively)."""
    found, stack = [link], [link]
    while stack:
        parent = stack.pop()
        for joint in _joints(root):
            if _parent(joint) == parent:
                if joint.get("type") != "fixed":
                    return []  # carries a free joint: not a leaf
                found.append(_child(joint))
                stack.append(_child(joint))
    return found


def _leaf_revolute(root):
    """A revolute or continuous joint whose child carries only fixed joints, and the links it moves."""
    for joint in _joints(root, "revolute", "continuous"):
        links = _rigid_subtree(root, _child(joint))
        if links and joint.find("mimic") is None:
            return joint, links
    raise LookupError("no leaf revolute joint")


def _first(root, tag: str, path: str):
    """The first ``tag`` (link or joint) holding the sub-element ``path``, and that sub-element."""
    for element in root.findall(tag):
        found = element.find(path)
        if found is not None:
            return element, found
    raise LookupError(path)


def _moving_with_limit(root):
    for joint in _joints(root, "revolute", "prismatic"):
        if joint.find("limit") is not None:
            return joint
    raise LookupError("limit")


# -- the corpus --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Mutation:
    """One edit: ``apply(root)`` changes the tree and returns ``(element, value)`` the error must name."""

    name: str
    apply: Callable[[ElementTree.Element], tuple[str, object]]
    structural: bool = True  # found on the XML (check_structure), before any parser


def _set(tag: str, path: str, attribute: str, text: str, value: object) -> Callable:
    def apply(root):
        owner, element = _first(root, tag, path)
        element.set(attribute, text)
        return f"{tag} {owner.get('name')!r}", value

    return apply


def _self_loop_new(root):
    link = root.findall("link")[1].get("name")
    ElementTree.SubElement(root, "joint", name="loop", type="fixed")
    loop = root.findall("joint")[-1]
    ElementTree.SubElement(loop, "parent", link=link)
    ElementTree.SubElement(loop, "child", link=link)
    return "joint 'loop'", link


def _self_loop_existing(root):
    joint = _joints(root, "revolute", "continuous")[0]
    joint.find("child").set("link", _parent(joint))
    return f"joint {joint.get('name')!r}", _parent(joint)


def _second_parent(root):
    joint = _joints(root)[-1]
    ElementTree.SubElement(root, "joint", name="second", type="fixed")
    second = root.findall("joint")[-1]
    ElementTree.SubElement(second, "parent", link=root.findall("link")[0].get("name"))
    ElementTree.SubElement(second, "child", link=_child(joint))
    return "joint 'second'", _child(joint)


def _cycle(root):
    # joint J: P -> C, joint K: C -> D; make J hang C from D: C and D hold each other up.
    for j in _joints(root):
        for k in _joints(root):
            if _parent(k) == _child(j) and _parent(j) != _child(k):
                j.find("parent").set("link", _child(k))
                return None, {j.get("name"), k.get("name")}
    raise LookupError("cycle")


def _second_root(root):
    ElementTree.SubElement(root, "link", name="lonely")
    return "link 'lonely'", None


def _duplicate_link(root):
    link = root.findall("link")[2]
    root.append(ElementTree.fromstring(ElementTree.tostring(link)))
    return f"link {link.get('name')!r}", link.get("name")


def _duplicate_joint(root):
    joint = _joints(root)[1]
    root.append(ElementTree.fromstring(ElementTree.tostring(joint)))
    return f"joint {joint.get('name')!r}", joint.get("name")


def _missing_link(role):
    def apply(root):
        joint = _joints(root)[2]
        joint.find(role).set("link", "nowhere")
        return f"joint {joint.get('name')!r}", "nowhere"

    return apply


def _no_parent(root):
    joint = _joints(root)[2]
    joint.remove(joint.find("parent"))
    return f"joint {joint.get('name')!r}", 0


def _bad_type(root):
    joint = _joints(root)[0]
    joint.set("type", "hinge")
    return f"joint {joint.get('name')!r}", "hinge"


def _joint_number(path, attribute, text, value, types=("revolute", "continuous", "prismatic")):
    def apply(root):
        joint = next(j for j in _joints(root, *types) if j.find(path) is not None)
        joint.find(path).set(attribute, text)
        return f"joint {joint.get('name')!r}", value

    return apply


def _limit(attribute, text, value):
    def apply(root):
        joint = _moving_with_limit(root)
        joint.find("limit").set(attribute, text)
        return f"joint {joint.get('name')!r}", value

    return apply


def _no_mass_element(root):
    link, inertial = _first(root, "link", "inertial")
    inertial.remove(inertial.find("mass"))
    return f"link {link.get('name')!r}", None


def _no_ixx(root):
    link, inertia = _first(root, "link", "inertial/inertia")
    del inertia.attrib["ixx"]
    return f"link {link.get('name')!r}", ["ixx"]


def _massless_leaf(root):
    joint, links = _leaf_revolute(root)
    for name in links:
        inertial = _link(root, name).find("inertial")
        if inertial is not None:
            _link(root, name).remove(inertial)
    return f"joint {joint.get('name')!r}", 0.0


def _point_mass_on_axis(root):
    joint, links = _leaf_revolute(root)
    for name in links[1:]:
        inertial = _link(root, name).find("inertial")
        if inertial is not None:
            _link(root, name).remove(inertial)
    inertial = _link(root, links[0]).find("inertial")
    if inertial is None:
        inertial = ElementTree.SubElement(_link(root, links[0]), "inertial")
        ElementTree.SubElement(inertial, "mass", value="1.0")
        ElementTree.SubElement(inertial, "inertia")
    for element in inertial.findall("origin"):
        inertial.remove(element)
    for name in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
        inertial.find("inertia").set(name, "0")
    return f"joint {joint.get('name')!r}", 0.0


def _wheel_without_inertial(root):
    wheel = next(j for j in _joints(root) if j.get("name") in ("wheel_left_joint",))
    link = _link(root, _child(wheel))
    link.remove(link.find("inertial"))
    return "joint 'wheel_left_joint'", 0.0


NAN, INF = math.nan, math.inf

MUTATIONS = [
    Mutation("self-loop, a new joint", _self_loop_new),
    Mutation("self-loop, an existing joint", _self_loop_existing),
    Mutation("a second parent", _second_parent),
    Mutation("a cycle", _cycle),
    Mutation("a second root", _second_root),
    Mutation("a duplicate link", _duplicate_link),
    Mutation("a duplicate joint", _duplicate_joint),
    Mutation("a missing parent link", _missing_link("parent")),
    Mutation("a missing child link", _missing_link("child")),
    Mutation("no parent element", _no_parent),
    Mutation("an unknown joint type", _bad_type),
    Mutation("NaN joint origin", _joint_number("origin", "xyz", "0 nan 0", [0.0, NAN, 0.0])),
    Mutation("inf joint rpy", _joint_number("origin", "rpy", "inf 0 0", [INF, 0.0, 0.0])),
    Mutation("two numbers for three", _joint_number("origin", "xyz", "0 0", "0 0")),
    Mutation("a word for a number", _joint_number("origin", "xyz", "0 zero 0", "0 zero 0")),
    Mutation("an origin 100 km away", _joint_number("origin", "xyz", "1e5 0 0", [1e5, 0.0, 0.0])),
    Mutation("an rpy of 1e6 rad", _joint_number("origin", "rpy", "0 0 1e6", [0.0, 0.0, 1e6])),
    Mutation("NaN axis", _joint_number("axis", "xyz", "nan 0 1", [NAN, 0.0, 1.0])),
    Mutation("zero axis", _joint_number("axis", "xyz", "0 0 0", [0.0, 0.0, 0.0])),
    Mutation("NaN lower limit", _limit("lower", "nan", NAN)),
    Mutation("1e300 upper limit", _limit("upper", "1e300", 1e300)),
    Mutation("negative effort", _limit("effort", "-1", -1.0)),
    Mutation("a word for a velocity", _limit("velocity", "fast", "fast")),
    Mutation("NaN inertial origin", _set("link", "inertial/origin", "xyz", "nan 0 0", [NAN, 0.0, 0.0])),
    Mutation("-inf inertial rpy", _set("link", "inertial/origin", "rpy", "0 -inf 0", [0.0, -INF, 0.0])),
    Mutation("NaN mass", _set("link", "inertial/mass", "value", "nan", NAN)),
    Mutation("mass 1e300", _set("link", "inertial/mass", "value", "1e300", 1e300)),
    Mutation("mass 1e7", _set("link", "inertial/mass", "value", "1e7", 1e7)),
    Mutation("negative mass", _set("link", "inertial/mass", "value", "-3", -3.0)),
    Mutation("empty mass", _set("link", "inertial/mass", "value", "", "")),
    Mutation("inf inertia", _set("link", "inertial/inertia", "iyy", "inf", INF)),
    Mutation("inertia 1e20", _set("link", "inertial/inertia", "izz", "1e20", 1e20)),
    Mutation("no mass element", _no_mass_element),
    Mutation("an inertia without ixx", _no_ixx),
    Mutation("NaN visual origin", _set("link", "visual/origin", "xyz", "0 0 nan", [0.0, 0.0, NAN])),
    Mutation("negative cylinder radius", _set("link", "*/geometry/cylinder", "radius", "-0.1", -0.1)),
    Mutation("NaN box size", _set("link", "*/geometry/box", "size", "1 nan 1", [1.0, NAN, 1.0])),
    Mutation("a massless leaf joint", _massless_leaf, structural=False),
    Mutation("a point mass on its own joint's axis", _point_mass_on_axis, structural=False),
]
KRANG_ONLY = [Mutation("a wheel without inertial", _wheel_without_inertial, structural=False)]


def _same(value, expected) -> bool:
    if isinstance(expected, set):
        return set(value) == expected
    try:
        return np.array_equal(np.asarray(value, dtype=float), np.asarray(expected, dtype=float), equal_nan=True)
    except (TypeError, ValueError):  # words
        return value == expected


CASES = [
    pytest.param(robot, mutation, id=f"{robot}: {mutation.name}")
    for robot in ("krang", "tiago")
    for mutation in MUTATIONS + (KRANG_ONLY if robot == "krang" else [])
]


@pytest.mark.parametrize("robot, mutation", CASES)
def test_every_broken_file_is_refused_naming_file_element_and_value(robot, mutation, tmp_path):
    root = _tree(robot)
    element, value = mutation.apply(root)
    path = _write(root, tmp_path / "broken.urdf")
    with pytest.raises(URDFError) as error:
        load_description(path)
    assert error.value.path == str(path)
    if element is None:  # a cycle: the error names one of its joints, the value lists them
        assert _same(error.value.value, value) and error.value.element in {f"joint {j!r}" for j in value}
    else:
        assert error.value.element == element, str(error.value)
        assert _same(error.value.value, value) or value is None, (error.value.value, value)
    if mutation.structural:  # found on the XML alone
        with pytest.raises(URDFError):
            check_structure(path)


def test_the_mutations_leave_a_good_file_when_undone(tmp_path):
    """Negative control of the corpus: the files as written back, unedited, load."""
    for robot in ("krang", "tiago"):
        load_description(_write(_tree(robot), tmp_path / f"{robot}.urdf"))


def test_structural_faults_never_reach_a_parser(monkeypatch, tmp_path):
    """Nothing can loop: a file with a self-loop is refused before yourdfpy or Pinocchio read it."""

    def forbidden(*args, **kwargs):
        raise AssertionError("a parser was called")

    monkeypatch.setattr(urdf_module.yourdfpy.URDF, "load", forbidden)
    monkeypatch.setattr(urdf_module.pin, "buildModelFromUrdf", forbidden)
    for mutation in MUTATIONS:
        if mutation.structural:
            root = _tree("krang")
            mutation.apply(root)
            with pytest.raises(URDFError):
                load_description(_write(root, tmp_path / "broken.urdf"))


def test_the_self_loop_that_hung_pinocchio_is_refused_in_a_child_process(tmp_path):
    """The joint naming its own link as parent and child made buildModelFromUrdf loop and grow to GBs.

    In a child process with a deadline, so that a regression fails this test instead of hanging the suite.
    """
    root = _tree("krang")
    _self_loop_new(root)
    path = _write(root, tmp_path / "loop.urdf")
    script = (
        "import sys, krang\nfrom krang_dyn import load_robot\nfrom krang_dyn.errors import URDFError\n"
        "try:\n    load_robot(sys.argv[1], krang.WHEEL_JOINTS)\nexcept URDFError as error:\n"
        "    print(error.element)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script, str(path)], capture_output=True, text=True, timeout=120, cwd=ROOT
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "joint 'loop'"


# -- negative controls: Pinocchio alone takes these files ---------------------------------------------


def _pinocchio_model(path: Path) -> pin.Model:
    return pin.buildModelFromUrdf(str(path), pin.JointModelPlanar())


def test_pinocchio_alone_drops_an_inertial_with_a_nan_origin(tmp_path, capfd):
    """urdfdom cannot parse the NaN, drops the whole <inertial> and Pinocchio builds the link massless."""
    root = _tree("krang")
    element, _ = _set("link", "inertial/origin", "xyz", "nan 0 0", None)(root)
    model = _pinocchio_model(_write(root, tmp_path / "broken.urdf"))
    link = element.split("'")[1]
    written = sum(float(m.get("value")) for m in root.iter("mass"))
    assert sum(i.mass for i in model.inertias) == pytest.approx(
        written - float(_link(root, link).find("inertial/mass").get("value"))
    )
    capfd.readouterr()  # urdfdom's own complaint


@pytest.mark.parametrize("name, bound", [("mass 1e300", 1e300), ("inertia 1e20", 1e20)])
def test_pinocchio_alone_builds_absurd_inertias(name, bound, tmp_path):
    root = _tree("krang")
    next(m for m in MUTATIONS if m.name == name).apply(root)
    model = _pinocchio_model(_write(root, tmp_path / "broken.urdf"))
    values = np.concatenate([np.r_[i.mass, i.lever, i.inertia.ravel()] for i in model.inertias])
    assert np.abs(values).max() >= bound


@pytest.mark.parametrize("robot", ["krang", "tiago"])
@pytest.mark.parametrize("edit", [_massless_leaf, _point_mass_on_axis], ids=["massless leaf", "point mass"])
def test_pinocchio_alone_builds_a_singular_mass_matrix(robot, edit, tmp_path):
    """The mass matrix of the edited file, from Pinocchio's CRBA, has a zero eigenvalue (numpy's
    eigvalsh, not the loader's factorisation); the unedited file's is positive definite."""
    for edited in (False, True):
        root = _tree(robot)
        if edited:
            edit(root)
        model = _pinocchio_model(_write(root, tmp_path / "file.urdf"))
        data = model.createData()
        M = pin.crba(model, data, pin.neutral(model))
        M = np.triu(M) + np.triu(M, 1).T
        smallest = np.linalg.eigvalsh(M)[0]
        if edited:
            assert smallest <= 1e-12 * np.abs(M).max()
        else:
            assert smallest > 1e-9


def test_a_third_wheel_left_free_is_refused_and_loads_once_locked(tmp_path):
    """A copy of Krang's left wheel under the axle, 0.3 m ahead: drawn (visual cylinder) on the ground."""
    root = _tree("krang")
    joint = next(j for j in _joints(root) if j.get("name") == "wheel_left_joint")
    link = _link(root, "wheel_left")
    extra_joint = ElementTree.fromstring(ElementTree.tostring(joint).replace(b"wheel_left", b"wheel_middle"))
    extra_joint.find("origin").set("xyz", "0.3 0 0")
    root.append(extra_joint)
    root.append(ElementTree.fromstring(ElementTree.tostring(link).replace(b"wheel_left", b"wheel_middle")))
    path = _write(root, tmp_path / "three-wheels.urdf")
    with pytest.raises(URDFError) as error:
        load_robot(path, krang.WHEEL_JOINTS, motor_mount_joint="base_joint")
    assert error.value.element == "link 'wheel_middle'" and error.value.value == ["wheel_middle_joint"]
    robot = load_robot(path, krang.WHEEL_JOINTS, motor_mount_joint="base_joint", locked_joints=["wheel_middle_joint"])
    assert robot.n_speeds == krang.load().n_speeds


# -- the good robots --------------------------------------------------------------------------------


def _positive_definite(robot) -> float:
    q = robot.reference_configuration
    A = robot.mass_matrix(q)
    return float(np.linalg.eigvalsh(0.5 * (A + A.T))[0])


@pytest.mark.parametrize("name", ["krang", "tiago", "tiago_dual", "stretch", "upkie", "centauro"])
def test_every_good_robot_still_loads(name):
    if name == "krang":
        robot = krang.load()
    elif name == "upkie":
        robot = load_upkie()
    elif name == "centauro":
        robot = load_centauro()
    else:
        entry = ROBOTS[name]
        robot = load_robot(robot_path(name), entry.wheel_joints, locked_joints=entry.locked_joints)
    assert _positive_definite(robot) > 0


def test_a_massless_leaf_joint_loads_once_locked(tmp_path):
    """What the error says to do works: locked, the massless link rides on its parent."""
    root = _tree("tiago")
    joint, _ = _leaf_revolute(root)
    _massless_leaf(root)
    path = _write(root, tmp_path / "massless.urdf")
    description = load_description(path, [joint.get("name")])
    assert joint.get("name") not in description.model.names
