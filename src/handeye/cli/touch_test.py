"""`handeye touch-test`: measure a calibration by touching tracked corners with a probe.

The viam-labs/opencv touch-test procedure (`handeye.viam.client.touch`) as a command: connect to the
machine (VIAM_MACHINE_ADDRESS, VIAM_MACHINE_API_KEY_ID, VIAM_MACHINE_API_KEY or `.env`),
optionally move to a scanning pose, read the bodies from the pose tracker, put them in the
world frame, and approach each from its pretouch pose (typed increments, or `--force-sense`).
Interactive by nature: it asks before collecting poses and before touching (`--yes` skips).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

DEFAULT_TOUCH_PROBE_LENGTH_MM = 113.0
DEFAULT_PRETOUCH_OFFSET_MM = 30.0
"""The reference module's README's default (its code used 150 mm at the commit the contract describes)."""
DEFAULT_VELOCITY_NORMAL = 25.0
DEFAULT_VELOCITY_SLOW = 10.0
DEFAULT_WORLD_FRAME = "world"
DEFAULT_FORCE_THRESHOLD_N = 10.0
DEFAULT_FORCE_CHECK_STEP_MM = 0.1
DEFAULT_FORCE_CHECK_DELAY_S = 0.05

EPILOG = """examples:
  handeye touch-test --arm-name ur20-modular --pose-tracker-name pose-tracker \\
      --motion-service-name motion --body-names corner_0 corner_1 corner_2 \\
      --probe-collision-frame touch-probe --allowed-collision-frames chessboard-obstacle \\
      --scanning-pose 100 200 300 0 0 1 0
  handeye touch-test ... --force-sense --force-threshold 8 --yes --json
