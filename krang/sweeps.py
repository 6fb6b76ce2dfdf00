"""Krang's push-recovery sweep: the scenario, its default space, the heatmaps, ``krang-dyn sweep push-recovery``.

One run: Krang balances at a pose (home by default) while a reference drives
it ``drive_distance`` forward between :data:`DRIVE_START` and
:data:`DRIVE_END` (minimum-jerk), and a horizontal push lands on the torso at
``push_start``; so the push's timing meets the robot accelerating, cruising,
braking or standing.  The simulated robot (the *plant*) carries what the
controller does not know about: a payload on the torso and an error in the
base's centre of mass.  The controller,
:class:`krang_dyn.control.balance.BalanceController` designed on the nominal
model, sees the state through :class:`krang_dyn.sweep.sensors.Sensed`
(delay in control periods, noise on the pitch and its rate); a
:class:`krang_dyn.sweep.watch.Watchdog` ends a run once it has fallen.

Parameters (:data:`DEFAULTS`; SI units, radians):

* ``payload_mass`` [kg], a small sphere fixed to the torso, ``payload_height``
  above and ``payload_forward`` ahead of the torso joint (world axes at the
  pose with the base upright) [m];
* ``com_error``: the base body's centre of mass moved forward in the plant [m];
* ``push_force`` [N], ``push_direction`` (0: forward, +pi/2: to the left) [rad],
  ``push_start`` [s], ``push_duration`` [s];
* ``drive_distance`` [m];
* ``control_period`` [s] (a multiple of the 1 ms step), ``delay_periods``
  (whole control periods), ``pitch_noise`` [rad], ``pitch_rate_noise`` [rad/s]
  (standard deviations).

The verdict is :func:`krang_dyn.sweep.verdict.balance_verdict` about the plant's
own balancing pitch (with its payload), the push as the disturbance.
"""

from __future__ import annotations

import argparse
import functools
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

import krang
from krang.arguments import number, output_folder, scheduler_address
from krang_dyn.analysis.equilibrium import find_equilibrium, mount_joint_id
from krang_dyn.control.balance import BalanceController, Reference
from krang_dyn.errors import InvalidInputError
from krang_dyn.files import atomic_write
from krang_dyn.model.robot import WheeledRobot
from krang_dyn.sweep.disturbances import Push
from krang_dyn.sweep.scenario import Control, Metrics, Params, Scenario
from krang_dyn.sweep.sensors import Sensed
from krang_dyn.sweep.space import Choice, Normal, RandomSpace, Uniform
from krang_dyn.sweep.verdict import balance_verdict, failure_verdict
from krang_dyn.sweep.watch import Watchdog

DRIVE_START = 0.5
DRIVE_END = 2.0
FALL_ANGLE = 0.5
"""Pitch excursion from the plant's balancing pitch that counts as a fall [rad]."""
SETTLED = 0.03
"""Band around the plant's balancing pitch in which a run counts as settled [rad]."""
PAYLOAD_RADIUS = 0.05
"""Radius of the payload's sphere [m] (its own inertia)."""

DEFAULTS: dict[str, float | int] = {
    "payload_mass": 0.0,
    "payload_height": 0.3,
    "payload_forward": 0.0,
    "com_error": 0.0,
    "push_force": 100.0,
    "push_direction": 0.0,
    "push_start": 1.0,
    "push_duration": 0.2,
    "drive_distance": 0.5,
    "control_period": 2e-3,
    "delay_periods": 0,
    "pitch_noise": 0.0,
    "pitch_rate_noise": 0.0,
}

MAX_RUNS = 1_000_000
MAX_WORKERS = 256
MAX_DURATION = 3600.0
"""Bounds of ``krang-dyn sweep push-recovery``'s --runs, --workers and --duration [s]."""

UNITS = {
    "payload_mass": "kg",
    "payload_height": "m",
    "payload_forward": "m",
    "com_error": "m",
    "push_force": "N",
    "push_direction": "rad",
    "push_start": "s",
    "push_duration": "s",
    "drive_distance": "m",
    "control_period": "s",
    "delay_periods": "control periods",
    "pitch_noise": "rad",
    "pitch_rate_noise": "rad/s",
}


