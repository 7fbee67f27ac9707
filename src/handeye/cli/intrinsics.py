"""`handeye intrinsics`: calibrate a camera's intrinsics from images of a target."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from handeye.camera.intrinsics import IntrinsicsResult

EPILOG = """examples:
  handeye intrinsics left*.jpg --target chessboard:9x6:0.025
  handeye intrinsics shots/*.png --target chessboard:8x6:0.0285 --json > camera.json
"""

DIST_NAMES = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4", "tx", "ty")
"""OpenCV's names of the distortion coefficients, in order."""


def add_parser(subparsers: Any) -> None:
    """Register the `intrinsics` subcommand."""
    from handeye.cli.flags import add_command

    parser = add_command(
        subparsers,
        "intrinsics",
        help="calibrate camera intrinsics from images of a target",
        description=(
            "Detect the target in every image, calibrate the camera (OpenCV calibrateCamera) "
            "and print K, distortion with standard deviations, and per-image errors."
        ),
        epilog=EPILOG,
    )
    parser.add_argument("images", nargs="+", metavar="IMAGE", help="image files")
    parser.add_argument(
        "--target",
        required=True,
        metavar="T",
        help="target spec, e.g. chessboard:9x6:0.025 (inner corners, square size in metres)",
    )
    parser.add_argument(
        "--n-dist",
        type=int,
        choices=(4, 5, 8, 12, 14),
        default=5,
        help="number of distortion coefficients (default 5: k1 k2 p1 p2 k3)",
    )
    parser.add_argument(
        "--workers", type=int, default=2, help="parallel detection workers (default 2)"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON document")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run `handeye intrinsics`; return the exit code."""
    from handeye.camera.intrinsics import (
        MIN_CORNERS_PER_VIEW,
        MIN_VIEWS,
        calibrate_intrinsics,
        select_views,
    )
    from handeye.cli.output import format_table, print_json
    from handeye.cli.progress import progress_callback
    from handeye.errors import InvalidInputError
    from handeye.targets import detect_images, parse_target

    quiet = bool(getattr(args, "quiet", False))
    target = parse_target(args.target)
    paths = [Path(p) for p in args.images]
    missing = [str(p) for p in paths if not p.is_file()]
    if missing:
        msg = f"images: expected existing files, got missing {', '.join(missing)}"
        raise InvalidInputError(msg)

    outcomes = detect_images(
        target, paths, workers=args.workers, progress=progress_callback("detecting", args)
    )
    selection = select_views(
        {o.index: o.detection for o in outcomes if o.detection is not None},
        {o.index: o.image_size for o in outcomes if o.image_size is not None},
        min_corners=max(MIN_CORNERS_PER_VIEW, int(target.min_corners)),
    )
    reasons = {o.index: o.reason or "target not found" for o in outcomes if o.detection is None}
    skipped = [
        (paths[i], reason) for i, reason in sorted({**reasons, **selection.rejected}.items())
    ]
    if not quiet:
        for path, reason in skipped:
            sys.stderr.write(f"skipped {path}: {reason}\n")
    if len(selection.detections) < MIN_VIEWS or selection.image_size is None:
        msg = (
            f"intrinsics: expected the target in at least {MIN_VIEWS} images, "
            f"found it in {len(selection.detections)} of {len(paths)}"
        )
        raise InvalidInputError(msg)
    result = calibrate_intrinsics(
        list(selection.detections.values()), selection.image_size, n_dist=args.n_dist
    )
    used_paths = [str(paths[i]) for i in selection.detections]

    if args.json:
        document: dict[str, Any] = {
            **result.camera.as_dict(),
            "rms_px": result.rms_px,
            "per_image_rms_px": list(result.per_image_rms_px),
            "images": used_paths,
            "std": result.std.as_dict(),
            "n_points": result.n_points,
            "skipped": [{"image": str(p), "reason": r} for p, r in skipped],
        }
        print_json(document)
    else:
        sys.stdout.write(_table(result, used_paths, format_table) + "\n")
    return 0


def _table(result: IntrinsicsResult, images: list[str], format_table: Any) -> str:
    camera, std = result.camera, result.std
    rows = [
        ["fx", f"{camera.fx:.3f}", f"{std.fx:.3f}"],
        ["fy", f"{camera.fy:.3f}", f"{std.fy:.3f}"],
        ["cx", f"{camera.cx:.3f}", f"{std.cx:.3f}"],
        ["cy", f"{camera.cy:.3f}", f"{std.cy:.3f}"],
    ]
    rows += [
        [name, f"{value:.6f}", f"{sigma:.6f}"]
        for name, value, sigma in zip(DIST_NAMES, camera.dist, std.dist, strict=False)
    ]
    worst = max(range(len(images)), key=lambda i: result.per_image_rms_px[i])
    per_image = [
        [image, f"{rms:.4f}", "worst" if i == worst else ""]
        for i, (image, rms) in enumerate(zip(images, result.per_image_rms_px, strict=True))
    ]
    header = (
        f"camera {camera.width}x{camera.height}: {result.n_images} images, "
        f"{result.n_points} corners, RMS {result.rms_px:.4f} px"
    )
    return "\n\n".join(
        [
            header,
            format_table(["parameter", "value", "± std"], rows),
            format_table(["image", "rms_px", ""], per_image),
        ]
    )


__all__ = ["add_parser", "run"]
