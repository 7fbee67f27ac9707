"""JSON-able dicts of quality reports, in the Viam OpenCV module's keys and units.

Conventions:
    Degrees and millimetres, as the keys say (`*_deg`, `*_mm`). Keys the reference
    implementation leaves out when its analysis stops early (fewer than 3 poses, or fewer than
    2 non-trivial rotations) are left out here too. A translation condition number of infinity
    (singular) is written as None (JSON `null`): strict JSON has no infinity. Residual
    `pose_index` values are 1-based.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from handeye.quality.diversity import DiversityReport
from handeye.quality.residuals import PoseResiduals
from handeye.units import deg_from_rad, mm_from_m


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _float_list(values: Any) -> list[float]:
    return [float(v) for v in values]


def diversity_to_dict(report: DiversityReport) -> dict[str, Any]:
    """Convert a diversity report to the reference module's dict (degrees, millimetres).

    Returns:
        Keys `n_poses, n_pairs, mean_rotation_angle_deg, min_rotation_angle_deg,
        max_rotation_angle_deg, mean_pair_translation_mm, max_pair_translation_mm,
        translation_condition_number, clustered_axis_direction, mean_axis_pair_angle_deg,
        min_axis_pair_angle_deg, max_axis_pair_angle_deg, mean_axis_density,
        max_axis_density, axis_density_ratio, warnings, feedback`, minus those absent after an
        early return; infinity as None. `axis_sample_size` (not in the reference module) is
        added when the axis statistics were estimated from a sample.
    """
    out: dict[str, Any] = {"n_poses": report.n_poses, "n_pairs": report.n_pairs}
    # Key, SI value (None: absent after an early return), conversion; in the reference's order.
    fields: tuple[tuple[str, Any, Callable[[Any], Any]], ...] = (
        ("mean_rotation_angle_deg", report.mean_rotation_angle_rad, deg_from_rad),
        ("min_rotation_angle_deg", report.min_rotation_angle_rad, deg_from_rad),
        ("max_rotation_angle_deg", report.max_rotation_angle_rad, deg_from_rad),
        ("mean_pair_translation_mm", report.mean_pair_translation_m, mm_from_m),
        ("max_pair_translation_mm", report.max_pair_translation_m, mm_from_m),
        ("translation_condition_number", report.translation_condition_number, _finite_or_none),
        ("clustered_axis_direction", report.clustered_axis_direction, _float_list),
        ("mean_axis_pair_angle_deg", report.mean_axis_pair_angle_rad, deg_from_rad),
        ("min_axis_pair_angle_deg", report.min_axis_pair_angle_rad, deg_from_rad),
        ("max_axis_pair_angle_deg", report.max_axis_pair_angle_rad, deg_from_rad),
        ("mean_axis_density", report.mean_axis_density, _finite_or_none),
        ("max_axis_density", report.max_axis_density, _finite_or_none),
        ("axis_density_ratio", report.axis_density_ratio, _finite_or_none),
        ("axis_sample_size", report.axis_sample_size, int),
    )
    out.update({key: convert(value) for key, value, convert in fields if value is not None})
    out["warnings"] = list(report.warnings)
    out["feedback"] = report.feedback
    return out


def residuals_to_dict(residuals: PoseResiduals) -> dict[str, Any]:
    """Convert target-pose residuals to the reference module's `residuals` block.

    Returns:
        `{"summary": {translation_mean_mm, translation_max_mm, rotation_mean_deg,
        rotation_max_deg}, "per_pose": [{"pose_index" (1-based), "translation_residual_mm",
        "rotation_residual_deg"}, ...]}`.
    """
    s = residuals.summary
    return {
        "summary": {
            "translation_mean_mm": mm_from_m(s.translation_mean_m),
            "translation_max_mm": mm_from_m(s.translation_max_m),
            "rotation_mean_deg": deg_from_rad(s.rotation_mean_rad),
            "rotation_max_deg": deg_from_rad(s.rotation_max_rad),
        },
        "per_pose": [
            {
                "pose_index": index + 1,
                "translation_residual_mm": mm_from_m(float(t)),
                "rotation_residual_deg": deg_from_rad(float(r)),
            }
            for index, (t, r) in enumerate(
                zip(residuals.translation_m, residuals.rotation_rad, strict=True)
            )
        ],
    }


__all__ = ["diversity_to_dict", "residuals_to_dict"]
