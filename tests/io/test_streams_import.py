"""`import_streams`: pose-only frames at camera times, counts of dropped rows, the stream key."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from handeye.calibration import calibrate_dataset
from handeye.choices import Setup
from handeye.data import load_dataset
from handeye.errors import InvalidInputError
from handeye.io.importers.streams import ROBOT_STREAM_FILE, import_streams
from helpers import assert_pose_close
from helpers.streams_sim import MOUNT, flange_pose, make_streams, write_streams

OFFSET_S = 0.04


@pytest.fixture
def streams_dir(tmp_path: Path, rng: np.random.Generator) -> Path:
    write_streams(make_streams(rng=rng, offset_s=OFFSET_S), tmp_path / "src")
    return tmp_path / "src"


def test_import_streams_frames_at_camera_times(streams_dir: Path, tmp_path: Path) -> None:
    dataset = import_streams(
        streams_dir / "robot.csv",
        streams_dir / "camera.csv",
        tmp_path / "out",
        camera_stream="camera_T_target",
        max_frames=50,
    )
    counts = dataset.meta["streams"]["counts"]
    assert counts["camera_rows"] == 194
    assert counts["kept"] == len(dataset.frames) == 49  # every 4th of the 194 inside
    assert counts["subsampled_out"] == 194 - 49
    frame = dataset.frames[3]
    assert frame.time_s is not None
    assert frame.camera_T_target is not None
    # base_T_flange is the robot stream at the camera time, as stored (no offset applied).
    assert_pose_close(
        frame.base_T_flange, flange_pose(frame.time_s), rot_tol_rad=1e-4, trans_tol_m=1e-5
    )
    assert dataset.robot_stream is None
    assert not (tmp_path / "out" / ROBOT_STREAM_FILE).exists()


def test_import_streams_drops_rows_outside_the_robot_stream(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    sim = make_streams(rng=rng, offset_s=0.9)  # the camera's last rows are after the robot's
    robot, camera = write_streams(sim, tmp_path / "src")
    dataset = import_streams(robot, camera, tmp_path / "out", camera_stream="camera_T_target")
    counts = dataset.meta["streams"]["counts"]
    expected = int(np.sum(sim.camera.times_s > sim.robot.span_s[1]))
    assert counts["outside_robot_stream"] == expected > 0
    assert counts["kept"] == 194 - expected


@pytest.fixture
def offset_set(streams_dir: Path, tmp_path: Path) -> Path:
    """The simulated streams imported with --estimate-time-offset."""
    out = tmp_path / "out"
    import_streams(
        streams_dir / "robot.csv",
        streams_dir / "camera.csv",
        out,
        camera_stream="camera_T_target",
        estimate_time_offset=True,
    )
    return out


@pytest.mark.slow
def test_import_streams_keeps_the_robot_stream_and_solve_estimates_the_offset(
    offset_set: Path,
) -> None:
    out = offset_set
    doc = json.loads((out / "dataset.json").read_text())
    assert doc["robot_stream"] == {
        "file": ROBOT_STREAM_FILE,
        "estimate_time_offset": True,
        "max_gap_s": 0.1,
    }
    cal = calibrate_dataset(load_dataset(out))
    assert cal.time_offset is not None
    assert abs(cal.time_offset.seconds - OFFSET_S) < 1e-3
    assert_pose_close(cal.mount, MOUNT, rot_tol_rad=1e-3, trans_tol_m=2e-3)
    # Without the stream file the data set still solves, at the stored poses, and says so.
    (out / ROBOT_STREAM_FILE).unlink()
    plain = calibrate_dataset(load_dataset(out))
    assert plain.time_offset is None
    assert any("time offset was not estimated" in w for w in plain.warnings)


@pytest.mark.slow
def test_import_streams_offset_widens_the_mount_error_bar(offset_set: Path) -> None:
    from dataclasses import replace

    from handeye.calibration import calibrate_prepared
    from handeye.calibration.prepare import prepare_dataset

    dataset = load_dataset(offset_set)
    cal = calibrate_dataset(dataset)
    moved = prepare_dataset(dataset)
    assert moved.time_offset is not None
    fixed = calibrate_prepared(replace(moved, alignment=None))  # the offset taken as known
    assert cal.covariance is not None
    assert fixed.covariance is not None
    assert np.all(np.diag(cal.covariance) >= np.diag(fixed.covariance))
    assert np.trace(cal.covariance) > np.trace(fixed.covariance)


def test_import_streams_errors(streams_dir: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("0.0, 0, 0, 0, 0, 0, 0, 1\n1.0, 0, 0, 0, 0, 0, 0\n")
    with pytest.raises(InvalidInputError, match=r"bad.csv: row 2: expected 8 columns"):
        import_streams(streams_dir / "robot.csv", bad, tmp_path / "out")
    with pytest.raises(InvalidInputError, match=r"robot_stream: expected 'base_T_flange' or"):
        import_streams(
            streams_dir / "robot.csv",
            streams_dir / "camera.csv",
            tmp_path / "out",
            robot_stream="flange_T_camera",
        )
    late = tmp_path / "late.csv"
    late.write_text("5000.0, 0, 0, 0, 0, 0, 0, 1\n5001.0, 0, 0, 0, 0, 0, 0, 1\n")
    with pytest.raises(InvalidInputError, match=r"no camera row of .*late.csv lies inside"):
        import_streams(streams_dir / "robot.csv", late, tmp_path / "out")


def test_import_streams_eye_to_hand(tmp_path: Path, rng: np.random.Generator) -> None:
    sim = make_streams(rng=rng, offset_s=-0.03, setup=Setup.EYE_TO_HAND)
    robot, camera = write_streams(sim, tmp_path / "src")
    out = tmp_path / "out"
    import_streams(
        robot,
        camera,
        out,
        setup="eye-to-hand",
        camera_stream="camera_T_target",
        estimate_time_offset=True,
    )
    cal = calibrate_dataset(load_dataset(out))
    assert cal.time_offset is not None
    assert abs(cal.time_offset.seconds + 0.03) < 1e-3
    assert_pose_close(cal.mount, sim.mount, rot_tol_rad=1e-3, trans_tol_m=3e-3)
