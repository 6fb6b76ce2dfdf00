r"""
Plan a drive, then replay it on the plant
=========================================

Crocoddyl's FDDP plans Krang's motion over a horizon on the exact rolling
dynamics (:mod:`krang_dyn.ocp`): from rest at the home pose's equilibrium, the
base drives 20 cm forward and stops, balanced.  The plan's feedforward torques
and Riccati gains are then replayed on the simulated plant (RK4 at 1 ms), and
the plant's motion is drawn against the plan's knots.  A short horizon in 50 ms
knots keeps the example to seconds; ``krang-dyn plan --scenario drive`` plans
the full 2 m drive.
"""

# %%
import matplotlib.pyplot as plt
import numpy as np

import krang
from krang_dyn import find_equilibrium, ocp

robot = krang.load()
q0 = find_equilibrium(robot, krang.POSES["home"]).q
problem = ocp.Problem(robot, q0, horizon=2.0, dt=0.05)  # 40 knots, RK4
problem.drive_to(x=0.2, y=0.0, heading=0.0)  # the base's final pose, world frame
plan = problem.solve(max_iterations=100)
result = plan.replay(dt=1e-3)  # feedforward + Riccati feedback, on the plant
print(f"solved: {plan.converged} in {plan.iterations} iterations; replay without events: {result.ok}")
print(f"on the plant the base ends {result.coordinate('x0')[-1]:.4f} m forward (goal 0.2 m)")

# %%
# The plan's knots (markers) against the plant's samples (lines); the torques
# the plan holds over each knot interval against those the plant got, with the
# feedback added.
pitch = robot.pitch_coordinate
planned = robot.coordinate_series(plan.q)
wheel = robot.torque_names.index("tau_l")  # the left wheel
fig, ax = plt.subplots(3, 1, figsize=(6, 6.5), sharex=True)
for a, name, unit in ((ax[0], "x0", "m"), (ax[1], pitch, "rad")):
    a.plot(result.t, result.coordinate(name), label="simulated")
    a.plot(plan.t, planned[:, robot.coordinate_names.index(name)], "o", ms=3, label="planned")
    a.set_ylabel(f"{name} [{unit}]")
    a.legend()
ax[2].plot(result.t, result.tau[:, wheel], label="applied")
ax[2].step(plan.t, np.append(plan.tau[:, wheel], plan.tau[-1, wheel]), where="post", label="planned")
ax[2].set_ylabel(f"{robot.torque_names[wheel]} [N m]")
ax[2].set_xlabel("t [s]")
ax[2].legend()
fig.tight_layout()
