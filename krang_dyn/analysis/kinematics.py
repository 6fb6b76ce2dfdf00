"""Kinematics in the speeds ``u``: frame placements, velocities, ``Jdot u``, centre of mass.

Stable import path; the code lives in :mod:`krang_dyn.model.kinematics`, one layer
down, because :class:`~krang_dyn.model.robot.WheeledRobot`'s methods of the same
names call it.
"""

from krang_dyn.model.kinematics import (
                                        center_of_mass,
                                        com_jacobian,
                                        frame_acceleration_drift,
                                        frame_id,
                                        frame_placement,
                                        frame_velocity,
)

__all__ = ["center_of_mass", "com_jacobian", "frame_acceleration_drift", "frame_id", "frame_placement",
           "frame_velocity"]
