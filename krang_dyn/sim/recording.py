"""What a run keeps of each sample, and the result it becomes.

Per sample the recorder pays for the ground forces
(``robot.core.contact_forces``: on a two-wheeled base one RNEA pass, on the
general path the least-norm contact forces) and one forward-kinematics pass of
``(q, v = S u)`` on the full model, which gives Pinocchio's kinetic energy, the
centre of mass and the heights of the robot's extremities; ``udot``, ``v`` and
the wrenches come from the integrator's first stage at the same ``(t, q, u)``.
Whatever is a function of the stored series alone (coordinates, potential
energy, friction ratios) is computed once at the end, vectorised over the
samples.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from krang_dyn.analysis.ground_reactions import friction_ratio
from krang_dyn.model.robot import WheeledRobot
from krang_dyn.sim.events import Event, wheel_labels
from krang_dyn.sim.integrators import Stage
from krang_dyn.sim.result import SimulationResult


class Recorder:
    """Preallocated series for up to ``capacity`` samples.

    After :meth:`record`, ``sample_forces`` (one ``[forward, lateral, normal]`` list per wheel
    [N]), ``sample_pitch`` [rad] (0 for a robot without a pitch) and ``sample_lowest`` [m] (inf
    for a robot without extremities) hold, as floats, the sample's values that the event
    watches test.
    """

    def __init__(self, robot: WheeledRobot, capacity: int) -> None:
        self.robot = robot
        self.model = robot.model
        self.core = robot.core
        self.data = robot.core.data  # this thread's: the ground forces just ran in it, so it is in cache
        self.labels = wheel_labels(robot)
        self.capacity = capacity
        n, wheels = capacity, robot.n_wheels
        self.q = np.empty((n, robot.model.nq))
        self.u = np.empty((n, robot.n_speeds))
        self.tau = np.empty((n, robot.n_torques))
        self.t = np.empty(n)
        self.kinetic = np.empty(n)
        self.work = np.empty((n, 2))
        self.com = np.empty((n, 3))
        self.ground = np.empty((n, wheels, 3))  # (forward, lateral, normal) per wheel [N], as contact_forces
        self.drift = np.zeros(n)
        self.external_force = np.zeros((n, 3))  # written only where a wrench acts
        self.environment: dict[str, np.ndarray] = {}
        self.count = 0
        self.sample_forces = [[0.0, 0.0, 0.0] for _ in range(wheels)]
        self.sample_pitch, self.sample_lowest = 0.0, math.inf
        # The pitch: a joint's coordinate (its index in q, a (cos, sin) pair?), or a root coordinate.
        self._pitch_index, self._pitch_pair, self._pitch_root = _pitch_source(robot)
        self._tips = list(robot.extremity_frame_ids)
        self.mass = pin.computeTotalMass(robot.model)

    def record(
        self,
        t: float,
        q: np.ndarray,
        u: np.ndarray,
        tau: np.ndarray,
        stage: Stage,
        work_actuators: float,
        work_external: float,
        drift: float,
    ) -> None:
        """Store the sample ``(t, q, u)``; ``stage`` is the right-hand side there.

        ``drift``: the contact height removed after the step that ended here [m].
        """
        i = self.count
        model, data = self.model, self.data
        forces = self.core.contact_forces(q, u, stage.udot, tau, stage.wrenches)
        self.com[i] = pin.centerOfMass(model, data, q, stage.velocity, False)  # also placements, body velocities
        self.t[i] = t
        self.q[i], self.u[i], self.tau[i] = q, u, tau
        self.kinetic[i] = pin.computeKineticEnergy(model, data)
        self.work[i] = work_actuators, work_external
        self.ground[i] = forces
        self.drift[i] = drift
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
        self.sample_forces = forces.tolist()
        k = self._pitch_index
        if k is not None:
            self.sample_pitch = math.atan2(q[k + 1], q[k]) if self._pitch_pair else float(q[k])
        elif self._pitch_root is not None:
            self.sample_pitch = self._pitch_root(q)
        if self._tips:
            self.sample_lowest = min(
                [pin.updateFramePlacement(model, data, frame_id).translation[2] for frame_id in self._tips]
            )  # a list: cheaper than a generator here

    def result(self, events: list[Event], duration: float, wall_time: float, method: str) -> SimulationResult:
        """The recorded samples as a :class:`SimulationResult`."""
        n, robot = self.count, self.robot
        q = self.q[:n].copy()
        ground = self.ground[:n]
        longitudinal, lateral, normal = (ground[:, :, k].copy() for k in range(3))
        com = self.com[:n].copy()
        return SimulationResult(
            t=self.t[:n].copy(),
            q=q,
            coordinates=robot.coordinate_series(q),
            u=self.u[:n].copy(),
            tau=self.tau[:n].copy(),
            kinetic=self.kinetic[:n].copy(),
            potential=-self.mass * (com @ self.model.gravity.linear),  # uniform gravity: V = -m g . c
            work_actuators=self.work[:n, 0].copy(),
            work_external=self.work[:n, 1].copy(),
            com=com,
            normal=normal,
            longitudinal=longitudinal,
            lateral=lateral,
            friction_ratio=friction_ratio(normal, np.hypot(longitudinal, lateral)),
            contact_drift=self.drift[:n].copy(),
            external_force=self.external_force[:n].copy(),
            coordinate_names=robot.coordinate_names,
            speed_names=robot.speed_names,
            torque_names=robot.torque_names,
            wheel_names=self.labels,
            events=events,
            environment_wrenches={frame: w[:n].copy() for frame, w in self.environment.items()},
            duration=duration,
            wall_time=wall_time,
            method=method,
        )


def _pitch_source(robot: WheeledRobot) -> tuple[int | None, bool, Callable[[np.ndarray], float] | None]:
    """Where ``robot.pitch_coordinate`` is read from ``q``.

    ``(index in q, a (cos, sin) pair?, None)`` for a joint's coordinate, ``(None, False, q -> pitch)``
    for a root coordinate (a free flyer's pitch), ``(None, False, None)`` for a robot without one.
    """
    name = robot.pitch_coordinate
    if name is None:
        return None, False, None
    joint_id = robot.joint_coordinate_ids.get(name)
    if joint_id is None:
        value = robot.base.coordinates.value
        return None, False, lambda q: value(q, name)
    joint = robot.model.joints[joint_id]
    return joint.idx_q, joint.nq == 2, None
