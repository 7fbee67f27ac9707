"""Tests of K-fold cross-validation on held-out corners (`handeye.quality.crossval`)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.quality.crossval import (
    DEFAULT_SOLVERS,
    FORMAT_TAG,
    cross_validate,
    fold_assignment,
    heldout_squared_errors,
)
from handeye.setup import Setup
from handeye.synthetic import SceneConfig, make_scene


def test_crossval_fold_assignment_interleaves() -> None:
    np.testing.assert_array_equal(fold_assignment(7, 3), [0, 1, 2, 0, 1, 2, 0])
    np.testing.assert_array_equal(fold_assignment(4, 4), [0, 1, 2, 3])
    with pytest.raises(InvalidInputError, match="folds"):
        fold_assignment(4, 5)
    with pytest.raises(InvalidInputError, match="folds"):
        fold_assignment(4, 1)


@pytest.mark.parametrize("setup", list(Setup))
def test_crossval_heldout_errors_vanish_for_the_truth(setup: Setup) -> None:
    scene = make_scene(
        SceneConfig(setup=setup, n_frames=4, pixel_noise_px=0.0), rng=np.random.default_rng(1)
    )
    sq, counts = heldout_squared_errors(
        setup=setup,
        mount=scene.mount,
        target_pose=scene.target_pose,
        base_T_flange=scene.base_T_flange,
        detections=scene.detections,
        camera=scene.camera,
    )
    assert np.all(sq < 1e-12)
    np.testing.assert_array_equal(counts, 54)
    wrong = scene.mount @ Pose.from_rotvec([0.0, 0.0, 0.01], np.zeros(3))
    sq, _ = heldout_squared_errors(
        setup=setup,
        mount=wrong,
        target_pose=scene.target_pose,
        base_T_flange=scene.base_T_flange,
        detections=scene.detections,
        camera=scene.camera,
    )
    assert np.all(sq > 1.0)


def test_crossval_scores_every_solver_and_bundle_predicts_best_with_robot_noise() -> None:
    scene = make_scene(
        SceneConfig(
            n_frames=20, pixel_noise_px=0.3, robot_trans_noise_m=2e-4, robot_rot_noise_rad=3e-4
        ),
        rng=np.random.default_rng(2),
    )
    cv = cross_validate(
        setup=Setup.EYE_IN_HAND,
        base_T_flange=scene.base_T_flange,
        detections=scene.detections,
        camera=scene.camera,
        folds=4,
    )
    assert [s.name for s in cv.solvers] == list(DEFAULT_SOLVERS)
    assert cv.folds == 4
    assert cv.n_frames == 20
    assert all(s.failed_folds == 0 for s in cv.solvers)
    assert 0.25 < cv.pnp_floor_rmse_px < 0.35
    best_classic = min(cv.score(m).heldout_rmse_px for m in ("TSAI", "PARK", "HORAUD", "SHAH"))
    assert cv.score("bundle").heldout_rmse_px <= 1.02 * best_classic
    assert all(s.heldout_rmse_px > cv.pnp_floor_rmse_px for s in cv.solvers)
    doc = cv.as_dict()
    assert doc["format"] == FORMAT_TAG
    assert set(doc["solvers"]) == set(DEFAULT_SOLVERS)
    assert doc["solvers"]["bundle"]["heldout_rmse_px"] == cv.score("bundle").heldout_rmse_px
    json.dumps(doc)


def test_crossval_leave_one_out_and_subsets_of_solvers() -> None:
    scene = make_scene(
        SceneConfig(setup=Setup.EYE_TO_HAND, n_frames=6, pixel_noise_px=0.2),
        rng=np.random.default_rng(3),
    )
    done: list[tuple[int, int]] = []
    cv = cross_validate(
        setup="eye-to-hand",
        base_T_flange=scene.base_T_flange,
        detections=scene.detections,
        camera=scene.camera,
        folds=6,
        solvers=("PARK", "hybrid"),
        progress=lambda d, t: done.append((d, t)),
    )
    assert [s.name for s in cv.solvers] == ["PARK", "hybrid"]
    assert done[-1] == (12, 12)
    assert len(cv.score("hybrid").per_frame_heldout_rmse_px) == 6
    assert cv.score("hybrid").heldout_rmse_px < cv.score("PARK").heldout_rmse_px
    with pytest.raises(InvalidInputError, match="expected one of"):
        cv.score("bundle")


def test_crossval_input_errors() -> None:
    scene = make_scene(SceneConfig(n_frames=5), rng=np.random.default_rng(4))
    kwargs = {"setup": Setup.EYE_IN_HAND, "camera": scene.camera}
    with pytest.raises(InvalidInputError, match="solvers"):
        cross_validate(
            base_T_flange=scene.base_T_flange,
            detections=scene.detections,
            solvers=("magic",),
            **kwargs,
        )
    with pytest.raises(InvalidInputError, match="equal lengths"):
        cross_validate(base_T_flange=scene.base_T_flange[:4], detections=scene.detections, **kwargs)
    with pytest.raises(InvalidInputError, match="training frames"):
        cross_validate(
            base_T_flange=scene.base_T_flange[:4],
            detections=scene.detections[:4],
            folds=2,
            **kwargs,
        )
