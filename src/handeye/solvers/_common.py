"""Shared pieces of the solvers: OpenCV pose lists, motion diagnostics, result wrapping.

Conventions:
    The chain `Y = G_i @ X @ C_i` and the relative motions `A_ij = inv(G_i) @ G_j` are those
    of `handeye.solvers.chain`; the motion statistics are over the `A_ij` of all pairs i < j,
    in the frame of `A_ij` (flange for eye-in-hand, base for eye-to-hand).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from handeye._types import FloatArray, Mat3, Vec3
from handeye.choices import Method, Setup
from handeye.errors import DegenerateMotionError, InvalidInputError, SolverError
from handeye.geometry import Pose
from handeye.solvers.chain import relative_axis_angles
from handeye.solvers.results import HandEyeResult, make_result
from handeye.units import deg_from_rad

logger = logging.getLogger(__name__)

MIN_ROTATION_ANGLE_RAD = float(np.deg2rad(2.0))
"""Largest relative robot rotation below which the motions count as pure translations."""

MIN_AXIS_SPREAD_RAD = float(np.deg2rad(2.0))
"""Effective spread of the relative rotation axes below which they count as one axis."""

TRIVIAL_ROTATION_RAD = float(np.deg2rad(0.5))
"""Relative rotations at or below this angle carry no axis information."""

CT_WARN_THRESHOLD = 100.0
"""Translation condition number above which a solve carries a conditioning warning."""


def axis_text(axis: FloatArray) -> str:
    """A unit axis as "+0.00, -0.71, +0.71" (round-off below 0.005 prints as +0.00, not -0.00)."""
    return ", ".join(f"{round(float(v), 2) + 0.0:+.2f}" for v in axis)


def opencv_rt(poses: Sequence[Pose]) -> tuple[list[Mat3], list[FloatArray]]:
    """Split poses into the rotation and (3, 1) translation lists OpenCV's solvers take."""
    rotations = [np.array(p.rotation) for p in poses]
    translations = [np.array(p.translation).reshape(3, 1) for p in poses]
    return rotations, translations


def opencv_solve(function: Callable[..., Any], method: Method, **poses: Sequence[Pose]) -> Any:
    """Call an OpenCV hand-eye solver with pose lists split by `opencv_rt`, `method=` by keyword.

    Each keyword `X` becomes OpenCV's `R_X` and `t_X` (e.g. `gripper2base` ->
    `R_gripper2base`, `t_gripper2base`).

    Raises:
        SolverError: If OpenCV fails.
    """
    arrays: dict[str, list[FloatArray]] = {}
    for name, value in poses.items():
        arrays[f"R_{name}"], arrays[f"t_{name}"] = opencv_rt(value)
    try:
        return function(**arrays, method=method.opencv_flag)
    except cv2.error as err:
        msg = f"{method.value}: OpenCV {function.__name__} failed: {str(err).strip()}"
        raise SolverError(msg) from err


def pose_from_rt(rotation: object, translation: object, *, what: str) -> Pose:
    """Build a pose from a solver's raw (R, t) output, refusing non-finite values.

    Raises:
        SolverError: If the output is not finite or not a rotation.
    """
    r = np.asarray(rotation, dtype=np.float64)
    t = np.asarray(translation, dtype=np.float64).reshape(-1)
    if (
        r.shape != (3, 3)
        or t.shape != (3,)
        or not (np.all(np.isfinite(r)) and np.all(np.isfinite(t)))
    ):
        msg = f"{what}: expected a finite rotation and translation, got NaN, inf or a bad shape"
        raise SolverError(msg)
    try:
        return Pose(r, t)
    except InvalidInputError as err:
        msg = f"{what}: solver returned an invalid rotation ({err})"
        raise SolverError(msg) from None


@dataclass(frozen=True, slots=True, kw_only=True)
class MotionStats:
    """Conditioning of the relative robot motions `A_ij` (all pairs i < j).

    Attributes:
        n_pairs: Number of relative motions.
        max_angle_rad: Largest relative rotation angle.
        axis_spread_rad: Effective spread of the rotation axes, `atan(sqrt(l2 / l1))` of the
            eigenvalues `l1 >= l2 >= l3` of `sum w n n^T` with `w = 2 (1 - cos theta)`; 0 when
            all axes are parallel.
        principal_axis: Dominant rotation axis (unit), in the frame of `A_ij` (module docstring).
        translation_condition_number: `mu_max / mu_min` of `H = sum w (I - n n^T)`; inf when
            `mu_min <= 1e-12`.
    """

    n_pairs: int
    max_angle_rad: float
    axis_spread_rad: float
    principal_axis: Vec3
    translation_condition_number: float


