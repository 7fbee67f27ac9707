"""Import two timestamped pose streams (robot, camera) as a data set of pose-only frames.

`handeye import streams ROBOT.csv CAMERA.csv OUT` reads two CSVs in the layout of
`handeye.data.streams` (`t, x, y, z, qx, qy, qz, qw`, ETH ASL's hand_eye_calibration format) and
writes one pose-only frame per kept camera row: `camera_T_target` from the row, `time_s` its
camera time, `base_T_flange` the robot stream interpolated on SE(3) at that time. Camera rows
outside the robot stream, or inside a gap of it longer than `max_gap_s`, are dropped and
counted; when more than `max_frames` rows remain, every k-th is kept (evenly in time).

With `estimate_time_offset`, the robot stream is also written beside `dataset.json`
(`robot_stream.csv`, as `base_T_flange`) and the data set's `robot_stream` key asks
`handeye solve` to estimate the clock offset with the mount
(`handeye.solvers.time_offset`).

Conventions:
    The robot stream holds `base_T_flange` (or `flange_T_base`, `RobotStreamDirection`); the
    camera stream holds `target_T_camera` (the ETH data sets' camera pose in the target frame:
    with that reading their hand-eye residuals are consistent, with the other they are not) or
    `camera_T_target` (`CameraStreamDirection`). Both streams' times are seconds; their clocks
    may differ (that is what the offset estimate is for).
"""

from __future__ import annotations

import logging
import math
from dataclasses import asdict, dataclass
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np

from handeye.choices import Setup
from handeye.data import MAX_TRANSLATION_M, Dataset, Frame, RobotStreamRef
from handeye.data.streams import (
    DEFAULT_MAX_GAP_S,
    PoseStream,
    inverted,
    read_pose_stream,
    write_pose_stream,
)
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.io.importers.common import import_meta, make_frame, resolve_setup, write_dataset

logger = logging.getLogger(__name__)

KIND = "streams"

ROBOT_STREAM_FILE = "robot_stream.csv"
"""Where the data set keeps the robot stream (as `base_T_flange`) for the offset estimate."""

DEFAULT_MAX_FRAMES = 300
"""Most frames imported; more camera rows are subsampled evenly (0: keep every row)."""


class RobotStreamDirection(str, Enum):
    """What the robot stream's poses are."""

    BASE_T_FLANGE = "base_T_flange"
    FLANGE_T_BASE = "flange_T_base"


class CameraStreamDirection(str, Enum):
    """What the camera stream's poses are."""

    CAMERA_T_TARGET = "camera_T_target"
    TARGET_T_CAMERA = "target_T_camera"


@dataclass(slots=True)
class StreamCounts:
    """How many camera rows were read, dropped (by reason) and kept."""

    camera_rows: int = 0
    robot_rows: int = 0
    repeated_stamps: int = 0
    outside_robot_stream: int = 0
    in_robot_gap: int = 0
    subsampled_out: int = 0
    kept: int = 0

    def as_dict(self) -> dict[str, int]:
        """The counts as JSON (the field names)."""
        return asdict(self)


def _parse_direction(value: Any, kind: type[Enum], where: str) -> Any:
    try:
        return kind(value)
    except ValueError:
        names = " or ".join(repr(m.value) for m in kind)  # type: ignore[attr-defined]
        msg = f"{KIND}: {where}: expected {names}, got {value!r}"
        raise InvalidInputError(msg) from None


def _pose(stream: PoseStream, row: int) -> Pose:
    return Pose.from_quat_xyzw(stream.quat_xyzw[row], stream.translations[row])


def _kept_rows(
    robot: PoseStream,
    camera: PoseStream,
    counts: StreamCounts,
    *,
    max_frames: int,
    max_gap_s: float,
) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """Camera rows with a robot pose at their time (subsampled), and those poses."""
    rotation, translation, valid = robot.at(camera.times_s, max_gap_s=max_gap_s)
    start_s, end_s = robot.span_s
    outside = (camera.times_s < start_s) | (camera.times_s > end_s)
    counts.outside_robot_stream = int(outside.sum())
    counts.in_robot_gap = int((~valid & ~outside).sum())
    rows = np.flatnonzero(valid)
    if max_frames and len(rows) > max_frames:
        step = math.ceil(len(rows) / max_frames)
        counts.subsampled_out = len(rows) - len(rows[::step])
        rows = rows[::step]
    counts.kept = len(rows)
    return rows, (rotation[rows], translation[rows])


def _check_metres(stream: PoseStream, path: Path | str) -> None:
    """Refuse a stream whose translations are millimetres, naming its own file.

    Raises:
        InvalidInputError: If a translation is beyond `MAX_TRANSLATION_M` (no robot cell is).
    """
    norms = np.linalg.norm(stream.translations, axis=1)
    k = int(np.argmax(norms))
    if norms[k] > MAX_TRANSLATION_M:
        msg = (
            f"{KIND}: {path}: row at t = {stream.times_s[k]:.3f} s has a translation of "
            f"{norms[k]:.1f} m; expected metres (at most {MAX_TRANSLATION_M:g} m): this file looks "
            "like millimetres (divide its x, y, z by 1000)"
        )
        raise InvalidInputError(msg)


