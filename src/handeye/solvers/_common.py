"""Shared pieces of the closed-form solvers: the chain, input checks, motion diagnostics.

Conventions:
    Both setups reduce to one chain, `Y = G_i @ X @ C_i` with `C_i = camera_T_target[i]`:

    - eye-in-hand: `G_i = base_T_flange[i]`, `X = flange_T_camera`, `Y = base_T_target`;
    - eye-to-hand: `G_i = inv(base_T_flange[i]) = flange_T_base[i]`, `X = base_T_camera`,
      `Y = flange_T_target`.

    Relative motions are `A_ij = inv(G_i) @ G_j` (robot) and `B_ij = C_i @ inv(C_j)` (camera),
    with `A_ij @ X == X @ B_ij`. For eye-in-hand `A_ij = flange_i_T_flange_j` (flange frame);
    for eye-to-hand `A_ij = base_T_flange_i @ flange_j_T_base` (base frame).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from handeye._types import Mat3, Vec3
from handeye.errors import DegenerateMotionError, InvalidInputError, SolverError
from handeye.geometry import Pose, chordal_mean
from handeye.setup import Setup
from handeye.solvers.results import HandEyeResult, Method, make_result

logger = logging.getLogger(__name__)

MIN_FRAMES = 3
"""Fewest frames (robot pose + target pose) a closed-form solve accepts."""

MIN_ROTATION_ANGLE_RAD = float(np.deg2rad(2.0))
"""Largest relative robot rotation below which the motions count as pure translations."""

MIN_AXIS_SPREAD_RAD = float(np.deg2rad(2.0))
"""Effective spread of the relative rotation axes below which they count as one axis."""

TRIVIAL_ROTATION_RAD = float(np.deg2rad(0.5))
"""Relative rotations at or below this angle carry no axis information."""

CT_WARN_THRESHOLD = 100.0
"""Translation condition number above which a solve carries a conditioning warning."""


def chain_poses(setup: Setup, base_T_flange: Sequence[Pose]) -> tuple[Pose, ...]:
    """Return the chain's `G_i` for a setup (module docstring).

    Args:
        setup: Eye-in-hand or eye-to-hand.
        base_T_flange: Measured flange poses, one per frame.

    Returns:
        `base_T_flange` (eye-in-hand) or its inverses `flange_T_base` (eye-to-hand).
    """
    if setup is Setup.EYE_IN_HAND:
        return tuple(base_T_flange)
    return tuple(p.inverse() for p in base_T_flange)


def target_poses(
    setup: Setup, base_T_flange: Sequence[Pose], camera_T_target: Sequence[Pose], mount: Pose
) -> tuple[Pose, ...]:
    """Per-frame estimates of the fixed target pose, `Y_i = G_i @ X @ C_i`.

    Args:
        setup: Eye-in-hand (`Y = base_T_target`) or eye-to-hand (`Y = flange_T_target`).
        base_T_flange: Flange poses, one per frame.
        camera_T_target: Target poses in the camera, one per frame.
        mount: `flange_T_camera` (eye-in-hand) or `base_T_camera` (eye-to-hand).

    Returns:
        One pose per frame.
    """
    chain = chain_poses(setup, base_T_flange)
    return tuple(g @ mount @ c for g, c in zip(chain, camera_T_target, strict=True))


def validate_frames(
    base_T_flange: Sequence[Pose], camera_T_target: Sequence[Pose], *, min_frames: int = 1
) -> None:
    """Check that both sequences hold poses, have equal lengths and at least `min_frames`.

    Raises:
        InvalidInputError: If the lengths differ or an element is not a `Pose`.
        DegenerateMotionError: If there are fewer than `min_frames` frames.
    """
    if len(base_T_flange) != len(camera_T_target):
        msg = (
            f"base_T_flange and camera_T_target: expected equal lengths, got "
            f"{len(base_T_flange)} and {len(camera_T_target)}"
        )
        raise InvalidInputError(msg)
    for name, seq in (("base_T_flange", base_T_flange), ("camera_T_target", camera_T_target)):
        for index, pose in enumerate(seq):
            if not isinstance(pose, Pose):
                msg = f"{name}[{index}]: expected a Pose, got {type(pose).__name__}"
                raise InvalidInputError(msg)
    n = len(base_T_flange)
    if n < min_frames:
        n_pairs = n * (n - 1) // 2
        msg = (
            f"expected >= {min_frames} frames (robot pose + target pose) for a hand-eye solve, "
            f"got {n}; add poses rotated about two non-parallel axes"
        )
        raise DegenerateMotionError(msg, rotation_spread_rad=0.0, n_pairs=n_pairs)


def pose_from_rt(rotation: object, translation: object, *, what: str) -> Pose:
    """Build a pose from a solver's raw (R, t) output, refusing non-finite values.

    Raises:
        SolverError: If the output is not finite or not a rotation.
    """
    r = np.asarray(rotation, dtype=np.float64)
    t = np.asarray(translation, dtype=np.float64).reshape(-1)
    if (
        r.shape != (3, 3)
        or t.shape != (3,)
        or not (np.all(np.isfinite(r)) and np.all(np.isfinite(t)))
    ):
        msg = f"{what}: expected a finite rotation and translation, got NaN, inf or a bad shape"
        raise SolverError(msg)
    try:
        return Pose(r, t)
    except InvalidInputError as err:
        msg = f"{what}: solver returned an invalid rotation ({err})"
        raise SolverError(msg) from None


def mean_pose(poses: Sequence[Pose]) -> Pose:
    """Chordal-mean rotation and arithmetic-mean translation of poses."""
    rotation = chordal_mean([p.rotation for p in poses])
    return Pose(rotation, np.mean([p.translation for p in poses], axis=0))


def consensus_pose(poses: Sequence[Pose]) -> Pose:
    """Robust-ish consensus: per-axis median translation and chordal-mean rotation."""
    rotation = chordal_mean([p.rotation for p in poses])
    return Pose(rotation, np.median([p.translation for p in poses], axis=0))


def medoid_rotation(rotations: Sequence[Mat3]) -> Mat3:
    """The input rotation with the smallest summed geodesic distance to all others."""
    poses = [Pose(r, np.zeros(3)) for r in rotations]
    costs = [sum(p.rotation_angle_to(q) for q in poses) for p in poses]
    return np.asarray(rotations[int(np.argmin(costs))], dtype=np.float64)


def relative_axis_angles(rotations: Sequence[Mat3]) -> tuple[np.ndarray, np.ndarray]:
    """Axes and angles of all relative rotations `R_i^T R_j`, i < j.

    Returns:
        (axes (P, 3) unit vectors, angles (P,) radians in [0, pi]); axis (0, 0, 1) for a zero
        rotation.
    """
    from scipy.spatial.transform import Rotation

    stack = np.asarray(rotations, dtype=np.float64).reshape(-1, 3, 3)
    first, second = np.triu_indices(len(stack), k=1)
    if len(first) == 0:
        return np.zeros((0, 3)), np.zeros(0)
    relative = np.einsum("pji,pjk->pik", stack[first], stack[second])
    rotvecs = np.asarray(Rotation.from_matrix(relative).as_rotvec(), dtype=np.float64)
    angles = np.linalg.norm(rotvecs, axis=1)
    axes = np.tile(np.array([0.0, 0.0, 1.0]), (len(angles), 1))
    moving = angles > 1e-12
    axes[moving] = rotvecs[moving] / angles[moving, None]
    return axes, angles


@dataclass(frozen=True, slots=True, kw_only=True)
class MotionStats:
    """Conditioning of the relative robot motions `A_ij` (all pairs i < j).

    Attributes:
        n_pairs: Number of relative motions.
        max_angle_rad: Largest relative rotation angle.
        axis_spread_rad: Effective spread of the rotation axes, `atan(sqrt(l2 / l1))` of the
            eigenvalues `l1 >= l2 >= l3` of `sum w n n^T` with `w = 2 (1 - cos theta)`; 0 when
            all axes are parallel.
        principal_axis: Dominant rotation axis (unit), in the frame of `A_ij` (module docstring).
        translation_condition_number: `mu_max / mu_min` of `H = sum w (I - n n^T)`; inf when
            `mu_min <= 1e-12`.
    """

    n_pairs: int
    max_angle_rad: float
    axis_spread_rad: float
    principal_axis: Vec3
    translation_condition_number: float


def motion_stats(chain: Sequence[Pose]) -> MotionStats:
    """Measure how well the relative motions of the chain's `G_i` constrain a solve."""
    axes, angles = relative_axis_angles([g.rotation for g in chain])
    n_pairs = len(angles)
    keep = angles > TRIVIAL_ROTATION_RAD
    weights = 2.0 * (1.0 - np.cos(angles[keep]))
    scatter = np.einsum("k,ki,kj->ij", weights, axes[keep], axes[keep])
    eigvals, eigvecs = np.linalg.eigh(scatter)
    l1, l2 = float(eigvals[2]), float(max(eigvals[1], 0.0))
    spread = float(np.arctan(np.sqrt(l2 / l1))) if l1 > 1e-15 else 0.0
    h_eig = np.linalg.eigvalsh(float(weights.sum()) * np.eye(3) - scatter)
    mu_min, mu_max = float(h_eig[0]), float(h_eig[-1])
    c_t = mu_max / mu_min if mu_min > 1e-12 else float("inf")
    principal = eigvecs[:, 2].copy()
    if principal[int(np.argmax(np.abs(principal)))] < 0:
        principal = -principal
    return MotionStats(
        n_pairs=n_pairs,
        max_angle_rad=float(angles.max()) if n_pairs else 0.0,
        axis_spread_rad=spread,
        principal_axis=principal,
        translation_condition_number=c_t,
    )


