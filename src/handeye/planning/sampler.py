"""The look-at pose sampler of the viam-labs/opencv module, in SI units.

Positions are uniform in an axis-aligned workspace box; the flange's +z axis looks at a
fixed point; a random roll about that axis breaks the clustering of rotation axes that pure
look-at poses have (which the translation condition number flags).

Conventions:
    All vectors in the robot base frame, metres; angles in radians. A sampled pose is
    `base_T_flange` whose rotation columns are the flange axes in the base frame, its +z
    pointing from the position at the look-at point (the camera's optical axis is assumed
    to be roughly the flange +z). Roll 0 means flange x = `x_ref`:
    per-pose `x_ref = normalize(world_up x z)` with world_up = (0, 0, 1), replaced by
    (1, 0, 0) when |z . world_up| > ROLL_REFERENCE_PARALLEL_TOL; anchored
    `x_ref = normalize(ref - (ref . z) z)` for a `roll_reference` ref. Then
    `R = [x_ref, z x x_ref, z] @ Rz(roll)`.
    Draw order per attempt (as the module): x, y, z with `rng.uniform(min, max)`, then the
    roll with `rng.uniform(lo, hi)`; the regression values of the module hold in metres
    because uniform draws scale exactly up to rounding.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from handeye._arrays import checked_values
from handeye._types import Mat3, Vec3
from handeye.errors import InvalidInputError
from handeye.geometry import Pose

logger = logging.getLogger(__name__)

ROLL_REFERENCE_PARALLEL_TOL = 0.99
"""|cos| between the look direction and the roll reference above which the pose is rejected."""

MAX_RETRIES_PER_SAMPLE = 32
"""Attempts per sampled pose before giving up (the module's `max_retries`)."""

COINCIDENT_POSITION_TOL_M = 1e-9
"""A drawn position this close to the look-at point is skipped (the module's 1e-6 mm)."""

ZERO_LENGTH_TOL_M = 1e-12
"""Look directions and references shorter than this are degenerate (the module's 1e-9 mm)."""

DEFAULT_N_POSES = 20
DEFAULT_MAX_ATTEMPTS = 60
DEFAULT_ROLL_RANGE_RAD = (-math.pi, math.pi)
SAMPLING_PLANS = ("draws", "adaptive")
"""`pose_sampling.plan` values: the draws in order, or adaptive (`handeye.planning.adaptive`)."""


def _vector3(value: Any, name: str) -> Vec3:
    return checked_values(value, size=3, name=name)


@dataclass(frozen=True, slots=True, kw_only=True)
class WorkspaceBounds:
    """Axis-aligned box of flange positions in the base frame, metres.

    Attributes:
        lower_m: (x_min, y_min, z_min), metres.
        upper_m: (x_max, y_max, z_max), metres; each strictly above its minimum.
    """

    lower_m: Vec3
    upper_m: Vec3

    def __post_init__(self) -> None:
        lower = _vector3(self.lower_m, "workspace_bounds.lower_m")
        upper = _vector3(self.upper_m, "workspace_bounds.upper_m")
        for axis, lo, hi in zip("xyz", lower, upper, strict=True):
            if lo >= hi:
                msg = f"workspace_bounds[{axis!r}]: expected min < max, got min={lo} max={hi} m"
                raise InvalidInputError(msg)
        object.__setattr__(self, "lower_m", lower)
        object.__setattr__(self, "upper_m", upper)

    @classmethod
    def from_limits(
        cls,
        x_m: tuple[float, float],
        y_m: tuple[float, float],
        z_m: tuple[float, float],
    ) -> WorkspaceBounds:
        """Build from (min, max) pairs per axis, metres."""
        return cls(
            lower_m=np.array([x_m[0], y_m[0], z_m[0]]), upper_m=np.array([x_m[1], y_m[1], z_m[1]])
        )

    def contains(self, position_m: Any) -> bool:
        """Return True when a position (metres) lies inside the box (bounds included)."""
        p = np.asarray(position_m, dtype=np.float64).reshape(3)
        return bool(np.all(p >= self.lower_m) and np.all(p <= self.upper_m))


@dataclass(frozen=True, slots=True, kw_only=True)
class PoseSamplingConfig:
    """Everything the auto sampler needs (the `pose_sampling` block, in SI units).

    Attributes:
        bounds: Workspace box of flange positions.
        look_at_point_m: Base-frame point every pose looks at (the target centre), metres.
        n_poses: Poses to collect (>= 1).
        max_attempts: Cap on candidate attempts when poses are also checked on a robot.
        roll_range_rad: (lo, hi) roll about the look axis, radians, lo <= hi.
        roll_reference: Base-frame vector anchoring roll 0, or None for the per-pose rule.
        seed: Seed of `np.random.default_rng`, or None for fresh entropy.
        plan: `draws` (the sampler's draws in order) or `adaptive` (each next pose chosen
            among `max_attempts` draws from the solve of the frames kept so far,
            `handeye.planning.adaptive`; needs a stopping goal).
    """

    bounds: WorkspaceBounds
    look_at_point_m: Vec3
    n_poses: int = DEFAULT_N_POSES
    max_attempts: int = DEFAULT_MAX_ATTEMPTS
    roll_range_rad: tuple[float, float] = DEFAULT_ROLL_RANGE_RAD
    roll_reference: Vec3 | None = None
    seed: int | None = None
    plan: str = "draws"

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "look_at_point_m", _vector3(self.look_at_point_m, "look_at_point_m")
        )
        if self.plan not in SAMPLING_PLANS:
            msg = f"plan: expected one of {', '.join(SAMPLING_PLANS)}, got {self.plan!r}"
            raise InvalidInputError(msg)
        if int(self.n_poses) < 1:
            msg = f"n_poses: expected >= 1, got {self.n_poses}"
            raise InvalidInputError(msg)
        if int(self.max_attempts) < 1:
            msg = f"max_attempts: expected >= 1, got {self.max_attempts}"
            raise InvalidInputError(msg)
        lo, hi = (float(v) for v in self.roll_range_rad)
        if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
            msg = f"roll_range_rad: expected finite min <= max, got ({lo}, {hi})"
            raise InvalidInputError(msg)
        object.__setattr__(self, "roll_range_rad", (lo, hi))
        if self.roll_reference is not None:
            ref = _vector3(self.roll_reference, "roll_reference")
            if float(np.linalg.norm(ref)) < ZERO_LENGTH_TOL_M:
                msg = "roll_reference: expected a non-zero vector, got (0, 0, 0)"
                raise InvalidInputError(msg)
            object.__setattr__(self, "roll_reference", ref)

    def rng(self) -> np.random.Generator:
        """The generator the module uses: `np.random.default_rng(seed)`."""
        return np.random.default_rng(self.seed)


