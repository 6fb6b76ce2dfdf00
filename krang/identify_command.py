"""``krang-dyn identify LOG``: inertial parameters and friction from a log, written as parameters, a URDF and plots."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import krang
import krang_dyn
from krang.arguments import add_robot_options
from krang_dyn.identification import Filter, ZeroOrderHold, identify, read_log

WINDOW, ORDER = 21, 4
"""The Savitzky-Golay filter's window [samples] and degree unless given."""


def command(args: argparse.Namespace) -> int:
    """Run the command (see :func:`add_parser`); returns the exit status."""
    if args.robot is None:
        robot = krang.load()
    else:
        if not args.wheels:
            raise krang_dyn.InvalidInputError("--wheels", "the wheel joints with --robot", "none")
        robot = krang_dyn.load_robot(
            args.robot,
            tuple(args.wheels),
            locked_joints=args.lock or (),
            root=args.root,
            motor_mount_joint=args.motor_mount,
        )
    for option, value in (("--window", args.window), ("--order", args.order)):
        if value is not None and not args.savgol:
            raise krang_dyn.InvalidInputError(option, "--savgol with it (a Savitzky-Golay option)", str(value))
    window = WINDOW if args.window is None else args.window
    order = ORDER if args.order is None else args.order
    log = read_log(robot, args.log)
    n = len(log)
    held = int(round(n * args.held_out))
    train, test = log.select(slice(0, n - held)), log.select(slice(n - held, n))
    differentiation = Filter(window, order) if args.savgol else ZeroOrderHold()
    estimate = identify(robot, train, filter=differentiation, stride=args.stride)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    estimate.save(out / "parameters.npz")
    estimate.to_urdf(out / "identified.urdf")
    lines = [estimate.base.explain(), "", "friction:"]
    lines += [f"  {name}: {value:.6g}" for name, value in zip(estimate.friction_names, estimate.friction, strict=True)]
    if held >= (window if args.savgol else 2):
        comparison = estimate.compare(test)
        lines += ["", "held-out torque residual RMS [N m]:"]
        lines += [
            f"  {name}: {value:.4g}" for name, value in zip(robot.torque_names, comparison.residual_rms, strict=True)
        ]
        _plots(out, robot.torque_names, comparison.t, comparison.measured, comparison.predicted)
    (out / "report.txt").write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"wrote {out / 'parameters.npz'}, {out / 'identified.urdf'}, {out / 'report.txt'}")
    return 0


def _plots(out: Path, names: tuple[str, ...], t: np.ndarray, measured: np.ndarray, predicted: np.ndarray) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = 3
    rows = int(np.ceil(len(names) / columns))
    figure, axes = plt.subplots(rows, columns, figsize=(4 * columns, 2.2 * rows), sharex=True, squeeze=False)
    for k, name in enumerate(names):
        ax = axes[k // columns][k % columns]
        ax.plot(t, measured[:, k], lw=0.8, label="measured")
        ax.plot(t, predicted[:, k], lw=0.8, label="predicted")
        ax.set_title(name, fontsize=8)
    axes[0][0].legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(out / "torques.png", dpi=90)
    figure, ax = plt.subplots(figsize=(8, 3))
    ax.bar(range(len(names)), np.sqrt(np.mean((predicted - measured) ** 2, axis=0)))
    ax.set_xticks(range(len(names)), names, rotation=90, fontsize=7)
    ax.set_ylabel("residual RMS [N m]")
    figure.tight_layout()
    figure.savefig(out / "residuals.png", dpi=90)
    plt.close("all")


def add_parser(commands: argparse._SubParsersAction, number) -> argparse.ArgumentParser:
    """The ``identify`` subcommand's parser."""
    parser = commands.add_parser(
        "identify",
        help="identify inertial parameters and friction from a log",
        description="identify a robot's inertial parameters and friction from a log (t, q or coordinates, u, tau: "
        "a result .npz or a .csv as `krang-dyn` writes them); writes parameters.npz, identified.urdf, report.txt "
        "and plots of held-out torques",
    )
    parser.add_argument("log", help="the log (.npz or .csv)")
    parser.add_argument("--robot", metavar="URDF", help="the robot's URDF (default: Krang)")
    add_robot_options(parser)
    parser.add_argument("--output", "-o", default="identified", help="output folder (default: identified)")
    parser.add_argument(
        "--savgol",
        action="store_true",
        help="accelerations by a Savitzky-Golay filter (torques sampled from a continuous signal); default: "
        "the torques held from each sample to the next, one equation per interval",
    )
    parser.add_argument(
        "--window", type=int, help=f"Savitzky-Golay window [samples], odd (with --savgol; default {WINDOW})"
    )
    parser.add_argument("--order", type=int, help=f"Savitzky-Golay degree (with --savgol; default {ORDER})")
    parser.add_argument("--stride", type=int, default=5, help="use every n-th sample (default 5)")
    parser.add_argument(
        "--held-out", type=number(0.0, 0.9), default=0.2, help="fraction of the log at its end kept for checking"
    )
    parser.set_defaults(function=command)
    return parser
