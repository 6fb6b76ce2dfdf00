"""Bad input raises ValueError or TypeError naming the argument, what was expected and what came."""

from __future__ import annotations

import re

import numpy as np
import pytest

import krang
from krang_dyn import load_robot
from krang_dyn.errors import InvalidInputError, InvalidTypeError


@pytest.fixture(scope="module")
def state(robot):
    return robot.configuration(krang.POSES["home"]), np.zeros(19), np.zeros(18)


def _raises(error_class, argument, call):
    """``call()`` raises ``error_class`` whose ``argument`` attribute names the argument."""
    with pytest.raises(error_class) as caught:
        call()
    assert caught.value.argument == argument
    return caught.value


def test_wrong_shapes_are_refused(robot, state):
    q, u, tau = state
    assert _raises(InvalidInputError, "q", lambda: robot.mass_matrix(q[:-1])).got == "shape (25,)"
    assert _raises(InvalidInputError, "u", lambda: robot.nonlinear_effects(q, u[None, :])).got == "shape (1, 19)"
    assert _raises(InvalidInputError, "tau", lambda: robot.forward_dynamics(q, u, np.zeros(19))).expected \
        == "shape (18,)"
    assert _raises(InvalidInputError, "udot", lambda: robot.inverse_dynamics(q, u, 0.0)).got == "shape ()"
    _raises(InvalidInputError, "wrenches['left']", lambda: robot.wrench_forces(q, {"left": np.zeros(3)}))
    # also the built-in class a caller would catch
    _raises(ValueError, "q", lambda: robot.mass_matrix(q[:-1]))


def test_no_silent_broadcast_of_a_scalar_speed(robot, state):
    q, _, tau = state
    _raises(InvalidInputError, "u", lambda: robot.forward_dynamics(q, 1.0, tau))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_values_are_refused(robot, state, bad):
    q, u, tau = state
    for name, call in (("q", lambda: robot.mass_matrix(np.where(np.arange(26) == 7, bad, q))),
                       ("u", lambda: robot.coriolis_matrix(q, np.where(np.arange(19) == 3, bad, u))),
                       ("tau", lambda: robot.forward_dynamics(q, u, np.where(np.arange(18) == 0, bad, tau))),
                       ("coordinates['q_w']", lambda: robot.configuration({"q_w": bad})),
                       ("dt", lambda: robot.integrate(q, u, bad))):
        error = _raises(InvalidInputError, name, call)
        assert "finite" in error.expected


def test_wrong_types_are_refused(robot, state):
    q, u, tau = state
    _raises(InvalidTypeError, "q", lambda: robot.gravity("home"))
    assert _raises(InvalidTypeError, "u", lambda: robot.nonlinear_effects(q, np.array(["a"] * 19))).got \
        .startswith("dtype")
    _raises(InvalidTypeError, "coordinates", lambda: robot.configuration([0.1, 0.2]))
    _raises(InvalidTypeError, "coordinates['q_w']", lambda: robot.configuration({"q_w": "0.3"}))
    _raises(InvalidTypeError, "wrenches", lambda: robot.wrench_forces(q, np.zeros(6)))
    _raises(TypeError, "q", lambda: robot.gravity("home"))


def test_an_invalid_configuration_is_refused(robot, state):
    q = state[0].copy()
    q[2:4] = 2.0, 0.0  # cos psi, sin psi of norm 2
    with pytest.raises(ValueError, match="q is not a valid configuration"):
        robot.mass_matrix(q)


def test_unknown_names_are_refused(robot, state):
    q, u, _ = state
    with pytest.raises(ValueError, match=r"coordinates: unknown name\(s\) \['q_elbow'\]"):
        robot.configuration({"q_elbow": 1.0})
    _raises(InvalidInputError, "side", lambda: robot.ee_jacobian(q, "middle"))
    _raises(InvalidInputError, "reference", lambda: robot.ee_jacobian(q, "left", reference="base"))
    with pytest.raises(ValueError, match=r"wrenches: unknown key 'elbow'; expected an end-effector side"):
        robot.wrench_forces(q, {"elbow": np.zeros(6)})
    with pytest.raises(ValueError, match=r"frame: the model has no frame 'elbow'"):
        robot.frame_jacobian(q, "elbow")
    with pytest.raises(ValueError, match="has no wheel joint 'wheel_middle_joint'"):
        load_robot(krang.URDF_PATH, ("wheel_left_joint", "wheel_middle_joint"))
    with pytest.raises(ValueError, match="motor_mount_joint: .* has no joint 'hip'"):
        load_robot(krang.URDF_PATH, krang.WHEEL_JOINTS, motor_mount_joint="hip")
    with pytest.raises(ValueError, match=r"end_effector_frames\['left'\]: the model has no frame 'hand'"):
        load_robot(krang.URDF_PATH, krang.WHEEL_JOINTS, end_effector_frames={"left": "hand"})


def _edited_urdf(tmp_path, old: str, new: str):
    text = krang.URDF_PATH.read_text()
    assert old in text
    path = tmp_path / "edited.urdf"
    path.write_text(text.replace(old, new))
    return path


def test_a_urdf_without_the_wheel_joints_names_the_file_and_the_joint(tmp_path):
    path = _edited_urdf(tmp_path, 'joint name="wheel_right_joint"', 'joint name="right_wheel"')
    with pytest.raises(ValueError, match=re.escape(str(path)) + ".*has no wheel joint 'wheel_right_joint'"):
        load_robot(path, krang.WHEEL_JOINTS)


def test_wheels_off_a_common_axle_are_refused(tmp_path):
    path = _edited_urdf(tmp_path, '<origin xyz="0 -0.3575 0"', '<origin xyz="0.05 -0.3575 0"')
    with pytest.raises(ValueError, match="wheels must share one axle"):
        load_robot(path, krang.WHEEL_JOINTS)


def test_a_wheel_turning_about_another_axis_is_refused(tmp_path):
    text = krang.URDF_PATH.read_text()
    start = text.index('<joint name="wheel_left_joint"')
    end = text.index("</joint>", start)
    block = text[start:end].replace('<axis xyz="0 1 0"/>', '<axis xyz="1 0 0"/>')
    path = tmp_path / "axis.urdf"
    path.write_text(text[:start] + block + text[end:])
    with pytest.raises(ValueError, match="must turn about the root link's y axis"):
        load_robot(path, krang.WHEEL_JOINTS)


def test_swapped_wheels_are_refused():
    with pytest.raises(ValueError, match="left wheel 'wheel_right_joint' must be on the root's \\+y side"):
        load_robot(krang.URDF_PATH, ("wheel_right_joint", "wheel_left_joint"))


def test_a_radius_that_disagrees_with_the_axle_height_is_refused():
    with pytest.raises(ValueError, match="wheel radius 0.3 m does not match the axle height"):
        load_robot(krang.URDF_PATH, krang.WHEEL_JOINTS, wheel_radius=0.3)
    with pytest.raises(InvalidInputError, match="wheel_radius"):
        load_robot(krang.URDF_PATH, krang.WHEEL_JOINTS, wheel_radius=-1.0)


def test_a_missing_or_broken_urdf_names_the_file(tmp_path):
    with pytest.raises(ValueError, match="no URDF file at .*nowhere.urdf"):
        load_robot(tmp_path / "nowhere.urdf", krang.WHEEL_JOINTS)
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(ValueError, match=re.escape(str(broken))):
        load_robot(broken, krang.WHEEL_JOINTS)
    with pytest.raises(TypeError, match="wheel_joints must be a \\(left, right\\) pair"):
        load_robot(krang.URDF_PATH, "wheel_left_joint")
