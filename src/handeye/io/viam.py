"""Viam's plain-dict formats (millimetres, degrees) <-> the core (metres, radians), SDK-free.

The one place the Viam edge converts units of plain data: pose dicts, frame-system JSON, the
`pose_sampling` block and its workspace bounds, and the `generate_poses` reply. The SDK-typed
protobuf conversions (`viam.proto.common.Pose`, `JointPositions`) sit in `handeye.viam.convert`
and go through the dict functions here.

- Pose dicts: `{"x", "y", "z"}` millimetres plus an orientation vector `{"o_x", "o_y", "o_z"}`
  and `"theta"` in degrees; missing keys take the viam-labs/opencv module's defaults (0,
  except `o_z` = 1).
- Frames (`viam_frame`): `{"translation": {x, y, z} mm, "orientation": {"type":
  "ov_degrees", "value": {x, y, z, th}}, "parent": NAME}`, paste-ready as a component frame.
- `pose_sampling` (`parse_pose_sampling`, the module's schema and messages):
  `workspace_bounds.{x,y,z}.{min,max}` (mm, min < max), `look_at_point` [x, y, z] (mm),
  `n_poses` (default 20), `max_attempts` (default 60), `roll_range_deg` [lo, hi] (default
  [-180, 180], lo <= hi), `roll_reference` [x, y, z] (non-zero, optional), `seed` (optional).
  `generate_poses` reproduces the module's `generate_poses` command: the same poses and the
  same diversity report for the same block.

Conventions:
    A pose dict is the pose of the child (end effector, target corner) in the parent frame
    of the call (`a_T_b`); its orientation follows `handeye.geometry`'s orientation-vector
    rule (rdk's convention).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from handeye.errors import ConfigError, InvalidInputError
from handeye.findings import Code, input_mistake
from handeye.geometry import Pose, matrix_from_orientation_vector, orientation_vector_from_matrix
from handeye.planning.sampler import (
    DEFAULT_MAX_ATTEMPTS,
    DEFAULT_N_POSES,
    SAMPLING_PLANS,
    PoseSamplingConfig,
    WorkspaceBounds,
    sample_from_config,
)
from handeye.units import deg_from_rad, m_from_mm, mm_from_m, rad_from_deg

POSE_KEYS = ("x", "y", "z", "o_x", "o_y", "o_z", "theta")
"""Keys of a Viam pose dict (mm, orientation vector, degrees)."""

POSE_DEFAULTS = {"x": 0.0, "y": 0.0, "z": 0.0, "o_x": 0.0, "o_y": 0.0, "o_z": 1.0, "theta": 0.0}
"""Values of missing pose keys, as the reference module fills them."""

ZERO_AXIS_TOL = 1e-12
"""An orientation vector shorter than this has no direction."""

DEFAULT_ROLL_RANGE_DEG = (-180.0, 180.0)

FRAME_ORIENTATION_TYPE = "ov_degrees"
"""rdk's orientation type of a frame: orientation vector, theta in degrees."""


# ---- numbers ------------------------------------------------------------------------------------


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


def _required_number(value: Any, where: str) -> float:
    number = _number(value)
    if number is None:
        numeric = not isinstance(value, bool) and isinstance(value, int | float | np.number)
        kind = "a finite number" if numeric else "a number"
        msg = f"{where}: expected {kind}, got {value!r}"
        raise InvalidInputError(msg)
    return number


# ---- poses --------------------------------------------------------------------------------------


def pose_from_viam_dict(values: Mapping[str, Any], *, where: str = "pose") -> Pose:
    """Convert a Viam pose dict (mm, degrees) to a core `Pose` (m, rad).

    Args:
        values: A mapping with `x, y, z, o_x, o_y, o_z, theta` (missing keys: the defaults).
        where: Name used in error messages, e.g. "poses[3]".

    Returns:
        The pose `parent_T_child` in metres.

    Raises:
        InvalidInputError: If a value is not a finite number or the orientation axis is zero.
    """
    v = {
        key: _required_number(values.get(key, POSE_DEFAULTS[key]), f"{where}.{key}")
        for key in POSE_KEYS
    }
    axis = (v["o_x"], v["o_y"], v["o_z"])
    if math.hypot(*axis) < ZERO_AXIS_TOL:
        msg = f"{where}: expected a non-zero orientation vector (o_x, o_y, o_z), got (0, 0, 0)"
        raise InvalidInputError(msg)
    rotation = matrix_from_orientation_vector(axis, rad_from_deg(v["theta"]))
    return Pose(rotation, np.array([m_from_mm(v[k]) for k in ("x", "y", "z")]))


