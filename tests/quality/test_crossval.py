"""Held-out scoring pieces of cross-validation (`handeye.quality.crossval`)."""

from __future__ import annotations

import numpy as np
import pytest

from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.quality.crossval import fold_assignment, heldout_squared_errors
from handeye.setup import Setup
from handeye.sim.synthetic import SceneConfig, make_scene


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
