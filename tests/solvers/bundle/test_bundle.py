"""Tests of the hand-eye bundle adjustment (`handeye.solvers.bundle`)."""

from __future__ import annotations

import numpy as np
import pytest

from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.errors import DegenerateMotionError, InvalidInputError
from handeye.geometry import Pose
from handeye.sim.synthetic import SceneConfig, SyntheticScene, make_scene
from handeye.solvers.bundle import (
    BundleOptions,
    FrameReason,
    RobotModel,
    pnp_pose,
    solve_bundle,
)
from handeye.solvers.classic import solve_classic
from handeye.targets.base import Detection
from helpers import assert_pose_close
from helpers.crb import mount_bound, mount_error

ROBOT_T_M = 2e-4
ROBOT_R_RAD = float(np.deg2rad(0.02))
CHI2_6_999 = 22.458
"""The 0.999 quantile of chi-square with 6 degrees of freedom."""


def _scene(setup: Setup, seed: int, **kwargs: object) -> SyntheticScene:
    return make_scene(SceneConfig(setup=setup, **kwargs), rng=np.random.default_rng(seed))  # type: ignore[arg-type]


def _solve(
    scene: SyntheticScene,
    observations: list[Detection | Pose] | None = None,
    base_T_flange: list[Pose] | None = None,
    **options: object,
):  # type: ignore[no-untyped-def]
    flange = list(base_T_flange if base_T_flange is not None else scene.base_T_flange)
    obs = list(observations if observations is not None else scene.detections)
    cams = [o if isinstance(o, Pose) else pnp_pose(scene.camera, o) for o in obs]
    start = solve_classic(flange, cams, setup=scene.setup, method="PARK")
    return solve_bundle(
        setup=scene.setup,
        base_T_flange=flange,
        observations=obs,
        camera=scene.camera,
        init_mount=start.mount,
        init_target=start.target_pose,
        camera_T_target=cams,
        options=BundleOptions(**options),  # type: ignore[arg-type]
    )


# ---- exactness and accuracy -----------------------------------------------------------------
@pytest.mark.parametrize("setup", list(Setup))
def test_bundle_noise_free_recovers_truth(setup: Setup) -> None:
    scene = _scene(setup, 1, n_frames=10, pixel_noise_px=0.0)
    result = _solve(scene)
    assert_pose_close(result.mount, scene.mount, rot_tol_rad=1e-8, trans_tol_m=1e-8)
    assert_pose_close(result.target_pose, scene.target_pose, rot_tol_rad=1e-8, trans_tol_m=1e-8)
    assert result.success
    assert result.robot_model is RobotModel.EXACT
    assert result.rmse_px < 1e-6
    assert result.rejected_frames == ()


@pytest.mark.parametrize("setup", list(Setup))
def test_bundle_noise_free_from_a_poor_start_recovers_truth(setup: Setup) -> None:
    scene = _scene(setup, 2, n_frames=8, pixel_noise_px=0.0)
    start = scene.mount @ Pose.from_rotvec([0.03, -0.02, 0.02], [0.01, -0.008, 0.006])
    result = solve_bundle(
        setup=setup,
        base_T_flange=scene.base_T_flange,
        observations=scene.detections,
        camera=scene.camera,
        init_mount=start,
    )
    assert_pose_close(result.mount, scene.mount, rot_tol_rad=1e-8, trans_tol_m=1e-8)


@pytest.mark.parametrize("setup", list(Setup))
@pytest.mark.parametrize("seed", [11, 12, 13])
def test_bundle_seeded_scene_with_robot_noise_within_tolerance(setup: Setup, seed: int) -> None:
    scene = _scene(
        setup,
        seed,
        n_frames=20,
        pixel_noise_px=0.5,
        robot_trans_noise_m=ROBOT_T_M,
        robot_rot_noise_rad=ROBOT_R_RAD,
    )
    # The target is exact, as the bound below has it (with a scale prior, seed 11
    # eye-in-hand measures the size at 0.9978 +- 0.0007, a 3.3-sigma fluctuation).
    result = _solve(scene, target_scale_std=0.0)
    # The Cramér-Rao bound of the scene's true noise (computed in helpers.crb, not by the
    # bundle): 0.05-0.08 deg / 0.33-0.50 mm RSS here, robot noise dominating. The error is
    # within 2.5 of its RSS (measured 0.4-1.9) ...
    bound = mount_bound(
        setup,
        scene.camera,
        scene.object_points,
        scene.base_T_flange_true,
        scene.mount,
        scene.target_pose,
        pixel_px=0.5,
        robot_trans_m=ROBOT_T_M,
        robot_rot_rad=ROBOT_R_RAD,
    )
    err = mount_error(result.mount, scene.mount)
    assert np.linalg.norm(err[:3]) <= 2.5 * np.sqrt(np.trace(bound[:3, :3]))
    assert np.linalg.norm(err[3:]) <= 2.5 * np.sqrt(np.trace(bound[3:, 3:]))
    # ... and, in the bound's metric and in the reported covariance's, chi-square 6 below its
    # 0.999 quantile (22.46; measured 1.2-18.7).
    assert float(err @ np.linalg.solve(bound, err)) < CHI2_6_999
    assert float(err @ np.linalg.solve(result.covariance, err)) < CHI2_6_999
    assert 0.4 < result.noise.pixel_noise_px < 0.6


