"""The capture node's loop, with a fake TF buffer, a fake camera and a fake stdin (no ROS)."""

from __future__ import annotations

import importlib.util
import io
from pathlib import Path

import cv2
import numpy as np
import pytest

from handeye.camera import CameraModel
from handeye.dataset import load_dataset
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.ros.capture import (
    CaptureConfig,
    CaptureUnavailableError,
    build_parser,
    config_from_args,
    main,
    run_capture,
)
from handeye.setup import Setup
from handeye.targets import Chessboard


class FakeTf:
    """Walks through a list of robot poses, one per lookup of the base -> flange transform."""

    def __init__(self, robot: list[Pose], tracked: list[Pose], missing_at: set[int] = frozenset()):
        self.robot, self.tracked, self.missing_at = robot, tracked, missing_at
        self.calls = 0

    def lookup(self, parent: str, child: str) -> Pose:
        if (parent, child) == ("base_link", "tool0"):
            self.calls += 1
            if self.calls - 1 in self.missing_at:
                msg = f"tf {parent} -> {child}: not available"
                raise CaptureUnavailableError(msg)
            return self.robot[self.calls - 1]
        if (parent, child) == ("camera_optical", "tag_20"):
            return self.tracked[self.calls - 1]
        msg = f"tf {parent} -> {child}: unknown frames"
        raise CaptureUnavailableError(msg)


class FakeCamera:
    def __init__(self, rng: np.random.Generator) -> None:
        self.image = rng.integers(0, 256, size=(48, 64), dtype=np.uint8)
        self.model = CameraModel.from_focal(64, 48, 50.0, 50.0, 31.5, 23.5)

    def latest_image(self) -> np.ndarray:
        return self.image

    def camera_model(self) -> CameraModel | None:
        return self.model


def _poses(rng: np.random.Generator, n: int) -> list[Pose]:
    return [Pose.from_rotvec(rng.normal(size=3), rng.uniform(-0.5, 0.5, 3)) for _ in range(n)]


def _config(tmp_path: Path, **more: object) -> CaptureConfig:
    return CaptureConfig(
        out_dir=tmp_path / "set",
        base_frame="base_link",
        flange_frame="tool0",
        tracker_frame="camera_optical",
        target_frame="tag_20",
        **more,  # type: ignore[arg-type]
    )


def test_capture_pose_only_samples_persist_one_by_one(
    tmp_path: Path, rng: np.random.Generator
) -> None:
    robot, tracked = _poses(rng, 4), _poses(rng, 4)
    tf = FakeTf(robot, tracked, missing_at={1})
    out = io.StringIO()
    saved = run_capture(
        _config(tmp_path), tf, images=None, stdin=io.StringIO("\n\n\n\nq\n\n"), stdout=out
    )
    assert saved == 3  # the second Enter found no transform: skipped, not saved
    text = out.getvalue()
    assert text.startswith("enter to save a sample, q to quit\n")
    assert "skipped: tf base_link -> tool0: not available" in text
    assert "saved sample 3 to" in text
    dataset = load_dataset(tmp_path / "set")
    assert [f.kind.value for f in dataset.frames] == ["pose"] * 3
    for frame, k in zip(dataset.frames, (0, 2, 3), strict=True):
        assert frame.base_T_flange.is_close(robot[k], rot_tol_rad=1e-12, trans_tol_m=1e-12)
        assert frame.camera_T_target is not None
        assert frame.camera_T_target.is_close(tracked[k], rot_tol_rad=1e-12, trans_tol_m=1e-12)
    assert dataset.meta["capture"]["target_frame"] == "tag_20"


