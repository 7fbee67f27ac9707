"""`handeye solve DATASET [--solver ...] [--method NAME|all] [--json] [--out RESULT.json]`."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

EPILOG = """examples:
  handeye solve my-set/
  handeye solve my-set/ --method all
  handeye solve my-set/ --solver robot-world --method SHAH --json > result.json
  handeye solve my-set/ --robot-noise-mm 0.2 --robot-noise-deg 0.02
  handeye solve calib_samples/ --method all --urdf --optical-to-body
  handeye export result.json --format urdf
"""


def add_parser(subparsers: Any) -> None:
    """Register the `solve` subcommand."""
    from handeye.cli.flags import add_calibration_flags, add_command, add_optical_to_body_flag

    parser = add_command(
        subparsers,
        "solve",
        help="calibrate a recorded data set",
        description=(
            "Detect the target, calibrate intrinsics when the data set has none, solve the "
            "hand-eye problem and report every quality measure."
        ),
        epilog=EPILOG,
    )
    parser.add_argument("dataset", help="data set folder (or its dataset.json)")
    add_calibration_flags(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON result document")
    parser.add_argument(
        "--urdf",
        action="store_true",
        help="print the URDF <origin> of every method and of the result, with their agreement",
    )
    add_optical_to_body_flag(parser, before="with --urdf: ")
    parser.add_argument("--out", help="also write the JSON result document to this file")
    parser.set_defaults(func=run)


def _fmt_pose(pose: Any) -> tuple[str, str]:
    import numpy as np

    t_mm = pose.translation * 1000.0
    rv = pose.rotvec
    angle = float(np.degrees(np.linalg.norm(rv)))
    axis = rv / np.linalg.norm(rv) if angle > 0 else np.array([0.0, 0.0, 1.0])
    return (
        f"({t_mm[0]:8.2f}, {t_mm[1]:8.2f}, {t_mm[2]:8.2f})",
        f"{angle:7.3f} deg about ({axis[0]:+.3f}, {axis[1]:+.3f}, {axis[2]:+.3f})",
    )


def _mount_lines(cal: Any, doc: dict[str, Any]) -> list[str]:
    """The result mount with its error bar, noise levels and rejected frames."""
    import numpy as np

    from handeye.geometry import rpy_from_matrix

    setup = cal.setup
    t_mm = cal.mount.translation * 1000.0
    rpy = np.degrees(rpy_from_matrix(cal.mount.rotation))
    std = doc.get("std")
    if std:
        # A null std: the parameter is not determined by the data (`unobservable`).
        st = [f"± {v:.2f}" if v is not None else "(not determined)" for v in std["translation_mm"]]
        sr = [f"{v:.3f}" if v is not None else "-" for v in std["rotation_deg"]]
        lines = [
            f"{setup.mount_name} ({cal.solver.value}): translation mm "
            f"x {t_mm[0]:.2f} {st[0]}, y {t_mm[1]:.2f} {st[1]}, z {t_mm[2]:.2f} {st[2]}",
            f"  rotation rpy deg {rpy[0]:.3f}, {rpy[1]:.3f}, {rpy[2]:.3f}; 1-sigma about x, y, z "
            f"{sr[0]}, {sr[1]}, {sr[2]} deg",
        ]
        for u in doc.get("unobservable", []):
            lines += [
                f"  not determined by the data ({doc.get('motion_class')} motion): "
                f"{u['parameter']}",
                f"    fix: {u['fix']}",
            ]
    else:
        lines = [
            f"{setup.mount_name} ({cal.solver.value}): translation mm "
            f"({t_mm[0]:.2f}, {t_mm[1]:.2f}, {t_mm[2]:.2f}), rotation rpy deg "
            f"({rpy[0]:.3f}, {rpy[1]:.3f}, {rpy[2]:.3f})"
        ]
    noise = doc.get("noise")
    if noise:
        est = set(noise.get("estimated", []))

        def tag(name: str) -> str:
            return "estimated" if name in est else "given"

        lines.append(
            f"  noise: corners {noise['pixel_px']:.3f} px ({tag('pixel_noise_px')}), robot "
            f"{noise['robot_translation_mm']:.3f} mm ({tag('robot_trans_noise_m')}) / "
            f"{noise['robot_rotation_deg']:.4f} deg ({tag('robot_rot_noise_rad')}); robot model "
            f"{doc.get('robot_model', {}).get('chosen', '-')}"
        )
    lines.extend(_kinematics_lines(doc.get("robot_calibration")))
    offset = doc.get("time_offset")
    if offset:
        lines.append(
            f"  time offset (camera clock minus robot clock): {1e3 * offset['seconds']:+.2f} ± "
            f"{1e3 * offset['std_seconds']:.2f} ms (robot poses at image time minus it; the "
            "error bars above include it)"
        )
    refinement = doc.get("refinement")
    if refinement:
        lines.append(
            f"  fit: {refinement['rmse_pixels']:.3f} px RMS, {refinement['iterations']} iterations, "
            f"{'converged' if refinement['success'] else 'NOT converged: ' + str(refinement['message'])}"
        )
    for frame in doc["frames"]:
        bundle = frame.get("bundle")
        if bundle and not bundle["used"]:
            lines.append(f"  rejected frame {frame['index']}: {bundle['message']}")
    return lines


def _kinematics_lines(block: dict[str, Any] | None) -> list[str]:
    """The arm's kinematic calibration (`robot_calibration`), in degrees and millimetres."""
    if not block:
        return []
    params = block.get("parameters") or []
    if not params:
        return [f"  kinematics ({block['model']}): nominal kept: {block.get('reason', '')}"]
    shown = []
    for p in params:
        joint, kind = p["name"].split(".", 1)
        if kind.endswith("_rad"):
            shown.append(
                f"{joint} {kind[:-4]} {math.degrees(p['value']):+.4f} ± {math.degrees(p['std']):.4f} deg"
            )
        else:
            shown.append(f"{joint} {kind[:-2]} {1e3 * p['value']:+.3f} ± {1e3 * p['std']:.3f} mm")
    return [
        f"  kinematics ({block['model']}): {block['kinematics']} calibrated, "
        f"{len(params)} corrections ({block.get('reason', '')})",
        *("    " + "; ".join(shown[k : k + 4]) for k in range(0, len(shown), 4)),
    ]