def pose_to_viam_dict(pose: Pose) -> dict[str, float]:
    """A pose as a Viam pose dict: x, y, z (mm), o_x, o_y, o_z, theta (degrees)."""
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


def viam_frame(pose: Pose, *, parent: str) -> dict[str, Any]:
    """The Viam frame-system JSON of a pose in `parent` (mm, orientation vector in degrees)."""
    d = pose_to_viam_dict(pose)
    return {
        "translation": {"x": d["x"], "y": d["y"], "z": d["z"]},
        "orientation": {
            "type": FRAME_ORIENTATION_TYPE,
            "value": {"x": d["o_x"], "y": d["o_y"], "z": d["o_z"], "th": d["theta"]},
        },
        "parent": parent,
    }


def pose_from_viam_frame(frame: Mapping[str, Any], *, where: str = "frame") -> Pose:
    """The pose of a Viam frame-system JSON block (`viam_frame`'s inverse; `ov_degrees` only).

    Raises:
        InvalidInputError: If the block is not an `ov_degrees` frame.
    """
    translation = frame.get("translation") if isinstance(frame, Mapping) else None
    orientation = frame.get("orientation") if isinstance(frame, Mapping) else None
    value = orientation.get("value") if isinstance(orientation, Mapping) else None
    kind = orientation.get("type") if isinstance(orientation, Mapping) else None
    if not isinstance(translation, Mapping) or not isinstance(value, Mapping):
        msg = f"{where}: expected {{'translation': {{x, y, z}}, 'orientation': {{...}}}}, got {frame!r:.80}"
        raise InvalidInputError(msg)
    if kind != FRAME_ORIENTATION_TYPE:
        msg = f"{where}.orientation.type: expected {FRAME_ORIENTATION_TYPE!r}, got {kind!r}"
        raise InvalidInputError(msg)
    values = {k: translation.get(k) for k in ("x", "y", "z")}
    values.update({"o_x": value.get("x"), "o_y": value.get("y"), "o_z": value.get("z")})
    values["theta"] = value.get("th")
    return pose_from_viam_dict(values, where=where)


# ---- pose_sampling ------------------------------------------------------------------------------


def _integer(sampling: Mapping[str, Any], key: str, default: int | None) -> int | None:
    value = sampling.get(key, default)
    if value is None:
        return None
    number = _number(value)
    if number is None or not float(number).is_integer():
        msg = f"'pose_sampling.{key}' must be an integer, got {value!r}."
        raise ConfigError(msg)
    return int(number)


METRES_AS_MM_LIMIT_MM = 5.0
"""Millimetre values all within this of zero are metres typed where millimetres belong: no
robot works in a 5 mm box, nor puts its calibration poses within 5 mm of its base."""


def check_millimetres(values_mm: Sequence[float], *, what: str) -> None:
    """Refuse millimetre values that are metres (units at the Viam / CLI edges).

    Args:
        values_mm: The values given as millimetres (positions, bounds).
        what: What they are, named in the error ("workspace_bounds", "poses").

    Raises:
        InputMistakeError: With a `units_m_as_mm` finding when the values are not all zero
            and every one is within `METRES_AS_MM_LIMIT_MM` of zero.
    """
    arr = np.abs(np.asarray(values_mm, dtype=np.float64))
    if arr.size == 0 or not np.any(arr > 0.0) or float(arr.max()) >= METRES_AS_MM_LIMIT_MM:
        return
    msg = (
        f"{what}: every value is within {float(arr.max()):.3g} mm of zero; these look like "
        "metres where millimetres are expected"
    )
    fix = f"give {what} in millimetres (multiply by 1000)"
    raise input_mistake(Code.UNITS_METRES_AS_MILLIMETRES, msg, fix=fix)


