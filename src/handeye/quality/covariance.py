"""Covariance of the hand-eye mount: conventions, summaries and predictions without data.

Conventions:
    A 6x6 mount covariance is that of the perturbation `X_true = (Exp(w) R^, t^ + v)` with `w`
    in radians about the parent frame's axes (flange for eye-in-hand, base for eye-to-hand)
    and `v` in metres; order (w, v). Standard deviations are square roots of the diagonal.

Prediction (for pose planning and Cramer-Rao bounds): for hypothetical robot poses and a
current estimate of the mount and target pose, the corners are projected exactly and the
Fisher information of the bundle model (`handeye.solvers.bundle.ChainAt.reduced_information`) is
assembled with the given noise levels - pixel noise, and robot noise as a prior on each
frame's correction - without a robust loss. Marginalising the target pose and the corrections (Schur complement) and
inverting gives the covariance an efficient estimator reaches on such data.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from handeye._arrays import readonly
from handeye._types import FloatArray, Mat6, Points3, Vec3
from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.solvers.bundle import ChainAt, NoiseLevels, mount_covariance_from_information
from handeye.solvers.chain import camera_T_target_from_chain, mean_pose, target_poses
from handeye.solvers.classic import solve_classic
from handeye.targets.base import Detection


@dataclass(frozen=True, slots=True, kw_only=True)
class MountCovariance:
    """A mount covariance with its summaries (module docstring for the convention).

    Attributes:
        covariance: 6x6 covariance (w rad, v m).
        std_rot_rad: Rotation standard deviation per axis, (3,).
        std_trans_m: Translation standard deviation per axis, (3,).
        rot_rms_rad: `sqrt(trace)` of the rotation block (expected RMS rotation error).
        trans_rms_m: `sqrt(trace)` of the translation block (expected RMS translation error).
    """

    covariance: Mat6
    std_rot_rad: Vec3
    std_trans_m: Vec3
    rot_rms_rad: float
    trans_rms_m: float

    def __post_init__(self) -> None:
        for name in ("covariance", "std_rot_rad", "std_trans_m"):
            object.__setattr__(self, name, readonly(getattr(self, name)))

    @classmethod
    def from_matrix(cls, covariance: FloatArray) -> MountCovariance:
        """Summarise a 6x6 covariance.

        Raises:
            InvalidInputError: If the shape is not (6, 6) or a value is not finite.
        """
        c = np.asarray(covariance, dtype=np.float64)
        if c.shape != (6, 6) or not np.all(np.isfinite(c)):
            msg = f"covariance: expected a finite 6x6 matrix, got shape {c.shape}"
            raise InvalidInputError(msg)
        d = np.maximum(np.diag(c), 0.0)
        return cls(
            covariance=c,
            std_rot_rad=np.sqrt(d[:3]),
            std_trans_m=np.sqrt(d[3:]),
            rot_rms_rad=math.sqrt(float(d[:3].sum())),
            trans_rms_m=math.sqrt(float(d[3:].sum())),
        )

    @classmethod
    def from_information(cls, information: FloatArray) -> MountCovariance:
        """The Cramer-Rao bound of the mount from a reduced Fisher information.

        The mount block of the inverse of `fisher_information`'s matrix: the covariance an
        efficient estimator reaches on those poses.

        Raises:
            SolverError: If the poses do not determine the mount (singular information).
        """
        return cls.from_matrix(mount_covariance_from_information(information))


def _filled_poses(
    setup: Setup,
    base_T_flange: Sequence[Pose],
    camera_T_target: Sequence[Pose],
    mount: Pose | None,
    target_pose: Pose | None,
) -> tuple[Pose, Pose]:
    """The mount (PARK if missing) and target pose (mean of `G_i X C_i` if missing)."""
    if mount is None:
        mount = solve_classic(base_T_flange, camera_T_target, setup=setup, method="PARK").mount
    if target_pose is None:
        target_pose = mean_pose(target_poses(setup, base_T_flange, camera_T_target, mount))
    return mount, target_pose


def predicted_detections(
    setup: Setup,
    mount: Pose,
    target_pose: Pose,
    base_T_flange: Sequence[Pose],
    camera: CameraModel,
    object_points: Points3,
    *,
    visible_only: bool = True,
) -> list[Detection | None]:
    """The corners each flange pose's view would show, projected exactly through the chain.

    Args:
        setup: Eye-in-hand or eye-to-hand.
        mount: The mount X.
        target_pose: The target pose Y.
        base_T_flange: Robot flange poses.
        camera: Camera model.
        object_points: Target corners in the target frame, metres, (N, 3).
        visible_only: Keep only corners inside the image (always only those in front).

    Returns:
        One detection per pose; None where no corner is kept.
    """
    points = np.asarray(object_points, dtype=np.float64).reshape(-1, 3)
    ids = np.arange(len(points))
    out: list[Detection | None] = []
    for flange in base_T_flange:
        p_cam = camera_T_target_from_chain(setup, mount, target_pose, flange).apply(points)
        keep = p_cam[:, 2] > 1e-6
        uv = np.zeros((len(points), 2))
        if keep.any():
            uv[keep] = camera.project(p_cam[keep])
        if visible_only:
            keep &= (
                (uv[:, 0] >= 0)
                & (uv[:, 1] >= 0)
                & (uv[:, 0] <= camera.width - 1)
                & (uv[:, 1] <= camera.height - 1)
            )
        out.append(Detection(ids[keep], uv[keep], points[keep]) if keep.any() else None)
    return out


def fisher_information(
    *,
    setup: Setup | str,
    base_T_flange: Sequence[Pose],
    camera: CameraModel,
    object_points: Points3,
    noise: NoiseLevels,
    mount: Pose | None = None,
    target_pose: Pose | None = None,
    camera_T_target: Sequence[Pose] | None = None,
    visible_only: bool = True,
) -> FloatArray:
    """Reduced Fisher information of (X, Y) for hypothetical poses, 12x12 (w_X, v_X, w_Y, v_Y).

    The robot corrections are marginalised (their priors from `noise`); corners are projected
    exactly through the chain.

    Args:
        setup: Eye-in-hand or eye-to-hand.
        base_T_flange: Robot flange poses, one per frame.
        camera: Camera model.
        object_points: Target corners in the target frame, metres, (N, 3).
        noise: Pixel and robot noise levels (robot 0: exact).
        mount: Current mount estimate X. Needed unless `camera_T_target` is given, then it is
            solved in closed form (OpenCV PARK) from the consistent poses.
        target_pose: Current target pose Y; default the mean of `G_i X C_i`.
        camera_T_target: Target poses in the camera per frame (instead of X, Y: they fix the
            corners' camera-frame positions; must be consistent with the robot poses).
        visible_only: Keep only corners in front of the camera and inside the image.

    Returns:
        The information matrix (inverse covariance units: rad^-2, m^-2).

    Raises:
        InvalidInputError: If neither a mount nor camera poses are given, or a frame sees no
            corner.
    """
    setup = Setup.parse(setup)
    points = np.asarray(object_points, dtype=np.float64).reshape(-1, 3)
    if camera_T_target is not None:
        mount, target_pose = _filled_poses(
            setup, base_T_flange, camera_T_target, mount, target_pose
        )
    elif mount is None or target_pose is None:
        missing = "a mount" if mount is None else "a target pose"
        msg = f"fisher information: expected {missing} or camera_T_target, got neither"
        raise InvalidInputError(msg)
    detections = predicted_detections(
        setup, mount, target_pose, base_T_flange, camera, points, visible_only=visible_only
    )
    for index, detection in enumerate(detections):
        if detection is None:
            msg = f"fisher information: frame {index} sees no corner of the target"
            raise InvalidInputError(msg)
    return ChainAt(
        setup=setup,
        mount=mount,
        target_pose=target_pose,
        base_T_flange=base_T_flange,
        detections=[d for d in detections if d is not None],
        camera=camera,
    ).reduced_information(noise)


__all__ = [
    "MountCovariance",
    "fisher_information",
    "predicted_detections",
]
