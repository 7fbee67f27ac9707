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
from typing import Any

from handeye.quality.diversity import DiversityReport
from handeye.quality.residuals import PoseResiduals
from handeye.units import deg_from_rad, mm_from_m


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def diversity_to_dict(report: DiversityReport) -> dict[str, Any]:
    """Convert a diversity report to the reference module's dict (degrees, millimetres).

    Returns:
        Keys `n_poses, n_pairs, mean_rotation_angle_deg, min_rotation_angle_deg,
        max_rotation_angle_deg, mean_pair_translation_mm, max_pair_translation_mm,
        translation_condition_number, clustered_axis_direction, mean_axis_pair_angle_deg,
        min_axis_pair_angle_deg, max_axis_pair_angle_deg, mean_axis_density,
        max_axis_density, axis_density_ratio, warnings, feedback`, minus those absent after an
        early return; infinity as None.
    """
    out: dict[str, Any] = {"n_poses": report.n_poses, "n_pairs": report.n_pairs}
    angles = (
        ("mean_rotation_angle_deg", report.mean_rotation_angle_rad),
        ("min_rotation_angle_deg", report.min_rotation_angle_rad),
        ("max_rotation_angle_deg", report.max_rotation_angle_rad),
    )
    for key, rad in angles:
        if rad is not None:
            out[key] = deg_from_rad(rad)
    for key, metres in (
        ("mean_pair_translation_mm", report.mean_pair_translation_m),
        ("max_pair_translation_mm", report.max_pair_translation_m),
    ):
        if metres is not None:
            out[key] = mm_from_m(metres)
    if report.translation_condition_number is not None:
        out["translation_condition_number"] = _finite_or_none(report.translation_condition_number)
    if report.clustered_axis_direction is not None:
        out["clustered_axis_direction"] = [float(v) for v in report.clustered_axis_direction]
    for key, rad in (
        ("mean_axis_pair_angle_deg", report.mean_axis_pair_angle_rad),
        ("min_axis_pair_angle_deg", report.min_axis_pair_angle_rad),
        ("max_axis_pair_angle_deg", report.max_axis_pair_angle_rad),
    ):
        if rad is not None:
            out[key] = deg_from_rad(rad)
    for key, value in (
        ("mean_axis_density", report.mean_axis_density),
        ("max_axis_density", report.max_axis_density),
        ("axis_density_ratio", report.axis_density_ratio),
    ):
        if value is not None:
            out[key] = _finite_or_none(value)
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
