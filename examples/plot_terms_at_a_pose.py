r"""
The terms at a pose
===================

Load Krang, put it in a named pose, and evaluate the terms of the report's
eq. (61), :math:`A(q)\,\dot u + C(q,u)\,u + Q(q) = B\,\tau + J_L^T f_L + J_R^T f_R`,
at one state.  The speeds :math:`u` are the report's nineteen; the
configuration :math:`q` is Pinocchio's.
"""

# %%
import matplotlib.pyplot as plt
import numpy as np

import krang

robot = krang.load()
q = robot.configuration({**krang.POSES["home"], "q_imu": 0.05})
u = np.zeros(robot.n_speeds)
u[robot.speed_names.index("x")] = 0.3  # rolling forward at 0.3 m/s ...
u[robot.speed_names.index("psi")] = 0.5  # ... while turning at 0.5 rad/s

A = robot.mass_matrix(q)  # (19, 19), symmetric positive definite
Q = robot.gravity(q)  # (19,)
h = robot.nonlinear_effects(q, u)  # C(q, u) u + Q(q)
B = robot.input_matrix(q)  # (19, 18)
J_left = robot.ee_jacobian(q, "left")  # (6, 19): linear rows, then angular; world axes

print("speeds:", ", ".join(robot.speed_names))
print("A symmetric:", np.allclose(A, A.T), " smallest eigenvalue:", f"{np.linalg.eigvalsh(A).min():.3g}")
print("largest entry of C u:", f"{np.abs(h - Q).max():.3g}", "at speed", robot.speed_names[np.abs(h - Q).argmax()])
print("B shape:", B.shape, " J_L shape:", J_left.shape)

# %%
# The mass matrix couples the rolling base (the first two speeds, ``x`` and
# ``psi``) with the pitch and the arms; its logarithm shows the pattern.
fig, ax = plt.subplots(figsize=(5.5, 4.5))
image = ax.imshow(np.log10(np.abs(A) + 1e-6), cmap="viridis")
ax.set_xticks(range(robot.n_speeds), robot.speed_names, rotation=90, fontsize=7)
ax.set_yticks(range(robot.n_speeds), robot.speed_names, fontsize=7)
ax.set_title("log10 |A(q)| at the home pose")
fig.colorbar(image)
fig.tight_layout()
