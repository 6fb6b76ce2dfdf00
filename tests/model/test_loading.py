"""What load_robot takes and what it refuses, by name: the boundary of the rolling model.

Edited copies of Krang's URDF stand in for third-party files with one thing wrong each.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import krang
from krang_dyn import load_robot, summary
from krang_dyn.errors import InvalidInputError, InvalidTypeError, URDFError
from tests.third_party import CASTERS, ROBOTS, robot_path

WHEELS = krang.WHEEL_JOINTS


def _urdf(tmp_path, *edits: tuple[str, str], name: str = "edited.urdf"):
    text = krang.URDF_PATH.read_text()
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new, 1)
    path = tmp_path / name
    path.write_text(text)
    return path


def _link_block(name: str) -> tuple[int, int, str]:
    text = krang.URDF_PATH.read_text()
    start = text.index(f'<link name="{name}">')
    end = text.index("</link>", start)
    return start, end, text


def _edit_link(tmp_path, link: str, old: str, new: str):
    start, end, text = _link_block(link)
    block = text[start:end]
    assert old in block, (link, old)
    path = tmp_path / f"{link}.urdf"
    path.write_text(text[:start] + block.replace(old, new, 1) + text[end:])
    return path


def _edit_joint(tmp_path, joint: str, old: str, new: str):
    text = krang.URDF_PATH.read_text()
    start = text.index(f'<joint name="{joint}"')
    end = text.index("</joint>", start)
    block = text[start:end]
    assert old in block, (joint, old)
    path = tmp_path / f"{joint}.urdf"
    path.write_text(text[:start] + block.replace(old, new, 1) + text[end:])
    return path


# -- two kinds of base ----------------------------------------------------------------


def test_the_kind_of_base_is_what_the_caller_says(robot):
    assert robot.motor_mount_joint == "base_joint" and robot.unactuated_speed == 2
    assert "balancing" in summary(robot)
    rigid = load_robot(krang.URDF_PATH, WHEELS)
    assert rigid.motor_mount_joint is None and rigid.unactuated_speed is None
    assert rigid.n_torques == rigid.n_speeds == 19 and "rigid chassis" in summary(rigid)
    # on a rigid chassis every joint keeps its motor and the wheel motors push only on their wheels
    B = rigid.full_input_matrix
    base_joint_v = rigid.model.joints[rigid.model.getJointId("base_joint")].idx_v
    assert B[base_joint_v, 0] == 0.0 and B[base_joint_v, 2] == 1.0


def test_a_motor_mount_that_does_not_turn_about_the_axle_is_refused():
    with pytest.raises(InvalidInputError) as error:
        load_robot(krang.URDF_PATH, WHEELS, motor_mount_joint="waist_joint")  # not on the chassis
    assert error.value.argument == "motor_mount_joint"
    with pytest.raises(InvalidInputError):
        load_robot(krang.URDF_PATH, WHEELS, motor_mount_joint="hip")
    with pytest.raises(InvalidTypeError):
        load_robot(krang.URDF_PATH, WHEELS, motor_mount_joint=3)


def test_tiago_torso_lift_is_no_motor_mount():
    path = robot_path("tiago_no_hand")
    with pytest.raises(InvalidInputError) as error:
        load_robot(path, ROBOTS["tiago_no_hand"].wheel_joints, motor_mount_joint="torso_lift_joint")
    assert error.value.argument == "motor_mount_joint"


# -- locked joints ---------------------------------------------------------------------


def test_locked_joints_are_held_at_their_values(robot):
    arm = {f"left_arm_{k}_joint": 0.1 * k for k in range(1, 8)}
    locked = load_robot(
        krang.URDF_PATH,
        WHEELS,
        motor_mount_joint="base_joint",
        locked_joints=arm,
        joint_coordinates={k: v for k, v in krang.JOINT_COORDINATES.items() if k not in arm},
        end_effector_frames={"right": "right_ee"},
    )
    assert locked.n_speeds == 12 and locked.locked_joints == arm
    # physics: locking the arm equals the full model's terms on the remaining speeds at that arm pose
    pose = {krang.JOINT_COORDINATES[k]: v for k, v in arm.items()}
    q_full = robot.configuration({"q_imu": 0.2, "q_w": 0.3, **pose})
    q = locked.configuration({"q_imu": 0.2, "q_w": 0.3})
    keep = [robot.speed_names.index(name) for name in locked.speed_names]
    np.testing.assert_allclose(
        locked.mass_matrix(q), robot.mass_matrix(q_full)[np.ix_(keep, keep)], rtol=1e-12, atol=1e-12
    )
    np.testing.assert_allclose(locked.gravity(q), robot.gravity(q_full)[keep], rtol=1e-12, atol=1e-10)


def test_bad_locked_joints_are_refused_by_name():
    for bad, error_class, argument in (
        (["nowhere_joint"], InvalidInputError, "locked_joints"),
        (["wheel_left_joint_fixed"], InvalidInputError, "locked_joints"),
        ({"waist_joint": 5.0}, InvalidInputError, "locked_joints['waist_joint']"),
        ({"waist_joint": "0.1"}, InvalidTypeError, "locked_joints['waist_joint']"),
        ("waist_joint", InvalidTypeError, "locked_joints"),
        (["waist_joint", "waist_joint"], InvalidInputError, "locked_joints"),
    ):
        with pytest.raises(error_class) as error:
            load_robot(krang.URDF_PATH, WHEELS, locked_joints=bad)
        assert error.value.argument == argument, bad
    with pytest.raises(InvalidInputError) as error:
        load_robot(krang.URDF_PATH, WHEELS, locked_joints=["wheel_left_joint"])
    assert error.value.argument == "wheel_joints"


def test_a_caster_left_free_is_refused_naming_it_and_locked_joints():
    entry = ROBOTS["tiago_dual"]
    with pytest.raises(URDFError) as error:
        load_robot(
            robot_path("tiago_dual"),
            entry.wheel_joints,
            locked_joints=["suspension_left_joint", "suspension_right_joint"],
        )
    assert "caster" in error.value.element and "locked_joints" in str(error.value)
    assert any(name in CASTERS for name in error.value.value)


def test_a_suspension_left_free_is_refused_naming_it():
    entry = ROBOTS["tiago_dual"]
    with pytest.raises(URDFError) as error:
        load_robot(robot_path("tiago_dual"), entry.wheel_joints, locked_joints=CASTERS)
    assert error.value.value in (["suspension_left_joint"], ["suspension_right_joint"])


def test_mimic_joints_are_refused_by_name_unless_locked(tmp_path):
    path = _edit_joint(
        tmp_path,
        "right_arm_7_joint",
        '<axis xyz="0 0 -1"/>',
        '<axis xyz="0 0 -1"/><mimic joint="left_arm_7_joint" multiplier="-1"/>',
    )
    with pytest.raises(URDFError) as error:
        load_robot(path, WHEELS)
    assert error.value.element == "joint 'right_arm_7_joint'" and error.value.value == "left_arm_7_joint"
    assert load_robot(path, WHEELS, locked_joints=["right_arm_7_joint"]).n_speeds == 18


# -- any root, any axle direction --------------------------------------------------------


def test_any_root_frame_and_axle_direction_give_the_same_dynamics(robot, tmp_path):
    """Krang under a new root link, 0.4 m off and turned by 90 degrees so that the axle
    lies along the new root's x axis: the package's ground frame is the same physical
    frame, so every term is Krang's own (frame independence)."""
    path = _urdf(
        tmp_path,
        (
            '<link name="base_footprint"',
            '<link name="cad_origin"/>\n'
            '  <joint name="cad_mount" type="fixed"><parent link="cad_origin"/>'
            '<child link="base_footprint"/><origin xyz="0.3 -0.2 0.4" rpy="0 0 1.5707963267948966"/>'
            '</joint>\n  <link name="base_footprint"',
        ),
    )
    moved = load_robot(
        path,
        WHEELS,
        motor_mount_joint="base_joint",
        joint_coordinates=krang.JOINT_COORDINATES,
        end_effector_frames=krang.END_EFFECTOR_FRAMES,
    )
    ground = moved.base.wheels.ground_in_root
    np.testing.assert_allclose(ground.translation, [0.3, -0.2, 0.4], atol=1e-12)
    rng = np.random.default_rng(1)
    for _ in range(5):
        values = {name: rng.uniform(-1, 1) for name in robot.coordinate_names}
        q, q_moved = robot.configuration(values), moved.configuration(values)
        u, tau = rng.standard_normal(19), rng.standard_normal(18)
        np.testing.assert_allclose(moved.mass_matrix(q_moved), robot.mass_matrix(q), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(
            moved.forward_dynamics(q_moved, u, tau), robot.forward_dynamics(q, u, tau), rtol=1e-10, atol=1e-10
        )
        np.testing.assert_allclose(
            moved.ee_jacobian(q_moved, "left"), robot.ee_jacobian(q, "left"), rtol=1e-12, atol=1e-12
        )


def test_a_floating_joint_says_what_to_do(tmp_path):
    path = _urdf(
        tmp_path,
        (
            '<link name="base_footprint"',
            '<link name="world"/>\n'
            '  <joint name="world_joint" type="floating"><parent link="world"/>'
            '<child link="base_footprint"/></joint>\n  <link name="base_footprint"',
        ),
    )
    with pytest.raises(URDFError) as error:
        load_robot(path, WHEELS)
    assert error.value.element == "joint 'world_joint'" and "root" in str(error.value)


def test_wheels_off_a_common_axle_or_not_horizontal_are_refused(tmp_path):
    off_axle = _edit_joint(tmp_path, "wheel_right_joint", 'xyz="0 -0.3575 0"', 'xyz="0.05 -0.3575 0"')
    tilted = _edit_joint(tmp_path, "wheel_left_joint", 'xyz="0 0.3575 0"', 'xyz="0 0.3575 0.02"')
    crossed = _edit_joint(tmp_path, "wheel_left_joint", '<axis xyz="0 1 0"/>', '<axis xyz="1 0 0"/>')
    for path in (off_axle, tilted, crossed):
        with pytest.raises(URDFError) as error:
            load_robot(path, WHEELS)
        assert error.value.path == str(path) and "wheel" in error.value.element


@pytest.mark.parametrize("side", ["left", "right"])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_the_wheel_tilt_limit_is_the_documented_angle(tmp_path, side, sign):
    """CAMBER_TOLERANCE (1e-3 rad) is kept as an angle: a wheel joint turned about the forward axis by
    just under it loads, just over it or by 0.04 rad (which a test on 1 - cos(tilt) took) does not."""
    from krang_dyn.model.wheels import CAMBER_TOLERANCE

    y = "0.3575" if side == "left" else "-0.3575"
    joint = f"wheel_{side}_joint"
    for tilt, loads in ((CAMBER_TOLERANCE - 1e-12, True), (CAMBER_TOLERANCE + 1e-12, False), (0.04, False)):
        path = _edit_joint(
            tmp_path,
            joint,
            f'<origin xyz="0 {y} 0" rpy="0 0 0"/>',
            f'<origin xyz="0 {y} 0" rpy="{sign * tilt!r} 0 0"/>',
        )
        if loads:
            robot = load_robot(path, WHEELS)
            assert f"{tilt:.3g} rad out of the horizontal" in robot.evaluation_reason  # computed exactly, by projection
            continue
        with pytest.raises(URDFError) as error:
            load_robot(path, WHEELS)
        assert error.value.element == f"joint {joint!r}" and error.value.value == pytest.approx(tilt, rel=1e-9)


def test_a_wheel_hanging_from_a_moving_link_is_refused_by_name(tmp_path):
    path = _edit_joint(tmp_path, "wheel_left_joint", '<parent link="axle"/>', '<parent link="base"/>')
    with pytest.raises(URDFError) as error:
        load_robot(path, WHEELS)
    assert error.value.value == ["base_joint"]


def test_swapped_wheels_are_refused():
    with pytest.raises(InvalidInputError) as error:
        load_robot(krang.URDF_PATH, ("wheel_right_joint", "wheel_left_joint"))
    assert error.value.argument == "wheel_joints"


def test_bad_wheel_joint_names_are_refused():
    for bad, error_class in (
        (("wheel_left_joint", "wheel_middle_joint"), InvalidInputError),
        (("wheel_left_joint", "wheel_left_joint"), InvalidInputError),
        ("wheel_left_joint", InvalidTypeError),
        (("wheel_left_joint", 3), InvalidTypeError),
    ):
        with pytest.raises(error_class) as error:
            load_robot(krang.URDF_PATH, bad)
        assert error.value.argument == "wheel_joints"
    with pytest.raises(URDFError) as error:
        load_robot(krang.URDF_PATH, ("waist_joint", "wheel_right_joint"))  # revolute, but not a wheel
    assert error.value.element == "joint 'waist_joint'"


# -- wheels from the geometry -------------------------------------------------------------


def test_every_radius_source_agrees_or_the_load_is_refused(robot, tmp_path):
    assert set(robot.base.wheels.radius_sources) >= {
        "wheel_left visual cylinder 0",
        "wheel_right visual cylinder 0",
        "axle height above base_footprint",
    }
    with pytest.raises(URDFError):
        load_robot(krang.URDF_PATH, WHEELS, wheel_radius=0.3)
    assert load_robot(krang.URDF_PATH, WHEELS, wheel_radius=0.2667).wheel_radius == 0.2667
    bigger_right = _edit_link(tmp_path, "wheel_right", 'radius="0.2667"', 'radius="0.28"')
    with pytest.raises(URDFError) as error:
        load_robot(bigger_right, WHEELS)
    assert error.value.value == 0.28
    with pytest.raises(InvalidInputError) as error:
        load_robot(krang.URDF_PATH, WHEELS, wheel_radius=-1.0)
    assert error.value.argument == "wheel_radius"


def test_mesh_only_wheels_need_a_radius_source(tmp_path):
    text = krang.URDF_PATH.read_text()
    cylinder = '<cylinder radius="0.2667" length="0.08"/>'
    assert text.count(cylinder) == 2
    meshes = tmp_path / "meshes.urdf"
    meshes.write_text(text.replace(cylinder, '<mesh filename="wheel.stl"/>'))
    robot = load_robot(meshes, WHEELS)  # the root lies on the ground: the axle height is the radius
    assert robot.base.wheels.radius_sources == {"axle height above base_footprint": pytest.approx(0.2667)}
    axle = '<origin xyz="0 0 0.2667" rpy="0 0 0"/>'
    assert axle in text
    lifted = tmp_path / "lifted.urdf"
    lifted.write_text(meshes.read_text().replace(axle, '<origin xyz="0 0 -0.1" rpy="0 0 0"/>', 1))
    with pytest.raises(URDFError):
        load_robot(lifted, WHEELS)
    assert load_robot(lifted, WHEELS, wheel_radius=0.2667).wheel_radius == 0.2667


def test_the_track_width_is_cross_checked(robot):
    assert robot.track_width == pytest.approx(0.715, rel=1e-12)
    assert load_robot(krang.URDF_PATH, WHEELS, track_width=0.715).track_width == pytest.approx(0.715)
    with pytest.raises(URDFError) as error:
        load_robot(krang.URDF_PATH, WHEELS, track_width=0.7)
    assert error.value.value == pytest.approx(0.715)


# -- what the rolling model cannot hold ----------------------------------------------------


def test_gravity_off_the_ground_normal_is_refused(tmp_path):
    robot = krang.load()
    robot.model.gravity.linear = np.array([1.0, 0.0, -9.76])
    with pytest.raises(URDFError) as error:
        robot.rebuild()
    assert error.value.element == "model.gravity"


def test_a_zero_length_axis_is_refused(tmp_path):
    path = _edit_joint(tmp_path, "waist_joint", '<axis xyz="-1 0 0"/>', '<axis xyz="0 0 0"/>')
    with pytest.raises(URDFError) as error:
        load_robot(path, WHEELS)
    assert error.value.element == "joint 'waist_joint'" and error.value.value == [0.0, 0.0, 0.0]


def test_joint_coordinates_and_end_effector_frames_are_validated():
    for bad, argument in (
        ({"nowhere_joint": "q_n"}, "joint_coordinates"),
        ({"waist_joint": "x0"}, "joint_coordinates"),
        ({"waist_joint": "psi"}, "joint_coordinates"),
        ({"waist_joint": "q_t", "torso_joint": "q_t"}, "joint_coordinates"),
        ({"waist_joint": "torso_joint"}, "joint_coordinates"),
        ({"wheel_left_joint": "theta"}, "joint_coordinates"),
    ):
        with pytest.raises(InvalidInputError) as error:
            load_robot(krang.URDF_PATH, WHEELS, joint_coordinates=bad)
        assert error.value.argument == argument, bad
    with pytest.raises(InvalidTypeError):
        load_robot(krang.URDF_PATH, WHEELS, joint_coordinates={"waist_joint": 3})
    for bad, argument in (
        ({"left": "hand"}, "end_effector_frames['left']"),
        ({"middle": "left_ee"}, "end_effector_frames"),
        ({"left": "left_ee", "right": "left_ee"}, "end_effector_frames"),
    ):
        with pytest.raises(InvalidInputError) as error:
            load_robot(krang.URDF_PATH, WHEELS, end_effector_frames=bad)
        assert error.value.argument == argument, bad


# -- physical URDF checks --------------------------------------------------------------------


@pytest.mark.parametrize(
    "link, old, new, value",
    [
        ("torso", 'mass value="', 'mass value="nan" old="', None),
        ("torso", 'mass value="', 'mass value="-3" old="', -3.0),
        ("torso", 'ixx="', 'ixx="50" old="', None),  # beyond the triangle inequality
        ("torso", 'ixx="', 'ixx="-1" old="', None),  # not positive semi-definite
    ],
)
def test_unphysical_inertias_are_refused_naming_file_link_and_value(tmp_path, link, old, new, value):
    path = _edit_link(tmp_path, link, old, new)
    with pytest.raises(URDFError) as error:
        load_robot(path, WHEELS)
    assert error.value.path == str(path) and error.value.element == f"link {link!r}"
    if value is not None:
        assert error.value.value == value
    elif "mass" in old:
        assert np.isnan(error.value.value)


def test_limits_out_of_order_are_refused(tmp_path):
    text = krang.URDF_PATH.read_text()
    start = text.index('<joint name="waist_joint"')
    block = text[start : text.index("</joint>", start)]
    lower = block[block.index('lower="') + 7 :].split('"')[0]
    upper = block[block.index('upper="') + 7 :].split('"')[0]
    path = _edit_joint(tmp_path, "waist_joint", f'lower="{lower}" upper="{upper}"', f'lower="{upper}" upper="{lower}"')
    with pytest.raises(URDFError) as error:
        load_robot(path, WHEELS)
    assert error.value.element == "joint 'waist_joint'"


def test_loading_prints_nothing(capfd, tmp_path):
    load_robot(robot_path("tiago"), ROBOTS["tiago"].wheel_joints)
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(URDFError) as error:
        load_robot(broken, WHEELS)
    assert error.value.path == str(broken)
    with pytest.raises(URDFError):
        load_robot(tmp_path / "nowhere.urdf", WHEELS)
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_a_check_that_would_pass_anything_is_not_what_runs(tmp_path):
    """Negative control for the inertia checks: the edit the test above relies on does break
    the physics (Pinocchio itself accepts the file and gives an inertia matrix off the triangle)."""
    path = _edit_link(tmp_path, "torso", 'ixx="', 'ixx="50" old="')
    model = pin.buildModelFromUrdf(str(path))
    moments = np.linalg.eigvalsh(model.inertias[model.getJointId("torso_joint")].inertia)
    assert moments[0] + moments[1] < moments[2]


@pytest.mark.parametrize(
    "old, new", [('mass value="', 'mass value="-3" old="'), ('ixx="', 'ixx="50" old="'), ('ixx="', 'ixx="-1" old="')]
)
def test_rebuild_runs_the_loaders_checks_on_an_edited_body(tmp_path, old, new):
    """The torso edits the loader refuses in a file, made to a loaded model: rebuild() refuses them too."""
    edited = pin.buildModelFromUrdf(str(_edit_link(tmp_path, "torso", old, new)))  # Pinocchio takes them
    robot = krang.load()
    joint = robot.model.getJointId("torso_joint")
    robot.rebuild()  # negative control: the loaded model passes
    robot.model.inertias[joint] = edited.inertias[edited.getJointId("torso_joint")]
    with pytest.raises(URDFError) as error:
        robot.rebuild()
    assert error.value.element == "body of joint 'torso_joint'"


def test_rebuild_refuses_inertia_without_mass_and_a_centre_of_mass_nowhere():
    robot = krang.load()
    joint = robot.model.getJointId("torso_joint")
    for body, value in (
        (pin.Inertia(0.0, np.zeros(3), 0.1 * np.eye(3)), 0.0),
        (pin.Inertia(1.0, np.array([np.nan, 0.0, 0.0]), 0.1 * np.eye(3)), None),
        (pin.Inertia(-1.0, np.zeros(3), np.zeros((3, 3))), -1.0),
    ):
        robot.model.inertias[joint] = body
        with pytest.raises(URDFError) as error:
            robot.rebuild()
        assert error.value.element == "body of joint 'torso_joint'"
        assert value is None or error.value.value == value
    robot.model.inertias[joint] = pin.Inertia.Zero()  # a massless body is allowed (as a link without inertia)
    robot.rebuild()


@pytest.mark.parametrize(
    "moments",
    [
        (0.1003, 0.0214, 0.0987),  # the torso's own
        (0.0214 + 0.0987, 0.0214, 0.0987),  # at the triangle's edge (a thin plate)
        (50.0, 0.0214, 0.0987),  # beyond it
        (0.1003, -0.0214, 0.0987),
    ],
)  # a negative moment
def test_a_payload_inertia_is_taken_where_the_loader_takes_it_as_a_link_inertia(tmp_path, robot, moments):
    ixx, iyy, izz = moments
    path = _edit_link(
        tmp_path,
        "torso",
        'ixx="0.1003" ixy="0" ixz="0" iyy="0.0214" iyz="0" izz="0.0987"',
        f'ixx="{ixx!r}" ixy="0" ixz="0" iyy="{iyy!r}" iyz="0" izz="{izz!r}"',
    )
    try:
        load_robot(path, WHEELS)
        loader = "taken"
    except URDFError:
        loader = "refused"
    try:
        robot.with_payload("left_ee", 6.533, inertia=np.diag(moments))
        payload = "taken"
    except InvalidInputError as error:
        assert error.argument == "inertia"
        payload = "refused"
    assert payload == loader
    assert loader == ("refused" if moments[0] == 50.0 or min(moments) < 0 else "taken")


def test_a_rigid_chassis_has_no_equilibrium_to_find():
    from krang_dyn.analysis.equilibrium import find_equilibrium

    rigid = load_robot(robot_path("tiago_no_hand"), ROBOTS["tiago_no_hand"].wheel_joints)
    with pytest.raises(InvalidInputError) as error:
        find_equilibrium(rigid)
    assert error.value.argument == "robot"
