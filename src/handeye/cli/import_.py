"""`handeye import KIND SOURCE OUT_DIR`: convert another tool's data set into a handeye data set."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from handeye.dataset import Dataset

EPILOG = """examples:
  handeye import tabb DS1/ my-set/
  handeye import rwhe kuka_1/ kuka-set/ --target chessboard:9x6:0.02 --copy-images
  handeye import npz calib_samples.npz npz-set/
  handeye import industrial-calibration test_set_charuco/ ic-set/
  handeye solve my-set/
"""

KINDS = {
    "tabb": "Tabb & Ahmad Yousef RWHE folder (robot_cali.txt, imageNN.png)",
    "rwhe": "RWHE-Calib / KUKA folder (RobotPosesVec.txt, NN.png); needs --target",
    "npz": "arm-demos calib_samples.npz (pose-only samples)",
    "industrial-calibration": "ros-industrial industrial_calibration cal_data.yaml",
}


def add_parser(subparsers: Any) -> None:
    """Register the `import` subcommand and its `tabb`, `rwhe`, `npz`, ... sub-subcommands."""
    parser = subparsers.add_parser(
        "import",
        help="convert another tool's data set into a handeye data set",
        description=(
            "Read a data set in another tool's layout and write OUT_DIR/dataset.json "
            "(format handeye.dataset/1). Images are referenced by a path relative to OUT_DIR, "
            "or copied unchanged with --copy-images."
        ),
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    kinds = parser.add_subparsers(dest="import_kind", metavar="KIND", required=True)
    for kind, help_text in KINDS.items():
        sub = kinds.add_parser(
            kind,
            help=help_text,
            description=f"Import a {help_text}.",
            epilog=EPILOG,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        sub.add_argument("source", metavar="SOURCE", help="source folder or file")
        sub.add_argument("out_dir", metavar="OUT_DIR", help="folder to write dataset.json into")
        sub.add_argument(
            "--target",
            required=kind == "rwhe",
            metavar="T",
            help="target spec where the source does not say (overrides it otherwise), "
            "e.g. chessboard:9x6:0.025",
        )
        sub.add_argument(
            "--setup",
            choices=("eye-in-hand", "eye-to-hand"),
            help="camera mounting (default: from the source, else eye-in-hand)",
        )
        if kind != "npz":
            sub.add_argument(
                "--copy-images",
                action="store_true",
                help="copy the images into OUT_DIR/images/ instead of referencing them",
            )
        if kind == "industrial-calibration":
            sub.add_argument(
                "--use-given-intrinsics",
                action="store_true",
                help="store the file's distortion-free intrinsics as the camera model "
                "(default: leave them out and calibrate intrinsics from the images)",
            )
        sub.add_argument("--json", action="store_true", help="print one JSON document")
        sub.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run `handeye import`; return the exit code."""
    from pathlib import Path

    from handeye.cli._common import print_json
    from handeye.io import import_dataset
    from handeye.targets import parse_target

    target = parse_target(args.target) if args.target else None
    out_dir = Path(args.out_dir)
    dataset = import_dataset(
        args.import_kind,
        args.source,
        out_dir,
        target=target,
        setup=args.setup,
        copy_images=bool(getattr(args, "copy_images", False)),
        use_given_intrinsics=bool(getattr(args, "use_given_intrinsics", False)),
    )
    written = out_dir / "dataset.json"
    if args.json:
        print_json(summary_document(dataset, args.import_kind, args.source, str(written)))
    else:
        sys.stdout.write(summary_text(dataset, args.import_kind, args.source, str(written)) + "\n")
    return 0


def _kind_counts(dataset: Dataset) -> dict[str, int]:
    counts: dict[str, int] = {}
    for frame in dataset.frames:
        counts[frame.kind.value] = counts.get(frame.kind.value, 0) + 1
    return counts


def _describe_target(dataset: Dataset) -> str:
    target = dataset.target
    if target is None:
        return "no target (pose-only frames)"
    describe = getattr(target, "describe", None)  # the concrete targets have one
    if callable(describe):
        return str(describe())
    spec = target.as_dict()
    fields = ", ".join(f"{k} {v}" for k, v in spec.items() if k != "type")
    return f"{spec.get('type', '?')} ({fields})"


def summary_document(dataset: Dataset, kind: str, source: str, written: str) -> dict[str, Any]:
    """The import summary as one JSON-able document."""
    return {
        "imported": kind,
        "source": source,
        "written": written,
        "n_frames": len(dataset.frames),
        "frame_kinds": _kind_counts(dataset),
        "setup": dataset.setup.value,
        "target": dataset.target.as_dict() if dataset.target is not None else None,
        "camera": dataset.camera.as_dict() if dataset.camera is not None else None,
        "warnings": list(dataset.meta.get("import", {}).get("warnings", [])),
    }


def summary_text(dataset: Dataset, kind: str, source: str, written: str) -> str:
    """The import summary as one paragraph."""
    kinds = ", ".join(f"{n} {k}" for k, n in _kind_counts(dataset).items())
    target = _describe_target(dataset)
    if dataset.camera is not None:
        camera = f"camera {dataset.camera.width}x{dataset.camera.height} intrinsics given"
    else:
        camera = "no camera model (intrinsics will be calibrated from the data)"
    return (
        f"Imported {len(dataset.frames)} frames ({kinds}) from {kind} source {source}: "
        f"{dataset.setup.value}, target {target}, {camera}. Written to {written}."
    )


__all__ = ["add_parser", "run", "summary_document", "summary_text"]
