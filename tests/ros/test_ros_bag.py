"""Rosbag import: simulated ROS 1 / ROS 2 bags in, the simulator's true mount out."""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

import handeye.cli.main as cli_main
from handeye.calibration import calibrate_prepared
from handeye.calibration.prepare import prepare_dataset
from handeye.data import load_dataset
from handeye.errors import InvalidInputError
from handeye.io.importers import import_dataset
from handeye.ros.bag import RosbagOptions, StillnessCriteria, import_rosbag
from helpers import assert_pose_close
from helpers.rosbag_sim import (
    CAMERA,
    JOINT_NAMES,
    STILL_S,
    T0_S,
    TARGET,
    expected_class,
    image_times,
    write_sim_bag,
)

pytest.importorskip("rosbags")

N_MOMENTS = 10
SHARP_ROT_TOL_RAD = math.radians(0.1)
SHARP_TRANS_TOL_M = 1e-3
IMAGE_OPTIONS = RosbagOptions(
    base_frame="base_link",
    flange_frame="tool0",
    image_topic="/camera/image_raw",
    camera_info_topic="/camera/camera_info",
)


def _bag_name(version: int) -> str:
    return "run.bag" if version == 1 else "run"


def _expected_counts() -> Counter[str]:
    return Counter(expected_class(t, N_MOMENTS) for t in image_times(N_MOMENTS))


def _in_still_phase(time_s: float) -> bool:
    local = (time_s - T0_S) % 2.0
    return time_s < T0_S or time_s > T0_S + 2.0 * (N_MOMENTS - 1) or local <= STILL_S


@pytest.mark.parametrize(
    ("version", "encoding"), [(2, "mono8"), (1, "mono16"), (2, "compressed-png")]
)
def test_rosbag_images_recover_the_true_mount(tmp_path: Path, version: int, encoding: str) -> None:
    bag = write_sim_bag(
        tmp_path / _bag_name(version),
        version=version,
        rng=np.random.default_rng(7),
        n_moments=N_MOMENTS,
        encoding=encoding,
    )
    dataset = import_rosbag(bag.path, tmp_path / "set", options=IMAGE_OPTIONS, target=TARGET)
    expected = _expected_counts()
    counts = dataset.meta["rosbag"]["counts"]
    assert counts["samples"] == bag.n_images == len(image_times(N_MOMENTS))
    assert counts["moving"] == expected["moving"] > 0
    assert counts["no_tf"] == expected["no_tf"]
    assert counts["still_moments"] == counts["kept"] == N_MOMENTS
    assert counts["same_still_moment"] == expected["still"] - N_MOMENTS
    assert all(_in_still_phase(f.time_s) for f in dataset.frames)
    assert all((tmp_path / "set" / f.image).is_file() for f in dataset.frames)
    assert dataset.camera is not None
    np.testing.assert_allclose(dataset.camera.K, CAMERA.K)
    np.testing.assert_allclose(dataset.camera.dist, CAMERA.dist5)

    reloaded = load_dataset(tmp_path / "set")
    cal = calibrate_prepared(prepare_dataset(reloaded))
    assert cal.prepared.n_used == N_MOMENTS
    assert_pose_close(
        cal.mount, bag.scene.mount, rot_tol_rad=SHARP_ROT_TOL_RAD, trans_tol_m=SHARP_TRANS_TOL_M
    )


