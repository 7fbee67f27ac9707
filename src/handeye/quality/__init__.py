"""Quality of a calibration and of its data.

Residuals, pose diversity, method agreement, predicted covariance (Fisher information) and
K-fold cross-validation.
"""

from handeye.quality.comparison import MethodAgreement, MethodDeviation, compare_methods
from handeye.quality.covariance import MountCovariance, fisher_information, predicted_covariance
from handeye.quality.crossval import CrossValidation, SolverScore, cross_validate, fold_assignment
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
    "CrossValidation",
    "DiversityReport",
    "MethodAgreement",
    "MethodDeviation",
    "MountCovariance",
    "PoseResiduals",
    "ResidualSummary",
    "RotationVariety",
    "SolverScore",
    "TargetConsistency",
    "analyze_rotation_variety",
    "compare_methods",
    "compute_pose_diversity",
    "cross_validate",
    "fisher_information",
    "fold_assignment",
    "predicted_covariance",
    "result_residuals",
    "target_consistency",
    "target_residuals",
]
