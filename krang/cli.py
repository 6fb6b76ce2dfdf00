"""The ``krang-dyn`` command: ``krang-dyn summary``, ``krang-dyn demo``, ``krang-dyn view``,
``krang-dyn sweep push-recovery``."""

from __future__ import annotations

import argparse
import sys

import numpy as np

import krang


def summary(pose: str = "home") -> str:
    """Text summary of Krang's model and its reduced terms at a named pose."""
    robot = krang.load()
    q = robot.configuration(krang.POSES[pose])
    u = np.zeros(robot.n_speeds)
    A = robot.mass_matrix(q)
    Q = robot.gravity(q)
    B = robot.input_matrix(q)
    J = robot.ee_jacobian(q, "left")
    total_mass = sum(inertia.mass for inertia in robot.model.inertias)
    lines = [
        f"Krang: {krang.URDF_PATH}",
        f"  Pinocchio model: nq = {robot.model.nq}, nv = {robot.model.nv}, {robot.model.njoints - 1} joints, "
        f"total mass {total_mass:.3f} kg",
        f"  wheel radius R = {robot.wheel_radius} m, track L = {robot.track_width} m",
        f"  speeds u ({robot.n_speeds}): {', '.join(robot.speed_names)}",
        f"  torques tau ({robot.n_torques}): {', '.join(robot.torque_names)}",
        f"Reduced terms at pose {pose!r} ({krang.POSES[pose]}), u = 0:",
        f"  A: {A.shape}, eigenvalues in [{np.linalg.eigvalsh(A).min():.4g}, {np.linalg.eigvalsh(A).max():.4g}]",
        "  diag(A) = " + np.array2string(np.diag(A), precision=4, max_line_width=100),
        "  Q = " + np.array2string(Q, precision=3, max_line_width=100),
        f"  B: {B.shape}, rows x, psi, q_imu = " + np.array2string(B[:3, :2], precision=4).replace("\n", ""),
        "  J_L (linear rows, world axes) =\n" + np.array2string(J[:3], precision=3, max_line_width=120),
        "  C u + Q = Q at rest: " + str(np.allclose(robot.nonlinear_effects(q, u), Q)),
    ]
    return "\n".join(lines)


def _demo(args: argparse.Namespace) -> int:
    from krang.demo import format_summary, run_demo  # imports matplotlib and scipy: only when asked

    print(format_summary(run_demo(args.output, short=args.short, pose=args.pose)))
    return 0


def _summary(args: argparse.Namespace) -> int:
    import krang_dyn

    if args.urdf is None:
        print(krang_dyn.summary(krang.load()))
        print(summary(args.pose))
        return 0
    if args.wheels is None:
        print("krang-dyn summary: a URDF needs --wheels LEFT RIGHT", file=sys.stderr)
        return 2
    try:
        robot = krang_dyn.load_robot(args.urdf, tuple(args.wheels), locked_joints=args.lock or (),
                                     motor_mount_joint=args.motor_mount, wheel_radius=args.wheel_radius,
                                     track_width=args.track_width)
    except krang_dyn.KrangDynError as error:
        print(f"krang-dyn summary: {error}", file=sys.stderr)
        return 2
    print(krang_dyn.summary(robot))
    return 0


def _view(args: argparse.Namespace) -> int:
    # Imported here: meshcat and the geometry loader are only needed by this command.
    import signal
    import time

    from krang_dyn.viz import html_export as meshcat_html, server as meshcat_server, viewer

    robot = krang.load()
    try:
        playback = viewer.load_result(args.result, nq=robot.model.nq) if args.result else None
    except ValueError as error:
        print(f"krang-dyn view: {error}", file=sys.stderr)
        return 2
    q = None if playback is not None else robot.configuration(krang.POSES[args.pose])
    if args.html:
        path = meshcat_html.export_html(robot, krang.URDF_PATH, args.html, playback, q, speed=args.speed,
                                        fps=args.fps, opacity=args.opacity, repetitions=args.repeat)
        print(f"wrote {path} (self-contained; open it in a browser)")
        return 0
    # SIGTERM ends the command through the with-block, so the server is closed too.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    with meshcat_server.Viewer(robot, krang.URDF_PATH, opacity=args.opacity) as live:
        print(f"meshcat: {live.url}  (Ctrl-C ends the viewer and its server)", flush=True)
        try:
            if playback is None:
                live.display(q)
                while True:
                    time.sleep(3600)
            for _ in range(args.repeat):
                live.play(playback, speed=args.speed, fps=args.fps)
            if args.wait:
                while True:
                    time.sleep(3600)
        except KeyboardInterrupt:
            pass
    return 0


