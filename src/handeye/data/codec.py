"""The on-disk data set format `handeye.dataset/1`: a document to and from a `Dataset`.

A data set is a folder holding `dataset.json` (and usually the images it names):

```
{"format": "handeye.dataset/1", "setup": "eye-in-hand" | "eye-to-hand",
 "target": {"type": "chessboard", ...},       # optional only if every frame is pose-only
 "camera": {"width", "height", "K", "dist"},  # optional: then intrinsics are calibrated
 "robot": {"model": "ur5e"} | {"dh": [...], "convention": ..., "flange": 4x4},  # optional
 "priors": [{"parameter": "base_T_target.translation_z", "value_m": 0.012, "std_m": 0.0005}],
                                              # optional (handeye.data.priors)
 "meta": {...},                               # optional, free-form, preserved
 "robot_stream": {"file": "robot_stream.csv", "estimate_time_offset": true,
                  "max_gap_s": 0.1},          # optional: the robot's timestamped poses
 "frames": [{"base_T_flange": 4x4, "image": "images/000.png", "joints_rad": [q1, ...]},
            {"base_T_flange": 4x4, "corners": {"ids": [...], "pixels": [[u, v], ...]}},
            {"base_T_flange": 4x4, "camera_T_target": 4x4}]}
```

Frames may also carry `name`, `time_s`, `joints_rad` (the joint positions the controller
reported, radians) and `meta`; unknown keys (top level and per frame) are kept in `extra` and
written back unchanged. `robot` names the arm (`handeye.kinematics.description`); with it,
every frame's `joints_rad` must have one value per joint. `robot_stream` names a CSV beside
`dataset.json` with the robot's `base_T_flange` over time (`handeye.data.streams` layout); with
`estimate_time_offset`, `handeye solve` estimates the camera-minus-robot clock offset and
re-interpolates each frame's `base_T_flange` at `time_s - offset`
(`handeye.solvers.time_offset`).

Conventions:
    `base_T_flange` is the pose of the flange (or TCP) in the robot base, metres, as the
    controller reports it (its nominal model applied to `joints_rad`); eye-in-hand
    has the camera on the flange and the target fixed, eye-to-hand the reverse.
    `camera_T_target` is the target pose in the camera frame (from an external tracker).
    Corner ids follow the target's numbering. Image paths are relative to the data set folder
    (with `/` separators) or absolute. Written data sets follow one rule
    (`stored_image_path`): an image inside the folder is stored relative to it, any other by
    its absolute path, so that the folder can be moved or copied without breaking it.
"""

from __future__ import annotations

import copy
import logging
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from handeye._arrays import checked_mapping
from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.data.corner_layout import probe_corner_layout
from handeye.data.dataset import Dataset, Frame, RobotStreamRef, check_ids
from handeye.data.priors import prior_to_dict, priors_from_dicts
from handeye.errors import InputMistakeError, InvalidInputError, prefixed_errors
from handeye.findings import Code, input_mistake
from handeye.geometry import Pose
from handeye.kinematics.description import robot_from_dict
from handeye.targets import Chessboard, Target, target_from_dict
from handeye.targets.base import Detection

logger = logging.getLogger(__name__)

T = TypeVar("T")


FORMAT_TAG = "handeye.dataset/1"


_TOP_KEYS = (
    "format",
    "setup",
    "target",
    "camera",
    "robot",
    "meta",
    "robot_stream",
    "frames",
    "priors",
)


_FRAME_KEYS = (
    "name",
    "time_s",
    "base_T_flange",
    "joints_rad",
    "image",
    "corners",
    "camera_T_target",
    "meta",
)


