"""Rolling-contact constraints written out independently of krang_dyn.model.rolling_contacts.

World-axis rows from each wheel's rim frame (a frame whose z axis is the axle and
whose origin is the rim centre), for checking the model against Pinocchio's
own constrained dynamics (``pin.forwardDynamics``).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

WHEELS = ("left_wheel", "right_wheel")
TIRES = {"left_wheel": "left_wheel_tire", "right_wheel": "right_wheel_tire"}  # Upkie's rim frames
TIRE_RADIUS = 0.05  # the tire's collision cylinder in upkie.urdf


def world_contact_terms(robot, q, v, rims=None):
    """(G_w, gamma_w, points): rolling constraints in world axes from the tire frames.

    ``rims``: wheel joint -> (frame, radius); the rim is the frame's circle about its
    z axis (default: Upkie's tire frames, radius 0.05).  The
    lowest point is ``c + r a x (a x n) / |a x n|``; the constraint is the world
    velocity of the tire's material point there, and its drift the classical
    acceleration of that material point plus ``w x (pdot - v_P)`` (the contact
    point slides along the rim), with ``pdot`` by finite differences of the geometry.
    """
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    rims = rims or {wheel: (TIRES[wheel], TIRE_RADIUS) for wheel in WHEELS}
    rows, drift, points = [], [], []
    for frame_name, radius in rims.values():
        frame = model.getFrameId(frame_name)
        placement = data.oMf[frame]
        c, a = placement.translation, placement.rotation[:, 2]
        p = lowest_point(c, a, radius)
        J = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        r = p - c
        J_p = J[:3] + np.cross(J[3:].T, r).T  # v + w x r, column by column
        spatial = pin.getFrameAcceleration(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        twist = pin.getFrameVelocity(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        w = twist.angular
        v_P = twist.linear + np.cross(w, r)
        a_P = spatial.linear + np.cross(spatial.angular, r) + np.cross(w, v_P)
        p_dot = point_rate(robot, q, v, frame_name, radius)
        rows.append(J_p)
        drift.append(a_P + np.cross(w, p_dot - v_P))
        points.append(p)
    return np.vstack(rows), np.concatenate(drift), np.array(points)


def lowest_point(c, a, radius=TIRE_RADIUS):
    n = np.array([0.0, 0.0, 1.0])
    axn = np.cross(a, n)
    return c + radius * np.cross(a, axn) / np.linalg.norm(axn)


def point_rate(robot, q, v, frame_name, radius=TIRE_RADIUS, h=1e-3):
    """d/dt of the lowest rim point along q(t) = q (+) v t, sixth-order central differences."""
    model = robot.model
    data = model.createData()

    def point(t):
        pin.framesForwardKinematics(model, data, pin.integrate(model, q, v * t))
        placement = data.oMf[model.getFrameId(frame_name)]
        return lowest_point(placement.translation, placement.rotation[:, 2], radius)

    weights = {1: 3 / 4, 2: -3 / 20, 3: 1 / 60}
    return sum(wk * (point(k * h) - point(-k * h)) for k, wk in weights.items()) / h
