"""The data path's frame preparation: which detected views it keeps (intrinsics.select_views)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import handeye.pipeline as pipeline
from handeye.pipeline import prepare_frames
from handeye.sim.synthetic import SceneConfig, make_scene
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

    monkeypatch.setattr(pipeline, "detect_images", detect_images)
    return scene


def test_prepare_frames_leaves_out_too_few_corners_and_the_odd_image_size(
    monkeypatch: pytest.MonkeyPatch,
):
    scene = _scene_with_fake_images(monkeypatch, {2: (1280, 960)}, few={5})
    board = Chessboard((CONFIG.board_cols, CONFIG.board_rows), CONFIG.square_size_m)
    for camera in (scene.camera, None):  # given, or calibrated from the same views
        prepared = prepare_frames(
            setup=scene.setup,
            target=board,
            camera=camera,
            base_T_flange=scene.base_T_flange,
            images=[Path(f"{i}.png") for i in range(CONFIG.n_frames)],
        )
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