def _check_complete(entry: Mapping[str, Any], where: str) -> None:
    """Refuse a pose dict whose missing keys the two ways of reading it fill differently.

    The module's `poses` attribute fills missing keys with the reference module's defaults
    (0, except `o_z` = 1); a pose written as JSON from its proto leaves out the fields that are
    zero (`o_z` = 0 among them). A missing `o_x`, `o_y` or `theta` is 0 either way and is
    accepted. A missing `o_z`, or a missing position, is not read either way: a measured
    position is never exactly zero, and a dict without `o_z` is an axis someone left unfinished.
    """
    missing = [key for key in ("x", "y", "z", "o_z") if key not in entry]
    if missing:
        msg = (
            f"{where}: missing {', '.join(missing)}; expected a Viam pose with x, y, z (mm) and "
            f"o_x, o_y, o_z, theta (orientation vector, degrees; a missing o_x, o_y or theta is "
            f"0), got {dict(entry)}"
        )
        raise InvalidInputError(msg)


def poses_from_viam_dicts(entries: Any, *, what: str = "poses") -> list[Pose]:
    """Convert a list of Viam pose dicts (mm, degrees), refusing a list given in metres.

    Unlike the module's `poses` attribute (whose missing keys take the reference module's
    defaults), each entry must give its position and its orientation axis (`_check_complete`).

    Raises:
        InvalidInputError: If an entry is malformed or incomplete (naming it).
        InputMistakeError: If every position is within a few millimetres of zero (metres).
    """
    if not isinstance(entries, Sequence) or isinstance(entries, str | bytes):
        msg = f"{what}: expected a list of pose dicts, got {type(entries).__name__}"
        raise InvalidInputError(msg)
    poses = []
    for i, entry in enumerate(entries):
        if not isinstance(entry, Mapping):
            msg = f"{what}[{i}]: expected an object with {', '.join(POSE_KEYS)}, got {entry!r:.60}"
            raise InvalidInputError(msg)
        unknown = sorted(set(entry) - set(POSE_KEYS))
        if unknown:
            msg = f"{what}[{i}]: unknown keys {unknown}; expected {', '.join(POSE_KEYS)}"
            raise InvalidInputError(msg)
        _check_complete(entry, f"{what}[{i}]")
        poses.append(pose_from_viam_dict(entry, where=f"{what}[{i}]"))
    check_millimetres([mm_from_m(float(v)) for p in poses for v in p.translation], what=what)
    return poses


def parse_workspace_bounds(bounds: Any) -> WorkspaceBounds:
    """Validate `pose_sampling.workspace_bounds` (`{x,y,z: {min, max}}`, mm) and convert it.

    Raises:
        ConfigError: With the reference module's message naming the axis.
    """
    if not isinstance(bounds, Mapping):
        msg = f"'pose_sampling.workspace_bounds' must be a dict with x/y/z keys. Got {bounds!r}."
        raise ConfigError(msg)
    limits: list[tuple[float, float]] = []
    for axis in ("x", "y", "z"):
        if axis not in bounds:
            msg = f"'pose_sampling.workspace_bounds' missing '{axis}' axis."
            raise ConfigError(msg)
        box = bounds[axis]
        if not isinstance(box, Mapping) or "min" not in box or "max" not in box:
            msg = (
                f"'pose_sampling.workspace_bounds[{axis!r}]' must be a dict with 'min' and "
                f"'max' keys. Got {box!r}."
            )
            raise ConfigError(msg)
        lo, hi = _number(box["min"]), _number(box["max"])
        if lo is None or hi is None:
            msg = (
                f"'pose_sampling.workspace_bounds[{axis!r}]' min and max must be numbers (mm). "
                f"Got min={box['min']!r} max={box['max']!r}."
            )
            raise ConfigError(msg)
        if lo >= hi:
            msg = (
                f"'pose_sampling.workspace_bounds[{axis!r}]' must have min < max. "
                f"Got min={lo:g} max={hi:g}."
            )
            raise ConfigError(msg)
        limits.append((m_from_mm(lo), m_from_mm(hi)))
    check_millimetres(
        [mm_from_m(v) for lim in limits for v in lim], what="pose_sampling.workspace_bounds"
    )
    return WorkspaceBounds.from_limits(limits[0], limits[1], limits[2])


def _sampling_numbers(sampling: Mapping[str, Any], key: str, n: int, expected: str) -> list[float]:
    """`pose_sampling[key]` as `n` numbers (the reference module's message otherwise)."""
    parsed = _numbers(sampling[key], n)
    if parsed is None:
        msg = f"'pose_sampling.{key}' must be {expected}. Got {sampling[key]!r}."
        raise ConfigError(msg)
    return parsed


