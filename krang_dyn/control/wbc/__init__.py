r"""Whole-body control: one quadratic program per tick for the accelerations and the torques.

Each call ``controller(t, q, u)`` of :class:`WholeBodyController` refreshes one
:class:`~krang_dyn.control.wbc.state.TickState` (the robot's terms at ``(q, u)``), asks its
tasks and constraints for their rows and solves, with proxsuite's ProxQP (dense, warm
started from the previous tick: :class:`~krang_dyn.control.wbc.qp.WholeBodyQP`),

.. math::

    \min_{\dot u} \sum_k \sum_i w_{k,i} \| J_{k,i} \dot u - r_{k,i} \|^2

subject to

* the reduced dynamics, every row including the unactuated pitch row:
  ``A(q) udot + C(q, u) u + Q(q) = B(q) tau + sum_k J_k^T w_k`` (``w_k``: the
  wrenches the controller expects on the robot: measured by its sensors, or,
  without a sensor, the reactions of the forces it commands); the torques are
  ``tau = T udot + t0`` and only the rows no motor drives stay an equality, with the
  rolling rows a speed map ``S(q)`` sets aside (Upkie; :mod:`~krang_dyn.control.wbc.state`);
* :class:`~krang_dyn.control.wbc.constraints.TorqueLimits`, ``|tau| <= torque_limits``;
* :class:`~krang_dyn.control.wbc.constraints.JointLimits`: joint position and velocity
  limits as acceleration bounds over a look-ahead ``limit_horizon``, with a braking margin;
* the wheel contacts, with the model's ground forces (``robot.core.contact_force_map``, any
  number of wheels) as an affine function of ``(udot, tau)`` and the contact conditions of
  :mod:`krang_dyn.analysis.ground_reactions`:
  :class:`~krang_dyn.control.wbc.constraints.NoLiftOff` (each normal force
  ``>= normal_margin``) and :class:`~krang_dyn.control.wbc.constraints.Friction` (the
  pyramid inscribed in the cone of ``mu``).

Tasks (:mod:`krang_dyn.control.wbc.tasks`), weights about 100 apart so that a lower one only
uses what the higher ones leave:

1. :class:`~krang_dyn.control.wbc.tasks.CenterOfMassTask`, balance: the wheel torques'
   forward combination follows a discrete-time LQR (:func:`krang_dyn.control.lqr.discrete_lqr`:
   zero-order hold at ``period``) of the wheel-state model at the posture's equilibrium, read
   on the law's own measures: the centre of mass's *lean* about the axle for the pitch, the
   axle's distance and speed; the target lean and a feed-forward wheel torque balance the
   expected external wrenches;
2. :class:`~krang_dyn.control.wbc.tasks.DriveTask`, heading and forward motion: the torques'
   heading combination from the same LQR; the forward target (position and speed along the
   heading) is part of the balance error, moved by :meth:`WholeBodyController.drive`;
3. :class:`~krang_dyn.control.wbc.tasks.FrameTask`, end effectors: position (``reach``,
   minimum-jerk path, PD about it) and orientation (held at its value when the task began);
   ``push`` leaves the position along the force to a
   :class:`~krang_dyn.control.wbc.tasks.WrenchTask` (PI on the force error, damping on the
   speed along it); :class:`~krang_dyn.control.wbc.tasks.HeightTask`, the root link's height
   above the ground (``base_height``, wheel-legged robots), on the same minimum-jerk path;
4. :class:`~krang_dyn.control.wbc.tasks.PostureTask`: PD of every actuated joint to ``posture``;

and a small :class:`~krang_dyn.control.wbc.tasks.RegularizationTask` on ``(udot, tau)``.

A robot with a rigid chassis (casters, ``motor_mount_joint=None``: TIAGo, Stretch) has no
pitch to balance: there is no unactuated row nor centre-of-mass task, and the drive task
becomes PD laws on the base accelerations towards the drive reference.

A QP without a solution raises :class:`~krang_dyn.errors.InfeasibleControlError`
(no fallback: a torque that the ground cannot give is never returned).
"""
