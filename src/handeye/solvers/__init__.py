"""Hand-eye solvers.

PnP with planar ambiguity (`pnp`), OpenCV's closed-form methods (`classic`) and SHAH/LI
(`robot_world`), the reference module's reprojection refinement (`refine`, `hybrid`) and the bundle
adjustment (the subpackage `bundle`). All share the robot chain, the pose means and the
"at least `MIN_FRAMES` frames" rule of `chain`.
"""

from handeye.choices import Method, MethodFamily
from handeye.solvers.bundle import (
    BundleOptions,
    BundleResult,
    NoiseLevels,
    RobotModel,
    solve_bundle,
)
from handeye.solvers.chain import MIN_FRAMES, chain_poses, target_poses
from handeye.solvers.classic import (
    MethodComparison,
    MethodOutcome,
    solve_all,
    solve_classic,
)
from handeye.solvers.pnp import (
    FlippableTarget,
    FlipResolution,
    FrameRejection,
    PnPCandidates,
    PnPResolution,
    pnp_candidates,
    pnp_pose,
    resolve_pnp,
    resolve_symmetric_flips,
)
from handeye.solvers.refine import RefinementResult, refine_reprojection
from handeye.solvers.results import EyeInHandResult, EyeToHandResult, HandEyeResult
from handeye.solvers.robot_world import solve_robot_world

__all__ = [
    "MIN_FRAMES",
    "BundleOptions",
    "BundleResult",
    "EyeInHandResult",
    "EyeToHandResult",
    "FlipResolution",
    "FlippableTarget",
    "FrameRejection",
    "HandEyeResult",
    "Method",
    "MethodComparison",
    "MethodFamily",
    "MethodOutcome",
    "NoiseLevels",
    "PnPCandidates",
    "PnPResolution",
    "RefinementResult",
    "RobotModel",
    "chain_poses",
    "pnp_candidates",
    "pnp_pose",
    "refine_reprojection",
    "resolve_pnp",
    "resolve_symmetric_flips",
    "solve_all",
    "solve_bundle",
    "solve_classic",
    "solve_robot_world",
    "target_poses",
]
