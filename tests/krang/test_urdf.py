"""urdf/krang.urdf: names, frames and figures as the report and the design table say;
scripts/generate_urdf.py writes it from krang/parameters.toml."""

from __future__ import annotations

import logging
import subprocess
import sys
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

import krang

ROOT = Path(__file__).resolve().parents[2]
GENERATOR = ROOT / "scripts" / "generate_urdf.py"

L1, L2, L3, L4, L5, L6, L7, L8, L9 = 0.499, 0.091, 0.584, 0.1088, 0.0845, 0.2823, 0.328, 0.2765, 0.200
R, L = 0.2667, 0.715


# The report's transforms ^{a(i)}T_i(q) (section 5.3.2 and getKrangFrames), written
# out here by hand as (rotation, origin) so the URDF is checked against the report
# and not against the script that wrote it.
def _report_frames(q: float):
    c, s = np.cos(q), np.sin(q)
    arm_odd = (np.array([[-1, 0, 0], [0, -c, -s], [0, -s, c]]), (0, 0, 0))  # 4T5, 6T7, 8T9
    arm_even = lambda length: (np.array([[-c, 0, s], [0, -1, 0], [s, 0, c]]), (0, -length, 0))  # 5T6, 7T8
    return {
        "base_joint": (np.array([[0, s, -c], [-1, 0, 0], [0, c, s]]), (0, 0, 0)),
        "waist_joint": (np.array([[1, 0, 0], [0, c, s], [0, -s, c]]), (0, L1, -L2)),
        "torso_joint": (np.array([[-c, 0, s], [0, 1, 0], [-s, 0, -c]]), (0, L3, L4)),
        "left_arm_1_joint": (np.array([[0, 1, 0], [c, 0, -s], [-s, 0, -c]]), (L6, L5, 0)),
        "right_arm_1_joint": (np.array([[0, -1, 0], [c, 0, -s], [s, 0, c]]), (-L6, L5, 0)),
        "arm_2": arm_odd,
        "arm_3": arm_even(L7),
        "arm_4": arm_odd,
        "arm_5": arm_even(L8),
        "arm_6": arm_odd,
        "arm_7": (np.array([[-c, -s, 0], [0, 0, -1], [s, -c, 0]]), (0, -L9, 0)),
    }


TREE_JOINTS = ["base_joint", "waist_joint", "torso_joint"] + [
    f"{side}_arm_{k}_joint" for side in ("left", "right") for k in range(1, 8)
]


def _report_key(joint: str) -> str:
    if joint.endswith("arm_1_joint") or not joint.startswith(("left_arm", "right_arm")):
        return joint
    return "arm_" + joint.split("_")[2]


def test_link_and_joint_names_match_the_design_table():
    model = pin.buildModelFromUrdf(str(krang.URDF_PATH), pin.JointModelPlanar())
    joints = set(model.names)
    assert {"wheel_left_joint", "wheel_right_joint", *TREE_JOINTS} <= joints
    frames = {frame.name for frame in model.frames}
    links = {
        "base_footprint",
        "axle",
        "wheel_left",
        "wheel_right",
        "base",
        "spine",
        "torso",
        "left_ee",
        "right_ee",
        *(f"{side}_arm_{k}" for side in ("left", "right") for k in range(1, 8)),
    }
    assert links <= frames


@pytest.mark.parametrize("joint", TREE_JOINTS)
def test_every_joint_rotation_equals_the_report_matrix(joint):
    model = pin.buildModelFromUrdf(str(krang.URDF_PATH), pin.JointModelPlanar())
    data = model.createData()
    joint_id = model.getJointId(joint)
    for angle in (0.0, 0.3, -1.1, 2.5):
        q = pin.neutral(model)
        index = model.joints[joint_id].idx_q
        if model.joints[joint_id].nq == 2:
            q[index : index + 2] = np.cos(angle), np.sin(angle)
        else:
            q[index] = angle
        pin.forwardKinematics(model, data, q)
        parent = model.parents[joint_id]
        relative = data.oMi[parent].inverse() * data.oMi[joint_id]
        rotation, origin = _report_frames(angle)[_report_key(joint)]
        np.testing.assert_allclose(relative.rotation, rotation, atol=1e-12, err_msg=f"{joint} at q={angle}")
        expected_origin = np.asarray(origin, dtype=float)
        if joint == "base_joint":
            expected_origin = np.array([0.0, 0.0, R])  # R0 (the axle) is R above base_footprint
        np.testing.assert_allclose(relative.translation, expected_origin, atol=1e-12)


def test_base_joint_sits_at_the_axle_midpoint_and_wheels_at_half_track():
    model = pin.buildModelFromUrdf(str(krang.URDF_PATH), pin.JointModelPlanar())
    placement = model.jointPlacements
    np.testing.assert_allclose(placement[model.getJointId("base_joint")].translation, [0, 0, R])
    np.testing.assert_allclose(placement[model.getJointId("wheel_left_joint")].translation, [0, L / 2, R])
    np.testing.assert_allclose(placement[model.getJointId("wheel_right_joint")].translation, [0, -L / 2, R])


