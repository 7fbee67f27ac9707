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
from dataclasses import dataclass

import numpy as np

from handeye._types import FloatArray, IntArray, Mat6
from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.geometry import Pose
from handeye.kinematics.arm import ArmModel
from handeye.solvers.bundle._lm import (
    frame_reduced_blocks,
    normal_equations,
    reduced_system,
    solve_spd,
)
from handeye.solvers.bundle._model import (
    ModelData,
    ModelState,
    build_data,
    kinematic_data,
    linearize,
)
from handeye.solvers.bundle._types import NoiseLevels
from handeye.targets.base import Detection


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class ChainAt:
    """The bundle model at given poses, the robot poses taken as measured.

    Attributes:
        setup: Eye-in-hand or eye-to-hand.
        mount: X (`flange_T_camera` or `base_T_camera`) at which the model is evaluated.
        target_pose: Y (`base_T_target` or `flange_T_target`).
        base_T_flange: Robot flange poses, one per frame.
        detections: The corners of every frame (their pixels set the residuals).
        camera: Camera model used for the prediction.
        robot: The arm's nominal model, for a model with kinematic corrections.
        joints_rad: Joint positions per frame (with `robot`).
        kinematics: Entries of the full kinematic correction vector in the model
            (`handeye.kinematics.corrections`; evaluated at zero correction), () for none.
    """

    setup: Setup
    mount: Pose
    target_pose: Pose
    base_T_flange: Sequence[Pose]
    detections: Sequence[Detection]
    camera: CameraModel
    robot: ArmModel | None = None
    joints_rad: Sequence[Sequence[float]] | None = None
    kinematics: Sequence[int] = ()

    def _model(self) -> tuple[ModelData, ModelState]:
        kin = None
        if self.robot is not None and self.joints_rad is not None:
            kin = kinematic_data(self.robot, self.joints_rad, self.base_T_flange)
        data = build_data(self.setup, self.base_T_flange, self.detections, self.camera, kin)
        state = ModelState.from_poses(self.mount, self.target_pose, data.n_frames)
        if kin is not None and self.kinematics:
            state = state.with_kinematics(tuple(self.kinematics))
        return data, state

    def squared_errors(self) -> tuple[FloatArray, IntArray]:
        """Squared pixel errors of the corners predicted through the measured robot poses.

        Returns:
            (sum of squared scalar residuals per frame (n,), pixels squared; number of corners
            per frame (n,)).

        Raises:
            InvalidInputError: If the lengths differ or an element has the wrong type.
        """
        data, state = self._model()
        lin = linearize(data, state, jacobian=False)
        return data.frame_sums(np.sum(lin.pix_res**2, axis=1)), data.corners_per_frame()

    def reduced_information(self, noise: NoiseLevels) -> FloatArray:
        """Fisher information of (X, Y [, kinematics]), every robot correction marginalised.

        The normal equations at these poses (zero corrections, no robust loss), with the pixel
        noise and the robot noise as a prior on each correction (robot noise 0: exact); the
        corrections are eliminated by the Schur complement.

        Args:
            noise: Noise levels.

        Returns:
            The symmetric information matrix, order (w_X, v_X, w_Y, v_Y, kinematic entries)
            (rad^-2, m^-2), 12x12 without kinematics; the kinematic prior included.

        Raises:
            InvalidInputError: If the lengths differ or an element has the wrong type.
        """
        data, state = self._model()
        lin = linearize(data, state)
        neq = normal_equations(data, state, lin, noise.weights(math.inf))
        information, _, _, _ = reduced_system(neq, 0.0)
        return np.asarray(0.5 * (information + information.T), dtype=np.float64)

    def frame_informations(self, noise: NoiseLevels) -> tuple[FloatArray, FloatArray]:
        """Each frame's share of `reduced_information`, and the prior apart.

        Because every frame's robot correction is its own, the information of a set of
        frames is the prior plus the sum of its frames' terms; a planner adds and removes
        views without linearising again.

        Args:
            noise: Noise levels.

        Returns:
            (per-frame information (n, p, p) without any prior; the prior (p, p): the
            kinematic corrections' prior, zero without kinematics), order as
            `reduced_information`.

        Raises:
            InvalidInputError: If the lengths differ or an element has the wrong type.
        """
        data, state = self._model()
        lin = linearize(data, state)
        weights = noise.weights(math.inf)
        neq = normal_equations(data, state, lin, weights)
        blocks, _ = frame_reduced_blocks(data, lin, weights, neq)
        if len(blocks):
            blocks = blocks - neq.prior_info[None] / len(blocks)
        blocks = 0.5 * (blocks + np.transpose(blocks, (0, 2, 1)))
        return np.asarray(blocks, dtype=np.float64), np.asarray(neq.prior_info, dtype=np.float64)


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


__all__ = ["ChainAt", "mount_covariance_from_information"]
