"""The ``krang-dyn`` command line.

Subcommands: ``krang-dyn summary``, ``krang-dyn demo``, ``krang-dyn wbc``, ``krang-dyn view``,
``krang-dyn sweep push-recovery``.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

import krang
from krang.arguments import add_robot_options, existing_file, number, output_file, output_folder
from krang_dyn.errors import InvalidInputError, KrangDynError, URDFError


def reduced_terms(pose: str = "home") -> str:
    """Krang's reduced terms at a named pose, at rest, in a few lines (what ``krang_dyn.summary`` does not say).

    The mass matrix by its spectrum, gravity by its largest entries (each named by its speed),
    the wheels' rows of ``B`` and the left hand's Jacobian by where the hand is.
    """
    robot = krang.load()
    q = robot.configuration(krang.POSES[pose])
    u = np.zeros(robot.n_speeds)
    A = robot.mass_matrix(q)
    Q = robot.gravity(q)
    B = robot.input_matrix(q)
    J = robot.ee_jacobian(q, "left")
    eigenvalues = np.linalg.eigvalsh(A)
    largest = np.argsort(-np.abs(Q))[:4]
    wheels = [robot.torque_names.index(name) for name in ("tau_l", "tau_r")]
    rows = {name: B[robot.speed_names.index(name), wheels] for name in ("x", "psi", "q_imu")}
    hand = robot.frame_placement(q, robot.end_effector_frames["left"]).translation
    pose_text = ", ".join(f"{name} {value:g}" for name, value in krang.POSES[pose].items()) or "every joint at 0"
    return "\n".join(
        [
            f"reduced terms at pose {pose!r} ({pose_text}), u = 0:",
            f"  A ({A.shape[0]} x {A.shape[1]}), eigenvalues {eigenvalues.min():.4g} to {eigenvalues.max():.4g}, "
            f"condition number {eigenvalues.max() / eigenvalues.min():.3g}",
            "  Q, largest entries: " + ", ".join(f"{robot.speed_names[i]} {Q[i]:.4g}" for i in largest) + " [N or N m]",
            f"  B ({B.shape[0]} x {B.shape[1]}), wheel torques (tau_l, tau_r) on "
            + "; ".join(f"{name}: {row[0]:.4g}, {row[1]:.4g}" for name, row in rows.items()),
            f"  J_L ({J.shape[0]} x {J.shape[1]}), the left hand's, with the hand at "
            f"({hand[0]:.3f}, {hand[1]:.3f}, {hand[2]:.3f}) m",
            f"  C u + Q = Q at rest: {np.allclose(robot.nonlinear_effects(q, u), Q)}",
        ]
    )


MAX_FRAMES = 20_000
"""Most frames a playback may have (``duration / speed * fps``): the HTML export keeps every
keyframe in memory (about 100 kB each for Krang), the live view streams them."""


def _demo(args: argparse.Namespace) -> int:
    from krang.demo import format_summary, run_demo  # imports matplotlib and scipy: only when asked

    summary = run_demo(args.output, short=args.short, pose=args.pose)
    print(format_summary(summary))
    if not summary["ok"]:
        print(
            "krang-dyn demo: the run is not ok (see above): its figures do not describe Krang on the ground",
            file=sys.stderr,
        )
        return 1
    return 0


def _wbc(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    from types import ModuleType

    from tqdm import tqdm

    from krang_dyn import extras

    extras.require("wbc", "the whole-body controller")  # before the scenarios' imports: a missing extra is one line
    from krang import wbc_scenarios  # imports the QP solver and matplotlib: only when asked
    from krang_dyn.errors import MissingExtraError

    scenarios: ModuleType
    if args.robot == "upkie":
        from krang import upkie_scenarios as scenarios

        markers = scenarios.DOC_MARKERS
    else:
        scenarios = wbc_scenarios
        markers = (wbc_scenarios.DOC_START, wbc_scenarios.DOC_END)
    scenario = args.scenario or scenarios.SCENARIOS[0]
    if scenario != "all" and scenario not in scenarios.SCENARIOS:
        parser.error(f"--scenario {scenario} is not one of {args.robot}'s: {', '.join(scenarios.SCENARIOS)}, all")
    names = scenarios.SCENARIOS if scenario == "all" else (scenario,)
    output = Path(args.output)
    outcomes = []
    # A bar over the scenarios (some ten seconds each) when there are several; the verdicts above it.
    with tqdm(names, desc="wbc", unit="scenario", disable=len(names) == 1, leave=False) as bar:
        for name in bar:
            bar.set_postfix_str(name)
            try:
                outcome = scenarios.RUNNERS[name](args.short)
            except MissingExtraError as error:
                print(f"krang-dyn wbc: {error}", file=sys.stderr)
                return 2
            wbc_scenarios.write_outputs(outcome, output / name, html=not args.no_html)
            bar.write(outcome.verdict)
            outcomes.append(outcome)
    what = "plots, .npz results, summary.json" + ("" if args.no_html else ", playback.html")
    if len(names) == 1:
        print(f"files in {output / names[0]}/: {what}")
    else:
        print(f"files in {output}/: {', '.join(f'{name}/' for name in names)} (each: {what})")
    if args.update_doc:
        print(f"wrote {wbc_scenarios.update_doc(args.update_doc, outcomes, markers)}")
    return 0 if all(outcome.passed for outcome in outcomes) else 1


def _plan(args: argparse.Namespace) -> int:
    from krang_dyn import extras

    extras.require("ocp", "trajectory optimization")  # before the scenarios' imports: a missing extra is one line
    from krang import plan_scenarios
    from krang_dyn.errors import MissingExtraError

    names = plan_scenarios.SCENARIOS if args.scenario == "all" else (args.scenario,)
    output = Path(args.output)
    outcomes = []
    for name in names:
        try:
            outcome = plan_scenarios.RUNNERS[name](args.short)
        except MissingExtraError as error:
            print(f"krang-dyn plan: {error}", file=sys.stderr)
            return 2
        plan_scenarios.write_outputs(outcome, output / name, html=not args.no_html)
        print(outcome.verdict)
        outcomes.append(outcome)
    what = (
        "plots, plan.npz (the simulated run), planned-vs-simulated.png and torques-planned-vs-applied.png "
        "(the plan against the plant), plan-knots.npz (the plan), summary.json"
    ) + ("" if args.no_html else ", playback.html")
    print(f"files in {output}/: {', '.join(f'{name}/' for name in names)} (each: {what})")
    return 0 if all(outcome.passed for outcome in outcomes) else 1


def _summary(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    import krang_dyn

    robot_options = [
        option
        for option, value in (
            ("--wheels", args.wheels),
            ("--lock", args.lock),
            ("--motor-mount", args.motor_mount),
            ("--wheel-radius", args.wheel_radius),
            ("--track-width", args.track_width),
            ("--root", args.root),
        )
        if value is not None
    ]
    if args.urdf is None:
        if robot_options:
            parser.error(
                f"{', '.join(robot_options)} describe a URDF's robot: give the URDF too "
                "(krang-dyn summary ROBOT.urdf --wheels LEFT RIGHT ...), or leave them out for Krang"
            )
        print(krang_dyn.summary(krang.load()))
        print(reduced_terms(args.pose or "home"))
        return 0
    if args.wheels is None or (args.root is None and len(args.wheels) != 2):
        parser.error("a URDF needs --wheels LEFT RIGHT (its two wheel joints; with --root, every wheel joint)")
    if args.pose is not None:
        parser.error("--pose is one of Krang's poses: leave it out with a URDF")
    try:
        robot = krang_dyn.load_robot(
            args.urdf,
            tuple(args.wheels),
            locked_joints=args.lock or (),
            motor_mount_joint=args.motor_mount,
            wheel_radius=args.wheel_radius,
            track_width=args.track_width,
            root=args.root,
        )
    except krang_dyn.KrangDynError as error:
        print(f"krang-dyn summary: {error}", file=sys.stderr)
        return 2
    print(krang_dyn.summary(robot))
    return 0


def _view(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    # Imported here: meshcat and the geometry loader are only needed by this command.
    import signal
    import time

    import krang_dyn
    from krang_dyn.viz import html_export as meshcat_html
    from krang_dyn.viz import playback as playbacks
    from krang_dyn.viz import server as meshcat_server

    if args.result is not None and args.pose is not None:
        parser.error("--pose is what is shown without a result: give a result or a pose, not both")
    if args.html is not None and args.once:
        parser.error("--once ends the live viewer; with --html there is none: leave one of them out")
    if args.urdf is None:
        robot, urdf_path = krang.load(), krang.URDF_PATH
    elif args.wheels is None:
        print("krang-dyn view: a URDF needs --wheels (LEFT RIGHT, or with --root every wheel joint)", file=sys.stderr)
        return 2
    else:
        try:
            robot = krang_dyn.load_robot(args.urdf, tuple(args.wheels), locked_joints=args.lock or (), root=args.root)
        except krang_dyn.KrangDynError as error:
            print(f"krang-dyn view: {error}", file=sys.stderr)
            return 2
        urdf_path = args.urdf
    try:
        playback = playbacks.load_result(args.result, model=robot.model) if args.result else None
    except ValueError as error:
        print(f"krang-dyn view: {error}", file=sys.stderr)
        return 2
    if playback is not None:
        frames = playback.duration / args.speed * args.fps
        if frames > MAX_FRAMES:
            parser.error(
                f"--speed {args.speed} and --fps {args.fps} would need {frames:.0f} frames for this "
                f"{playback.duration:.3g} s result (at most {MAX_FRAMES}); raise --speed or lower --fps"
            )
    q = None
    if playback is None:  # a pose of Krang's, or another robot's reference stance
        q = (
            robot.configuration(krang.POSES[args.pose or "home"])
            if args.urdf is None
            else robot.reference_configuration
        )
    if args.html:
        try:
            path = meshcat_html.export_html(
                robot,
                urdf_path,
                args.html,
                playback,
                q,
                speed=args.speed,
                fps=args.fps,
                opacity=args.opacity,
                repetitions=args.repeat,
            )
        except OSError as error:
            print(
                f"krang-dyn view: cannot write {args.html} ({error.strerror or error}): free some space or "
                "choose another --html",
                file=sys.stderr,
            )
            return 2
        print(f"wrote {path} (self-contained; open it in a browser)")
        return 0
    # SIGTERM ends the command through the with-block, so the server is closed too.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    with meshcat_server.Viewer(robot, urdf_path, opacity=args.opacity) as live:
        print(
            f"meshcat: {live.url}  ("
            + ("plays once, then ends" if args.once else "Ctrl-C ends the viewer and its server")
            + ")",
            flush=True,
        )
        try:
            if playback is None:
                assert q is not None  # the pose, set above when there is no result to play
                live.display(q)
            else:
                for _ in range(args.repeat):
                    live.play(playback, speed=args.speed, fps=args.fps)
            while not args.once:  # stay up until the user closes it
                time.sleep(3600)
        except KeyboardInterrupt:
            pass
    return 0


def _sweep_push_recovery(args: argparse.Namespace) -> int:
    from krang_dyn import extras

    extras.require("sweep", "a sweep")
    from krang.sweeps import command  # imports Dask and pandas: only when asked

    return command(args)


def build_parser() -> argparse.ArgumentParser:
    """The ``krang-dyn`` argument parser (every option checked here: a bad one exits with status 2)."""
    from krang.demo import DEMO_POSES

    parser = argparse.ArgumentParser(prog="krang-dyn", description="Whole-body dynamics of Golem Krang.")
    commands = parser.add_subparsers(dest="command", required=True)
    summary_command = commands.add_parser(
        "summary",
        help="print the model and its reduced terms at a pose",
        description="print a robot's model: Krang's, with its reduced terms at --pose, or any two-wheeled "
        "robot's from its URDF",
    )
    summary_command.add_argument(
        "--pose", choices=sorted(krang.POSES), help="named pose of Krang (default home); not with a URDF"
    )
    summary_command.add_argument("urdf", nargs="?", help="a URDF (default: Krang)")
    add_robot_options(summary_command)
    summary_command.add_argument(
        "--wheel-radius", type=number(0.0, 100.0, low_open=True), metavar="R", help="wheel radius [m], > 0"
    )
    summary_command.add_argument(
        "--track-width", type=number(0.0, 100.0, low_open=True), metavar="L", help="track width [m], > 0"
    )
    summary_command.set_defaults(function=lambda args: _summary(args, summary_command))
    demo = commands.add_parser(
        "demo",
        help="the main demonstration",
        description=(
            "balance at the pose's equilibrium, drive 1 m and turn 90 degrees, absorb a 50 N push on the torso, "
            "reach with the right arm; print a summary and write plots, demo.npz and demo.csv; exit status 1 if "
            "the rolling model stopped holding during the run"
        ),
    )
    demo.add_argument("--pose", choices=DEMO_POSES, default="home", help="named pose")
    demo.add_argument(
        "--output",
        type=output_folder,
        default="output/demo",
        help="folder for the plots, demo.npz, demo.csv and summary.json (default: output/demo)",
    )
    demo.add_argument(
        "--short", action="store_true", help="a shorter scenario (8 s simulated instead of 19 s), same phases"
    )
    demo.set_defaults(function=_demo)
    wbc = commands.add_parser(
        "wbc",
        help="whole-body control scenarios",
        description="Run a whole-body control scenario (and LQR+PD on the same "
        "disturbance), write plots, .npz results, summary.json and an HTML "
        "playback, print a one-line verdict; exit 1 if a goal is missed.",
    )
    wbc.add_argument(
        "--robot",
        choices=("krang", "upkie"),
        default="krang",
        help="the robot (upkie: its URDF from the installed upkie_description)",
    )
    wbc.add_argument(
        "--scenario",
        choices=("reach", "push", "carry", "drive-reach", "crouch-drive", "all"),
        default=None,
        help="krang: reach (default), push, carry, drive-reach; upkie: crouch-drive "
        "(default); all: every scenario of the robot",
    )
    wbc.add_argument("--output", type=output_folder, default="output/wbc", help="folder (one subfolder per scenario)")
    wbc.add_argument("--short", action="store_true", help="shorter horizons (the goals are checked all the same)")
    wbc.add_argument("--no-html", action="store_true", help="skip the HTML playback")
    wbc.add_argument(
        "--update-doc",
        metavar="MD",
        type=existing_file,
        help="rewrite the generated figures of this Markdown file (docs/whole-body-control.md)",
    )
    wbc.set_defaults(function=lambda args: _wbc(args, wbc))
    plan = commands.add_parser(
        "plan",
        help="trajectory optimization scenarios (Crocoddyl)",
        description="Plan a motion with FDDP on the rolling model (the ocp extra), replay the plan's torques and "
        "Riccati gains on the simulated plant, write plots (the plan against the plant among them), the run and the "
        "plan (.npz), summary.json and an HTML playback, "
        "print a one-line verdict; exit 1 if a goal is missed on the plant.",
    )
    plan.add_argument(
        "--scenario",
        choices=("drive", "reach", "upkie-crouch", "all"),
        default="drive",
        help="drive: Krang 2 m and stop; reach: Krang's hand 0.6 m ahead at 0.9 m; upkie-crouch: Upkie rolls 1 m, "
        "5 cm down and back up (its URDF from upkie_description); all: every one (default: drive)",
    )
    plan.add_argument("--output", type=output_folder, default="output/plan", help="folder (one subfolder per scenario)")
    plan.add_argument("--short", action="store_true", help="shorter motions (the goals are checked all the same)")
    plan.add_argument("--no-html", action="store_true", help="skip the HTML playback")
    plan.set_defaults(function=_plan)
    sweep = commands.add_parser("sweep", help="robustness sweeps on Dask").add_subparsers(dest="sweep", required=True)
    push_recovery = sweep.add_parser(
        "push-recovery",
        help="Monte Carlo of push recovery: table and heatmaps",
        description="Random push-recovery runs (payload, centre-of-mass error, push, "
        "control period, sensor delay and noise) on a Dask cluster; "
        "writes results.parquet and heatmaps, resumes an unfinished sweep.",
    )
    from krang.sweeps import add_arguments as add_sweep_arguments

    add_sweep_arguments(push_recovery)
    push_recovery.set_defaults(function=_sweep_push_recovery)
    view = commands.add_parser(
        "view",
        help="look at a simulation result in meshcat",
        description="Play a simulation result (.npz with time, q and optionally "
        "ground_reactions, ee_wrenches) in meshcat, or export it as one "
        "self-contained HTML file.",
    )
    view.add_argument("result", nargs="?", help="simulation result .npz or .parquet (default: show --pose)")
    view.add_argument(
        "--html", metavar="OUT", type=output_file, help="write a self-contained HTML animation instead of serving"
    )
    view.add_argument(
        "--speed",
        type=number(0.01, 100.0),
        default=1.0,
        help="simulated seconds per second, in [0.01, 100] (1 = real time)",
    )
    view.add_argument(
        "--fps", type=number(1.0, 120.0), default=30.0, help="frames per second of the playback, in [1, 120]"
    )
    view.add_argument(
        "--repeat", type=number(1, 1000, kind=int), default=1, help="times to play the result, in [1, 1000]"
    )
    view.add_argument("--opacity", type=number(0.0, 1.0, low_open=True), default=0.7, help="robot opacity in (0, 1]")
    view.add_argument(
        "--pose",
        choices=sorted(krang.POSES),
        help="Krang's pose shown without a result (default home); not with a result",
    )
    view.add_argument("--urdf", help="the robot of the result, from its URDF (default: Krang)")
    add_robot_options(view, motor_mount=False)
    view.add_argument(
        "--once",
        action="store_true",
        help="end the live viewer after playing (default: it stays up until closed with Ctrl-C)",
    )
    view.set_defaults(function=lambda args: _view(args, view))
    from krang.identify_command import add_parser as add_identify

    add_identify(commands, number)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the ``krang-dyn`` command on ``argv`` (default: ``sys.argv[1:]``); returns the exit status.

    A bad option exits with status 2 and argparse's usage message; an input found unusable while the
    command runs (a named krang-dyn error, a file that cannot be written) ends it with one line on
    stderr and status 2 (1 for the other named errors: a result that is not a usage mistake).
    """
    args = build_parser().parse_args(argv)
    name = " ".join(part for part in (args.command, getattr(args, "sweep", None)) if part)
    try:
        return args.function(args)
    except KrangDynError as error:
        print(f"krang-dyn {name}: {error}", file=sys.stderr)
        return 2 if isinstance(error, (InvalidInputError, URDFError)) else 1
    except BrokenPipeError:  # the reader stopped reading (`krang-dyn summary | head`): nothing to say
        # Python would complain again when it flushes stdout on the way out
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except OSError as error:  # a full disk, a folder that cannot be written
        where = f" {error.filename}" if getattr(error, "filename", None) else ""
        print(
            f"krang-dyn {name}: cannot write{where} ({error.strerror or error}): free some space or choose "
            "another output",
            file=sys.stderr,
        )
        return 2


if __name__ == "__main__":
    sys.exit(main())