def _nearest(key: object, known: tuple[str, ...]) -> str:
    import difflib

    close = difflib.get_close_matches(str(key), known, n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def unknown_key_warnings(dataset: Dataset) -> tuple[str, ...]:
    """One line per key the format does not read (kept as is), with the nearest known key.

    A misspelt key is not an error (other tools may add keys) but it changes what a solve
    does: a `"camra"` block is not the camera, so the intrinsics are calibrated from the images.
    """
    lines = [
        f"data set: unknown top-level key {key!r} is not read{_nearest(key, _TOP_KEYS)}"
        for key in dataset.extra
    ]
    frames: dict[str, list[int]] = {}
    for index, frame in enumerate(dataset.frames):
        for key in frame.extra:
            frames.setdefault(str(key), []).append(index)
    for key, where in frames.items():
        shown = ", ".join(map(str, where[:5])) + (", ..." if len(where) > 5 else "")
        lines.append(
            f"data set: unknown frame key {key!r} (frames {shown}) is not read"
            f"{_nearest(key, _FRAME_KEYS)}"
        )
    return tuple(lines)


def _pose_field(value: Any, where: str) -> Pose:
    try:
        matrix = np.asarray(value, dtype=np.float64)
    except (ValueError, TypeError):
        msg = f"{where}: expected a 4x4 matrix of numbers, got {value!r:.60}"
        raise InvalidInputError(msg) from None
    with prefixed_errors(where):
        return Pose.from_matrix(matrix)


def _corners_from_dict(value: Any, target: Target | None, where: str) -> Detection:
    if not isinstance(value, Mapping) or "ids" not in value or "pixels" not in value:
        msg = f"{where}: expected an object with 'ids' and 'pixels', got {value!r:.80}"
        raise InvalidInputError(msg)
    ids, pixels = value["ids"], value["pixels"]
    if not isinstance(ids, list) or not all(
        isinstance(i, int) and not isinstance(i, bool) for i in ids
    ):
        msg = f"{where}.ids: expected a list of integers, got {ids!r:.80}"
        raise InvalidInputError(msg)
    try:
        px = np.asarray(pixels, dtype=np.float64)
    except (ValueError, TypeError):
        px = np.zeros((0, 0))
    if px.ndim != 2 or px.shape[1] != 2 or (px.size and not np.all(np.isfinite(px))):
        shape = px.shape if px.size else np.shape(pixels) if isinstance(pixels, list) else "?"
        msg = f"{where}.pixels: expected finite [[u, v], ...] of shape (N, 2), got shape {shape}"
        raise InvalidInputError(msg)
    if len(ids) != len(px):
        msg = f"{where}: expected as many pixels as ids, got {len(ids)} ids and {len(px)} pixels"
        raise InvalidInputError(msg)
    values, counts = np.unique(np.asarray(ids, dtype=np.int64), return_counts=True)
    if np.any(counts > 1):
        msg = f"{where}.ids: expected unique ids, got duplicates {values[counts > 1].tolist()}"
        raise InvalidInputError(msg)
    if target is None:
        msg = f"{where}: corners need a target, but the data set has none"
        raise InvalidInputError(msg)
    check_ids(ids, target, f"{where}.ids")
    return target.detection_from_corners(np.asarray(ids, dtype=np.int64), px)


def _frame_from_dict(data: Any, target: Target | None, index: int) -> Frame:
    where = f"frame {index}"
    data = checked_mapping(data, where=where)
    if "base_T_flange" not in data:
        msg = f"{where}: missing base_T_flange (expected a 4x4 matrix in metres)"
        raise InvalidInputError(msg)
    extra = {k: v for k, v in data.items() if k not in _FRAME_KEYS}
    kinds = [k for k in ("image", "corners", "camera_T_target") if k in data]
    if len(kinds) != 1:
        got = " and ".join(kinds) if kinds else "none"
        hint = f" (unknown keys: {', '.join(map(str, extra))})" if extra and not kinds else ""
        msg = f"{where}: expected exactly one of image, corners, camera_T_target, got {got}{hint}"
        raise InvalidInputError(msg)
    image = data.get("image")
    if "image" in data and (not isinstance(image, str) or not image):
        msg = f"{where}: image: expected a non-empty path string, got {image!r}"
        raise InvalidInputError(msg)
    try:
        return Frame(
            base_T_flange=_pose_field(data["base_T_flange"], f"{where}: base_T_flange"),
            image=image,
            corners=_corners_from_dict(data["corners"], target, f"{where}: corners")
            if "corners" in data
            else None,
            camera_T_target=_pose_field(data["camera_T_target"], f"{where}: camera_T_target")
            if "camera_T_target" in data
            else None,
            name=data.get("name"),
            time_s=data.get("time_s"),
            joints_rad=data.get("joints_rad"),
            meta=data.get("meta", {}),
            extra=extra,
        )
    except InputMistakeError as err:
        raise (err if str(err).startswith(where) else err.prefixed(where)) from None
    except InvalidInputError as err:
        text = str(err)
        msg = text if text.startswith(where) else f"{where}: {text}"
        raise InvalidInputError(msg) from None


def _optional(data: Mapping[str, Any], key: str, parse: Callable[..., T]) -> T | None:
    """`parse(data[key], where=key)`, or None when the key is missing or null."""
    value = data.get(key)
    return None if value is None else parse(value, where=key)


def _given_corners(frames_data: Sequence[Any]) -> list[tuple[list[int], list[Any]]]:
    """The well-formed `corners` blocks of the frames, as given (the rest fail when parsed)."""
    out = []
    for frame in frames_data:
        corners = frame.get("corners") if isinstance(frame, Mapping) else None
        ids = corners.get("ids") if isinstance(corners, Mapping) else None
        pixels = corners.get("pixels") if isinstance(corners, Mapping) else None
        if not isinstance(ids, list) or not isinstance(pixels, list) or len(ids) != len(pixels):
            continue
        if ids and all(isinstance(i, int) and not isinstance(i, bool) and i >= 0 for i in ids):
            try:
                np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
            except (ValueError, TypeError):
                continue
            out.append((ids, pixels))
    return out


def check_corner_layout(
    target: Chessboard, frames_data: Sequence[Any], camera: CameraModel | None
) -> None:
    """Refuse pre-detected chessboard corners that show another layout than the given one.

    Raises:
        InputMistakeError: With a `pattern_size` finding naming the layout the corners fit.
    """
    corners = _given_corners(frames_data)
    if not corners:
        return
    probe = probe_corner_layout(target, corners, camera)
    if not probe.mismatch or probe.found is None:
        return
    (cols, rows), (gc, gr) = probe.found, probe.given
    given = (
        f"whose columns fit them to {probe.given_rms_px:.1f} px"
        if probe.given_rms_px is not None
        else f"whose {gc * gr} corners cannot hold ids up to {probe.top_id}"
    )
    message = (
        f"the corners' ids fit a {cols}x{rows} board (a plane through the corners of the "
        f"{probe.n_frames} fullest frames to {probe.found_rms_px:.2f} px); the "
        f"data set says {gc}x{gr}, {given}"
    )
    fix = (
        f"set the target's inner_corners to [{cols}, {rows}] (inner corners: one less than the "
        "squares along each side)"
    )
    raise input_mistake(Code.PATTERN_SIZE, message, fix=fix)


def dataset_from_dict(data: Any, *, root: Path | str | None) -> Dataset:
    """Parse and validate a `handeye.dataset/1` document.

    Args:
        data: The decoded JSON document.
        root: Folder relative image paths refer to; when given, every image must exist there.

    Returns:
        The validated data set.

    Raises:
        InvalidInputError: Naming the frame and field, the expected and the given value.
    """
    data = checked_mapping(data, where="data set", expected="a JSON object")
    if "format" not in data:
        msg = f'format: missing; expected "format": "{FORMAT_TAG}"'
        raise InvalidInputError(msg)
    if data["format"] != FORMAT_TAG:
        msg = f"format: expected {FORMAT_TAG!r}, got {data['format']!r}"
        raise InvalidInputError(msg)
    if "setup" not in data:
        msg = "setup: missing; expected 'eye-in-hand' or 'eye-to-hand'"
        raise InvalidInputError(msg)
    setup = Setup.parse(data["setup"], where="setup")
    target = _optional(data, "target", target_from_dict)
    camera = _optional(data, "camera", CameraModel.from_dict)
    robot = _optional(data, "robot", robot_from_dict)
    robot_stream = _optional(data, "robot_stream", RobotStreamRef.from_dict)
    frames_data = data.get("frames")
    if not isinstance(frames_data, list) or not frames_data:
        got = "an empty list" if frames_data == [] else repr(frames_data)[:40]
        msg = f"frames: expected a non-empty list of frames, got {got}"
        raise InvalidInputError(msg)
    if target is None:
        for index, frame in enumerate(frames_data):
            needs = [k for k in ("image", "corners") if isinstance(frame, Mapping) and k in frame]
            if needs:
                msg = (
                    f"target: missing; expected a target because frame {index} has {needs[0]} "
                    f"(only pose-only data sets may omit it)"
                )
                raise InvalidInputError(msg)
    if isinstance(target, Chessboard):
        check_corner_layout(target, frames_data, camera)
    frames = tuple(_frame_from_dict(f, target, i) for i, f in enumerate(frames_data))
    extra = {k: v for k, v in data.items() if k not in _TOP_KEYS}
    for key in extra:
        logger.info("data set: unrecognised top-level key %r kept as is", key)
    dataset = Dataset(
        setup=setup,
        target=target,
        camera=camera,
        frames=frames,
        robot=robot,
        root=Path(root) if root is not None else None,
        robot_stream=robot_stream,
        meta=data.get("meta", {}),
        extra=extra,
        priors=priors_from_dicts(data.get("priors", []), where="priors"),
    )
    check_images(dataset)
    return dataset


def _frame_to_dict(frame: Frame) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if frame.name is not None:
        out["name"] = frame.name
    if frame.time_s is not None:
        out["time_s"] = frame.time_s
    out["base_T_flange"] = frame.base_T_flange.as_matrix().tolist()
    if frame.joints_rad is not None:
        out["joints_rad"] = list(frame.joints_rad)
    if frame.image is not None:
        out["image"] = frame.image
    elif frame.corners is not None:
        out["corners"] = {
            "ids": frame.corners.ids.tolist(),
            "pixels": frame.corners.pixels.tolist(),
        }
    elif frame.camera_T_target is not None:
        out["camera_T_target"] = frame.camera_T_target.as_matrix().tolist()
    if frame.meta:
        out["meta"] = copy.deepcopy(dict(frame.meta))
    out.update(copy.deepcopy(dict(frame.extra)))
    return out


def dataset_to_dict(dataset: Dataset) -> dict[str, Any]:
    """Serialise a data set as a `handeye.dataset/1` document (JSON types only)."""
    out: dict[str, Any] = {"format": FORMAT_TAG, "setup": dataset.setup.value}
    if dataset.target is not None:
        out["target"] = dataset.target.as_dict()
    if dataset.camera is not None:
        out["camera"] = dataset.camera.as_dict()
    if dataset.robot is not None:
        out["robot"] = dataset.robot.as_dict()
    if dataset.robot_stream is not None:
        out["robot_stream"] = dataset.robot_stream.as_dict()
    if dataset.meta:
        out["meta"] = copy.deepcopy(dict(dataset.meta))
    if dataset.priors:
        out["priors"] = [prior_to_dict(p) for p in dataset.priors]
    out.update(copy.deepcopy(dict(dataset.extra)))
    out["frames"] = [_frame_to_dict(f) for f in dataset.frames]
    return out


def check_images(dataset: Dataset) -> None:
    for index, frame in enumerate(dataset.frames):
        if frame.image is None or (dataset.root is None and not Path(frame.image).is_absolute()):
            continue
        path = dataset.image_path(index)
        if not path.is_file():
            msg = (
                f"frame {index}: image {frame.image!r} not found at {path} (expected a file "
                f"relative to the data set folder, or an absolute path; import with "
                f"--copy-images for a self-contained data set that carries its images)"
            )
            raise InvalidInputError(msg)


__all__ = [
    "FORMAT_TAG",
    "dataset_from_dict",
    "dataset_to_dict",
]
