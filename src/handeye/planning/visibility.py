"""Is the target in view? The check planners and the simulator use before rendering."""

from __future__ import annotations

import math

import numpy as np

from handeye._types import Points3
from handeye.camera import CameraModel
from handeye.geometry import Pose

DEFAULT_MARGIN_PX = 10.0
"""Smallest distance of a target point from the image border, pixels."""

DEFAULT_MAX_TILT_RAD = math.radians(60.0)
"""Largest angle between the target normal and the line of sight to its centre."""

MIN_DEPTH_M = 0.05
"""Points closer to the camera than this (or behind it) make the view unusable."""


def target_in_view(
    camera: CameraModel,
    camera_T_target: Pose,
    points: Points3,
    *,
    margin_px: float = DEFAULT_MARGIN_PX,
    max_tilt_rad: float = DEFAULT_MAX_TILT_RAD,
) -> bool:
    """Return True when every point projects inside the image and the view is not too oblique.

    Args:
        camera: Intrinsics.
        camera_T_target: Pose of the target in the camera frame.
        points: Target points (corners, or the board outline), metres, shape (N, 3).
        margin_px: Smallest distance of a projection from the image border, pixels.
        max_tilt_rad: Largest angle between the target normal and the line of sight.
    """
    p = camera_T_target.apply(np.asarray(points, dtype=np.float64).reshape(-1, 3))
    if np.any(p[:, 2] <= MIN_DEPTH_M):
        return False
    normal = camera_T_target.rotation[:, 2]
    sight = p.mean(axis=0)
    if float(normal @ sight) / float(np.linalg.norm(sight)) < math.cos(max_tilt_rad):
        return False
    pixels = camera.project(p)
    return bool(
        pixels[:, 0].min() >= margin_px
        and pixels[:, 1].min() >= margin_px
        and pixels[:, 0].max() <= camera.width - 1 - margin_px
        and pixels[:, 1].max() <= camera.height - 1 - margin_px
    )


__all__ = ["DEFAULT_MARGIN_PX", "DEFAULT_MAX_TILT_RAD", "target_in_view"]
