"""Covariance of the bundle adjustment: Monte-Carlo agreement and predicted (Cramer-Rao) bounds."""

from __future__ import annotations

import numpy as np
import pytest

from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.quality.covariance import MountCovariance, fisher_information
from handeye.sim.synthetic import SceneConfig, SyntheticScene, make_scene
from handeye.solvers.bundle import BundleOptions, NoiseLevels, solve_bundle
from handeye.solvers.bundle._so3 import so3_log
from handeye.targets.base import Detection
from helpers.crb import mount_bound

PIXEL_PX = 0.5
ROBOT_T_M = 3e-4
ROBOT_R_RAD = float(np.deg2rad(0.03))


def _redraw(scene: SyntheticScene, rng: np.random.Generator) -> tuple[list[Pose], list[Detection]]:
    """Fresh measurement noise on the scene's fixed geometry."""
    flange = [
        p @ Pose.from_rotvec(rng.normal(0.0, ROBOT_R_RAD, 3), rng.normal(0.0, ROBOT_T_M, 3))
        for p in scene.base_T_flange_true
    ]
    dets = []
    for c in scene.camera_T_target_true:
        uv = scene.camera.project_target(c, scene.object_points) + rng.normal(
            0.0, PIXEL_PX, (54, 2)
        )
        dets.append(Detection(np.arange(54), uv, scene.object_points))
    return flange, dets


def _error(result_mount: Pose, truth: Pose) -> np.ndarray:
    return np.concatenate(
        [
            so3_log(truth.rotation @ result_mount.rotation.T),
            truth.translation - result_mount.translation,
        ]
    )


@pytest.mark.slow
@pytest.mark.parametrize("setup", list(Setup))
def test_bundle_covariance_matches_monte_carlo(setup: Setup) -> None:
    scene = make_scene(
        SceneConfig(setup=setup, n_frames=8, pixel_noise_px=0.0), rng=np.random.default_rng(5)
    )
    rng = np.random.default_rng(6)
    errors, predicted = [], []
    for _ in range(80):
        flange, dets = _redraw(scene, rng)
        result = solve_bundle(
            setup=setup,
            base_T_flange=flange,
            observations=dets,
            camera=scene.camera,
            init_mount=scene.mount,
            init_target=scene.target_pose,
            options=BundleOptions(select_robot_model=False, target_scale_std=0.0),
        )
        errors.append(_error(result.mount, scene.mount))
        predicted.append(np.diag(result.covariance))
    mc = np.sqrt(np.mean(np.square(errors), axis=0))
    pred = np.sqrt(np.mean(predicted, axis=0))
    ratio_rot = np.sqrt(np.sum(pred[:3] ** 2) / np.sum(mc[:3] ** 2))
    ratio_trans = np.sqrt(np.sum(pred[3:] ** 2) / np.sum(mc[3:] ** 2))
    assert 0.7 < ratio_rot < 1.3, f"rotation predicted/observed {ratio_rot:.3f}"
    assert 0.7 < ratio_trans < 1.3, f"translation predicted/observed {ratio_trans:.3f}"
    # And the Cramer-Rao bound of the true noise model is close to both.
    bound = MountCovariance.from_information(
        fisher_information(
            setup=setup,
            base_T_flange=scene.base_T_flange_true,
            camera=scene.camera,
            object_points=scene.object_points,
            noise=NoiseLevels(
                pixel_noise_px=PIXEL_PX,
                robot_trans_noise_m=ROBOT_T_M,
                robot_rot_noise_rad=ROBOT_R_RAD,
            ),
            mount=scene.mount,
            target_pose=scene.target_pose,
        )
    )
    assert 0.7 < float(np.sqrt(np.sum(mc[:3] ** 2))) / bound.rot_rms_rad < 1.3
    assert 0.7 < float(np.sqrt(np.sum(mc[3:] ** 2))) / bound.trans_rms_m < 1.3


