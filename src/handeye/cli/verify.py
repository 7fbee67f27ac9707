"""`handeye verify RESULT.json DATASET [--folds K] [--json]`: predict the target in new frames.

On another data set (verification poses) every frame's target is predicted through its
measured robot pose with the result; on the result's own data set the frames are predicted
honestly, each fold from a fit of the other folds with the result's options. The table shows
each frame's error in pixels and millimetres, then what the errors look like and what that
usually means (`handeye.validation.verify`), and a verdict: whether the errors are the size the
result's own fit makes expect (GOOD / CHECK / FAIL; FAIL exits 3: the result does not describe
these frames).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from collections.abc import Sequence

    from handeye.calibration.prepare import PreparedFrames
    from handeye.io.results import ResultDocument
    from handeye.validation.verify import Verification

DEFAULT_FOLDS = 5
"""Folds on the result's own data set (`handeye.validation.verify.DEFAULT_FOLDS`, not imported here:
building the parser must stay light)."""

EPILOG = """examples:
  handeye verify result.json my-set/                 (held-out: each fold from the others)
  handeye verify result.json verification-set/       (new poses, predicted with result.json)
  handeye verify result.json my-set/ --json > verification.json
"""


def add_parser(subparsers: Any) -> None:
    """Register the `verify` subcommand."""
    from handeye.cli.flags import add_command

    parser = add_command(
        subparsers,
        "verify",
        help="predict the target in frames the calibration did not fit",
        description=(
            "Predict each frame's target corners through its measured robot pose and compare "
            "with what the camera saw (pixels and millimetres); say what the errors point at "
            "(wrong TCP or flange frame, wrong units, kinematic error, loose mount, rolling "
            "shutter)."
        ),
        epilog=EPILOG,
    )
    parser.add_argument("result", help="result JSON (from `handeye solve --out`)")
    parser.add_argument("dataset", help="data set folder: the result's own, or verification poses")
    parser.add_argument(
        "--folds",
        type=int,
        default=DEFAULT_FOLDS,
        help=f"folds on the result's own data set (default {DEFAULT_FOLDS})",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON document")
    parser.add_argument(
        "--workers", type=int, default=2, help="detection threads and fold processes (default 2)"
    )
    parser.set_defaults(func=run)


def render_table(doc: dict[str, Any]) -> str:
    """Human-readable verification."""
    from handeye.cli.output import format_table

    def num(value: Any, fmt: str) -> str:
        return "-" if value is None else format(value, fmt)

    how = (
        f"held-out: {doc['folds']} folds, each predicted from a fit of the others"
        if doc["heldout"]
        else "predicted with the result (frames it did not fit)"
    )
    rows = [
        [
            str(f["index"]),
            num(f["rmse_px"], ".3f"),
            num(f["pnp_rmse_px"], ".3f"),
            f"{f['corner_error_mm']:.2f}",
            f"{f['rotation_error_deg']:.3f}",
        ]
        for f in doc["frames"]
    ]
    lines = [
        f"{len(doc['frames'])} frames, {how}",
        format_table(
            ["frame", "corners (px)", "PnP floor (px)", "target (mm)", "rotation (deg)"], rows
        ),
        f"all frames: corners {num(doc['rmse_px'], '.3f')} px RMS (PnP floor "
        f"{num(doc['pnp_floor_px'], '.3f')} px), target corners {doc['corner_rms_mm']:.2f} mm RMS",
    ]
    lines.extend(f"failed: {m}" for m in doc["failed_folds"])
    lines.extend(["", "symptoms ([x] seen; each with what it usually means):"])
    for symptom in doc["symptoms"]:
        seen = symptom["seen"]
        lines.append(f"[{'x' if seen else ' '}] {symptom['symptom']}: {symptom['measured']}")
        if seen:
            lines.append(f"    likely: {symptom['cause']}")
            if symptom["action"] != "-":
                lines.append(f"    do: {symptom['action']}")
    if "verdict" in doc:
        lines.extend(["", f"verdict: {doc['verdict']['text']}"])
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    """Verify a result on a data set and print the table or JSON."""
    from handeye.calibration.prepare import prepare_dataset
    from handeye.cli.output import FAIL_EXIT, print_json
    from handeye.cli.progress import progress_callback
    from handeye.cli.solve import dataset_folder
    from handeye.data import load_dataset
    from handeye.errors import InvalidInputError
    from handeye.io.options import options_from_values
    from handeye.io.results import fitted_residuals, load_result, verification_document
    from handeye.validation.verify import judge, verify_heldout

    result = load_result(args.result)
    folder = dataset_folder(args.dataset)
    dataset = load_dataset(folder)
    result.setup.require(dataset.setup, where="dataset", because="as the result was solved")
    prepared = prepare_dataset(
        dataset, workers=args.workers, progress=progress_callback("detecting", args)
    )
    own = result.raw.get("dataset")
    if own is not None and Path(str(own)).resolve() == folder.resolve():
        options = options_from_values(dict(result.raw.get("options") or {}))
        verification = verify_heldout(
            prepared,
            options,
            folds=int(args.folds),
            progress=progress_callback("verifying", args),
            processes=args.workers,
        )
    else:
        if result.target_pose is None:
            msg = f"{args.result}: no {result.setup.target_name} to predict the target with"
            raise InvalidInputError(msg)
        verification = _verify_foreign(prepared, result)
    trans, rot = fitted_residuals(result.raw)
    verdict = judge(verification, fitted_translation_m=trans, fitted_rotation_rad=rot)
    doc = verification_document(verification)
    doc["verdict"] = {
        "level": verdict.level.value,
        "text": verdict.text,
        "translation_ratio": verdict.translation_ratio,
        "rotation_ratio": verdict.rotation_ratio,
        "p_value": verdict.p_value,
    }
    doc["result"] = str(Path(args.result).resolve())
    doc["dataset"] = str(folder.resolve())
    if args.json:
        print_json(doc)
    else:
        sys.stdout.write(render_table(doc))
    return FAIL_EXIT if verdict.level.value == "FAIL" else 0


def _verify_foreign(prepared: PreparedFrames, result: ResultDocument) -> Verification:
    """Predict a data set's frames with a result fitted on other data.

    The frames' robot poses go through the result's calibrated kinematics with their joints;
    joints recovered by inverse kinematics (`PreparedFrames.joint_branches`) are tried on each
    configuration branch and the branch that predicts the corners best is kept (branches are
    numbered per data set, so the result's own choice does not carry over).
    """
    from handeye.io.exporters.kinematics import corrected_poses
    from handeye.validation.verify import verify_result

    assert result.target_pose is not None  # the caller checks
    calibration = result.raw.get("robot_calibration")
    candidates: list[Sequence[Sequence[float] | None]] = (
        [b.joints_rad for b in prepared.joint_branches] if calibration else []
    )
    tried = [
        verify_result(
            prepared,
            mount=result.mount,
            target_pose=result.target_pose,
            camera=prepared.camera,
            base_T_flange=corrected_poses(
                calibration, prepared.robot, prepared.base_T_flange, joints
            ),
            target_scale=result.target_scale,
        )
        for joints in (candidates or [prepared.joints_rad])
    ]
    return min(
        tried,
        key=lambda v: v.rmse_px if v.rmse_px is not None else v.corner_rms_m,
    )


__all__ = ["add_parser", "render_table", "run"]
