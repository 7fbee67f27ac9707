"""Per-frame target-pose residuals through the calibrated chain."""

from __future__ import annotations

import numpy as np
import pytest

from handeye.choices import Method, Setup
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.quality import result_residuals, target_residuals
from handeye.sim.synthetic import SceneConfig, make_scene
from handeye.solvers import pnp_candidates, solve_classic


@pytest.mark.parametrize("setup", list(Setup))
def test_target_residuals_noise_free_are_zero(setup: Setup) -> None:
    scene = make_scene(SceneConfig(setup=setup, pixel_noise_px=0.0), rng=np.random.default_rng(2))
    res = target_residuals(
        scene.base_T_flange, scene.camera_T_target_true, setup=setup, mount=scene.mount
    )
    assert res.translation_m.shape == (scene.config.n_frames,)
    assert res.summary.translation_max_m < 1e-12
    assert res.summary.rotation_max_rad < 1e-7
    assert res.mean_target_pose.is_close(scene.target_pose, rot_tol_rad=1e-9, trans_tol_m=1e-12)
    assert not res.translation_m.flags.writeable


@pytest.mark.parametrize("setup", list(Setup))
def test_target_residuals_point_at_the_disturbed_frame(setup: Setup) -> None:
    scene = make_scene(SceneConfig(setup=setup, pixel_noise_px=0.0), rng=np.random.default_rng(2))
    cams = list(scene.camera_T_target_true)
    cams[6] = cams[6] @ Pose.from_rotvec([0.0, 0.02, 0.0], [0.01, 0.0, 0.0])
    res = target_residuals(scene.base_T_flange, cams, setup=setup, mount=scene.mount)
    assert int(np.argmax(res.translation_m)) == 6
    assert int(np.argmax(res.rotation_rad)) == 6
    assert res.summary.rotation_max_rad == pytest.approx(res.rotation_rad[6])
    assert res.summary.translation_mean_m == pytest.approx(float(np.mean(res.translation_m)))
    # The mean is pulled by 1/N of the disturbance, so frame 6 keeps (N-1)/N of it.
    assert res.rotation_rad[6] == pytest.approx(0.02 * 14 / 15, rel=1e-3)


def test_result_residuals_uses_the_result_setup_and_mount() -> None:
    setup = Setup.EYE_TO_HAND
    scene = make_scene(SceneConfig(setup=setup), rng=np.random.default_rng(4))
    cams = [pnp_candidates(scene.camera, d).best for d in scene.detections]
    result = solve_classic(scene.base_T_flange, cams, setup=setup, method=Method.PARK)
    a = result_residuals(result, scene.base_T_flange, cams)
    b = target_residuals(scene.base_T_flange, cams, setup=setup, mount=result.mount)
    np.testing.assert_array_equal(a.translation_m, b.translation_m)
    assert 0 < a.summary.translation_mean_m < 0.005  # 0.5 px noise: millimetres, not more


def test_target_residuals_validate_lengths() -> None:
    with pytest.raises(InvalidInputError, match="expected equal lengths, got 2 and 1"):
        target_residuals(
            [Pose.identity()] * 2, [Pose.identity()], setup=Setup.EYE_IN_HAND, mount=Pose.identity()
        )