def _roll_range_rad(sampling: Mapping[str, Any]) -> tuple[float, float]:
    roll_deg: Sequence[float] = DEFAULT_ROLL_RANGE_DEG
    if sampling.get("roll_range_deg") is not None:
        parsed = _sampling_numbers(sampling, "roll_range_deg", 2, "[min_deg, max_deg]")
        if parsed[0] > parsed[1]:
            msg = (
                "'pose_sampling.roll_range_deg' must have min <= max. "
                f"Got [{parsed[0]:g}, {parsed[1]:g}]."
            )
            raise ConfigError(msg)
        roll_deg = parsed
    return rad_from_deg(roll_deg[0]), rad_from_deg(roll_deg[1])


def _roll_reference(sampling: Mapping[str, Any]) -> Any:
    if sampling.get("roll_reference") is None:
        return None
    parsed = _sampling_numbers(
        sampling, "roll_reference", 3, "a length-3 vector [x, y, z] in robot base frame"
    )
    if float(np.linalg.norm(parsed)) < 1e-9:
        msg = "'pose_sampling.roll_reference' must be a non-zero vector. Got [0, 0, 0]."
        raise ConfigError(msg)
    return np.array(parsed)


def _counts(sampling: Mapping[str, Any]) -> tuple[int, int]:
    n_poses = _integer(sampling, "n_poses", DEFAULT_N_POSES)
    if n_poses is None or n_poses < 1:
        msg = f"n_poses must be >= 1, got {n_poses}"
        raise ConfigError(msg)
    max_attempts = _integer(sampling, "max_attempts", DEFAULT_MAX_ATTEMPTS)
    if max_attempts is None or max_attempts < 1:
        msg = f"'pose_sampling.max_attempts' must be >= 1, got {max_attempts}."
        raise ConfigError(msg)
    return n_poses, max_attempts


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
    bounds = parse_workspace_bounds(sampling.get("workspace_bounds"))
    look_at = _numbers(sampling.get("look_at_point"), 3)
    if look_at is None:
        msg = (
            "'pose_sampling.look_at_point' must be a length-3 list [x, y, z] (the "
            "chessboard's position in the robot base frame, in mm). "
            f"Got {sampling.get('look_at_point')!r}."
        )
        raise ConfigError(msg)
    roll_range = _roll_range_rad(sampling)
    reference = _roll_reference(sampling)
    n_poses, max_attempts = _counts(sampling)
    plan = sampling.get("plan", "draws")
    if plan not in SAMPLING_PLANS:
        msg = (
            f"'pose_sampling.plan' must be one of {', '.join(map(repr, SAMPLING_PLANS))} (the "
            "draws in order, or each next pose chosen among them from the solve so far), got "
            f"{plan!r}"
        )
        raise ConfigError(msg)
    try:
        return PoseSamplingConfig(
            plan=str(plan),
            bounds=bounds,
            look_at_point_m=np.array([m_from_mm(v) for v in look_at]),
            n_poses=n_poses,
            max_attempts=max_attempts,
            roll_range_rad=roll_range,
            roll_reference=reference,
            seed=_integer(sampling, "seed", None),
        )
    except InvalidInputError as err:
        msg = f"'pose_sampling': {err}"
        raise ConfigError(msg) from err


# ---- the generate_poses reply -------------------------------------------------------------------


def _diversity(poses: Sequence[Pose]) -> dict[str, Any]:
    # Imported here: the quality package loads every solver and the bundle adjustment, which
    # the frame conversions of this module (used by `handeye export`) do not need.
    from handeye.io.quality_json import diversity_to_dict
    from handeye.quality.diversity import compute_pose_diversity

    return diversity_to_dict(compute_pose_diversity(list(poses)))


def poses_response(poses: Sequence[Pose]) -> dict[str, Any]:
    """`{"poses": [Viam pose dicts], "diversity": {...}}` for a pose set (the module's reply)."""
    return {
        "poses": [pose_to_viam_dict(p) for p in poses],
        "diversity": _diversity(poses),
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
    "FRAME_ORIENTATION_TYPE",
    "POSE_DEFAULTS",
    "POSE_KEYS",
    "generate_poses",
    "parse_pose_sampling",
    "parse_workspace_bounds",
    "pose_from_viam_dict",
    "pose_from_viam_frame",
    "pose_to_viam_dict",
    "poses_response",
    "viam_frame",
]
