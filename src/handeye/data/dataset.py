"""A data set's values: frames, the robot stream reference and the data set itself.

Each is frozen and checked on construction (`handeye.data.codec` reads and writes them as the
`handeye.dataset/1` document; `handeye.data.folder` keeps them on disk).
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from handeye._arrays import checked_mapping
from handeye.camera import CameraModel
from handeye.choices import FrameKind, Setup
from handeye.data.priors import ParameterPrior, check_unique
from handeye.errors import InvalidInputError
from handeye.findings import Code, input_mistake
from handeye.geometry import Pose
from handeye.kinematics.description import RobotDescription
from handeye.targets import Target
from handeye.targets.base import Detection

logger = logging.getLogger(__name__)


MAX_TRANSLATION_M = 10.0
"""Largest accepted |translation| of a stored pose; beyond it the value is probably in mm."""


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
        priors: Priors on mount or target-pose parameters (`handeye.data.priors`).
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
                check_ids(frame.corners.ids, self.target, f"frame {index}: corners.ids")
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


def check_ids(ids: Any, target: Target, where: str) -> None:
    ids_arr = np.asarray(ids).reshape(-1)
    bad = ids_arr[(ids_arr < 0) | (ids_arr >= target.n_corners)]
    if bad.size:
        msg = (
            f"{where}: expected ids in 0 .. {target.n_corners - 1} for this {target.kind} "
            f"target, got {sorted(set(bad.tolist()))[:10]}"
        )
        raise InvalidInputError(msg)


# ---- dict <-> objects -------------------------------------------------------------------------


# ---- files ------------------------------------------------------------------------------------


__all__ = [
    "MAX_TRANSLATION_M",
    "Dataset",
    "Frame",
    "RobotStreamRef",
]