def test_rosbag_tracker_tf_gives_exact_pose_only_frames(tmp_path: Path) -> None:
    bag = write_sim_bag(
        tmp_path / "run.bag",
        version=1,
        rng=np.random.default_rng(11),
        n_moments=N_MOMENTS,
        encoding=None,
        tracker=True,
    )
    options = RosbagOptions(
        base_frame="base_link",
        flange_frame="tool0",
        tracker_frame="camera_optical_frame",
        target_frame="tag_20",
    )
    dataset = import_rosbag(bag.path, tmp_path / "set", options=options)
    assert [f.kind.value for f in dataset.frames] == ["pose"] * N_MOMENTS
    counts = dataset.meta["rosbag"]["counts"]
    assert counts["samples"] == bag.n_tracker
    assert counts["still_moments"] == N_MOMENTS
    assert counts["moving"] > 0
    # Robot poses through the chain base_link -> base_link_inertia -> flange -> tool0.
    for frame in dataset.frames:
        assert any(
            frame.base_T_flange.is_close(v, rot_tol_rad=1e-9, trans_tol_m=1e-9) for v in bag.views
        )
    cal = calibrate_prepared(prepare_dataset(dataset))
    assert_pose_close(cal.mount, bag.scene.mount, rot_tol_rad=1e-8, trans_tol_m=1e-8)


@pytest.mark.parametrize("version", [1, 2])
def test_rosbag_joint_states_become_the_frames_joints_and_name_the_arm(
    tmp_path: Path, version: int
) -> None:
    bag = write_sim_bag(
        tmp_path / _bag_name(version),
        version=version,
        rng=np.random.default_rng(12),
        n_moments=5,
        encoding=None,
        tracker=True,
        joints=True,
    )
    options = RosbagOptions(
        base_frame="base_link",
        flange_frame="tool0",
        tracker_frame="camera_optical_frame",
        target_frame="tag_20",
        joint_states_topic="/joint_states",
        joint_names=JOINT_NAMES,
        robot_model="ur5e",
    )
    dataset = import_rosbag(bag.path, tmp_path / "set", options=options)
    assert dataset.robot is not None
    assert dataset.robot.model == "ur5e"
    model = dataset.robot.arm()
    for frame in dataset.frames:
        # The bag lists the joints in reverse; the frame holds them in kinematic order, and
        # the gripper's own messages are left out.
        assert frame.joints_rad is not None
        fk = model.flange_pose(np.array(frame.joints_rad))
        assert fk.is_close(frame.base_T_flange, rot_tol_rad=1e-9, trans_tol_m=1e-9)
    assert "joint" not in " ".join(dataset.meta["import"].get("warnings", []))
    # With the robot model, its ROS driver's joint names are the default order.
    defaulted = import_rosbag(
        bag.path,
        tmp_path / "set2",
        options=dataclasses.replace(options, joint_names=None),
    )
    for frame, expected in zip(defaulted.frames, dataset.frames, strict=True):
        assert frame.joints_rad == pytest.approx(expected.joints_rad, abs=1e-12)
    # A wrong order is caught at import: the joints do not give the poses.
    wrong = import_rosbag(
        bag.path,
        tmp_path / "set3",
        options=dataclasses.replace(options, joint_names=JOINT_NAMES[::-1]),
    )
    assert any(
        "the joints do not give base_T_flange" in w for w in wrong.meta["import"]["warnings"]
    )
    with pytest.raises(InvalidInputError, match="joint_names: expected 6 names"):
        dataclasses.replace(options, joint_names=("a", "b"))
    with pytest.raises(InvalidInputError, match="joint_names needs joint_states_topic"):
        RosbagOptions(base_frame="b", flange_frame="f", image_topic="/i", joint_names=("a",))
    with pytest.raises(InvalidInputError, match="robot: expected one of"):
        RosbagOptions(base_frame="b", flange_frame="f", image_topic="/i", robot_model="ur99")


@pytest.fixture(scope="module")
def small_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("bag")
    bag = write_sim_bag(
        folder / "run", version=2, rng=np.random.default_rng(5), n_moments=4, encoding="bgr8"
    )
    return bag.path


