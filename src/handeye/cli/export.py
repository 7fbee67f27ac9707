"""`handeye export RESULT.json --format urdf|viam-frame|json [--optical-to-body]`."""

from __future__ import annotations

import argparse
import sys
from typing import Any

EPILOG = """examples:
  handeye export result.json --format urdf
  handeye export result.json --format urdf --optical-to-body --parent-link tool0
  handeye export result.json --format viam-frame --parent my-arm
"""


def add_parser(subparsers: Any) -> None:
    """Register the `export` subcommand."""
    parser = subparsers.add_parser(
        "export",
        help="print a result as a URDF origin, a Viam frame or JSON",
        description="Convert a handeye result (handeye solve --json) into a paste-ready frame.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("result", help="result JSON written by `handeye solve --json`")
    parser.add_argument(
        "--format", choices=("urdf", "viam-frame", "json"), default="urdf", help="output format"
    )
    parser.add_argument(
        "--optical-to-body",
        action="store_true",
        help="report the camera body frame instead of the optical frame (ROS convention)",
    )
    parser.add_argument("--parent-link", help="URDF parent link (default tool0 / base_link)")
    parser.add_argument(
        "--child-link", help="URDF child link (default camera_optical_frame / camera_link)"
    )
    parser.add_argument("--joint-name", default="camera_joint", help="URDF joint name")
    parser.add_argument("--parent", help="Viam frame parent (default: arm / world)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the export."""
    from handeye.cli._common import print_json
    from handeye.io.export import (
        load_result,
        optical_to_body,
        pose_json,
        urdf_joint,
        urdf_origin,
        viam_frame,
    )
    from handeye.setup import Setup

    doc = load_result(args.result)
    mount = optical_to_body(doc.mount) if args.optical_to_body else doc.mount
    eye_in_hand = doc.setup is Setup.EYE_IN_HAND
    if args.format == "urdf":
        parent = args.parent_link or ("tool0" if eye_in_hand else "base_link")
        child = args.child_link or (
            "camera_link" if args.optical_to_body else "camera_optical_frame"
        )
        sys.stdout.write(urdf_origin(mount) + "\n\n")
        sys.stdout.write(
            urdf_joint(mount, parent_link=parent, child_link=child, name=args.joint_name) + "\n"
        )
    elif args.format == "viam-frame":
        parent = args.parent or ("arm" if eye_in_hand else "world")
        print_json(viam_frame(mount, parent=parent))
    else:
        print_json({"setup": doc.setup.value, doc.setup.mount_name: pose_json(mount)})
    return 0
