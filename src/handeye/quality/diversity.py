"""Pose-set diversity diagnostics: Tsai's rules, translation condition number, axis density.

Same semantics as the Viam OpenCV module's `compute_pose_diversity` (reference contract §2.8),
with SI fields: angles in radians, translations in metres. `handeye.io.quality_json` converts a
report to that module's dict (degrees, millimetres).

Conventions:
    Relative motions over all pairs i < j: `R_rel = R_j @ R_i^T` (in the input frame, usually
    the base frame of `base_T_flange`), translation distance `|t_j - t_i|`. Axis-angle:
    `theta = arccos(clip((tr R_rel - 1) / 2))`; theta < 1e-9 gives axis (0, 0, 1) and angle 0;
    `sin theta < 1e-6` takes the eigenvector of `(R + I) / 2` with the largest eigenvalue; else
    `vee(R - R^T) / (2 sin theta)`. A pair is non-trivial when theta > 0.5°. The distance of two
    axes is `arccos(|n1 . n2|)` in [0, pi/2] (antipodes identical).

    Translation condition number (Horn et al. 2023, simplified): over non-trivial pairs
    `H = sum 2 (1 - cos theta) (I - n n^T)`; `c_t = mu_max / mu_min`, inf when
    `mu_min <= 1e-12`. `clustered_axis_direction` is the eigenvector of `mu_min`, signed so its
    largest-magnitude component is positive (the over-represented axis direction). Axis density:
    `rho_i = sum_j exp(-d(n_i, n_j)^2 / (2 sigma^2))` over non-trivial axes, including j = i.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from handeye._types import Mat3, Vec3
from handeye.errors import InvalidInputError
from handeye.geometry import Pose

MIN_ROTATION_RAD = float(np.deg2rad(0.5))
"""Pairs rotating by at most this carry no axis information."""

TSAI_MIN_MEAN_ANGLE_RAD = float(np.deg2rad(30.0))
"""Tsai's Golden Rule 2: the mean inter-pose rotation should be at least this."""

CT_WARN_THRESHOLD = 100.0
"""Translation condition number above which the set is poorly conditioned."""

DENSITY_RATIO_WARN_THRESHOLD = 3.0
"""Max/mean axis density above which some axes are over-represented."""

DEFAULT_DENSITY_BANDWIDTH_RAD = 0.3
"""Sigma of the Gaussian kernel of the axis density (about 17°)."""

EXACT_AXES_MAX = 2000
"""Up to this many non-trivial relative-motion axes the axis statistics are exact (all pairs of
axes); beyond, they come from a fixed sample of this many axes (`axis_sample_size` says so), so
the cost stays O(n^2) in poses instead of O(n^4)."""

_ZERO_ANGLE_RAD = 1e-9
_NEAR_PI_SIN = 1e-6
_MU_MIN_FLOOR = 1e-12
_BLOCK_ROWS = 512

FEEDBACK_TOO_FEW = "Provide at least 3 poses to run diagnostics."
FEEDBACK_NEAR_ZERO = (
    "Most pose pairs have near-zero rotation. "
    "Increase angular variation between poses (Tsai's Golden Rule 2)."
)
FEEDBACK_RULE_2 = "Increase the angular variation between poses (Tsai's Golden Rule 2)."
FEEDBACK_DENSITY = (
    "Some rotation axes are over-represented. Add poses with rotations about other axes."
)
FEEDBACK_OK = "Pose set looks well-conditioned."


