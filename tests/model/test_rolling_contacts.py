"""Rolling contacts anywhere in the tree (krang_dyn.model.rolling_contacts), checked on Upkie.

References this code did not produce: Pinocchio's own constrained dynamics
(pin.forwardDynamics, KKT) with the rolling constraints written out here in
world axes from the tire frame, finite differences of G and of the potential,
the rolling rim's kinematics and the constant-S model of Krang (runs through the simulator:
tests/sim/test_simulation_wheel_legged.py).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg
import upkie_description

from krang_dyn.errors import InvalidInputError, URDFError
from krang_dyn import load_robot
from tests.rolling_reference import (
    TIRE_RADIUS,
    TIRES,
    lowest_point,
    point_rate,
    world_contact_terms,
)

UPKIE_URDF = upkie_description.URDF_PATH
WHEELS = ("left_wheel", "right_wheel")
# A crouch, mirror-symmetric: the right leg's joint axes are mirrored, so its angles flip sign.
CROUCH = {"left_hip": 0.6, "left_knee": -1.2, "right_hip": -0.6, "right_knee": 1.2}


@pytest.fixture(scope="module")
def upkie():
    return load_robot(UPKIE_URDF, WHEELS, stance=CROUCH, root="free_flyer")


def random_state(robot, rng, speed=1.0):
    """An asymmetric stance on the ground and admissible speeds."""
    coordinates = {
        "x": rng.uniform(-1, 1),
        "y": rng.uniform(-1, 1),
        "yaw": rng.uniform(-np.pi, np.pi),
        "pitch": rng.uniform(-0.4, 0.4),
        "left_wheel": rng.uniform(-10, 10),
        "right_wheel": rng.uniform(-10, 10),
    }
    for side, sign in (("left", 1), ("right", -1)):
        coordinates[f"{side}_hip"] = sign * rng.uniform(0.0, 1.0)
        coordinates[f"{side}_knee"] = -sign * rng.uniform(0.3, 2.0)
    q = robot.on_ground(robot.configuration(coordinates))
    u = robot.admissible_speeds(q, speed * rng.standard_normal(robot.n_speeds))
    return q, u


# -- tests ---------------------------------------------------------------------------


def test_wheel_rim_comes_from_the_tire_cylinder_not_the_joint_origin(upkie):
    for wheel in upkie.base.wheels:
        assert wheel.radius == pytest.approx(TIRE_RADIUS)
        assert np.linalg.norm(wheel.centre) == pytest.approx(0.0251 + 0.0209)  # hub + tire offsets in the URDF
    data = upkie.model.createData()
    q = upkie.reference_configuration
    pin.framesForwardKinematics(upkie.model, data, q)
    points = upkie.contact_points(q)
    for k, wheel in enumerate(WHEELS):
        assert (
            np.linalg.norm(
                points[k]
                - lowest_point(
                    data.oMf[upkie.model.getFrameId(TIRES[wheel])].translation,
                    data.oMf[upkie.model.getFrameId(TIRES[wheel])].rotation[:, 2],
                )
            )
            < 1e-12
        )
        # the URDF's "..._contact" frame is not the contact point
        assert np.linalg.norm(data.oMf[upkie.model.getFrameId(f"{wheel[:-6]}_contact")].translation - points[k]) > 1e-3


def test_wheel_angles_are_never_clamped_to_the_stored_zero_limits(upkie):
    q = upkie.configuration({"left_wheel": 7.0, "right_wheel": -40.0, **CROUCH})
    assert upkie.coordinates(q)["left_wheel"] == 7.0
    q2 = upkie.integrate(q, np.ones(upkie.n_speeds), 0.1)
    assert q2[upkie.model.joints[upkie.model.getJointId("left_wheel")].idx_q] != 7.0


def test_speed_choice_at_the_symmetric_stance(upkie):
    assert upkie.speed_names == ("x", "pitch", "yaw", "left_hip", "left_knee", "right_hip", "right_knee")
    assert [upkie.core.row_names[i] for i in upkie.core.set_aside_rows] == ["right_wheel.lateral"]
    q = upkie.reference_configuration
    G_w, _, points = world_contact_terms(upkie, q, np.zeros(upkie.model.nv))
    assert np.abs(points[:, 2]).max() < 1e-12
    assert np.linalg.matrix_rank(G_w, tol=1e-9) == 5  # the two lateral conditions coincide
    assert upkie.core.speed_map_condition(q) < 100


def test_speed_map_satisfies_every_rolling_condition_off_the_stance(upkie):
    rng = np.random.default_rng(0)
    for _ in range(10):
        q, u = random_state(upkie, rng)
        G_w, _, points = world_contact_terms(upkie, q, np.zeros(upkie.model.nv))
        assert np.abs(points[:, 2]).max() < 1e-11
        assert np.linalg.matrix_rank(G_w, tol=1e-9) == 6
        assert np.abs(G_w @ upkie.velocity(q, u)).max() < 1e-12


def test_constraint_rate_matches_finite_differences_of_G(upkie):
    rng = np.random.default_rng(1)
    model = upkie.model
    for _ in range(5):
        q, _ = random_state(upkie, rng)
        v = rng.standard_normal(model.nv)  # any velocity, rolling or not
        kin = upkie.core.contact_kinematics(q, v)
        h = 1e-6
        G = [
            upkie.core.contact_kinematics(pin.integrate(model, q, v * t), np.zeros(model.nv)).jacobian for t in (h, -h)
        ]
        fd = (G[0] - G[1]) / (2 * h)
        assert np.abs(kin.jacobian_rate - fd).max() < 1e-7
        assert np.allclose(kin.drift, kin.jacobian_rate @ v)


def test_rolling_rim_drift_is_not_a_fixed_points(upkie):
    """Rolling straight at constant speed keeps every rolling condition with vdot = 0,
    so Gdot v = 0, while the material contact point accelerates towards the centre at V^2 / r."""
    q = upkie.reference_configuration
    u = np.zeros(upkie.n_speeds)
    u[upkie.speed_names.index("x")] = 1.3
    v = upkie.velocity(q, u)
    kin = upkie.core.contact_kinematics(q, v)
    assert np.abs(kin.drift).max() < 1e-12
    model, data = upkie.model, upkie.model.createData()
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    for k, wheel in enumerate(upkie.base.wheels):
        spin = v[model.joints[wheel.joint_id].idx_v]
        assert abs(spin) == pytest.approx(1.3 / TIRE_RADIUS, rel=1e-9)
        frame = pin.Frame(
            "contact",
            wheel.joint_id,
            data.oMi[wheel.joint_id].actInv(pin.SE3(np.eye(3), kin.points[k])),
            pin.FrameType.OP_FRAME,
        )
        fixed = pin.Model(model)
        fid = fixed.addFrame(frame)
        fdata = fixed.createData()
        pin.forwardKinematics(fixed, fdata, q, v, np.zeros(model.nv))
        pin.updateFramePlacements(fixed, fdata)
        a_fixed = pin.getFrameClassicalAcceleration(fixed, fdata, fid, pin.LOCAL_WORLD_ALIGNED).linear
        assert a_fixed[2] == pytest.approx(1.3**2 / TIRE_RADIUS, rel=1e-9)


def test_forward_dynamics_matches_pinocchio_kkt_at_50_random_states(upkie):
    rng = np.random.default_rng(2)
    model = upkie.model
    data = model.createData()
    worst = 0.0
    for _ in range(50):
        q, u = random_state(upkie, rng)
        tau = rng.uniform(-2, 2, upkie.n_torques)
        v = upkie.velocity(q, u)
        G_w, gamma_w, _ = world_contact_terms(upkie, q, v)
        assert np.abs(G_w @ v).max() < 1e-11
        tau_full = upkie.full_input_matrix @ tau
        vdot_ref = pin.forwardDynamics(model, data, q, v, tau_full, G_w, gamma_w, 0.0)
        udot = upkie.forward_dynamics(q, u, tau)
        # vdot = S udot + Sdot u; the independent entries of S are the identity, so compare udot there
        assert np.abs(udot - vdot_ref[upkie.speed_velocity_indices]).max() < 1e-9 * max(1.0, np.abs(vdot_ref).max())
        worst = max(worst, np.abs(udot - vdot_ref[upkie.speed_velocity_indices]).max() / np.abs(vdot_ref).max())
    assert worst < 1e-9


def test_a_wrong_drift_breaks_the_kkt_agreement(upkie):
    """The comparison above can fail: the fixed-point drift (without w x pdot) disagrees."""
    rng = np.random.default_rng(3)
    model, data = upkie.model, upkie.model.createData()
    q, u = random_state(upkie, rng)
    v = upkie.velocity(q, u)
    G_w, gamma_w, _ = world_contact_terms(upkie, q, v)
    wrong = gamma_w.copy()
    for k, wheel in enumerate(WHEELS):
        frame = model.getFrameId(TIRES[wheel])
        pin.forwardKinematics(model, data, q, v)
        pin.updateFramePlacements(model, data)
        w = pin.getFrameVelocity(model, data, frame, pin.LOCAL_WORLD_ALIGNED).angular
        wrong[3 * k : 3 * k + 3] -= np.cross(w, point_rate(upkie, q, v, TIRES[wheel]))
    vdot_wrong = pin.forwardDynamics(model, data, q, v, np.zeros(model.nv), G_w, wrong, 0.0)
    udot = upkie.forward_dynamics(q, u, np.zeros(upkie.n_torques))
    assert np.abs(udot - vdot_wrong[upkie.speed_velocity_indices]).max() > 1e-3


def test_gravity_is_the_gradient_of_the_potential(upkie):
    rng = np.random.default_rng(4)
    q, _ = random_state(upkie, rng)
    S = upkie.speed_map(q)
    Q = upkie.gravity(q)
    h = 1e-6
    for k in range(upkie.n_speeds):
        V = [upkie.potential_energy(pin.integrate(upkie.model, q, S[:, k] * t)) for t in (h, -h)]
        assert (V[0] - V[1]) / (2 * h) == pytest.approx(Q[k], abs=1e-6)
    assert np.allclose(upkie.nonlinear_effects(q, np.zeros(upkie.n_speeds)), Q)


def test_coriolis_matrix_gives_the_velocity_terms_and_skew_symmetry(upkie):
    rng = np.random.default_rng(5)
    q, u = random_state(upkie, rng)
    C = upkie.coriolis_matrix(q, u)
    assert np.allclose(C @ u + upkie.gravity(q), upkie.nonlinear_effects(q, u), atol=1e-10)
    h = 1e-6
    A_dot = (upkie.mass_matrix(upkie.integrate(q, u, h)) - upkie.mass_matrix(upkie.integrate(q, u, -h))) / (2 * h)
    N = A_dot - 2 * C
    assert np.abs(N + N.T).max() < 1e-5


def turning_while_the_left_leg_moves(upkie):
    """Speeds: a turn at 1 rad/s while the left hip alone moves (the legs part)."""
    u = np.zeros(upkie.n_speeds)
    u[upkie.speed_names.index("yaw")] = 1.0
    u[upkie.speed_names.index("left_hip")] = 0.5
    return u


def offset_stance(upkie, offset):
    """The crouch with the left hip ``offset`` [rad] further: the contact points ``0.28 offset`` m apart fore-aft."""
    return upkie.on_ground(upkie.configuration(dict(CROUCH, left_hip=CROUCH["left_hip"] + offset)))


def world_forces(upkie, q, forces):
    """Contact-frame rows (forward, lateral, normal) as world vectors, shape ``(n_wheels, 3)``."""
    frames = upkie.core._position(q).geometry.frames  # (n_wheels, 3, 3): rows forward, lateral, normal
    return np.einsum("kij,ki->kj", frames, forces)


def contact_axes(model, data, q):
    """Per wheel the rows (forward, lateral, normal) of its contact frame from the tire frame's axle, shape ``(2, 3, 3)``."""
    pin.framesForwardKinematics(model, data, q)
    axes = []
    for wheel in WHEELS:
        axle = data.oMf[model.getFrameId(TIRES[wheel])].rotation[:, 2]
        forward = np.cross(axle, [0.0, 0.0, 1.0])
        forward /= np.linalg.norm(forward)
        axes.append([forward, np.cross([0.0, 0.0, 1.0], forward), [0.0, 0.0, 1.0]])
    return np.array(axes)