@dataclass(frozen=True)
class Drive:
    """Reference: drive ``distance`` [m] forward along x over ``[start, end]`` [s], minimum jerk."""

    distance: float
    start: float = DRIVE_START
    end: float = DRIVE_END

    def __call__(self, t: float) -> Reference:
        """The reference at time ``t`` [s]: position ``(x, y)`` [m] and forward speed [m/s]."""
        s = min(max((t - self.start) / (self.end - self.start), 0.0), 1.0)
        blend = s**3 * (10 - 15 * s + 6 * s**2)
        rate = 30 * s**2 * (1 - s) ** 2 / (self.end - self.start)
        return Reference(position=(self.distance * blend, 0.0), speed=self.distance * rate)


def _world_to_joint(robot: WheeledRobot, pose: str, joint: str, offset: np.ndarray) -> np.ndarray:
    """A world-axes offset at the pose (base upright) in the joint's frame."""
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, robot.configuration(krang.POSES[pose]))
    return data.oMi[robot.model.getJointId(joint)].rotation.T @ offset


def plant(params: Params, pose: str = "home") -> WheeledRobot:
    """Krang with the run's payload on the torso and its base centre-of-mass error."""
    robot = krang.load()
    model = robot.model
    if params["payload_mass"] > 0:
        torso = model.getJointId("torso_joint")
        lever = _world_to_joint(
            robot, pose, "torso_joint", np.array([params["payload_forward"], 0.0, params["payload_height"]])
        )
        sphere = pin.Inertia.FromSphere(params["payload_mass"], PAYLOAD_RADIUS)
        model.inertias[torso] = model.inertias[torso] + pin.Inertia(sphere.mass, lever, sphere.inertia)
    if params["com_error"] != 0:
        base = model.getJointId("base_joint")
        inertia = model.inertias[base]
        shift = _world_to_joint(robot, pose, "base_joint", np.array([params["com_error"], 0.0, 0.0]))
        model.inertias[base] = pin.Inertia(inertia.mass, inertia.lever + shift, inertia.inertia)
    robot.rebuild()
    return robot


def controller(robot: WheeledRobot, params: Params, rng: np.random.Generator, pose: str = "home") -> Control:
    """The balance controller of the nominal model, fed delayed noisy measurements; starts at its equilibrium."""
    balance = BalanceController(krang.load(), krang.POSES[pose], reference=Drive(params["drive_distance"]))
    q_noise = np.zeros(robot.model.nv)
    q_noise[robot.model.joints[mount_joint_id(robot)].idx_v] = params["pitch_noise"]
    u_noise = np.zeros(robot.n_speeds)
    u_noise[robot.unactuated_speed] = params["pitch_rate_noise"]
    sensed = Sensed(balance, robot, int(params["delay_periods"]), q_noise, u_noise, rng)
    upright = find_equilibrium(robot, krang.POSES[pose]).pitch
    return Control(Watchdog(sensed, robot, upright, FALL_ANGLE), balance.equilibrium.q, params["control_period"])


def disturbance(robot: WheeledRobot, params: Params) -> dict[str, Push]:
    """The push on the torso (the robot's heading is 0 throughout the drive, so direction 0 is forward)."""
    return {
        "torso": Push(params["push_force"], params["push_direction"], params["push_start"], params["push_duration"])
    }


def verdict(result, robot: WheeledRobot, params: Params, pose: str = "home") -> Metrics:
    """:func:`balance_verdict` about the plant's own balancing pitch at the pose."""
    upright = find_equilibrium(robot, krang.POSES[pose]).pitch
    return balance_verdict(
        result,
        robot,
        upright_pitch=upright,
        start=params["push_start"],
        end=params["push_start"] + params["push_duration"],
        tolerance=SETTLED,
        fall_angle=FALL_ANGLE,
    )


def failure(error: RuntimeError, robot: WheeledRobot, params: Params) -> Metrics:
    """The metrics of a run that raised ``error``: :func:`failure_verdict` (robot and parameters unused)."""
    return failure_verdict(error)


def push_recovery(duration: float = 5.0, pose: str = "home", dt: float = 1e-3) -> Scenario:
    """Krang's push-recovery scenario (see the module), ``duration`` seconds simulated per run."""
    if pose not in krang.POSES:
        raise InvalidInputError("pose", f"one of {sorted(krang.POSES)}", repr(pose))
    return Scenario(
        name="push-recovery",
        defaults=DEFAULTS,
        robot=functools.partial(plant, pose=pose),
        controller=functools.partial(controller, pose=pose),
        disturbance=disturbance,
        verdict=functools.partial(verdict, pose=pose),
        failure=failure,
        duration=duration,
        dt=dt,
    )


