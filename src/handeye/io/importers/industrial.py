"""Importer for ros-industrial/industrial_calibration `cal_data.yaml` (extrinsic hand-eye).

`cal_data.yaml` holds `data:` (a list of `{image, pose}` entries, either key order, paths
relative to the YAML file), `target_finder`, `intrinsics` (fx, fy, cx, cy; no distortion),
`static_camera` and initial guesses. Each pose file is a flat mapping x, y, z (metres) and
qx, qy, qz, qw (Hamilton, scalar qw), read by key name because the key order varies.

Conventions:
    A pose file is the tool flange ("target mount" / "camera mount") in the robot base:
    `base_T_flange`. `static_camera: true` means eye-to-hand. ChArUco `cols` x `rows` are
    OpenCV's squaresX x squaresY. `dictionary` is OpenCV's predefined-dictionary enum value.
    The repo's `camera_mount_to_camera_guess` is `base_T_camera` (eye-to-hand) or
    `flange_T_camera` (eye-in-hand); `target_mount_to_target_guess` is `flange_T_target` or
    `base_T_target`, in the target frame of OpenCV < 4.6 (origin bottom-left, y up).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from handeye._arrays import checked_mapping
from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.data import Dataset
from handeye.errors import InvalidInputError, prefixed_errors
from handeye.geometry import Pose
from handeye.io.importers.common import (
    check_unique_names,
    image_frame,
    import_meta,
    read_text,
    resolve_setup,
    source_file,
    write_dataset,
)
from handeye.targets import Charuco, Target

logger = logging.getLogger(__name__)

KIND = "industrial-calibration"
CAL_FILE = "cal_data.yaml"
POSE_KEYS = ("x", "y", "z", "qx", "qy", "qz", "qw")
INTRINSIC_KEYS = ("fx", "fy", "cx", "cy")
CHARUCO_FINDER = "CharucoGridTargetFinder"
CIRCLE_FINDER = "ModifiedCircleGridTargetFinder"
ARUCO_DICTIONARIES = (
    "DICT_4X4_50", "DICT_4X4_100", "DICT_4X4_250", "DICT_4X4_1000",
    "DICT_5X5_50", "DICT_5X5_100", "DICT_5X5_250", "DICT_5X5_1000",
    "DICT_6X6_50", "DICT_6X6_100", "DICT_6X6_250", "DICT_6X6_1000",
    "DICT_7X7_50", "DICT_7X7_100", "DICT_7X7_250", "DICT_7X7_1000",
    "DICT_ARUCO_ORIGINAL", "DICT_APRILTAG_16h5", "DICT_APRILTAG_25h9",
    "DICT_APRILTAG_36h10", "DICT_APRILTAG_36h11", "DICT_ARUCO_MIP_36h12",
)  # fmt: skip
"""OpenCV's `cv::aruco::PredefinedDictionaryType` names, indexed by enum value."""

INTRINSICS_WARNING = (
    "cal_data.yaml intrinsics are not used: industrial_calibration's camera model has no "
    "distortion terms, while unrectified images (such as its example sets) are distorted, so "
    "using them biases the hand-eye result; the data set has no camera model and intrinsics "
    "will be calibrated from the images (pass --use-given-intrinsics to use them anyway)"
)


def _load_yaml(path: Path) -> Any:
    try:
        return yaml.safe_load(read_text(path, kind=KIND))
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        msg = f"{path.name}: invalid YAML{where}: {problem}"
        raise InvalidInputError(msg) from None


