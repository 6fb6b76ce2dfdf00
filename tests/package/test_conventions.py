"""The Pinocchio world's own spellings are taken where krang-dyn takes a convention.

* A frame convention (``reference`` of ``ee_jacobian`` and ``frame_jacobian``): Pinocchio's
  ``ReferenceFrame`` values as well as the names: ``pin.LOCAL_WORLD_ALIGNED`` is ``"world"``,
  ``pin.LOCAL`` is ``"local"``, held to the identity ``J_local = diag(R^T, R^T) J_world`` with
  ``R`` the frame's rotation; ``pin.WORLD`` (spatial velocities at the world origin, which the
  package does not give) is refused by name.  The other places that speak of frames
  (kinematics, the whole-body controller, the viewer) take no convention: they are world-aligned
  throughout and say so in their docstrings.
* A root joint (``load_robot(root=...)``): ``pin.JointModelFreeFlyer()`` and ``pin.JointModelPlanar()``,
  as ``pin.buildModelFromUrdf`` takes them, for ``"free_flyer"`` and ``"planar"``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import krang
from krang_dyn import InvalidInputError, load_robot


@pytest.fixture(scope="module")
def state(robot):
    rng = np.random.default_rng(11)
    q = robot.configuration({"q_imu": 0.1, "q_1l": 0.7, "q_2l": -0.4, "q_4r": 1.1, **krang.POSES["home"]})
    return q, rng


def _local_from_world(R: np.ndarray, J_world: np.ndarray) -> np.ndarray:
    """Both halves of a (6, n) world-aligned Jacobian in the frame's own axes."""
    return np.vstack((R.T @ J_world[:3], R.T @ J_world[3:]))


def test_pinocchio_reference_frames_are_the_named_conventions(robot, state):
    q, _ = state
    for side in ("left", "right"):
        world = robot.ee_jacobian(q, side, "world")
        np.testing.assert_array_equal(robot.ee_jacobian(q, side, pin.LOCAL_WORLD_ALIGNED), world)
        np.testing.assert_array_equal(robot.ee_jacobian(q, side, pin.LOCAL), robot.ee_jacobian(q, side, "local"))
        R = robot.frame_placement(q, robot.end_effector_frames[side]).rotation
        np.testing.assert_allclose(robot.ee_jacobian(q, side, pin.LOCAL), _local_from_world(R, world), atol=1e-12)
    for frame in ("torso", robot.end_effector_frames["left"]):
        world = robot.frame_jacobian(q, frame, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_array_equal(world, robot.frame_jacobian(q, frame, "world"))
        R = robot.frame_placement(q, frame).rotation
        np.testing.assert_allclose(robot.frame_jacobian(q, frame, pin.LOCAL), _local_from_world(R, world), atol=1e-12)


def test_the_local_identity_can_fail(robot, state):
    """The negative control: with the rotation left out the identity does not hold at this pose."""
    q, _ = state
    world = robot.ee_jacobian(q, "left", pin.LOCAL_WORLD_ALIGNED)
    assert np.abs(robot.ee_jacobian(q, "left", pin.LOCAL) - world).max() > 1e-2


@pytest.mark.parametrize("reference", [pin.WORLD, "WORLD", "global", 1, None])
def test_a_convention_the_package_does_not_give_is_refused_by_name(robot, state, reference):
    q, _ = state
    for call in (lambda: robot.ee_jacobian(q, "left", reference), lambda: robot.frame_jacobian(q, "torso", reference)):
        with pytest.raises(InvalidInputError) as caught:
            call()
        assert caught.value.argument == "reference"


def test_pinocchio_planar_root_is_the_named_planar_root():
    """Krang on a planar root with rolling contacts: the same model as ``root="planar"``, and
    Pinocchio's own model of the URDF on that root has the same joint and size."""
    by_pin = load_robot(krang.URDF_PATH, krang.WHEEL_JOINTS, root=pin.JointModelPlanar())
    by_name = load_robot(krang.URDF_PATH, krang.WHEEL_JOINTS, root="planar")
    peer = pin.buildModelFromUrdf(str(krang.URDF_PATH), pin.JointModelPlanar())
    assert by_pin.model.joints[1].shortname() == peer.joints[1].shortname() == "JointModelPlanar"
    assert by_pin.model.nq == by_name.model.nq == peer.nq
    q = by_name.reference_configuration
    np.testing.assert_array_equal(by_pin.reference_configuration, q)
    np.testing.assert_array_equal(by_pin.mass_matrix(q), by_name.mass_matrix(q))


def test_pinocchio_free_flyer_root_is_the_named_free_flyer_root():
    upkie_description = pytest.importorskip("upkie_description")
    wheels = ("left_wheel", "right_wheel")
    crouch = {"left_hip": 0.6, "left_knee": -1.2, "right_hip": -0.6, "right_knee": 1.2}
    by_pin = load_robot(upkie_description.URDF_PATH, wheels, root=pin.JointModelFreeFlyer(), stance=crouch)
    by_name = load_robot(upkie_description.URDF_PATH, wheels, root="free_flyer", stance=crouch)
    peer = pin.buildModelFromUrdf(str(upkie_description.URDF_PATH), pin.JointModelFreeFlyer())
    assert by_pin.model.joints[1].shortname() == peer.joints[1].shortname() == "JointModelFreeFlyer"
    assert by_pin.model.nq == by_name.model.nq == peer.nq
    q = by_name.reference_configuration
    np.testing.assert_array_equal(by_pin.mass_matrix(q), by_name.mass_matrix(q))


@pytest.mark.parametrize("root", [pin.JointModelRX(), pin.JointModelSpherical(), "floating", 3])
def test_another_root_joint_is_refused_by_name(root):
    with pytest.raises(InvalidInputError) as caught:
        load_robot(krang.URDF_PATH, krang.WHEEL_JOINTS, root=root)
    assert caught.value.argument == "root"
