"""What a run keeps of each sample, and the result it becomes.

Samples are kept as the run steps and computed in blocks (:data:`BLOCK`).  Per sample the
recorder pays for the ground forces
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
from krang_dyn.sim.events import Event, Watches, wheel_labels
from krang_dyn.sim.integrators import Stage
from krang_dyn.sim.result import SimulationResult

BLOCK = 32
"""Samples a :class:`Recorder` holds before it computes their ground forces and tests them: a run
stepped at most this many samples past the one that ends it, and pays per block what the per-sample
work would cost in NumPy calls."""


class Recorder:
    """Preallocated series for up to ``capacity`` samples, filled and watched in blocks.

    :meth:`push` keeps a sample's state and first stage; every :data:`BLOCK` samples (and at
    :meth:`flush`) the recorder computes their ground forces, energies, centres of mass and
    extremity heights, stores them, and has ``watches`` test them
    (:meth:`~krang_dyn.sim.events.Watches.block`); a sample whose event ends the run is the last
    one kept.  The events go to :attr:`events`.
    """

    def __init__(self, robot: WheeledRobot, capacity: int, watches: Watches | None = None) -> None:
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
        self.count = 0  # samples stored (flushed)
        self.events: list[Event] = []
        self.stopped = False  # an event ended the run
        self.watches = watches
        self._pending: list[tuple] = []
        # The pitch: a joint's coordinate (its index in q, a (cos, sin) pair?), or a root coordinate.
        self._pitch_index, self._pitch_pair, self._pitch_root = _pitch_source(robot)
        self._tips = list(robot.extremity_frame_ids)
        self.mass = pin.computeTotalMass(robot.model)

    def pitch(self, q: np.ndarray) -> float:
        """The pitch [rad] of configuration ``q`` as the fall watch tests it (0 for a robot without one)."""
        k = self._pitch_index
        if k is not None:
            return math.atan2(q[k + 1], q[k]) if self._pitch_pair else float(q[k])
        if self._pitch_root is not None:
            return self._pitch_root(q)
        return 0.0

    def push(
        self,
        t: float,
        q: np.ndarray,
        u: np.ndarray,
        tau: np.ndarray,
        stage: Stage,
        work_actuators: float,
        work_external: float,
        drift: float,
    ) -> bool:
        """Keep the sample ``(t, q, u)`` (arrays nobody writes afterwards); ``stage`` is the right-hand side there.

        ``drift``: the contact height removed after the step that ended here [m].

        Returns:
            True if the block this sample completed holds an event that ends the run (:meth:`flush`).
        """
        pending = self._pending
        pending.append((t, q, u, tau, stage, work_actuators, work_external, drift))
        return len(pending) >= BLOCK and self.flush()

    def flush(self) -> bool:
        """Compute, store and test the samples pushed since the last flush.

        Returns:
            True if an event ends the run at one of them (that sample is then the last one kept,
            :attr:`stopped` is set) or did before.
        """
        pending, self._pending = self._pending, []
        if self.stopped or not pending:
            return self.stopped
        model, data, core = self.model, self.data, self.core
        contact_forces, center_of_mass, kinetic_energy = core.contact_forces, pin.centerOfMass, pin.computeKineticEnergy
        frame_placement, tips = pin.updateFramePlacement, self._tips
        forces, coms, energies, lowest = [], [], [], []
        i = self.count
        for k, (_, q, u, tau, stage, *_rest) in enumerate(pending):
            forces.append(contact_forces(q, u, stage.udot, tau, stage.wrenches))
            coms.append(center_of_mass(model, data, q, stage.velocity, False))  # also placements, body velocities
            energies.append(kinetic_energy(model, data))
            # a list: cheaper than a generator here
            lowest.append(min([frame_placement(model, data, f).translation[2] for f in tips]) if tips else math.inf)
            if stage.wrenches:
                force = np.zeros(3)
                for _, w in stage.wrenches:
                    force += w[:3]
                self.external_force[i + k] = force
            for frame, w in stage.environment.items():
                if frame not in self.environment:
                    self.environment[frame] = np.zeros((self.capacity, 6))
                self.environment[frame][i + k] = w
        times, q_rows, u_rows, tau_rows, _, work, external, drift = zip(*pending, strict=True)
        block = slice(i, i + len(pending))
        self.t[block] = times
        self.q[block], self.u[block], self.tau[block] = q_rows, u_rows, tau_rows
        self.kinetic[block] = energies
        self.work[block, 0], self.work[block, 1] = work, external
        self.com[block] = coms
        self.ground[block] = forces
        self.drift[block] = drift
        kept = len(pending)
        if self.watches is not None:
            q_block, ground = self.q[block], self.ground[block]
            stop = self.watches.block(list(times), q_block, ground, self._pitch_block(q_block), lowest, self.events)
            if stop is not None:
                kept, self.stopped = stop + 1, True
        self.count = i + kept
        return self.stopped

    def _pitch_block(self, q: np.ndarray) -> np.ndarray:
        """The pitch of configurations ``q`` ``(B, nq)`` [rad], vectorised (to the last bit: see ``Watches``)."""
        k = self._pitch_index
        if k is not None:
            return np.arctan2(q[:, k + 1], q[:, k]) if self._pitch_pair else q[:, k]
        if self._pitch_root is not None:
            return np.array([self._pitch_root(row) for row in q])
        return np.zeros(len(q))

    def result(self, events: list[Event], duration: float, wall_time: float, method: str) -> SimulationResult:
        """Every sample pushed (:meth:`flush` first) as a :class:`SimulationResult` with ``events``."""
        self.flush()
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