def test_the_lever_of_the_squeeze_is_the_fore_aft_offset(upkie):
    """The set-aside row's singular value is the contact points' fore-aft offset [m] (the tolerance's unit)."""
    for offset in (1e-1, 1e-2, 1e-3):
        q = offset_stance(upkie, offset)
        sigma = np.linalg.svd(upkie.core.set_aside_constraints(q, np.zeros(upkie.n_speeds))[0], compute_uv=False)
        points = upkie.contact_points(q)
        assert sigma[0] == pytest.approx(abs(points[0, 0] - points[1, 0]), rel=2e-2)


def test_turning_while_the_legs_part_near_coaxial_matches_pinocchio_without_the_squeeze(upkie):
    """Within the tolerance of the mirror-symmetric stance the squeeze row is not enforced: the
    dynamics are Pinocchio's KKT on the other rolling rows, and the ground forces are that
    solution's, the total lateral force shared equally (no squeeze)."""
    model, data = upkie.model, upkie.model.createData()
    u = turning_while_the_left_leg_moves(upkie)
    right_lateral = 3 + 1  # rows (forward, lateral, normal) per wheel
    for offset in (0.0, 1e-4, 1e-3):
        q = offset_stance(upkie, offset) if offset else upkie.reference_configuration
        v = upkie.velocity(q, u)
        G_w, gamma_w, _ = world_contact_terms(upkie, q, v)
        # rows in the contact frames, which turn: d/dt (R G_w v) = R (G_w vdot + gamma_w) + Rdot G_w v,
        # where G_w v, the material speed at the contact, is not zero along the row left out (a scrub)
        axes = contact_axes(model, data, q)
        h = 1e-6
        rate = (
            contact_axes(model, data, pin.integrate(model, q, h * v))
            - contact_axes(model, data, pin.integrate(model, q, -h * v))
        ) / (2 * h)
        rotation = scipy.linalg.block_diag(*axes)
        G_c, gamma_c = rotation @ G_w, rotation @ gamma_w + scipy.linalg.block_diag(*rate) @ G_w @ v
        keep = [r for r in range(len(G_c)) if r != right_lateral]
        vdot_ref = pin.forwardDynamics(model, data, q, v, np.zeros(model.nv), G_c[keep], gamma_c[keep], 0.0)
        udot = upkie.forward_dynamics(q, u, np.zeros(upkie.n_torques))
        assert np.abs(udot - vdot_ref[upkie.speed_velocity_indices]).max() < 1e-9 * np.abs(vdot_ref).max()
        forces = upkie.contact_forces(q, u, np.zeros(upkie.n_torques))
        reference = np.insert(data.lambda_c, right_lateral, 0.0).reshape(2, 3)  # the dropped row's is zero
        world, world_reference = world_forces(upkie, q, forces), np.einsum("kij,ki->kj", np.array(axes), reference)
        # the total to 1e-7 of the load (the axes' rate by differences; the squeeze pattern's small total)
        np.testing.assert_allclose(world.sum(axis=0), world_reference.sum(axis=0), atol=1e-7 * world[:, 2].sum())
        # per wheel the forward and normal loads, up to the squeeze pattern's own small parts along them
        for k, wheel_axes in enumerate(axes):
            np.testing.assert_allclose(
                wheel_axes[[0, 2]] @ world[k], wheel_axes[[0, 2]] @ world_reference[k], atol=1e-6 * world[:, 2].sum()
            )
        lateral = axes[0][1]
        assert lateral @ world[0] == pytest.approx(lateral @ world[1], abs=1e-9)  # equal shares: no squeeze
    # negative control: a model that holds the squeeze row down to round-off is not that solution
    holding = load_robot(UPKIE_URDF, WHEELS, stance=CROUCH, root="free_flyer")
    holding.core.rank_tolerance = 1e-9
    udot = holding.forward_dynamics(q, u, np.zeros(upkie.n_torques))
    assert np.abs(udot - vdot_ref[upkie.speed_velocity_indices]).max() > 1e-3 * np.abs(vdot_ref).max()


