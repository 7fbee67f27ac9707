"""Agreement between closed-form methods run on the same data.

Agreement across methods is a stronger sign of a sound data set than a low error of any one
method; a spread of more than a few millimetres or tenths of a degree means the data (motion
variety, PnP quality, intrinsics) limit the result more than the choice of method does.

Conventions:
    The reference is the median of the successful methods' mounts: the medoid rotation (the
    input rotation with the least summed geodesic distance to the others) and the per-axis
    median translation. Deviations are geodesic angles (radians) and Euclidean distances
    (metres) from it; pairwise spreads compare every two successful methods.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from handeye.choices import Method, Setup
from handeye.errors import SolverError
from handeye.geometry import Pose
from handeye.solvers.chain import median_pose
from handeye.solvers.classic import MethodComparison, MethodOutcome
from handeye.units import deg_from_rad, mm_from_m

logger = logging.getLogger(__name__)

AGREEMENT_ROT_WARN_RAD = float(np.deg2rad(0.3))
"""Pairwise rotation spread of the mounts above which the agreement carries a warning."""

AGREEMENT_TRANS_WARN_M = 0.005
"""Pairwise translation spread of the mounts above which the agreement carries a warning."""


@dataclass(frozen=True, slots=True, kw_only=True)
class MethodDeviation:
    """One successful method's mount and its deviation from the median of all methods."""

    method: Method
    mount: Pose
    target_pose: Pose
    rotation_deviation_rad: float
    translation_deviation_m: float


@dataclass(frozen=True, slots=True, kw_only=True)
class MethodAgreement:
    """How closely the successful methods agree.

    Attributes:
        setup: Eye-in-hand or eye-to-hand.
        deviations: One per successful method, in run order.
        failed: Outcomes of the methods marked failed (with reasons).
        median_mount: The reference mount (module docstring).
        max_pairwise_rotation_rad: Largest angle between two methods' mount rotations.
        max_pairwise_translation_m: Largest distance between two methods' mount translations.
        warnings: Set when the spreads exceed the warning thresholds or methods failed.
    """

    setup: Setup
    deviations: tuple[MethodDeviation, ...]
    failed: tuple[MethodOutcome, ...]
    median_mount: Pose
    max_pairwise_rotation_rad: float
    max_pairwise_translation_m: float
    warnings: tuple[str, ...] = ()


def method_agreement(
    comparison: MethodComparison,
    *,
    rot_warn_rad: float = AGREEMENT_ROT_WARN_RAD,
    trans_warn_m: float = AGREEMENT_TRANS_WARN_M,
) -> MethodAgreement:
    """Measure the spread of the successful methods' mounts.

    Args:
        comparison: Output of `handeye.solvers.solve_all`.
        rot_warn_rad: Pairwise rotation spread that triggers a warning.
        trans_warn_m: Pairwise translation spread that triggers a warning.

    Returns:
        Per-method deviations from the median and the agreement summary.

    Raises:
        SolverError: If no method succeeded.
    """
    successful = [o for o in comparison.outcomes if not o.failed and o.result is not None]
    if not successful:
        reasons = "; ".join(f"{o.method.value}: {o.reason}" for o in comparison.outcomes)
        msg = f"method comparison: expected at least one successful method, got none ({reasons})"
        raise SolverError(msg)
    mounts = [o.result.mount for o in successful if o.result is not None]
    median = median_pose(mounts)
    deviations = tuple(
        MethodDeviation(
            method=o.method,
            mount=o.result.mount,
            target_pose=o.result.target_pose,
            rotation_deviation_rad=o.result.mount.rotation_angle_to(median),
            translation_deviation_m=o.result.mount.translation_distance_to(median),
        )
        for o in successful
        if o.result is not None
    )
    max_rot = max(
        (a.rotation_angle_to(b) for i, a in enumerate(mounts) for b in mounts[i + 1 :]),
        default=0.0,
    )
    max_trans = max(
        (a.translation_distance_to(b) for i, a in enumerate(mounts) for b in mounts[i + 1 :]),
        default=0.0,
    )
    warnings: list[str] = []
    if max_rot > rot_warn_rad or max_trans > trans_warn_m:
        warnings.append(
            f"methods disagree by up to {deg_from_rad(max_rot):.2f} deg and "
            f"{mm_from_m(max_trans):.1f} mm on {comparison.setup.mount_name} (warning above "
            f"{deg_from_rad(rot_warn_rad):.2f} deg or {mm_from_m(trans_warn_m):.1f} mm); the data "
            "limit the result more than the method does"
        )
    failed = comparison.failed
    if failed:
        warnings.append("methods marked failed: " + ", ".join(o.method.value for o in failed))
    for w in warnings:
        logger.warning(w)
    return MethodAgreement(
        setup=comparison.setup,
        deviations=deviations,
        failed=failed,
        median_mount=median,
        max_pairwise_rotation_rad=float(max_rot),
        max_pairwise_translation_m=float(max_trans),
        warnings=tuple(warnings),
    )


def skipped_agreement(comparison: MethodComparison, mount: Pose) -> MethodAgreement:
    """The agreement of a comparison whose methods were all skipped (a degenerate motion class).

    No method ran, so there is no spread; `median_mount` is the start the solver used.
    """
    return MethodAgreement(
        setup=comparison.setup,
        deviations=(),
        failed=comparison.failed,
        median_mount=mount,
        max_pairwise_rotation_rad=0.0,
        max_pairwise_translation_m=0.0,
        warnings=(),
    )


__all__ = [
    "AGREEMENT_ROT_WARN_RAD",
    "AGREEMENT_TRANS_WARN_M",
    "MethodAgreement",
    "MethodDeviation",
    "method_agreement",
    "skipped_agreement",
]