def render_table(cal: Any, doc: dict[str, Any]) -> str:
    """Human-readable report of a calibration."""
    from handeye.cli.output import format_table
    from handeye.io.results import agreement_words

    setup = cal.setup
    from handeye.cli.output import diagnosis_lines

    start = cal.start_method
    lines = []
    if cal.diagnosis:
        lines.extend(["diagnosis:", *(f"  {line}" for line in diagnosis_lines(cal.diagnosis)), ""])
    lines.append(
        f"setup: {setup.value}   result: {cal.result_label}"
        + (f"   start: {start.value}" if start is not None else "")
    )
    used = sum(1 for s in cal.frames if s.used)
    lines.append(f"frames: {used}/{len(cal.frames)} used")
    for s in cal.frames:
        if not s.used:
            lines.append(f"  frame {s.index}: not used — {s.reason}")
    if cal.camera is not None:
        c = cal.camera
        source = "calibrated from the data set" if cal.prepared.intrinsics else "given"
        extra = f", RMS {cal.prepared.intrinsics.rms_px:.3f} px" if cal.prepared.intrinsics else ""
        lines.append(
            f"camera ({source}{extra}): {c.width}x{c.height} fx {c.fx:.2f} fy {c.fy:.2f} "
            f"cx {c.cx:.2f} cy {c.cy:.2f}"
        )
    lines.append("")
    lines.extend(_mount_lines(cal, doc))
    lines.append("")
    rows = []
    for name, entry in doc["methods"].items():
        if entry["failed"] and setup.mount_name not in entry:
            rows.append([name, "FAILED", "", "", "", entry.get("reason", "")[:60]])
            continue
        from handeye.geometry import Pose

        pose = Pose.from_matrix(entry[setup.mount_name])
        t, r = _fmt_pose(pose)
        dev = (
            f"{entry.get('rotation_from_median_deg', 0.0):.3f} / "
            f"{entry.get('translation_from_median_mm', 0.0):.2f}"
            if "rotation_from_median_deg" in entry
            else ""
        )
        marker = "<- start" if cal.solver.refines else "<- result"
        status = (
            "FAILED: " + entry.get("reason", "")[:50]
            if entry["failed"]
            else (marker if cal.method and name == cal.method.value else "")
        )
        rows.append([name, t, r, dev, "", status])
    if cal.solver.refines:
        t, r = _fmt_pose(cal.mount)
        rows.append([cal.solver.value, t, r, "", "", "<- result"])
    lines.append(f"{setup.mount_name} per method and the result (translation mm, rotation):")
    lines.append(
        format_table(
            ["method", "translation (mm)", "rotation", "from median deg/mm", "", ""],
            rows,
        )
    )
    lines.append(f"agreement: {agreement_words(doc['agreement'])}")
    summary = doc["residuals"]["summary"]
    lines.append(
        f"target consistency ({setup.target_name} per frame vs mean): translation mean "
        f"{summary['translation_mean_mm']:.2f} mm, max {summary['translation_max_mm']:.2f} mm; "
        f"rotation mean {summary['rotation_mean_deg']:.3f} deg, max {summary['rotation_max_deg']:.3f} deg"
    )
    if cal.reprojection_rmse_px is not None:
        lines.append(f"reprojection through the robot chain: {cal.reprojection_rmse_px:.3f} px RMS")
    div = doc["diversity"]
    ct = div.get("translation_condition_number")
    lines.append(
        f"pose diversity: {div['n_poses']} poses, mean rotation between poses "
        f"{div.get('mean_rotation_angle_deg', 0.0):.1f} deg, translation condition number "
        f"{'inf' if ct is None and 'translation_condition_number' in div else (f'{ct:.2f}' if ct else '-')}"
    )
    lines.append(f"feedback: {div['feedback']}")
    for w in cal.warnings:
        lines.append(f"warning: {w}")
    lines.append("")
    lines.append(f"verdict: {cal.verdict}")
    return "\n".join(lines) + "\n"