@pytest.mark.parametrize("setup", list(Setup))
def test_bundle_beats_closed_form_with_pixel_noise(setup: Setup) -> None:
    errors_bundle, errors_park = [], []
    for seed in range(4):
        scene = _scene(setup, 100 + seed, n_frames=15, pixel_noise_px=0.5)
        cams = [pnp_pose(scene.camera, d) for d in scene.detections]
        park = solve_classic(scene.base_T_flange, cams, setup=setup, method="PARK")
        result = _solve(scene)
        errors_bundle.append(result.mount.translation_distance_to(scene.mount))
        errors_park.append(park.mount.translation_distance_to(scene.mount))
    assert np.sqrt(np.mean(np.square(errors_bundle))) < 0.5 * np.sqrt(
        np.mean(np.square(errors_park))
    )


# ---- noise levels -----------------------------------------------------------------------------
def test_bundle_estimates_pixel_noise_and_finds_exact_robot() -> None:
    scene = _scene(Setup.EYE_IN_HAND, 21, n_frames=20, pixel_noise_px=0.8)
    result = _solve(scene)
    assert abs(result.noise.pixel_noise_px - 0.8) < 0.08
    assert result.noise.robot_exact
    assert result.robot_model is RobotModel.EXACT
    assert set(result.noise_estimated) >= {"pixel_noise_px"}


def test_bundle_estimates_robot_noise_when_present() -> None:
    scene = _scene(
        Setup.EYE_IN_HAND,
        22,
        n_frames=30,
        pixel_noise_px=0.3,
        robot_trans_noise_m=5e-4,
        robot_rot_noise_rad=float(np.deg2rad(0.05)),
    )
    result = _solve(scene)
    assert 2.5e-4 < result.noise.robot_trans_noise_m < 1e-3
    assert np.deg2rad(0.025) < result.noise.robot_rot_noise_rad < np.deg2rad(0.1)
    assert result.robot_model is RobotModel.ESTIMATED
    assert result.model_selection is not None
    assert result.model_selection.folds == 5


def test_bundle_given_noise_levels_are_used_as_is() -> None:
    scene = _scene(Setup.EYE_IN_HAND, 23, n_frames=12, pixel_noise_px=0.5)
    result = _solve(scene, pixel_noise_px=0.7, robot_trans_noise_m=1e-4, robot_rot_noise_rad=1e-4)
    assert result.noise.pixel_noise_px == 0.7
    assert result.noise.robot_trans_noise_m == 1e-4
    assert result.robot_model is RobotModel.GIVEN
    assert result.model_selection is None
    assert result.noise_estimated == ()


# ---- robot-noise model choice -----------------------------------------------------------------
def _systematic_flange(scene: SyntheticScene, scale_error: float) -> list[Pose]:
    """Measured flange poses with a configuration-dependent error: workspace scaled about its
    centre (as a robot with mis-calibrated link lengths reports)."""
    centre = np.mean([p.translation for p in scene.base_T_flange_true], axis=0)
    return [
        Pose(p.rotation, p.translation + scale_error * (p.translation - centre))
        for p in scene.base_T_flange_true
    ]


def test_bundle_chooses_robot_trusting_model_for_systematic_errors() -> None:
    scene = _scene(Setup.EYE_IN_HAND, 32, n_frames=25, pixel_noise_px=0.2)
    flange = _systematic_flange(scene, 0.015)
    # The target's size taken as exact: a free size would take up this workspace scale (see
    # test_bundle_honesty's conflict test) and leave no systematic error to choose by.
    result = _solve(scene, base_T_flange=flange, target_scale_std=0.0)
    selection = result.model_selection
    assert selection is not None
    assert result.robot_model in (RobotModel.EXACT, RobotModel.DEFLATED)
    chosen = next(c for c in selection.candidates if c.model is result.robot_model)
    estimated = next(c for c in selection.candidates if c.model is RobotModel.ESTIMATED)
    assert chosen.heldout_rmse_px < estimated.heldout_rmse_px
    assert "predicts held-out corners better" in selection.reason