@dataclass(frozen=True, slots=True, kw_only=True)
class DiversityReport:
    """Diagnostics of a pose set (fields are None where the analysis stopped early).

    Attributes:
        n_poses: Number of poses.
        n_pairs: Number of pairs i < j (0 when n_poses < 3).
        mean_rotation_angle_rad: Mean relative rotation over all pairs.
        min_rotation_angle_rad: Smallest relative rotation.
        max_rotation_angle_rad: Largest relative rotation.
        mean_pair_translation_m: Mean distance between pose origins.
        max_pair_translation_m: Largest distance between pose origins.
        translation_condition_number: `c_t` (inf when singular); None before the axis analysis.
        clustered_axis_direction: Unit eigenvector of `mu_min`, shape (3,), read-only.
        mean_axis_pair_angle_rad: Mean distance between non-trivial axes.
        min_axis_pair_angle_rad: Smallest distance between non-trivial axes.
        max_axis_pair_angle_rad: Largest distance between non-trivial axes.
        mean_axis_density: Mean kernel density of the axes.
        max_axis_density: Largest kernel density.
        axis_density_ratio: max / mean density.
        axis_sample_size: None when the axis statistics are exact, else the number of axes
            they were estimated from (a fixed sample, `EXACT_AXES_MAX`).
        warnings: Problems found, human-readable.
        feedback: One actionable sentence (or several joined with a space).
    """

    n_poses: int
    n_pairs: int
    mean_rotation_angle_rad: float | None = None
    min_rotation_angle_rad: float | None = None
    max_rotation_angle_rad: float | None = None
    mean_pair_translation_m: float | None = None
    max_pair_translation_m: float | None = None
    translation_condition_number: float | None = None
    clustered_axis_direction: Vec3 | None = None
    mean_axis_pair_angle_rad: float | None = None
    min_axis_pair_angle_rad: float | None = None
    max_axis_pair_angle_rad: float | None = None
    mean_axis_density: float | None = None
    max_axis_density: float | None = None
    axis_density_ratio: float | None = None
    axis_sample_size: int | None = None
    warnings: tuple[str, ...] = ()
    feedback: str = ""


def axis_angle(rotation: Mat3) -> tuple[Vec3, float]:
    """Axis and angle of a rotation matrix by the rules in the module docstring.

    Returns:
        (unit axis, angle in radians in [0, pi]).
    """
    r = np.asarray(rotation, dtype=np.float64)
    theta = float(np.arccos(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)))
    if theta < _ZERO_ANGLE_RAD:
        return np.array([0.0, 0.0, 1.0]), 0.0
    sin_theta = float(np.sin(theta))
    if sin_theta < _NEAR_PI_SIN:
        _, vecs = np.linalg.eigh((r + np.eye(3)) / 2.0)
        axis = vecs[:, -1]
        return axis / np.linalg.norm(axis), theta
    axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]) / (2.0 * sin_theta)
    return axis, theta


def axis_distance(n1: Vec3, n2: Vec3) -> float:
    """Angle between two rotation axes with n and -n identical, radians in [0, pi/2]."""
    return float(np.arccos(np.clip(abs(float(np.dot(n1, n2))), 0.0, 1.0)))


