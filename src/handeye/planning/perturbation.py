"""Pose sets around a home pose: per-axis rotation and translation steps, easy_handeye's 17.

Conventions:
    Poses are `base_T_flange`. Rotations turn about the axes of the home flange frame
    (right-multiplied: `home @ Rot`), optionally about a pivot point given in the home flange
    frame (e.g. the target centre on the optical axis, so that the target stays in view):
    `home @ T(pivot) @ Rot @ T(-pivot)`. Translations move along the base frame axes
    (`position + delta`), as easy_handeye does.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from handeye.errors import InvalidInputError
from handeye.geometry import Pose

DEFAULT_ROTATION_RAD = math.radians(15.0)
DEFAULT_TRANSLATION_M = 0.05
DEFAULT_ROTATION_STEPS = 3
DEFAULT_TRANSLATION_STEPS = 2

EASY_HANDEYE_ROTATION_RAD = math.radians(25.0)
"""easy_handeye's default `rotation_delta_degrees`."""

EASY_HANDEYE_TRANSLATION_M = 0.1
"""easy_handeye's default `translation_delta_meters`."""


def _check(name: str, value: float, *, positive: bool = False) -> float:
    v = float(value)
    if not math.isfinite(v) or v < 0.0 or (positive and v == 0.0):
        bound = "> 0" if positive else ">= 0"
        msg = f"perturbation: expected {name} {bound}, got {value!r}"
        raise InvalidInputError(msg)
    return v


def _rotated(home: Pose, rotvec: np.ndarray, pivot: np.ndarray) -> Pose:
    to_pivot = Pose(np.eye(3), pivot)
    return home @ to_pivot @ Pose.from_rotvec(rotvec, np.zeros(3)) @ to_pivot.inverse()


def perturbation_poses(
    home: Pose,
    *,
    rotation_rad: float = DEFAULT_ROTATION_RAD,
    translation_m: float = DEFAULT_TRANSLATION_M,
    rotation_steps: int = DEFAULT_ROTATION_STEPS,
    translation_steps: int = DEFAULT_TRANSLATION_STEPS,
    pivot_m: Any = None,
    include_home: bool = True,
) -> tuple[Pose, ...]:
    """Perturb a home pose one axis at a time, up to a maximum rotation and translation.

    For each of the three flange axes, rotations of +-k / rotation_steps * rotation_rad
    (k = 1 .. rotation_steps); for each base axis, translations of
    +-k / translation_steps * translation_m. With the defaults (15°, 5 cm, 3 and 2 steps)
    that is 1 + 18 + 12 = 31 poses.

    Args:
        home: Centre pose `base_T_flange`.
        rotation_rad: Largest rotation per axis, radians.
        translation_m: Largest translation per axis, metres.
        rotation_steps: Rotation magnitudes per direction (0 for none).
        translation_steps: Translation magnitudes per direction (0 for none).
        pivot_m: Point in the home flange frame the rotations turn about, metres, shape
            (3,); the flange origin when omitted.
        include_home: Put the home pose first.

    Returns:
        `include_home + 6 * rotation_steps + 6 * translation_steps` poses; order: home,
        then per axis x, y, z and per magnitude k the +, - rotations, then the translations.

    Raises:
        InvalidInputError: If a magnitude is negative or not finite, or a step count negative.
    """
    rot = _check("rotation_rad", rotation_rad)
    trans = _check("translation_m", translation_m)
    for name, steps in (
        ("rotation_steps", rotation_steps),
        ("translation_steps", translation_steps),
    ):
        if int(steps) != steps or steps < 0:
            msg = f"perturbation: expected {name} to be an integer >= 0, got {steps!r}"
            raise InvalidInputError(msg)
    pivot = np.zeros(3) if pivot_m is None else np.asarray(pivot_m, dtype=np.float64).reshape(3)
    poses: list[Pose] = [home] if include_home else []
    basis = np.eye(3)
    for axis in basis:
        for k in range(1, int(rotation_steps) + 1):
            angle = rot * k / rotation_steps
            poses.append(_rotated(home, axis * angle, pivot))
            poses.append(_rotated(home, -axis * angle, pivot))
    for axis in basis:
        for k in range(1, int(translation_steps) + 1):
            delta = trans * k / translation_steps * axis
            poses.append(Pose(home.rotation, home.translation + delta))
            poses.append(Pose(home.rotation, home.translation - delta))
    return tuple(poses)


def easy_handeye_poses(
    start: Pose,
    *,
    rotation_rad: float = EASY_HANDEYE_ROTATION_RAD,
    translation_m: float = EASY_HANDEYE_TRANSLATION_M,
    pivot_m: Any = None,
) -> tuple[Pose, ...]:
    """easy_handeye's 17 calibration movements around a start pose.

    Rotations about the start flange's x, y, z axes by +-rotation_rad (interleaved +x, -x,
    +y, ...), then by +-rotation_rad / 2; then translations along base x by +-t/2, along y by
    +-t and along z by +t/3 (t = translation_m). The start pose itself is not included.

    Args:
        start: The pose the robot starts from, `base_T_flange`.
        rotation_rad: easy_handeye's rotation delta (25° by default).
        translation_m: easy_handeye's translation delta (0.1 m by default).
        pivot_m: Optional pivot of the rotations in the start flange frame, metres.

    Returns:
        The 17 poses in easy_handeye's order.
    """
    rot = _check("rotation_rad", rotation_rad, positive=True)
    t = _check("translation_m", translation_m, positive=True)
    pivot = np.zeros(3) if pivot_m is None else np.asarray(pivot_m, dtype=np.float64).reshape(3)
    poses: list[Pose] = []
    for angle in (rot, rot / 2.0):
        for axis in np.eye(3):
            poses.append(_rotated(start, axis * angle, pivot))
            poses.append(_rotated(start, -axis * angle, pivot))
    for delta in ((t / 2, 0, 0), (-t / 2, 0, 0), (0, t, 0), (0, -t, 0), (0, 0, t / 3)):
        poses.append(Pose(start.rotation, start.translation + np.asarray(delta, dtype=np.float64)))
    return tuple(poses)


__all__ = [
    "DEFAULT_ROTATION_RAD",
    "DEFAULT_ROTATION_STEPS",
    "DEFAULT_TRANSLATION_M",
    "DEFAULT_TRANSLATION_STEPS",
    "EASY_HANDEYE_ROTATION_RAD",
    "EASY_HANDEYE_TRANSLATION_M",
    "easy_handeye_poses",
    "perturbation_poses",
]
