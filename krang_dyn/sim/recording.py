"""What a run keeps of each sample, and the result it becomes.

Per sample the recorder pays for one RNEA pass and one position pass on the
full model (:class:`~krang_dyn.analysis.ground_reactions.ContactForces`), which give
the ground forces, Pinocchio's kinetic energy, the centre of mass and the
heights of the robot's extremities; ``udot`` and the wrenches come from the integrator's first
stage at the same ``(t, q, u)``.  Whatever is a function of the stored series
alone (coordinates, potential energy, lateral split, friction ratios) is
computed once at the end, vectorised over the samples.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from krang_dyn.analysis.ground_reactions import ContactForces, friction_ratio, lateral_split
from krang_dyn.model.robot import WheeledRobot
from krang_dyn.sim.events import Event
from krang_dyn.sim.integrators import Stage
from krang_dyn.sim.result import SimulationResult


class Recorder:
    """Preallocated series for up to ``capacity`` samples.

    After :meth:`record`, ``sample_normal`` and ``sample_tangential`` ((left, right) [N]),
    ``sample_pitch`` [rad] and ``sample_lowest`` [m] hold, as floats, the sample's values
    that the event watches test.
    """

    def __init__(self, robot: WheeledRobot, capacity: int) -> None:
        self.robot = robot
        self.model = robot.model
        self.forces = ContactForces(robot)
        self.capacity = capacity
        n = capacity
        self.q = np.empty((n, robot.model.nq))
        self.u = np.empty((n, robot.n_speeds))
        self.tau = np.empty((n, robot.n_torques))
        self.t = np.empty(n)
        self.kinetic = np.empty(n)
        self.work = np.empty((n, 2))
        self.com = np.empty((n, 3))
        self.ground = np.empty((n, 5))  # (N_L, N_R, F_L, F_R, lateral total) [N], as ContactForces gives them
        self.external_force = np.zeros((n, 3))  # written only where a wrench acts
        self.environment: dict[str, np.ndarray] = {}
        self.count = 0
        if robot.unactuated_speed is None:  # a rigid chassis has no pitch of its own
            self._pitch_index, self._pitch_pair = None, False
        else:
            mount = robot.model.joints[robot.tree_joint_ids[robot.unactuated_speed - 2]]
            self._pitch_index, self._pitch_pair = mount.idx_q, mount.nq == 2
        model = robot.model
        self.mass = pin.computeTotalMass(model)
        # The extremities: the end-effector frames, and the frames of the leaf joints that carry none.
        # (model.frames and model.parents are read once: each read converts the whole list.)
        self._tips = [model.getFrameId(frame) for frame in robot.end_effector_frames.values()]
        frames = model.frames
        carried = {frames[f].parentJoint for f in self._tips}
        parents = set(model.parents)
        self._tips += [model.getFrameId(model.names[j]) for j in robot.tree_joint_ids
                       if j not in parents and j not in carried]

    def record(self, t: float, q: np.ndarray, u: np.ndarray, tau: np.ndarray, stage: Stage,
               work_actuators: float, work_external: float) -> None:
        """Store the sample ``(t, q, u)``; ``stage`` is the right-hand side there."""
        i = self.count
        ground = self.forces(q, u, stage.udot, stage.wrenches)
        data = self.forces.data
        self.t[i] = t
        self.q[i], self.u[i], self.tau[i] = q, u, tau
        self.kinetic[i] = pin.computeKineticEnergy(self.model, data)
        self.work[i] = work_actuators, work_external
        self.com[i] = self.forces.com
        self.ground[i] = ground
        if stage.wrenches:
            force = np.zeros(3)
            for _, w in stage.wrenches:
                force += w[:3]
            self.external_force[i] = force
        for frame, w in stage.environment.items():
            if frame not in self.environment:
                self.environment[frame] = np.zeros((self.capacity, 6))
            self.environment[frame][i] = w
        self.count = i + 1
        # What the event watches test, on the floats (cheaper than numpy scalars).
        n_left, n_right, along_left, along_right, lateral_total = ground
        load = n_left + n_right
        share = n_left / load if load > 0 else 0.5  # lateral_split, on two floats
        self.sample_normal = (n_left, n_right)
        self.sample_tangential = (math.hypot(along_left, lateral_total * share),
                                  math.hypot(along_right, lateral_total * (1.0 - share)))
        k = self._pitch_index
        self.sample_pitch = 0.0 if k is None else math.atan2(q[k + 1], q[k]) if self._pitch_pair else float(q[k])
        self.sample_lowest = min([pin.updateFramePlacement(self.model, data, frame_id).translation[2]
                                  for frame_id in self._tips])  # a list: cheaper than a generator here

    def result(self, events: list[Event], duration: float, wall_time: float, method: str) -> SimulationResult:
        """The recorded samples as a :class:`SimulationResult`."""
        n, robot = self.count, self.robot
        q = self.q[:n].copy()
        normal, longitudinal = self.ground[:n, :2].copy(), self.ground[:n, 2:4].copy()
        lateral = lateral_split(normal, self.ground[:n, 4])
        com = self.com[:n].copy()
        return SimulationResult(
            t=self.t[:n].copy(), q=q, coordinates=coordinate_series(robot, q), u=self.u[:n].copy(),
            tau=self.tau[:n].copy(), kinetic=self.kinetic[:n].copy(),
            potential=-self.mass * (com @ self.model.gravity.linear),  # uniform gravity: V = -m g . c
            work_actuators=self.work[:n, 0].copy(), work_external=self.work[:n, 1].copy(), com=com,
            normal=normal, longitudinal=longitudinal, lateral=lateral,
            friction_ratio=friction_ratio(normal, np.hypot(longitudinal, lateral)),
            external_force=self.external_force[:n].copy(), coordinate_names=robot.coordinate_names,
            speed_names=robot.speed_names, torque_names=robot.torque_names, events=events,
            environment_wrenches={frame: w[:n].copy() for frame, w in self.environment.items()},
            duration=duration, wall_time=wall_time, method=method)


def coordinate_series(robot: WheeledRobot, q: np.ndarray) -> np.ndarray:
    """Named coordinates of configurations ``q``, every angle unwrapped in time.

    ``q`` has shape ``(N, model.nq)``; the result shape ``(N, n_coordinates)``, columns
    ``robot.coordinate_names``.
    """
    idx_qs, nqs = list(robot.model.idx_qs), list(robot.model.nqs)  # read once: each read converts them all
    columns = [q[:, 0], q[:, 1], np.arctan2(q[:, 3], q[:, 2])]
    for joint_id in (*robot.wheel_joint_ids, *robot.tree_joint_ids):
        k = idx_qs[joint_id]
        columns.append(np.arctan2(q[:, k + 1], q[:, k]) if nqs[joint_id] == 2 else q[:, k])
    coordinates = np.column_stack(columns)
    # Positions x0, y0 are not angles; every other coordinate is.
    coordinates[:, 2:] = np.unwrap(coordinates[:, 2:], axis=0)
    return coordinates
