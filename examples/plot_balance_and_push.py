r"""
Balance and a push
==================

The balance controller (LQR on the wheel states, the joints held by PD and
gravity compensation) keeps Krang upright at its home pose while a 50 N push
on the torso lasts 0.2 s; the simulator integrates the reduced equations with
RK4 and records the pitch.
"""

# %%
import matplotlib.pyplot as plt
import numpy as np

import krang
from krang_dyn import BalanceController, simulate

robot = krang.load()
controller = BalanceController(robot, krang.POSES["home"])
pitch = robot.speed_names[robot.unactuated_speed]


def push(t: float) -> np.ndarray:
    """World-aligned wrench on the torso frame: force [N], torque [N m]."""
    return np.array([50.0, 0, 0, 0, 0, 0]) if 0.5 <= t < 0.7 else np.zeros(6)


result = simulate(
    robot,
    controller.equilibrium.q,
    duration=3.0,
    dt=1e-3,
    controller=controller,
    control_period=2e-3,
    wrenches={"torso": push},
    progress=False,
)
print(f"equilibrium {pitch} = {controller.equilibrium.pitch:.4f} rad")
print(
    f"largest excursion {np.abs(result.coordinate(pitch) - controller.equilibrium.pitch).max():.4f} rad; "
    f"moved {result.coordinate('x0')[-1]:.3f} m"
)

# %%
fig, ax = plt.subplots(2, 1, figsize=(6, 4.5), sharex=True)
ax[0].plot(result.t, result.coordinate(pitch))
ax[0].axhline(controller.equilibrium.pitch, ls="--", color="gray")
ax[0].axvspan(0.5, 0.7, color="orange", alpha=0.3, label="push")
ax[0].set_ylabel(f"{pitch} [rad]")
ax[0].legend()
ax[1].plot(result.t, result.coordinate("x0"))
ax[1].set_ylabel("x0 [m]")
ax[1].set_xlabel("t [s]")
fig.tight_layout()
