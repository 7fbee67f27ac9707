"""`handeye export RESULT.json --format FORMAT [--optical-to-body]`.

Formats: urdf, viam-frame, json, ros-static-tf (static_transform_publisher arguments, the ROS 2
command, optionally a ROS 2 launch file), easy-handeye-yaml, moveit-samples (the data set's
robot and target poses in moveit_calibration's samples YAML), urdf-calibration (the arm's
kinematic calibration as URDF joint origins; `ur_description`'s calibration YAML for UR arms).

Outputs check what they hand on. A result whose verdict is FAIL is refused (exit 3) unless
`--force`. A mount parameter the data did not determine (the result's `unobservable`, e.g. a
SCARA's height) is not handed on as a number: the export is refused with exit 3, naming it and
its fix, unless `--allow-undetermined`; then URDF / ROS / YAML outputs carry a comment per
parameter and `json` an `undetermined` list (viam-frame: a warning on stderr).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

EPILOG = """examples:
  handeye export result.json --format urdf
  handeye export result.json --format urdf --optical-to-body --parent-link tool0
  handeye export result.json --format viam-frame --parent my-arm
  handeye export result.json --format ros-static-tf --launch-file camera_tf.launch.py
  handeye export result.json --format easy-handeye-yaml --tracking-marker-frame tag_20
  handeye export result.json --format moveit-samples > samples.yaml
  handeye export my-set/ --format moveit-samples > samples.yaml
  handeye export result.json --format urdf-calibration > my_robot_calibration.yaml
"""

FORMATS = (
    "urdf",
    "viam-frame",
    "json",
    "ros-static-tf",
    "easy-handeye-yaml",
    "moveit-samples",
    "urdf-calibration",
)


FORMAT_ONLY_FLAGS = (
    ("--launch-file", "launch_file", ("ros-static-tf",)),
    ("--namespace", "namespace", ("easy-handeye-yaml",)),
    ("--robot-effector-frame", "robot_effector_frame", ("easy-handeye-yaml",)),
    ("--dataset", "dataset", ("moveit-samples",)),
    ("--parent", "parent", ("viam-frame",)),
)
"""Flags (without a default) that only one format reads: given with another, refused."""


def add_parser(subparsers: Any) -> None:
    """Register the `export` subcommand."""
    from handeye.cli.flags import add_command, add_optical_to_body_flag

    parser = add_command(
        subparsers,
        "export",
        help="print a result as a URDF origin, a Viam frame, ROS formats or JSON",
        description=(
            "Convert a handeye result (handeye solve --json) into a paste-ready frame. "
            "moveit-samples exports the robot and target poses of the result's data set "
            "(or of a data set folder given instead of the result)."
        ),
        epilog=EPILOG,
    )
    parser.add_argument("result", help="result JSON written by `handeye solve --json`")
    parser.add_argument("--format", choices=FORMATS, default="urdf", help="output format")
    add_optical_to_body_flag(parser, after=" (ROS convention)")
    parser.add_argument("--parent-link", help="URDF / TF parent frame (default tool0 / base_link)")
    parser.add_argument(
        "--child-link",
        help="URDF / TF child frame (default camera_optical_frame / camera_link)",
    )
    parser.add_argument("--joint-name", default="camera_joint", help="URDF joint name")
    parser.add_argument("--parent", help="Viam frame parent (default: arm / world)")
    ros = parser.add_argument_group("ROS formats")
    ros.add_argument(
        "--launch-file",
        metavar="PATH",
        help="ros-static-tf: also write a ROS 2 Python launch file publishing the transform",
    )
    ros.add_argument(
        "--robot-base-frame", default="base_link", help="easy-handeye-yaml (default base_link)"
    )
    ros.add_argument(
        "--robot-effector-frame",
        help="easy-handeye-yaml (default: --parent-link for eye-in-hand, else tool0)",
    )
    ros.add_argument(
        "--tracking-marker-frame",
        default="marker",
        help="easy-handeye-yaml: the target's TF frame (default marker)",
    )
    ros.add_argument("--namespace", help="easy-handeye-yaml calibration namespace")
    ros.add_argument(
        "--dataset",
        metavar="DIR",
        help="moveit-samples: the data set (default: the one the result names)",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="export a result whose verdict is FAIL (refused by default, exit 3)",
    )
    parser.add_argument(
        "--allow-undetermined",
        action="store_true",
        help="export a mount the data did not fully determine (refused by default, exit 3); "
        "the output marks the undetermined parameters",
    )
    parser.set_defaults(func=run)


def undetermined_mount(raw: Any, mount_name: str) -> list[dict[str, Any]]:
    """The result's `unobservable` entries that are mount parameters (the data left them open)."""
    entries = raw.get("unobservable") if isinstance(raw, dict) else None
    return [
        dict(u)
        for u in entries or []
        if isinstance(u, dict) and str(u.get("parameter", "")).startswith(f"{mount_name}.")
    ]


