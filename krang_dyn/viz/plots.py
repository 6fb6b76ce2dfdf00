"""Matplotlib figures of a :class:`~krang_dyn.sim.result.SimulationResult` (written as PNG files)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from krang_dyn.files import atomic_write
from krang_dyn.sim.result import SimulationResult


def plot_result(
    result: SimulationResult,
    output_dir: str | Path,
    pitch: str | None = None,
    pitch_reference: np.ndarray | None = None,
) -> list[Path]:
    """Write the figures of ``result`` as PNG files into ``output_dir``; return their paths.

    The files: ``position.png``, ``heading.png``, ``torques.png``, ``energy.png``,
    ``reactions.png``, and ``pitch.png`` when ``pitch`` is given.

    Args:
        result: the run.
        output_dir: created if missing.
        pitch: the robot's name of its pitch coordinate and speed (for a wheeled
            robot from :func:`krang_dyn.load_robot`, ``robot.speed_names[robot.unactuated_speed]``),
            or None for no pitch figure.
        pitch_reference: optional equilibrium pitch over time, shape ``(N,)`` [rad].
    """
    import matplotlib

    matplotlib.use("Agg")  # files only; no display needed
    import matplotlib.pyplot as plt

    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    t = result.t
    paths = []

    def save(fig: Any, name: str) -> None:
        fig.tight_layout()
        path = output_dir / name
        with atomic_write(path) as stream:
            fig.savefig(stream, dpi=110, format="png")
        plt.close(fig)
        paths.append(path)

    if pitch is not None:
        fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        ax[0].plot(t, result.coordinate(pitch), label=pitch)
        if pitch_reference is not None:
            ax[0].plot(t, pitch_reference, "--", label="equilibrium")
        ax[0].set_ylabel("pitch [rad]")
        ax[0].legend()
        ax[1].plot(t, result.speed(pitch))
        ax[1].set_ylabel("pitch rate [rad/s]")
        ax[1].set_xlabel("t [s]")
        save(fig, "pitch.png")

    # The root's ground position and heading: (x0, y0, psi) on a two-wheeled base, (x, y, ..., yaw) else.
    x_name, y_name = result.coordinate_names[:2]
    heading = "psi" if "psi" in result.coordinate_names else "yaw"
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    ax[0].plot(t, result.coordinate(x_name), label=x_name)
    ax[0].plot(t, result.coordinate(y_name), label=y_name)
    if "x" in result.speed_names:
        ax[0].plot(t, result.speed("x"), label="xdot [m/s]")
    ax[0].set_xlabel("t [s]")
    ax[0].set_ylabel("[m]")
    ax[0].legend()
    ax[1].plot(result.coordinate(x_name), result.coordinate(y_name))
    ax[1].set_aspect("equal", adjustable="datalim")
    ax[1].set_xlabel(f"{x_name} [m]")
    ax[1].set_ylabel(f"{y_name} [m]")
    ax[1].set_title("path of the root")
    save(fig, "position.png")

    if heading in result.coordinate_names:
        fig, ax = plt.subplots(figsize=(8, 3.5))
        ax.plot(t, result.coordinate(heading), label=f"{heading} [rad]")
        if heading in result.speed_names:
            ax.plot(t, result.speed(heading), label=f"{heading} rate [rad/s]")
        ax.set_xlabel("t [s]")
        ax.legend()
        save(fig, "heading.png")

    fig, ax = plt.subplots(figsize=(8, 4))
    for i, name in enumerate(result.torque_names):
        ax.plot(t, result.tau[:, i], lw=0.8, label=name)
    ax.set_ylabel("torque [N m]")
    ax.set_xlabel("t [s]")
    ax.legend(ncol=4, fontsize=6)
    save(fig, "torques.png")

    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ax[0].plot(t, result.energy - result.energy[0], label="E - E0")
    ax[0].plot(t, result.work_actuators, "--", label="actuator work")
    ax[0].plot(t, result.work_external, ":", label="external work")
    ax[0].set_ylabel("[J]")
    ax[0].legend()
    ax[1].plot(t, result.energy_balance_error)
    ax[1].set_ylabel("E - E0 - W [J]")
    ax[1].set_xlabel("t [s]")
    save(fig, "energy.png")

    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for i, side in enumerate(result.wheel_names):
        ax[0].plot(t, result.normal[:, i], label=f"normal {side}")
        ax[1].plot(t, result.longitudinal[:, i], label=f"longitudinal {side}")
        ax[1].plot(t, result.lateral[:, i], "--", label=f"lateral {side}")
        ax[2].plot(t, result.friction_ratio[:, i], label=side)
    ax[0].set_ylabel("[N]")
    ax[1].set_ylabel("[N]")
    ax[2].set_ylabel("|tangential| / normal")
    ax[2].set_xlabel("t [s]")
    for a in ax:
        a.legend(fontsize=7)
    save(fig, "reactions.png")
    return paths
