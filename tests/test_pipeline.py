"""The data path's frame preparation (`handeye.calibration.prepare`): sources, views kept, camera, numbering."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import handeye.targets.cache as cache
from handeye.calibration.prepare import PreparedFrames, prepare_frames
from handeye.camera import CameraModel
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.sim.synthetic import SceneConfig, SyntheticScene, make_scene
from handeye.targets import Chessboard, DetectionOutcome
from handeye.targets.base import Detection

CONFIG = SceneConfig(n_frames=8, pixel_noise_px=0.2)


def _scene_with_fake_images(
    monkeypatch: pytest.MonkeyPatch, sizes: dict[int, tuple[int, int]], few: set[int]
):
    scene = make_scene(CONFIG, rng=np.random.default_rng(7))
    width, height = scene.camera.width, scene.camera.height

    def detect_images(target, images, *, workers=2, progress=None):
        outcomes = []
        for i, _ in enumerate(images):
            d = scene.detections[i]
            if i in few:
                d = Detection(d.ids[:3], d.pixels[:3], d.object_points[:3])
            outcomes.append(DetectionOutcome(i, d, None, sizes.get(i, (width, height))))
        return tuple(outcomes)

    monkeypatch.setattr(cache, "detect_images", detect_images)
    return scene


def _board() -> Chessboard:
    return Chessboard((CONFIG.board_cols, CONFIG.board_rows), CONFIG.square_size_m)


def _prepared(scene: SyntheticScene, camera: CameraModel | None) -> PreparedFrames:
    """The scene's fake images prepared with `camera` (None: calibrated from the views)."""
    return prepare_frames(
        setup=scene.setup,
        target=_board(),
        camera=camera,
        base_T_flange=scene.base_T_flange,
        images=[Path(f"{i}.png") for i in range(CONFIG.n_frames)],
    )


def test_prepare_frames_leaves_out_too_few_corners_and_the_odd_image_size(
    monkeypatch: pytest.MonkeyPatch,
):
    scene = _scene_with_fake_images(monkeypatch, {2: (1280, 960)}, few={5})
    board = _board()
    for camera in (scene.camera, None):  # given, or calibrated from the same views
        prepared = _prepared(scene, camera)
        reasons = {s.index: s.reason for s in prepared.status if not s.used}
        size = f"{scene.camera.width}x{scene.camera.height}"
        assert reasons == {
            2: f"image size 1280x960 differs from {size}",
            5: f"only 3 corners, need >= {board.min_corners}",
        }
        assert prepared.indices == (0, 1, 3, 4, 6, 7)
        assert prepared.camera is not None
        assert (prepared.camera.width, prepared.camera.height) == (
            scene.camera.width,
            scene.camera.height,
        )
        assert (prepared.intrinsics is None) == (camera is not None)


def test_prepare_frames_takes_exactly_one_source_per_frame() -> None:
    scene = make_scene(CONFIG, rng=np.random.default_rng(1))
    board = Chessboard((CONFIG.board_cols, CONFIG.board_rows), CONFIG.square_size_m)
    common = {"setup": scene.setup, "target": board, "camera": scene.camera}
    with pytest.raises(
        InvalidInputError, match=r"^corners: expected 8 entries \(one per robot pose\), got 7"
    ):
        prepare_frames(**common, base_T_flange=scene.base_T_flange, corners=scene.detections[:7])
    both = list(scene.camera_T_target_true)
    with pytest.raises(
        InvalidInputError, match=r"^frame 0: expected exactly one of image, corners, pose"
    ):
        prepare_frames(
            **common, base_T_flange=scene.base_T_flange, corners=scene.detections, poses=both
        )
    with pytest.raises(InvalidInputError, match=r"^target: missing"):
        prepare_frames(setup=scene.setup, target=None, camera=scene.camera,
                       base_T_flange=scene.base_T_flange, corners=scene.detections)  # fmt: skip


def test_prepare_frames_pose_only_frames_pass_through() -> None:
    scene = make_scene(CONFIG, rng=np.random.default_rng(2))
    prepared = prepare_frames(
        setup=scene.setup,
        target=None,
        camera=None,
        base_T_flange=scene.base_T_flange,
        poses=scene.camera_T_target_true,
    )
    assert prepared.n_used == 8
    assert prepared.camera is None
    assert all(d is None for d in prepared.detections)
    assert all(p is None for p in prepared.pnp_rms_px)
    assert [s.kind for s in prepared.status] == ["pose"] * 8
    assert prepared.camera_T_target[3] is scene.camera_T_target_true[3]


def test_prepare_frames_rescales_a_camera_given_for_another_image_size(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    scene = _scene_with_fake_images(monkeypatch, {}, few=set())
    board = Chessboard((CONFIG.board_cols, CONFIG.board_rows), CONFIG.square_size_m)
    half = scene.camera.rescaled(scene.camera.width // 2, scene.camera.height // 2)
    prepared = prepare_frames(
        setup=scene.setup,
        target=board,
        camera=half,
        base_T_flange=scene.base_T_flange,
        images=[Path(f"{i}.png") for i in range(CONFIG.n_frames)],
    )
    assert (prepared.camera.width, prepared.camera.height) == (
        scene.camera.width,
        scene.camera.height,
    )
    assert any("rescaled the intrinsics" in w for w in prepared.warnings)


def test_prepare_frames_numbers_a_symmetric_board_consistently() -> None:
    config = SceneConfig(n_frames=10, pixel_noise_px=0.1, board_cols=8, board_rows=6)
    scene = make_scene(config, rng=np.random.default_rng(4))
    board = Chessboard((8, 6), config.square_size_m)
    assert board.symmetric
    flipped = [board.flip_detection(d) if k % 3 == 0 else d for k, d in enumerate(scene.detections)]
    common = {"setup": scene.setup, "target": board, "camera": scene.camera, "corners": flipped}
    prepared = prepare_frames(**common, base_T_flange=scene.base_T_flange)
    assert prepared.n_used == 10
    renumbered = sorted(
        int(w.split()[1].rstrip(":")) for w in prepared.warnings if "renumbered" in w
    )
    assert renumbered == [0, 3, 6, 9]
    for pose, truth in zip(prepared.camera_T_target, scene.camera_T_target_true, strict=True):
        assert pose.translation_distance_to(truth) < 2e-3
    # Robot poses that fit no numbering (transposed rotations): every frame is kept as detected,
    # for the doctor to name the mistake, instead of most frames being rejected.
    wrong = [Pose(g.rotation.T, g.translation) for g in scene.base_T_flange]
    kept = prepare_frames(**common, base_T_flange=wrong)
    assert kept.n_used == 10
    assert any("symmetric board" in w for w in kept.warnings)


def test_intrinsics_calibrated_from_the_views_carry_their_covariance_into_the_bundle(
    monkeypatch: pytest.MonkeyPatch,
):
    from handeye.calibration.fit import _bundle_options
    from handeye.calibration.options import DEFAULT_OPTIONS

    scene = _scene_with_fake_images(monkeypatch, {}, few=set())
    prepared = _prepared(scene, None)
    assert prepared.intrinsics is not None
    cov = np.asarray(_bundle_options(prepared, DEFAULT_OPTIONS).intrinsics_covariance)
    n = prepared.intrinsics.covariance.shape[0]
    np.testing.assert_array_equal(cov[:n, :n], prepared.intrinsics.covariance)
    assert np.all(cov[n:] == 0.0)
    given = replace(prepared, intrinsics=None)
    assert _bundle_options(given, DEFAULT_OPTIONS).intrinsics_covariance is None
