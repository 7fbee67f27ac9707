"""Next-best-pose planning: greedily add the candidate that most shrinks the mount covariance.

The prediction is the estimator's own: `handeye.quality.covariance.fisher_information`, the
Fisher information of the bundle adjustment's model (pixel noise on every corner, robot noise
as a prior on each frame's flange correction), with the target pose and the corrections
marginalised. Because every frame's correction is marginalised on its own, the information
of a pose set is the sum of its views' informations, so each candidate's 12x12 matrix is
computed once and the greedy search only adds and inverts. A weak prior keeps one- and
two-view sets invertible.

Conventions:
    Eye-in-hand: `C_i = inv(base_T_flange_i @ flange_T_camera) @ base_T_target`;
    eye-to-hand: `C_i = inv(base_T_camera) @ base_T_flange_i @ flange_T_target`.
    Covariances follow `handeye.quality.covariance`: the perturbation
    `X_true = (Exp(w) R^, t^ + v)`, order (w rad, v m), mount X first (rows 0-5), then the
    target pose Y (rows 6-11); the mount block is directly comparable with the covariance
    `solve_bundle` reports.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np

from handeye._types import FloatArray, Mat6, Points3
from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.planning.visibility import target_in_view
from handeye.quality.covariance import fisher_information
from handeye.solvers.bundle import NoiseLevels

logger = logging.getLogger(__name__)

N_PARAMS = 12
"""Mount perturbation (6) and target-pose perturbation (6)."""

PRIOR_ROT_SIGMA_RAD = 1.0
"""Weak prior on every rotation parameter (keeps small pose sets invertible)."""

PRIOR_TRANS_SIGMA_M = 1.0
"""Weak prior on every translation parameter, metres."""

DEFAULT_LEVER_M = 0.1
"""Length that turns mount rotation variance into position variance in the TRACE criterion."""


class NbvCriterion(str, Enum):
    """What the planner minimises over the predicted 6x6 mount covariance."""

    LOG_DET = "log-det"
    TRACE = "trace"


DEFAULT_NOISE = NoiseLevels(pixel_noise_px=0.3, robot_trans_noise_m=1e-4, robot_rot_noise_rad=1e-4)
"""Noise levels of the prediction when none are given: 0.3 px corners, 0.1 mm / 0.1 mrad robot."""


def _points(value: Points3, *, minimum: int, what: str) -> Points3:
    points = np.array(value, dtype=np.float64).reshape(-1, 3)
    if len(points) < minimum or not np.all(np.isfinite(points)):
        msg = f"view geometry: expected {what}, got {len(points)}"
        raise InvalidInputError(msg)
    points.setflags(write=False)
    return points


@dataclass(frozen=True, slots=True, kw_only=True)
class ViewGeometry:
    """What the prediction assumes about the cell (a guess, or the truth in simulations).

    Attributes:
        setup: Eye-in-hand or eye-to-hand.
        camera: Intrinsics.
        object_points: Target corners in the target frame, metres, shape (N, 3).
        mount: `flange_T_camera` (eye-in-hand) or `base_T_camera` (eye-to-hand).
        target_pose: `base_T_target` (eye-in-hand) or `flange_T_target` (eye-to-hand).
        visibility_points: Target-frame points that must all be in the image for a view to
            count (e.g. the board's outline, which detectors need); the object points when
            None.
    """

    setup: Setup
    camera: CameraModel
    object_points: Points3
    mount: Pose
    target_pose: Pose
    visibility_points: Points3 | None = None

    def __post_init__(self) -> None:
        points = _points(self.object_points, minimum=4, what=">= 4 finite object points")
        object.__setattr__(self, "object_points", points)
        if self.visibility_points is not None:
            outline = _points(self.visibility_points, minimum=1, what="finite visibility points")
            object.__setattr__(self, "visibility_points", outline)

    def camera_T_target(self, base_T_flange: Pose) -> Pose:
        """The view predicted for a flange pose."""
        if self.setup is Setup.EYE_IN_HAND:
            return (base_T_flange @ self.mount).inverse() @ self.target_pose
        return self.mount.inverse() @ base_T_flange @ self.target_pose

    def sees_target(self, base_T_flange: Pose, *, margin_px: float = 10.0) -> bool:
        """True when every visibility point is predicted inside the image at that flange pose."""
        points = self.object_points if self.visibility_points is None else self.visibility_points
        return target_in_view(
            self.camera, self.camera_T_target(base_T_flange), points, margin_px=margin_px
        )


def view_information(
    geometry: ViewGeometry, base_T_flange: Pose, *, noise: NoiseLevels
) -> FloatArray:
    """Fisher information of one view about (mount, target pose), robot noise marginalised.

    Args:
        geometry: Assumed cell geometry.
        base_T_flange: Measured flange pose of the view.
        noise: Pixel and robot noise levels.

    Returns:
        Information matrix, shape (12, 12) (module conventions for the order).

    Raises:
        InvalidInputError: If no corner is predicted inside the image.
    """
    return fisher_information(
        setup=geometry.setup,
        base_T_flange=[base_T_flange],
        camera=geometry.camera,
        object_points=geometry.object_points,
        noise=noise,
        mount=geometry.mount,
        target_pose=geometry.target_pose,
    )


def _prior() -> FloatArray:
    return np.diag(
        [1.0 / PRIOR_ROT_SIGMA_RAD**2] * 3
        + [1.0 / PRIOR_TRANS_SIGMA_M**2] * 3
        + [1.0 / PRIOR_ROT_SIGMA_RAD**2] * 3
        + [1.0 / PRIOR_TRANS_SIGMA_M**2] * 3
    )


def mount_covariance(information: FloatArray) -> Mat6:
    """The 6x6 mount block (rotation, translation) of the inverse of `information` + prior."""
    cov = np.linalg.inv(np.asarray(information, dtype=np.float64) + _prior())
    return np.asarray(cov[..., :6, :6], dtype=np.float64)


def predicted_mount_covariance(
    geometry: ViewGeometry, base_T_flange: Sequence[Pose], *, noise: NoiseLevels = DEFAULT_NOISE
) -> Mat6:
    """Predicted covariance of the mount (rad^2, m^2) after views at these flange poses.

    Returns:
        Shape (6, 6): rotation (rows 0-2, rad) then translation (rows 3-5, m), module
        conventions.
    """
    info = np.zeros((N_PARAMS, N_PARAMS))
    for pose in base_T_flange:
        info += view_information(geometry, pose, noise=noise)
    return mount_covariance(info)


def _objective(cov: FloatArray, criterion: NbvCriterion, lever_m: float) -> FloatArray:
    """Criterion values of a stack of 6x6 covariances, (..., 6, 6) -> (...)."""
    if criterion is NbvCriterion.LOG_DET:
        return np.asarray(np.linalg.slogdet(cov)[1])
    rot = np.trace(cov[..., :3, :3], axis1=-2, axis2=-1)
    trans = np.trace(cov[..., 3:, 3:], axis1=-2, axis2=-1)
    return np.asarray(trans + lever_m**2 * rot)


@dataclass(frozen=True, slots=True, kw_only=True)
class NbvPlan:
    """The poses the planner chose, in order, with the predicted accuracy after each.

    Attributes:
        indices: Indices into the candidate list, in selection order.
        poses: The chosen `base_T_flange`, in selection order.
        objective: Criterion value after each pick.
        rotation_sigma_rad: RMS per-axis mount rotation standard deviation after each pick.
        translation_sigma_m: RMS per-axis mount translation standard deviation after each pick.
        mount_covariance: Predicted (6, 6) mount covariance after the last pick.
        criterion: What was minimised.
    """

    indices: tuple[int, ...]
    poses: tuple[Pose, ...]
    objective: tuple[float, ...]
    rotation_sigma_rad: tuple[float, ...]
    translation_sigma_m: tuple[float, ...]
    mount_covariance: Mat6
    criterion: NbvCriterion


def sigmas(cov: FloatArray) -> tuple[float, float]:
    """RMS per-axis (rotation rad, translation m) standard deviations of a 6x6 covariance."""
    return (
        math.sqrt(max(float(np.trace(cov[:3, :3])), 0.0) / 3.0),
        math.sqrt(max(float(np.trace(cov[3:, 3:])), 0.0) / 3.0),
    )


def plan_next_best_poses(
    candidates: Sequence[Pose],
    n_poses: int,
    *,
    geometry: ViewGeometry,
    noise: NoiseLevels = DEFAULT_NOISE,
    criterion: NbvCriterion = NbvCriterion.LOG_DET,
    chosen: Sequence[Pose] = (),
    require_visible: bool = True,
    lever_m: float = DEFAULT_LEVER_M,
    progress: Callable[[int, int], None] | None = None,
) -> NbvPlan:
    """Greedily pick the candidates that most reduce the predicted mount covariance.

    Args:
        candidates: Reachable flange poses `base_T_flange` to choose from.
        n_poses: How many to pick.
        geometry: Assumed cell geometry (mount, target pose, camera, corners).
        noise: Noise levels of the prediction.
        criterion: LOG_DET (volume of the mount uncertainty) or TRACE (translation variance
            plus rotation variance times `lever_m`^2).
        chosen: Poses already taken (their information is counted, they are not returned).
        require_visible: Skip candidates whose predicted view leaves the image.
        lever_m: Lever arm of the TRACE criterion, metres.
        progress: Called with (picked, n_poses) after each pick.

    Returns:
        The plan.

    Raises:
        InvalidInputError: If n_poses < 1 or fewer usable candidates than n_poses remain.
    """
    levels = noise
    if int(n_poses) < 1:
        msg = f"next-best-pose: expected n_poses >= 1, got {n_poses}"
        raise InvalidInputError(msg)
    usable = [
        i for i, pose in enumerate(candidates) if not require_visible or geometry.sees_target(pose)
    ]
    if len(usable) < n_poses:
        msg = (
            f"next-best-pose: expected at least {n_poses} candidates with the target in view, "
            f"got {len(usable)} of {len(candidates)}"
        )
        raise InvalidInputError(msg)
    infos = np.stack([view_information(geometry, candidates[i], noise=levels) for i in usable])
    current = np.zeros((N_PARAMS, N_PARAMS))
    for pose in chosen:
        current += view_information(geometry, pose, noise=levels)
    prior = _prior()
    remaining = list(range(len(usable)))
    picked: list[int] = []
    objective: list[float] = []
    rot_sigma: list[float] = []
    trans_sigma: list[float] = []
    cov = mount_covariance(current)
    for step in range(int(n_poses)):
        trial = np.asarray(
            np.linalg.inv(current[None] + infos[remaining] + prior[None])[:, :6, :6],
            dtype=np.float64,
        )
        values = _objective(trial, criterion, lever_m)
        best = int(np.argmin(values))
        k = remaining.pop(best)
        picked.append(usable[k])
        current = current + infos[k]
        cov = trial[best]
        objective.append(float(values[best]))
        r, t = sigmas(cov)
        rot_sigma.append(r)
        trans_sigma.append(t)
        logger.debug(
            "nbv: pick %d -> candidate %d (objective %.4g)", step + 1, usable[k], values[best]
        )
        if progress is not None:
            progress(step + 1, int(n_poses))
    cov = np.array(cov)
    cov.setflags(write=False)
    return NbvPlan(
        indices=tuple(picked),
        poses=tuple(candidates[i] for i in picked),
        objective=tuple(objective),
        rotation_sigma_rad=tuple(rot_sigma),
        translation_sigma_m=tuple(trans_sigma),
        mount_covariance=cov,
        criterion=criterion,
    )


__all__ = [
    "DEFAULT_LEVER_M",
    "DEFAULT_NOISE",
    "NbvCriterion",
    "NbvPlan",
    "ViewGeometry",
    "mount_covariance",
    "plan_next_best_poses",
    "predicted_mount_covariance",
    "sigmas",
    "view_information",
]
