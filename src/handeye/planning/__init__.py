"""Pose planning: the look-at sampler, perturbation sets, next-best-pose selection, plans.

The next-best-pose names (and the plans built on them) are imported on first use: they load
the estimator (SciPy's optimize and stats), which the sampler's users - the Viam pose
generation, `handeye export` through the Viam frame conversions - do not need.
"""

from typing import TYPE_CHECKING

from handeye._lazy import lazy_attribute
from handeye.planning.perturbation import easy_handeye_poses, perturbation_poses
from handeye.planning.sampler import (
    PoseSamplingConfig,
    WorkspaceBounds,
    look_at_rotation,
    sample_from_config,
    sample_look_at_pose,
    sample_pose_set,
)
from handeye.planning.visibility import target_in_view

if TYPE_CHECKING:
    from handeye.planning.nbv import (
        DEFAULT_NOISE,
        NbvCriterion,
        NbvPlan,
        ViewGeometry,
        plan_next_best_poses,
        predicted_mount_covariance,
        view_information,
    )
    from handeye.planning.plans import LookAtPlanner, sampled_plan

_LAZY = {
    "DEFAULT_NOISE": "handeye.planning.nbv",
    "NbvCriterion": "handeye.planning.nbv",
    "NbvPlan": "handeye.planning.nbv",
    "ViewGeometry": "handeye.planning.nbv",
    "plan_next_best_poses": "handeye.planning.nbv",
    "predicted_mount_covariance": "handeye.planning.nbv",
    "view_information": "handeye.planning.nbv",
    "LookAtPlanner": "handeye.planning.plans",
    "sampled_plan": "handeye.planning.plans",
}


def __getattr__(name: str) -> object:
    """The next-best-pose names, imported on first use (module docstring)."""
    return lazy_attribute(__name__, _LAZY, name)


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
