"""The `pose_sampling` block (millimetres, degrees) and Viam pose dicts of sampled poses.

Validation follows the viam-labs/opencv module's `pose_sampling` schema and messages:
`workspace_bounds.{x,y,z}.{min,max}` (mm, min < max), `look_at_point` [x, y, z] (mm),
`n_poses` (default 20), `max_attempts` (default 60), `roll_range_deg` [lo, hi] (default
[-180, 180], lo <= hi), `roll_reference` [x, y, z] (non-zero, optional), `seed` (optional).
`generate_poses` reproduces the module's `generate_poses` command: the same poses and the same
diversity report for the same block.

Conventions:
    Viam pose dicts are `{"x", "y", "z"}` in millimetres and an orientation vector
    `{"o_x", "o_y", "o_z", "theta"}` with theta in degrees (`handeye.geometry` OV rule).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from handeye.errors import ConfigError, InvalidInputError
from handeye.geometry import Pose, orientation_vector_from_matrix
from handeye.io.quality_json import diversity_to_dict
from handeye.planning.sampler import (
    DEFAULT_MAX_ATTEMPTS,
    DEFAULT_N_POSES,
    PoseSamplingConfig,
    WorkspaceBounds,
    sample_from_config,
)
from handeye.quality.diversity import compute_pose_diversity
from handeye.units import deg_from_rad, m_from_mm, mm_from_m, rad_from_deg

DEFAULT_ROLL_RANGE_DEG = (-180.0, 180.0)


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        return None
    v = float(value)
    return v if math.isfinite(v) else None


def _numbers(value: Any, n: int) -> list[float] | None:
    if not isinstance(value, list | tuple) or len(value) != n:
        return None
    out = [_number(v) for v in value]
    return None if any(v is None for v in out) else [float(v) for v in out if v is not None]


def _integer(sampling: Mapping[str, Any], key: str, default: int | None) -> int | None:
    value = sampling.get(key, default)
    if value is None:
        return None
    number = _number(value)
    if number is None or not float(number).is_integer():
        msg = f"'pose_sampling.{key}' must be an integer, got {value!r}."
        raise ConfigError(msg)
    return int(number)


def parse_pose_sampling(sampling: Any) -> PoseSamplingConfig:
    """Validate a `pose_sampling` block (mm, degrees) and convert it to SI.

    Args:
        sampling: The block, e.g. `{"workspace_bounds": {"x": {"min": 200, "max": 600}, ...},
            "look_at_point": [400, 0, 0], "n_poses": 12, "seed": 42}`.

    Returns:
        The sampler configuration in metres and radians.

    Raises:
        ConfigError: With the reference module's message naming the attribute.
    """
    if not isinstance(sampling, Mapping):
        msg = (
            "expected a dict with 'workspace_bounds' and 'look_at_point' (see pose_sampling "
            f"config schema), got {type(sampling).__name__}"
        )
        raise ConfigError(msg)
    bounds = sampling.get("workspace_bounds")
    if not isinstance(bounds, Mapping):
        msg = f"'pose_sampling.workspace_bounds' must be a dict with x/y/z keys. Got {bounds!r}."
        raise ConfigError(msg)
    limits: list[tuple[float, float]] = []
    for axis in ("x", "y", "z"):
        if axis not in bounds:
            msg = f"'pose_sampling.workspace_bounds' missing '{axis}' axis."
            raise ConfigError(msg)
        axis_bounds = bounds[axis]
        if (
            not isinstance(axis_bounds, Mapping)
            or "min" not in axis_bounds
            or "max" not in axis_bounds
        ):
            msg = (
                f"'pose_sampling.workspace_bounds[{axis!r}]' must be a dict with 'min' and "
                f"'max' keys. Got {axis_bounds!r}."
            )
            raise ConfigError(msg)
        lo, hi = _number(axis_bounds["min"]), _number(axis_bounds["max"])
        if lo is None or hi is None:
            msg = (
                f"'pose_sampling.workspace_bounds[{axis!r}]' min and max must be numbers (mm). "
                f"Got min={axis_bounds['min']!r} max={axis_bounds['max']!r}."
            )
            raise ConfigError(msg)
        if lo >= hi:
            msg = (
                f"'pose_sampling.workspace_bounds[{axis!r}]' must have min < max. "
                f"Got min={lo:g} max={hi:g}."
            )
            raise ConfigError(msg)
        limits.append((m_from_mm(lo), m_from_mm(hi)))
    look_at = _numbers(sampling.get("look_at_point"), 3)
    if look_at is None:
        msg = (
            "'pose_sampling.look_at_point' must be a length-3 list [x, y, z] (the "
            "chessboard's position in the robot base frame, in mm). "
            f"Got {sampling.get('look_at_point')!r}."
        )
        raise ConfigError(msg)
    roll_deg: Sequence[float] = DEFAULT_ROLL_RANGE_DEG
    if sampling.get("roll_range_deg") is not None:
        parsed = _numbers(sampling["roll_range_deg"], 2)
        if parsed is None:
            msg = (
                "'pose_sampling.roll_range_deg' must be [min_deg, max_deg]. "
                f"Got {sampling['roll_range_deg']!r}."
            )
            raise ConfigError(msg)
        if parsed[0] > parsed[1]:
            msg = (
                "'pose_sampling.roll_range_deg' must have min <= max. "
                f"Got [{parsed[0]:g}, {parsed[1]:g}]."
            )
            raise ConfigError(msg)
        roll_deg = parsed
    reference = None
    if sampling.get("roll_reference") is not None:
        parsed_ref = _numbers(sampling["roll_reference"], 3)
        if parsed_ref is None:
            msg = (
                "'pose_sampling.roll_reference' must be a length-3 vector [x, y, z] in robot "
                f"base frame. Got {sampling['roll_reference']!r}."
            )
            raise ConfigError(msg)
        if float(np.linalg.norm(parsed_ref)) < 1e-9:
            msg = "'pose_sampling.roll_reference' must be a non-zero vector. Got [0, 0, 0]."
            raise ConfigError(msg)
        reference = np.array(parsed_ref)
    n_poses = _integer(sampling, "n_poses", DEFAULT_N_POSES)
    if n_poses is None or n_poses < 1:
        msg = f"n_poses must be >= 1, got {n_poses}"
        raise ConfigError(msg)
    max_attempts = _integer(sampling, "max_attempts", DEFAULT_MAX_ATTEMPTS)
    if max_attempts is None or max_attempts < 1:
        msg = f"'pose_sampling.max_attempts' must be >= 1, got {max_attempts}."
        raise ConfigError(msg)
    seed = _integer(sampling, "seed", None)
    try:
        return PoseSamplingConfig(
            bounds=WorkspaceBounds.from_limits(limits[0], limits[1], limits[2]),
            look_at_point_m=np.array([m_from_mm(v) for v in look_at]),
            n_poses=n_poses,
            max_attempts=max_attempts,
            roll_range_rad=(rad_from_deg(roll_deg[0]), rad_from_deg(roll_deg[1])),
            roll_reference=reference,
            seed=seed,
        )
    except InvalidInputError as err:
        msg = f"'pose_sampling': {err}"
        raise ConfigError(msg) from err


def pose_to_viam_dict(pose: Pose) -> dict[str, float]:
    """A `base_T_flange` as a Viam pose dict: x, y, z (mm), o_x, o_y, o_z, theta (degrees)."""
    axis, theta_rad = orientation_vector_from_matrix(pose.rotation)
    x, y, z = (mm_from_m(float(v)) for v in pose.translation)
    return {
        "x": x,
        "y": y,
        "z": z,
        "o_x": float(axis[0]),
        "o_y": float(axis[1]),
        "o_z": float(axis[2]),
        "theta": deg_from_rad(theta_rad),
    }


def poses_response(poses: Sequence[Pose]) -> dict[str, Any]:
    """`{"poses": [Viam pose dicts], "diversity": {...}}` for a pose set (the module's reply)."""
    return {
        "poses": [pose_to_viam_dict(p) for p in poses],
        "diversity": diversity_to_dict(compute_pose_diversity(list(poses))),
    }


def generate_poses(sampling: Any) -> dict[str, Any]:
    """Reproduce the module's `generate_poses` command for a `pose_sampling` block.

    Draws `n_poses` look-at poses with `np.random.default_rng(seed)` (no reachability check)
    and reports their diversity.

    Returns:
        `{"poses": [{"x", "y", "z", "o_x", "o_y", "o_z", "theta"}, ...], "diversity": {...}}`.

    Raises:
        ConfigError: If the block is invalid.
        InvalidInputError: If a pose cannot be sampled (look-at point in a tiny box, or a
            roll reference parallel to most look directions).
    """
    config = parse_pose_sampling(sampling)
    return poses_response(sample_from_config(config, rng=config.rng()))


__all__ = [
    "DEFAULT_ROLL_RANGE_DEG",
    "generate_poses",
    "parse_pose_sampling",
    "pose_to_viam_dict",
    "poses_response",
]