def _refuses_fail(doc: Any, args: argparse.Namespace) -> bool:
    """True (and says why on stderr) when the result's verdict is FAIL and `--force` is not given."""
    verdict = doc.raw.get("verdict")
    if args.force or not isinstance(verdict, dict) or verdict.get("level") != "FAIL":
        return False
    text = " ".join(str(verdict.get("text", "FAIL")).split())
    sys.stderr.write(
        f"handeye: export refused: the result's verdict is {text}\n"
        "handeye: fix what the diagnosis names and solve again, or pass --force to export it "
        "anyway\n"
    )
    return True


def _open_parameters(doc: Any, args: argparse.Namespace) -> dict[str, str] | None:
    """Each undetermined mount parameter and the line naming it; None when the export is refused.

    Refused (the lines go to stderr) unless `--allow-undetermined`; then the lines mark them.
    """
    lines = {
        str(u["parameter"]): (
            f"{u['parameter']} was NOT DETERMINED by the data "
            f"({u.get('why', 'no motion fixes it')}); its value is held at {u.get('held_at')}, "
            f"not measured; fix: {u.get('fix', '-')}"
        )
        for u in undetermined_mount(dict(doc.raw), doc.setup.mount_name)
    }
    if lines and not args.allow_undetermined:
        for line in lines.values():
            sys.stderr.write(f"handeye: export refused: {line}\n")
        sys.stderr.write(
            "handeye: solve again with the fix, or pass --allow-undetermined to export the "
            "mount with these parameters marked\n"
        )
        return None
    return lines


def _frames(args: argparse.Namespace, eye_in_hand: bool) -> tuple[str, str]:
    parent = args.parent_link or ("tool0" if eye_in_hand else "base_link")
    child = args.child_link or ("camera_link" if args.optical_to_body else "camera_optical_frame")
    return parent, child


def _is_dataset(path: Path) -> bool:
    if path.is_dir():
        return True
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and data.get("format") == "handeye.dataset/1"


def _moveit_samples(args: argparse.Namespace) -> str:
    from handeye.calibration.prepare import prepare_dataset
    from handeye.choices import FrameKind
    from handeye.data import load_dataset
    from handeye.errors import InvalidInputError
    from handeye.io.exporters.ros import moveit_samples_yaml
    from handeye.io.results import load_result

    source = Path(args.result)
    if args.dataset:
        folder = Path(args.dataset)
    elif _is_dataset(source):
        folder = source
    else:
        doc = load_result(source)
        named = doc.raw.get("dataset")
        if not named:
            msg = f"result file '{source}': no 'dataset' path recorded; pass --dataset DIR"
            raise InvalidInputError(msg)
        folder = Path(str(named))
    dataset = load_dataset(folder)
    if all(f.kind is FrameKind.POSE for f in dataset.frames):
        robot = [f.base_T_flange for f in dataset.frames]
        tracked = [f.camera_T_target for f in dataset.frames if f.camera_T_target is not None]
    else:
        prepared = prepare_dataset(dataset)
        robot, tracked = list(prepared.base_T_flange), list(prepared.camera_T_target)
    return moveit_samples_yaml(robot, tracked)


def _urdf_calibration(args: argparse.Namespace) -> str | None:
    from handeye.errors import InvalidInputError
    from handeye.io.exporters.kinematics import calibrated_arm, kinematics_yaml
    from handeye.io.results import load_result

    doc = load_result(args.result)
    if _refuses_fail(doc, args):
        return None
    block = doc.raw.get("robot_calibration")
    if block is None:
        msg = (
            f"result file '{args.result}': no robot_calibration (the data set needs a 'robot' "
            "and every frame's 'joints_rad', solved with --solver bundle)"
        )
        raise InvalidInputError(msg)
    if not block.get("parameters"):
        msg = (
            f"result file '{args.result}': robot_calibration kept the nominal kinematics "
            f"({block.get('reason', 'no correction chosen')}); there is no calibration to export"
        )
        raise InvalidInputError(msg)
    arm = calibrated_arm(block, where=f"result file '{args.result}': robot_calibration")
    return kinematics_yaml(arm, model_name=str(block.get("model", "arm")), source=str(args.result))


