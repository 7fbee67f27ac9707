"""Per-frame consistency of the fixed target pose through the calibrated chain.

Conventions:
    For each frame `Y_i = G_i @ X @ C_i` (chain of `handeye.solvers.chain`): `base_T_target`
    per frame for eye-in-hand, `flange_T_target` for eye-to-hand. The reference is their mean:
    arithmetic-mean translation, SVD projection of the element-wise mean rotation matrix (det
    forced to +1). Residuals: `|t_i - t_mean|` (metres) and the geodesic angle between `R_i` and
    `R_mean` (radians, computed robustly near 0 rather than with `arccos`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from handeye._types import Vector
from handeye.choices import Setup
from handeye.geometry import Pose
from handeye.solvers.chain import mean_pose, target_poses, validate_frames


class CalibrationLike(Protocol):
    """Anything with a setup and a solved camera mount (closed-form or refined results)."""

    @property
    def setup(self) -> Setup:
        """Eye-in-hand or eye-to-hand."""
        ...

    @property
    def mount(self) -> Pose:
        """`flange_T_camera` (eye-in-hand) or `base_T_camera` (eye-to-hand)."""
        ...


@dataclass(frozen=True, slots=True, kw_only=True)
class ResidualSummary:
    """Mean and max of the per-frame residuals."""

    translation_mean_m: float
    translation_max_m: float
    rotation_mean_rad: float
    rotation_max_rad: float


@dataclass(frozen=True, slots=True, kw_only=True)
class PoseResiduals:
    """Deviation of each frame's target pose estimate from their mean.

    Attributes:
        translation_m: Per-frame translation residual, metres, shape (N,), read-only.
        rotation_rad: Per-frame rotation residual, radians, shape (N,), read-only.
        summary: Mean and max of both.
        mean_target_pose: The mean target pose the residuals refer to.
    """

    translation_m: Vector
    rotation_rad: Vector
    summary: ResidualSummary
    mean_target_pose: Pose


def _readonly(values: Sequence[float]) -> Vector:
    array = np.array(values, dtype=np.float64)
    array.setflags(write=False)
    return array


def target_residuals(
    base_T_flange: Sequence[Pose],
    camera_T_target: Sequence[Pose],
    *,
    setup: Setup,
    mount: Pose,
) -> PoseResiduals:
    """Residuals of the per-frame target poses `G_i @ X @ C_i` against their mean.

    Args:
        base_T_flange: Flange poses, one per frame.
        camera_T_target: Target poses in the camera, one per frame.
        setup: Eye-in-hand or eye-to-hand.
        mount: `flange_T_camera` (eye-in-hand) or `base_T_camera` (eye-to-hand).

    Returns:
        Per-frame residuals and their summary.

    Raises:
        InvalidInputError: If the lengths differ or an element is not a `Pose`.
        DegenerateMotionError: If no frame is given.
    """
    setup = Setup.parse(setup)
    validate_frames(base_T_flange, camera_T_target, min_frames=1)
    poses = target_poses(setup, base_T_flange, camera_T_target, mount)
    mean = mean_pose(poses)
    trans = _readonly([p.translation_distance_to(mean) for p in poses])
    rot = _readonly([p.rotation_angle_to(mean) for p in poses])
    summary = ResidualSummary(
        translation_mean_m=float(trans.mean()),
        translation_max_m=float(trans.max()),
        rotation_mean_rad=float(rot.mean()),
        rotation_max_rad=float(rot.max()),
    )
    return PoseResiduals(
        translation_m=trans, rotation_rad=rot, summary=summary, mean_target_pose=mean
    )


def result_residuals(
    result: CalibrationLike, base_T_flange: Sequence[Pose], camera_T_target: Sequence[Pose]
) -> PoseResiduals:
    """`target_residuals` for a solved result (uses its `setup` and `mount`)."""
    return target_residuals(base_T_flange, camera_T_target, setup=result.setup, mount=result.mount)


__all__ = [
    "CalibrationLike",
    "PoseResiduals",
    "ResidualSummary",
    "result_residuals",
    "target_residuals",
]
