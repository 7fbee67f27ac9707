"""Timestamped pose streams: the CSV layout and interpolation on SE(3).

A pose stream is one pose per row, `t, x, y, z, qx, qy, qz, qw`: time in seconds, position in
metres, Hamilton quaternion with w last, no header row (ETH ASL's hand_eye_calibration layout;
blank lines and `#` comments are skipped). `PoseStream.at` interpolates it at any time: the
rotation along the geodesic between the two samples around that time (slerp), the translation
linearly; times outside the stream, or inside a gap longer than `max_gap_s`, have no pose.

Conventions:
    The stream's poses are whatever `parent_T_child` the file holds; the importer
    (`handeye.io.importers.streams`) says which and inverts where needed. Rows must have increasing times:
    a row whose time is not later than the previous row's is dropped (recorders repeat stamps)
    and counted in `n_dropped`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from handeye._types import FloatArray
from handeye.errors import InvalidInputError
from handeye.files import atomic_write_text

COLUMNS = ("t", "x", "y", "z", "qx", "qy", "qz", "qw")
"""The columns of a pose stream CSV row, in order."""

QUAT_NORM_TOL = 1e-3
"""Largest accepted deviation of a row's quaternion norm from 1 (it is then normalised)."""

DEFAULT_MAX_GAP_S = 0.1
"""Longest gap between two stream samples that is interpolated, seconds."""


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class PoseStream:
    """A stream of timestamped poses `parent_T_child`, increasing in time.

    Attributes:
        times_s: Sample times, seconds, shape (N,), strictly increasing.
        translations: Positions, metres, shape (N, 3).
        quat_xyzw: Hamilton unit quaternions, w last, shape (N, 4).
        n_dropped: Rows dropped when read (time not after the previous row's).
    """

    times_s: FloatArray
    translations: FloatArray
    quat_xyzw: FloatArray
    n_dropped: int = 0

    def __post_init__(self) -> None:
        times = np.array(self.times_s, dtype=np.float64).reshape(-1)
        trans = np.array(self.translations, dtype=np.float64).reshape(-1, 3)
        quats = np.array(self.quat_xyzw, dtype=np.float64).reshape(-1, 4)
        if not len(times) == len(trans) == len(quats) or len(times) < 2:
            msg = (
                f"pose stream: expected at least 2 samples with as many times, translations and "
                f"quaternions, got {len(times)}, {len(trans)} and {len(quats)}"
            )
            raise InvalidInputError(msg)
        if not np.all(np.diff(times) > 0):
            msg = "pose stream: expected strictly increasing times"
            raise InvalidInputError(msg)
        quats = quats / np.linalg.norm(quats, axis=1, keepdims=True)
        for name, value in (("times_s", times), ("translations", trans), ("quat_xyzw", quats)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    def __len__(self) -> int:
        return len(self.times_s)

    @property
    def span_s(self) -> tuple[float, float]:
        """First and last sample time, seconds."""
        return float(self.times_s[0]), float(self.times_s[-1])

    def rotations(self) -> Rotation:
        """The samples' rotations (one scipy Rotation holding N)."""
        return Rotation.from_quat(np.array(self.quat_xyzw))

    def at(
        self, times_s: Any, *, max_gap_s: float = DEFAULT_MAX_GAP_S
    ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
        """Interpolate the stream at `times_s` on SE(3) (slerp rotation, linear translation).

        Args:
            times_s: Query times, seconds, shape (M,).
            max_gap_s: Longest gap between the two samples around a time that is bridged.

        Returns:
            Rotation matrices (M, 3, 3), translations (M, 3) and whether each time has a pose
            (M,); times without one get the nearest sample's pose.
        """
        query = np.asarray(times_s, dtype=np.float64).reshape(-1)
        times = self.times_s
        k = np.clip(np.searchsorted(times, query, side="right") - 1, 0, len(times) - 2)
        dt = times[k + 1] - times[k]
        w = (query - times[k]) / dt
        valid = (w >= 0.0) & (w <= 1.0) & (dt <= max_gap_s)
        w = np.clip(w, 0.0, 1.0)
        before = Rotation.from_quat(self.quat_xyzw[k])
        rel = (before.inv() * Rotation.from_quat(self.quat_xyzw[k + 1])).as_rotvec()
        rotation = (before * Rotation.from_rotvec(w[:, None] * rel)).as_matrix()
        translation = (1.0 - w)[:, None] * self.translations[k] + w[:, None] * self.translations[
            k + 1
        ]
        return rotation, translation, valid

    def angular_speeds(self, times_s: Any, *, max_gap_s: float = DEFAULT_MAX_GAP_S) -> FloatArray:
        """Mean rotation speed between consecutive query times, rad/s, shape (M - 1,).

        NaN where either time has no pose. The hand-eye transform does not change it (the
        camera turns as fast as the flange), which is what the coarse time search relies on.
        """
        query = np.asarray(times_s, dtype=np.float64).reshape(-1)
        rotation, _, valid = self.at(query, max_gap_s=max_gap_s)
        speeds = rotation_speeds(rotation, query)
        speeds[~(valid[:-1] & valid[1:])] = np.nan
        return speeds


def rotation_speeds(rotation: FloatArray, times_s: FloatArray) -> FloatArray:
    """Mean rotation speed between consecutive rotations (M, 3, 3) at times (M,), rad/s."""
    rots = Rotation.from_matrix(rotation)
    angles = np.linalg.norm((rots[:-1].inv() * rots[1:]).as_rotvec(), axis=1)
    return np.asarray(angles / np.diff(times_s), dtype=np.float64)


def _row_values(line: str, path: Path, row: int) -> list[float]:
    tokens = [t.strip() for t in line.replace(";", ",").split(",")]
    if len(tokens) != len(COLUMNS):
        msg = (
            f"{path}: row {row}: expected {len(COLUMNS)} columns ({', '.join(COLUMNS)}), "
            f"got {len(tokens)}"
        )
        raise InvalidInputError(msg)
    values = []
    for column, token in zip(COLUMNS, tokens, strict=True):
        try:
            value = float(token)
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            msg = f"{path}: row {row}, column {column}: expected a finite number, got {token!r}"
            raise InvalidInputError(msg)
        values.append(value)
    norm = math.sqrt(sum(v * v for v in values[4:]))
    if abs(norm - 1.0) > QUAT_NORM_TOL:
        msg = (
            f"{path}: row {row}, columns qx..qw: expected a unit quaternion (norm 1 +- "
            f"{QUAT_NORM_TOL:g}), got norm {norm:.6g}"
        )
        raise InvalidInputError(msg)
    return values


def read_pose_stream(path: Path | str) -> PoseStream:
    """Read a pose stream CSV (`t, x, y, z, qx, qy, qz, qw` per row, no header).

    Raises:
        InvalidInputError: If the file is missing or unreadable, a row has the wrong number of
            columns, a value is not a finite number (naming file, row and column), a quaternion
            is not of unit norm, most rows go back in time, or fewer than 2 rows with
            increasing times remain (a row not later than every row before it is dropped).
    """
    file = Path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        msg = f"{file}: cannot read the pose stream: {err}"
        raise InvalidInputError(msg) from None
    rows = []
    for row, line in enumerate(text.splitlines(), start=1):
        stripped = line.split("#", 1)[0].strip()
        if stripped:
            rows.append(_row_values(stripped, file, row))
    data = np.asarray(rows, dtype=np.float64).reshape(-1, len(COLUMNS))
    _check_time_order(data[:, 0], file)
    keep = np.ones(len(data), dtype=bool)
    last = -math.inf
    for i, t in enumerate(data[:, 0]):
        keep[i] = t > last
        last = max(last, t)
    if int(keep.sum()) < 2:
        msg = f"{file}: expected at least 2 rows with increasing times, got {int(keep.sum())}"
        raise InvalidInputError(msg)
    data = data[keep]
    return PoseStream(
        times_s=data[:, 0],
        translations=data[:, 1:4],
        quat_xyzw=data[:, 4:8],
        n_dropped=int((~keep).sum()),
    )


def _check_time_order(times: FloatArray, file: Path) -> None:
    """Refuse a file whose rows are mostly out of time order.

    A logger's late sample (a row older than the one before it) or a repeated stamp is dropped
    by `read_pose_stream`, and real recordings have some (the ETH simulated arm: 13 %). When
    fewer than half the rows would be left in order, the file is not a stream in time order
    (its rows were shuffled or merged): interpolating what is left would make up poses.
    """
    running = np.maximum.accumulate(times)
    late = np.flatnonzero(times[1:] <= running[:-1]) + 1
    if late.size and 2 * late.size > len(times):
        k = int(late[0])
        msg = (
            f"{file}: {late.size} of {len(times)} rows go back in time (data row {k + 1} at "
            f"t = {times[k]:.6f} s follows t = {running[k - 1]:.6f} s): expected rows in time "
            "order; sort the file by its first column (time)"
        )
        raise InvalidInputError(msg)


def write_pose_stream(stream: PoseStream, path: Path | str) -> Path:
    """Write a pose stream CSV in the same layout (full precision), atomically."""
    data = np.column_stack([stream.times_s, stream.translations, stream.quat_xyzw])
    lines = [", ".join(repr(float(v)) for v in row) for row in data]
    return atomic_write_text(Path(path), "\n".join(lines) + "\n")


def inverted(stream: PoseStream) -> PoseStream:
    """The stream of the inverse poses (`child_T_parent` from `parent_T_child`)."""
    inverse = stream.rotations().inv()
    return PoseStream(
        times_s=stream.times_s,
        translations=-inverse.apply(np.array(stream.translations)),
        quat_xyzw=inverse.as_quat(),
        n_dropped=stream.n_dropped,
    )


__all__ = [
    "COLUMNS",
    "DEFAULT_MAX_GAP_S",
    "PoseStream",
    "inverted",
    "read_pose_stream",
    "rotation_speeds",
    "write_pose_stream",
]