def motion_stats(chain: Sequence[Pose]) -> MotionStats:
    """Measure how well the relative motions of the chain's `G_i` constrain a solve."""
    axes, angles = relative_axis_angles([g.rotation for g in chain])
    n_pairs = len(angles)
    keep = angles > TRIVIAL_ROTATION_RAD
    weights = 2.0 * (1.0 - np.cos(angles[keep]))
    scatter = np.einsum("k,ki,kj->ij", weights, axes[keep], axes[keep])
    eigvals, eigvecs = np.linalg.eigh(scatter)
    l1, l2 = float(eigvals[2]), float(max(eigvals[1], 0.0))
    spread = float(np.arctan(np.sqrt(l2 / l1))) if l1 > 1e-15 else 0.0
    h_eig = np.linalg.eigvalsh(float(weights.sum()) * np.eye(3) - scatter)
    mu_min, mu_max = float(h_eig[0]), float(h_eig[-1])
    c_t = mu_max / mu_min if mu_min > 1e-12 else float("inf")
    principal = eigvecs[:, 2].copy()
    if principal[int(np.argmax(np.abs(principal)))] < 0:
        principal = -principal
    return MotionStats(
        n_pairs=n_pairs,
        max_angle_rad=float(angles.max()) if n_pairs else 0.0,
        axis_spread_rad=spread,
        principal_axis=principal,
        translation_condition_number=c_t,
    )


def check_motion(setup: Setup, chain: Sequence[Pose]) -> MotionStats:
    """Refuse motion sets that cannot determine a calibration.

    Args:
        setup: Names the frame of the reported axis (flange for eye-in-hand, base otherwise).
        chain: The `G_i` of the chain (at least MIN_FRAMES).

    Returns:
        The motion statistics (for conditioning warnings).

    Raises:
        DegenerateMotionError: Near-zero rotation (pure translations) or all relative rotations
            about one axis; `rotation_spread_rad` carries the failing measure (largest relative
            angle, or effective axis spread) and `n_pairs` the number of relative motions.
    """
    stats = motion_stats(chain)
    frame = "flange" if setup is Setup.EYE_IN_HAND else "base"
    if stats.max_angle_rad < MIN_ROTATION_ANGLE_RAD:
        msg = (
            f"expected relative robot rotations >= {deg_from_rad(MIN_ROTATION_ANGLE_RAD):.1f} deg, "
            f"got at most {deg_from_rad(stats.max_angle_rad):.3g} deg over {stats.n_pairs} pairs "
            "(near-pure translations); "
            f"add poses rotated about two non-parallel axes (a gantry? --solver bundle solves the "
            f"mount rotation and names the translations it cannot determine)"
        )
        measured_rad = stats.max_angle_rad
    elif stats.axis_spread_rad < MIN_AXIS_SPREAD_RAD:
        ax = axis_text(stats.principal_axis)
        msg = (
            f"expected relative rotation axes spread >= {deg_from_rad(MIN_AXIS_SPREAD_RAD):.1f} "
            f"deg, got {deg_from_rad(stats.axis_spread_rad):.3g} deg over {stats.n_pairs} pairs "
            "(all rotations about one "
            f"axis, [{ax}] in the {frame} frame); add poses rotated about an axis perpendicular "
            f"to [{ax}] (a SCARA or 4-axis arm? --solver bundle solves all but the translation "
            f"along the axis and names it)"
        )
        measured_rad = stats.axis_spread_rad
    else:
        return stats
    raise DegenerateMotionError(msg, rotation_spread_rad=measured_rad, n_pairs=stats.n_pairs)


def conditioning_warnings(stats: MotionStats) -> tuple[str, ...]:
    """Warnings for a motion set that is solvable but poorly conditioned."""
    if stats.translation_condition_number > CT_WARN_THRESHOLD:
        ax = axis_text(stats.principal_axis)
        return (
            f"translation condition number is {stats.translation_condition_number:.1f} "
            f"(> {CT_WARN_THRESHOLD:.0f}): rotation axes cluster along [{ax}]; the mount "
            f"translation along it is weakly determined",
        )
    return ()


def solved_result(
    setup: Setup,
    *,
    method: Method,
    mount: Pose,
    target_pose: Pose,
    n_frames: int,
    stats: MotionStats,
) -> HandEyeResult:
    """Wrap a closed-form solution in its result, with the motion set's conditioning warnings."""
    warnings = conditioning_warnings(stats)
    for w in warnings:
        logger.warning("%s: %s", method.value, w)
    logger.info("solved %s (%s) on %d frames", method.value, setup.value, n_frames)
    return make_result(
        setup,
        mount=mount,
        target_pose=target_pose,
        method=method,
        n_frames=n_frames,
        warnings=warnings,
    )


__all__ = [
    "CT_WARN_THRESHOLD",
    "MIN_AXIS_SPREAD_RAD",
    "MIN_ROTATION_ANGLE_RAD",
    "TRIVIAL_ROTATION_RAD",
    "MotionStats",
    "axis_text",
    "check_motion",
    "conditioning_warnings",
    "motion_stats",
    "opencv_rt",
    "opencv_solve",
    "pose_from_rt",
    "solved_result",
]
