"""Hand-eye solvers: PnP with planar ambiguity, OpenCV's closed-form methods, SHAH/LI.

Refinement (bundle adjustment), robust estimation and noise models live in sibling modules
and are re-exported here as they land.
"""

from handeye.solvers._common import chain_poses, target_poses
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
    resolve_pnp,
    resolve_symmetric_flips,
)
from handeye.solvers.results import (
    EyeInHandResult,
    EyeToHandResult,
    HandEyeResult,
    Method,
    MethodFamily,
)
from handeye.solvers.robot_world import solve_robot_world

__all__ = [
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
    "PnPCandidates",
    "PnPResolution",
    "chain_poses",
    "pnp_candidates",
    "resolve_pnp",
    "resolve_symmetric_flips",
    "solve_all",
    "solve_classic",
    "solve_robot_world",
    "target_poses",
]