def test_capture_persists_each_sample_before_the_next(
    tmp_path: Path, rng: np.random.Generator
) -> None:
    robot, tracked = _poses(rng, 3), _poses(rng, 3)
    seen: list[int] = []

    class Watching(io.StringIO):
        def __iter__(self):  # type: ignore[override]
            for line in ["\n", "\n", "\n"]:
                if (tmp_path / "set" / "dataset.json").exists():
                    seen.append(len(load_dataset(tmp_path / "set").frames))
                yield line

    run_capture(
        _config(tmp_path),
        FakeTf(robot, tracked),
        images=None,
        stdin=Watching(),
        stdout=io.StringIO(),
    )
    assert seen == [1, 2]  # on disk after each Enter, before the next key press
    assert len(load_dataset(tmp_path / "set").frames) == 3  # end of input quits too


def test_capture_images_and_intrinsics(tmp_path: Path, rng: np.random.Generator) -> None:
    robot, tracked = _poses(rng, 2), _poses(rng, 2)
    camera = FakeCamera(rng)
    config = _config(tmp_path, target=Chessboard((7, 5), 0.03), setup=Setup.EYE_TO_HAND)
    run_capture(
        config,
        FakeTf(robot, tracked),
        images=camera,
        stdin=io.StringIO("\n\nq\n"),
        stdout=io.StringIO(),
    )
    dataset = load_dataset(tmp_path / "set")
    assert dataset.setup is Setup.EYE_TO_HAND
    assert [f.image for f in dataset.frames] == ["images/000.png", "images/001.png"]
    written = cv2.imread(str(tmp_path / "set" / "images" / "001.png"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(written, camera.image)
    assert dataset.camera is not None
    np.testing.assert_array_equal(dataset.camera.K, camera.model.K)
    stored = Pose.from_matrix(dataset.frames[1].meta["tracker_camera_T_target"])
    assert stored.is_close(tracked[1], rot_tol_rad=1e-12, trans_tol_m=1e-12)


def test_capture_refuses_an_existing_set_unless_appending(
    tmp_path: Path, rng: np.random.Generator
) -> None:
    robot, tracked = _poses(rng, 3), _poses(rng, 3)
    run_capture(
        _config(tmp_path),
        FakeTf(robot, tracked),
        images=None,
        stdin=io.StringIO("\nq\n"),
        stdout=io.StringIO(),
    )
    with pytest.raises(InvalidInputError, match="already holds a data set; pass --append"):
        run_capture(
            _config(tmp_path),
            FakeTf(robot, tracked),
            images=None,
            stdin=io.StringIO("\n"),
            stdout=io.StringIO(),
        )
    tf = FakeTf(robot[1:], tracked[1:])
    out = io.StringIO()
    run_capture(
        _config(tmp_path, append=True), tf, images=None, stdin=io.StringIO("\n\n"), stdout=out
    )
    assert "(3 in " in out.getvalue()
    names = [f.name for f in load_dataset(tmp_path / "set").frames]
    assert names == ["000", "001", "002"]


def test_capture_command_line_checks_without_ros(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(
        InvalidInputError, match="expected --image-topic, or --tracker-frame with --target-frame"
    ):
        config_from_args(build_parser().parse_args(["--out", str(tmp_path)]))
    with pytest.raises(InvalidInputError, match="--target: required with --image-topic"):
        config_from_args(build_parser().parse_args(["--image-topic", "/camera/image_raw"]))
    config = config_from_args(
        build_parser().parse_args(
            ["--out", str(tmp_path / "s"), "--tracker-frame", "cam", "--target-frame", "tag_20"]
        )
    )
    assert (config.base_frame, config.flange_frame) == ("base_link", "tool0")
    if importlib.util.find_spec("rclpy") is not None:
        pytest.skip("rclpy is installed here; the no-ROS message cannot be checked")
    code = main(
        ["--out", str(tmp_path / "s"), "--tracker-frame", "cam", "--target-frame", "tag_20"]
    )
    err = capsys.readouterr().err
    assert code == 1
    assert err.startswith("handeye-ros2-capture: error: rclpy is not available; source your ROS 2")
    assert main(["--out", str(tmp_path)]) == 1
    assert "expected --image-topic" in capsys.readouterr().err