def test_inertial_figures_and_total_mass():
    model = pin.buildModelFromUrdf(str(krang.URDF_PATH), pin.JointModelPlanar())
    total = sum(inertia.mass for inertia in model.inertias)
    assert total == pytest.approx(162.1576, abs=1e-9)  # the figures' sum, both wheels included
    base = model.inertias[model.getJointId("base_joint")]
    assert base.mass == pytest.approx(75.767)
    np.testing.assert_allclose(base.lever, [-0.000628, 0.001940, 0.076721])
    wheel = model.inertias[model.getJointId("wheel_left_joint")]
    np.testing.assert_allclose(wheel.inertia, np.diag([0.0849, 0.102019, 0.0849]))
    # Link 10 uses the report's R10 axes: ixx and iyy swapped from the published frame.
    gripper = model.inertias[model.getJointId("left_arm_7_joint")]
    np.testing.assert_allclose(np.diag(gripper.inertia), [0.0108, 0.0104, 0.0027])


def test_joint_limits_come_from_the_figures():
    model = pin.buildModelFromUrdf(str(krang.URDF_PATH), pin.JointModelPlanar())

    def limits(name):
        index = model.joints[model.getJointId(name)].idx_q
        return model.lowerPositionLimit[index], model.upperPositionLimit[index]

    assert limits("waist_joint") == pytest.approx((0.0, 2.7))
    assert limits("torso_joint") == pytest.approx((-0.8, 0.8))
    assert limits("left_arm_1_joint") == pytest.approx((-3.1416, 3.1416))
    assert limits("right_arm_1_joint") == pytest.approx((-4.7124, 4.7124))
    assert limits("right_arm_4_joint") == pytest.approx((-2.094, 2.094))
    assert model.joints[model.getJointId("base_joint")].nq == 2  # continuous


def test_loads_in_yourdfpy_and_pinocchio_without_warnings(caplog, capfd):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with caplog.at_level(logging.DEBUG):
            urdf = yourdfpy.URDF.load(str(krang.URDF_PATH), build_scene_graph=True, load_meshes=False)
        assert urdf.validate()
        pin.buildModelFromUrdf(str(krang.URDF_PATH), pin.JointModelPlanar())
    assert [r for r in caplog.records if r.levelno >= logging.WARNING] == []
    captured = capfd.readouterr()
    assert "warn" not in (captured.out + captured.err).lower()
    assert "error" not in (captured.out + captured.err).lower()


def test_wheels_are_cylinders_of_radius_r():
    urdf = yourdfpy.URDF.load(str(krang.URDF_PATH), build_scene_graph=False, load_meshes=False)
    for name in ("wheel_left", "wheel_right"):
        cylinders = [v.geometry.cylinder for v in urdf.link_map[name].visuals if v.geometry.cylinder is not None]
        assert [c.radius for c in cylinders] == [pytest.approx(R)]


def _generate(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(GENERATOR), *args], check=False, capture_output=True, text=True, cwd=ROOT
    )


def test_committed_urdf_is_what_the_generator_writes():
    result = _generate("--check")
    assert result.returncode == 0, result.stderr


def test_check_fails_on_a_changed_figure_or_urdf(tmp_path):
    """--check can fail: one figure changed in the data file, or one number changed in the URDF."""
    parameters = (ROOT / "krang" / "parameters.toml").read_text()
    assert parameters.count("value = 75.767,") == 1
    changed = tmp_path / "parameters.toml"
    changed.write_text(parameters.replace("value = 75.767,", "value = 75.768,"))
    assert _generate("--check", "--parameters", str(changed)).returncode == 1
    urdf = tmp_path / "krang.urdf"
    urdf.write_text(krang.URDF_PATH.read_text().replace('<mass value="75.767"/>', '<mass value="75.7670001"/>'))
    assert urdf.read_text() != krang.URDF_PATH.read_text()
    assert _generate("--check", "--urdf", str(urdf)).returncode == 1
    assert _generate("--urdf", str(urdf)).returncode == 0  # writing mends it
    assert urdf.read_text() == krang.URDF_PATH.read_text()


def test_every_figure_has_a_unit_and_a_known_source():
    data = tomllib.loads((ROOT / "krang" / "parameters.toml").read_text())
    sources = data.pop("sources")
    figures = [
        *data["wheel"].values(),
        *data["lengths"].values(),
        *data["joint_limits"].values(),
        *(figure for link in data["links"].values() for figure in link.values()),
    ]
    assert len(figures) == 6 + 9 + 11 + 4 * 10
    assert all(figure["unit"] in ("m", "kg", "kg m^2", "rad") and figure["source"] in sources for figure in figures)


def test_a_figure_without_a_source_is_refused(tmp_path):
    changed = tmp_path / "parameters.toml"
    changed.write_text(
        (ROOT / "krang" / "parameters.toml")
        .read_text()
        .replace('mass = { value = 4.66, unit = "kg", source = "published" }', 'mass = { value = 4.66, unit = "kg" }')
    )
    result = _generate("--check", "--parameters", str(changed))
    assert result.returncode != 0 and "wheel.mass" in result.stderr


def test_the_urdf_sits_at_the_top_level_and_ships_as_package_data_of_krang():
    """In the source tree krang.URDF_PATH is urdf/krang.urdf; the wheel installs that folder as
    krang/urdf/ (the package-dir mapping; tests/package/test_packaging.py installs one)."""
    assert krang.URDF_PATH == ROOT / "urdf" / "krang.urdf"
    assert krang.URDF_PATH.is_file()
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert setuptools["package-dir"] == {"krang.urdf": "urdf"} and "krang.urdf" in setuptools["packages"]
    assert setuptools["package-data"]["krang.urdf"] == ["*.urdf"]
