"""The bundle model evaluated at given poses: chain prediction errors and Fisher information.

For callers outside the solver (quality metrics, planning): held-out corners predicted through
measured robot poses, and the information an efficient estimator extracts from given views.

Conventions:
    Chain `C_i = X^-1 G_i^-1 Y` with the measured robot poses (no correction), as in
    `handeye.solvers.chain`. Information and covariance are of `(w_X, v_X, w_Y, v_Y)`, each
    pose perturbed as `(Exp(w) R, t + v)`: radians about the parent frame's axes, metres.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from handeye._types import FloatArray, IntArray, Mat6
from handeye.camera import CameraModel
from handeye.geometry import Pose
from handeye.setup import Setup
from handeye.solvers.bundle._lm import normal_equations, reduced_system, solve_spd
from handeye.solvers.bundle._model import ModelState, build_data, linearize
from handeye.solvers.bundle._types import NoiseLevels
from handeye.targets.base import Detection


def chain_squared_errors(
    *,
    setup: Setup,
    mount: Pose,
    target_pose: Pose,
    base_T_flange: Sequence[Pose],
    detections: Sequence[Detection],
    camera: CameraModel,
) -> tuple[FloatArray, IntArray]:
    """Squared pixel errors of corners predicted through the measured robot poses.

    Args:
        setup: Eye-in-hand or eye-to-hand.
        mount: X (`flange_T_camera` or `base_T_camera`).
        target_pose: Y (`base_T_target` or `flange_T_target`).
        base_T_flange: Measured flange poses, one per frame.
        detections: Corners per frame.
        camera: Camera model used for the prediction.

    Returns:
        (sum of squared scalar residuals per frame (n,), pixels squared; number of corners per
        frame (n,)).

    Raises:
        InvalidInputError: If the lengths differ or an element has the wrong type.
    """
    data = build_data(setup, base_T_flange, detections, camera)
    state = ModelState.from_poses(mount, target_pose, data.n_frames)
    lin = linearize(data, state, jacobian=False)
    return data.frame_sums(np.sum(lin.pix_res**2, axis=1)), data.corners_per_frame()


def reduced_information(
    *,
    setup: Setup,
    mount: Pose,
    target_pose: Pose,
    base_T_flange: Sequence[Pose],
    detections: Sequence[Detection],
    camera: CameraModel,
    noise: NoiseLevels,
) -> FloatArray:
    """Fisher information of (X, Y) with every frame's robot correction marginalised, 12x12.

    The bundle model's normal equations at the given poses (zero corrections, no robust loss),
    with the pixel noise and the robot noise as a prior on each correction (robot noise 0:
    exact); the corrections are eliminated by the Schur complement.

    Args:
        setup: Eye-in-hand or eye-to-hand.
        mount: X at which the model is linearised.
        target_pose: Y at which the model is linearised.
        base_T_flange: Robot flange poses, one per frame.
        detections: The corners of every frame (their pixels set the residuals).
        camera: Camera model.
        noise: Noise levels.

    Returns:
        The symmetric information matrix, order (w_X, v_X, w_Y, v_Y) (rad^-2, m^-2).
    """
    data = build_data(setup, base_T_flange, detections, camera)
    state = ModelState.from_poses(mount, target_pose, data.n_frames)
    weights = noise.weights(math.inf)
    lin = linearize(data, state)
    neq = normal_equations(data, state, lin, weights)
    information, _, _, _ = reduced_system(neq, 0.0)
    return np.asarray(0.5 * (information + information.T), dtype=np.float64)


def mount_covariance_from_information(information: FloatArray, *, scale: float = 1.0) -> Mat6:
    """Mount block (the first 6x6) of `scale * information^-1`, symmetrised.

    Args:
        information: Information matrix with the mount's (w, v) first, (n, n), n >= 6.
        scale: Variance factor (e.g. an estimated residual variance).

    Returns:
        The 6x6 covariance of (w rad, v m).

    Raises:
        SolverError: If the information matrix is not positive definite or singular.
    """
    cov = scale * solve_spd(information, np.eye(information.shape[0]))
    return np.asarray(0.5 * (cov[:6, :6] + cov[:6, :6].T))


__all__ = ["chain_squared_errors", "mount_covariance_from_information", "reduced_information"]