def look_at_rotation(
    position_m: Any,
    look_at_point_m: Any,
    roll_rad: float,
    *,
    roll_reference: Any = None,
) -> Mat3:
    """Rotation whose +z points from `position_m` at `look_at_point_m`, rolled by `roll_rad`.

    Args:
        position_m: Flange position, base frame, metres, shape (3,).
        look_at_point_m: Point to look at, base frame, metres, shape (3,).
        roll_rad: Roll about the look axis, radians, from the roll-0 reference.
        roll_reference: None for the per-pose reference (world up x z), or a base-frame
            vector whose component perpendicular to the look axis defines roll 0.

    Returns:
        Rotation matrix (columns: flange axes in the base frame), shape (3, 3).

    Raises:
        InvalidInputError: If the position coincides with the look-at point, the reference
            is zero, or the reference is too parallel to the look axis.
    """
    p = np.asarray(position_m, dtype=np.float64).reshape(3)
    target = np.asarray(look_at_point_m, dtype=np.float64).reshape(3)
    z = target - p
    norm = float(np.linalg.norm(z))
    if norm < ZERO_LENGTH_TOL_M:
        msg = "sampled position coincides with look-at target"
        raise InvalidInputError(msg)
    z = z / norm
    if roll_reference is None:
        world_up = np.array([0.0, 0.0, 1.0])
        if abs(float(z @ world_up)) > ROLL_REFERENCE_PARALLEL_TOL:
            world_up = np.array([1.0, 0.0, 0.0])
        x_ref = np.cross(world_up, z)
    else:
        ref = np.asarray(roll_reference, dtype=np.float64).reshape(3)
        ref_norm = float(np.linalg.norm(ref))
        if ref_norm < ZERO_LENGTH_TOL_M:
            msg = "roll_reference must be a non-zero vector"
            raise InvalidInputError(msg)
        ref = ref / ref_norm
        if abs(float(ref @ z)) > ROLL_REFERENCE_PARALLEL_TOL:
            msg = (
                "roll_reference is too parallel to the optical axis at this position; "
                "the perpendicular projection is ill-defined"
            )
            raise InvalidInputError(msg)
        x_ref = ref - float(ref @ z) * z
    x_ref = x_ref / np.linalg.norm(x_ref)
    y_ref = np.cross(z, x_ref)
    c, s = math.cos(roll_rad), math.sin(roll_rad)
    return np.column_stack([c * x_ref + s * y_ref, -s * x_ref + c * y_ref, z])


