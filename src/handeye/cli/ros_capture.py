"""`handeye-ros2-capture`: the command line of the ROS 2 capture node (`handeye.ros.capture`).

Press Enter to save a sample, `q` (then Enter) to quit; `--append` continues the session in
`--out`, `--solve` solves it at the end (with the calibration flags of `handeye calibrate`)
and writes `OUT/result.json`. The output folder and the flags are checked before ROS starts;
rclpy is imported only when the node runs (`handeye.ros.live`).
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

from handeye.choices import Setup
from handeye.errors import HandEyeError, InvalidInputError
from handeye.ros.capture import (
    DEFAULT_JOINT_STATES_TOPIC,
    PROG,
    CaptureConfig,
    RosBackend,
    check_guided,
    check_out_dir,
    guide,
    record,
)
from handeye.session import SESSION_FILE, load_session


def build_parser() -> argparse.ArgumentParser:
    """The command line of `handeye-ros2-capture`."""
    from handeye.cli.calibrate import add_goal_flags
    from handeye.cli.flags import add_calibration_flags

    parser = argparse.ArgumentParser(
        prog=PROG,
        description=(
            "Record hand-eye samples from a running ROS 2 system into a handeye session "
            "folder: press Enter to save a sample (keep the arm still), q to quit. With "
            "--solve, solve it at the end as handeye calibrate does."
        ),
        epilog=(
            "examples:\n"
            f"  {PROG} --out calib-set --tracker-frame oakd_pro_camera_rgb_optical_frame_wrist "
            "--target-frame tag_20\n"
            f"  {PROG} --out calib-set --image-topic /camera/image_raw "
            "--camera-info-topic /camera/camera_info --target chessboard:9x6:0.025 --solve\n"
            f"  {PROG} --out calib-set ... --until-sigma-mm 0.1 --until-sigma-deg 0.01 --solve\n"
            f"  {PROG} --out calib-set --append ...   # continue the session\n"
            "  handeye solve calib-set/ --method all"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--out", default="calib-set", help="session folder (default calib-set)")
    parser.add_argument("--base-frame", default="base_link", help="robot base TF frame")
    parser.add_argument("--flange-frame", default="tool0", help="robot tool TF frame")
    parser.add_argument("--tracker-frame", help="tracker camera frame (pose-only samples)")
    parser.add_argument("--target-frame", help="target frame the tracker publishes, e.g. tag_20")
    parser.add_argument("--image-topic", help="sensor_msgs/Image or CompressedImage topic")
    parser.add_argument("--camera-info-topic", help="sensor_msgs/CameraInfo topic")
    parser.add_argument(
        "--joint-states-topic",
        default=DEFAULT_JOINT_STATES_TOPIC,
        help=f"sensor_msgs/JointState topic (default {DEFAULT_JOINT_STATES_TOPIC}; '' for none)",
    )
    parser.add_argument(
        "--joint-names", help="comma-separated joint names in kinematic order (default: as sent)"
    )
    parser.add_argument(
        "--robot-model", help="built-in arm model stored in the data set (ur5e, panda, ...)"
    )
    parser.add_argument(
        "--target", help="target spec (with --image-topic), e.g. chessboard:9x6:0.025"
    )
    parser.add_argument(
        "--setup", choices=("eye-in-hand", "eye-to-hand"), default="eye-in-hand", help="mounting"
    )
    parser.add_argument("--append", action="store_true", help="continue the session in --out")
    parser.add_argument(
        "--solve", action="store_true", help="solve the folder at the end and write result.json"
    )
    parser.add_argument(
        "--plan",
        choices=("operator", "adaptive"),
        default="operator",
        help="operator: you choose every pose; adaptive: before each prompt, print the pose "
        "the adaptive plan suggests from the solve of the samples so far (needs a goal; "
        "images of the target)",
    )
    add_goal_flags(parser, cap="the operator may still quit earlier")
    add_calibration_flags(parser)
    return parser


def config_from_args(args: argparse.Namespace) -> CaptureConfig:
    """Build the capture configuration from parsed arguments.

    Raises:
        InvalidInputError: If the arguments are inconsistent or the target spec is invalid.
    """
    from handeye.targets import parse_target

    if args.image_topic is None and (args.tracker_frame is None or args.target_frame is None):
        msg = "expected --image-topic, or --tracker-frame with --target-frame"
        raise InvalidInputError(msg)
    if args.camera_info_topic is not None and args.image_topic is None:
        msg = "--camera-info-topic needs --image-topic"
        raise InvalidInputError(msg)
    if args.image_topic is not None and not args.target:
        msg = "--target: required with --image-topic (e.g. chessboard:9x6:0.025)"
        raise InvalidInputError(msg)
    names = getattr(args, "joint_names", None)
    return CaptureConfig(
        out_dir=Path(args.out),
        base_frame=args.base_frame,
        flange_frame=args.flange_frame,
        tracker_frame=args.tracker_frame,
        target_frame=args.target_frame,
        setup=Setup.parse(args.setup),
        target=parse_target(args.target) if args.target else None,
        append=bool(args.append),
        image_topic=args.image_topic,
        camera_info_topic=args.camera_info_topic,
        joint_states_topic=getattr(args, "joint_states_topic", DEFAULT_JOINT_STATES_TOPIC) or None,
        joint_names=tuple(n.strip() for n in names.split(",") if n.strip()) if names else None,
        robot_model=getattr(args, "robot_model", None),
    )


def solve_options(args: argparse.Namespace, config: CaptureConfig) -> Any:
    """The calibration options of `--solve` (checked before anything is recorded).

    Raises:
        InvalidInputError: If a flag is invalid, or the solver needs corners and the node
            records tracked poses only.
    """
    from handeye.cli.flags import calibration_options

    options = calibration_options(args)
    if args.solve and options.solver.needs_corners and config.image_topic is None:
        msg = (
            f"--solver {options.solver.value}: expected images of the target (--image-topic), "
            "got tracked poses only; use --solver bundle or opencv"
        )
        raise InvalidInputError(msg)
    return options


def goal_rule(args: argparse.Namespace, config: CaptureConfig, options: Any) -> Any:
    """The rule of `--until-sigma-mm/-deg` or `--until-error-mm` (else an appended session's).

    None without a goal.

    Raises:
        InvalidInputError: If a goal is invalid or the solver reports no 1-sigma.
    """
    from handeye.cli.calibrate import stop_rule

    stored = None
    if config.append and (config.out_dir / SESSION_FILE).exists():
        stored = load_session(config.out_dir).stop_when
    return stop_rule(args, options, stored=stored)


def solve_session(
    folder: Path, options: Any, stdout: TextIO, *, rule: Any = None
) -> dict[str, Any]:
    """Solve the session folder through `calibrate_dataset` and write `result.json`.

    With a stopping rule, its last solve of these frames is the result (and the result
    says whether the goal was reached, with the advice when not).

    Raises:
        NotEnoughFramesError: With fewer than 3 samples.
    """
    from handeye.calibration import require_frames
    from handeye.cli.solve import render_table, solve_folder
    from handeye.data import load_dataset
    from handeye.io.results import write_result
    from handeye.session.stopping import goal_report

    n_frames = len(load_dataset(folder).frames)
    require_frames(n_frames, n_total=n_frames, what="samples")
    cal = None if rule is None else rule.calibration_for(folder, n_frames)
    if cal is None:
        cal = solve_folder(folder, options)
    extra = None
    if rule is not None:
        check = load_session(folder).goal_check
        extra = {"goal": goal_report(rule.goal, check, cal, n_frames)}
        stdout.write("".join(f"{line}\n" for line in extra["goal"]["advice"]))
    doc = write_result(folder, cal, extra=extra)
    stdout.write(render_table(cal, doc))
    stdout.write(f"wrote {folder / 'result.json'}\n")
    return doc


def _run_node(  # pragma: no cover - ROS
    config: CaptureConfig, options: Any, solve: bool, rule: Any, guided: bool
) -> int:
    backend = RosBackend.open(config, stdin=sys.stdin, stdout=sys.stdout)
    try:
        guide(backend, rule, guided)
        record(backend, stop_rule=rule)
    finally:
        backend.close()
    if solve:
        solve_session(config.out_dir, options, sys.stdout, rule=rule)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the capture node; return the exit code (1 on a handeye error or without ROS 2)."""
    from handeye.ros.live import rclpy_available

    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        config = config_from_args(args)
        options = solve_options(args, config)
        check_out_dir(config)
        rule = goal_rule(args, config, options)
        check_guided(rule, args.plan == "adaptive", images=config.image_topic is not None)
    except HandEyeError as err:
        sys.stderr.write(f"{PROG}: error: {' '.join(str(err).split())}\n")
        return 1
    if not rclpy_available():
        sys.stderr.write(
            f"{PROG}: error: rclpy is not available; source your ROS 2 setup "
            "(e.g. /opt/ros/humble/setup.bash) and run again\n"
        )
        return 1
    try:  # pragma: no cover - needs ROS
        return _run_node(config, options, bool(args.solve), rule, args.plan == "adaptive")
    except HandEyeError as err:  # pragma: no cover - needs ROS
        sys.stderr.write(f"{PROG}: error: {' '.join(str(err).split())}\n")
        return 1
    except KeyboardInterrupt:  # pragma: no cover - needs ROS
        sys.stderr.write(f"{PROG}: interrupted; continue with --append\n")
        return 130


__all__ = [
    "build_parser",
    "config_from_args",
    "goal_rule",
    "main",
    "solve_options",
    "solve_session",
]
