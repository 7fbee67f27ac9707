"""`handeye diagnose DATASET|POSES.json [--json]`: pose-set diagnostics, no solving."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from handeye.errors import InvalidInputError

EPILOG = """examples:
  handeye diagnose my-set/
  handeye diagnose poses.json --json
  (poses.json: [{"x": 100, "y": 200, "z": 300, "o_x": 0, "o_y": 0, "o_z": 1, "theta": 0}, ...],
   millimetres and degrees, as Viam's compute_pose_diversity takes them)
"""


def add_parser(subparsers: Any) -> None:
    """Register the `diagnose` subcommand."""
    from handeye.cli.flags import add_command

    parser = add_command(
        subparsers,
        "diagnose",
        help="check a pose set before (or after) calibrating",
        description=(
            "Tsai-rule scores, translation condition number, rotation-axis density and "
            "plain-words feedback for the robot poses of a data set or a list of Viam poses."
        ),
        epilog=EPILOG,
    )
    parser.add_argument("source", help="data set folder / dataset.json, or a JSON list of poses")
    parser.add_argument("--json", action="store_true", help="print the diagnostics as JSON")
    parser.set_defaults(func=run)


def load_poses(source: str) -> list[Any]:
    """Robot poses of a data set, or of a JSON list of Viam poses (`[...]` or `{"poses": [...]}`)."""
    from handeye.data import load_dataset

    path = Path(source)
    if path.is_dir() or path.name == "dataset.json":
        return [f.base_T_flange for f in load_dataset(path).frames]
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        msg = f"'{source}': not found (expected a data set folder or a JSON list of poses)"
        raise InvalidInputError(msg) from None
    except json.JSONDecodeError as err:
        msg = f"'{source}': invalid JSON at line {err.lineno} column {err.colno}: {err.msg}"
        raise InvalidInputError(msg) from None
    if isinstance(data, dict) and "frames" in data and "format" in data:
        return [f.base_T_flange for f in load_dataset(path).frames]
    if isinstance(data, dict) and "poses" in data:
        data = data["poses"]
    if not isinstance(data, list):
        msg = f"'{source}': expected a list of poses or {{\"poses\": [...]}}, got {type(data).__name__}"
        raise InvalidInputError(msg)
    from handeye.io.viam import poses_from_viam_dicts

    return poses_from_viam_dicts(data, what=f"'{source}' poses")


def run(args: argparse.Namespace) -> int:
    """Print the diagnostics."""
    from handeye.cli.output import print_json
    from handeye.io.quality_json import diversity_to_dict
    from handeye.quality import compute_pose_diversity

    poses = load_poses(args.source)
    report = diversity_to_dict(compute_pose_diversity(poses))
    if args.json:
        print_json(report)
        return 0
    out = sys.stdout
    for key, value in report.items():
        if key in ("warnings", "feedback"):
            continue
        if isinstance(value, float):
            value = f"{value:.4g}"
        elif isinstance(value, list):
            value = "[" + ", ".join(f"{v:+.3f}" for v in value) + "]"
        elif value is None:
            value = "inf"
        out.write(f"{key:32s} {value}\n")
    for warning in report.get("warnings", []):
        out.write(f"warning: {warning}\n")
    out.write(f"feedback: {report.get('feedback', '')}\n")
    return 0
