"""Frames, data sets and the on-disk data set format `handeye.dataset/1`.

A data set is a folder holding `dataset.json` (and usually the images it names):

```
{"format": "handeye.dataset/1", "setup": "eye-in-hand" | "eye-to-hand",
 "target": {"type": "chessboard", ...},       # optional only if every frame is pose-only
 "camera": {"width", "height", "K", "dist"},  # optional: then intrinsics are calibrated
 "robot": {"model": "ur5e"} | {"dh": [...], "convention": ..., "flange": 4x4},  # optional
 "priors": [{"parameter": "base_T_target.translation_z", "value_m": 0.012, "std_m": 0.0005}],
                                              # optional (handeye.solvers.priors)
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
`dataset.json` with the robot's `base_T_flange` over time (`handeye.streams` layout); with
`estimate_time_offset`, `handeye solve` estimates the camera-minus-robot clock offset and
re-interpolates each frame's `base_T_flange` at `time_s - offset`
(`handeye.calibration.time_offset`).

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
import dataclasses
import json
import logging
import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from types import MappingProxyType
from typing import Any, TypeVar

import numpy as np

from handeye._arrays import checked_mapping
from handeye.camera import CameraModel
from handeye.diagnosis import Code, input_mistake
from handeye.errors import InputMistakeError, InvalidInputError, prefixed_errors
from handeye.geometry import Pose
from handeye.kinematics.description import RobotDescription, robot_from_dict
from handeye.setup import Setup
from handeye.solvers.priors import (
    ParameterPrior,
    check_unique,
    prior_to_dict,
    priors_from_values,
)
from handeye.targets import Target, target_from_dict
from handeye.targets.base import Detection

logger = logging.getLogger(__name__)

T = TypeVar("T")

FORMAT_TAG = "handeye.dataset/1"
DATASET_FILE = "dataset.json"
MAX_TRANSLATION_M = 10.0
"""Largest accepted |translation| of a stored pose; beyond it the value is probably in mm."""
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


class FrameKind(str, Enum):
    """What a frame carries besides the robot pose."""

    IMAGE = "image"
    CORNERS = "corners"
    POSE = "pose"


def _frozen_mapping(value: Mapping[str, Any] | None, where: str) -> Mapping[str, Any]:
    if value is None:
        value = {}
    return MappingProxyType(copy.deepcopy(dict(checked_mapping(value, where=where))))


def _expect(value: Any, kind: Any, name: str, what: str) -> None:
    if not isinstance(value, kind) or (isinstance(value, str) and not value):
        msg = f"{name}: expected {what}, got {value!r:.60}"
        raise InvalidInputError(msg)


def _joints(values: Any) -> tuple[float, ...]:
    try:
        joints = tuple(float(v) for v in np.asarray(values, dtype=np.float64).reshape(-1))
    except (TypeError, ValueError):
        joints = ()
    ok = joints and not isinstance(values, str | bytes) and all(map(math.isfinite, joints))
    if not ok:
        msg = (
            f"joints_rad: expected a list of finite joint positions in radians, got {values!r:.60}"
        )
        raise InvalidInputError(msg)
    return joints


def _check_translation(pose: Pose, name: str) -> None:
    norm_m = float(np.linalg.norm(pose.translation))
    if norm_m > MAX_TRANSLATION_M:
        msg = (
            f"{name} translation is {norm_m:.1f} m; expected metres — this looks like "
            f"millimetres (divide by 1000)"
        )
        fix = f"give {name} translations in metres (divide by 1000)"
        raise input_mistake(Code.UNITS_MILLIMETRES_AS_METRES, msg, fix=fix)


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Frame:
    """One robot stop: the flange pose plus exactly one of image, corners or target pose.

    Attributes:
        base_T_flange: Flange (or TCP) pose in the robot base, metres.
        image: Image path, relative to the data set folder or absolute.
        corners: Pre-detected corners (ids in the target's numbering).
        camera_T_target: Target pose in the camera frame from an external tracker.
        name: Optional label (e.g. the source file's stem).
        time_s: Optional capture time, seconds.
        joints_rad: Joint positions the controller reported, radians (None: not recorded).
        meta: The frame's free-form `meta` object.
        extra: Other keys of the frame object, kept verbatim for round trips.
    """

    base_T_flange: Pose
    image: str | None = None
    corners: Detection | None = None
    camera_T_target: Pose | None = None
    name: str | None = None
    time_s: float | None = None
    joints_rad: tuple[float, ...] | None = None
    meta: Mapping[str, Any] = field(default_factory=dict)
    extra: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _expect(self.base_T_flange, Pose, "base_T_flange", "a Pose")
        if self.joints_rad is not None:
            object.__setattr__(self, "joints_rad", _joints(self.joints_rad))
        _check_translation(self.base_T_flange, "base_T_flange")
        given = [k for k in ("image", "corners", "camera_T_target") if getattr(self, k) is not None]
        if len(given) != 1:
            got = " and ".join(given) if given else "none"
            msg = f"expected exactly one of image, corners, camera_T_target, got {got}"
            raise InvalidInputError(msg)
        if self.image is not None:
            _expect(self.image, str | os.PathLike, "image", "a path string")
            object.__setattr__(self, "image", str(self.image))
        _expect(self.corners, Detection | None, "corners", "a Detection")
        if self.camera_T_target is not None:
            _expect(self.camera_T_target, Pose, "camera_T_target", "a Pose")
            _check_translation(self.camera_T_target, "camera_T_target")
        _expect(self.name, str | None, "name", "a non-empty string")
        if self.time_s is not None:
            ok = not isinstance(self.time_s, bool) and isinstance(self.time_s, int | float)
            if not ok or not math.isfinite(self.time_s):
                msg = f"time_s: expected a finite number of seconds, got {self.time_s!r}"
                raise InvalidInputError(msg)
            object.__setattr__(self, "time_s", float(self.time_s))
        object.__setattr__(self, "meta", _frozen_mapping(self.meta, "meta"))
        object.__setattr__(self, "extra", _frozen_mapping(self.extra, "extra"))

    @property
    def kind(self) -> FrameKind:
        """`FrameKind.IMAGE`, `CORNERS` or `POSE` (compares equal to 'image', 'corners', 'pose')."""
        if self.image is not None:
            return FrameKind.IMAGE
        return FrameKind.CORNERS if self.corners is not None else FrameKind.POSE


@dataclass(frozen=True, slots=True, kw_only=True)
class RobotStreamRef:
    """The data set's robot pose stream (`robot_stream`).

    Attributes:
        file: CSV path, relative to the data set folder or absolute.
        estimate_time_offset: Whether `solve` estimates the clock offset with the mount.
        max_gap_s: Longest gap between stream samples that is interpolated, seconds.
    """

    file: str
    estimate_time_offset: bool = False
    max_gap_s: float = 0.1

    def __post_init__(self) -> None:
        _expect(self.file, str, "robot_stream.file", "a path string")
        _expect(self.estimate_time_offset, bool, "robot_stream.estimate_time_offset", "a bool")
        gap = self.max_gap_s
        if isinstance(gap, bool) or not isinstance(gap, int | float) or not gap > 0:
            msg = f"robot_stream.max_gap_s: expected a positive number of seconds, got {gap!r}"
            raise InvalidInputError(msg)

    @classmethod
    def from_dict(cls, value: Any, *, where: str) -> RobotStreamRef:
        """Parse the `robot_stream` object."""
        data = checked_mapping(value, where=where)
        return cls(
            file=data.get("file", ""),
            estimate_time_offset=data.get("estimate_time_offset", False),
            max_gap_s=data.get("max_gap_s", 0.1),
        )

    def as_dict(self) -> dict[str, Any]:
        """The `robot_stream` object."""
        return dataclasses.asdict(self)


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Dataset:
    """A hand-eye data set: setup, target, optional intrinsics and frames.

    Attributes:
        setup: Where the camera is mounted.
        target: The calibration target; None only if every frame is pose-only.
        camera: Known intrinsics, or None to calibrate them from the frames.
        frames: The robot stops, in capture order.
        robot: The arm (for kinematic calibration from `joints_rad`), or None.
        root: Folder that relative image paths are resolved against (None: not on disk).
        robot_stream: The robot's timestamped pose stream (None: none kept).
        meta: The top-level free-form `meta` object.
        extra: Other top-level keys, kept verbatim for round trips.
        priors: Priors on mount or target-pose parameters (`handeye.solvers.priors`).
    """

    setup: Setup
    target: Target | None
    camera: CameraModel | None = None
    frames: tuple[Frame, ...] = ()
    robot: RobotDescription | None = None
    root: Path | None = None
    robot_stream: RobotStreamRef | None = None
    meta: Mapping[str, Any] = field(default_factory=dict)
    extra: Mapping[str, Any] = field(default_factory=dict)
    priors: tuple[ParameterPrior, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "setup", Setup.parse(self.setup))
        _expect(self.robot_stream, RobotStreamRef | None, "robot_stream", "a RobotStreamRef")
        priors = tuple(self.priors)
        for index, prior in enumerate(priors):
            _expect(prior, ParameterPrior, f"priors[{index}]", "a ParameterPrior")
        check_unique(priors)
        object.__setattr__(self, "priors", priors)
        _expect(self.target, Target | None, "target", "a Target")
        _expect(self.camera, CameraModel | None, "camera", "a CameraModel")
        _expect(self.robot, RobotDescription | None, "robot", "a RobotDescription")
        n_joints = None if self.robot is None else self.robot.n_joints
        frames = tuple(self.frames)
        for index, frame in enumerate(frames):
            _expect(frame, Frame, f"frame {index}", "a Frame")
            if frame.kind is not FrameKind.POSE and self.target is None:
                msg = (
                    f"target: missing; expected a target because frame {index} has "
                    f"{frame.kind.value} (only pose-only data sets may omit it)"
                )
                raise InvalidInputError(msg)
            if frame.corners is not None and self.target is not None:
                _check_ids(frame.corners.ids, self.target, f"frame {index}: corners.ids")
            joints = frame.joints_rad
            if n_joints is not None and joints is not None and len(joints) != n_joints:
                msg = (
                    f"frame {index}: joints_rad: expected {n_joints} values (one per joint "
                    f"of the data set's robot), got {len(joints)}"
                )
                raise InvalidInputError(msg)
        object.__setattr__(self, "frames", frames)
        if self.root is not None:
            object.__setattr__(self, "root", Path(self.root))
        object.__setattr__(self, "meta", _frozen_mapping(self.meta, "meta"))
        object.__setattr__(self, "extra", _frozen_mapping(self.extra, "extra"))

    def image_path(self, index: int) -> Path:
        """Return the path of frame `index`'s image, resolved against `root`.

        Raises:
            InvalidInputError: If the index is out of range, the frame has no image, or its
                path is relative and the data set has no root folder.
        """
        if not -len(self.frames) <= index < len(self.frames):
            msg = f"frame index: expected 0 .. {len(self.frames) - 1}, got {index}"
            raise InvalidInputError(msg)
        frame = self.frames[index]
        if frame.image is None:
            msg = f"frame {index}: expected an image frame, got a {frame.kind.value} frame"
            raise InvalidInputError(msg)
        path = Path(frame.image)
        if path.is_absolute():
            return path
        if self.root is None:
            msg = f"frame {index}: image {frame.image!r} is relative, but the data set has no root"
            raise InvalidInputError(msg)
        return self.root / path

    def robot_stream_path(self) -> Path | None:
        """The robot stream file resolved against `root` (None: the data set has none)."""
        if self.robot_stream is None:
            return None
        path = Path(self.robot_stream.file)
        return path if path.is_absolute() or self.root is None else self.root / path


def _check_ids(ids: Any, target: Target, where: str) -> None:
    ids_arr = np.asarray(ids).reshape(-1)
    bad = ids_arr[(ids_arr < 0) | (ids_arr >= target.n_corners)]
    if bad.size:
        msg = (
            f"{where}: expected ids in 0 .. {target.n_corners - 1} for this {target.kind} "
            f"target, got {sorted(set(bad.tolist()))[:10]}"
        )
        raise InvalidInputError(msg)


# ---- dict <-> objects -------------------------------------------------------------------------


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
    _check_ids(ids, target, f"{where}.ids")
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
    frames = tuple(_frame_from_dict(f, target, i) for i, f in enumerate(frames_data))
    extra = {k: v for k, v in data.items() if k not in _TOP_KEYS}
    for key in extra:
        logger.warning("data set: unrecognised top-level key %r kept as is", key)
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
        priors=priors_from_values(data.get("priors", []), where="priors"),
    )
    _check_images(dataset)
    return dataset


def _check_images(dataset: Dataset) -> None:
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


# ---- files ------------------------------------------------------------------------------------


def _dataset_file(path: Path | str) -> Path:
    p = Path(path)
    return p / DATASET_FILE if p.is_dir() or not p.suffix else p


def _reject_constant(name: str) -> Any:
    msg = f"{name} is not valid JSON (expected a finite number)"
    raise ValueError(msg)


def load_dataset(path: Path | str) -> Dataset:
    """Load and validate a data set from its folder or its `dataset.json`.

    Raises:
        InvalidInputError: If the file is missing, is not valid JSON (with line and column) or
            fails validation; the message starts with the file name.
    """
    file = _dataset_file(path)
    if not file.is_file():
        msg = (
            f"data set: no {file.name} at {file} (expected a data set folder or its {DATASET_FILE})"
        )
        raise InvalidInputError(msg)
    try:
        data = json.loads(file.read_text(encoding="utf-8"), parse_constant=_reject_constant)
    except json.JSONDecodeError as err:
        msg = f"{file}: invalid JSON at line {err.lineno}, column {err.colno}: {err.msg}"
        raise InvalidInputError(msg) from None
    except (UnicodeDecodeError, ValueError) as err:
        msg = f"{file}: invalid JSON: {err}"
        raise InvalidInputError(msg) from None
    try:
        return dataset_from_dict(data, root=file.parent)
    except InputMistakeError as err:
        raise err.prefixed(str(file)) from None
    except InvalidInputError as err:
        msg = f"{file}: {err}"
        raise InvalidInputError(msg) from None


def stored_image_path(image: Path | str, folder: Path | str) -> str:
    """Return how a data set in `folder` stores the path of `image` (an existing file).

    Inside `folder` (after resolving links and `..`), the path relative to it with `/`
    separators, so that the folder can be moved; anywhere else, the absolute path (as given
    when it is absolute), so that a moved or copied data set still finds it.
    """
    path = Path(image)
    resolved = path.resolve()
    try:
        return resolved.relative_to(Path(folder).resolve()).as_posix()
    except ValueError:
        return str(path if path.is_absolute() else resolved)


def _rerooted(dataset: Dataset, folder: Path) -> Dataset:
    """Rewrite image paths for a data set saved in `folder` when its root is another folder.

    Each image keeps pointing at the same file, stored by `stored_image_path`'s rule.
    """
    root = dataset.root
    if root is None or root.resolve() == folder.resolve():
        return dataset
    frames = []
    for frame in dataset.frames:
        if frame.image is not None:
            image = Path(frame.image)
            where = image if image.is_absolute() else root / image
            frame = dataclasses.replace(frame, image=stored_image_path(where, folder))
        frames.append(frame)
    stream = dataset.robot_stream
    if stream is not None and not Path(stream.file).is_absolute():
        stream = dataclasses.replace(stream, file=stored_image_path(root / stream.file, folder))
    return dataclasses.replace(dataset, frames=tuple(frames), robot_stream=stream)


def save_dataset(dataset: Dataset, folder: Path | str) -> Path:
    """Write `dataset.json` into `folder` atomically and return its path.

    When the data set's root is another folder, image paths are rewritten to name the same
    files from `folder`: relative when inside it, else absolute (`stored_image_path`). The file
    is written to a temporary file in `folder`, fsynced and renamed.

    Raises:
        InvalidInputError: If the data set has no frames, or an image file does not exist.
    """
    # Imported here: io sits above the core, and `_atomic` only needs the standard library.
    from handeye.files import atomic_write_json

    out = Path(folder)
    if not dataset.frames:
        msg = "frames: expected at least one frame to save, got none"
        raise InvalidInputError(msg)
    out.mkdir(parents=True, exist_ok=True)  # before checks: `../` needs existing folders
    saved = dataclasses.replace(_rerooted(dataset, out), root=out)
    _check_images(saved)
    return atomic_write_json(out / DATASET_FILE, dataset_to_dict(saved))


def append_frame(folder: Path | str, frame: Frame) -> Dataset:
    """Add one frame to the data set in `folder`, rewriting `dataset.json` atomically.

    Returns:
        The data set with the new frame.

    Raises:
        InvalidInputError: If the folder holds no valid data set or the frame does not fit it.
    """
    dataset = load_dataset(folder)
    index = len(dataset.frames)
    try:
        grown = dataclasses.replace(dataset, frames=(*dataset.frames, frame))
    except InvalidInputError as err:
        msg = f"frame {index}: {err}" if not str(err).startswith("frame") else str(err)
        raise InvalidInputError(msg) from None
    save_dataset(grown, Path(folder))
    return grown


__all__ = [
    "DATASET_FILE",
    "FORMAT_TAG",
    "MAX_TRANSLATION_M",
    "Dataset",
    "Frame",
    "FrameKind",
    "RobotStreamRef",
    "append_frame",
    "dataset_from_dict",
    "dataset_to_dict",
    "load_dataset",
    "save_dataset",
    "stored_image_path",
]