# ---- outlier frames ---------------------------------------------------------------------------
@pytest.mark.parametrize("setup", list(Setup))
def test_bundle_rejects_frames_with_20mm_robot_error(setup: Setup) -> None:
    bad = (3, 8, 15)
    scene = _scene(
        setup,
        41,
        n_frames=20,
        pixel_noise_px=0.5,
        robot_trans_noise_m=ROBOT_T_M,
        robot_rot_noise_rad=ROBOT_R_RAD,
        outlier_frames=bad,
        outlier_trans_m=0.02,
    )
    result = _solve(scene)
    assert set(result.rejected_frames) == set(bad)
    for index in bad:
        status = result.frames[index]
        assert not status.used
        assert status.reason is FrameReason.ROBOT_POSE
        assert 0.01 < status.correction_trans_m < 0.03
        assert status.log_p_value < np.log(1e-6)
        assert status.pnp_rmse_px is not None
        assert status.pnp_rmse_px < 1.0
        assert status.chain_rmse_px is not None
        assert status.chain_rmse_px > 5.0
        assert "robot pose disagrees" in status.message
    assert_pose_close(
        result.mount, scene.mount, rot_tol_rad=float(np.deg2rad(0.3)), trans_tol_m=2e-3
    )


def test_bundle_rejects_swapped_image_pairing() -> None:
    scene = _scene(Setup.EYE_IN_HAND, 42, n_frames=16, pixel_noise_px=0.5)
    detections = list(scene.detections)
    detections[4], detections[9] = detections[9], detections[4]
    result = _solve(scene, observations=detections)
    assert set(result.rejected_frames) == {4, 9}
    assert all(result.frames[i].reason is FrameReason.ROBOT_POSE for i in (4, 9))
    assert_pose_close(
        result.mount, scene.mount, rot_tol_rad=float(np.deg2rad(0.1)), trans_tol_m=1e-3
    )


def test_bundle_keeps_clean_frames() -> None:
    scene = _scene(
        Setup.EYE_TO_HAND,
        43,
        n_frames=20,
        pixel_noise_px=0.5,
        robot_trans_noise_m=ROBOT_T_M,
        robot_rot_noise_rad=ROBOT_R_RAD,
    )
    result = _solve(scene)
    assert result.rejected_frames == ()
    assert all(f.reason is FrameReason.OK for f in result.frames)


def test_bundle_never_drops_more_than_a_third_and_warns() -> None:
    bad = (0, 2, 5, 8, 11, 13, 16)  # 7 of 18 frames, more than a third
    scene = _scene(
        Setup.EYE_IN_HAND,
        44,
        n_frames=18,
        pixel_noise_px=0.3,
        outlier_frames=bad,
        outlier_trans_m=0.03,
    )
    result = _solve(scene)
    assert len(result.rejected_frames) == 18 // 3
    assert set(result.rejected_frames) <= set(bad)
    assert any("look inconsistent but were kept" in w for w in result.warnings)
    assert any(f.reason is FrameReason.SUSPECT and f.used for f in result.frames)


def test_bundle_no_rejection_when_switched_off() -> None:
    scene = _scene(Setup.EYE_IN_HAND, 45, n_frames=12, pixel_noise_px=0.5, outlier_frames=(2,))
    result = _solve(scene, reject_outliers=False)
    assert result.rejected_frames == ()


# ---- pose-only frames and intrinsics ----------------------------------------------------------
@pytest.mark.parametrize("setup", list(Setup))
def test_bundle_pose_only_frames_solve(setup: Setup) -> None:
    exact = _scene(setup, 51, n_frames=10, pixel_noise_px=0.0)
    result = _solve(exact, observations=list(exact.camera_T_target_true))
    assert_pose_close(result.mount, exact.mount, rot_tol_rad=1e-8, trans_tol_m=1e-8)
    noisy = _scene(setup, 52, n_frames=15, pixel_noise_px=0.5)
    poses = [pnp_pose(noisy.camera, d) for d in noisy.detections]
    result = _solve(noisy, observations=list(poses))
    assert_pose_close(
        result.mount, noisy.mount, rot_tol_rad=float(np.deg2rad(0.3)), trans_tol_m=3e-3
    )
    assert {"pose_rot_noise_rad", "pose_trans_noise_m"} <= set(result.noise_estimated)
    assert all(f.rmse_px is None for f in result.frames)


