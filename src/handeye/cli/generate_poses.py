"""`handeye generate-poses`: paste-ready Viam poses from the look-at sampler, with diagnostics.

`--plan random` reproduces the viam-labs/opencv module's `generate_poses` command (same
poses for the same bounds, look-at point, roll range, roll reference and seed). `--plan best`
draws `--max-attempts` candidates from the same sampler, keeps those from which the target is
predicted in view, and greedily picks the `--n` that most shrink the predicted mount
covariance (next-best-pose). The prediction assumes the camera looks along the flange +z from
the flange origin, a target of `--target-size-mm` centred on the look-at point and facing the
workspace, and the `--camera` intrinsics (default: 1280x720, 900 px focal length).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

EPILOG = """Values starting with '-' need the '=' form, e.g. --roll-range-deg=-90,90.

examples:
  handeye generate-poses --bounds 200,600,-300,300,200,500 --look-at 400,0,0 --seed 42
  handeye generate-poses --bounds 200,600,-300,300,200,500 --look-at 400,0,0 --n 15 \\
      --roll-range-deg=-90,90 --roll-reference 1,0,0 --json > poses.json
  handeye generate-poses --bounds 200,600,-300,300,250,500 --look-at 400,0,0 --plan best \\
      --max-attempts 300 --camera camera.json
"""

DEFAULT_N = 12
DEFAULT_TARGET_SIZE_MM = (250.0, 180.0)
PLAN_RANDOM = "random"
PLAN_BEST = "best"
TARGET_GRID = (7, 5)
"""Points per side of the grid that stands in for the target's corners in `--plan best`."""


def _floats(count: int, what: str) -> Any:
    def parse(text: str) -> list[float]:
        parts = [p.strip() for p in text.split(",")]
        try:
            values = [float(p) for p in parts]
        except ValueError:
            values = []
        if len(values) != count:
            msg = f"expected {what} ({count} comma-separated numbers), got {text!r}"
            raise argparse.ArgumentTypeError(msg)
        return values

    return parse


def _add_numbers(
    parser: Any,
    flag: str,
    metavar: str,
    *,
    unit: str = "",
    required: bool = False,
    default: list[float] | None = None,
    help_text: str,
) -> None:
    """Add an option of comma-separated numbers, one for each name in `metavar`."""
    what = f"{metavar} in {unit}" if unit else metavar
    parser.add_argument(
        flag,
        required=required,
        type=_floats(metavar.count(",") + 1, what),
        default=default,
        metavar=metavar,
        help=help_text,
    )


def add_parser(subparsers: Any) -> None:
    """Register the `generate-poses` subcommand."""
    from handeye.cli.flags import add_command

    parser = add_command(
        subparsers,
        "generate-poses",
        help="sample look-at calibration poses (Viam pose dicts) and diagnose them",
        description=(
            "Sample flange poses uniformly in a workspace box, each looking at a point with a "
            "random roll, and print them as Viam pose dicts (mm, orientation vector with theta "
            "in degrees) with the pose-diversity report."
        ),
        epilog=EPILOG,
    )
    _add_numbers(
        parser,
        "--bounds",
        "XMIN,XMAX,YMIN,YMAX,ZMIN,ZMAX",
        unit="mm",
        required=True,
        help_text="workspace box of flange positions in the base frame, mm",
    )
    _add_numbers(
        parser,
        "--look-at",
        "X,Y,Z",
        unit="mm",
        required=True,
        help_text="point every pose looks at (the target centre) in the base frame, mm",
    )
    parser.add_argument("--n", type=int, default=DEFAULT_N, help=f"poses (default {DEFAULT_N})")
    parser.add_argument("--seed", type=int, default=None, help="random seed (default: fresh)")
    _add_numbers(
        parser,
        "--roll-range-deg",
        "LO,HI",
        unit="degrees",
        help_text="roll about the look axis, degrees (default -180,180)",
    )
    _add_numbers(
        parser,
        "--roll-reference",
        "X,Y,Z",
        help_text="base-frame vector that anchors roll 0 (default: per-pose reference)",
    )
    parser.add_argument(
        "--max-attempts",
        type=int,
        default=None,
        metavar="N",
        help="candidates drawn for --plan best (default max(60, 10 * n)); --plan random "
        "draws exactly --n poses, as the reference module does",
    )
    parser.add_argument(
        "--plan",
        choices=(PLAN_RANDOM, PLAN_BEST),
        default=PLAN_RANDOM,
        help="random: the sampler's first n poses; best: next-best-pose selection",
    )
    parser.add_argument(
        "--camera",
        type=Path,
        default=None,
        metavar="FILE",
        help="camera JSON (width, height, K, dist) for --plan best",
    )
    _add_numbers(
        parser,
        "--target-size-mm",
        "W,H",
        unit="mm",
        default=list(DEFAULT_TARGET_SIZE_MM),
        help_text="target extent for --plan best, mm (default 250,180)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON document")
    parser.set_defaults(func=run)


def _sampling_block(args: argparse.Namespace, n_poses: int) -> dict[str, Any]:
    b = args.bounds
    block: dict[str, Any] = {
        "workspace_bounds": {
            "x": {"min": b[0], "max": b[1]},
            "y": {"min": b[2], "max": b[3]},
            "z": {"min": b[4], "max": b[5]},
        },
        "look_at_point": list(args.look_at),
        "n_poses": n_poses,
    }
    if args.max_attempts is not None:
        block["max_attempts"] = args.max_attempts
    if args.roll_range_deg is not None:
        block["roll_range_deg"] = list(args.roll_range_deg)
    if args.roll_reference is not None:
        block["roll_reference"] = list(args.roll_reference)
    if args.seed is not None:
        block["seed"] = args.seed
    return block


