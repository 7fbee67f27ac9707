"""Rosbag import with --estimate-time-offset: moving frames, the robot stream, blur, recovery."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from handeye.calibration import calibrate_dataset
from handeye.data import load_dataset
from handeye.io.importers.streams import ROBOT_STREAM_FILE
from handeye.ros.bag import RosbagOptions, import_rosbag
from handeye.ros.stillness import BlurLimit
from handeye.solvers.time_offset import TimeOffset
from helpers import assert_pose_close
from helpers.rosbag_sim import TARGET, write_sim_bag

pytest.importorskip("rosbags")

RECOVERY_TOL_S = 2e-3
MAX_STD_S = 1e-4
"""The simulated bags' offsets are known to 0.012-0.016 ms (one sigma); this is the ceiling."""


def _assert_recovered(found: TimeOffset, offset_s: float) -> None:
    """Within 3 of its own sigma of the offset written into the bag, and a sigma that small."""
    assert found.std_seconds < MAX_STD_S, found
    assert abs(found.seconds - offset_s) < 3.0 * found.std_seconds, (found, offset_s)
    assert abs(found.seconds - offset_s) < RECOVERY_TOL_S


N_MOMENTS = 8
TRACKER = RosbagOptions(
    base_frame="base_link",
    flange_frame="tool0",
    tracker_frame="camera_optical_frame",
    target_frame="tag_20",
    estimate_time_offset=True,
)
IMAGES = RosbagOptions(
    base_frame="base_link",
    flange_frame="tool0",
    image_topic="/camera/image_raw",
    camera_info_topic="/camera/camera_info",
    estimate_time_offset=True,
)


def _tracker_offset(tmp_path: Path, offset_s: float, version: int, seed: int) -> TimeOffset:
    bag = write_sim_bag(
        tmp_path / ("run.bag" if version == 1 else "run"),
        version=version,
        rng=np.random.default_rng(seed),
        n_moments=N_MOMENTS,
        tracker=True,
        encoding=None,
        camera_time_offset_s=offset_s,
    )
    dataset = import_rosbag(bag.path, tmp_path / "set", options=TRACKER)
    assert dataset.robot_stream is not None
    assert (tmp_path / "set" / ROBOT_STREAM_FILE).is_file()
    cal = calibrate_dataset(load_dataset(tmp_path / "set"))
    assert cal.time_offset is not None
    assert_pose_close(cal.mount, bag.scene.mount, rot_tol_rad=1e-3, trans_tol_m=1e-3)
    return cal.time_offset


def test_bag_time_offset_tracker_keeps_moving_samples(tmp_path: Path) -> None:
    _assert_recovered(_tracker_offset(tmp_path, 0.06, version=2, seed=3), 0.06)
    counts = load_dataset(tmp_path / "set").meta["rosbag"]["counts"]
    assert counts["kept"] == counts["samples"] - counts["no_tf"]  # moving ones included


@pytest.mark.slow
@pytest.mark.parametrize(("offset_s", "seed"), [(-0.1, 2381), (0.1, 2382)])
def test_bag_time_offset_tracker_recovered(tmp_path: Path, offset_s: float, seed: int) -> None:
    # Each offset its own noise draw (seeds of no other test), so the recoveries are independent.
    _assert_recovered(_tracker_offset(tmp_path, offset_s, version=1, seed=seed), offset_s)


@pytest.mark.slow
def test_bag_time_offset_images_recovered(tmp_path: Path) -> None:
    bag = write_sim_bag(
        tmp_path / "run.bag",
        version=1,
        rng=np.random.default_rng(2383),
        n_moments=N_MOMENTS,
        camera_time_offset_s=0.07,
    )
    dataset = import_rosbag(bag.path, tmp_path / "set", options=IMAGES, target=TARGET)
    speeds = [f.meta["flange_angular_speed_rad_per_s"] for f in dataset.frames]
    assert max(speeds) > 0.1  # frames taken while moving are in
    cal = calibrate_dataset(load_dataset(tmp_path / "set"))
    assert cal.time_offset is not None
    _assert_recovered(cal.time_offset, 0.07)
    assert_pose_close(cal.mount, bag.scene.mount, rot_tol_rad=math.radians(0.1), trans_tol_m=1e-3)


def test_bag_time_offset_blur_limit_drops_fast_frames(tmp_path: Path) -> None:
    bag = write_sim_bag(tmp_path / "run.bag", version=1, rng=np.random.default_rng(4), n_moments=3)
    options = dataclasses.replace(IMAGES, exposure_s=0.008, max_blur_px=1.0)
    dataset = import_rosbag(bag.path, tmp_path / "set", options=options, target=TARGET)
    info = dataset.meta["rosbag"]
    assert info["blur"]["focal_px"] == 520.0
    assert info["counts"]["blurred"] > 0
    for frame in dataset.frames:
        assert frame.meta["corner_speed_px_per_s"] * 0.008 <= 1.0


def test_bag_time_offset_blur_limit_numbers() -> None:
    blur = BlurLimit(exposure_s=0.008, focal_px=600.0, max_blur_px=1.0, target_distance_m=0.5)
    # 1 px in 8 ms at 600 px focal length: 0.208 rad/s of rotation, or 0.104 m/s at 0.5 m.
    assert blur.corner_speed_px_per_s((0.0, 0.2)) == pytest.approx(120.0)
    assert not blur.is_blurred((0.0, 0.2))
    assert blur.is_blurred((0.0, 0.21))
    assert not blur.is_blurred((0.1, 0.0))
    assert blur.is_blurred((0.105, 0.0))