@pytest.mark.parametrize("setup", list(Setup))
def test_bundle_refines_intrinsics_on_exact_data(setup: Setup) -> None:
    camera = CameraModel.from_focal(1280, 1024, 1000.0, 1000.0, 640.0, 512.0, [-0.1, 0.05, 0, 0, 0])
    scene = _scene(setup, 61, n_frames=12, pixel_noise_px=0.0, camera=camera)
    wrong = CameraModel.from_focal(1280, 1024, 1008.0, 995.0, 645.0, 509.0, [-0.09, 0.0, 0, 0, 0])
    cams = [pnp_pose(camera, d) for d in scene.detections]
    start = solve_classic(scene.base_T_flange, cams, setup=setup, method="PARK")
    result = solve_bundle(
        setup=setup,
        base_T_flange=scene.base_T_flange,
        observations=scene.detections,
        camera=wrong,
        init_mount=start.mount,
        options=BundleOptions(refine_intrinsics=True),
    )
    assert result.intrinsics_refined
    np.testing.assert_allclose(result.camera.K, camera.K, atol=1e-5)
    np.testing.assert_allclose(result.camera.dist[:2], camera.dist[:2], atol=1e-7)
    assert_pose_close(result.mount, scene.mount, rot_tol_rad=1e-8, trans_tol_m=1e-8)


def test_bundle_intrinsics_kept_fixed_when_views_do_not_determine_them() -> None:
    scene = _scene(Setup.EYE_IN_HAND, 62, n_frames=4, pixel_noise_px=0.5)
    keep = np.array([21, 22, 23, 30, 31, 32])  # a small patch in the middle of the board
    patches: list[Detection | Pose] = [
        Detection(d.ids[keep], d.pixels[keep], d.object_points[keep]) for d in scene.detections
    ]
    result = _solve(scene, observations=patches, refine_intrinsics=True, reject_outliers=False)
    assert not result.intrinsics_refined
    assert any("intrinsics kept fixed" in w for w in result.warnings)
    assert result.camera is scene.camera


# ---- input errors -----------------------------------------------------------------------------
def test_bundle_too_few_frames_raise_degenerate() -> None:
    scene = _scene(Setup.EYE_IN_HAND, 71, n_frames=2, pixel_noise_px=0.5)
    with pytest.raises(DegenerateMotionError, match="expected >= 3 frames") as info:
        solve_bundle(
            setup=Setup.EYE_IN_HAND,
            base_T_flange=scene.base_T_flange,
            observations=scene.detections,
            camera=scene.camera,
            init_mount=scene.mount,
            init_target=scene.target_pose,
        )
    assert info.value.n_pairs == 1


def test_bundle_rejects_malformed_inputs() -> None:
    scene = _scene(Setup.EYE_IN_HAND, 73, n_frames=5, pixel_noise_px=0.5)
    kwargs = {
        "setup": Setup.EYE_IN_HAND,
        "camera": scene.camera,
        "init_mount": scene.mount,
        "init_target": scene.target_pose,
    }
    with pytest.raises(InvalidInputError, match="equal lengths"):
        solve_bundle(base_T_flange=scene.base_T_flange[:4], observations=scene.detections, **kwargs)
    obs: list[object] = list(scene.detections)
    obs[1] = "corners"
    with pytest.raises(InvalidInputError, match=r"observations\[1\]"):
        solve_bundle(base_T_flange=scene.base_T_flange, observations=obs, **kwargs)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="setup"):
        solve_bundle(
            setup="sideways",
            base_T_flange=scene.base_T_flange,
            observations=scene.detections,
            camera=scene.camera,
            init_mount=scene.mount,
        )


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("pixel_noise_px", -1.0, "pixel_noise_px"),
        ("pixel_noise_px", 0.0, "pixel_noise_px > 0"),
        ("robot_trans_noise_m", float("nan"), "robot_trans_noise_m"),
        ("huber_k", 0.0, "huber_k"),
        ("cv_folds", 1, "cv_folds"),
        ("intrinsics_std", (1.0, 1.0, 1.0), "intrinsics_std"),
        ("intrinsics_std", (1.0, 1.0, -1.0, 1.0), "intrinsics_std"),
    ],
)
def test_bundle_options_validate(field: str, value: float, match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        BundleOptions(**{field: value})  # type: ignore[arg-type]


def test_bundle_result_arrays_are_read_only() -> None:
    scene = _scene(Setup.EYE_IN_HAND, 74, n_frames=8, pixel_noise_px=0.5)
    result = _solve(scene)
    with pytest.raises(ValueError, match="read-only"):
        result.covariance[0, 0] = 1.0
    assert result.covariance.shape == (6, 6)
    np.testing.assert_allclose(result.std_rot_rad, np.sqrt(np.diag(result.covariance)[:3]))
    assert len(result.per_frame_rmse_px) == 8
    assert len(result.robot_corrections) == 8
