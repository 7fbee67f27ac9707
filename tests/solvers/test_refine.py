"""Tests of the seed-style `hybrid` / `reprojection` refinement."""

from __future__ import annotations

import numpy as np
import pytest

from handeye.choices import Setup, Solver
from handeye.errors import DegenerateMotionError, InvalidInputError
from handeye.geometry import Pose
from handeye.sim.synthetic import SceneConfig, make_scene
from handeye.solvers.bundle import pnp_pose
from handeye.solvers.classic import solve_classic
from handeye.solvers.refine import refine_reprojection
from helpers import assert_pose_close

REFINEMENT_KEYS = {"rmse_pixels", "per_pose_rmse_pixels", "iterations", "success", "message"}


@pytest.mark.parametrize("setup", list(Setup))
def test_hybrid_noise_free_recovers_truth(setup: Setup) -> None:
    scene = make_scene(
        SceneConfig(setup=setup, n_frames=8, pixel_noise_px=0.0), rng=np.random.default_rng(1)
    )
    result = refine_reprojection(
        setup=setup,
        base_T_flange=scene.base_T_flange,
        detections=scene.detections,
        camera=scene.camera,
    )
    assert_pose_close(result.mount, scene.mount, rot_tol_rad=1e-8, trans_tol_m=1e-8)
    assert_pose_close(result.target_pose, scene.target_pose, rot_tol_rad=1e-8, trans_tol_m=1e-8)
    assert result.success
    assert result.rmse_px < 1e-6


@pytest.mark.parametrize("setup", list(Setup))
def test_hybrid_diagnostics_have_the_seed_keys(setup: Setup) -> None:
    scene = make_scene(
        SceneConfig(setup=setup, n_frames=10, pixel_noise_px=0.5), rng=np.random.default_rng(2)
    )
    result = refine_reprojection(
        setup=setup,
        base_T_flange=scene.base_T_flange,
        detections=scene.detections,
        camera=scene.camera,
        solver=Solver.REPROJECTION,
    )
    block = result.refinement_dict()
    assert set(block) == REFINEMENT_KEYS
    assert len(block["per_pose_rmse_pixels"]) == 10
    assert 0.4 < block["rmse_pixels"] < 0.6
    assert block["iterations"] >= 1
    assert isinstance(block["success"], bool)
    assert isinstance(block["message"], str)
    assert block["message"]
    assert result.solver is Solver.REPROJECTION
    # rmse is the RMS over all scalar residuals (the per-frame values pool to it).
    per = np.array(block["per_pose_rmse_pixels"])
    assert abs(np.sqrt(np.mean(per**2)) - block["rmse_pixels"]) < 1e-9
    assert result.covariance.shape == (6, 6)
    assert np.all(result.std_rot_rad > 0)
    assert np.all(result.std_trans_m > 0)


def test_hybrid_beats_closed_form_with_exact_robot() -> None:
    errs_h, errs_c = [], []
    for seed in range(4):
        scene = make_scene(
            SceneConfig(n_frames=12, pixel_noise_px=0.5), rng=np.random.default_rng(10 + seed)
        )
        cams = [pnp_pose(scene.camera, d) for d in scene.detections]
        park = solve_classic(scene.base_T_flange, cams, setup=Setup.EYE_IN_HAND, method="PARK")
        hybrid = refine_reprojection(
            setup=Setup.EYE_IN_HAND,
            base_T_flange=scene.base_T_flange,
            detections=scene.detections,
            camera=scene.camera,
            init_mount=park.mount,
            camera_T_target=cams,
        )
        errs_h.append(hybrid.mount.translation_distance_to(scene.mount))
        errs_c.append(park.mount.translation_distance_to(scene.mount))
        assert hybrid.init_mount is park.mount
    assert np.mean(errs_h) < 0.5 * np.mean(errs_c)


def test_hybrid_warns_about_frames_far_above_the_median() -> None:
    scene = make_scene(
        SceneConfig(n_frames=10, pixel_noise_px=0.3, outlier_frames=(4,), outlier_trans_m=0.02),
        rng=np.random.default_rng(3),
    )
    result = refine_reprojection(
        setup=Setup.EYE_IN_HAND,
        base_T_flange=scene.base_T_flange,
        detections=scene.detections,
        camera=scene.camera,
    )
    assert any(w.startswith("frame 4:") for w in result.warnings)


def test_hybrid_input_errors() -> None:
    scene = make_scene(SceneConfig(n_frames=4), rng=np.random.default_rng(4))
    with pytest.raises(DegenerateMotionError, match="expected >= 3 frames"):
        refine_reprojection(
            setup=Setup.EYE_IN_HAND,
            base_T_flange=scene.base_T_flange[:2],
            detections=scene.detections[:2],
            camera=scene.camera,
            init_mount=scene.mount,
        )
    with pytest.raises(InvalidInputError, match="equal lengths"):
        refine_reprojection(
            setup=Setup.EYE_IN_HAND,
            base_T_flange=scene.base_T_flange,
            detections=scene.detections[:3],
            camera=scene.camera,
            init_mount=scene.mount,
        )
    with pytest.raises(InvalidInputError, match="huber_px"):
        refine_reprojection(
            setup=Setup.EYE_IN_HAND,
            base_T_flange=scene.base_T_flange,
            detections=scene.detections,
            camera=scene.camera,
            init_mount=Pose.identity(),
            huber_px=0.0,
        )
