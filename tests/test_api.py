"""The Python facade `handeye.calibrate` and friends, on synthetic truth."""

from __future__ import annotations

import numpy as np
import pytest

import handeye
from handeye.sim.synthetic import SceneConfig, make_scene
from helpers import assert_pose_close


@pytest.mark.parametrize("setup", ["eye-in-hand", "eye-to-hand"])
def test_calibrate_corners_recovers_noise_free_truth(setup):
    scene = make_scene(
        SceneConfig(setup=handeye.Setup(setup), pixel_noise_px=0.0), rng=np.random.default_rng(3)
    )
    result = handeye.calibrate(
        base_T_flange=[p.as_matrix() for p in scene.base_T_flange],
        corners=scene.detections,
        target="chessboard:9x6:0.03",
        setup=setup,
        camera=scene.camera,
        method="PARK",
    )
    assert_pose_close(result.mount, scene.mount, rot_tol_rad=1e-6, trans_tol_m=1e-6)
    assert_pose_close(result.target_pose, scene.target_pose, rot_tol_rad=1e-6, trans_tol_m=1e-6)
    assert result.reprojection_rmse_px < 1e-4
    assert result.consistency.max_translation_m < 1e-6
    assert all(f.used for f in result.frames)
    named = result.flange_T_camera if setup == "eye-in-hand" else result.base_T_camera
    assert named is result.mount
    with pytest.raises(handeye.InvalidInputError, match="not defined"):
        _ = result.base_T_camera if setup == "eye-in-hand" else result.flange_T_camera


def test_calibrate_pose_only_frames():
    scene = make_scene(SceneConfig(pixel_noise_px=0.0), rng=np.random.default_rng(4))
    result = handeye.calibrate(
        base_T_flange=scene.base_T_flange, camera_T_target=scene.camera_T_target_true
    )
    assert_pose_close(result.mount, scene.mount, rot_tol_rad=1e-8, trans_tol_m=1e-8)
    assert result.reprojection_rmse_px is None


def test_compare_methods_and_rotation_variety():
    scene = make_scene(SceneConfig(pixel_noise_px=0.3), rng=np.random.default_rng(5))
    agreement = handeye.compare_methods(
        base_T_flange=scene.base_T_flange,
        corners=scene.detections,
        target="chessboard:9x6:0.03",
        camera=scene.camera,
    )
    assert {d.method.value for d in agreement.deviations} >= {"TSAI", "PARK", "SHAH"}
    assert agreement.max_pairwise_rotation_rad < np.deg2rad(0.5)
    variety = handeye.rotation_variety(scene.base_T_flange)
    assert 0.1 < variety.axis_span_ratio <= 1.0


def test_calibrate_degenerate_motion_raises_with_remedy():
    scene = make_scene(SceneConfig(pixel_noise_px=0.0, n_frames=6), rng=np.random.default_rng(6))
    # Rotations about one axis only: flange poses spun about base z.
    base = scene.base_T_flange[0]
    poses = [handeye.Pose.from_rotvec([0, 0, a], [0, 0, 0]) @ base for a in np.linspace(0, 1.0, 6)]
    cams = [(scene.mount.inverse() @ p.inverse() @ scene.target_pose) for p in poses]
    # The closed forms cannot solve one-axis motions; the bundle solves them (test_motion.py).
    with pytest.raises(handeye.DegenerateMotionError) as info:
        handeye.calibrate(base_T_flange=poses, camera_T_target=cams, solver="opencv")
    assert info.value.n_pairs >= 1
    assert "axis" in str(info.value)
    assert "--solver bundle" in str(info.value)


def test_calibrate_too_few_frames_is_clear():
    scene = make_scene(SceneConfig(pixel_noise_px=0.0, n_frames=2), rng=np.random.default_rng(7))
    with pytest.raises(handeye.InvalidInputError, match=r"expected >= 3 usable frames, got 2"):
        handeye.calibrate(
            base_T_flange=scene.base_T_flange, camera_T_target=scene.camera_T_target_true
        )