def test_contact_forces_off_the_tolerance_match_pinocchio_and_grow_as_the_offset_shrinks(upkie):
    """Beyond the tolerance the squeeze row holds: turning while the legs part, the lateral forces
    agree with Pinocchio's KKT multipliers and grow as the offset (the squeeze's lever) shrinks."""
    u = turning_while_the_left_leg_moves(upkie)
    model, data = upkie.model, upkie.model.createData()
    squeeze = []
    for offset in (1e-1, 1e-2):
        q = offset_stance(upkie, offset)
        u_ok = upkie.admissible_speeds(q, u)
        forces = upkie.contact_forces(q, u_ok, np.zeros(upkie.n_torques)).ravel()
        v = upkie.velocity(q, u_ok)
        G_w, gamma_w, _ = world_contact_terms(upkie, q, v)
        pin.forwardDynamics(model, data, q, v, np.zeros(model.nv), G_w, gamma_w, 0.0)
        reference = data.lambda_c
        for k in range(2):
            assert np.linalg.norm(forces[3 * k : 3 * k + 3]) == pytest.approx(
                np.linalg.norm(reference[3 * k : 3 * k + 3]), rel=1e-6
            )
        world = world_forces(upkie, q, forces.reshape(2, 3))
        squeeze.append(abs(world[0, 1] - world[1, 1]) / 2)
    assert squeeze[1] > 2 * squeeze[0]


