"""Pose streams: the CSV layout (errors name file, row and column) and SE(3) interpolation."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from handeye.data.streams import PoseStream, inverted, read_pose_stream, write_pose_stream
from handeye.errors import InvalidInputError
from handeye.geometry import Pose


def _two_samples() -> PoseStream:
    # A quarter turn about z and 1 m along x between t = 10 s and t = 11 s.
    end = Pose.from_rotvec([0.0, 0.0, math.pi / 2], [1.0, 0.0, 0.0])
    return PoseStream(
        times_s=np.array([10.0, 11.0]),
        translations=np.array([[0.0, 0.0, 0.0], end.translation]),
        quat_xyzw=np.array([[0.0, 0.0, 0.0, 1.0], end.quat_xyzw]),
    )


def test_streams_interpolation_is_slerp_and_linear_translation() -> None:
    rotation, translation, valid = _two_samples().at([10.0, 10.25, 11.0], max_gap_s=2.0)
    assert valid.all()
    quarter = Pose(rotation[1], translation[1])
    expected = Pose.from_rotvec([0.0, 0.0, math.pi / 8], [0.25, 0.0, 0.0])
    assert quarter.rotation_angle_to(expected) < 1e-12
    assert quarter.translation_distance_to(expected) < 1e-12
    assert np.allclose(translation[2], [1.0, 0.0, 0.0])


def test_streams_times_outside_or_in_a_gap_have_no_pose() -> None:
    stream = _two_samples()
    _, _, valid = stream.at([9.99, 10.5, 11.01], max_gap_s=2.0)
    assert valid.tolist() == [False, True, False]
    _, _, valid = stream.at([10.5], max_gap_s=0.5)  # the 1 s between the samples is a gap
    assert valid.tolist() == [False]


def test_streams_angular_speed_is_rotation_per_second() -> None:
    speeds = _two_samples().angular_speeds([10.0, 10.5, 11.0], max_gap_s=2.0)
    assert np.allclose(speeds, math.pi / 2)


def test_streams_csv_round_trip_and_repeated_stamps_dropped(tmp_path: Path) -> None:
    path = write_pose_stream(_two_samples(), tmp_path / "s.csv")
    text = path.read_text()
    lines = text.splitlines()
    path.write_text("# comment\n" + lines[0] + "\n" + lines[0] + "\n\n" + lines[1] + "\n")
    stream = read_pose_stream(path)
    assert len(stream) == 2
    assert stream.n_dropped == 1
    assert np.allclose(stream.quat_xyzw, _two_samples().quat_xyzw)
    back = inverted(inverted(stream))
    assert np.allclose(back.translations, stream.translations)


@pytest.mark.parametrize(
    ("row", "match"),
    [
        (
            "1.0, 0, 0, 0, 0, 0, 1",
            r"s.csv: row 2: expected 8 columns \(t, x, y, z, qx, qy, qz, qw\), got 7",
        ),
        (
            "1.0, 0, zero, 0, 0, 0, 0, 1",
            r"s.csv: row 2, column y: expected a finite number, got 'zero'",
        ),
        ("1.0, 0, 0, nan, 0, 0, 0, 1", r"row 2, column z: expected a finite number, got 'nan'"),
        ("1.0, 0, 0, 0, 0, 0, 0, 2", r"row 2, columns qx..qw: expected a unit quaternion"),
    ],
)
def test_streams_csv_errors_name_file_row_and_column(tmp_path: Path, row: str, match: str) -> None:
    path = tmp_path / "s.csv"
    path.write_text("0.0, 0, 0, 0, 0, 0, 0, 1\n" + row + "\n")
    with pytest.raises(InvalidInputError, match=match):
        read_pose_stream(path)


def test_streams_csv_missing_or_too_short(tmp_path: Path) -> None:
    with pytest.raises(InvalidInputError, match=r"nope.csv: cannot read the pose stream"):
        read_pose_stream(tmp_path / "nope.csv")
    path = tmp_path / "one.csv"
    path.write_text("0.0, 0, 0, 0, 0, 0, 0, 1\n0.0, 0, 0, 0, 0, 0, 0, 1\n")
    with pytest.raises(
        InvalidInputError, match=r"expected at least 2 rows with increasing times, got 1"
    ):
        read_pose_stream(path)