def default_space(runs: int = 200, seed: int = 0) -> RandomSpace:
    """The random space of ``krang-dyn sweep push-recovery``."""
    return RandomSpace(
        {
            "payload_mass": Uniform(0.0, 30.0),
            "payload_height": Uniform(0.0, 0.8),
            "com_error": Normal(0.0, 0.01),
            "push_force": Uniform(0.0, 800.0),
            "push_direction": Uniform(-math.pi, math.pi),
            "push_start": Uniform(0.2, 2.4),
            "control_period": Choice((1e-3, 2e-3)),
            "delay_periods": Choice((0, 1)),
            "pitch_noise": Uniform(0.0, 0.005),
            "pitch_rate_noise": Uniform(0.0, 0.05),
        },
        n=runs,
        seed=seed,
    )


# -- heatmaps ----------------------------------------------------------------------------------------


def _binned(table, x: str, y: str, x_edges: np.ndarray, y_edges: np.ndarray):
    ix = np.clip(np.digitize(table[x], x_edges) - 1, 0, len(x_edges) - 2)
    iy = np.clip(np.digitize(table[y], y_edges) - 1, 0, len(y_edges) - 2)
    return ix, iy


def _heatmap(ax, values: np.ndarray, counts: np.ndarray, x_edges, y_edges, label: str, fmt: str, cmap: str):
    image = ax.pcolormesh(x_edges, y_edges, values.T, cmap=cmap, shading="flat")
    for i in range(values.shape[0]):
        for j in range(values.shape[1]):
            text = "-" if not np.isfinite(values[i, j]) else format(values[i, j], fmt)
            ax.text(
                0.5 * (x_edges[i] + x_edges[i + 1]),
                0.5 * (y_edges[j] + y_edges[j + 1]),
                f"{text}\nn={counts[i, j]}",
                ha="center",
                va="center",
                fontsize=7,
            )
    ax.figure.colorbar(image, ax=ax, label=label)


def _save(fig, path: Path) -> Path:
    """Write ``fig`` to ``path`` (PNG) and close it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    with atomic_write(path) as stream:
        fig.savefig(stream, dpi=110, format="png")
    plt.close(fig)
    return path


def plot_heatmaps(
    table, output_dir: str | Path, bins: tuple[int, int] = (5, 4), direction_bins: int = 8, timing_bins: int = 4
) -> list[Path]:
    """Write the two heatmaps of a push-recovery table into ``output_dir``.

    ``push-vs-payload.png``: largest recovered push [N] in each (payload mass,
    payload height) cell; ``direction-timing.png``: share of recovered runs in
    each (push direction, push start) cell.  Each cell shows its run count.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    paths = []

    mass_edges = np.linspace(table["payload_mass"].min(), table["payload_mass"].max(), bins[0] + 1)
    height_edges = np.linspace(table["payload_height"].min(), table["payload_height"].max(), bins[1] + 1)
    ix, iy = _binned(table, "payload_mass", "payload_height", mass_edges, height_edges)
    largest = np.full(bins, np.nan)
    counts = np.zeros(bins, dtype=int)
    for i, j, force, ok in zip(ix, iy, table["push_force"], table["recovered"], strict=True):
        counts[i, j] += 1
        if ok:
            largest[i, j] = force if np.isnan(largest[i, j]) else max(largest[i, j], force)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    _heatmap(ax, largest, counts, mass_edges, height_edges, "largest recovered push [N]", ".0f", "viridis")
    ax.set(
        xlabel="payload mass [kg]",
        ylabel="payload height above the torso joint [m]",
        title="Largest recovered push (any direction, timing)",
    )
    paths.append(_save(fig, output_dir / "push-vs-payload.png"))

    direction_edges = np.linspace(-math.pi, math.pi, direction_bins + 1)
    timing_edges = np.linspace(table["push_start"].min(), table["push_start"].max(), timing_bins + 1)
    ix, iy = _binned(table, "push_direction", "push_start", direction_edges, timing_edges)
    shape = (direction_bins, timing_bins)
    recovered = np.zeros(shape)
    counts = np.zeros(shape, dtype=int)
    np.add.at(counts, (ix, iy), 1)
    np.add.at(recovered, (ix, iy), table["recovered"].to_numpy(dtype=float))
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = recovered / counts
    fig, ax = plt.subplots(figsize=(7, 4.5))
    _heatmap(ax, rate, counts, np.degrees(direction_edges), timing_edges, "recovered share", ".2f", "RdYlGn")
    ax.axhspan(DRIVE_START, DRIVE_END, color="k", alpha=0.06)
    ax.set(
        xlabel="push direction [deg] (0: forward, 90: to the left)",
        ylabel="push start [s] (shaded: driving)",
        title="Recovered share over push direction and timing",
    )
    paths.append(_save(fig, output_dir / "direction-timing.png"))
    return paths