def _number(mapping: Mapping[str, Any], key: str, where: str) -> float:
    if key not in mapping:
        msg = f"{where}: missing {key!r}"
        raise InvalidInputError(msg)
    value = mapping[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        msg = f"{where}.{key}: expected a finite number, got {value!r}"
        raise InvalidInputError(msg)
    return float(value)


def pose_from_mapping(mapping: Any, *, where: str) -> Pose:
    """Build a pose from {x, y, z, qx, qy, qz, qw} (metres, Hamilton), keys by name.

    Raises:
        InvalidInputError: If a key is missing, a value is not a number or the quaternion is
            not of unit norm.
    """
    if not isinstance(mapping, Mapping):
        msg = f"{where}: expected a mapping with keys {', '.join(POSE_KEYS)}, got {mapping!r:.60}"
        raise InvalidInputError(msg)
    missing = [k for k in POSE_KEYS if k not in mapping]
    if missing:
        msg = f"{where}: missing {', '.join(missing)} (expected keys {', '.join(POSE_KEYS)})"
        raise InvalidInputError(msg)
    v = {k: _number(mapping, k, where) for k in POSE_KEYS}
    with prefixed_errors(where):
        return Pose.from_quat_xyzw([v["qx"], v["qy"], v["qz"], v["qw"]], [v["x"], v["y"], v["z"]])


def dictionary_name(value: Any, *, where: str = "target_finder.dictionary") -> str:
    """Map OpenCV's predefined dictionary enum value (e.g. 10) or name to the name."""
    if isinstance(value, str) and value in ARUCO_DICTIONARIES:
        return value
    if (
        isinstance(value, int)
        and not isinstance(value, bool)
        and 0 <= value < len(ARUCO_DICTIONARIES)
    ):
        return ARUCO_DICTIONARIES[value]
    msg = (
        f"{where}: expected an OpenCV predefined dictionary (0 .. {len(ARUCO_DICTIONARIES) - 1} "
        f"or a name such as 'DICT_6X6_250'), got {value!r}"
    )
    raise InvalidInputError(msg)


def target_from_finder(finder: Any) -> Charuco:
    """Build the target described by a `target_finder` block (ChArUco grids only).

    Raises:
        InvalidInputError: For other finder types (modified circle grids are not supported).
    """
    where = "target_finder"
    if not isinstance(finder, Mapping) or "type" not in finder:
        msg = f"{where}: expected a mapping with 'type', got {finder!r:.60}"
        raise InvalidInputError(msg)
    kind = finder["type"]
    if kind == CIRCLE_FINDER:
        msg = (
            f"{where}.type: {CIRCLE_FINDER} (modified circle grid) is not supported: handeye "
            f"has no circle-grid target; expected {CHARUCO_FINDER}"
        )
        raise InvalidInputError(msg)
    if kind != CHARUCO_FINDER:
        msg = f"{where}.type: {kind!r} is not supported; expected {CHARUCO_FINDER}"
        raise InvalidInputError(msg)
    cols, rows = (_number(finder, k, where) for k in ("cols", "rows"))
    if cols != int(cols) or rows != int(rows):
        msg = f"{where}: expected whole numbers for cols and rows, got {cols} and {rows}"
        raise InvalidInputError(msg)
    legacy = int(rows) % 2 == 0
    if legacy:
        logger.warning(
            "%s: %d rows (even): assuming the pre-OpenCV-4.6 ChArUco layout "
            "(legacy_pattern=true) that industrial_calibration's older OpenCV builds create; "
            "pass --target to override",
            KIND,
            int(rows),
        )
    return Charuco(
        squares=(int(cols), int(rows)),
        square_size_m=_number(finder, "chessboard_dim", where),
        marker_size_m=_number(finder, "aruco_marker_dim", where),
        dictionary=dictionary_name(finder.get("dictionary")),
        legacy_pattern=legacy,
    )


def _guesses(cal: Mapping[str, Any], setup: Setup) -> dict[str, Any]:
    eye_to_hand = setup is Setup.EYE_TO_HAND
    names = {
        "camera_mount_to_camera_guess": "base_T_camera" if eye_to_hand else "flange_T_camera",
        "target_mount_to_target_guess": "flange_T_target" if eye_to_hand else "base_T_target",
    }
    out: dict[str, Any] = {}
    for key, name in names.items():
        if key in cal:
            pose = pose_from_mapping(cal[key], where=f"{CAL_FILE} {key}")
            out[name] = {
                "translation_m": pose.translation.tolist(),
                "quat_wxyz": pose.quat_wxyz.tolist(),
                "source_key": key,
                "source_value": dict(cal[key]),
            }
    if "target_mount_to_target_guess" in cal:
        out[names["target_mount_to_target_guess"]]["target_frame"] = (
            "OpenCV < 4.6 ChArUco frame (origin bottom-left, y up)"
        )
    return out


def _entries(cal: Mapping[str, Any], folder: Path) -> list[tuple[Path, Path]]:
    data = cal.get("data")
    if not isinstance(data, list) or not data:
        msg = f"{CAL_FILE} data: expected a non-empty list of {{image, pose}} entries, got {data!r:.60}"
        raise InvalidInputError(msg)
    out = []
    for i, entry in enumerate(data):
        where = f"{CAL_FILE} data[{i}]"
        if not isinstance(entry, Mapping) or not {"image", "pose"} <= entry.keys():
            msg = f"{where}: expected keys image and pose, got {entry!r:.60}"
            raise InvalidInputError(msg)
        paths = []
        for key in ("image", "pose"):
            path = folder / str(entry[key])
            if not path.is_file():
                msg = f"{where}: {key} {entry[key]!r} not found at {path}"
                raise InvalidInputError(msg)
            paths.append(path)
        out.append((paths[0], paths[1]))
    return out


def _given_camera(intrinsics: Any, images: list[Path]) -> CameraModel:
    from PIL import Image  # imported here: only this option reads image headers

    where = f"{CAL_FILE} intrinsics"
    if not isinstance(intrinsics, Mapping):
        msg = f"{where}: expected fx, fy, cx, cy, got {intrinsics!r:.60}"
        raise InvalidInputError(msg)
    fx, fy, cx, cy = (_number(intrinsics, k, where) for k in INTRINSIC_KEYS)
    sizes = set()
    for image in images:
        with Image.open(image) as img:
            sizes.add(img.size)
    if len(sizes) != 1:
        msg = f"{KIND}: expected all images to have one size, got {sorted(sizes)}"
        raise InvalidInputError(msg)
    ((width, height),) = sizes
    return CameraModel.from_focal(width, height, fx, fy, cx, cy, dist=[0.0] * 5)


def import_industrial_calibration(
    source: Path | str,
    out_dir: Path | str,
    *,
    copy_images: bool = False,
    use_given_intrinsics: bool = False,
    setup: Setup | str | None = None,
    target: Target | None = None,
) -> Dataset:
    """Import an industrial_calibration extrinsic data set (`cal_data.yaml`) into `out_dir`.

    Args:
        source: Folder holding `cal_data.yaml`, or the YAML file itself.
        out_dir: Folder to write `dataset.json` into (created if missing).
        copy_images: Copy the images into `out_dir/images/` instead of referencing them.
        use_given_intrinsics: Put the file's intrinsics (with zero distortion) into the data
            set. By default they are left out, with a warning, so that intrinsics are
            calibrated from the (distorted) images; they are kept in `meta` either way.
        setup: Override the setup given by `static_camera`.
        target: Override the target given by `target_finder`.

    Returns:
        The written data set.

    Raises:
        InvalidInputError: If a file is missing or malformed, naming the file and entry.
    """
    cal_path = source_file(source, CAL_FILE, kind=KIND)
    folder = cal_path.parent
    cal = checked_mapping(_load_yaml(cal_path), where=cal_path.name, expected="a YAML mapping")
    static = cal.get("static_camera")
    if static not in (True, False, None):
        msg = f"{CAL_FILE} static_camera: expected true or false, got {static!r}"
        raise InvalidInputError(msg)
    default = Setup.EYE_TO_HAND if static else Setup.EYE_IN_HAND
    chosen = resolve_setup(setup, default, kind=KIND, source_says=static is not None)
    if target is None:
        target = target_from_finder(cal.get("target_finder"))
    entries = _entries(cal, folder)
    images = [image for image, _ in entries]
    if copy_images:
        check_unique_names(images, kind=KIND)
    warnings: list[str] = []
    camera = None
    if "intrinsics" in cal:
        if use_given_intrinsics:
            camera = _given_camera(cal["intrinsics"], images)
        else:
            warnings.append(INTRINSICS_WARNING)
            logger.warning("%s: %s", KIND, INTRINSICS_WARNING)
    elif use_given_intrinsics:
        msg = f"{CAL_FILE}: --use-given-intrinsics needs an 'intrinsics' block, found none"
        raise InvalidInputError(msg)
    out = Path(out_dir)
    frames = []
    for i, (image, pose_path) in enumerate(entries):
        where = f"{CAL_FILE} data[{i}] ({pose_path.name})"
        pose = pose_from_mapping(
            _load_yaml(pose_path), where=f"{pose_path.parent.name}/{pose_path.name}"
        )
        frames.append(
            image_frame(where, image, base_T_flange=pose, out_dir=out, copy_images=copy_images)
        )
    repo = {
        key: cal[key]
        for key in ("intrinsics", "homography_threshold", "static_camera", "target_finder")
        if key in cal
    }
    repo["guesses"] = _guesses(cal, chosen)
    meta = import_meta(KIND, folder, warnings, industrial_calibration=repo)
    return write_dataset(out, setup=chosen, target=target, frames=frames, camera=camera, meta=meta)


__all__ = [
    "ARUCO_DICTIONARIES",
    "dictionary_name",
    "import_industrial_calibration",
    "pose_from_mapping",
    "target_from_finder",
]
