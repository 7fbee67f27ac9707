"""Quality of a calibration and of its data: residuals, pose diversity, method agreement.

Covariance, cross-validation and the estimator's diagnostics are re-exported here as they land.
"""

from handeye.quality.comparison import MethodAgreement, MethodDeviation, compare_methods
from handeye.quality.diversity import DiversityReport, compute_pose_diversity
from handeye.quality.residuals import (
    CalibrationLike,
    PoseResiduals,
    ResidualSummary,
    result_residuals,
    target_residuals,
)
from handeye.quality.variety import (
    RotationVariety,
    TargetConsistency,
    analyze_rotation_variety,
    target_consistency,
)

__all__ = [
    "CalibrationLike",
    "DiversityReport",
    "MethodAgreement",
    "MethodDeviation",
    "PoseResiduals",
    "ResidualSummary",
    "RotationVariety",
    "TargetConsistency",
    "analyze_rotation_variety",
    "compare_methods",
    "compute_pose_diversity",
    "result_residuals",
    "target_consistency",
    "target_residuals",
]
