"""Rotation variety of the robot motions and consistency of the per-frame target estimates.

Conventions:
    Relative motions are those that enter `A X = X B`: `A_ij = inv(G_i) @ G_j` over all pairs
    i < j, with `G_i` the chain poses of `handeye.solvers.chain` (flange frame for eye-in-hand,
    base frame for eye-to-hand). Each motion contributes its rotation vector `theta * n`
    (radians) as one row; the singular values of that (P, 3) stack measure how the axes span
    space. `axis_span_ratio = s_min / s_max`: near 0 the axes are coplanar (or parallel), 1 is
    an even spread over three directions. Two non-parallel axes suffice to solve; a ratio near
    0 still means one direction of the mount is determined only by the others.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from handeye._types import Vec3
from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.quality.residuals import PoseResiduals
from handeye.solvers.chain import chain_poses, relative_axis_angles, require_poses


@dataclass(frozen=True, slots=True, kw_only=True)
class RotationVariety:
    """How the relative rotation axes spread.

    Attributes:
        n_pairs: Number of relative motions.
        singular_values: Of the stacked rotation vectors, descending, radians, shape (3,).
        axis_span_ratio: `s_min / s_max` (0 when there is no rotation at all).
        mean_angle_rad: Mean relative rotation angle.
        max_angle_rad: Largest relative rotation angle.
    """

    n_pairs: int
    singular_values: Vec3
    axis_span_ratio: float
    mean_angle_rad: float
    max_angle_rad: float


def analyze_rotation_variety(base_T_flange: Sequence[Pose], *, setup: Setup) -> RotationVariety:
    """Measure the spread of the relative robot rotation axes.

    Args:
        base_T_flange: Flange poses, one per frame.
        setup: Chooses the chain `G_i` (the motions the solver uses).

    Returns:
        The variety statistics.

    Raises:
        InvalidInputError: With fewer than 2 poses, or an element that is not a `Pose`.
    """
    setup = Setup.parse(setup)
    if len(base_T_flange) < 2:
        msg = f"base_T_flange: expected >= 2 poses for rotation variety, got {len(base_T_flange)}"
        raise InvalidInputError(msg)
    require_poses(base_T_flange, name="base_T_flange")
    axes, angles = relative_axis_angles([g.rotation for g in chain_poses(setup, base_T_flange)])
    stack = axes * angles[:, None]
    singular = np.zeros(3)
    s = np.linalg.svd(stack, compute_uv=False)
    singular[: len(s)] = s
    singular.setflags(write=False)
    ratio = float(singular[2] / singular[0]) if singular[0] > 0 else 0.0
    return RotationVariety(
        n_pairs=len(angles),
        singular_values=singular,
        axis_span_ratio=ratio,
        mean_angle_rad=float(np.mean(angles)),
        max_angle_rad=float(np.max(angles)),
    )


@dataclass(frozen=True, slots=True, kw_only=True)
class TargetConsistency:
    """Spread of the per-frame target pose estimates `G_i @ X @ C_i` about their mean.

    Attributes:
        n_frames: Number of frames.
        mean_translation_m: Mean translation deviation.
        max_translation_m: Largest translation deviation.
        mean_rotation_rad: Mean rotation deviation.
        max_rotation_rad: Largest rotation deviation.
        worst_translation_frame: Index of the frame with the largest translation deviation.
        worst_rotation_frame: Index of the frame with the largest rotation deviation.
    """

    n_frames: int
    mean_translation_m: float
    max_translation_m: float
    mean_rotation_rad: float
    max_rotation_rad: float
    worst_translation_frame: int
    worst_rotation_frame: int


def target_consistency(residuals: PoseResiduals) -> TargetConsistency:
    """Summarise how well the frames agree on the fixed target pose (from its residuals).

    Args:
        residuals: `target_residuals` of the frames for a mount.

    Returns:
        Mean and largest deviations and the frames that cause them.
    """
    return TargetConsistency(
        n_frames=len(residuals.translation_m),
        mean_translation_m=residuals.summary.translation_mean_m,
        max_translation_m=residuals.summary.translation_max_m,
        mean_rotation_rad=residuals.summary.rotation_mean_rad,
        max_rotation_rad=residuals.summary.rotation_max_rad,
        worst_translation_frame=int(np.argmax(residuals.translation_m)),
        worst_rotation_frame=int(np.argmax(residuals.rotation_rad)),
    )


__all__ = [
    "RotationVariety",
    "TargetConsistency",
    "analyze_rotation_variety",
    "target_consistency",
]