def _sweep_arguments(parser: argparse.ArgumentParser) -> None:
    from krang.sweeps import add_arguments

    add_arguments(parser)


def _sweep_push_recovery(args: argparse.Namespace) -> int:
    from krang.sweeps import command  # imports Dask and pandas: only when asked

    return command(args)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="krang-dyn", description="Whole-body dynamics of Golem Krang.")
    commands = parser.add_subparsers(dest="command", required=True)
    for name, function, text in (("summary", _summary, "print the model and its reduced terms at a pose"),
                                 ("demo", _demo, "the main demonstration")):
        command = commands.add_parser(name, help=text, description=text)
        command.add_argument("--pose", choices=sorted(krang.POSES), default="home", help="named pose")
        if name == "demo":
            command.description = ("balance at the pose's equilibrium, drive 1 m and turn 90 degrees, absorb a "
                                   "50 N push on the torso, reach with the right arm; print a summary and write "
                                   "plots, demo.npz and demo.csv")
            command.add_argument("--output", default="output/demo",
                                 help="folder for the plots, demo.npz, demo.csv and summary.json "
                                      "(default: output/demo)")
            command.add_argument("--short", action="store_true",
                                 help="a shorter scenario (8 s simulated instead of 19 s), same phases")
        else:
            command.description = ("print a robot's model: Krang's, with its reduced terms at --pose, or any "
                                   "two-wheeled robot's from its URDF")
            command.add_argument("urdf", nargs="?", help="a URDF (default: Krang)")
            command.add_argument("--wheels", nargs=2, metavar=("LEFT", "RIGHT"), help="the wheel joints")
            command.add_argument("--lock", nargs="+", metavar="JOINT", help="joints to hold at 0 (casters, ...)")
            command.add_argument("--motor-mount", metavar="JOINT",
                                 help="the passive joint carrying the wheel motors of a balancing robot")
            command.add_argument("--wheel-radius", type=float, metavar="R", help="wheel radius [m]")
            command.add_argument("--track-width", type=float, metavar="L", help="track width [m]")
        command.set_defaults(function=function)
    view = commands.add_parser("view", help="look at a simulation result in meshcat",
                               description="Play a simulation result (.npz with time, q and optionally "
                                           "ground_reactions, ee_wrenches) in meshcat, or export it as one "
                                           "self-contained HTML file.")
    view.add_argument("result", nargs="?", help="simulation result .npz (default: show --pose)")
    view.add_argument("--html", metavar="OUT", help="write a self-contained HTML animation instead of serving")
    view.add_argument("--speed", type=float, default=1.0, help="simulated seconds per second (1 = real time)")
    view.add_argument("--fps", type=float, default=30.0, help="frames per second of the playback")
    view.add_argument("--repeat", type=int, default=1, help="times to play the result")
    view.add_argument("--opacity", type=float, default=0.7, help="robot opacity in (0, 1]")
    view.add_argument("--pose", choices=sorted(krang.POSES), default="home", help="pose shown without a result")
    view.add_argument("--wait", action="store_true", help="keep the live viewer open after playing")
    view.set_defaults(function=_view)
    sweep = commands.add_parser("sweep", help="robustness sweeps on Dask").add_subparsers(dest="sweep", required=True)
    push_recovery = sweep.add_parser("push-recovery", help="Monte Carlo of push recovery: table and heatmaps",
                                     description="Random push-recovery runs (payload, centre-of-mass error, push, "
                                                 "control period, sensor delay and noise) on a Dask cluster; "
                                                 "writes results.parquet and heatmaps, resumes an unfinished sweep.")
    _sweep_arguments(push_recovery)
    push_recovery.set_defaults(function=_sweep_push_recovery)
    args = parser.parse_args(argv)
    return args.function(args)


if __name__ == "__main__":
    sys.exit(main())