def sample_look_at_pose(
    bounds: WorkspaceBounds,
    look_at_point_m: Any,
    *,
    rng: np.random.Generator,
    roll_range_rad: tuple[float, float] = DEFAULT_ROLL_RANGE_RAD,
    roll_reference: Any = None,
    max_retries: int = MAX_RETRIES_PER_SAMPLE,
) -> Pose:
    """Draw one look-at pose (the module's `sample_transform`).

    Each attempt draws x, y, z (that order) uniformly in the bounds, skips positions on the
    look-at point, then draws the roll uniformly; an anchored reference too parallel to the
    look axis rejects the attempt.

    Returns:
        `base_T_flange` (metres).

    Raises:
        InvalidInputError: If `roll_range_rad` has min > max, or no attempt of `max_retries`
            gives a non-degenerate pose.
    """
    target = _vector3(look_at_point_m, "look_at_point_m")
    lo, hi = float(roll_range_rad[0]), float(roll_range_rad[1])
    if lo > hi:
        msg = f"roll_range_rad min > max: ({lo}, {hi})"
        raise InvalidInputError(msg)
    for _ in range(max_retries):
        position = np.array(
            [
                rng.uniform(bounds.lower_m[0], bounds.upper_m[0]),
                rng.uniform(bounds.lower_m[1], bounds.upper_m[1]),
                rng.uniform(bounds.lower_m[2], bounds.upper_m[2]),
            ]
        )
        if float(np.linalg.norm(position - target)) < COINCIDENT_POSITION_TOL_M:
            continue
        roll = rng.uniform(lo, hi)
        try:
            rotation = look_at_rotation(position, target, roll, roll_reference=roll_reference)
        except InvalidInputError:
            continue
        return Pose(rotation, position)
    msg = (
        f"could not sample non-degenerate pose after {max_retries} attempts; either "
        "look_at_point is inside a small workspace_bounds or roll_reference is parallel to "
        "most of the optical axes in the volume"
    )
    raise InvalidInputError(msg)


def sample_pose_set(
    n_poses: int,
    bounds: WorkspaceBounds,
    look_at_point_m: Any,
    *,
    rng: np.random.Generator,
    roll_range_rad: tuple[float, float] = DEFAULT_ROLL_RANGE_RAD,
    roll_reference: Any = None,
) -> tuple[Pose, ...]:
    """Draw `n_poses` independent look-at poses from one generator (`generate_pose_set`).

    Raises:
        InvalidInputError: If `n_poses` < 1, or a pose cannot be sampled.
    """
    if int(n_poses) < 1:
        msg = f"n_poses must be >= 1, got {n_poses}"
        raise InvalidInputError(msg)
    return tuple(
        sample_look_at_pose(
            bounds,
            look_at_point_m,
            rng=rng,
            roll_range_rad=roll_range_rad,
            roll_reference=roll_reference,
        )
        for _ in range(int(n_poses))
    )


def sample_from_config(
    config: PoseSamplingConfig, *, rng: np.random.Generator, n_poses: int | None = None
) -> tuple[Pose, ...]:
    """Draw `n_poses` (default `config.n_poses`) poses as the config describes."""
    return sample_pose_set(
        config.n_poses if n_poses is None else n_poses,
        config.bounds,
        config.look_at_point_m,
        rng=rng,
        roll_range_rad=config.roll_range_rad,
        roll_reference=config.roll_reference,
    )


__all__ = [
    "DEFAULT_MAX_ATTEMPTS",
    "DEFAULT_N_POSES",
    "DEFAULT_ROLL_RANGE_RAD",
    "MAX_RETRIES_PER_SAMPLE",
    "ROLL_REFERENCE_PARALLEL_TOL",
    "PoseSamplingConfig",
    "WorkspaceBounds",
    "look_at_rotation",
    "sample_from_config",
    "sample_look_at_pose",
    "sample_pose_set",
]