def _read_streams(
    robot_csv: Path | str,
    camera_csv: Path | str,
    robot_dir: RobotStreamDirection,
    camera_dir: CameraStreamDirection,
) -> tuple[PoseStream, PoseStream]:
    """Both streams read, checked for metres, as `base_T_flange` and `camera_T_target`."""
    robot = read_pose_stream(robot_csv)
    camera = read_pose_stream(camera_csv)
    for stream, path in ((robot, robot_csv), (camera, camera_csv)):
        _check_metres(stream, path)
    if robot_dir is RobotStreamDirection.FLANGE_T_BASE:
        robot = inverted(robot)
    if camera_dir is CameraStreamDirection.TARGET_T_CAMERA:
        camera = inverted(camera)
    return robot, camera


def import_streams(
    robot_csv: Path | str,
    camera_csv: Path | str,
    out_dir: Path | str,
    *,
    setup: Setup | str | None = None,
    robot_stream: RobotStreamDirection | str = RobotStreamDirection.BASE_T_FLANGE,
    camera_stream: CameraStreamDirection | str = CameraStreamDirection.TARGET_T_CAMERA,
    estimate_time_offset: bool = False,
    max_frames: int = DEFAULT_MAX_FRAMES,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
) -> Dataset:
    """Import a robot and a camera pose stream as pose-only frames at the camera's times.

    Args:
        robot_csv: Robot stream CSV (`t, x, y, z, qx, qy, qz, qw`).
        camera_csv: Camera stream CSV (same layout).
        out_dir: Folder to write `dataset.json` (and `robot_stream.csv`) into.
        setup: Eye-in-hand (default) or eye-to-hand.
        robot_stream: What the robot stream's poses are.
        camera_stream: What the camera stream's poses are.
        estimate_time_offset: Keep the robot stream so that `solve` estimates the offset.
        max_frames: Most frames to import (more camera rows are subsampled evenly; 0: all).
        max_gap_s: Longest robot stream gap interpolated over, seconds.

    Returns:
        The written data set; `meta["streams"]` holds the directions and the row counts.

    Raises:
        InvalidInputError: If a CSV is missing or malformed (naming file, row and column), a
            direction is unknown, or no camera row lies inside the robot stream.
    """
    robot_dir = _parse_direction(robot_stream, RobotStreamDirection, "robot_stream")
    camera_dir = _parse_direction(camera_stream, CameraStreamDirection, "camera_stream")
    if isinstance(max_frames, bool) or not isinstance(max_frames, int) or max_frames < 0:
        msg = f"{KIND}: max_frames: expected an integer >= 0 (0: every row), got {max_frames!r}"
        raise InvalidInputError(msg)
    chosen_setup = resolve_setup(setup, Setup.EYE_IN_HAND, kind=KIND, source_says=False)
    robot, camera = _read_streams(robot_csv, camera_csv, robot_dir, camera_dir)
    counts = StreamCounts(
        camera_rows=len(camera) + camera.n_dropped,
        robot_rows=len(robot) + robot.n_dropped,
        repeated_stamps=camera.n_dropped,
    )
    rows, (rotation, translation) = _kept_rows(
        robot, camera, counts, max_frames=max_frames, max_gap_s=max_gap_s
    )
    if not len(rows):
        start_s, end_s = robot.span_s
        msg = (
            f"{KIND}: no camera row of {camera_csv} lies inside the robot stream {robot_csv} "
            f"({start_s:.3f} .. {end_s:.3f} s, gaps up to {max_gap_s:g} s); expected both on "
            f"one clock to within the offset"
        )
        raise InvalidInputError(msg)
    frames: list[Frame] = [
        make_frame(
            f"{KIND}: {camera_csv}: camera row {int(row) + 1}",
            base_T_flange=Pose(rotation[k], translation[k]),
            camera_T_target=_pose(camera, int(row)),
            name=f"row{int(row) + 1:05d}",
            time_s=float(camera.times_s[row]),
        )
        for k, row in enumerate(rows)
    ]
    out = Path(out_dir)
    ref = None
    if estimate_time_offset:
        write_pose_stream(robot, out / ROBOT_STREAM_FILE)
        ref = RobotStreamRef(file=ROBOT_STREAM_FILE, estimate_time_offset=True, max_gap_s=max_gap_s)
    warnings = []
    if robot.n_dropped:
        warnings.append(
            f"{robot.n_dropped} robot row(s) repeat an earlier time (or go back) and were dropped"
        )
    meta = import_meta(
        KIND,
        Path(camera_csv),
        warnings,
        streams={
            "robot_csv": str(Path(robot_csv).resolve()),
            "camera_csv": str(Path(camera_csv).resolve()),
            "robot_stream": robot_dir.value,
            "camera_stream": camera_dir.value,
            "max_frames": max_frames,
            "max_gap_s": max_gap_s,
            "estimate_time_offset": estimate_time_offset,
            "counts": counts.as_dict(),
        },
    )
    logger.info("%s: kept %d of %d camera rows", KIND, counts.kept, counts.camera_rows)
    return write_dataset(
        out, setup=chosen_setup, target=None, frames=frames, meta=meta, robot_stream=ref
    )


__all__ = [
    "DEFAULT_MAX_FRAMES",
    "ROBOT_STREAM_FILE",
    "CameraStreamDirection",
    "RobotStreamDirection",
    "StreamCounts",
    "import_streams",
]
