"""`handeye import KIND SOURCE OUT_DIR`: convert another tool's data set into a handeye data set."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from handeye.data import Dataset

EPILOG = """examples:
  handeye import tabb DS1/ my-set/
  handeye import rwhe kuka_1/ kuka-set/ --target chessboard:9x6:0.02 --copy-images
  handeye import npz calib_samples.npz npz-set/
  handeye import industrial-calibration test_set_charuco/ ic-set/
  handeye import moveit-samples samples.yaml moveit-set/
  handeye import streams hand.csv camera.csv stream-set/ --estimate-time-offset
  handeye import rosbag run.bag bag-set/ --base-frame base_link --flange-frame tool0 \
      --image-topic /camera/image_raw --camera-info-topic /camera/camera_info \
      --target chessboard:9x6:0.025
  handeye import rosbag run/ tag-set/ --base-frame base_link --flange-frame tool0 \
      --tracker-frame camera_optical_frame --target-frame tag_20
  handeye import rosbag run.bag moving-set/ --base-frame base_link --flange-frame tool0 \
      --image-topic /camera/image_raw --camera-info-topic /camera/camera_info \
      --target chessboard:9x6:0.025 --estimate-time-offset --exposure-ms 8
  handeye solve my-set/
"""

NO_COPY_IMAGES = ("npz", "rosbag", "moveit-samples", "streams")
"""Kinds without --copy-images (pose-only, or images always written by the importer)."""

KINDS = {
    "tabb": "Tabb & Ahmad Yousef RWHE folder (robot_cali.txt, imageNN.png)",
    "rwhe": "RWHE-Calib / KUKA folder (RobotPosesVec.txt, NN.png); needs --target",
    "npz": "arm-demos calib_samples.npz (pose-only samples)",
    "industrial-calibration": "ros-industrial industrial_calibration cal_data.yaml",
    "rosbag": "ROS 1 .bag or ROS 2 bag folder (TF + images or a tracker's TF); still moments, "
    "or all sharp frames with --estimate-time-offset",
    "moveit-samples": "moveit_calibration samples .yaml (pose-only samples)",
    "streams": "pair of timestamped pose stream CSVs, robot and camera (t, x, y, z, qx, qy, qz, qw)",
}


def add_parser(subparsers: Any) -> None:
    """Register the `import` subcommand and its `tabb`, `rwhe`, `npz`, ... sub-subcommands."""
    from handeye.cli.flags import add_command

    parser = add_command(
        subparsers,
        "import",
        help="convert another tool's data set into a handeye data set",
        description=(
            "Read a data set in another tool's layout and write OUT_DIR/dataset.json "
            "(format handeye.dataset/1). OUT_DIR must be new or empty (--force writes into a "
            "non-empty one, replacing its data set). Images inside OUT_DIR are referenced "
            "relative to it, others by absolute path; --copy-images copies them unchanged "
            "into OUT_DIR/images/, for a data set that can be moved or shared."
        ),
        epilog=EPILOG,
    )
    kinds = parser.add_subparsers(dest="import_kind", metavar="KIND", required=True)
    for kind, help_text in KINDS.items():
        sub = add_command(
            kinds,
            kind,
            help=help_text,
            description=f"Import a {help_text}.",
            epilog=EPILOG,
        )
        if kind == "streams":
            sub.add_argument("source", metavar="ROBOT.csv", help="robot pose stream CSV")
            sub.add_argument("camera_csv", metavar="CAMERA.csv", help="camera pose stream CSV")
        else:
            sub.add_argument("source", metavar="SOURCE", help="source folder or file")
        sub.add_argument("out_dir", metavar="OUT_DIR", help="folder to write dataset.json into")
        if kind != "streams":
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
        if kind == "rosbag":
            _add_rosbag_arguments(sub)
        if kind == "streams":
            _add_streams_arguments(sub)
        if kind in ("rosbag", "streams"):
            sub.add_argument(
                "--estimate-time-offset",
                action="store_true",
                help="keep the robot stream so that `handeye solve` estimates the clock offset "
                "between robot and camera with the mount"
                + ("" if kind == "streams" else "; frames taken while moving are kept too"),
            )
        if kind not in NO_COPY_IMAGES:
            sub.add_argument(
                "--copy-images",
                action="store_true",
                help="copy the images into OUT_DIR/images/ instead of referencing them "
                "(a self-contained data set, valid wherever the folder goes)",
            )
        if kind == "industrial-calibration":
            sub.add_argument(
                "--use-given-intrinsics",
                action="store_true",
                help="store the file's distortion-free intrinsics as the camera model "
                "(default: leave them out and calibrate intrinsics from the images)",
            )
        sub.add_argument(
            "--force",
            action="store_true",
            help="write into a non-empty OUT_DIR, replacing the data set it holds",
        )
        sub.add_argument("--json", action="store_true", help="print one JSON document")
        sub.set_defaults(func=run)


def _add_rosbag_arguments(sub: argparse.ArgumentParser) -> None:
    frames = sub.add_argument_group("TF frames and topics")
    frames.add_argument("--base-frame", required=True, help="robot base TF frame, e.g. base_link")
    frames.add_argument("--flange-frame", required=True, help="robot tool TF frame, e.g. tool0")
    frames.add_argument("--image-topic", help="sensor_msgs/Image or CompressedImage topic")
    frames.add_argument("--camera-info-topic", help="sensor_msgs/CameraInfo topic (intrinsics)")
    frames.add_argument(
        "--tracker-frame", help="tracker camera frame for pose-only frames, e.g. camera_optical"
    )
    frames.add_argument("--target-frame", help="frame the tracker publishes, e.g. tag_20")
    joints = sub.add_argument_group("joints (for kinematic calibration)")
    joints.add_argument(
        "--joint-states-topic", help="sensor_msgs/JointState topic, e.g. /joint_states"
    )
    joints.add_argument(
        "--joint-names",
        help="comma-separated joint names in kinematic order (default: the messages' order)",
    )
    joints.add_argument(
        "--robot-model",
        choices=("ur3e", "ur5e", "ur10e", "ur16e", "panda"),
        help="the arm, stored as the data set's robot",
    )
    still = sub.add_argument_group(
        "stillness (without --estimate-time-offset only still moments are imported)"
    )
    still.add_argument(
        "--still-speed-mm-s",
        type=float,
        default=1.0,
        help="largest flange speed counted as still, mm/s (default 1)",
    )
    still.add_argument(
        "--still-rotation-deg-s",
        type=float,
        default=0.1,
        help="largest flange angular speed counted as still, deg/s (default 0.1)",
    )
    still.add_argument(
        "--still-window-s",
        type=float,
        default=0.25,
        help="the robot must be still this long before and after a sample, s (default 0.25)",
    )
    still.add_argument(
        "--all-still-frames",
        action="store_true",
        help="keep every still sample (default: one per still moment)",
    )
    moving = sub.add_argument_group(
        "moving frames (with --estimate-time-offset every frame with TF is kept, unless blurred)"
    )
    moving.add_argument(
        "--exposure-ms",
        type=float,
        help="the camera's exposure time, ms: a frame is dropped when its corners move more "
        "than --max-blur-px during it (image speed estimated as focal length x (flange angular "
        "speed + flange speed / --target-distance-m)); default: no blur limit",
    )
    moving.add_argument(
        "--max-blur-px",
        type=float,
        default=1.0,
        help="largest corner motion during the exposure, px (default 1)",
    )
    moving.add_argument(
        "--target-distance-m",
        type=float,
        default=0.5,
        help="camera-to-target distance of the blur estimate, m (default 0.5)",
    )


def _add_streams_arguments(sub: argparse.ArgumentParser) -> None:
    # Defaults are resolved in `run` (the importer's constants): `--help` loads no numpy.
    sub.add_argument(
        "--robot-stream",
        choices=("base_T_flange", "flange_T_base"),
        default="base_T_flange",
        help="what the robot stream's poses are (default base_T_flange: the flange in the base)",
    )
    sub.add_argument(
        "--camera-stream",
        choices=("camera_T_target", "target_T_camera"),
        default="target_T_camera",
        help="what the camera stream's poses are (default target_T_camera: the camera in the "
        "target frame, as in ETH ASL's hand_eye_calibration data)",
    )
    sub.add_argument(
        "--max-frames",
        type=int,
        help="most frames imported; more camera rows are subsampled evenly, 0 keeps every "
        "row (default 300)",
    )
    sub.add_argument(
        "--max-gap-ms",
        type=float,
        help="longest robot stream gap interpolated over, ms; camera rows in longer gaps are "
        "dropped (default 100)",
    )


def _rosbag_options(args: argparse.Namespace) -> Any:
    from handeye.ros.bag import RosbagOptions, StillnessCriteria
    from handeye.units import m_from_mm, rad_from_deg, s_from_ms

    return RosbagOptions(
        base_frame=args.base_frame,
        flange_frame=args.flange_frame,
        image_topic=args.image_topic,
        camera_info_topic=args.camera_info_topic,
        tracker_frame=args.tracker_frame,
        target_frame=args.target_frame,
        stillness=StillnessCriteria(
            max_speed_m_per_s=m_from_mm(args.still_speed_mm_s),
            max_angular_speed_rad_per_s=rad_from_deg(args.still_rotation_deg_s),
            window_s=args.still_window_s,
        ),
        one_per_still_moment=not args.all_still_frames,
        joint_states_topic=args.joint_states_topic,
        joint_names=None
        if not args.joint_names
        else tuple(n.strip() for n in args.joint_names.split(",") if n.strip()),
        robot_model=args.robot_model,
        estimate_time_offset=args.estimate_time_offset,
        exposure_s=None if args.exposure_ms is None else s_from_ms(args.exposure_ms),
        max_blur_px=args.max_blur_px,
        target_distance_m=args.target_distance_m,
    )


def check_out_dir(out_dir: Path, *, force: bool, writes_images: bool) -> None:
    """Refuse, before any work, an OUT_DIR that cannot be written or holds something.

    Raises:
        InvalidInputError: If OUT_DIR (or its `images/`, when images are written) cannot be
            written, or it is a non-empty folder and `force` is not given.
    """
    from handeye.data import DATASET_FILE
    from handeye.errors import InvalidInputError
    from handeye.files import check_output_folder
    from handeye.io.importers.common import IMAGES_DIR

    check_output_folder(out_dir, name="OUT_DIR")
    if writes_images:
        check_output_folder(out_dir / IMAGES_DIR, name="OUT_DIR")
    if force or not out_dir.is_dir():
        return
    entries = list(out_dir.iterdir())
    if not entries:
        return
    if (out_dir / DATASET_FILE).is_file():
        msg = (
            f"OUT_DIR {out_dir}: expected a new or empty folder, got one holding a data set "
            f"({DATASET_FILE}); give --force to replace it"
        )
    else:
        msg = (
            f"OUT_DIR {out_dir}: expected a new or empty folder, got one holding "
            f"{len(entries)} entries; give --force to write the data set into it"
        )
    raise InvalidInputError(msg)


def run(args: argparse.Namespace) -> int:
    """Run `handeye import`; return the exit code."""
    from handeye.cli.output import print_json
    from handeye.targets import parse_target

    copy_images = bool(getattr(args, "copy_images", False))
    rosbag = args.import_kind == "rosbag"
    options = _rosbag_options(args) if rosbag else None
    target = parse_target(args.target) if getattr(args, "target", None) else None
    out_dir = Path(args.out_dir)
    check_out_dir(out_dir, force=args.force, writes_images=copy_images or rosbag)
    if args.import_kind == "streams":
        from handeye.data.streams import DEFAULT_MAX_GAP_S
        from handeye.io.importers.streams import DEFAULT_MAX_FRAMES, import_streams
        from handeye.units import s_from_ms

        dataset = import_streams(
            args.source,
            args.camera_csv,
            out_dir,
            setup=args.setup,
            robot_stream=args.robot_stream,
            camera_stream=args.camera_stream,
            estimate_time_offset=args.estimate_time_offset,
            max_frames=DEFAULT_MAX_FRAMES if args.max_frames is None else args.max_frames,
            max_gap_s=DEFAULT_MAX_GAP_S if args.max_gap_ms is None else s_from_ms(args.max_gap_ms),
        )
    elif options is not None:
        from handeye.ros.bag import import_rosbag  # the ROS layer: bags are not in handeye.io

        dataset = import_rosbag(
            args.source, out_dir, options=options, target=target, setup=args.setup
        )
    else:
        from handeye.io.importers import import_dataset

        dataset = import_dataset(
            args.import_kind,
            args.source,
            out_dir,
            target=target,
            setup=args.setup,
            copy_images=copy_images,
            use_given_intrinsics=bool(getattr(args, "use_given_intrinsics", False)),
        )
    written = out_dir / "dataset.json"
    if args.json:
        print_json(summary_document(dataset, args.import_kind, args.source, str(written)))
    else:
        text = summary_text(dataset, args.import_kind, args.source, str(written))
        counts = stillness_text(dataset) or streams_text(dataset)
        sys.stdout.write(text + "\n" + (counts + "\n" if counts else ""))
    return 0


def stillness_text(dataset: Dataset) -> str:
    """The rosbag importer's stillness criterion and counts as one line ('' for other kinds)."""
    from collections.abc import Mapping

    from handeye.units import deg_from_rad, mm_from_m

    info = dataset.meta.get("rosbag")
    if not isinstance(info, Mapping) or "counts" not in info:
        return ""
    crit, n = info["stillness"], info["counts"]
    if info.get("estimate_time_offset"):
        blur = info.get("blur")
        limit = (
            f"blurred frames dropped: corners moving over {blur['max_blur_px']:g} px in "
            f"{1e3 * blur['exposure_s']:g} ms, i.e. over "
            f"{deg_from_rad(blur['max_blur_px'] / blur['exposure_s'] / blur['focal_px']):.3g} "
            f"deg/s of rotation or "
            f"{mm_from_m(blur['max_blur_px'] / blur['exposure_s'] / blur['focal_px'] * blur['target_distance_m']):.3g} "
            f"mm/s at {blur['target_distance_m']:g} m"
            if blur
            else "blur not checked (give --exposure-ms and a camera_info topic)"
        )
        return (
            f"Moving frames kept (time offset to be estimated by `handeye solve`): kept "
            f"{n['kept']} of {n['samples']} samples: {n['no_tf']} without TF around their time, "
            f"{n['blurred']} blurred, {n['undecodable']} undecodable; {limit}."
        )
    per_moment = "one per still moment" if info.get("one_per_still_moment") else "every still one"
    return (
        f"Still moments: {n['still_moments']} (flange below "
        f"{mm_from_m(crit['max_speed_m_per_s']):g} mm/s and "
        f"{deg_from_rad(crit['max_angular_speed_rad_per_s']):g} deg/s within "
        f"+-{crit['window_s']:g} s of the sample); kept {n['kept']} of {n['samples']} samples "
        f"({per_moment}): skipped {n['moving']} while moving, {n['same_still_moment']} more of "
        f"the same still moments, {n['no_tf']} without TF around their time, "
        f"{n['undecodable']} undecodable."
    )