def check_motion(setup: Setup, chain: Sequence[Pose]) -> MotionStats:
    """Refuse motion sets that cannot determine a calibration.

    Args:
        setup: Names the frame of the reported axis (flange for eye-in-hand, base otherwise).
        chain: The `G_i` of the chain (at least MIN_FRAMES).

    Returns:
        The motion statistics (for conditioning warnings).

    Raises:
        DegenerateMotionError: Near-zero rotation (pure translations) or all relative rotations
            about one axis; `rotation_spread_rad` carries the failing measure (largest relative
            angle, or effective axis spread) and `n_pairs` the number of relative motions.
    """
    stats = motion_stats(chain)
    frame = "flange" if setup is Setup.EYE_IN_HAND else "base"
    if stats.max_angle_rad < MIN_ROTATION_ANGLE_RAD:
        msg = (
            f"expected relative robot rotations >= {MIN_ROTATION_ANGLE_RAD:.3f} rad, got at most "
            f"{stats.max_angle_rad:.3g} rad over {stats.n_pairs} pairs (near-pure translations); "
            f"add poses rotated about two non-parallel axes"
        )
        raise DegenerateMotionError(
            msg, rotation_spread_rad=stats.max_angle_rad, n_pairs=stats.n_pairs
        )
    if stats.axis_spread_rad < MIN_AXIS_SPREAD_RAD:
        ax = ", ".join(f"{v:+.2f}" for v in stats.principal_axis)
        msg = (
            f"expected relative rotation axes spread >= {MIN_AXIS_SPREAD_RAD:.3f} rad, got "
            f"{stats.axis_spread_rad:.3g} rad over {stats.n_pairs} pairs (all rotations about one "
            f"axis, [{ax}] in the {frame} frame); add poses rotated about an axis perpendicular "
            f"to [{ax}]"
        )
        raise DegenerateMotionError(
            msg, rotation_spread_rad=stats.axis_spread_rad, n_pairs=stats.n_pairs
        )
    return stats


