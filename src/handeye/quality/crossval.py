"""Held-out scoring for cross-validation: fold assignment and chain prediction errors.

`handeye.evaluation.cross_validate` fits each fold through the calibration path and scores it
with `heldout_squared_errors`: the held-out frames' corners predicted through their measured
robot poses, `C_i = X^-1 G_i^-1 Y` (no correction).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from handeye._types import FloatArray, IntArray
from handeye.camera import CameraModel
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.setup import Setup
from handeye.solvers import _bundle_model as bm
from handeye.targets.base import Detection


def fold_assignment(n_frames: int, folds: int) -> IntArray:
    """Fold of every frame, `i mod folds`.

    Raises:
        InvalidInputError: If `folds` is not in 2 .. n_frames.
    """
    if not 2 <= folds <= n_frames:
        msg = f"cross-validation: expected 2 <= folds <= {n_frames} frames, got {folds}"
        raise InvalidInputError(msg)
    return np.asarray(np.arange(n_frames) % folds, dtype=np.int64)


def heldout_squared_errors(
    *,
    setup: Setup,
    mount: Pose,
    target_pose: Pose,
    base_T_flange: Sequence[Pose],
    detections: Sequence[Detection],
    camera: CameraModel,
) -> tuple[FloatArray, IntArray]:
    """Squared pixel errors of corners predicted through measured robot poses.

    Returns:
        (sum of squared scalar residuals per frame (n,), number of corners per frame (n,)).
    """
    data = bm.build_data(setup, base_T_flange, detections, camera)
    state = bm.ModelState.from_poses(mount, target_pose, data.n_frames)
    lin = bm.linearize(data, state, jacobian=False)
    sq = np.zeros(data.n_frames)
    if data.n_corners:
        sq[data.pixel_frames] = np.add.reduceat(np.sum(lin.pix_res**2, axis=1), data.corner_starts)
    return sq, data.corners_per_frame()


__all__ = ["fold_assignment", "heldout_squared_errors"]