"""


def add_parser(subparsers: Any) -> None:
    """Register the `touch-test` subcommand."""
    from handeye.cli.flags import add_command

    parser = add_command(
        subparsers,
        "touch-test",
        help="check a hand-eye calibration by touching tracked corners with a probe",
        description=(
            "Touch each tracked body with a probe on the arm and report how far the probe "
            "travelled from its pretouch pose: the difference from --pretouch-offset-mm is the "
            "calibration's error along the approach axis."
        ),
        epilog=EPILOG,
    )
    required = parser.add_argument_group("required")
    required.add_argument("--arm-name", required=True, help="name of the arm component")
    required.add_argument("--pose-tracker-name", required=True, help="name of the pose tracker")
    required.add_argument("--motion-service-name", required=True, help="name of the motion service")
    required.add_argument(
        "--body-names", nargs="+", required=True, help="bodies to touch, e.g. corner_0 corner_1"
    )
    required.add_argument(
        "--probe-collision-frame", required=True, help="collision frame of the touch probe"
    )
    required.add_argument(
        "--allowed-collision-frames",
        nargs="+",
        required=True,
        help="frames the probe may touch (e.g. the board's obstacle)",
    )
    parser.add_argument(
        "--touch-probe-length-mm",
        type=float,
        default=DEFAULT_TOUCH_PROBE_LENGTH_MM,
        help="probe length along the tool +Z axis, mm (default %(default)g)",
    )
    parser.add_argument(
        "--pretouch-offset-mm",
        type=float,
        default=DEFAULT_PRETOUCH_OFFSET_MM,
        help="gap left before touching, mm (default %(default)g)",
    )
    parser.add_argument(
        "--velocity-normal",
        type=float,
        default=DEFAULT_VELOCITY_NORMAL,
        help="arm speed between poses (arm do_command set_vel, default %(default)g)",
    )
    parser.add_argument(
        "--velocity-slow",
        type=float,
        default=DEFAULT_VELOCITY_SLOW,
        help="arm speed while touching (default %(default)g)",
    )
    parser.add_argument(
        "--world-frame", default=DEFAULT_WORLD_FRAME, help="world frame (default world)"
    )
    parser.add_argument(
        "--scanning-pose",
        type=float,
        nargs=7,
        metavar=("X", "Y", "Z", "O_X", "O_Y", "O_Z", "THETA"),
        help="pose (world frame, mm and degrees) from which the bodies are visible",
    )
    parser.add_argument(
        "--force-sense",
        action="store_true",
        help="approach in steps until the tool force changes (UR get_tcp_forces_tool) "
        "instead of typed increments",
    )
    parser.add_argument(
        "--force-threshold",
        type=float,
        default=DEFAULT_FORCE_THRESHOLD_N,
        help="force change that means contact, newtons (default %(default)g)",
    )
    parser.add_argument(
        "--force-check-step-mm",
        type=float,
        default=DEFAULT_FORCE_CHECK_STEP_MM,
        help="step between force checks, mm (default %(default)g)",
    )
    parser.add_argument(
        "--force-check-delay-s",
        type=float,
        default=DEFAULT_FORCE_CHECK_DELAY_S,
        help="wait before each force reading, seconds (default %(default)g)",
    )
    parser.add_argument("--yes", action="store_true", help="do not ask before collecting/touching")
    parser.add_argument("--json", action="store_true", help="print one JSON document")
    parser.set_defaults(func=run)


def _options(args: argparse.Namespace) -> Any:
    from handeye.viam.client.touch import TouchOptions

    return TouchOptions(
        arm_name=args.arm_name,
        pose_tracker_name=args.pose_tracker_name,
        motion_service_name=args.motion_service_name,
        body_names=tuple(args.body_names),
        probe_collision_frame=args.probe_collision_frame,
        allowed_collision_frames=tuple(args.allowed_collision_frames),
        touch_probe_length_mm=args.touch_probe_length_mm,
        pretouch_offset_mm=args.pretouch_offset_mm,
        velocity_normal=args.velocity_normal,
        velocity_slow=args.velocity_slow,
        world_frame=args.world_frame,
        scanning_pose=tuple(args.scanning_pose) if args.scanning_pose else None,
        force_threshold=args.force_threshold,
        force_check_step_mm=args.force_check_step_mm,
        force_check_delay_s=args.force_check_delay_s,
        force_sense=args.force_sense,
        confirm=not args.yes,
    )


def _say(line: str) -> None:
    sys.stderr.write(line + "\n")


async def _session(args: argparse.Namespace, options: Any) -> list[Any]:
    from pathlib import Path

    from viam.components.arm import Arm
    from viam.components.pose_tracker import PoseTracker
    from viam.services.motion import Motion

    from handeye.viam.client.connection import connect, connection_from_env
    from handeye.viam.client.touch import TouchTest

    machine = await connect(connection_from_env(search=(Path.cwd(),)))
    try:
        test = TouchTest(
            machine=machine,
            arm=Arm.from_robot(machine, options.arm_name),
            motion=Motion.from_robot(machine, options.motion_service_name),
            tracker=PoseTracker.from_robot(machine, options.pose_tracker_name),
            options=options,
            ask=input,
            say=_say,
        )
        return await test.run()
    finally:
        await machine.close()


def run(args: argparse.Namespace) -> int:
    """Run the touch test and print one line (or JSON) per body."""
    import asyncio

    from handeye.cli.output import format_table, print_json
    from handeye.viam.client.touch import summary

    options = _options(args)
    results = asyncio.run(_session(args, options))
    if args.json:
        print_json({"results": [r.as_dict() for r in results], "summary": summary(results)})
        return 0
    rows = [
        [
            r.body,
            "yes" if r.touched else "no",
            f"{r.travelled_mm:.2f}",
            "-" if r.error_mm is None else f"{r.error_mm:+.2f}",
            r.detail,
        ]
        for r in results
    ]
    sys.stdout.write(
        format_table(["body", "touched", "moved mm", "error mm", "detail"], rows) + "\n"
    )
    return 0


__all__ = ["add_parser", "run"]