def conditioning_warnings(stats: MotionStats) -> tuple[str, ...]:
    """Warnings for a motion set that is solvable but poorly conditioned."""
    if stats.translation_condition_number > CT_WARN_THRESHOLD:
        ax = ", ".join(f"{v:+.2f}" for v in stats.principal_axis)
        return (
            f"translation condition number is {stats.translation_condition_number:.1f} "
            f"(> {CT_WARN_THRESHOLD:.0f}): rotation axes cluster along [{ax}]; the mount "
            f"translation along it is weakly determined",
        )
    return ()


def solved_result(
    setup: Setup,
    *,
    method: Method,
    mount: Pose,
    target_pose: Pose,
    n_frames: int,
    stats: MotionStats,
) -> HandEyeResult:
    """Wrap a closed-form solution in its result, with the motion set's conditioning warnings."""
    warnings = conditioning_warnings(stats)
    for w in warnings:
        logger.warning("%s: %s", method.value, w)
    logger.info("solved %s (%s) on %d frames", method.value, setup.value, n_frames)
    return make_result(
        setup,
        mount=mount,
        target_pose=target_pose,
        method=method,
        n_frames=n_frames,
        warnings=warnings,
    )


__all__ = [
    "CT_WARN_THRESHOLD",
    "MIN_AXIS_SPREAD_RAD",
    "MIN_FRAMES",
    "MIN_ROTATION_ANGLE_RAD",
    "TRIVIAL_ROTATION_RAD",
    "MotionStats",
    "chain_poses",
    "check_motion",
    "conditioning_warnings",
    "consensus_pose",
    "mean_pose",
    "medoid_rotation",
    "motion_stats",
    "pose_from_rt",
    "relative_axis_angles",
    "solved_result",
    "target_poses",
    "validate_frames",
]