def _relative_motions(poses: Sequence[Pose]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Axes, angles and origin distances of every pair i < j (the rules of `axis_angle`)."""
    rotations = np.array([p.rotation for p in poses])
    origins = np.array([p.translation for p in poses])
    i, j = np.triu_indices(len(poses), k=1)
    rel = np.einsum("pab,pcb->pac", rotations[j], rotations[i])  # R_j R_i^T
    trace = np.einsum("paa->p", rel)
    theta = np.arccos(np.clip((trace - 1.0) / 2.0, -1.0, 1.0))
    sin_theta = np.sin(theta)
    axes = np.tile(np.array([0.0, 0.0, 1.0]), (len(theta), 1))
    regular = (theta >= _ZERO_ANGLE_RAD) & (sin_theta >= _NEAR_PI_SIN)
    vee = np.stack(
        [rel[:, 2, 1] - rel[:, 1, 2], rel[:, 0, 2] - rel[:, 2, 0], rel[:, 1, 0] - rel[:, 0, 1]],
        axis=1,
    )
    axes[regular] = vee[regular] / (2.0 * sin_theta[regular, None])
    for k in np.flatnonzero((theta >= _ZERO_ANGLE_RAD) & (sin_theta < _NEAR_PI_SIN)):
        axes[k], _ = axis_angle(rel[k])  # half turns: the eigenvector rule, rare
    theta[theta < _ZERO_ANGLE_RAD] = 0.0
    dists = np.linalg.norm(origins[j] - origins[i], axis=1)
    return axes, theta, dists


def _axis_pair_stats(
    axes: np.ndarray, sigma: float
) -> tuple[float, float, float, np.ndarray, int | None]:
    """Mean/min/max axis distance over pairs and the kernel density of each (sampled) axis.

    Works in row blocks so that thousands of axes do not need an (M, M) matrix at once. With
    more than `EXACT_AXES_MAX` axes, a fixed sample of that many stands for all of them (the
    densities scaled by M / sample); the last value is the sample size, or None when exact.
    """
    m = len(axes)
    sample_size: int | None = None
    if m > EXACT_AXES_MAX:
        pick = np.sort(np.random.default_rng(0).choice(m, size=EXACT_AXES_MAX, replace=False))
        axes, sample_size = axes[pick], EXACT_AXES_MAX
    k = len(axes)
    densities = np.zeros(k)
    total, low, high = 0.0, np.inf, -np.inf
    for start in range(0, k, _BLOCK_ROWS):
        block = np.arccos(np.clip(np.abs(axes[start : start + _BLOCK_ROWS] @ axes.T), 0.0, 1.0))
        densities[start : start + len(block)] = np.exp(-(block**2) / (2.0 * sigma * sigma)).sum(
            axis=1
        )
        rows, cols = np.nonzero(np.arange(k)[None, :] > (start + np.arange(len(block)))[:, None])
        upper = block[rows, cols]
        if upper.size:
            total += float(upper.sum())
            low, high = min(low, float(upper.min())), max(high, float(upper.max()))
    if sample_size is not None:
        densities *= m / sample_size
    n_pairs = k * (k - 1) // 2
    return total / n_pairs, low, high, densities, sample_size


def compute_pose_diversity(
    poses: Sequence[Pose],
    *,
    density_bandwidth_rad: float = DEFAULT_DENSITY_BANDWIDTH_RAD,
) -> DiversityReport:
    """Diagnose whether a pose set is well-conditioned for hand-eye calibration.

    Args:
        poses: Usually `base_T_flange`; any consistent frame works (only relative motions are
            used; the reported axis direction is in that frame).
        density_bandwidth_rad: Sigma of the axis-density kernel, radians.

    Returns:
        The report. With fewer than 3 poses only counts, warnings and feedback are set; with
        fewer than 2 non-trivial relative rotations the axis analysis fields stay None.

    Raises:
        InvalidInputError: If an element is not a `Pose` or the bandwidth is not positive.
    """
    if not np.isfinite(density_bandwidth_rad) or density_bandwidth_rad <= 0:
        msg = f"density_bandwidth_rad: expected a positive number, got {density_bandwidth_rad}"
        raise InvalidInputError(msg)
    for index, pose in enumerate(poses):
        if not isinstance(pose, Pose):
            msg = f"poses[{index}]: expected a Pose, got {type(pose).__name__}"
            raise InvalidInputError(msg)
    n = len(poses)
    if n < 3:
        return DiversityReport(
            n_poses=n,
            n_pairs=0,
            warnings=(f"need at least 3 poses for diagnostics, got {n}",),
            feedback=FEEDBACK_TOO_FEW,
        )
    axes, angles, dists = _relative_motions(poses)
    mean_angle = float(np.mean(angles))
    base = DiversityReport(
        n_poses=n,
        n_pairs=len(angles),
        mean_rotation_angle_rad=mean_angle,
        min_rotation_angle_rad=float(np.min(angles)),
        max_rotation_angle_rad=float(np.max(angles)),
        mean_pair_translation_m=float(np.mean(dists)),
        max_pair_translation_m=float(np.max(dists)),
    )
    keep = angles > MIN_ROTATION_RAD
    axes_nz, angles_nz = axes[keep], angles[keep]
    if len(axes_nz) < 2:
        return replace(
            base,
            warnings=("not enough non-trivial rotations to evaluate axis spread",),
            feedback=FEEDBACK_NEAR_ZERO,
        )
    c_t, direction = _translation_conditioning(axes_nz, angles_nz)

    pair_mean, pair_min, pair_max, densities, sample_size = _axis_pair_stats(
        axes_nz, density_bandwidth_rad
    )
    mean_density = float(np.mean(densities))
    max_density = float(np.max(densities))
    ratio = max_density / mean_density if mean_density > 0 else float("inf")

    warnings, feedback = _advice(mean_angle, c_t, direction, ratio)
    return replace(
        base,
        translation_condition_number=c_t,
        clustered_axis_direction=direction,
        mean_axis_pair_angle_rad=pair_mean,
        min_axis_pair_angle_rad=pair_min,
        max_axis_pair_angle_rad=pair_max,
        mean_axis_density=mean_density,
        max_axis_density=max_density,
        axis_density_ratio=ratio,
        axis_sample_size=sample_size,
        warnings=tuple(warnings),
        feedback=" ".join(feedback),
    )


def _translation_conditioning(axes: np.ndarray, angles: np.ndarray) -> tuple[float, Vec3]:
    """The translation condition number `c_t` and the clustered axis direction (read-only).

    Over the non-trivial pairs' axes and angles; see the module's conventions.
    """
    weights = 2.0 * (1.0 - np.cos(angles))
    h = float(weights.sum()) * np.eye(3) - np.einsum("k,ki,kj->ij", weights, axes, axes)
    eigvals, eigvecs = np.linalg.eigh(h)
    mu_min, mu_max = float(eigvals[0]), float(eigvals[-1])
    c_t = mu_max / mu_min if mu_min > _MU_MIN_FLOOR else float("inf")
    direction = eigvecs[:, 0].copy()
    if direction[int(np.argmax(np.abs(direction)))] < 0:
        direction = -direction
    direction.setflags(write=False)
    return c_t, direction


def _advice(
    mean_angle: float, c_t: float, direction: Vec3, ratio: float
) -> tuple[list[str], list[str]]:
    """The warnings and the feedback sentences for a set with an axis analysis."""
    warnings: list[str] = []
    feedback: list[str] = []
    if mean_angle < TSAI_MIN_MEAN_ANGLE_RAD:
        warnings.append(
            f"mean inter-pose rotation is {np.degrees(mean_angle):.1f}° "
            f"— Tsai's Golden Rule 2 wants ≥ {np.degrees(TSAI_MIN_MEAN_ANGLE_RAD):.0f}°"
        )
        feedback.append(FEEDBACK_RULE_2)
    if c_t > CT_WARN_THRESHOLD:
        warnings.append(
            f"translation condition number is {c_t:.1f} "
            f"(poorly conditioned, > {CT_WARN_THRESHOLD:.0f})"
        )
        cx, cy, cz = direction
        feedback.append(
            f"Rotation axes are clustered along [{cx:+.2f}, {cy:+.2f}, {cz:+.2f}] in the input "
            f"frame. Add motions whose rotation axis is perpendicular to this."
        )
    elif ratio > DENSITY_RATIO_WARN_THRESHOLD:
        warnings.append(
            f"max axis density is {ratio:.1f}× the mean — some rotation axes over-represented"
        )
        feedback.append(FEEDBACK_DENSITY)
    if not feedback:
        feedback.append(FEEDBACK_OK)
    return warnings, feedback


__all__ = [
    "CT_WARN_THRESHOLD",
    "DEFAULT_DENSITY_BANDWIDTH_RAD",
    "DENSITY_RATIO_WARN_THRESHOLD",
    "EXACT_AXES_MAX",
    "MIN_ROTATION_RAD",
    "TSAI_MIN_MEAN_ANGLE_RAD",
    "DiversityReport",
    "axis_angle",
    "axis_distance",
    "compute_pose_diversity",
]