@pytest.mark.parametrize("setup", list(Setup))
def test_bundle_covariance_is_the_cramer_rao_bound_when_noise_is_given(setup: Setup) -> None:
    scene = make_scene(
        SceneConfig(setup=setup, n_frames=10, pixel_noise_px=0.0), rng=np.random.default_rng(11)
    )
    noise = NoiseLevels(pixel_noise_px=0.5, robot_trans_noise_m=2e-4, robot_rot_noise_rad=3e-4)
    result = solve_bundle(
        setup=setup,
        base_T_flange=scene.base_T_flange,
        observations=scene.detections,
        camera=scene.camera,
        init_mount=scene.mount,
        init_target=scene.target_pose,
        options=BundleOptions(
            pixel_noise_px=0.5,
            robot_trans_noise_m=2e-4,
            robot_rot_noise_rad=3e-4,
            huber_k=np.inf,
            reject_outliers=False,
            target_scale_std=0.0,  # the simulator's target is exact, as the bound has it
        ),
    )
    # Correctness: the bound of the simulator's noise model computed independently of the
    # bundle (finite differences of the projection, robot noise marginalised per frame in
    # helpers.crb; measured agreement 3e-10).
    bound = mount_bound(
        setup,
        scene.camera,
        scene.object_points,
        scene.base_T_flange,
        scene.mount,
        scene.target_pose,
        pixel_px=0.5,
        robot_trans_m=2e-4,
        robot_rot_rad=3e-4,
    )
    np.testing.assert_allclose(result.covariance, bound, rtol=1e-6, atol=1e-6 * np.abs(bound).max())
    # Plumbing: fisher_information is the bundle's own normal-equation code at these poses, so
    # it agrees to rounding by construction.
    pred = MountCovariance.from_information(
        fisher_information(
            setup=setup,
            base_T_flange=scene.base_T_flange,
            camera=scene.camera,
            object_points=scene.object_points,
            noise=noise,
            mount=scene.mount,
            target_pose=scene.target_pose,
        )
    )
    np.testing.assert_allclose(result.covariance, pred.covariance, rtol=1e-5, atol=1e-16)


def test_predicted_covariance_shrinks_with_more_poses_and_grows_with_robot_noise() -> None:
    scene = make_scene(SceneConfig(n_frames=24, pixel_noise_px=0.0), rng=np.random.default_rng(12))
    kwargs = {
        "setup": Setup.EYE_IN_HAND,
        "camera": scene.camera,
        "object_points": scene.object_points,
        "mount": scene.mount,
        "target_pose": scene.target_pose,
    }
    few = MountCovariance.from_information(
        fisher_information(base_T_flange=scene.base_T_flange[:8], noise=NoiseLevels(), **kwargs)
    )
    many = MountCovariance.from_information(
        fisher_information(base_T_flange=scene.base_T_flange, noise=NoiseLevels(), **kwargs)
    )
    noisy = MountCovariance.from_information(
        fisher_information(
            base_T_flange=scene.base_T_flange,
            noise=NoiseLevels(robot_trans_noise_m=5e-4, robot_rot_noise_rad=5e-4),
            **kwargs,
        )
    )
    assert many.trans_rms_m < few.trans_rms_m
    assert many.rot_rms_rad < few.rot_rms_rad
    assert noisy.trans_rms_m > 2.0 * many.trans_rms_m
    info = fisher_information(base_T_flange=scene.base_T_flange, noise=NoiseLevels(), **kwargs)
    assert info.shape == (12, 12)
    np.testing.assert_allclose(info, info.T)
    assert np.linalg.eigvalsh(info).min() > 0.0


def test_predicted_covariance_from_camera_poses_matches_from_mount() -> None:
    scene = make_scene(SceneConfig(n_frames=10, pixel_noise_px=0.0), rng=np.random.default_rng(13))
    common = {
        "setup": Setup.EYE_IN_HAND,
        "base_T_flange": scene.base_T_flange,
        "camera": scene.camera,
        "object_points": scene.object_points,
        "noise": NoiseLevels(),
    }
    a = MountCovariance.from_information(
        fisher_information(mount=scene.mount, target_pose=scene.target_pose, **common)
    )
    b = MountCovariance.from_information(
        fisher_information(camera_T_target=scene.camera_T_target_true, **common)
    )
    np.testing.assert_allclose(a.covariance, b.covariance, rtol=1e-6)
    with pytest.raises(InvalidInputError, match="camera_T_target"):
        MountCovariance.from_information(fisher_information(**common))


def test_mount_covariance_summary_and_validation() -> None:
    c = np.diag([1e-6, 4e-6, 9e-6, 1e-8, 1e-8, 4e-8])
    m = MountCovariance.from_matrix(c)
    np.testing.assert_allclose(m.std_rot_rad, [1e-3, 2e-3, 3e-3])
    np.testing.assert_allclose(m.trans_rms_m, np.sqrt(6e-8))
    with pytest.raises(InvalidInputError, match="6x6"):
        MountCovariance.from_matrix(np.eye(5))