def test_bad_arguments_raise_named_errors():
    with pytest.raises(InvalidInputError) as error:
        load_robot(UPKIE_URDF, WHEELS, root="floating")
    assert error.value.argument == "root"
    with pytest.raises(URDFError) as error:
        load_robot(UPKIE_URDF, ("left_wheel", "no_such_wheel"), root="free_flyer")
    assert error.value.value == "no_such_wheel"
    with pytest.raises(InvalidInputError) as error:
        load_robot(UPKIE_URDF, WHEELS, root="free_flyer", locked_joints=("left_wheel",))
    assert error.value.argument == "locked_joints"


def test_inverse_dynamics_inverts_forward_dynamics(upkie):
    rng = np.random.default_rng(8)
    q, u = random_state(upkie, rng)
    q = upkie.reference_configuration  # E = 0 there: no set-aside force to account for
    u = np.zeros(upkie.n_speeds)
    u[upkie.speed_names.index("x")] = 0.4
    tau = rng.uniform(-1, 1, upkie.n_torques)
    push = {"torso": np.array([3.0, 0.0, 0.0, 0.0, 0.5, 0.0])}
    udot = upkie.forward_dynamics(q, u, tau, push)
    result = upkie.inverse_dynamics(q, u, udot, push)
    assert np.allclose(result.torques, tau, atol=1e-9)
    assert np.abs(result.residual).max() < 1e-9
    # a wrench's generalized force is its power per unit speed
    J = upkie.frame_jacobian(q, "torso")
    assert np.allclose(upkie.wrench_forces(q, push), J.T @ push["torso"])