# -- the command -----------------------------------------------------------------------------------------


def run_push_recovery(
    output: str | Path,
    runs: int = 200,
    seed: int = 0,
    duration: float = 5.0,
    workers: int = 2,
    address: str | None = None,
    pose: str = "home",
    progress: bool = True,
) -> tuple[object, list[Path], float]:
    """Run (or resume) the default push-recovery sweep into ``output``; write the heatmaps there.

    Returns:
        (the table, the heatmap paths, wall time of this call [s]).
    """
    from krang_dyn.sweep.runner import run_sweep

    started = time.perf_counter()
    table = run_sweep(
        push_recovery(duration, pose),
        default_space(runs, seed),
        output,
        address=address,
        n_workers=workers,
        progress=progress,
    )
    return table, plot_heatmaps(table, output), time.perf_counter() - started


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``krang-dyn sweep push-recovery``."""
    parser.add_argument(
        "--output",
        default="output/sweep-push-recovery",
        type=output_folder,
        help="folder of the shards, results.parquet and the heatmaps; an unfinished sweep "
        "there is resumed (default: output/sweep-push-recovery)",
    )
    parser.add_argument(
        "--runs",
        type=number(1, MAX_RUNS, kind=int),
        default=200,
        help=f"number of random runs, in [1, {MAX_RUNS}] (default 200)",
    )
    parser.add_argument(
        "--seed", type=number(0, 2**32 - 1, kind=int), default=0, help="seed of the space, in [0, 2**32) (default 0)"
    )
    parser.add_argument(
        "--duration",
        type=number(0.0, MAX_DURATION, low_open=True),
        default=5.0,
        help=f"simulated seconds per run, in (0, {MAX_DURATION:g}] (default 5)",
    )
    parser.add_argument(
        "--workers",
        type=number(1, MAX_WORKERS, kind=int),
        help=f"worker processes of the local cluster, in [1, {MAX_WORKERS}] (default 2); not with --address",
    )
    parser.add_argument(
        "--address",
        type=scheduler_address,
        help="a running Dask scheduler (e.g. tcp://host:8786) instead of a local cluster",
    )
    parser.add_argument("--pose", choices=sorted(krang.POSES), default="home", help="pose balanced at")
    parser.set_defaults(parser=parser)


def command(args: argparse.Namespace) -> int:
    """``krang-dyn sweep push-recovery``: run, write the table and heatmaps, print a summary."""
    if args.address is not None and args.workers is not None:
        args.parser.error(
            "--workers sizes the local cluster; with --address the scheduler's workers run: leave one of them out"
        )
    workers = 2 if args.workers is None else args.workers
    table, plots, wall = run_push_recovery(
        args.output, args.runs, args.seed, args.duration, workers, args.address, args.pose
    )
    print(summary(table, wall))
    print(f"wrote {Path(args.output) / 'results.parquet'}, " + ", ".join(str(p) for p in plots))
    return 0


def summary(table, wall: float | None = None) -> str:
    """A few lines on a push-recovery table: recovered share and the failures' causes."""
    n = len(table)
    lines = [f"{n} runs, {int(table['recovered'].sum())} recovered ({table['recovered'].mean():.0%})"]
    for cause in ("fallen", "lift_off", "slip", "diverged"):
        lines.append(f"  {cause}: {int(table[cause].sum())}")
    if wall is not None:
        lines.append(f"  wall time {wall:.1f} s")
    return "\n".join(lines)
