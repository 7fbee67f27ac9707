"""The robot chain every solver shares, per-frame target poses, pose means and frame checks.

Conventions:
    Both setups reduce to one chain, `Y = G_i @ X @ C_i` with `C_i = camera_T_target[i]`:

    - eye-in-hand: `G_i = base_T_flange[i]`, `X = flange_T_camera`, `Y = base_T_target`;
    - eye-to-hand: `G_i = inv(base_T_flange[i]) = flange_T_base[i]`, `X = base_T_camera`,
      `Y = flange_T_target`.

    Relative motions are `A_ij = inv(G_i) @ G_j` (robot) and `B_ij = C_i @ inv(C_j)` (camera),
    with `A_ij @ X == X @ B_ij`. For eye-in-hand `A_ij = flange_i_T_flange_j` (flange frame);
    for eye-to-hand `A_ij = base_T_flange_i @ flange_j_T_base` (base frame).

    Pose means: `mean_pose` is the chordal-mean rotation with the arithmetic-mean translation,
    `consensus_pose` the chordal-mean rotation with the per-axis median translation,
    `median_pose` the medoid rotation with the per-axis median translation.
"""

from __future__ import annotations

from collections.abc import Sequence, Sized

import numpy as np

from handeye._types import FloatArray, Mat3
from handeye.choices import Setup
from handeye.errors import InvalidInputError, NotEnoughFramesError
from handeye.geometry import Pose, chordal_mean
from handeye.geometry.rotations import rotvecs_from_matrices

MIN_FRAMES = 3
"""Fewest frames (robot pose + target observation) any solver accepts."""

ZERO_ROTATION_RAD = 1e-12
"""Relative rotations at or below this angle get the placeholder axis (0, 0, 1)."""

START_MAX_FRAMES = 100
"""Most frames a closed-form *start* is computed on (evenly spread over the set).

OpenCV's hand-eye methods use every pair of frames: 0.5 s for the seven methods at 100 frames,
40 s at 1000. Where a closed form only starts a refinement (the PnP branch seed, the bundle's
and the hybrid's start) 100 frames are plenty; the refinement uses every frame. A closed form
that is the result (`--solver opencv`) uses every frame.
"""


def spread_indices(n: int, most: int = START_MAX_FRAMES) -> list[int]:
    """`min(n, most)` indices evenly spread over `0 .. n - 1` (all of them when n <= most)."""
    if n <= most:
        return list(range(n))
    return sorted({round(k * (n - 1) / (most - 1)) for k in range(most)})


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


def camera_T_target_from_chain(
    setup: Setup, mount: Pose, target_pose: Pose, base_T_flange: Pose
) -> Pose:
    """Predict one frame's target pose in the camera through the chain, `C = X^-1 G^-1 Y`.

    Args:
        setup: Eye-in-hand or eye-to-hand.
        mount: X (`flange_T_camera` or `base_T_camera`).
        target_pose: Y (`base_T_target` or `flange_T_target`).
        base_T_flange: The frame's measured flange pose.

    Returns:
        `camera_T_target`.
    """
    g_inv = base_T_flange.inverse() if setup is Setup.EYE_IN_HAND else base_T_flange
    return mount.inverse() @ g_inv @ target_pose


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


def median_pose(poses: Sequence[Pose]) -> Pose:
    """Medoid rotation and per-axis median translation (a robust centre of a few poses)."""
    return Pose(
        medoid_rotation([p.rotation for p in poses]),
        np.median([p.translation for p in poses], axis=0),
    )


def relative_axis_angles(rotations: Sequence[Mat3]) -> tuple[FloatArray, FloatArray]:
    """Axes and angles of all relative rotations `R_i^T R_j`, i < j.

    Returns:
        (axes (P, 3) unit vectors, angles (P,) radians in [0, pi]); axis (0, 0, 1) for a zero
        rotation.
    """
    stack = np.asarray(rotations, dtype=np.float64).reshape(-1, 3, 3)
    first, second = np.triu_indices(len(stack), k=1)
    if len(first) == 0:
        return np.zeros((0, 3)), np.zeros(0)
    relative = np.einsum("pji,pjk->pik", stack[first], stack[second])
    rotvecs = rotvecs_from_matrices(relative)
    angles = np.linalg.norm(rotvecs, axis=1)
    axes = np.tile(np.array([0.0, 0.0, 1.0]), (len(angles), 1))
    moving = angles > ZERO_ROTATION_RAD
    axes[moving] = rotvecs[moving] / angles[moving, None]
    return axes, angles


