"""Quality of a calibration and of its data.

Residuals, pose diversity, method agreement, predicted covariance (Fisher information) and
the rest of what a user needs to trust a result (`handeye.validation.crossval` cross-validates through
the calibration path).
"""

from handeye.quality.comparison import (
    MethodAgreement,
    MethodDeviation,
    method_agreement,
    skipped_agreement,
)
from handeye.quality.covariance import MountCovariance, fisher_information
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
    "MountCovariance",
    "PoseResiduals",
    "ResidualSummary",
    "RotationVariety",
    "TargetConsistency",
    "analyze_rotation_variety",
    "compute_pose_diversity",
    "fisher_information",
    "method_agreement",
    "result_residuals",
    "skipped_agreement",
    "target_consistency",
    "target_residuals",
]
