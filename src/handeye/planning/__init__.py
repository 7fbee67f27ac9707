"""Pose planning: the look-at sampler, perturbation sets, next-best-pose selection, plans."""

from handeye.planning.nbv import (
    DEFAULT_NOISE,
    NbvCriterion,
    NbvPlan,
    ViewGeometry,
    plan_next_best_poses,
    predicted_mount_covariance,
    view_information,
)
from handeye.planning.perturbation import easy_handeye_poses, perturbation_poses
from handeye.planning.plans import LookAtPlanner, sampled_plan
from handeye.planning.sampler import (
    PoseSamplingConfig,
    WorkspaceBounds,
    look_at_rotation,
    sample_from_config,
    sample_look_at_pose,
    sample_pose_set,
)
from handeye.planning.visibility import target_in_view

__all__ = [
    "DEFAULT_NOISE",
    "LookAtPlanner",
    "NbvCriterion",
    "NbvPlan",
    "PoseSamplingConfig",
    "ViewGeometry",
    "WorkspaceBounds",
    "easy_handeye_poses",
    "look_at_rotation",
    "perturbation_poses",
    "plan_next_best_poses",
    "predicted_mount_covariance",
    "sample_from_config",
    "sample_look_at_pose",
    "sample_pose_set",
    "sampled_plan",
    "target_in_view",
    "view_information",
]