def solve_folder(
    folder: Path, options: Any, *, progress: Callable[[int, int], None] | None = None
) -> Any:
    """Load and calibrate the data set in `folder` (the one library call, with these options).

    Returns:
        The calibration.
    """
    from handeye.calibration import calibrate_dataset
    from handeye.data import load_dataset

    return calibrate_dataset(load_dataset(folder), options, progress=progress)


def dataset_folder(value: str | Path) -> Path:
    """The data set folder named by an argument (the folder or its dataset.json)."""
    folder = Path(value)
    return folder.parent if folder.name == "dataset.json" else folder


def run(args: argparse.Namespace) -> int:
    """Solve a data set and print the table or JSON."""
    from handeye.cli.flags import calibration_options
    from handeye.cli.output import exit_status, print_json
    from handeye.cli.progress import progress_callback
    from handeye.files import check_output_file
    from handeye.io.results import calibration_document, write_result

    folder = dataset_folder(args.dataset)
    options = calibration_options(args)
    if args.out:
        check_output_file(args.out, name="--out")
    cal = solve_folder(folder, options, progress=progress_callback("detecting", args))
    if args.out:
        doc = write_result(folder, cal, path=Path(args.out))
    else:
        doc = calibration_document(cal, dataset=str(folder.resolve()))
    if args.urdf:
        from handeye.ros.urdf import urdf_report

        sys.stdout.write(urdf_report(doc, optical_to_body=args.optical_to_body))
    elif args.json:
        print_json(doc)
    else:
        sys.stdout.write(render_table(cal, doc))
    return exit_status(cal)


__all__ = []