def test_rosbag_all_still_frames_and_stricter_window(small_bag: Path, tmp_path: Path) -> None:
    every = import_rosbag(
        small_bag,
        tmp_path / "every",
        options=RosbagOptions(
            base_frame="base_link",
            flange_frame="tool0",
            image_topic="/camera/image_raw",
            one_per_still_moment=False,
        ),
        target=TARGET,
    )
    times = image_times(4)
    assert len(every.frames) == sum(expected_class(t, 4) == "still" for t in times)
    assert every.camera is None  # no camera_info topic given
    strict = import_rosbag(
        small_bag,
        tmp_path / "strict",
        options=RosbagOptions(
            base_frame="base_link",
            flange_frame="tool0",
            image_topic="/camera/image_raw",
            stillness=StillnessCriteria(window_s=0.45),
            one_per_still_moment=False,
        ),
        target=TARGET,
    )
    assert len(strict.frames) == sum(expected_class(t, 4, 0.45) == "still" for t in times)
    assert len(strict.frames) < len(every.frames)


def test_rosbag_cli_states_the_criterion_and_counts(
    small_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = cli_main.main(
        [
            "import",
            "rosbag",
            str(small_bag),
            str(tmp_path / "out"),
            "--base-frame",
            "base_link",
            "--flange-frame",
            "tool0",
            "--image-topic",
            "/camera/image_raw",
            "--camera-info-topic",
            "/camera/camera_info",
            "--target",
            "chessboard:7x5:0.03",
        ]
    )
    out = capsys.readouterr().out
    assert code == 0
    lines = out.splitlines()
    assert lines[0].startswith("Imported 4 frames (4 images) from rosbag source")
    assert "camera 640x480 intrinsics given" in lines[0]
    moving = sum(expected_class(t, 4) == "moving" for t in image_times(4))
    assert lines[1].startswith(
        "Still moments: 4 (flange below 1 mm/s and 0.1 deg/s within +-0.25 s"
    )
    assert f"skipped {moving} while moving" in lines[1]
    assert load_dataset(tmp_path / "out").meta["rosbag"]["counts"]["kept"] == 4


@pytest.mark.parametrize(
    ("options", "target", "match"),
    [
        (
            RosbagOptions(base_frame="base_link", flange_frame="tool0", image_topic="/nope"),
            TARGET,
            r"image topic '/nope' not in the bag \(topics of that type: /camera/image_raw\)",
        ),
        (
            RosbagOptions(
                base_frame="base_link", flange_frame="wrist", image_topic="/camera/image_raw"
            ),
            TARGET,
            r"frame 'wrist' not in the bag's TF \(frames: base_link, base_link_inertia, flange, tool0\)",
        ),
        (IMAGE_OPTIONS, None, "target: required with an image topic"),
    ],
)
def test_rosbag_errors_name_what_is_missing(
    small_bag: Path, tmp_path: Path, options: RosbagOptions, target: object, match: str
) -> None:
    with pytest.raises(InvalidInputError, match=match):
        import_rosbag(small_bag, tmp_path / "out", options=options, target=target)  # type: ignore[arg-type]


def test_rosbag_options_validation_and_dispatch(tmp_path: Path) -> None:
    with pytest.raises(
        InvalidInputError, match="either an image topic or tracker and target frames, got neither"
    ):
        RosbagOptions(base_frame="base_link", flange_frame="tool0")
    with pytest.raises(InvalidInputError, match="got both"):
        RosbagOptions(
            base_frame="b", flange_frame="f", image_topic="/i", tracker_frame="c", target_frame="t"
        )
    with pytest.raises(InvalidInputError, match="tracker_frame and target_frame go together"):
        RosbagOptions(base_frame="b", flange_frame="f", tracker_frame="c")
    with pytest.raises(
        InvalidInputError, match=r"got 'rosbag' \(bags are read by handeye\.ros\.import_rosbag"
    ):
        import_dataset("rosbag", tmp_path, tmp_path / "out")
    with pytest.raises(InvalidInputError, match=r"rosbag: .*missing\.bag not found"):
        import_rosbag(tmp_path / "missing.bag", tmp_path / "out", options=IMAGE_OPTIONS)
    assert not (tmp_path / "out").exists()
