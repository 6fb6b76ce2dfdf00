"""The benchmarks' peers (``benchmarks/peers.py``): MuJoCo's Krang is ours, and so is the state read back.

MuJoCo is the ``bench`` extra, not part of the tests' set: without it these tests skip.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))

import peers  # noqa: E402

mujoco = pytest.importorskip("mujoco", reason="MuJoCo is the bench extra")


@pytest.fixture(scope="module")
def setup():
    return peers.setup()


def test_mujoco_model_has_our_mass_gravity_and_motors(setup):
    """Total mass, the joints' gravity torques and the motors' generalized forces at a pose."""
    robot, controller, q0 = setup
    peer = peers.MuJoCoPeer(robot, controller, q0)
    peer.reset()
    model, data = peer.model, peer.data
    assert sum(model.body_mass) == pytest.approx(pin.computeTotalMass(robot.model), rel=1e-12)
    gravity = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q0)
    tree = [robot.model.joints[j].idx_v for j in peer.joints]
    np.testing.assert_allclose(data.qfrc_bias[peer.dof], gravity[tree], atol=1e-9)
    tau = np.random.default_rng(0).uniform(-5, 5, robot.n_torques)
    data.ctrl[:] = tau
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.qfrc_actuator[peer.dof], (robot.full_input_matrix @ tau)[tree], atol=1e-12)
    # Negative control: a model with a wrong motor sign is told apart.
    assert np.abs(data.qfrc_actuator[peer.dof] + (robot.full_input_matrix @ tau)[tree]).max() > 1.0


def test_state_read_back(setup):
    """MuJoCo's state, set from our (q, u), reads back as (q, u)."""
    robot, controller, _ = setup
    rng = np.random.default_rng(1)
    q = robot.configuration({"x0": 0.3, "y0": -0.2, "psi": 0.7, "q_imu": 0.2, "q_w": 0.3, "q_1l": 0.5})
    peer = peers.MuJoCoPeer(robot, controller, q)
    peer.reset()
    u = rng.standard_normal(robot.n_speeds)
    v = robot.velocity(q, u)  # world-aligned rates of the chassis from ours
    data = peer.data
    pin_data = robot.model.createData()
    pin.forwardKinematics(robot.model, pin_data, q, v)
    mount = peer.mount
    placement = pin_data.oMi[mount]
    velocity = pin.getVelocity(robot.model, pin_data, mount, pin.LOCAL)
    data.qvel[:3] = placement.rotation @ velocity.linear
    data.qvel[3:6] = velocity.angular
    data.qvel[peer.dof] = v[[robot.model.joints[j].idx_v for j in peer.joints]]
    q_read, u_read = peer.state()
    np.testing.assert_allclose(q_read, q, atol=1e-12)
    np.testing.assert_allclose(u_read, u, atol=1e-12)