def streams_text(dataset: Dataset) -> str:
    """The streams importer's row counts as one line ('' for other kinds)."""
    from collections.abc import Mapping

    info = dataset.meta.get("streams")
    if not isinstance(info, Mapping) or "counts" not in info:
        return ""
    n = info["counts"]
    offset = (
        "the robot stream is kept in robot_stream.csv and `handeye solve` estimates the time offset"
        if info.get("estimate_time_offset")
        else "robot poses taken at the camera times as they are (no time offset estimated)"
    )
    return (
        f"Camera rows: kept {n['kept']} of {n['camera_rows']}: {n['outside_robot_stream']} "
        f"outside the robot stream's time span, {n['in_robot_gap']} in a robot stream gap "
        f"over {1e3 * info['max_gap_s']:g} ms, {n['repeated_stamps']} repeating a time, "
        f"{n['subsampled_out']} left out to keep at most {info['max_frames']} frames "
        f"(--max-frames); {offset}."
    )


_KIND_LABELS = {
    "image": ("image", "images"),
    "corners": ("frame with corners", "frames with corners"),
    "pose": ("pose-only", "pose-only"),
}
"""How the import summary names each frame kind (one, several)."""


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
        **({"rosbag": dataset.meta["rosbag"]} if "rosbag" in dataset.meta else {}),
        **({"streams": dataset.meta["streams"]} if "streams" in dataset.meta else {}),
    }


def summary_text(dataset: Dataset, kind: str, source: str, written: str) -> str:
    """The import summary as one paragraph."""
    counts = _kind_counts(dataset)
    kinds = ", ".join(f"{n} {_KIND_LABELS[k][n != 1]}" for k, n in counts.items())
    target = _describe_target(dataset)
    if dataset.camera is not None:
        camera = f"camera {dataset.camera.width}x{dataset.camera.height} intrinsics given"
    elif set(counts) == {"pose"}:
        camera = "no camera model (none needed: the frames are pose-only)"
    else:
        camera = "no camera model (intrinsics will be calibrated from the data)"
    return (
        f"Imported {len(dataset.frames)} frames ({kinds}) from {kind} source {source}: "
        f"{dataset.setup.value}, target {target}, {camera}. Written to {written}."
    )


__all__ = [
    "add_parser",
    "check_out_dir",
    "run",
    "stillness_text",
    "streams_text",
    "summary_document",
    "summary_text",
]