def test_load_robot_takes_the_root_kind_for_wheels_anywhere_in_the_tree():
    from krang_dyn import WheeledRobot, load_robot
    from krang_dyn.errors import InvalidInputError
    from tests.third_party import UPKIE_CROUCH, UPKIE_WHEELS, upkie_urdf

    robot = load_robot(upkie_urdf(), UPKIE_WHEELS, root="free_flyer", stance=UPKIE_CROUCH, name="my upkie")
    assert isinstance(robot, WheeledRobot) and robot.n_speeds == 7
    assert robot.evaluation == "rolling-contacts" and robot.name == "my upkie"
    with pytest.raises(InvalidInputError) as error:
        load_robot(upkie_urdf(), UPKIE_WHEELS, root="floating")
    assert error.value.argument == "root"
    with pytest.raises(InvalidInputError) as error:
        load_robot(upkie_urdf(), UPKIE_WHEELS, root="free_flyer", motor_mount_joint="left_hip")
    assert error.value.argument == "motor_mount_joint"
    with pytest.raises(InvalidInputError) as error:
        load_robot(upkie_urdf(), UPKIE_WHEELS, root="free_flyer", evaluation="quasi-velocity")
    assert error.value.argument == "evaluation"


def test_the_viewer_shows_upkie(tmp_path):
    """Upkie in the meshcat scene and the self-contained HTML export: every visual shape is
    posed where Pinocchio's forward kinematics puts it, on the robot's own meshes."""
    import pinocchio as pin
    from tests.third_party import load_upkie, upkie_urdf
    from krang_dyn.viz.html_export import export_html
    from krang_dyn.viz.scene import Scene

    robot = load_upkie()
    scene = Scene(robot, upkie_urdf())
    assert sum(shape is not None for shape in scene.shapes) >= 1
    q = robot.reference_configuration if hasattr(robot, "reference_configuration") else pin.neutral(robot.model)
    transforms = scene.frame(q)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    pin.updateGeometryPlacements(robot.model, data, scene.geometry_model, scene.geometry_data)
    for obj, placement, shape in zip(scene.geometry_model.geometryObjects, scene.geometry_data.oMg, scene.shapes):
        if shape is not None:
            drawn = transforms[scene._geometry_path(obj)] @ np.linalg.inv(shape.correction)
            np.testing.assert_allclose(drawn, placement.homogeneous, atol=1e-12)
    path = export_html(robot, upkie_urdf(), tmp_path / "upkie.html", None, q)
    assert path.stat().st_size > 10_000
