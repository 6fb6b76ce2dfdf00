r"""
Your own robot
==============

Any URDF whose root link lies on the ground under the middle of a wheel axle
loads with :func:`krang_dyn.load_robot`: here a two-wheeled pendulum written
on the spot, a body of 10 kg whose centre of mass sits 0.4 m above the axle.
Its upright equilibrium is unstable; with the wheels free to roll back as the
body falls, the rate is that of a pendulum whose pitch inertia about the
axle :math:`I` is reduced by :math:`(M l)^2 / m_x`, with :math:`m_x` the mass
entry of the forward speed: :math:`\lambda = \sqrt{M g l / (I - (M l)^2 / m_x)}`.
"""

# %%
import math
import tempfile
from pathlib import Path

import numpy as np

import krang_dyn

RADIUS, TRACK = 0.1, 0.4  # [m]


def wheel(side: str, y: float) -> str:
    return f"""
  <link name="wheel_{side}">
    <inertial><origin xyz="0 0 0"/><mass value="1.0"/>
      <inertia ixx="0.003" iyy="0.005" izz="0.003" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin rpy="1.5708 0 0"/><geometry><cylinder radius="{RADIUS}" length="0.03"/></geometry></visual>
  </link>
  <joint name="wheel_{side}_joint" type="continuous">
    <parent link="base_footprint"/><child link="wheel_{side}"/>
    <origin xyz="0 {y} {RADIUS}"/><axis xyz="0 1 0"/>
  </joint>"""


urdf = f"""<?xml version="1.0"?>
<robot name="pendulum">
  <link name="base_footprint"/>
  {wheel("left", TRACK / 2)}
  {wheel("right", -TRACK / 2)}
  <link name="body">
    <inertial><origin xyz="0 0 0.4"/><mass value="10.0"/>
      <inertia ixx="0.5" iyy="0.5" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.4"/><geometry><box size="0.1 0.3 0.8"/></geometry></visual>
  </link>
  <joint name="pitch" type="continuous">
    <parent link="base_footprint"/><child link="body"/>
    <origin xyz="0 0 {RADIUS}"/><axis xyz="0 1 0"/>
  </joint>
</robot>
"""
path = Path(tempfile.mkdtemp()) / "pendulum.urdf"
path.write_text(urdf)

# ``motor_mount_joint``: the joint whose body carries the wheel motors, the pitch that balances.
robot = krang_dyn.load_robot(path, wheel_joints=("wheel_left_joint", "wheel_right_joint"), motor_mount_joint="pitch")
print("speeds:", robot.speed_names, " torques:", robot.torque_names)
print(f"R = {robot.wheel_radius} m, L = {robot.track_width} m")

# %%
# Upright, the body's centre of mass is over the axle; the linear model about
# it has one unstable mode.
eq = krang_dyn.find_equilibrium(robot, {})
rate = krang_dyn.wheel_state_model(robot, eq).eigenvalues()[0].real
A = robot.mass_matrix(eq.q)
print("A =", np.array2string(A, precision=3))
M, l, g = 10.0, 0.4, 9.81
pitch_inertia, forward_mass = A[2, 2], A[0, 0]  # I about the axle; M + wheel masses + wheel spin / R^2
closed_form = math.sqrt(M * g * l / (pitch_inertia - (M * l) ** 2 / forward_mass))
print(f"equilibrium pitch {eq.pitch:.3g} rad; unstable rate {rate:.4f} 1/s, closed form {closed_form:.4f} 1/s")
print(f"(a pendulum on a fixed pivot: {math.sqrt(M * g * l / pitch_inertia):.4f} 1/s)")

# %%
# Let go from 0.01 rad off the balance pitch, the motors off: the body falls and the
# wheels roll back under it. The simulated pitch follows the linear model's
# :math:`\delta(t) = \delta_0 \cosh(\lambda t)` (from rest, the one unstable and one
# stable mode in equal shares) while the angle is small, then leaves it.
import matplotlib.pyplot as plt

start = robot.configuration({"pitch": eq.pitch + 0.01})
fall = krang_dyn.simulate(robot, start, duration=1.0, dt=1e-3, progress=False)
pitch = fall.coordinate("pitch") - eq.pitch
print(fall.explain())

fig, ax = plt.subplots(figsize=(6, 3.5))
ax.semilogy(fall.t, np.abs(pitch), label="simulated (nonlinear)")
ax.semilogy(fall.t, 0.01 * np.cosh(rate * fall.t), "--", label=r"$\delta_0 \cosh(\lambda t)$, linear model")
ax.set_xlabel("t [s]")
ax.set_ylabel("|pitch - equilibrium| [rad]")
ax.set_title("the pendulum let go, motors off")
ax.legend()
fig.tight_layout()