def run(args: argparse.Namespace) -> int:
    """Print the export."""
    from handeye.cli.output import FAIL_EXIT, print_json
    from handeye.errors import InvalidInputError
    from handeye.files import atomic_write_text, check_output_file

    for flag, dest, formats in FORMAT_ONLY_FLAGS:
        if getattr(args, dest) is not None and args.format not in formats:
            msg = f"{flag} applies to --format {' / '.join(formats)}, got --format {args.format}"
            raise InvalidInputError(msg)
    if args.launch_file:
        check_output_file(args.launch_file, name="--launch-file")
    if args.format == "moveit-samples":
        sys.stdout.write(_moveit_samples(args))
        return 0
    if args.format == "urdf-calibration":
        text = _urdf_calibration(args)
        if text is None:
            return FAIL_EXIT
        sys.stdout.write(text)
        return 0

    from handeye.choices import Setup
    from handeye.io.exporters.ros import (
        easy_handeye_yaml,
        ros2_static_transform_command,
        ros2_static_transform_launch,
        static_transform_arguments,
    )
    from handeye.io.exporters.urdf import optical_to_body, pose_json, urdf_joint, urdf_origin
    from handeye.io.results import load_result
    from handeye.io.viam import viam_frame

    doc = load_result(args.result)
    marks = None if _refuses_fail(doc, args) else _open_parameters(doc, args)
    if marks is None:
        return FAIL_EXIT
    if marks and args.format in ("viam-frame", "json"):
        for line in marks.values():
            sys.stderr.write(f"handeye: warning: {line}\n")
    elif marks:
        prefix = "<!-- " if args.format == "urdf" else "# "
        suffix = " -->" if args.format == "urdf" else ""
        sys.stdout.write("".join(f"{prefix}{line}{suffix}\n" for line in marks.values()))
    mount = optical_to_body(doc.mount) if args.optical_to_body else doc.mount
    eye_in_hand = doc.setup is Setup.EYE_IN_HAND
    if args.format == "urdf":
        parent, child = _frames(args, eye_in_hand)
        sys.stdout.write(urdf_origin(mount) + "\n\n")
        sys.stdout.write(
            urdf_joint(mount, parent_link=parent, child_link=child, name=args.joint_name) + "\n"
        )
    elif args.format == "viam-frame":
        parent = args.parent or ("arm" if eye_in_hand else "world")
        print_json(viam_frame(mount, parent=parent))
    elif args.format == "ros-static-tf":
        parent, child = _frames(args, eye_in_hand)
        positional = " ".join(static_transform_arguments(mount, parent=parent, child=child))
        sys.stdout.write(
            f"# {doc.setup.mount_name}: {parent} -> {child} (metres, quaternion x y z w)\n"
            f"# static_transform_publisher arguments (x y z qx qy qz qw parent child):\n"
            f"# {positional}\n"
            + ros2_static_transform_command(mount, parent=parent, child=child)
            + "\n"
        )
        if args.launch_file:
            text = ros2_static_transform_launch(
                mount, parent=parent, child=child, source=str(args.result)
            )
            atomic_write_text(Path(args.launch_file), text)
            sys.stderr.write(f"wrote the ROS 2 launch file {args.launch_file}\n")
    elif args.format == "easy-handeye-yaml":
        _, child = _frames(args, eye_in_hand)
        effector = args.robot_effector_frame or (
            args.parent_link if eye_in_hand and args.parent_link else "tool0"
        )
        base = args.robot_base_frame
        if not eye_in_hand and args.parent_link and args.robot_base_frame == "base_link":
            base = args.parent_link
        sys.stdout.write(
            easy_handeye_yaml(
                mount,
                setup=doc.setup,
                robot_base_frame=base,
                robot_effector_frame=effector,
                tracking_base_frame=child,
                tracking_marker_frame=args.tracking_marker_frame,
                namespace=args.namespace,
            )
        )
    else:
        out: dict[str, Any] = {"setup": doc.setup.value, doc.setup.mount_name: pose_json(mount)}
        if marks:
            out["undetermined"] = list(marks)
        print_json(out)
    return 0