def _load_camera(path: Path | None) -> Any:
    from handeye.camera import CameraModel
    from handeye.errors import InvalidInputError

    if path is None:
        return CameraModel.from_focal(1280, 720, 900.0, 900.0, 639.5, 359.5)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        msg = f"--camera: expected a readable JSON file, got {path} ({err})"
        raise InvalidInputError(msg) from None
    if isinstance(data, dict) and "camera" in data and isinstance(data["camera"], dict):
        data = data["camera"]
    return CameraModel.from_dict(data, where=f"--camera {path}")


def _best_plan(args: argparse.Namespace, config: Any) -> tuple[list[Any], dict[str, Any]]:
    import numpy as np

    from handeye.choices import Setup
    from handeye.errors import InvalidInputError
    from handeye.geometry import Pose
    from handeye.planning.nbv import ViewGeometry, plan_next_best_poses
    from handeye.planning.sampler import sample_from_config
    from handeye.units import deg_from_rad, m_from_mm, mm_from_m

    n_candidates = args.max_attempts if args.max_attempts is not None else max(60, 10 * int(args.n))
    if n_candidates < args.n:
        msg = f"--max-attempts: expected >= --n ({args.n}) candidates, got {n_candidates}"
        raise InvalidInputError(msg)
    candidates = sample_from_config(config, rng=config.rng(), n_poses=n_candidates)
    # Assumed target: centred on the look-at point, facing the middle of the workspace.
    centre = 0.5 * (config.bounds.lower_m + config.bounds.upper_m)
    z = config.look_at_point_m - centre
    z = z / max(float(np.linalg.norm(z)), 1e-9)
    ref = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = ref - (ref @ z) * z
    x /= np.linalg.norm(x)
    target_pose = Pose(np.column_stack([x, np.cross(z, x), z]), config.look_at_point_m)
    w, h = (m_from_mm(v) for v in args.target_size_mm)
    gx, gy = np.meshgrid(
        np.linspace(-w / 2, w / 2, TARGET_GRID[0]), np.linspace(-h / 2, h / 2, TARGET_GRID[1])
    )
    points = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])
    geometry = ViewGeometry(
        setup=Setup.EYE_IN_HAND,
        camera=_load_camera(args.camera),
        object_points=points,
        mount=Pose.identity(),
        target_pose=target_pose,
    )
    plan = plan_next_best_poses(candidates, int(args.n), geometry=geometry)
    info = {
        "method": PLAN_BEST,
        "n_candidates": len(candidates),
        "candidate_indices": list(plan.indices),
        "predicted_mount_rotation_sigma_deg": deg_from_rad(plan.rotation_sigma_rad[-1]),
        "predicted_mount_translation_sigma_mm": mm_from_m(plan.translation_sigma_m[-1]),
    }
    return list(plan.poses), info


def run(args: argparse.Namespace) -> int:
    """Run `handeye generate-poses`; return the exit code."""
    from handeye.cli.output import format_table, print_json
    from handeye.errors import InvalidInputError
    from handeye.io.viam import parse_pose_sampling, poses_response
    from handeye.planning.sampler import sample_from_config

    if args.n < 1:
        msg = f"--n: expected >= 1 poses, got {args.n}"
        raise InvalidInputError(msg)
    config = parse_pose_sampling(_sampling_block(args, int(args.n)))
    if args.plan == PLAN_BEST:
        poses, plan_info = _best_plan(args, config)
    else:
        poses = list(sample_from_config(config, rng=config.rng()))
        plan_info = {"method": PLAN_RANDOM}
    plan_info["seed"] = config.seed
    document = poses_response(poses)
    document["plan"] = plan_info
    if args.json:
        print_json(document)
        return 0
    rows = [
        [
            str(i),
            *(f"{p[k]:.2f}" for k in ("x", "y", "z")),
            *(f"{p[k]:.4f}" for k in ("o_x", "o_y", "o_z")),
            f"{p['theta']:.2f}",
        ]
        for i, p in enumerate(document["poses"])
    ]
    out = sys.stdout
    out.write(
        format_table(["#", "x mm", "y mm", "z mm", "o_x", "o_y", "o_z", "theta deg"], rows) + "\n"
    )
    diversity = document["diversity"]
    c_t = diversity.get("translation_condition_number")
    out.write("\n")
    out.write(f"plan: {plan_info['method']}, seed {config.seed}\n")
    if "predicted_mount_translation_sigma_mm" in plan_info:
        out.write(
            "predicted mount sigma (camera on the flange +z): "
            f"{plan_info['predicted_mount_translation_sigma_mm']:.3f} mm, "
            f"{plan_info['predicted_mount_rotation_sigma_deg']:.4f} deg per axis\n"
        )
    if "mean_rotation_angle_deg" in diversity:
        out.write(f"mean inter-pose rotation: {diversity['mean_rotation_angle_deg']:.1f} deg\n")
    if "translation_condition_number" in diversity:
        out.write(f"translation condition number: {'inf' if c_t is None else f'{c_t:.2f}'}\n")
    if "axis_density_ratio" in diversity:
        out.write(f"axis density ratio: {diversity['axis_density_ratio']:.3f}\n")
    for warning in diversity["warnings"]:
        out.write(f"warning: {warning}\n")
    out.write(f"{diversity['feedback']}\n")
    return 0


__all__ = ["add_parser", "run"]