def require_frames(
    n_frames: int,
    *,
    what: str,
    context: str = "",
    hint: str = "",
    minimum: int = MIN_FRAMES,
    n_total: int | None = None,
    reasons: Sequence[str] = (),
) -> None:
    """Refuse fewer than `minimum` frames: the one "at least 3 frames" rule.

    The message reads `"<context>: expected >= <minimum> <what>, got <n>[ of <total>]
    [(<reasons>)][; <hint>]"`.

    Args:
        n_frames: Number of usable frames.
        what: What is counted, e.g. `"frames with corners"`.
        context: Who asks, e.g. `"refinement"`.
        hint: What to do about it.
        minimum: Fewest frames accepted (default `MIN_FRAMES`).
        n_total: Frames given, when some were lost.
        reasons: Why frames were lost (the last five are named).

    Raises:
        NotEnoughFramesError: If `n_frames < minimum` (a `DegenerateMotionError` and an
            `InvalidInputError`).
    """
    if n_frames >= minimum:
        return
    prefix = f"{context}: " if context else ""
    of = f" of {n_total}" if n_total is not None else ""
    named = f" ({'; '.join(reasons[-5:])})" if reasons else ""
    suffix = f"; {hint}" if hint else ""
    msg = f"{prefix}expected >= {minimum} {what}, got {n_frames}{of}{named}{suffix}"
    raise NotEnoughFramesError(
        msg, n_used=n_frames, n_total=n_frames if n_total is None else n_total
    )


def require_equal_lengths(base_T_flange: Sized, other: Sized, *, other_name: str) -> None:
    """Refuse per-frame sequences of different lengths.

    Raises:
        InvalidInputError: If `len(base_T_flange) != len(other)`.
    """
    if len(base_T_flange) != len(other):
        msg = (
            f"base_T_flange and {other_name}: expected equal lengths, got {len(base_T_flange)} "
            f"and {len(other)}"
        )
        raise InvalidInputError(msg)


def require_poses(poses: Sequence[object], *, name: str) -> None:
    """Refuse an element of `poses` that is not a `Pose`.

    Raises:
        InvalidInputError: `{name}[{index}]: expected a Pose, got {type name}`.
    """
    for index, pose in enumerate(poses):
        if not isinstance(pose, Pose):
            msg = f"{name}[{index}]: expected a Pose, got {type(pose).__name__}"
            raise InvalidInputError(msg)


def validate_frames(
    base_T_flange: Sequence[Pose], camera_T_target: Sequence[Pose], *, min_frames: int = MIN_FRAMES
) -> None:
    """Check that both sequences hold poses, have equal lengths and at least `min_frames`.

    Raises:
        InvalidInputError: If the lengths differ or an element is not a `Pose`.
        DegenerateMotionError: If there are fewer than `min_frames` frames.
    """
    require_equal_lengths(base_T_flange, camera_T_target, other_name="camera_T_target")
    require_poses(base_T_flange, name="base_T_flange")
    require_poses(camera_T_target, name="camera_T_target")
    require_frames(
        len(base_T_flange),
        what="frames (robot pose + target pose) for a hand-eye solve",
        hint="add poses rotated about two non-parallel axes",
        minimum=min_frames,
    )


__all__ = [
    "MIN_FRAMES",
    "START_MAX_FRAMES",
    "camera_T_target_from_chain",
    "chain_poses",
    "consensus_pose",
    "mean_pose",
    "median_pose",
    "medoid_rotation",
    "relative_axis_angles",
    "require_equal_lengths",
    "require_frames",
    "require_poses",
    "spread_indices",
    "target_poses",
    "validate_frames",
]
