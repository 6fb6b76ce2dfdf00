r"""
Identify a payload
==================

Krang picks up 1 kg that its model does not know of, held 5 cm from the left
hand. Its joints then follow an excitation trajectory (a Fourier series per
joint, chosen for a well-conditioned regressor) while the balance controller,
designed on the nominal model, holds the pitch. From the log alone (times,
coordinates, speeds, motor torques) :func:`krang_dyn.identification.identify`
estimates the base parameters :math:`\beta` of

.. math:: A(q)\,\dot u + C(q, u)\,u + Q(q) = Y(q, u, \dot u)\,\pi = Y_b\,\beta = B\,\tau ,

the combinations of the bodies' inertial parameters :math:`\pi` that wheel and
joint torques can tell apart, then the nearest physically consistent bodies.
On a second run it has not seen, its torques are compared with the motors'
and with what the nominal model would need. The log here is noise-free; with
encoder, pitch and torque noise see :doc:`/identification`.
"""

# %%
import matplotlib.pyplot as plt
import numpy as np

import krang
from krang_dyn import identification, simulate

robot = krang.load()  # the nominal model: what the estimator is told
plant = robot.with_payload("left", 1.0, np.array([0.0, 0.0, 0.05]))  # what moves
base = identification.base_parameters(robot)
print(f"{base.rank} base parameters of {base.K.shape[1]} inertial parameters")

runs = []
for seed in (0, 1):  # one run to identify from, one held out
    trajectory = identification.excitation_trajectory(
        robot, krang.POSES["home"], base=base, harmonics=3, amplitude=0.4, max_speed=1.5, period=6.0, seed=seed
    )
    controller = identification.ExcitationController(robot, trajectory, turn=0.3)
    run = simulate(plant, controller.equilibrium.q, duration=6.0, controller=controller, progress=False)
    print(run.explain())
    runs.append(run)
train, held_out = runs

# %%
# The estimate from the first run, from every fifth of its sample intervals.
estimate = identification.identify(robot, train, base=base, stride=5)
truth = base.of(plant.dynamic_parameters())
nominal = base.of(robot.dynamic_parameters())
for name, beta in (("nominal model", nominal), ("estimate", estimate.beta_consistent)):
    print(f"{name}: base parameters off the plant's by {np.linalg.norm(beta - truth) / np.linalg.norm(truth):.2e}")

# %%
# The held-out run: the motors' torques against the estimate's and the nominal
# model's for the same motion. The log holds each torque from one sample to the
# next, so each sample interval is one equation at its midpoint
# (:class:`~krang_dyn.identification.ZeroOrderHold`).
identified = estimate.compare(held_out)
nominal_model = identification.compare_torques(robot, held_out)
# the three motors the nominal model gets most wrong
shown = [robot.torque_names[k] for k in np.argsort(nominal_model.residual_rms)[::-1][:3]]
fig, axes = plt.subplots(len(shown), 1, figsize=(6.5, 6), sharex=True)
for ax, name in zip(axes, shown, strict=True):
    k = robot.torque_names.index(name)
    ax.plot(identified.t, identified.measured[:, k], color="black", lw=6, alpha=0.2, label="motor (plant)")
    ax.plot(identified.t, identified.predicted[:, k], label="identified model")
    ax.plot(nominal_model.t, nominal_model.predicted[:, k], "--", label="nominal model")
    ax.set_ylabel(f"{name} [N m]")
axes[0].legend(fontsize=8, loc="upper right")
axes[-1].set_xlabel("t [s]")
fig.suptitle("held-out run: torques")
fig.tight_layout()

for name in shown:
    k = robot.torque_names.index(name)
    print(
        f"{name}: RMS error {identified.residual_rms[k]:.2e} N m identified, "
        f"{nominal_model.residual_rms[k]:.2e} N m nominal"
    )
